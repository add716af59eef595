//! The downsample stage of `Half` and `Dual` resolution: the half-resolution grid's depth
//! and normals, one pixel of each 2×2, for the HBAO stage to run on.

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::{
        prepass::ViewPrepassTextures,
        schedule::{Core3d, Core3dSystems},
    },
    prelude::*,
    render::{
        GpuResourceAppExt, Render,
        render_resource::{
            binding_types::{texture_2d, texture_depth_2d, texture_storage_2d, uniform_buffer},
            *,
        },
        renderer::{RenderContext, ViewQuery},
    },
};

use crate::{
    compute::{ComputeDispatch, Workgroups, record_timed},
    diagnostics::DOWNSAMPLE_SPAN,
    prepare::{SsaoUniform, SsaoViewResources, StageBindings, half_size},
};

pub(crate) fn build(app: &mut App) {
    embedded_asset!(app, "downsample.wgsl");
}

pub(crate) fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<DownsamplePipeline>()
        .add_systems(
            Render,
            prepare_downsample_bind_groups.in_set(crate::prepare::StageBindGroupSystems),
        )
        .add_systems(
            Core3d,
            downsample
                .after(Core3dSystems::Prepass)
                .before(crate::hbao::hbao),
        );
}

#[derive(Resource)]
pub(crate) struct DownsamplePipeline {
    layout: BindGroupLayoutDescriptor,
    pipeline: CachedComputePipelineId,
}

impl FromWorld for DownsamplePipeline {
    fn from_world(world: &mut World) -> Self {
        let layout = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_downsample_bind_group_layout",
            &BindGroupLayoutEntries::sequential(
                ShaderStages::COMPUTE,
                (
                    uniform_buffer::<SsaoUniform>(true),
                    texture_depth_2d(),
                    texture_2d(TextureSampleType::Float { filterable: false }),
                    texture_storage_2d(TextureFormat::R32Float, StorageTextureAccess::WriteOnly),
                    texture_storage_2d(TextureFormat::Rgba16Float, StorageTextureAccess::WriteOnly),
                ),
            ),
        );
        let pipeline =
            world
                .resource::<PipelineCache>()
                .queue_compute_pipeline(ComputePipelineDescriptor {
                    label: Some("multilayer_ssao_downsample_pipeline".into()),
                    layout: vec![layout.clone()],
                    shader: load_embedded_asset!(world, "downsample.wgsl"),
                    entry_point: Some("downsample".into()),
                    ..default()
                });
        Self { layout, pipeline }
    }
}

/// The bind group of a camera's downsample stage.
#[derive(Component)]
pub(crate) struct DownsampleBindGroup(BindGroup);

fn prepare_downsample_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    pipeline: Res<DownsamplePipeline>,
    views: Query<(Entity, &SsaoViewResources, &ViewPrepassTextures)>,
) {
    let Some((_, ssao_binding)) = bindings.uniforms() else {
        return;
    };
    for (entity, resources, prepass) in &views {
        let (Some(half), Some(depth), Some(normal)) = (
            resources.half.as_ref(),
            prepass.depth_view(),
            prepass.normal_view(),
        ) else {
            commands.entity(entity).remove::<DownsampleBindGroup>();
            continue;
        };
        let bind_group = bindings.device.create_bind_group(
            "multilayer_ssao_downsample_bind_group",
            &bindings
                .pipeline_cache
                .get_bind_group_layout(&pipeline.layout),
            &BindGroupEntries::sequential((
                ssao_binding.clone(),
                depth,
                normal,
                &half.depth.default_view,
                &half.normal.default_view,
            )),
        );
        commands
            .entity(entity)
            .insert(DownsampleBindGroup(bind_group));
    }
}

/// The `Core3d` system of the downsample stage: after the prepass, before HBAO, for
/// cameras in `Half` or `Dual` resolution.
pub(crate) fn downsample(
    view: ViewQuery<(&SsaoViewResources, &DownsampleBindGroup)>,
    pipeline: Res<DownsamplePipeline>,
    pipeline_cache: Res<PipelineCache>,
    mut ctx: RenderContext,
) {
    let (resources, bind_group) = view.into_inner();
    let Some(compute_pipeline) = pipeline_cache.get_compute_pipeline(pipeline.pipeline) else {
        return;
    };
    record_timed(
        &mut ctx,
        DOWNSAMPLE_SPAN,
        &[ComputeDispatch {
            label: "multilayer_ssao_downsample",
            pipeline: compute_pipeline,
            bind_group: &bind_group.0,
            offsets: &[resources.uniform_offset],
            workgroups: Workgroups::Covering(half_size(resources.size)),
        }],
    );
}
