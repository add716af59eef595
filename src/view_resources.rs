//! Makes the per-camera resources the stages share ([`AoViewResources`], defined with the
//! other contracts in `view_contracts.rs`): the camera's viewport, where its settings
//! uniform is, and the textures its settings need (the blur's intermediate, the
//! half-resolution grid, and the AO texture of a viewport that does not start at the
//! target's origin, which [`hand_off_ao_texture`] puts in place of Bevy's), and counts
//! their bytes ([`texture_bytes`]).
//!
//! What only one stage makes is that stage's own: the depth layers are the peel's, the
//! refine list the dual-resolution upsample's, and the bind groups each stage's.

use bevy::{
    diagnostic::FrameCount,
    math::URect,
    prelude::*,
    render::{
        Render, RenderSystems,
        camera::{ExtractedCamera, TemporalJitter},
        render_resource::{TextureDescriptor, TextureDimension, TextureFormat, TextureUsages},
        renderer::{RenderDevice, RenderQueue},
        texture::{CachedTexture, TextureCache},
        view::ExtractedView,
    },
};

use crate::{
    AoDebugView, AoResolution, AoTextureFormat, MultiLayerSsao,
    compute::texel_bytes,
    uniform::{AoSettingsUniform, AoSettingsUniforms, half_size},
    view_contracts::{
        AoView, AoViewResources, FreshAo, HalfResolutionTextures, StageBindGroupSystems,
        ViewCleanupSystems, remove_without_ao_view,
    },
};

/// Sets up the per-camera resources and where the stages prepare their bind groups.
pub(crate) fn finish(render_app: &mut SubApp) {
    render_app
        .init_resource::<AoSettingsUniforms>()
        .configure_sets(
            Render,
            StageBindGroupSystems
                .in_set(RenderSystems::Prepare)
                .after(RenderSystems::PrepareBindGroups)
                .after(crate::extract::put_builtin_ssao_back),
        )
        .add_systems(
            Render,
            (
                prepare_ao_view_resources.in_set(RenderSystems::PrepareResources),
                hand_off_ao_texture
                    .in_set(RenderSystems::PrepareResourcesFlush)
                    .before(crate::extract::set_builtin_ssao_aside),
                remove_without_ao_view::<AoViewResources>.in_set(ViewCleanupSystems),
            ),
        );
}

/// Labels of the per-camera GPU resources this plugin creates: the half-resolution grid's.
pub(crate) const HALF_DEPTH_LABEL: &str = "multilayer_ssao_half_depth";
pub(crate) const HALF_NORMAL_LABEL: &str = "multilayer_ssao_half_normal";
pub(crate) const HALF_AO_LABEL: &str = "multilayer_ssao_half_ao";
/// The formats of the half-resolution grid's device depth and normal-prepass values,
/// which the downsample stage writes.
pub(crate) const HALF_DEPTH_FORMAT: TextureFormat = TextureFormat::R32Float;
pub(crate) const HALF_NORMAL_FORMAT: TextureFormat = TextureFormat::Rgba16Float;

/// The label of the AO texture of a viewport that does not start at the target's origin.
pub(crate) const OFFSET_AO_TEXTURE_LABEL: &str = "multilayer_ssao_offset_ao";
/// The label of the blur's intermediate texture.
pub(crate) const BLUR_INTERMEDIATE_LABEL: &str = "multilayer_ssao_blur_intermediate";

/// A per-camera texture the stages write from compute shaders and read back.
fn storage_texture(
    texture_cache: &mut TextureCache,
    device: &RenderDevice,
    label: &'static str,
    size: UVec2,
    format: TextureFormat,
) -> CachedTexture {
    texture_cache.get(device, storage_texture_descriptor(label, size, format))
}

/// The descriptor of a per-camera 2D texture that compute shaders write and read.
pub(crate) fn storage_texture_descriptor(
    label: &'static str,
    size: UVec2,
    format: TextureFormat,
) -> TextureDescriptor<'static> {
    TextureDescriptor {
        label: Some(label),
        size: bevy::render::render_resource::Extent3d {
            width: size.x,
            height: size.y,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: TextureDimension::D2,
        format,
        usage: TextureUsages::STORAGE_BINDING | TextureUsages::TEXTURE_BINDING,
        view_formats: &[],
    }
}

/// The physical viewport's size of a camera, if it has pixels. A camera with an
/// [`AoView`] and an [`ExtractedView`] gets its per-camera resources (these, and each
/// stage's own) exactly when this is `Some`.
pub(crate) fn viewport_size(camera: &ExtractedCamera) -> Option<UVec2> {
    camera.physical_viewport_size.filter(|s| s.x > 0 && s.y > 0)
}

/// The layers' border for a `size` viewport: the settings' (see
/// [`DepthLayers::border`](crate::DepthLayers::border)), reduced so a layer fits
/// the GPU's largest 2D texture. `None` when the settings need no layers. A pure function
/// of its arguments: the settings uniform and the peel's layer textures each call it for
/// the same camera, and agree because of that.
pub(crate) fn layer_border(
    settings: &crate::MultiLayerSsao,
    size: UVec2,
    max_texture_size: u32,
) -> Option<u32> {
    if !settings.peels(size.x) {
        return None;
    }
    let wanted = settings.border_pixels(size.x);
    let fitting = (max_texture_size.saturating_sub(size.max_element()) / 2) & !1;
    if wanted > fitting {
        bevy::log::warn_once!(
            "MultiLayerSsao border of {wanted} px reduced to {fitting} px: a {}×{} viewport's layers would exceed the GPU's largest texture ({max_texture_size} px).",
            size.x,
            size.y
        );
    }
    Some(wanted.min(fitting))
}

fn prepare_ao_view_resources(
    mut commands: Commands,
    (device, queue): (Res<RenderDevice>, Res<RenderQueue>),
    format: Res<AoTextureFormat>,
    mut uniforms: ResMut<AoSettingsUniforms>,
    mut texture_cache: ResMut<TextureCache>,
    frame_count: Res<FrameCount>,
    views: Query<(
        Entity,
        &AoView,
        &ExtractedCamera,
        &ExtractedView,
        Has<TemporalJitter>,
    )>,
) {
    uniforms.0.clear();
    for (entity, view, camera, extracted_view, jittered) in &views {
        let Some(size) = viewport_size(camera) else {
            // Last frame's resources would point into this frame's uniform buffer at an
            // offset it may no longer have: drop them, and the stages skip the camera.
            commands.entity(entity).remove::<AoViewResources>();
            continue;
        };
        let origin = camera
            .viewport
            .as_ref()
            .map_or(UVec2::ZERO, |viewport| viewport.physical_position);
        let border = layer_border(
            &view.settings,
            size,
            device.limits().max_texture_dimension_2d,
        );
        let mut uniform = AoSettingsUniform::new(
            &view.settings,
            view.debug_view,
            size,
            origin,
            &extracted_view.clip_from_view,
            border.unwrap_or(0),
        );
        // The automatic layer count may capture a layer more than the AO samples.
        uniform.layer_count = view.sampled_layers;
        // A camera with temporal jitter (TAA) or our accumulation averages its frames: give
        // each frame another noise pattern, so they average to more samples rather than
        // repeat one error.
        // Without it the pattern stays, so a still image does not shimmer.
        // Accumulation with a spread sample set evaluates a part of the set each frame,
        // every part of a cycle with one pattern, the cycles taking consecutive points of
        // the sequence: its points at every c-th frame would not do (the base-2 coordinate,
        // the rotation, of every other Halton point lies in [1/2, 1), of every fourth in a
        // quarter of [0, 1)), and a pixel would average over part of the rotations only.
        if view.accumulates {
            let cycle = view.settings.spread_cycle();
            uniform.spread_phase = frame_count.0 % cycle;
            uniform.spread_cycle = cycle;
            uniform.noise_offset = crate::uniform::temporal_noise_offset(frame_count.0 / cycle);
        } else if jittered {
            uniform.noise_offset = crate::uniform::temporal_noise_offset(frame_count.0);
        }
        let uniform_offset = uniforms.0.push(&uniform);
        let blur_intermediate = view.settings.blurs(view.debug_view).then(|| {
            storage_texture(
                &mut texture_cache,
                &device,
                BLUR_INTERMEDIATE_LABEL,
                size,
                format.texture_format(),
            )
        });
        let offset_ao_texture = (origin != UVec2::ZERO).then(|| {
            storage_texture(
                &mut texture_cache,
                &device,
                OFFSET_AO_TEXTURE_LABEL,
                origin + size,
                format.texture_format(),
            )
        });
        let resolution = view.settings.resolution;
        let half = (resolution != crate::AoResolution::Full).then(|| {
            let half = half_size(size);
            let mut texture =
                |label, format| storage_texture(&mut texture_cache, &device, label, half, format);
            HalfResolutionTextures {
                depth: texture(HALF_DEPTH_LABEL, HALF_DEPTH_FORMAT),
                normal: texture(HALF_NORMAL_LABEL, HALF_NORMAL_FORMAT),
                ao: texture(HALF_AO_LABEL, format.texture_format()),
            }
        });
        commands.entity(entity).insert(AoViewResources {
            size,
            origin,
            uniform_offset,
            blur_intermediate,
            offset_ao_texture,
            half,
            fresh: FreshAo::default(),
        });
    }
    uniforms.0.write_buffer(&device, &queue);
}

/// Hands Bevy's PBR an AO texture that reaches a viewport not starting at the target's
/// origin.
///
/// Bevy's PBR (0.19) reads the AO texture at render target pixel coordinates, but
/// allocates it viewport-sized, so the pixels of such a viewport fall outside it. Every
/// stage addresses the AO texture in target pixels; for these cameras it is ours, sized
/// `origin + size`, put in place of Bevy's before the mesh view bind groups are built
/// (in `PrepareResourcesFlush`, after Bevy made its texture and before `PrepareBindGroups`).
/// Runs before every stage's bind group preparation.
pub(crate) fn hand_off_ao_texture(
    mut views: Query<(
        &AoViewResources,
        &mut bevy::pbr::ScreenSpaceAmbientOcclusionResources,
    )>,
) {
    for (resources, mut ssao_resources) in &mut views {
        if let Some(texture) = &resources.offset_ao_texture {
            ssao_resources.screen_space_ambient_occlusion_texture = texture.clone();
        }
    }
}

/// Bytes of the textures [`prepare_ao_view_resources`] makes for a camera whose physical
/// viewport is `viewport`, with AO texels of `texel` bytes: the blur's intermediate (while
/// the blur runs), the AO texture of a viewport off the target's origin, and the
/// half-resolution grid's depth, normals and AO (`Half` and `Dual`).
pub(crate) fn texture_bytes(
    settings: &MultiLayerSsao,
    debug_view: AoDebugView,
    viewport: URect,
    texel: u64,
) -> u64 {
    let pixels = |size: UVec2| size.x as u64 * size.y as u64;
    let size = viewport.size();
    let blur = if settings.blurs(debug_view) {
        pixels(size) * texel
    } else {
        0
    };
    let offset_ao = if viewport.min != UVec2::ZERO {
        pixels(viewport.max) * texel
    } else {
        0
    };
    let half = match settings.resolution {
        AoResolution::Full => 0,
        AoResolution::Half | AoResolution::Dual { .. } => {
            let half_texel = texel_bytes(HALF_DEPTH_FORMAT) + texel_bytes(HALF_NORMAL_FORMAT);
            pixels(half_size(size)) * (half_texel + texel)
        }
    };
    blur + offset_ao + half
}
