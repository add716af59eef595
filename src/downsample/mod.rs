//! The downsample stage of `Half` and `Dual` resolution: the half-resolution grid's depth
//! and normals, one pixel of each 2×2, for the occlusion stage to run on; and, with depth
//! layers, the layers on the same grid.

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::schedule::Core3d,
    prelude::*,
    render::{
        GpuResourceAppExt, Render,
        render_resource::{
            binding_types::{
                texture_2d, texture_2d_array, texture_depth_2d, texture_storage_2d,
                texture_storage_2d_array, uniform_buffer,
            },
            *,
        },
        renderer::{RenderContext, ViewQuery},
    },
};

use crate::{
    budget::StageTimer,
    compute::{ComputeDispatch, Workgroups, compute_layout, record_timed, sequential_entries},
    diagnostics::DOWNSAMPLE_SPAN,
    texel_reads::{ReadCounting, TexelReadCounter},
    uniform::{AoSettingsUniform, StageBindings, half_size},
    view_contracts::{
        AoViewResources, HalfLayersWritten, LayerTextures, LayersWritten, ReadinessSystems,
        StageBindGroupSystems,
    },
    view_contracts::{ViewCleanupSystems, remove_without_ao_view},
};
use crate::{
    peel::HALF_LAYER_FORMAT,
    view_resources::{HALF_DEPTH_FORMAT, HALF_NORMAL_FORMAT},
};

crate::stage_plugin! {
    /// The downsample stage, added by [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
    DownsamplePlugin
}

fn build(app: &mut App) {
    embedded_asset!(app, "downsample.wgsl");
}

fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<DownsamplePipeline>()
        .add_systems(
            Render,
            (
                (
                    remove_without_ao_view::<DownsampleBindGroup>,
                    remove_without_ao_view::<HalfLayersWritten>,
                )
                    .in_set(ViewCleanupSystems),
                prepare_downsample_bind_groups.in_set(StageBindGroupSystems),
                mark_half_layers.in_set(ReadinessSystems::HalfLayers),
            ),
        )
        .add_systems(
            Core3d,
            downsample.in_set(crate::MultiLayerSsaoSystems::Downsample),
        );
}

#[derive(Resource)]
struct DownsamplePipeline {
    layout: BindGroupLayoutDescriptor,
    pipeline: CachedComputePipelineId,
    layers_layout: BindGroupLayoutDescriptor,
    layers_pipeline: CachedComputePipelineId,
    /// The layers with their facing, packed into the sign (`LAYER_FACING`).
    facing_layers_layout: BindGroupLayoutDescriptor,
    facing_layers_pipeline: CachedComputePipelineId,
}

impl FromWorld for DownsamplePipeline {
    fn from_world(world: &mut World) -> Self {
        let layout = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_downsample_bind_group_layout",
            &BindGroupLayoutEntries::sequential(
                ShaderStages::COMPUTE,
                (
                    uniform_buffer::<AoSettingsUniform>(true),
                    texture_depth_2d(),
                    texture_2d(TextureSampleType::Float { filterable: false }),
                    texture_storage_2d(HALF_DEPTH_FORMAT, StorageTextureAccess::WriteOnly),
                    texture_storage_2d(HALF_NORMAL_FORMAT, StorageTextureAccess::WriteOnly),
                ),
            ),
        );
        let layers_entries = [
            uniform_buffer::<AoSettingsUniform>(true),
            texture_2d_array(TextureSampleType::Depth),
            texture_storage_2d_array(HALF_LAYER_FORMAT, StorageTextureAccess::WriteOnly),
        ];
        let layers_layout = compute_layout(
            "multilayer_ssao_downsample_layers_bind_group_layout",
            &layers_entries,
        );
        let facing_layers_layout = compute_layout(
            "multilayer_ssao_downsample_facing_layers_bind_group_layout",
            &[
                layers_entries.as_slice(),
                &[texture_2d_array(TextureSampleType::Uint)],
            ]
            .concat(),
        );
        let shader = load_embedded_asset!(world, "downsample.wgsl");
        let counting = ReadCounting::of(world);
        let cache = world.resource::<PipelineCache>();
        let queue = |label: &'static str,
                     layout: &BindGroupLayoutDescriptor,
                     entry: &'static str,
                     shader_defs: Vec<bevy::shader::ShaderDefVal>| {
            let mut defs = crate::compute::shared_shader_defs();
            defs.extend(shader_defs);
            cache.queue_compute_pipeline(ComputePipelineDescriptor {
                label: Some(label.into()),
                layout: counting.layouts(layout),
                shader: shader.clone(),
                shader_defs: counting.defs(defs),
                entry_point: Some(entry.into()),
                ..default()
            })
        };
        Self {
            pipeline: queue(
                "multilayer_ssao_downsample_pipeline",
                &layout,
                "downsample",
                vec![],
            ),
            layers_pipeline: queue(
                "multilayer_ssao_downsample_layers_pipeline",
                &layers_layout,
                "downsample_layers",
                vec![],
            ),
            facing_layers_pipeline: queue(
                "multilayer_ssao_downsample_facing_layers_pipeline",
                &facing_layers_layout,
                "downsample_layers",
                vec!["LAYER_FACING".into()],
            ),
            layout,
            layers_layout,
            facing_layers_layout,
        }
    }
}

/// The bind groups of a camera's downsample stage: the prepass, and the layers if any.
#[derive(Component)]
struct DownsampleBindGroup {
    prepass: BindGroup,
    layers: Option<BindGroup>,
    /// Whether `layers` carries the facing too.
    facing: bool,
}

fn prepare_downsample_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    pipeline: Res<DownsamplePipeline>,
    views: Query<(
        Entity,
        &AoViewResources,
        Option<&LayerTextures>,
        &crate::view_contracts::AoInputs,
    )>,
) {
    let Some((_, settings_binding)) = bindings.uniforms() else {
        return;
    };
    for (entity, resources, layer_textures, inputs) in &views {
        let (depth, normal) = (&inputs.depth, &inputs.normal);
        let Some(half) = resources.half.as_ref() else {
            commands.entity(entity).remove::<DownsampleBindGroup>();
            continue;
        };
        let prepass_bind_group = bindings.device.create_bind_group(
            "multilayer_ssao_downsample_bind_group",
            &bindings
                .pipeline_cache
                .get_bind_group_layout(&pipeline.layout),
            &BindGroupEntries::sequential((
                settings_binding.clone(),
                depth,
                normal,
                &half.depth.default_view,
                &half.normal.default_view,
            )),
        );
        let facing = layer_textures.and_then(|layers| layers.facing.as_ref());
        let layers = layer_textures.and_then(|layers| {
            let half_view = layers.half_array_view.as_ref()?;
            let mut entries = sequential_entries([
                settings_binding.clone(),
                layers.array_view.into_binding(),
                half_view.into_binding(),
            ]);
            let layout = match facing {
                Some(facing) => {
                    entries.push(BindGroupEntry {
                        binding: 3,
                        resource: facing.array_view.into_binding(),
                    });
                    &pipeline.facing_layers_layout
                }
                None => &pipeline.layers_layout,
            };
            Some(bindings.device.create_bind_group(
                "multilayer_ssao_downsample_layers_bind_group",
                &bindings.pipeline_cache.get_bind_group_layout(layout),
                &entries,
            ))
        });
        commands.entity(entity).insert(DownsampleBindGroup {
            prepass: prepass_bind_group,
            layers,
            facing: facing.is_some(),
        });
    }
}

/// Whether the downsample stage writes a camera's half-resolution layers this frame.
fn writes_half_layers(
    bind_group: Option<&DownsampleBindGroup>,
    pipeline: &DownsamplePipeline,
    pipeline_cache: &PipelineCache,
) -> bool {
    bind_group.is_some_and(|bind_group| {
        bind_group.layers.is_some()
            && pipeline_cache
                .get_compute_pipeline(pipeline.layers_pipeline_for(bind_group))
                .is_some()
    }) && pipeline_cache
        .get_compute_pipeline(pipeline.pipeline)
        .is_some()
}

/// What [`mark_half_layers`] reads about each camera.
type HalfLayersQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        Option<&'static DownsampleBindGroup>,
        Has<LayersWritten>,
        Has<HalfLayersWritten>,
    ),
>;

/// Marks a camera whose layers' half-resolution copy is written this frame
/// ([`HalfLayersWritten`]): its layers are written in full, and this stage has their bind
/// group and its pipelines.
fn mark_half_layers(
    mut commands: Commands,
    views: HalfLayersQuery,
    pipeline: Res<DownsamplePipeline>,
    pipeline_cache: Res<PipelineCache>,
) {
    for (entity, bind_group, layers_written, marked) in &views {
        let written = layers_written && writes_half_layers(bind_group, &pipeline, &pipeline_cache);
        if written && !marked {
            commands.entity(entity).insert(HalfLayersWritten);
        } else if !written && marked {
            commands.entity(entity).remove::<HalfLayersWritten>();
        }
    }
}

impl DownsamplePipeline {
    /// The pipeline that downsamples a camera's layers.
    fn layers_pipeline_for(&self, bind_group: &DownsampleBindGroup) -> CachedComputePipelineId {
        if bind_group.facing {
            self.facing_layers_pipeline
        } else {
            self.layers_pipeline
        }
    }
}

/// The `Core3d` system of the downsample stage: after the prepass, before HBAO, for
/// cameras in `Half` or `Dual` resolution.
fn downsample(
    view: ViewQuery<(
        &AoViewResources,
        Option<&LayerTextures>,
        &DownsampleBindGroup,
        Option<&StageTimer>,
    )>,
    pipeline: Res<DownsamplePipeline>,
    pipeline_cache: Res<PipelineCache>,
    counter: Option<Res<TexelReadCounter>>,
    mut ctx: RenderContext,
) {
    let (resources, layer_textures, bind_groups, timer) = view.into_inner();
    let Some(compute_pipeline) = pipeline_cache.get_compute_pipeline(pipeline.pipeline) else {
        return;
    };
    let half = half_size(resources.size);
    let offsets = [resources.uniform_offset];
    let mut dispatches = vec![ComputeDispatch {
        label: "multilayer_ssao_downsample",
        pipeline: compute_pipeline,
        bind_group: &bind_groups.prepass,
        offsets: &offsets,
        workgroups: Workgroups::Covering(half),
    }];
    let layers_pipeline =
        pipeline_cache.get_compute_pipeline(pipeline.layers_pipeline_for(bind_groups));
    if let (Some(bind_group), Some(layers), Some(layers_pipeline)) =
        (&bind_groups.layers, layer_textures, layers_pipeline)
    {
        dispatches.push(ComputeDispatch {
            label: "multilayer_ssao_downsample_layers",
            pipeline: layers_pipeline,
            bind_group,
            offsets: &offsets,
            workgroups: Workgroups::Covering(half + UVec2::splat(layers.border)),
        });
    }
    record_timed(
        &mut ctx,
        DOWNSAMPLE_SPAN,
        timer,
        counter.as_deref(),
        &dispatches,
    );
}
