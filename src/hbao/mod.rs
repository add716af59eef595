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
        GpuResourceAppExt, Render, RenderSystems,
        diagnostic::RecordDiagnostics,
        render_resource::{
            binding_types::{texture_2d, texture_depth_2d, texture_storage_2d, uniform_buffer},
            *,
        },
        renderer::{RenderContext, ViewQuery},
        view::{ViewUniform, ViewUniformOffset},
    },
};

use crate::{
    diagnostics::HBAO_SPAN,
    prepare::{AoFormat, SsaoUniform, SsaoViewResources, StageBindings},
};

/// Workgroup edge of the AO compute shaders (8 × 8 threads).
pub(crate) const WORKGROUP_SIZE: u32 = 8;

pub(crate) fn build(app: &mut App) {
    embedded_asset!(app, "hbao.wgsl");
}

pub(crate) fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<HbaoPipeline>()
        .add_systems(
            Render,
            prepare_hbao_bind_groups
                .in_set(RenderSystems::PrepareBindGroups)
                .after(crate::prepare::hand_off_ao_texture),
        )
        .add_systems(
            Core3d,
            hbao.after(Core3dSystems::Prepass)
                .before(Core3dSystems::MainPass),
        );
}

/// The HBAO compute pipeline and its bind group layout.
#[derive(Resource)]
pub(crate) struct HbaoPipeline {
    layout: BindGroupLayoutDescriptor,
    pipeline: CachedComputePipelineId,
}

impl FromWorld for HbaoPipeline {
    fn from_world(world: &mut World) -> Self {
        let format = *world.resource::<AoFormat>();
        let layout = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_hbao_bind_group_layout",
            &BindGroupLayoutEntries::sequential(
                ShaderStages::COMPUTE,
                (
                    uniform_buffer::<ViewUniform>(true),
                    uniform_buffer::<SsaoUniform>(true),
                    texture_depth_2d(),
                    texture_2d(TextureSampleType::Float { filterable: false }),
                    texture_storage_2d(format.0, StorageTextureAccess::WriteOnly),
                ),
            ),
        );
        let pipeline =
            world
                .resource::<PipelineCache>()
                .queue_compute_pipeline(ComputePipelineDescriptor {
                    label: Some("multilayer_ssao_hbao_pipeline".into()),
                    layout: vec![layout.clone()],
                    shader: load_embedded_asset!(world, "hbao.wgsl"),
                    shader_defs: format.shader_defs(),
                    entry_point: Some("hbao".into()),
                    ..default()
                });
        Self { layout, pipeline }
    }
}

/// The bind group of a camera's HBAO stage.
#[derive(Component)]
pub(crate) struct HbaoBindGroup(BindGroup);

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

fn prepare_hbao_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    pipeline: Res<HbaoPipeline>,
    views: Query<
        (
            Entity,
            &ViewPrepassTextures,
            &ScreenSpaceAmbientOcclusionResources,
        ),
        With<SsaoViewResources>,
    >,
) {
    let Some((view_binding, ssao_binding)) = bindings.uniforms() else {
        return;
    };
    for (entity, prepass, resources) in &views {
        let (Some(depth), Some(normal), Some(output)) = (
            prepass.depth_view(),
            prepass.normal_view(),
            output_view_if_compatible(resources, *bindings.format),
        ) else {
            commands.entity(entity).remove::<HbaoBindGroup>();
            continue;
        };
        let bind_group = bindings.device.create_bind_group(
            "multilayer_ssao_hbao_bind_group",
            &bindings
                .pipeline_cache
                .get_bind_group_layout(&pipeline.layout),
            &BindGroupEntries::sequential((
                view_binding.clone(),
                ssao_binding.clone(),
                depth,
                normal,
                output,
            )),
        );
        commands.entity(entity).insert(HbaoBindGroup(bind_group));
    }
}

/// Number of workgroups that cover `size` pixels.
pub(crate) fn workgroups(size: UVec2) -> UVec2 {
    (size + UVec2::splat(WORKGROUP_SIZE - 1)) / WORKGROUP_SIZE
}

/// The `Core3d` system of the HBAO stage. Runs after the prepass and before the main pass.
pub(crate) fn hbao(
    view: ViewQuery<(&ViewUniformOffset, &SsaoViewResources, &HbaoBindGroup)>,
    pipeline: Res<HbaoPipeline>,
    pipeline_cache: Res<PipelineCache>,
    mut ctx: RenderContext,
) {
    let (view_offset, resources, bind_group) = view.into_inner();
    let Some(compute_pipeline) = pipeline_cache.get_compute_pipeline(pipeline.pipeline) else {
        return;
    };
    let diagnostics = ctx.diagnostic_recorder();
    let diagnostics = diagnostics.as_deref();
    let span = diagnostics.time_span(ctx.command_encoder(), HBAO_SPAN);
    {
        let mut pass = ctx
            .command_encoder()
            .begin_compute_pass(&ComputePassDescriptor {
                label: Some("multilayer_ssao_hbao"),
                timestamp_writes: None,
            });
        pass.set_pipeline(compute_pipeline);
        pass.set_bind_group(
            0,
            &bind_group.0,
            &[view_offset.offset, resources.uniform_offset],
        );
        let groups = workgroups(resources.size);
        pass.dispatch_workgroups(groups.x, groups.y, 1);
    }
    span.end(ctx.command_encoder());
}
