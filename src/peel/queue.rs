//! Queuing the peel phases: the meshes the prepass draws, each with the peel pipeline it
//! needs, added to every camera's phase as Bevy's prepass queue adds them; and the meshes
//! left out of the layers (lightmapped ones).

use bevy::{
    core_pipeline::prepass::{
        MotionVectorPrepass, OpaqueNoLightmap3dBatchSetKey, OpaqueNoLightmap3dBinKey,
    },
    ecs::system::SystemParam,
    material::RenderPhaseType,
    pbr::{
        Lightmap, MeshPipelineKey, PreparedMaterial, RenderMaterialInstances, RenderMeshInstances,
    },
    platform::collections::HashSet,
    prelude::*,
    render::{
        Extract,
        batching::gpu_preprocessing::GpuPreprocessingSupport,
        camera::{DirtySpecializations, PendingQueues},
        erased_render_asset::ErasedRenderAssets,
        mesh::{RenderMesh, allocator::MeshAllocator},
        render_asset::RenderAssets,
        render_phase::{BinnedRenderPhaseType, DrawFunctions, ViewBinnedRenderPhases},
        render_resource::{Face, PipelineCache, SpecializedMeshPipelines},
        sync_world::MainEntity,
        view::{ExtractedView, RenderVisibleEntities, RetainedViewEntity},
    },
};

use super::{
    material::PeelMaterials,
    phase::{AoPeel3d, DrawPeel, NewPeelPhases, PeelPhaseKinds},
    pipeline::{MaskUv, PeelPipeline, PeelPipelineKey},
};

/// Meshes whose assets were not ready when they were queued.
#[derive(Resource, Default, Deref, DerefMut)]
pub(super) struct PendingPeelQueues(pub(super) PendingQueues);

/// What [`queue_peel_meshes`] reads about meshes and materials.
#[derive(SystemParam)]
pub(super) struct PeelQueueParams<'w> {
    draw_functions: Res<'w, DrawFunctions<AoPeel3d>>,
    pipeline: Res<'w, PeelPipeline>,
    pipeline_cache: Res<'w, PipelineCache>,
    render_meshes: Res<'w, RenderAssets<RenderMesh>>,
    render_mesh_instances: Res<'w, RenderMeshInstances>,
    render_materials: Res<'w, ErasedRenderAssets<PreparedMaterial>>,
    render_material_instances: Res<'w, RenderMaterialInstances>,
    mesh_allocator: Res<'w, MeshAllocator>,
    gpu_preprocessing_support: Res<'w, GpuPreprocessingSupport>,
    dirty_specializations: Res<'w, DirtySpecializations>,
    lightmapped: Res<'w, LightmappedMeshes>,
    peel_materials: Res<'w, PeelMaterials>,
}

/// Meshes with a [`Lightmap`]: left out of the layers. Bevy binds their lightmap with
/// the mesh bind group once it is loaded, and which layout that needs is not public.
#[derive(Resource, Default)]
pub(super) struct LightmappedMeshes(HashSet<MainEntity>);

type LightmappedFilter = (With<Mesh3d>, With<Lightmap>);

pub(super) fn extract_lightmapped_meshes(
    meshes: Extract<Query<Entity, LightmappedFilter>>,
    mut lightmapped: ResMut<LightmappedMeshes>,
) {
    lightmapped.0.clear();
    lightmapped.0.extend(meshes.iter().map(MainEntity::from));
}

/// Adds the meshes the prepass draws (opaque and alpha-masked materials) to the peel
/// phases, as Bevy's prepass queue does: newly visible and changed meshes, and every
/// visible mesh of a phase created this frame.
pub(super) fn queue_peel_meshes(
    params: PeelQueueParams,
    mut pipelines: ResMut<SpecializedMeshPipelines<PeelPipeline>>,
    mut phases: ResMut<ViewBinnedRenderPhases<AoPeel3d>>,
    mut new_phases: ResMut<NewPeelPhases>,
    mut pending_queues: ResMut<PendingPeelQueues>,
    kinds: Res<PeelPhaseKinds>,
    views: Query<(
        &ExtractedView,
        &RenderVisibleEntities,
        Has<MotionVectorPrepass>,
    )>,
) {
    let draw_function = params.draw_functions.read().id::<DrawPeel>();
    let live: HashSet<RetainedViewEntity> = phases.keys().copied().collect();
    pending_queues.expire_stale_views(&live);
    for (view, visible_entities, motion_vectors) in &views {
        let Some(phase) = phases.get_mut(&view.retained_view_entity) else {
            continue;
        };
        let Some(visible_meshes) = visible_entities.get::<Mesh3d>() else {
            continue;
        };
        let kind = kinds
            .0
            .get(&view.retained_view_entity)
            .copied()
            .unwrap_or_default();
        let pending = pending_queues.prepare_for_new_frame(view.retained_view_entity);
        let to_queue: Vec<(Entity, MainEntity)> = if new_phases.0.remove(&view.retained_view_entity)
        {
            visible_meshes
                .iter_visible()
                .map(|(e, m)| (*e, *m))
                .collect()
        } else {
            for main_entity in params
                .dirty_specializations
                .iter_to_dequeue(view.retained_view_entity, visible_meshes)
            {
                phase.remove(*main_entity);
            }
            params
                .dirty_specializations
                .iter_to_queue(
                    view.retained_view_entity,
                    visible_meshes,
                    &pending.prev_frame,
                )
                .map(|(e, m)| (*e, *m))
                .collect()
        };
        for (render_entity, main_entity) in to_queue {
            let (Some(material_instance), Some(mesh_instance)) = (
                params.render_material_instances.instances.get(&main_entity),
                params
                    .render_mesh_instances
                    .render_mesh_queue_data(main_entity),
            ) else {
                pending.current_frame.insert((render_entity, main_entity));
                continue;
            };
            let Some(material) = params.render_materials.get(material_instance.asset_id) else {
                pending.current_frame.insert((render_entity, main_entity));
                continue;
            };
            // What the prepass leaves out.
            if !matches!(
                material.properties.render_phase_type,
                RenderPhaseType::Opaque | RenderPhaseType::AlphaMask
            ) || !material.properties.prepass_enabled
                || material.properties.reads_view_transmission_texture
                || params.lightmapped.0.contains(&main_entity)
            {
                continue;
            }
            let mesh_id = mesh_instance.mesh_asset_id();
            let (Some(mesh), Some(slabs)) = (
                params.render_meshes.get(mesh_id),
                params.mesh_allocator.mesh_slabs(&mesh_id),
            ) else {
                continue;
            };
            let mut mesh_key = MeshPipelineKey::from_bits_retain(mesh.key_bits.bits());
            // `SetMeshBindGroup` binds the motion-vector variant of skinned and morphed
            // meshes' bind groups when the view has a motion vector prepass.
            if motion_vectors {
                mesh_key |= MeshPipelineKey::MOTION_VECTOR_PREPASS;
            }
            let (peel_material, mask_slot) = params.peel_materials.get(main_entity);
            let layer_0_cull =
                peel_material
                    .cull_mode
                    .map(|face| match (face, view.invert_culling) {
                        (Face::Back, true) => Face::Front,
                        (Face::Front, true) => Face::Back,
                        (face, false) => face,
                    });
            let key = PeelPipelineKey {
                mesh_key,
                layer_0_cull,
                alpha_mask: peel_material
                    .mask
                    .filter(|_| mask_slot.is_some())
                    .map(|mask| if mask.uv_b { MaskUv::Uv1 } else { MaskUv::Uv0 }),
                facing: kind.facing,
                single_pass: kind.single_pass,
            };
            let pipeline_id = match pipelines.specialize(
                &params.pipeline_cache,
                &params.pipeline,
                key,
                &mesh.layout,
            ) {
                Ok(id) => id,
                Err(error) => {
                    error!("MultiLayerSsao cannot peel a mesh: {error}");
                    continue;
                }
            };
            phase.add(
                OpaqueNoLightmap3dBatchSetKey {
                    pipeline: pipeline_id,
                    draw_function,
                    material_bind_group_index: mask_slot,
                    slabs,
                },
                OpaqueNoLightmap3dBinKey {
                    asset_id: mesh_id.into(),
                },
                (render_entity, main_entity),
                mesh_instance.current_uniform_index,
                BinnedRenderPhaseType::mesh(
                    mesh_instance.should_batch(),
                    &params.gpu_preprocessing_support,
                ),
            );
        }
    }
}
