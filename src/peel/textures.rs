//! Makes the peel's per-camera textures ([`LayerTextures`], defined with the other
//! contracts in `view_contracts.rs`): the depth layers, which way each layer texel's
//! surface faces, and the layers on the half-resolution grid, made every frame for each
//! camera whose settings need layers; and counts their bytes ([`layer_bytes`]).

use bevy::{
    prelude::*,
    render::{
        camera::ExtractedCamera,
        render_resource::{
            TextureDescriptor, TextureDimension, TextureFormat, TextureUsages,
            TextureViewDescriptor, TextureViewDimension,
        },
        renderer::RenderDevice,
        texture::{CachedTexture, TextureCache},
        view::ExtractedView,
    },
};

use super::{phase::PeelPhaseKinds, records_facing};
use crate::{
    AoResolution,
    compute::texel_bytes,
    uniform::half_size,
    view_contracts::{AoView, LayerFacing, LayerList, LayerTextures, ReachBuffers},
    view_resources::{layer_border, viewport_size},
};

/// The format of the depth layers, the peel's depth attachments.
pub(crate) const LAYER_FORMAT: TextureFormat = TextureFormat::Depth32Float;
/// The format of the layers on the half-resolution grid, which the downsample stage
/// writes (negative for back faces).
pub(crate) const HALF_LAYER_FORMAT: TextureFormat = TextureFormat::R32Float;

/// The label of the depth layers.
pub(crate) const LAYERS_LABEL: &str = "multilayer_ssao_depth_layers";
/// The label of the depth layers' facing.
pub(crate) const LAYER_FACING_LABEL: &str = "multilayer_ssao_layer_facing";
/// The label of the depth layers on the half-resolution grid.
pub(crate) const HALF_LAYERS_LABEL: &str = "multilayer_ssao_half_depth_layers";

/// Gives every camera whose settings need layers its [`LayerTextures`] for this frame, and
/// takes them from the others. It serves the cameras
/// [`AoViewResources`](crate::view_resources::AoViewResources) are made for, on the same
/// condition ([`viewport_size`]), so a camera has layers only while it has those.
pub(super) fn prepare_layer_textures(
    mut commands: Commands,
    device: Res<RenderDevice>,
    mut texture_cache: ResMut<TextureCache>,
    kinds: Res<PeelPhaseKinds>,
    views: Query<(
        Entity,
        &AoView,
        &ExtractedCamera,
        &ExtractedView,
        Option<&LayerTextures>,
    )>,
) {
    for (entity, view, camera, extracted_view, previous) in &views {
        let layers = viewport_size(camera).and_then(|size| {
            let border = layer_border(
                &view.settings,
                size,
                device.limits().max_texture_dimension_2d,
            )?;
            let mut layers = layer_textures(
                &mut texture_cache,
                &device,
                size,
                border,
                view.settings.layers.count,
                view.settings.resolution != AoResolution::Full,
                records_facing(&view.settings),
            );
            // As the phase was specialized: its items fill the list, or peel.
            let single_pass = kinds
                .0
                .get(&extracted_view.retained_view_entity)
                .is_some_and(|kind| kind.single_pass);
            layers.list = single_pass.then(|| {
                LayerList::reuse_or_create(
                    previous.and_then(|layers| layers.list.as_ref()),
                    &device,
                    size + UVec2::splat(2 * border),
                    view.settings.layers.count,
                )
            });
            layers.reach = view.settings.layers.skip_unreachable.then(|| {
                ReachBuffers::reuse_or_create(
                    previous.and_then(|layers| layers.reach.as_ref()),
                    &device,
                    size + UVec2::splat(2 * border),
                )
            });
            Some(layers)
        });
        if let Some(layers) = layers {
            commands.entity(entity).insert(layers);
        } else {
            commands.entity(entity).remove::<LayerTextures>();
        }
    }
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
            format: LAYER_FORMAT,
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
                format: super::pipeline::FACING_FORMAT,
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
                format: HALF_LAYER_FORMAT,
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
        list: None,
        reach: None,
    }
}

/// Bytes of what [`prepare_layer_textures`] makes for a `size` viewport (0 where the
/// settings render no layers): per layer, the depth layer of `size + 2 · border` pixels,
/// its copy on the half-resolution grid (`Half` and `Dual`), the facing where it is
/// recorded and the single-pass list where it is asked for;
/// and the reach bounds. A border the GPU's largest texture cannot hold is counted in full.
pub(crate) fn layer_bytes(settings: &crate::MultiLayerSsao, size: UVec2) -> u64 {
    if !settings.peels(size.x) {
        return 0;
    }
    let pixels = |size: UVec2| size.x as u64 * size.y as u64;
    let border = UVec2::splat(settings.border_pixels(size.x));
    let layer_size = size + 2 * border;
    let full = pixels(layer_size);
    let half_grid = match settings.resolution {
        AoResolution::Full => 0,
        _ => pixels(half_size(size) + border),
    };
    let facing = if records_facing(settings) {
        full * texel_bytes(super::pipeline::FACING_FORMAT)
    } else {
        0
    };
    // Where the GPU cannot capture in one pass, the layers are peeled without the list.
    let list = match settings.layers.capture {
        crate::LayerCapture::SinglePass if settings.layers.count > 1 => {
            super::single_pass::list_bytes(layer_size, 1)
        }
        _ => 0,
    };
    let reach = if settings.layers.skip_unreachable {
        crate::reach::bounds_bytes(layer_size)
    } else {
        0
    };
    let depth = full * texel_bytes(LAYER_FORMAT) + half_grid * texel_bytes(HALF_LAYER_FORMAT);
    settings.layers.count as u64 * (depth + facing + list) + reach
}
