//! Per-camera GPU resources shared by the stages: the settings uniform and the blur's
//! intermediate texture.

use bevy::{
    prelude::*,
    render::{
        Render, RenderSystems,
        camera::ExtractedCamera,
        render_resource::{
            Buffer, BufferDescriptor, BufferUsages, DynamicUniformBuffer, ShaderType,
            TextureDescriptor, TextureDimension, TextureFormat, TextureUsages, TextureView,
            TextureViewDescriptor, TextureViewDimension,
        },
        renderer::{RenderAdapter, RenderDevice, RenderQueue},
        texture::{CachedTexture, TextureCache},
        view::ExtractedView,
    },
};

use bevy::{
    ecs::system::SystemParam,
    render::{
        render_resource::{BindingResource, PipelineCache},
        view::ViewUniforms,
    },
};

use crate::extract::SsaoView;

/// The format of the AO textures: that of Bevy's SSAO texture, which our last stage
/// writes. Bevy picks `R16Float` where the adapter can store to it, else `R32Float`
/// (`bevy_pbr/src/ssao/mod.rs`); we make the same choice and check it at bind time.
#[derive(Resource, Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct AoFormat(pub TextureFormat);

impl AoFormat {
    /// The shader def that selects the storage format in our WGSL.
    pub fn shader_defs(self) -> Vec<bevy::shader::ShaderDefVal> {
        if self.0 == TextureFormat::R16Float {
            vec!["AO_FORMAT_R16FLOAT".into()]
        } else {
            Vec::new()
        }
    }
}

/// Bevy's SSAO needs 5 storage textures per stage and its plugin does not load otherwise;
/// without it there is no texture to hand our AO over in.
pub(crate) fn gpu_is_supported(world: &World) -> bool {
    let limit = world
        .resource::<RenderDevice>()
        .limits()
        .max_storage_textures_per_shader_stage;
    if limit < 5 {
        warn!(
            "MultiLayerSsaoPlugin not loaded: the GPU allows {limit} storage textures per shader stage, Bevy's SSAO hand-off needs 5."
        );
        return false;
    }
    true
}

/// Sets up the per-camera resources; returns the AO format for the main world.
pub(crate) fn finish(render_app: &mut SubApp) -> crate::SsaoTextureFormat {
    let adapter = render_app.world().resource::<RenderAdapter>();
    let format = if adapter
        .get_texture_format_features(TextureFormat::R16Float)
        .allowed_usages
        .contains(TextureUsages::STORAGE_BINDING)
    {
        TextureFormat::R16Float
    } else {
        TextureFormat::R32Float
    };
    render_app
        .insert_resource(AoFormat(format))
        .init_resource::<SsaoUniforms>()
        .configure_sets(
            Render,
            StageBindGroupSystems
                .in_set(RenderSystems::PrepareBindGroups)
                .after(hand_off_ao_texture),
        )
        .add_systems(
            Render,
            (
                prepare_ssao_view_resources.in_set(RenderSystems::PrepareResources),
                hand_off_ao_texture
                    .in_set(RenderSystems::PrepareBindGroups)
                    .before(bevy::pbr::prepare_mesh_view_bind_groups),
            ),
        );
    if format == TextureFormat::R16Float {
        crate::SsaoTextureFormat::R16Float
    } else {
        crate::SsaoTextureFormat::R32Float
    }
}

/// Where every stage prepares its bind groups: after the AO texture is in place
/// ([`hand_off_ao_texture`]), so all of them bind the one Bevy's PBR reads.
#[derive(bevy::ecs::schedule::SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) struct StageBindGroupSystems;

/// The settings as the shaders see them (`SsaoUniform` in `common.wgsl`).
#[derive(ShaderType, Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct SsaoUniform {
    pub radius: f32,
    pub inv_radius_squared: f32,
    pub falloff: f32,
    pub sin_angle_bias: f32,
    pub cos_angle_bias: f32,
    pub intensity: f32,
    pub power: f32,
    pub directions: u32,
    pub steps: u32,
    pub blur_radius: i32,
    pub blur_sharpness: f32,
    pub blur_inv_two_sigma_squared: f32,
    pub size: UVec2,
    pub origin: UVec2,
    pub pixels_per_unit: f32,
    pub max_footprint_px: f32,
    pub debug_flags: u32,
    pub half_size: UVec2,
    pub refine_threshold: f32,
    pub refine_window_radius: i32,
    pub layer_count: u32,
    pub border: u32,
    pub debug_layer: u32,
    pub layer_separation: f32,
    pub thickness: f32,
}

/// [`SsaoUniform::debug_flags`]: write the farthest sample's distance instead of the AO.
pub(crate) const DEBUG_SAMPLE_REACH: u32 = 1;
/// [`SsaoUniform::debug_flags`]: write the refinement mask instead of the AO.
pub(crate) const DEBUG_REFINEMENT_MASK: u32 = 2;
/// [`SsaoUniform::debug_flags`]: write depth layer `debug_layer` instead of the AO.
pub(crate) const DEBUG_DEPTH_LAYER: u32 = 4;
/// [`SsaoUniform::debug_flags`]: write the enlarged frustum's first layer instead of the AO.
pub(crate) const DEBUG_BORDER: u32 = 8;

/// The half-resolution grid of a `size` viewport: one texel per 2×2 pixels, rounded up.
pub(crate) fn half_size(size: UVec2) -> UVec2 {
    (size + UVec2::ONE) / 2
}

impl SsaoUniform {
    /// Builds the uniform for a camera whose physical viewport covers `size` pixels from
    /// `origin` (in render target pixels) and whose projection is `clip_from_view`, from
    /// already clamped settings; `border` is the layers' border in pixels (0 without
    /// layers).
    pub fn new(
        settings: &crate::MultiLayerSsao,
        size: UVec2,
        origin: UVec2,
        clip_from_view: &Mat4,
        border: u32,
    ) -> Self {
        let radius = settings.radius;
        let sigma = (settings.blur_radius as f32 + 1.0) * 0.5;
        let (sin_bias, cos_bias) = settings.angle_bias.sin_cos();
        Self {
            radius,
            inv_radius_squared: 1.0 / (radius * radius),
            falloff: settings.falloff,
            sin_angle_bias: sin_bias,
            cos_angle_bias: cos_bias,
            intensity: settings.intensity,
            power: settings.power,
            directions: settings.directions,
            steps: settings.steps,
            blur_radius: settings.blur_radius as i32,
            blur_sharpness: settings.blur_sharpness,
            blur_inv_two_sigma_squared: 1.0 / (2.0 * sigma * sigma),
            size,
            origin,
            pixels_per_unit: pixels_per_unit(size, clip_from_view),
            max_footprint_px: settings
                .max_footprint
                .map_or(f32::MAX, |fraction| fraction * size.x as f32),
            debug_flags: match settings.debug_view {
                crate::SsaoDebugView::SampleReach => DEBUG_SAMPLE_REACH,
                crate::SsaoDebugView::RefinementMask => DEBUG_REFINEMENT_MASK,
                crate::SsaoDebugView::DepthLayer(_) => DEBUG_DEPTH_LAYER,
                crate::SsaoDebugView::Border => DEBUG_BORDER,
                _ => 0,
            },
            half_size: half_size(size),
            refine_threshold: match settings.resolution {
                crate::SsaoResolution::Dual { threshold, .. } => threshold,
                _ => 1.0,
            },
            refine_window_radius: match settings.resolution {
                crate::SsaoResolution::Dual { window, .. } => window.radius(),
                _ => 1,
            },
            layer_count: settings.layers,
            border,
            debug_layer: match settings.debug_view {
                crate::SsaoDebugView::DepthLayer(k) => k,
                _ => 0,
            },
            layer_separation: settings.layer_separation,
            thickness: settings.thickness,
        }
    }
}

/// Pixels covered by one world unit at clip `w = 1`: `0.5 · height · clip_from_view[1][1]`.
///
/// Divided by a point's clip `w` (its view depth for perspective, 1 for orthographic) it
/// projects the world-space radius to pixels.
pub(crate) fn pixels_per_unit(size: UVec2, clip_from_view: &Mat4) -> f32 {
    0.5 * size.y as f32 * clip_from_view.y_axis.y.abs()
}

/// All cameras' [`SsaoUniform`]s, in one dynamic uniform buffer.
#[derive(Resource, Default)]
pub(crate) struct SsaoUniforms(pub DynamicUniformBuffer<SsaoUniform>);

/// Per-camera resources: where its uniform is, and the textures its settings need.
#[derive(Component)]
pub(crate) struct SsaoViewResources {
    /// The physical viewport's size in pixels.
    pub size: UVec2,
    /// The physical viewport's top-left corner in render target pixels.
    pub origin: UVec2,
    pub uniform_offset: u32,
    /// Intermediate of the separable blur, viewport-sized and addressed from the
    /// viewport's corner; only with `blur_radius > 0`.
    pub blur_intermediate: Option<CachedTexture>,
    /// The AO texture handed to Bevy's PBR when the viewport does not start at the
    /// target's origin (see [`hand_off_ao_texture`]); sized `origin + size`.
    pub offset_ao_texture: Option<CachedTexture>,
    /// The half-resolution grid's textures, in `Half` and `Dual` resolution.
    pub half: Option<HalfResolutionTextures>,
    /// The depth layers, when the settings ask for more than one layer or a border.
    pub layers: Option<LayerTextures>,
}

/// A camera's depth layers: `count` layers of `(size + 2 · border)` pixels, viewport
/// pixel `i` at layer pixel `i + border`.
pub(crate) struct LayerTextures {
    /// Pixels past each side of the viewport (even).
    pub border: u32,
    /// Number of layers.
    pub count: u32,
    /// One 2D view per layer of the `Depth32Float` layer texture: the peel's depth attachments and previous-layer reads.
    pub layer_views: Vec<TextureView>,
    /// All layers as one 2D array view, for the AO stage.
    pub array_view: TextureView,
    /// The layers on the half-resolution grid (`Half` and `Dual`) as one 2D array view:
    /// `R32Float`, `ceil(size / 2) + border` texels per layer, negative for back faces
    /// when there is [`facing`](Self::facing).
    pub half_array_view: Option<TextureView>,
    /// Which way each layer texel's surface faces, for the estimators that need it
    /// (more than one layer only).
    pub facing: Option<LayerFacing>,
}

/// The facing of every layer texel: `R8Uint`, 1 for a front face, 0 for a back face (or
/// nothing), the same size and layer count as the depth layers.
pub(crate) struct LayerFacing {
    /// One 2D view per layer: the peel's colour attachments.
    pub layer_views: Vec<TextureView>,
    /// All layers as one 2D array view, for the downsample and AO stages.
    pub array_view: TextureView,
}

/// The half-resolution grid of a camera: the depth and normal-prepass values of one
/// pixel in each 2×2, and the AO computed there.
pub(crate) struct HalfResolutionTextures {
    pub depth: CachedTexture,
    pub normal: CachedTexture,
    pub ao: CachedTexture,
}

/// The dual-resolution refine list of a camera: a 16-byte header (the indirect dispatch's
/// workgroup counts, then the pixel count) and one packed pixel per viewport pixel.
/// Kept across frames and rebuilt when the viewport's pixel count changes.
#[derive(Component)]
pub(crate) struct RefineList {
    pub pixels: u32,
    pub buffer: Buffer,
    /// Where the refined pixel count comes back to the CPU.
    pub readback: crate::refined_fraction::CountReadback,
}

/// Labels of the per-camera GPU resources this plugin creates.
pub(crate) const HALF_DEPTH_LABEL: &str = "multilayer_ssao_half_depth";
pub(crate) const HALF_NORMAL_LABEL: &str = "multilayer_ssao_half_normal";
pub(crate) const HALF_AO_LABEL: &str = "multilayer_ssao_half_ao";
pub(crate) const REFINE_LIST_LABEL: &str = "multilayer_ssao_refine_list";

/// The label of the depth layers.
pub(crate) const LAYERS_LABEL: &str = "multilayer_ssao_depth_layers";
/// The label of the depth layers' facing.
pub(crate) const LAYER_FACING_LABEL: &str = "multilayer_ssao_layer_facing";
/// The label of the depth layers on the half-resolution grid.
pub(crate) const HALF_LAYERS_LABEL: &str = "multilayer_ssao_half_depth_layers";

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
    texture_cache.get(
        device,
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
        },
    )
}

/// The layers' border for a `size` viewport: the settings' (see
/// [`MultiLayerSsao::border`](crate::MultiLayerSsao::border)), reduced so a layer fits
/// the GPU's largest 2D texture. `None` when the settings need no layers.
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

/// The depth layers of a `size` viewport with `border` pixels and `count` layers, their
/// half-resolution copy when `half`, and their facing when `facing`.
fn layer_textures(
    texture_cache: &mut TextureCache,
    device: &RenderDevice,
    size: UVec2,
    border: u32,
    count: u32,
    half: bool,
    facing: bool,
) -> LayerTextures {
    let layer_size = size + UVec2::splat(2 * border);
    let extent = |size: UVec2| bevy::render::render_resource::Extent3d {
        width: size.x,
        height: size.y,
        depth_or_array_layers: count,
    };
    let depth = texture_cache.get(
        device,
        TextureDescriptor {
            label: Some(LAYERS_LABEL),
            size: extent(layer_size),
            mip_level_count: 1,
            sample_count: 1,
            dimension: TextureDimension::D2,
            format: TextureFormat::Depth32Float,
            usage: TextureUsages::RENDER_ATTACHMENT | TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        },
    );
    let array_view = |texture: &CachedTexture| {
        texture.texture.create_view(&TextureViewDescriptor {
            dimension: Some(TextureViewDimension::D2Array),
            array_layer_count: Some(count),
            ..default()
        })
    };
    let layer_views = |texture: &CachedTexture| {
        (0..count)
            .map(|layer| {
                texture.texture.create_view(&TextureViewDescriptor {
                    dimension: Some(TextureViewDimension::D2),
                    base_array_layer: layer,
                    array_layer_count: Some(1),
                    ..default()
                })
            })
            .collect()
    };
    let facing = facing.then(|| {
        let texture = texture_cache.get(
            device,
            TextureDescriptor {
                label: Some(LAYER_FACING_LABEL),
                size: extent(layer_size),
                mip_level_count: 1,
                sample_count: 1,
                dimension: TextureDimension::D2,
                format: TextureFormat::R8Uint,
                usage: TextureUsages::RENDER_ATTACHMENT | TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            },
        );
        LayerFacing {
            layer_views: layer_views(&texture),
            array_view: array_view(&texture),
        }
    });
    let half = half.then(|| {
        texture_cache.get(
            device,
            TextureDescriptor {
                label: Some(HALF_LAYERS_LABEL),
                size: extent(half_size(size) + UVec2::splat(border)),
                mip_level_count: 1,
                sample_count: 1,
                dimension: TextureDimension::D2,
                format: TextureFormat::R32Float,
                usage: TextureUsages::STORAGE_BINDING | TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            },
        )
    });
    LayerTextures {
        border,
        count,
        array_view: array_view(&depth),
        half_array_view: half.as_ref().map(array_view),
        layer_views: layer_views(&depth),
        facing,
    }
}

fn prepare_ssao_view_resources(
    mut commands: Commands,
    device: Res<RenderDevice>,
    queue: Res<RenderQueue>,
    format: Res<AoFormat>,
    mut uniforms: ResMut<SsaoUniforms>,
    mut texture_cache: ResMut<TextureCache>,
    views: Query<(
        Entity,
        &SsaoView,
        &ExtractedCamera,
        &ExtractedView,
        Option<&RefineList>,
    )>,
) {
    uniforms.0.clear();
    for (entity, view, camera, extracted_view, refine_list) in &views {
        let Some(size) = camera.physical_viewport_size.filter(|s| s.x > 0 && s.y > 0) else {
            // Last frame's resources would point into this frame's uniform buffer at an
            // offset it may no longer have: drop them, and the stages skip the camera.
            commands
                .entity(entity)
                .remove::<(SsaoViewResources, RefineList)>();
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
        let uniform = SsaoUniform::new(
            &view.settings,
            size,
            origin,
            &extracted_view.clip_from_view,
            border.unwrap_or(0),
        );
        let uniform_offset = uniforms.0.push(&uniform);
        let blur_intermediate = view.settings.blurs().then(|| {
            storage_texture(
                &mut texture_cache,
                &device,
                BLUR_INTERMEDIATE_LABEL,
                size,
                format.0,
            )
        });
        let offset_ao_texture = (origin != UVec2::ZERO).then(|| {
            storage_texture(
                &mut texture_cache,
                &device,
                OFFSET_AO_TEXTURE_LABEL,
                origin + size,
                format.0,
            )
        });
        let resolution = view.settings.resolution;
        let half = (resolution != crate::SsaoResolution::Full).then(|| {
            let half = half_size(size);
            let mut texture =
                |label, format| storage_texture(&mut texture_cache, &device, label, half, format);
            HalfResolutionTextures {
                depth: texture(HALF_DEPTH_LABEL, TextureFormat::R32Float),
                normal: texture(HALF_NORMAL_LABEL, TextureFormat::Rgba16Float),
                ao: texture(HALF_AO_LABEL, format.0),
            }
        });
        let layers = border.map(|border| {
            layer_textures(
                &mut texture_cache,
                &device,
                size,
                border,
                view.settings.layers,
                half.is_some(),
                crate::peel::records_facing(&view.settings),
            )
        });
        let mut entity_commands = commands.entity(entity);
        if matches!(resolution, crate::SsaoResolution::Dual { .. }) {
            let pixels = size.x * size.y;
            let buffer = match refine_list {
                Some(list) if list.pixels == pixels => list.buffer.clone(),
                _ => {
                    let buffer = device.create_buffer(&BufferDescriptor {
                        label: Some(REFINE_LIST_LABEL),
                        size: 16 + 4 * pixels as u64,
                        usage: BufferUsages::STORAGE
                            | BufferUsages::INDIRECT
                            | BufferUsages::COPY_DST
                            | BufferUsages::COPY_SRC,
                        mapped_at_creation: false,
                    });
                    entity_commands.insert(RefineList {
                        pixels,
                        buffer: buffer.clone(),
                        readback: crate::refined_fraction::CountReadback::new(&device),
                    });
                    buffer
                }
            };
            // No workgroups and no pixels yet; the upsample stage appends.
            let header: [u32; 4] = [0, 1, 1, 0];
            queue.write_buffer(&buffer, 0, &header.map(u32::to_le_bytes).concat());
        } else if refine_list.is_some() {
            entity_commands.remove::<RefineList>();
        }
        entity_commands.insert(SsaoViewResources {
            size,
            origin,
            uniform_offset,
            blur_intermediate,
            offset_ao_texture,
            half,
            layers,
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
/// `origin + size`, put in place of Bevy's before the mesh view bind groups are built.
/// Runs before every stage's bind group preparation.
pub(crate) fn hand_off_ao_texture(
    mut views: Query<(
        &SsaoViewResources,
        &mut bevy::pbr::ScreenSpaceAmbientOcclusionResources,
    )>,
) {
    for (resources, mut ssao_resources) in &mut views {
        if let Some(texture) = &resources.offset_ao_texture {
            ssao_resources.screen_space_ambient_occlusion_texture = texture.clone();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_projects_to_pixels_for_perspective_and_orthographic() {
        let size = UVec2::new(320, 180);
        // 90° vertical field of view: the view spans ±1 at depth 1, i.e. 90 px per unit.
        let perspective =
            Mat4::perspective_infinite_reverse_rh(core::f32::consts::FRAC_PI_2, 16.0 / 9.0, 0.1);
        assert!((pixels_per_unit(size, &perspective) - 90.0).abs() < 1e-3);
        // An orthographic view 10 units tall: 18 px per unit.
        let orthographic = Mat4::orthographic_rh(-8.0, 8.0, -5.0, 5.0, 0.0, 100.0);
        assert!((pixels_per_unit(size, &orthographic) - 18.0).abs() < 1e-3);
    }

    #[test]
    fn uniform_of_a_preset_is_finite() {
        let u = SsaoUniform::new(
            &crate::MultiLayerSsao::default(),
            UVec2::new(8, 8),
            UVec2::ZERO,
            &Mat4::perspective_infinite_reverse_rh(1.0, 1.0, 0.1),
            0,
        );
        assert!(u.inv_radius_squared.is_finite() && u.blur_inv_two_sigma_squared.is_finite());
        assert!((u.sin_angle_bias.powi(2) + u.cos_angle_bias.powi(2) - 1.0).abs() < 1e-6);
    }
}

/// What every stage's bind group preparation needs: the device, the pipeline cache, the
/// AO format and the two per-view uniform buffers.
#[derive(SystemParam)]
pub(crate) struct StageBindings<'w> {
    pub device: Res<'w, RenderDevice>,
    pub pipeline_cache: Res<'w, PipelineCache>,
    pub format: Res<'w, AoFormat>,
    view_uniforms: Res<'w, ViewUniforms>,
    ssao_uniforms: Res<'w, SsaoUniforms>,
}

impl StageBindings<'_> {
    /// The view and settings uniform bindings, once both buffers exist.
    pub fn uniforms(&self) -> Option<(BindingResource<'_>, BindingResource<'_>)> {
        Some((
            self.view_uniforms.uniforms.binding()?,
            self.ssao_uniforms.0.binding()?,
        ))
    }
}
