//! The peel stage: the camera's opaque meshes rendered once per depth layer, with the
//! projection widened by the border, into the layers multi-layer HBAO reads.
//!
//! The layers are a binned render phase, [`AoPeel3d`], keyed to the camera's own
//! retained view, so Bevy's GPU preprocessing, culling and batching serve it as they
//! serve the prepass; all layers share the phase and differ only in their bind group
//! (group 0: the widened projection, the layer index, and the previous layer). Layer 0's
//! inner rectangle is then overwritten with the prepass depth (`prepass_copy.wgsl`), so
//! one layer is exactly the single-layer input and the deeper layers are peeled from it.
//! A camera whose settings need one layer and no border has no phase, no pass and no
//! texture.
//!
//! Culling uses the camera's [`Frustum`](bevy::camera::primitives::Frustum), which
//! [`widen_frusta`](frustum::widen_frusta) widens to the border after Bevy computes it, so
//! meshes that are only in the border are drawn.
//!
//! This file registers the stage, prepares each camera's bind groups, marks the cameras
//! whose layers are written in full ([`LayersWritten`]) and records the pass; the frustum
//! (`frustum.rs`), the phase (`phase.rs`), its queue (`queue.rs`), the pipelines
//! (`pipeline.rs`), the layer textures (`textures.rs`), the materials' culling and alpha
//! masks (`material.rs`) and the single-pass capture (`single_pass.rs`) have files of
//! their own. The bounds of the surfaces that can occlude, before the peel, are the `reach`
//! stage's (`src/reach/`), and the automatic count's counting after it is the
//! `layer_count` stage's (`src/layer_count/`).

mod frustum;
mod material;
mod phase;
mod pipeline;
mod queue;
mod single_pass;
mod textures;

use bevy::{
    asset::embedded_asset,
    camera::{CameraUpdateSystems, visibility::VisibilitySystems},
    core_pipeline::{
        prepass::{AlphaMask3dPrepass, Opaque3dPrepass, OpaqueNoLightmap3dBatchSetKey},
        schedule::Core3d,
    },
    pbr::{MeshPipeline, MeshPipelineSystems},
    prelude::*,
    render::{
        ExtractSchedule, Render, RenderDebugFlags, RenderStartup, RenderSystems,
        camera::TemporalJitter,
        diagnostic::RecordDiagnostics,
        render_phase::{
            AddRenderCommand, BinnedPhaseItem, BinnedRenderPhasePlugin, DrawFunctions,
            TrackedRenderPass, ViewBinnedRenderPhases,
        },
        render_resource::*,
        renderer::{RenderContext, RenderQueue, ViewQuery},
        view::ExtractedView,
    },
};

use crate::{
    MultiLayerSsao,
    budget::StageTimer,
    diagnostics::PEEL_SPAN,
    uniform::StageBindings,
    view_contracts::{
        AoView, AoViewResources, LayerTextures, LayersWritten, ReadinessSystems,
        StageBindGroupSystems,
    },
    view_contracts::{ViewCleanupSystems, remove_without_ao_view},
};
use frustum::{widen_frusta, widened_clip_from_view};
use material::{
    PeelMaskBindGroups, PeelMaterials, extract_peel_materials, prepare_peel_mask_bind_groups,
};
use phase::{AoPeel3d, DrawPeel, NewPeelPhases, PeelPhaseKinds, extract_peel_phases};
use pipeline::{PeelPipeline, init_peel_pipeline};
use queue::{LightmappedMeshes, PendingPeelQueues, extract_lightmapped_meshes, queue_peel_meshes};
use single_pass::insert_single_pass_support;
use textures::prepare_layer_textures;

pub(crate) use textures::{HALF_LAYER_FORMAT, layer_bytes};

/// The peel stage (the depth layers), added by
/// [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
pub(crate) struct PeelPlugin;

impl Plugin for PeelPlugin {
    fn build(&self, app: &mut App) {
        build(app);
    }

    fn finish(&self, app: &mut App) {
        if let Some(render_app) = crate::supported_render_app(app) {
            finish(render_app);
        }
    }
}

fn build(app: &mut App) {
    embedded_asset!(app, "peel.wgsl");
    embedded_asset!(app, "prepass_copy.wgsl");
    app.add_plugins(BinnedRenderPhasePlugin::<AoPeel3d, MeshPipeline>::new(
        RenderDebugFlags::default(),
    ))
    .add_systems(
        PostUpdate,
        widen_frusta
            .after(CameraUpdateSystems)
            .after(VisibilitySystems::UpdateFrusta)
            .before(VisibilitySystems::CheckVisibility),
    );
}

fn finish(render_app: &mut SubApp) {
    insert_single_pass_support(render_app.world_mut());
    render_app
        .init_resource::<DrawFunctions<AoPeel3d>>()
        .add_render_command::<AoPeel3d, DrawPeel>()
        .init_resource::<SpecializedMeshPipelines<PeelPipeline>>()
        .init_resource::<NewPeelPhases>()
        .init_resource::<PeelPhaseKinds>()
        .init_resource::<PendingPeelQueues>()
        .init_resource::<PeelUniforms>()
        .init_resource::<PeelMaterials>()
        .init_resource::<PeelMaskBindGroups>()
        .add_systems(RenderStartup, init_peel_pipeline.after(MeshPipelineSystems))
        .init_resource::<LightmappedMeshes>()
        .add_systems(
            ExtractSchedule,
            (
                extract_peel_phases,
                extract_peel_materials.after(extract_peel_phases),
                extract_lightmapped_meshes,
            ),
        )
        .add_systems(
            Render,
            (
                (
                    remove_without_ao_view::<PeelBindGroups>,
                    remove_without_ao_view::<LayerTextures>,
                    remove_without_ao_view::<LayersWritten>,
                )
                    .in_set(ViewCleanupSystems),
                queue_peel_meshes.in_set(RenderSystems::QueueMeshes),
                prepare_layer_textures.in_set(RenderSystems::PrepareResources),
                (prepare_peel_bind_groups, prepare_peel_mask_bind_groups)
                    .in_set(StageBindGroupSystems),
                mark_written_layers.in_set(ReadinessSystems::Layers),
            ),
        )
        .add_systems(Core3d, peel.in_set(crate::MultiLayerSsaoSystems::Peel));
}

/// Whether a camera's layers record which way each surface faces: with more than one
/// layer, for the estimators that tell an object's front from its back.
pub(crate) fn records_facing(settings: &MultiLayerSsao) -> bool {
    settings.layers.count > 1 && settings.estimator.uses_facing()
}

/// What a layer's pass reads (`PeelUniform` in `peel.wgsl`, which documents each field).
#[derive(ShaderType, Clone, Copy)]
struct PeelUniform {
    clip_from_world: Mat4,
    view_from_clip: Mat4,
    separation: f32,
    layer: u32,
    border: u32,
    slots: u32,
    origin: UVec2,
    viewport: UVec2,
    grid: UVec2,
    reach_tiles: UVec2,
}

/// Every camera's [`PeelUniform`]s, one per layer.
#[derive(Resource, Default)]
struct PeelUniforms(DynamicUniformBuffer<PeelUniform>);

/// A camera's per-layer bind groups and uniform offsets (with a single-pass capture, one
/// bind group for the capture and every layer's resolve), and the bind group that copies
/// the prepass depth into layer 0.
#[derive(Component)]
pub(crate) struct PeelBindGroups {
    layers: Vec<(BindGroup, u32)>,
    prepass_copy: BindGroup,
}

/// What a camera's peel bind groups are made of.
type PeelViewQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static AoView,
        &'static AoViewResources,
        Option<&'static LayerTextures>,
        &'static ExtractedView,
        &'static crate::view_contracts::AoInputs,
        Option<&'static TemporalJitter>,
    ),
>;

fn prepare_peel_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    queue: Res<RenderQueue>,
    pipeline: Res<PeelPipeline>,
    mut uniforms: ResMut<PeelUniforms>,
    views: PeelViewQuery,
    stale: Query<Entity, (With<PeelBindGroups>, Without<AoViewResources>)>,
) {
    let device = &bindings.device;
    for entity in &stale {
        commands.entity(entity).remove::<PeelBindGroups>();
    }
    uniforms.0.clear();
    let mut offsets = Vec::new();
    for (entity, view, resources, layers, extracted_view, _, jitter) in &views {
        let Some(layers) = layers else {
            commands.entity(entity).remove::<PeelBindGroups>();
            continue;
        };
        // The prepass, whose depth is layer 0, is drawn with the camera's temporal jitter:
        // jitter the layers alike, by the same number of pixels.
        let mut clip_from_view = extracted_view.clip_from_view;
        if let Some(jitter) = jitter {
            jitter.jitter_projection(&mut clip_from_view, resources.size.as_vec2());
        }
        let clip_from_world = widened_clip_from_view(clip_from_view, resources.size, layers.border)
            * extracted_view.world_from_view.affine().inverse();
        let view_from_clip = extracted_view.clip_from_view.inverse();
        let layer_offsets: Vec<u32> = (0..layers.count)
            .map(|layer| {
                uniforms.0.push(&PeelUniform {
                    clip_from_world,
                    view_from_clip,
                    separation: view.settings.layers.separation,
                    layer,
                    border: layers.border,
                    slots: layers.count,
                    origin: resources.origin,
                    viewport: resources.size,
                    grid: resources.size + UVec2::splat(2 * layers.border),
                    reach_tiles: layers
                        .reach
                        .as_ref()
                        .map_or(UVec2::ZERO, |reach| reach.grid),
                })
            })
            .collect();
        offsets.push((entity, layer_offsets));
    }
    uniforms.0.write_buffer(device, &queue);
    let (Some(binding), Some((_, settings_binding))) = (uniforms.0.binding(), bindings.uniforms())
    else {
        return;
    };
    let layout = bindings
        .pipeline_cache
        .get_bind_group_layout(&pipeline.layout);
    let copy_layout = bindings
        .pipeline_cache
        .get_bind_group_layout(&pipeline.prepass_copy_layout);
    let single_pass_layout = bindings
        .pipeline_cache
        .get_bind_group_layout(&pipeline.single_pass_layout);
    for (entity, layer_offsets) in offsets {
        let Ok((_, _, _, layers, _, inputs, _)) = views.get(entity) else {
            continue;
        };
        let prepass_depth = &inputs.depth;
        let Some(layers) = layers else {
            commands.entity(entity).remove::<PeelBindGroups>();
            continue;
        };
        let reach_bounds = layers
            .reach
            .as_ref()
            .map_or(&pipeline.no_reach_bounds, |reach| &reach.bounds)
            .as_entire_binding();
        let single_pass = layers.list.as_ref().map(|list| {
            device.create_bind_group(
                "multilayer_ssao_single_pass_bind_group",
                &single_pass_layout,
                &BindGroupEntries::sequential((
                    binding.clone(),
                    prepass_depth,
                    list.buffer.as_entire_binding(),
                    reach_bounds.clone(),
                )),
            )
        });
        let groups = layer_offsets
            .into_iter()
            .enumerate()
            .map(|(layer, offset)| {
                if let Some(bind_group) = &single_pass {
                    return (bind_group.clone(), offset);
                }
                let previous = match layer {
                    0 => &pipeline.no_previous_layer,
                    _ => &layers.layer_views[layer - 1],
                };
                let bind_group = device.create_bind_group(
                    "multilayer_ssao_peel_bind_group",
                    &layout,
                    &BindGroupEntries::sequential((
                        binding.clone(),
                        previous,
                        reach_bounds.clone(),
                    )),
                );
                (bind_group, offset)
            })
            .collect();
        let prepass_copy = device.create_bind_group(
            "multilayer_ssao_prepass_copy_bind_group",
            &copy_layout,
            &BindGroupEntries::sequential((settings_binding.clone(), prepass_depth)),
        );
        commands.entity(entity).insert(PeelBindGroups {
            layers: groups,
            prepass_copy,
        });
    }
}

/// What [`mark_written_layers`] reads about each camera.
type WrittenLayersQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static ExtractedView,
        Option<&'static LayerTextures>,
        Has<PeelBindGroups>,
        Has<LayersWritten>,
        Has<crate::reach::ReachBindGroup>,
    ),
>;

/// The phases [`mark_written_layers`] reads: the peel's and the prepass's two.
type LayerPhases<'w> = (
    Res<'w, ViewBinnedRenderPhases<AoPeel3d>>,
    Res<'w, ViewBinnedRenderPhases<Opaque3dPrepass>>,
    Res<'w, ViewBinnedRenderPhases<AlphaMask3dPrepass>>,
);

/// Marks a camera whose depth layers are written in full this frame ([`LayersWritten`]):
/// its peel has bind groups, its reach bounds are computed where it skips unreachable
/// surfaces, every pipeline and alpha mask of its phase is ready (a phase item whose
/// pipeline is still compiling would silently be missing from the layers), and its phase
/// holds meshes wherever the prepass draws some (in a camera's first frames the prepass
/// can have its meshes queued before the peel has any, and all of an empty phase's items
/// are ready).
fn mark_written_layers(
    mut commands: Commands,
    views: WrittenLayersQuery,
    (phases, opaque_prepass, masked_prepass): LayerPhases,
    (peel_pipeline, reach_pipeline): (Res<PeelPipeline>, Res<crate::reach::ReachPipeline>),
    pipeline_cache: Res<PipelineCache>,
    masks: Res<PeelMaskBindGroups>,
) {
    // A pipeline that failed to compile is never retried and never drawn: waiting for it
    // would keep the camera on one layer for good, so only compiling ones count.
    let compiled = |key: &OpaqueNoLightmap3dBatchSetKey| {
        !matches!(
            pipeline_cache.get_render_pipeline_state(key.pipeline),
            CachedPipelineState::Queued | CachedPipelineState::Creating(_)
        )
    };
    let ready = |key: &OpaqueNoLightmap3dBatchSetKey| {
        compiled(key)
            && key
                .material_bind_group_index
                .is_none_or(|slot| masks.contains(slot))
    };
    for (entity, view, layers, has_bind_groups, marked, has_reach) in &views {
        let written = layers.is_some_and(|layers| {
            finishing_pipeline(layers, &peel_pipeline)
                .is_some_and(|id| pipeline_cache.get_render_pipeline(id).is_some())
                // Bounds never computed would skip every surface.
                && (layers.reach.is_none()
                    || (has_reach && reach_pipeline.is_ready(&pipeline_cache)))
        }) && has_bind_groups
            // A visible mesh still waiting for its material is in no phase, but Bevy's
            // prepass leaves it out as well, so the layers agree with layer 0.
            && phases.get(&view.retained_view_entity).is_some_and(|phase| {
                phase.multidrawable_meshes.keys().all(ready)
                    && phase.batchable_meshes.keys().all(|(key, _)| ready(key))
                    && phase.unbatchable_meshes.keys().all(|(key, _)| ready(key))
            })
            // Layer 0 is the prepass depth, and the reach bounds come from it: while some of
            // the prepass's own pipelines compile (a camera's first frames), it lacks their
            // meshes, and so would the layers and the bounds. The prepass's phases must be
            // complete too, and the peel's phase must hold meshes where they hold some.
            && {
                let peel_has_meshes = phases
                    .get(&view.retained_view_entity)
                    .is_some_and(|peel| !peel.is_empty());
                let view = &view.retained_view_entity;
                prepass_complete(&opaque_prepass, view, &compiled, peel_has_meshes)
                    && prepass_complete(&masked_prepass, view, &compiled, peel_has_meshes)
            };
        if written && !marked {
            commands.entity(entity).insert(LayersWritten);
        } else if !written && marked {
            commands.entity(entity).remove::<LayersWritten>();
        }
    }
}

/// Whether `view`'s prepass phase of `P` is complete for the layers: every pipeline in it
/// compiled, and, if it holds meshes, the peel's phase holds some too.
fn prepass_complete<P: BinnedPhaseItem<BatchSetKey = OpaqueNoLightmap3dBatchSetKey>>(
    phases: &ViewBinnedRenderPhases<P>,
    view: &bevy::render::view::RetainedViewEntity,
    compiled: &impl Fn(&OpaqueNoLightmap3dBatchSetKey) -> bool,
    peel_has_meshes: bool,
) -> bool {
    phases.get(view).is_none_or(|prepass| {
        prepass.multidrawable_meshes.keys().all(compiled)
            && prepass
                .batchable_meshes
                .keys()
                .all(|(key, _)| compiled(key))
            && prepass
                .unbatchable_meshes
                .keys()
                .all(|(key, _)| compiled(key))
            && (prepass.is_empty() || peel_has_meshes)
    })
}

/// The pipeline that finishes a camera's layers after its phase is drawn: the prepass
/// copy into layer 0 when peeling, the resolve of the lists in one pass (`None` where the
/// GPU cannot run it, which no camera then asks for).
fn finishing_pipeline(
    layers: &LayerTextures,
    pipeline: &PeelPipeline,
) -> Option<CachedRenderPipelineId> {
    let facing = layers.facing.is_some();
    match layers.list {
        Some(_) => pipeline.resolve(facing),
        None => Some(pipeline.prepass_copy(facing)),
    }
}

/// What the peel reads about its camera: the layers, their bind groups, and whether the
/// reach bounds it reads were computed.
type PeelView = (
    &'static ExtractedView,
    &'static AoViewResources,
    Option<&'static LayerTextures>,
    &'static PeelBindGroups,
    Has<crate::reach::ReachBindGroup>,
    Option<&'static StageTimer>,
);

/// The `Core3d` system of the peel stage: one depth-only pass per layer, after the
/// prepass (whose GPU preprocessing and culling it shares) and before the AO
/// stages, layer 0's inner rectangle then overwritten with the prepass depth, so every
/// layer behind it is peeled from exactly what single-layer AO sees. With a single-pass
/// capture, one pass fills the lists of surfaces instead, and one full-screen pass per
/// layer reads them into the layers.
pub(crate) fn peel(
    world: &World,
    view: ViewQuery<PeelView>,
    phases: Res<ViewBinnedRenderPhases<AoPeel3d>>,
    (peel_pipeline, reach_pipeline): (Res<PeelPipeline>, Res<crate::reach::ReachPipeline>),
    pipeline_cache: Res<PipelineCache>,
    mut ctx: RenderContext,
) {
    let view_entity = view.entity();
    let (extracted_view, resources, layers, bind_groups, has_reach, timer) = view.into_inner();
    let Some(layers) = layers else {
        return;
    };
    // Bounds never computed would skip every surface.
    if layers.reach.is_some() && (!has_reach || !reach_pipeline.is_ready(&pipeline_cache)) {
        return;
    }
    let (Some(phase), Some(finish)) = (
        phases.get(&extracted_view.retained_view_entity),
        finishing_pipeline(layers, &peel_pipeline)
            .and_then(|id| pipeline_cache.get_render_pipeline(id)),
    ) else {
        return;
    };
    let diagnostics = ctx.diagnostic_recorder();
    let diagnostics = diagnostics.as_deref();
    let time_span = diagnostics.time_span(ctx.command_encoder(), PEEL_SPAN);
    let own_span = StageTimer::begin(timer, ctx.command_encoder(), false);
    if let Some(list) = &layers.list {
        ctx.command_encoder().clear_buffer(&list.buffer, 0, None);
        // The list's order, not the depth test, keeps the nearest surfaces: layer 0's
        // view is attached only to give the pass its size, and the resolve overwrites it.
        let mut pass = begin_layer_pass(&mut ctx, layers, 0, false);
        render_phase(&mut pass, phase, world, view_entity, &bind_groups.layers[0]);
        drop(pass);
        for (layer, (bind_group, offset)) in bind_groups.layers.iter().enumerate() {
            let mut pass = begin_layer_pass(&mut ctx, layers, layer, true);
            pass.set_render_pipeline(finish);
            pass.set_bind_group(0, bind_group, &[*offset]);
            pass.draw(0..3, 0..1);
        }
    } else {
        let inner = resources.size.as_vec2();
        let border = layers.border as f32;
        for (layer, bind_group) in bind_groups.layers.iter().enumerate() {
            let mut pass = begin_layer_pass(&mut ctx, layers, layer, true);
            render_phase(&mut pass, phase, world, view_entity, bind_group);
            if layer == 0 {
                pass.set_viewport(border, border, inner.x, inner.y, 0.0, 1.0);
                pass.set_render_pipeline(finish);
                pass.set_bind_group(0, &bind_groups.prepass_copy, &[resources.uniform_offset]);
                pass.draw(0..3, 0..1);
            }
        }
    }
    own_span.end(ctx.command_encoder());
    time_span.end(ctx.command_encoder());
}

/// Draws the camera's peel phase with `layer`'s group 0.
fn render_phase<'w>(
    pass: &mut TrackedRenderPass<'w>,
    phase: &'w bevy::render::render_phase::BinnedRenderPhase<AoPeel3d>,
    world: &'w World,
    view_entity: Entity,
    (bind_group, offset): &'w (BindGroup, u32),
) {
    pass.set_bind_group(0, bind_group, &[*offset]);
    if let Err(error) = phase.render(pass, world, view_entity) {
        error!("MultiLayerSsao peel pass failed: {error:?}");
    }
}

/// A render pass into `layer`'s depth, cleared to "nothing", and into its facing when the
/// layers record facing and `with_facing`.
fn begin_layer_pass<'a>(
    ctx: &'a mut RenderContext,
    layers: &'a LayerTextures,
    layer: usize,
    with_facing: bool,
) -> TrackedRenderPass<'a> {
    let facing: Vec<&TextureView> = layers
        .facing
        .iter()
        .filter(|_| with_facing)
        .map(|facing| &facing.layer_views[layer])
        .collect();
    crate::compute::begin_cleared_pass(
        ctx,
        "multilayer_ssao_peel",
        &facing,
        &layers.layer_views[layer],
    )
}
