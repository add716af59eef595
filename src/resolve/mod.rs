//! The resolve stage: what the AO is computed from, one sample per pixel. Without MSAA
//! that is the prepass's own depth, normals and motion vectors, and the stage only
//! hands their views on ([`AoInputs`]). Under MSAA (`Msaa::Sample2`, `Sample4`,
//! `Sample8`) the prepasses are multisampled, and one full-screen pass over the viewport
//! copies, per pixel, the sample nearest to the camera with its own normal and motion
//! vector (`resolve.wgsl` says why that sample) into textures of the prepass's size.
//! Every later stage, the layers included, reads those.

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::{
        FullscreenShader,
        prepass::{MOTION_VECTOR_PREPASS_FORMAT, NORMAL_PREPASS_FORMAT, ViewPrepassTextures},
        schedule::Core3d,
    },
    prelude::*,
    render::{
        GpuResourceAppExt, Render, RenderSystems,
        diagnostic::RecordDiagnostics,
        render_resource::{
            binding_types::{texture_2d_multisampled, texture_depth_2d_multisampled},
            *,
        },
        renderer::{RenderContext, RenderDevice, ViewQuery},
        texture::{CachedTexture, TextureCache},
    },
};

use crate::{
    budget::StageTimer,
    diagnostics::RESOLVE_SPAN,
    view_contracts::{
        AoInputs, AoView, AoViewResources, StageBindGroupSystems, ViewCleanupSystems,
        remove_without_ao_view,
    },
};

crate::stage_plugin! {
    /// The resolve stage, added by [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
    ResolvePlugin
}

fn build(app: &mut App) {
    embedded_asset!(app, "resolve.wgsl");
}

fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<ResolvePipeline>()
        .init_resource::<SpecializedRenderPipelines<ResolvePipeline>>()
        .add_systems(
            Render,
            (
                (
                    remove_without_ao_view::<AoInputs>,
                    remove_without_ao_view::<ResolvedPrepass>,
                    remove_without_ao_view::<ResolveBindGroup>,
                )
                    .in_set(ViewCleanupSystems),
                prepare_ao_inputs
                    .in_set(RenderSystems::PrepareResources)
                    .after(bevy::core_pipeline::core_3d::prepare_prepass_textures),
                prepare_resolve_bind_groups.in_set(StageBindGroupSystems),
            ),
        )
        .add_systems(
            Core3d,
            resolve.in_set(crate::MultiLayerSsaoSystems::Resolve),
        );
}

/// The labels of the resolve's per-camera textures.
pub(crate) const RESOLVED_DEPTH_LABEL: &str = "multilayer_ssao_resolved_depth";
pub(crate) const RESOLVED_NORMAL_LABEL: &str = "multilayer_ssao_resolved_normal";
pub(crate) const RESOLVED_MOTION_LABEL: &str = "multilayer_ssao_resolved_motion_vectors";

/// Which resolve a camera needs: its sample count, and whether it resolves the motion
/// vectors too (it accumulates).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
struct ResolveKey {
    samples: u32,
    motion_vectors: bool,
}

#[derive(Resource)]
struct ResolvePipeline {
    layout: BindGroupLayoutDescriptor,
    layout_with_motion: BindGroupLayoutDescriptor,
    shader: Handle<Shader>,
    fullscreen: VertexState,
}

impl FromWorld for ResolvePipeline {
    fn from_world(world: &mut World) -> Self {
        let sampled = || texture_2d_multisampled(TextureSampleType::Float { filterable: false });
        let layout = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_resolve_bind_group_layout",
            &BindGroupLayoutEntries::sequential(
                ShaderStages::FRAGMENT,
                (texture_depth_2d_multisampled(), sampled()),
            ),
        );
        let layout_with_motion = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_resolve_with_motion_bind_group_layout",
            &BindGroupLayoutEntries::sequential(
                ShaderStages::FRAGMENT,
                (texture_depth_2d_multisampled(), sampled(), sampled()),
            ),
        );
        Self {
            layout,
            layout_with_motion,
            shader: load_embedded_asset!(world, "resolve.wgsl"),
            fullscreen: world.resource::<FullscreenShader>().to_vertex_state(),
        }
    }
}

impl ResolvePipeline {
    fn layout(&self, motion_vectors: bool) -> &BindGroupLayoutDescriptor {
        if motion_vectors {
            &self.layout_with_motion
        } else {
            &self.layout
        }
    }
}

impl SpecializedRenderPipeline for ResolvePipeline {
    type Key = ResolveKey;

    fn specialize(&self, key: Self::Key) -> RenderPipelineDescriptor {
        let target = |format| {
            Some(ColorTargetState {
                format,
                blend: None,
                write_mask: ColorWrites::ALL,
            })
        };
        let mut targets = vec![target(NORMAL_PREPASS_FORMAT)];
        let mut shader_defs = vec![bevy::shader::ShaderDefVal::UInt(
            "SAMPLE_COUNT".into(),
            key.samples,
        )];
        if key.motion_vectors {
            targets.push(target(MOTION_VECTOR_PREPASS_FORMAT));
            shader_defs.push("MOTION_VECTORS".into());
        }
        RenderPipelineDescriptor {
            label: Some("multilayer_ssao_resolve_pipeline".into()),
            layout: vec![self.layout(key.motion_vectors).clone()],
            vertex: self.fullscreen.clone(),
            fragment: Some(FragmentState {
                shader: self.shader.clone(),
                shader_defs,
                entry_point: Some("resolve_prepass".into()),
                targets,
            }),
            depth_stencil: Some(DepthStencilState {
                format: TextureFormat::Depth32Float,
                depth_write_enabled: Some(true),
                depth_compare: Some(CompareFunction::Always),
                stencil: StencilState::default(),
                bias: DepthBiasState::default(),
            }),
            ..default()
        }
    }
}

/// A multisampled camera's resolved textures and the pipeline that writes them.
#[derive(Component)]
struct ResolvedPrepass {
    key: ResolveKey,
    pipeline: CachedRenderPipelineId,
    depth: CachedTexture,
    normal: CachedTexture,
    motion_vectors: Option<CachedTexture>,
}

#[derive(Component)]
struct ResolveBindGroup(BindGroup);

/// A single-sample texture of `size` that the resolve renders into and the AO stages read.
fn resolved_texture(
    cache: &mut TextureCache,
    device: &RenderDevice,
    label: &'static str,
    size: Extent3d,
    format: TextureFormat,
) -> CachedTexture {
    cache.get(
        device,
        TextureDescriptor {
            label: Some(label),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: TextureDimension::D2,
            format,
            usage: TextureUsages::RENDER_ATTACHMENT | TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        },
    )
}

/// What [`prepare_ao_inputs`] reads about each camera.
type InputsQuery<'w, 's> = Query<'w, 's, (Entity, &'static AoView, &'static ViewPrepassTextures)>;

/// Gives each camera its [`AoInputs`]: the prepass's views without MSAA; under MSAA the
/// resolved textures, once the resolve's pipeline is ready (until then the camera gets no
/// AO stage, rather than one that reads textures nothing wrote).
#[allow(clippy::too_many_arguments)]
fn prepare_ao_inputs(
    mut commands: Commands,
    views: InputsQuery,
    pipeline: Res<ResolvePipeline>,
    mut pipelines: ResMut<SpecializedRenderPipelines<ResolvePipeline>>,
    pipeline_cache: Res<PipelineCache>,
    mut texture_cache: ResMut<TextureCache>,
    device: Res<RenderDevice>,
) {
    for (entity, view, prepass) in &views {
        let mut entity = commands.entity(entity);
        let (Some(depth), Some(normal)) = (&prepass.depth, &prepass.normal) else {
            entity.remove::<(AoInputs, ResolvedPrepass)>();
            continue;
        };
        // The prepass's own sample count, which is the camera's MSAA unless another
        // camera on the same target, whose prepass textures Bevy shares, set it.
        let samples = depth.texture.texture.sample_count();
        let motion = prepass.motion_vectors.as_ref().filter(|_| view.accumulates);
        if samples == 1 {
            entity.remove::<ResolvedPrepass>().insert(AoInputs {
                depth: depth.texture.default_view.clone(),
                normal: normal.texture.default_view.clone(),
                motion_vectors: motion.map(|m| m.texture.default_view.clone()),
            });
            continue;
        }
        let key = ResolveKey {
            samples,
            motion_vectors: motion.is_some(),
        };
        let size = depth.texture.texture.size();
        let resolved = ResolvedPrepass {
            key,
            pipeline: pipelines.specialize(&pipeline_cache, &pipeline, key),
            depth: resolved_texture(
                &mut texture_cache,
                &device,
                RESOLVED_DEPTH_LABEL,
                size,
                TextureFormat::Depth32Float,
            ),
            normal: resolved_texture(
                &mut texture_cache,
                &device,
                RESOLVED_NORMAL_LABEL,
                size,
                NORMAL_PREPASS_FORMAT,
            ),
            motion_vectors: motion.map(|_| {
                resolved_texture(
                    &mut texture_cache,
                    &device,
                    RESOLVED_MOTION_LABEL,
                    size,
                    MOTION_VECTOR_PREPASS_FORMAT,
                )
            }),
        };
        if pipeline_cache
            .get_render_pipeline(resolved.pipeline)
            .is_some()
        {
            entity.insert(AoInputs {
                depth: resolved.depth.default_view.clone(),
                normal: resolved.normal.default_view.clone(),
                motion_vectors: resolved
                    .motion_vectors
                    .as_ref()
                    .map(|m| m.default_view.clone()),
            });
        } else {
            entity.remove::<AoInputs>();
        }
        entity.insert(resolved);
    }
}

fn prepare_resolve_bind_groups(
    mut commands: Commands,
    views: Query<(Entity, &ViewPrepassTextures, Option<&ResolvedPrepass>)>,
    pipeline: Res<ResolvePipeline>,
    pipeline_cache: Res<PipelineCache>,
    device: Res<RenderDevice>,
) {
    for (entity, prepass, resolved) in &views {
        let Some(resolved) = resolved else {
            commands.entity(entity).remove::<ResolveBindGroup>();
            continue;
        };
        let (Some(depth), Some(normal)) = (prepass.depth_view(), prepass.normal_view()) else {
            continue;
        };
        let layout =
            pipeline_cache.get_bind_group_layout(pipeline.layout(resolved.key.motion_vectors));
        let bind_group = match prepass
            .motion_vectors_view()
            .filter(|_| resolved.key.motion_vectors)
        {
            Some(motion) => device.create_bind_group(
                "multilayer_ssao_resolve_bind_group",
                &layout,
                &BindGroupEntries::sequential((depth, normal, motion)),
            ),
            None => device.create_bind_group(
                "multilayer_ssao_resolve_bind_group",
                &layout,
                &BindGroupEntries::sequential((depth, normal)),
            ),
        };
        commands.entity(entity).insert(ResolveBindGroup(bind_group));
    }
}

/// The `Core3d` system of the resolve stage: right after the prepass, before every other
/// stage, for multisampled cameras.
fn resolve(
    view: ViewQuery<(
        &AoViewResources,
        &ResolvedPrepass,
        &ResolveBindGroup,
        Option<&StageTimer>,
    )>,
    pipeline_cache: Res<PipelineCache>,
    mut ctx: RenderContext,
) {
    let (resources, resolved, bind_group, timer) = view.into_inner();
    let Some(pipeline) = pipeline_cache.get_render_pipeline(resolved.pipeline) else {
        return;
    };
    let diagnostics = ctx.diagnostic_recorder();
    let diagnostics = diagnostics.as_deref();
    let time_span = diagnostics.time_span(ctx.command_encoder(), RESOLVE_SPAN);
    let own_span = StageTimer::begin(timer, ctx.command_encoder(), false);
    let mut colors = vec![&resolved.normal.default_view];
    colors.extend(resolved.motion_vectors.as_ref().map(|m| &m.default_view));
    let mut pass = crate::compute::begin_cleared_pass(
        &mut ctx,
        "multilayer_ssao_resolve",
        &colors,
        &resolved.depth.default_view,
    );
    // Only the viewport: the stages read nothing outside it.
    let (origin, size) = (resources.origin.as_vec2(), resources.size.as_vec2());
    pass.set_viewport(origin.x, origin.y, size.x, size.y, 0.0, 1.0);
    pass.set_render_pipeline(pipeline);
    pass.set_bind_group(0, &bind_group.0, &[]);
    pass.draw(0..3, 0..1);
    drop(pass);
    own_span.end(ctx.command_encoder());
    time_span.end(ctx.command_encoder());
}
