//! The HBAO stage: horizon-based ambient occlusion from the depth and normal prepasses.
//!
//! Normals come from Bevy's normal prepass (world space, turned to view space in the
//! shader), not from depth derivatives: they are exact at depth edges and cost one fetch.
//! The stage writes raw AO into the texture Bevy's PBR samples; the `blur`
//! stage then filters it in place.

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::{prepass::ViewPrepassTextures, schedule::Core3d},
    pbr::ScreenSpaceAmbientOcclusionResources,
    prelude::*,
    render::{
        GpuResourceAppExt, Render,
        render_resource::{
            binding_types::{
                storage_buffer_read_only_sized, texture_2d, texture_2d_array, texture_depth_2d,
                texture_storage_2d, uniform_buffer,
            },
            *,
        },
        renderer::{RenderContext, ViewQuery},
        view::{ViewUniform, ViewUniformOffset},
    },
};

use crate::{
    compute::{ComputeDispatch, Workgroups, compute_layout_with, record_timed, sequential_entries},
    diagnostics::{HBAO_SPAN, REFINE_SPAN},
    prepare::{AoFormat, RefineList, SsaoUniform, SsaoViewResources, StageBindings, half_size},
};

pub(crate) fn build(app: &mut App) {
    embedded_asset!(app, "hbao.wgsl");
}

pub(crate) fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<HbaoPipeline>()
        .add_systems(
            Render,
            prepare_hbao_bind_groups.in_set(crate::prepare::StageBindGroupSystems),
        )
        .add_systems(
            Core3d,
            (
                hbao.in_set(crate::MultiLayerSsaoSystems::Hbao),
                hbao_refine.in_set(crate::MultiLayerSsaoSystems::Refine),
            ),
        );
}

/// The HBAO compute pipelines: on every pixel, on the half-resolution grid, and on the
/// pixels of the dual-resolution refine list; each from the prepass depth alone, or
/// from the depth layers too (shader def `MULTI_LAYER`).
#[derive(Resource)]
pub(crate) struct HbaoPipeline {
    variants: [HbaoVariant; 6],
}

/// One HBAO pipeline and its bind group layout.
struct HbaoVariant {
    layout: BindGroupLayoutDescriptor,
    pipeline: CachedComputePipelineId,
}

/// Where the AO is computed, the index into [`HbaoPipeline::variants`] without layers
/// (with layers, add [`MULTI_LAYER_VARIANTS`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum HbaoGrid {
    Full = 0,
    Half = 1,
    Refine = 2,
}

const MULTI_LAYER_VARIANTS: usize = 3;
/// The binding of the refine list.
const REFINE_LIST_BINDING: u32 = 5;
/// The binding of the depth layers (`MULTI_LAYER`).
const LAYERS_BINDING: u32 = 6;

impl HbaoPipeline {
    fn variant(&self, grid: HbaoGrid, multi_layer: bool) -> &HbaoVariant {
        &self.variants[grid as usize + if multi_layer { MULTI_LAYER_VARIANTS } else { 0 }]
    }
}

impl FromWorld for HbaoPipeline {
    fn from_world(world: &mut World) -> Self {
        let format = *world.resource::<AoFormat>();
        let float = || texture_2d(TextureSampleType::Float { filterable: false });
        let output = texture_storage_2d(format.0, StorageTextureAccess::WriteOnly);
        let view = uniform_buffer::<ViewUniform>(true);
        let settings = uniform_buffer::<SsaoUniform>(true);
        let full_entries = [view, settings, texture_depth_2d(), float(), output];
        let half_entries = [view, settings, float(), float(), output];
        let list = (
            REFINE_LIST_BINDING,
            storage_buffer_read_only_sized(false, None),
        );
        let depth_layers = (LAYERS_BINDING, texture_2d_array(TextureSampleType::Depth));
        let half_layers = (
            LAYERS_BINDING,
            texture_2d_array(TextureSampleType::Float { filterable: false }),
        );
        let cache = world.resource::<PipelineCache>();
        let shader = load_embedded_asset!(world, "hbao.wgsl");
        let variant = |label: &'static str,
                       entries: &[BindGroupLayoutEntryBuilder],
                       extra: &[(u32, BindGroupLayoutEntryBuilder)],
                       grid: HbaoGrid,
                       multi_layer: bool| {
            let layout = compute_layout_with(label, entries, extra);
            let mut shader_defs = format.shader_defs();
            if grid == HbaoGrid::Half {
                shader_defs.push("HALF_RESOLUTION".into());
            }
            if multi_layer {
                shader_defs.push("MULTI_LAYER".into());
            }
            let pipeline = cache.queue_compute_pipeline(ComputePipelineDescriptor {
                label: Some(label.into()),
                layout: vec![layout.clone()],
                shader: shader.clone(),
                shader_defs,
                entry_point: Some(
                    if grid == HbaoGrid::Refine {
                        "hbao_refine"
                    } else {
                        "hbao"
                    }
                    .into(),
                ),
                ..default()
            });
            HbaoVariant { layout, pipeline }
        };
        Self {
            variants: [
                variant(
                    "multilayer_ssao_hbao",
                    &full_entries,
                    &[],
                    HbaoGrid::Full,
                    false,
                ),
                variant(
                    "multilayer_ssao_hbao_half",
                    &half_entries,
                    &[],
                    HbaoGrid::Half,
                    false,
                ),
                variant(
                    "multilayer_ssao_hbao_refine",
                    &full_entries,
                    &[list],
                    HbaoGrid::Refine,
                    false,
                ),
                variant(
                    "multilayer_ssao_hbao_layers",
                    &full_entries,
                    &[depth_layers],
                    HbaoGrid::Full,
                    true,
                ),
                variant(
                    "multilayer_ssao_hbao_half_layers",
                    &half_entries,
                    &[half_layers],
                    HbaoGrid::Half,
                    true,
                ),
                variant(
                    "multilayer_ssao_hbao_refine_layers",
                    &full_entries,
                    &[list, depth_layers],
                    HbaoGrid::Refine,
                    true,
                ),
            ],
        }
    }
}

/// The bind group of a camera's HBAO stage, and the pipeline it is for.
#[derive(Component)]
pub(crate) struct HbaoBindGroup {
    bind_group: BindGroup,
    half: bool,
    multi_layer: bool,
}

/// The bind group of a camera's dual-resolution refinement, and whether it reads the
/// depth layers.
#[derive(Component)]
pub(crate) struct RefineBindGroup {
    bind_group: BindGroup,
    multi_layer: bool,
}

/// Logs once if Bevy's AO texture is not in the format our pipelines were built for.
pub(crate) fn output_view_if_compatible(
    resources: &ScreenSpaceAmbientOcclusionResources,
    format: AoFormat,
) -> Option<&TextureView> {
    let texture = &resources.screen_space_ambient_occlusion_texture;
    if texture.texture.format() == format.0 {
        Some(&texture.default_view)
    } else {
        bevy::log::error_once!(
            "Bevy's SSAO texture is {:?}, MultiLayerSsao expected {:?}: ambient occlusion is skipped.",
            texture.texture.format(),
            format.0
        );
        None
    }
}

/// What a view's HBAO bind groups are made of.
type HbaoViewQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static SsaoViewResources,
        &'static ViewPrepassTextures,
        &'static ScreenSpaceAmbientOcclusionResources,
        Option<&'static RefineList>,
        Has<crate::peel::LayersWritten>,
    ),
>;

/// `entries`, and the depth layers when there are any.
fn with_layers<'a>(
    mut entries: Vec<BindGroupEntry<'a>>,
    layers: Option<&'a TextureView>,
) -> Vec<BindGroupEntry<'a>> {
    if let Some(view) = layers {
        entries.push(BindGroupEntry {
            binding: LAYERS_BINDING,
            resource: view.into_binding(),
        });
    }
    entries
}

pub(crate) fn prepare_hbao_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    pipeline: Res<HbaoPipeline>,
    views: HbaoViewQuery,
) {
    let Some((view_binding, ssao_binding)) = bindings.uniforms() else {
        return;
    };
    let create = |label, grid, multi_layer, entries: &[BindGroupEntry]| {
        let layout = &pipeline.variant(grid, multi_layer).layout;
        bindings.device.create_bind_group(
            label,
            &bindings.pipeline_cache.get_bind_group_layout(layout),
            entries,
        )
    };
    for (entity, resources, prepass, ssao_resources, refine_list, layers_written) in &views {
        let mut entity_commands = commands.entity(entity);
        let (Some(depth), Some(normal), Some(output)) = (
            prepass.depth_view(),
            prepass.normal_view(),
            output_view_if_compatible(ssao_resources, *bindings.format),
        ) else {
            entity_commands.remove::<(HbaoBindGroup, RefineBindGroup)>();
            continue;
        };
        // Layers not written in full this frame would be stale: use the prepass alone.
        let layers = resources.layers.as_ref().filter(|_| layers_written);
        let multi_layer = layers.is_some();
        let full = sequential_entries([
            view_binding.clone(),
            ssao_binding.clone(),
            depth.into_binding(),
            normal.into_binding(),
            output.into_binding(),
        ]);
        let bind_group = match &resources.half {
            Some(half) => create(
                "multilayer_ssao_hbao_half_bind_group",
                HbaoGrid::Half,
                multi_layer,
                &with_layers(
                    sequential_entries([
                        view_binding.clone(),
                        ssao_binding.clone(),
                        half.depth.default_view.into_binding(),
                        half.normal.default_view.into_binding(),
                        half.ao.default_view.into_binding(),
                    ]),
                    layers.and_then(|layers| layers.half_array_view.as_ref()),
                ),
            ),
            None => create(
                "multilayer_ssao_hbao_bind_group",
                HbaoGrid::Full,
                multi_layer,
                &with_layers(full.clone(), layers.map(|layers| &layers.array_view)),
            ),
        };
        entity_commands.insert(HbaoBindGroup {
            bind_group,
            half: resources.half.is_some(),
            multi_layer,
        });
        match refine_list {
            Some(list) => {
                // The full-resolution bindings, the list, and the layers.
                let mut entries = full;
                entries.push(BindGroupEntry {
                    binding: REFINE_LIST_BINDING,
                    resource: list.buffer.as_entire_binding(),
                });
                let bind_group = create(
                    "multilayer_ssao_hbao_refine_bind_group",
                    HbaoGrid::Refine,
                    multi_layer,
                    &with_layers(entries, layers.map(|layers| &layers.array_view)),
                );
                entity_commands.insert(RefineBindGroup {
                    bind_group,
                    multi_layer,
                });
            }
            None => {
                entity_commands.remove::<RefineBindGroup>();
            }
        }
    }
}

/// The `Core3d` system of the HBAO stage. Runs after the prepass and before the main pass,
/// on every pixel or on the half-resolution grid.
pub(crate) fn hbao(
    view: ViewQuery<(&ViewUniformOffset, &SsaoViewResources, &HbaoBindGroup)>,
    pipeline: Res<HbaoPipeline>,
    pipeline_cache: Res<PipelineCache>,
    mut ctx: RenderContext,
) {
    let (view_offset, resources, bind_group) = view.into_inner();
    let (grid, size) = if bind_group.half {
        (HbaoGrid::Half, half_size(resources.size))
    } else {
        (HbaoGrid::Full, resources.size)
    };
    let id = pipeline.variant(grid, bind_group.multi_layer).pipeline;
    let Some(compute_pipeline) = pipeline_cache.get_compute_pipeline(id) else {
        return;
    };
    record_timed(
        &mut ctx,
        HBAO_SPAN,
        &[ComputeDispatch {
            label: "multilayer_ssao_hbao",
            pipeline: compute_pipeline,
            bind_group: &bind_group.bind_group,
            offsets: &[view_offset.offset, resources.uniform_offset],
            workgroups: Workgroups::Covering(size),
        }],
    );
}

/// The `Core3d` system of the dual-resolution refinement: full-resolution HBAO on the
/// pixels the upsample stage listed, dispatched indirectly so its cost follows their
/// number. Runs after the upsample stage and before the blur.
pub(crate) fn hbao_refine(
    view: ViewQuery<(
        &ViewUniformOffset,
        &SsaoViewResources,
        &RefineBindGroup,
        &RefineList,
    )>,
    pipeline: Res<HbaoPipeline>,
    pipeline_cache: Res<PipelineCache>,
    mut ctx: RenderContext,
) {
    let (view_offset, resources, bind_group, list) = view.into_inner();
    let id = pipeline
        .variant(HbaoGrid::Refine, bind_group.multi_layer)
        .pipeline;
    let Some(compute_pipeline) = pipeline_cache.get_compute_pipeline(id) else {
        return;
    };
    record_timed(
        &mut ctx,
        REFINE_SPAN,
        &[ComputeDispatch {
            label: "multilayer_ssao_hbao_refine",
            pipeline: compute_pipeline,
            bind_group: &bind_group.bind_group,
            offsets: &[view_offset.offset, resources.uniform_offset],
            workgroups: Workgroups::Indirect(&list.buffer),
        }],
    );
    list.readback
        .record_copy(ctx.command_encoder(), &list.buffer);
}
