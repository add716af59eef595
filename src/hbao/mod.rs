//! The HBAO stage: horizon-based ambient occlusion from the depth and normal prepasses.
//!
//! Normals come from Bevy's normal prepass (world space, turned to view space in the
//! shader), not from depth derivatives: they are exact at depth edges and cost one fetch.
//! The stage writes raw AO into the texture Bevy's PBR samples; the `blur`
//! stage then filters it in place.

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::{
        prepass::ViewPrepassTextures,
        schedule::{Core3d, Core3dSystems},
    },
    pbr::ScreenSpaceAmbientOcclusionResources,
    prelude::*,
    render::{
        GpuResourceAppExt, Render,
        render_resource::{
            binding_types::{
                storage_buffer_read_only_sized, texture_2d, texture_depth_2d, texture_storage_2d,
                uniform_buffer,
            },
            *,
        },
        renderer::{RenderContext, ViewQuery},
        view::{ViewUniform, ViewUniformOffset},
    },
};

use crate::{
    compute::{ComputeDispatch, Workgroups, compute_layout, record_timed, sequential_entries},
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
                hbao.after(Core3dSystems::Prepass)
                    .before(Core3dSystems::MainPass),
                hbao_refine.after(hbao).before(Core3dSystems::MainPass),
            ),
        );
}

/// The HBAO compute pipelines: on every pixel, on the half-resolution grid, and on the
/// pixels of the dual-resolution refine list.
#[derive(Resource)]
pub(crate) struct HbaoPipeline {
    full_layout: BindGroupLayoutDescriptor,
    half_layout: BindGroupLayoutDescriptor,
    refine_layout: BindGroupLayoutDescriptor,
    full: CachedComputePipelineId,
    half: CachedComputePipelineId,
    refine: CachedComputePipelineId,
}

impl FromWorld for HbaoPipeline {
    fn from_world(world: &mut World) -> Self {
        let format = *world.resource::<AoFormat>();
        let float = || texture_2d(TextureSampleType::Float { filterable: false });
        let output = texture_storage_2d(format.0, StorageTextureAccess::WriteOnly);
        let view = uniform_buffer::<ViewUniform>(true);
        let settings = uniform_buffer::<SsaoUniform>(true);
        let full_entries = [view, settings, texture_depth_2d(), float(), output];
        let full_layout = compute_layout("multilayer_ssao_hbao_bind_group_layout", &full_entries);
        let half_layout = compute_layout(
            "multilayer_ssao_hbao_half_bind_group_layout",
            &[view, settings, float(), float(), output],
        );
        let mut refine_entries = full_entries.to_vec();
        refine_entries.push(storage_buffer_read_only_sized(false, None));
        let refine_layout = compute_layout(
            "multilayer_ssao_hbao_refine_bind_group_layout",
            &refine_entries,
        );
        let cache = world.resource::<PipelineCache>();
        let shader = load_embedded_asset!(world, "hbao.wgsl");
        let queue = |label: &'static str,
                     layout: &BindGroupLayoutDescriptor,
                     half: bool,
                     entry: &'static str| {
            let mut shader_defs = format.shader_defs();
            if half {
                shader_defs.push("HALF_RESOLUTION".into());
            }
            cache.queue_compute_pipeline(ComputePipelineDescriptor {
                label: Some(label.into()),
                layout: vec![layout.clone()],
                shader: shader.clone(),
                shader_defs,
                entry_point: Some(entry.into()),
                ..default()
            })
        };
        let full = queue("multilayer_ssao_hbao_pipeline", &full_layout, false, "hbao");
        let half = queue(
            "multilayer_ssao_hbao_half_pipeline",
            &half_layout,
            true,
            "hbao",
        );
        let refine = queue(
            "multilayer_ssao_hbao_refine_pipeline",
            &refine_layout,
            false,
            "hbao_refine",
        );
        Self {
            full_layout,
            half_layout,
            refine_layout,
            full,
            half,
            refine,
        }
    }
}

/// The bind group of a camera's HBAO stage, and whether it runs on the half-resolution
/// grid.
#[derive(Component)]
pub(crate) struct HbaoBindGroup {
    bind_group: BindGroup,
    half: bool,
}

/// The bind group of a camera's dual-resolution refinement.
#[derive(Component)]
pub(crate) struct RefineBindGroup(BindGroup);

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
    ),
>;

fn prepare_hbao_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    pipeline: Res<HbaoPipeline>,
    views: HbaoViewQuery,
) {
    let Some((view_binding, ssao_binding)) = bindings.uniforms() else {
        return;
    };
    let layout = |descriptor| bindings.pipeline_cache.get_bind_group_layout(descriptor);
    for (entity, resources, prepass, ssao_resources, refine_list) in &views {
        let mut entity_commands = commands.entity(entity);
        let (Some(depth), Some(normal), Some(output)) = (
            prepass.depth_view(),
            prepass.normal_view(),
            output_view_if_compatible(ssao_resources, *bindings.format),
        ) else {
            entity_commands.remove::<(HbaoBindGroup, RefineBindGroup)>();
            continue;
        };
        let full = [
            view_binding.clone(),
            ssao_binding.clone(),
            depth.into_binding(),
            normal.into_binding(),
            output.into_binding(),
        ];
        let bind_group = match &resources.half {
            Some(half) => bindings.device.create_bind_group(
                "multilayer_ssao_hbao_half_bind_group",
                &layout(&pipeline.half_layout),
                &BindGroupEntries::sequential((
                    view_binding.clone(),
                    ssao_binding.clone(),
                    &half.depth.default_view,
                    &half.normal.default_view,
                    &half.ao.default_view,
                )),
            ),
            None => bindings.device.create_bind_group(
                "multilayer_ssao_hbao_bind_group",
                &layout(&pipeline.full_layout),
                &sequential_entries(full.clone()),
            ),
        };
        entity_commands.insert(HbaoBindGroup {
            bind_group,
            half: resources.half.is_some(),
        });
        match refine_list {
            Some(list) => {
                // The full-resolution bindings, and the list.
                let refine = bindings.device.create_bind_group(
                    "multilayer_ssao_hbao_refine_bind_group",
                    &layout(&pipeline.refine_layout),
                    &sequential_entries(full.into_iter().chain([list.buffer.as_entire_binding()])),
                );
                entity_commands.insert(RefineBindGroup(refine));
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
    let (id, grid) = if bind_group.half {
        (pipeline.half, half_size(resources.size))
    } else {
        (pipeline.full, resources.size)
    };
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
            workgroups: Workgroups::Covering(grid),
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
    let Some(compute_pipeline) = pipeline_cache.get_compute_pipeline(pipeline.refine) else {
        return;
    };
    record_timed(
        &mut ctx,
        REFINE_SPAN,
        &[ComputeDispatch {
            label: "multilayer_ssao_hbao_refine",
            pipeline: compute_pipeline,
            bind_group: &bind_group.0,
            offsets: &[view_offset.offset, resources.uniform_offset],
            workgroups: Workgroups::Indirect(&list.buffer),
        }],
    );
    list.readback
        .record_copy(ctx.command_encoder(), &list.buffer);
}
