//! The debug view stage: replaces the tonemapped image with the AO alone.
//!
//! Runs after tonemapping, only for cameras whose
//! [`AoDebugView`](crate::AoDebugView) asks for it, so other cameras pay
//! nothing.

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::{FullscreenShader, schedule::Core3d},
    pbr::ScreenSpaceAmbientOcclusionResources,
    prelude::*,
    render::{
        GpuResourceAppExt, Render,
        diagnostic::RecordDiagnostics,
        render_resource::{
            binding_types::{texture_2d, uniform_buffer},
            *,
        },
        renderer::{RenderContext, ViewQuery},
        view::ViewTarget,
    },
};

use crate::{
    AoDebugView,
    diagnostics::DEBUG_VIEW_SPAN,
    uniform::{AoSettingsUniform, StageBindings},
    view_contracts::{
        AoView, AoViewResources, StageBindGroupSystems, ViewCleanupSystems, remove_without_ao_view,
    },
};

crate::stage_plugin! {
    /// The debug view stage, added by [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
    DebugViewPlugin
}

fn build(app: &mut App) {
    embedded_asset!(app, "debug_view.wgsl");
}

fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<DebugViewPipeline>()
        .init_gpu_resource::<SpecializedRenderPipelines<DebugViewPipeline>>()
        .add_systems(
            Render,
            (
                remove_without_ao_view::<DebugViewDraw>.in_set(ViewCleanupSystems),
                prepare_debug_view.in_set(StageBindGroupSystems),
            ),
        )
        .add_systems(
            Core3d,
            debug_view.in_set(crate::MultiLayerSsaoSystems::Debug),
        );
}

/// The full-screen pipeline that draws the AO, specialized per target format.
#[derive(Resource)]
pub(crate) struct DebugViewPipeline {
    layout: BindGroupLayoutDescriptor,
    shader: Handle<Shader>,
    fullscreen: FullscreenShader,
}

impl FromWorld for DebugViewPipeline {
    fn from_world(world: &mut World) -> Self {
        let layout = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_debug_view_bind_group_layout",
            &BindGroupLayoutEntries::sequential(
                ShaderStages::FRAGMENT,
                (
                    uniform_buffer::<AoSettingsUniform>(true),
                    texture_2d(TextureSampleType::Float { filterable: false }),
                    texture_2d(TextureSampleType::Float { filterable: false }),
                ),
            ),
        );
        Self {
            layout,
            shader: load_embedded_asset!(world, "debug_view.wgsl"),
            fullscreen: world.resource::<FullscreenShader>().clone(),
        }
    }
}

impl SpecializedRenderPipeline for DebugViewPipeline {
    type Key = TextureFormat;

    fn specialize(&self, format: TextureFormat) -> RenderPipelineDescriptor {
        RenderPipelineDescriptor {
            label: Some("multilayer_ssao_debug_view_pipeline".into()),
            layout: vec![self.layout.clone()],
            vertex: self.fullscreen.to_vertex_state(),
            fragment: Some(FragmentState {
                shader: self.shader.clone(),
                entry_point: Some("fragment".into()),
                targets: vec![Some(ColorTargetState {
                    format,
                    blend: None,
                    write_mask: ColorWrites::ALL,
                })],
                shader_defs: crate::compute::shared_shader_defs(),
            }),
            ..default()
        }
    }
}

/// Pipeline of a camera that shows the AO debug view; its bind group is made in the
/// stage, as it binds the main texture the post-process write hands out then.
#[derive(Component)]
pub(crate) struct DebugViewDraw {
    pipeline: CachedRenderPipelineId,
}

fn prepare_debug_view(
    mut commands: Commands,
    pipeline: Res<DebugViewPipeline>,
    pipeline_cache: Res<PipelineCache>,
    mut pipelines: ResMut<SpecializedRenderPipelines<DebugViewPipeline>>,
    views: Query<(Entity, &AoView, &ViewTarget), With<AoViewResources>>,
) {
    for (entity, view, target) in &views {
        if view.debug_view == AoDebugView::None {
            commands.entity(entity).remove::<DebugViewDraw>();
            continue;
        }
        let pipeline_id =
            pipelines.specialize(&pipeline_cache, &pipeline, target.main_texture_format());
        commands.entity(entity).insert(DebugViewDraw {
            pipeline: pipeline_id,
        });
    }
}

/// The `Core3d` system of the debug view stage. Runs after tonemapping.
///
/// The pass covers the whole main texture, like Bevy's tonemapping: inside the camera's
/// viewport it draws the AO, outside it copies the source through, so cameras sharing
/// the target keep their pixels.
pub(crate) fn debug_view(
    view: ViewQuery<(
        &ViewTarget,
        &DebugViewDraw,
        &AoViewResources,
        &ScreenSpaceAmbientOcclusionResources,
    )>,
    layout: Res<DebugViewPipeline>,
    bindings: StageBindings,
    mut ctx: RenderContext,
) {
    let (target, draw, resources, ssao_resources) = view.into_inner();
    let (Some(pipeline), Some((_, settings_binding))) = (
        bindings.pipeline_cache.get_render_pipeline(draw.pipeline),
        bindings.uniforms(),
    ) else {
        return;
    };
    let diagnostics = ctx.diagnostic_recorder();
    let diagnostics = diagnostics.as_deref();
    let span = diagnostics.time_span(ctx.command_encoder(), DEBUG_VIEW_SPAN);
    let post_process = target.post_process_write();
    let bind_group = bindings.device.create_bind_group(
        "multilayer_ssao_debug_view_bind_group",
        &bindings
            .pipeline_cache
            .get_bind_group_layout(&layout.layout),
        &BindGroupEntries::sequential((
            settings_binding,
            &ssao_resources
                .screen_space_ambient_occlusion_texture
                .default_view,
            post_process.source,
        )),
    );
    {
        let mut pass = ctx
            .command_encoder()
            .begin_render_pass(&RenderPassDescriptor {
                label: Some("multilayer_ssao_debug_view"),
                color_attachments: &[Some(RenderPassColorAttachment {
                    view: post_process.destination,
                    depth_slice: None,
                    resolve_target: None,
                    ops: Operations::default(),
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &bind_group, &[resources.uniform_offset]);
        pass.draw(0..3, 0..1);
    }
    span.end(ctx.command_encoder());
}
