//! The upsample stage of `Half` and `Dual` resolution: joint-bilateral upsampling of the
//! half-resolution AO into the texture Bevy's PBR samples; in `Dual`, also the list of
//! pixels whose AO the occlusion stage recomputes at full resolution (its buffer is in
//! `refine_list.rs`).

mod refine_list;

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::schedule::Core3d,
    pbr::ScreenSpaceAmbientOcclusionResources,
    prelude::*,
    render::{
        GpuResourceAppExt, Render, RenderSystems,
        render_resource::{
            binding_types::{
                storage_buffer_sized, texture_2d, texture_depth_2d, texture_storage_2d,
                uniform_buffer,
            },
            *,
        },
        renderer::{RenderContext, ViewQuery},
        view::{ViewUniform, ViewUniformOffset},
    },
};

use crate::{
    AoTextureFormat,
    ao_texture::output_view_if_compatible,
    budget::StageTimer,
    compute::{ComputeDispatch, Workgroups, compute_layout, record_timed, sequential_entries},
    diagnostics::UPSAMPLE_SPAN,
    texel_reads::{ReadCounting, TexelReadCounter},
    uniform::{AoSettingsUniform, StageBindings},
    view_contracts::{AoViewResources, RefineList, StageBindGroupSystems},
    view_contracts::{ViewCleanupSystems, remove_without_ao_view},
};
use refine_list::prepare_refine_list;
pub(crate) use refine_list::refine_list_bytes;

crate::stage_plugin! {
    /// The upsample stage (and the dual-resolution refine list), added by
    /// [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
    UpsamplePlugin
}

fn build(app: &mut App) {
    embedded_asset!(app, "upsample.wgsl");
}

fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<UpsamplePipelines>()
        .add_systems(
            Render,
            (
                (
                    remove_without_ao_view::<UpsampleBindGroup>,
                    remove_without_ao_view::<RefineList>,
                )
                    .in_set(ViewCleanupSystems),
                prepare_refine_list.in_set(RenderSystems::PrepareResources),
                prepare_upsample_bind_groups.in_set(StageBindGroupSystems),
            ),
        )
        .add_systems(
            Core3d,
            upsample.in_set(crate::MultiLayerSsaoSystems::Upsample),
        );
}

/// The upsample pipelines: plain (`Half`) and with classification (`Dual`, one more
/// binding for the refine list).
#[derive(Resource)]
pub(crate) struct UpsamplePipelines {
    half_layout: BindGroupLayoutDescriptor,
    dual_layout: BindGroupLayoutDescriptor,
    half: CachedComputePipelineId,
    dual: CachedComputePipelineId,
}

impl FromWorld for UpsamplePipelines {
    fn from_world(world: &mut World) -> Self {
        let format = *world.resource::<AoTextureFormat>();
        let float = || texture_2d(TextureSampleType::Float { filterable: false });
        let half_entries = [
            uniform_buffer::<ViewUniform>(true),
            uniform_buffer::<AoSettingsUniform>(true),
            texture_depth_2d(),
            float(),
            float(),
            float(),
            float(),
            texture_storage_2d(format.texture_format(), StorageTextureAccess::WriteOnly),
        ];
        let half_layout =
            compute_layout("multilayer_ssao_upsample_bind_group_layout", &half_entries);
        // Dual: the same, and the refine list.
        let mut dual_entries = half_entries.to_vec();
        dual_entries.push(storage_buffer_sized(false, None));
        let dual_layout = compute_layout(
            "multilayer_ssao_upsample_dual_bind_group_layout",
            &dual_entries,
        );
        let counting = ReadCounting::of(world);
        let cache = world.resource::<PipelineCache>();
        let shader = load_embedded_asset!(world, "upsample.wgsl");
        let queue = |label: &'static str, layout: &BindGroupLayoutDescriptor, dual: bool| {
            let mut shader_defs = format.shader_defs();
            if dual {
                shader_defs.push("DUAL".into());
            }
            cache.queue_compute_pipeline(ComputePipelineDescriptor {
                label: Some(label.into()),
                layout: counting.layouts(layout),
                shader: shader.clone(),
                shader_defs: counting.defs(shader_defs),
                entry_point: Some("upsample".into()),
                ..default()
            })
        };
        let half = queue("multilayer_ssao_upsample_pipeline", &half_layout, false);
        let dual = queue("multilayer_ssao_upsample_dual_pipeline", &dual_layout, true);
        Self {
            half_layout,
            dual_layout,
            half,
            dual,
        }
    }
}

/// The bind group of a camera's upsample stage, and whether it classifies (`Dual`).
#[derive(Component)]
pub(crate) struct UpsampleBindGroup {
    bind_group: BindGroup,
    dual: bool,
}

fn prepare_upsample_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    pipelines: Res<UpsamplePipelines>,
    views: Query<(
        Entity,
        &AoViewResources,
        &crate::view_contracts::AoInputs,
        &ScreenSpaceAmbientOcclusionResources,
        Option<&RefineList>,
    )>,
) {
    let Some((view_binding, settings_binding)) = bindings.uniforms() else {
        return;
    };
    for (entity, resources, inputs, ssao_resources, refine_list) in &views {
        let (depth, normal) = (&inputs.depth, &inputs.normal);
        let (Some(half), Some(output)) = (
            resources.half.as_ref(),
            output_view_if_compatible(ssao_resources, *bindings.format),
        ) else {
            commands.entity(entity).remove::<UpsampleBindGroup>();
            continue;
        };
        let half_entries = [
            view_binding.clone(),
            settings_binding.clone(),
            depth.into_binding(),
            normal.into_binding(),
            half.depth.default_view.into_binding(),
            half.normal.default_view.into_binding(),
            half.ao.default_view.into_binding(),
            output.into_binding(),
        ];
        let layout = |descriptor| bindings.pipeline_cache.get_bind_group_layout(descriptor);
        let bind_group = match refine_list {
            Some(list) => bindings.device.create_bind_group(
                "multilayer_ssao_upsample_dual_bind_group",
                &layout(&pipelines.dual_layout),
                &sequential_entries(
                    half_entries
                        .into_iter()
                        .chain([list.buffer.as_entire_binding()]),
                ),
            ),
            None => bindings.device.create_bind_group(
                "multilayer_ssao_upsample_bind_group",
                &layout(&pipelines.half_layout),
                &sequential_entries(half_entries),
            ),
        };
        commands.entity(entity).insert(UpsampleBindGroup {
            bind_group,
            dual: refine_list.is_some(),
        });
    }
}

/// The `Core3d` system of the upsample stage: after HBAO, before the refinement and the
/// blur, for cameras in `Half` or `Dual` resolution.
pub(crate) fn upsample(
    view: ViewQuery<(
        &ViewUniformOffset,
        &AoViewResources,
        &UpsampleBindGroup,
        Option<&StageTimer>,
    )>,
    pipelines: Res<UpsamplePipelines>,
    pipeline_cache: Res<PipelineCache>,
    counter: Option<Res<TexelReadCounter>>,
    mut ctx: RenderContext,
) {
    let (view_offset, resources, bind_group, timer) = view.into_inner();
    let id = if bind_group.dual {
        pipelines.dual
    } else {
        pipelines.half
    };
    let Some(compute_pipeline) = pipeline_cache.get_compute_pipeline(id) else {
        return;
    };
    record_timed(
        &mut ctx,
        UPSAMPLE_SPAN,
        timer,
        counter.as_deref(),
        &[ComputeDispatch {
            label: "multilayer_ssao_upsample",
            pipeline: compute_pipeline,
            bind_group: &bind_group.bind_group,
            offsets: &[view_offset.offset, resources.uniform_offset],
            workgroups: Workgroups::Covering(resources.size),
        }],
    );
    resources.fresh.mark_upsampled();
}
