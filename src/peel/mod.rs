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
//! Culling uses the camera's [`Frustum`], which [`widen_frusta`] widens to the border
//! after Bevy computes it, so meshes that are only in the border are drawn.

mod material;

use core::ops::Range;

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    camera::{CameraUpdateSystems, Projection, primitives::Frustum, visibility::VisibilitySystems},
    core_pipeline::{
        FullscreenShader,
        prepass::{
            DepthPrepass, MotionVectorPrepass, NormalPrepass, OpaqueNoLightmap3dBatchSetKey,
            OpaqueNoLightmap3dBinKey, ViewPrepassTextures,
        },
        schedule::Core3d,
    },
    ecs::system::SystemParam,
    material::RenderPhaseType,
    math::primitives::ViewFrustum,
    mesh::MeshVertexBufferLayoutRef,
    pbr::{
        DrawMesh, Lightmap, MeshPipeline, MeshPipelineKey, MeshPipelineSystems,
        MeshPipelineViewLayoutKey, PreparedMaterial, RenderMaterialInstances, RenderMeshInstances,
        SetMeshBindGroup, SetMeshViewEmptyBindGroup, setup_morph_and_skinning_defs,
    },
    platform::collections::HashSet,
    prelude::*,
    render::{
        Extract, ExtractSchedule, Render, RenderDebugFlags, RenderStartup, RenderSystems,
        batching::gpu_preprocessing::{GpuPreprocessingMode, GpuPreprocessingSupport},
        camera::{DirtySpecializations, PendingQueues, TemporalJitter},
        diagnostic::RecordDiagnostics,
        erased_render_asset::ErasedRenderAssets,
        mesh::{RenderMesh, allocator::MeshAllocator},
        render_asset::RenderAssets,
        render_phase::{
            AddRenderCommand, BinnedPhaseItem, BinnedRenderPhasePlugin, BinnedRenderPhaseType,
            CachedRenderPipelinePhaseItem, DrawFunctionId, DrawFunctions, PhaseItem,
            PhaseItemExtraIndex, SetItemPipeline, ViewBinnedRenderPhases,
        },
        render_resource::{
            binding_types::{texture_depth_2d, uniform_buffer},
            *,
        },
        renderer::{RenderContext, RenderDevice, RenderQueue, ViewQuery},
        sync_world::MainEntity,
        view::{ExtractedView, Msaa, NoIndirectDrawing, RenderVisibleEntities, RetainedViewEntity},
    },
};

use crate::{
    MultiLayerSsao,
    diagnostics::PEEL_SPAN,
    extract::{SsaoView, gets_ambient_occlusion},
    prepare::{SsaoUniform, SsaoViewResources, StageBindings},
};
use material::{
    PeelMaskBindGroups, PeelMaterials, SetPeelMaskBindGroup, extract_peel_materials,
    prepare_peel_mask_bind_groups,
};

pub(crate) fn build(app: &mut App) {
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

pub(crate) fn finish(render_app: &mut SubApp) {
    render_app
        .init_resource::<DrawFunctions<AoPeel3d>>()
        .add_render_command::<AoPeel3d, DrawPeel>()
        .init_resource::<SpecializedMeshPipelines<PeelPipeline>>()
        .init_resource::<NewPeelPhases>()
        .init_resource::<PeelPhaseFacing>()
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
                queue_peel_meshes.in_set(RenderSystems::QueueMeshes),
                (prepare_peel_bind_groups, prepare_peel_mask_bind_groups)
                    .in_set(crate::prepare::StageBindGroupSystems),
                mark_written_layers
                    .in_set(RenderSystems::PrepareBindGroups)
                    .after(prepare_peel_bind_groups)
                    .after(prepare_peel_mask_bind_groups)
                    .after(crate::downsample::prepare_downsample_bind_groups)
                    .before(crate::hbao::prepare_hbao_bind_groups),
            ),
        )
        .add_systems(Core3d, peel.in_set(crate::MultiLayerSsaoSystems::Peel));
}

/// Widens the culling frustum of every camera whose layers have a border, so meshes that
/// are only in the border reach the peel phase; puts back the plain frustum once a camera
/// no longer needs it. Runs every frame after Bevy's `update_frusta`, which recomputes
/// the frustum only when the camera moves or its projection changes.
fn widen_frusta(mut commands: Commands, mut cameras: FrustumQuery) {
    for (entity, camera, transform, projection, mut frustum, settings, widened, usable) in
        &mut cameras
    {
        let size = camera.physical_viewport_size().unwrap_or_default();
        let border = settings
            .filter(|_| gets_ambient_occlusion(camera, usable.0, usable.1, usable.2))
            .map(MultiLayerSsao::clamped)
            .filter(|settings| settings.peels(size.x))
            .map_or(0, |settings| settings.border_pixels(size.x));
        if border == 0 {
            if widened {
                *frustum = projection.compute_frustum(transform);
                commands.entity(entity).remove::<WidenedFrustum>();
            }
            continue;
        }
        let clip_from_world = widened_clip_from_view(projection.get_clip_from_view(), size, border)
            * transform.affine().inverse();
        *frustum = Frustum(ViewFrustum::from_clip_from_world_custom_far(
            &clip_from_world,
            &transform.translation(),
            &transform.back(),
            projection.far(),
        ));
        if !widened {
            commands.entity(entity).insert(WidenedFrustum);
        }
    }
}

/// The cameras [`widen_frusta`] looks after: those with our component, and those whose
/// frustum it widened.
type FrustumQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static Camera,
        &'static GlobalTransform,
        &'static Projection,
        &'static mut Frustum,
        Option<&'static MultiLayerSsao>,
        Has<WidenedFrustum>,
        UsableCamera,
    ),
    Or<(With<MultiLayerSsao>, With<WidenedFrustum>)>,
>;

/// What [`gets_ambient_occlusion`] asks of a camera besides the camera itself.
type UsableCamera = (Option<&'static Msaa>, Has<DepthPrepass>, Has<NormalPrepass>);

/// Marks a camera whose [`Frustum`] [`widen_frusta`] has widened.
#[derive(Component)]
struct WidenedFrustum;

/// `clip_from_view` scaled in x and y so that a `size` viewport covers the inner
/// rectangle of `size + 2 · border` pixels: viewport pixel `i` lands on pixel
/// `i + border`, at the same depth.
pub(crate) fn widened_clip_from_view(clip_from_view: Mat4, size: UVec2, border: u32) -> Mat4 {
    let size = size.as_vec2();
    let scale = size / (size + Vec2::splat(2.0 * border as f32));
    Mat4::from_scale(scale.extend(1.0)) * clip_from_view
}

/// The depth-peeling phase: a camera's opaque and alpha-masked meshes, rendered once per
/// layer. Alpha-masked items carry their mask's slot in the batch set key's
/// `material_bind_group_index`, so items with different masks never share a draw.
pub(crate) struct AoPeel3d {
    batch_set_key: OpaqueNoLightmap3dBatchSetKey,
    representative_entity: (Entity, MainEntity),
    batch_range: Range<u32>,
    extra_index: PhaseItemExtraIndex,
}

impl PhaseItem for AoPeel3d {
    fn entity(&self) -> Entity {
        self.representative_entity.0
    }

    fn main_entity(&self) -> MainEntity {
        self.representative_entity.1
    }

    fn draw_function(&self) -> DrawFunctionId {
        self.batch_set_key.draw_function
    }

    fn batch_range(&self) -> &Range<u32> {
        &self.batch_range
    }

    fn batch_range_mut(&mut self) -> &mut Range<u32> {
        &mut self.batch_range
    }

    fn extra_index(&self) -> PhaseItemExtraIndex {
        self.extra_index.clone()
    }

    fn batch_range_and_extra_index_mut(&mut self) -> (&mut Range<u32>, &mut PhaseItemExtraIndex) {
        (&mut self.batch_range, &mut self.extra_index)
    }
}

impl AoPeel3d {
    /// The slot of the item's alpha mask ([`material`]), if it has one.
    fn mask_slot(&self) -> Option<u32> {
        self.batch_set_key.material_bind_group_index
    }
}

impl BinnedPhaseItem for AoPeel3d {
    type BatchSetKey = OpaqueNoLightmap3dBatchSetKey;
    type BinKey = OpaqueNoLightmap3dBinKey;

    fn new(
        batch_set_key: Self::BatchSetKey,
        _bin_key: Self::BinKey,
        representative_entity: (Entity, MainEntity),
        batch_range: Range<u32>,
        extra_index: PhaseItemExtraIndex,
    ) -> Self {
        Self {
            batch_set_key,
            representative_entity,
            batch_range,
            extra_index,
        }
    }
}

impl CachedRenderPipelinePhaseItem for AoPeel3d {
    fn cached_pipeline(&self) -> CachedRenderPipelineId {
        self.batch_set_key.pipeline
    }
}

/// How a peel item is drawn. Group 0 (the layer's bind group) is set by [`peel`] before
/// the phase renders, once per layer; pipelines of the phase share its layout, so it
/// stays bound. Group 3 is the alpha mask, for masked items only.
type DrawPeel = (
    SetItemPipeline,
    SetMeshViewEmptyBindGroup<1>,
    SetMeshBindGroup<2>,
    SetPeelMaskBindGroup<3>,
    DrawMesh,
);

/// What a layer's pass reads (`PeelUniform` in `peel.wgsl`).
#[derive(ShaderType, Clone, Copy)]
struct PeelUniform {
    clip_from_world: Mat4,
    view_from_clip: Mat4,
    separation: f32,
    layer: u32,
}

/// Every camera's [`PeelUniform`]s, one per layer.
#[derive(Resource, Default)]
struct PeelUniforms(DynamicUniformBuffer<PeelUniform>);

/// The peel's mesh pipelines, specialized per mesh layout.
#[derive(Resource)]
pub(crate) struct PeelPipeline {
    mesh_pipeline: MeshPipeline,
    layout: BindGroupLayoutDescriptor,
    empty_layout: BindGroupLayoutDescriptor,
    /// Group 3 of alpha-masked items' pipelines.
    mask_layout: BindGroupLayoutDescriptor,
    shader: Handle<Shader>,
    /// Stands in for the previous layer in layer 0's bind group, which reads none.
    no_previous_layer: TextureView,
    /// Writes the prepass depth into layer 0's inner rectangle: without, and with, the
    /// facing attachment (which it leaves as the peel wrote it).
    prepass_copy: CachedRenderPipelineId,
    prepass_copy_with_facing: CachedRenderPipelineId,
    prepass_copy_layout: BindGroupLayoutDescriptor,
}

/// The format of the layers' facing attachment (1 = front face).
const FACING_FORMAT: TextureFormat = TextureFormat::R8Uint;

impl PeelPipeline {
    /// The prepass copy that fits a pass with (`facing`) or without the facing attachment.
    fn prepass_copy(&self, facing: bool) -> CachedRenderPipelineId {
        if facing {
            self.prepass_copy_with_facing
        } else {
            self.prepass_copy
        }
    }
}

fn init_peel_pipeline(world: &mut World) {
    let mesh_pipeline = world.resource::<MeshPipeline>().clone();
    let layout = BindGroupLayoutDescriptor::new(
        "multilayer_ssao_peel_bind_group_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::VERTEX_FRAGMENT,
            (uniform_buffer::<PeelUniform>(true), texture_depth_2d()),
        ),
    );
    let empty_layout = mesh_pipeline
        .get_view_layout(MeshPipelineViewLayoutKey::empty())
        .empty_layout;
    let no_previous_layer = world
        .resource::<RenderDevice>()
        .create_texture(&TextureDescriptor {
            label: Some("multilayer_ssao_no_previous_layer"),
            size: Extent3d {
                width: 1,
                height: 1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: TextureDimension::D2,
            format: TextureFormat::Depth32Float,
            usage: TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        })
        .create_view(&TextureViewDescriptor::default());
    let shader = load_embedded_asset!(world, "peel.wgsl");
    let prepass_copy_layout = BindGroupLayoutDescriptor::new(
        "multilayer_ssao_prepass_copy_bind_group_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::FRAGMENT,
            (uniform_buffer::<SsaoUniform>(true), texture_depth_2d()),
        ),
    );
    let copy_shader = load_embedded_asset!(world, "prepass_copy.wgsl");
    let fullscreen = world.resource::<FullscreenShader>().to_vertex_state();
    let queue_prepass_copy = |label: &'static str, targets: Vec<Option<ColorTargetState>>| {
        world
            .resource::<PipelineCache>()
            .queue_render_pipeline(RenderPipelineDescriptor {
                label: Some(label.into()),
                layout: vec![prepass_copy_layout.clone()],
                vertex: fullscreen.clone(),
                fragment: Some(FragmentState {
                    shader: copy_shader.clone(),
                    entry_point: Some("copy_prepass_depth".into()),
                    targets,
                    ..default()
                }),
                depth_stencil: Some(DepthStencilState {
                    format: TextureFormat::Depth32Float,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(CompareFunction::Always),
                    stencil: StencilState::default(),
                    bias: DepthBiasState::default(),
                }),
                ..default()
            })
    };
    let prepass_copy = queue_prepass_copy("multilayer_ssao_prepass_copy_pipeline", vec![]);
    // Layer 0's facing inside the viewport stays the peel's: its first surface is the
    // prepass's wherever the peel draws what the prepass draws.
    let prepass_copy_with_facing = queue_prepass_copy(
        "multilayer_ssao_prepass_copy_with_facing_pipeline",
        vec![Some(ColorTargetState {
            format: FACING_FORMAT,
            blend: None,
            write_mask: ColorWrites::empty(),
        })],
    );
    world.insert_resource(PeelPipeline {
        mesh_pipeline,
        layout,
        empty_layout,
        mask_layout: material::mask_layout(),
        shader,
        no_previous_layer,
        prepass_copy,
        prepass_copy_with_facing,
        prepass_copy_layout,
    });
}

/// What a peel pipeline depends on besides the mesh's vertex layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) struct PeelPipelineKey {
    mesh_key: MeshPipelineKey,
    /// The faces layer 0 culls, as the prepass would (already flipped for views that
    /// invert culling).
    layer_0_cull: Option<Face>,
    /// The material has an alpha mask (group 3), read with which UV set.
    alpha_mask: Option<MaskUv>,
    /// The layers record which way each surface faces (a colour attachment).
    facing: bool,
}

/// The UV set an alpha mask's texture is read with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum MaskUv {
    Uv0,
    Uv1,
}

impl SpecializedMeshPipeline for PeelPipeline {
    type Key = PeelPipelineKey;

    fn specialize(
        &self,
        peel_key: Self::Key,
        layout: &MeshVertexBufferLayoutRef,
    ) -> Result<RenderPipelineDescriptor, SpecializedMeshPipelineError> {
        let key = peel_key.mesh_key;
        let mut shader_defs = Vec::new();
        let mut vertex_attributes = vec![Mesh::ATTRIBUTE_POSITION.at_shader_location(0)];
        // Skinned and morphed meshes get the mesh bind group layout (group 2) that
        // `SetMeshBindGroup` binds for them, and their joint attributes.
        let mesh_layout = setup_morph_and_skinning_defs(
            &self.mesh_pipeline.mesh_layouts,
            layout,
            1,
            &key,
            &mut shader_defs,
            &mut vertex_attributes,
            self.mesh_pipeline.skins_use_uniform_buffers,
        );
        if let Some(batch_size) = self.mesh_pipeline.per_object_buffer_batch_size {
            shader_defs.push(bevy::shader::ShaderDefVal::UInt(
                "PER_OBJECT_BUFFER_BATCH_SIZE".into(),
                batch_size,
            ));
        }
        // Culling applies to triangles only; lines and points are always front-facing.
        let triangles = matches!(
            key.primitive_topology(),
            PrimitiveTopology::TriangleList | PrimitiveTopology::TriangleStrip
        );
        match peel_key.layer_0_cull.filter(|_| triangles) {
            Some(Face::Back) => shader_defs.push("CULL_BACK_IN_LAYER_0".into()),
            Some(Face::Front) => shader_defs.push("CULL_FRONT_IN_LAYER_0".into()),
            None => {}
        }
        let mut bind_group_layouts =
            vec![self.layout.clone(), self.empty_layout.clone(), mesh_layout];
        if let Some(uv) = peel_key.alpha_mask {
            shader_defs.push("ALPHA_MASK".into());
            let uv = match uv {
                MaskUv::Uv0 => Mesh::ATTRIBUTE_UV_0,
                MaskUv::Uv1 => Mesh::ATTRIBUTE_UV_1,
            };
            // Without UVs the base colour's alpha alone decides.
            if layout.0.contains(uv) {
                shader_defs.push("VERTEX_UVS".into());
                vertex_attributes.push(uv.at_shader_location(3));
            }
            bind_group_layouts.push(self.mask_layout.clone());
        }
        let mut targets = Vec::new();
        if peel_key.facing {
            shader_defs.push("LAYER_FACING".into());
            targets.push(Some(ColorTargetState {
                format: FACING_FORMAT,
                blend: None,
                write_mask: ColorWrites::ALL,
            }));
        }
        let vertex_buffer_layout = layout.0.get_layout(&vertex_attributes)?;
        Ok(RenderPipelineDescriptor {
            label: Some("multilayer_ssao_peel_pipeline".into()),
            layout: bind_group_layouts,
            vertex: VertexState {
                shader: self.shader.clone(),
                shader_defs: shader_defs.clone(),
                entry_point: Some("vertex".into()),
                buffers: vec![vertex_buffer_layout],
            },
            fragment: Some(FragmentState {
                shader: self.shader.clone(),
                shader_defs,
                entry_point: Some("fragment".into()),
                targets,
            }),
            primitive: PrimitiveState {
                topology: key.primitive_topology(),
                strip_index_format: key.strip_index_format(),
                // Back faces too: behind a closed object's front lies its back. Layer 0
                // culls in the fragment shader instead, as the material says.
                cull_mode: None,
                ..default()
            },
            depth_stencil: Some(DepthStencilState {
                format: TextureFormat::Depth32Float,
                depth_write_enabled: Some(true),
                depth_compare: Some(CompareFunction::GreaterEqual),
                stencil: StencilState::default(),
                bias: DepthBiasState::default(),
            }),
            ..default()
        })
    }
}

/// Peel phases created this frame: their views' meshes are all queued, not only the
/// newly visible ones.
#[derive(Resource, Default)]
struct NewPeelPhases(HashSet<RetainedViewEntity>);

/// The peel phases whose layers record facing. Every item of a phase draws into the same
/// attachments, so a view whose facing changes gets a new phase, queued in full.
#[derive(Resource, Default)]
struct PeelPhaseFacing(HashSet<RetainedViewEntity>);

/// Meshes whose assets were not ready when they were queued.
#[derive(Resource, Default, Deref, DerefMut)]
struct PendingPeelQueues(PendingQueues);

type PeelCameraQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static Camera,
        &'static MultiLayerSsao,
        Has<NoIndirectDrawing>,
        UsableCamera,
    ),
>;

/// Creates a peel phase for every camera that gets AO and whose settings need layers,
/// and drops the others.
fn extract_peel_phases(
    cameras: Extract<PeelCameraQuery>,
    mut phases: ResMut<ViewBinnedRenderPhases<AoPeel3d>>,
    mut new_phases: ResMut<NewPeelPhases>,
    mut facing_phases: ResMut<PeelPhaseFacing>,
    gpu_preprocessing_support: Res<GpuPreprocessingSupport>,
    mut live: Local<HashSet<RetainedViewEntity>>,
) {
    live.clear();
    for (entity, camera, settings, no_indirect_drawing, (msaa, depth, normal)) in &cameras {
        let width = camera.physical_viewport_size().map_or(0, |size| size.x);
        let settings = settings.clamped();
        if !gets_ambient_occlusion(camera, msaa, depth, normal) || !settings.peels(width) {
            continue;
        }
        let view = RetainedViewEntity::new(entity.into(), None, 0);
        let facing = records_facing(&settings);
        if facing != facing_phases.0.contains(&view) {
            phases.remove(&view);
            if facing {
                facing_phases.0.insert(view);
            } else {
                facing_phases.0.remove(&view);
            }
        }
        if !phases.contains_key(&view) {
            new_phases.0.insert(view);
        }
        let mode = gpu_preprocessing_support.min(if no_indirect_drawing {
            GpuPreprocessingMode::PreprocessingOnly
        } else {
            GpuPreprocessingMode::Culling
        });
        phases.prepare_for_new_frame(view, mode);
        live.insert(view);
    }
    phases.retain(|view, _| live.contains(view));
    new_phases.0.retain(|view| live.contains(view));
    facing_phases.0.retain(|view| live.contains(view));
}

/// Whether a camera's layers record which way each surface faces: with more than one
/// layer, for the estimators that tell an object's front from its back.
pub(crate) fn records_facing(settings: &MultiLayerSsao) -> bool {
    settings.layers > 1 && settings.estimator.uses_facing()
}

/// What [`queue_peel_meshes`] reads about meshes and materials.
#[derive(SystemParam)]
struct PeelQueueParams<'w> {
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
struct LightmappedMeshes(HashSet<MainEntity>);

type LightmappedFilter = (With<Mesh3d>, With<Lightmap>);

fn extract_lightmapped_meshes(
    meshes: Extract<Query<Entity, LightmappedFilter>>,
    mut lightmapped: ResMut<LightmappedMeshes>,
) {
    lightmapped.0.clear();
    lightmapped.0.extend(meshes.iter().map(MainEntity::from));
}

/// Adds the meshes the prepass draws (opaque and alpha-masked materials) to the peel
/// phases, as Bevy's prepass queue does: newly visible and changed meshes, and every
/// visible mesh of a phase created this frame.
fn queue_peel_meshes(
    params: PeelQueueParams,
    mut pipelines: ResMut<SpecializedMeshPipelines<PeelPipeline>>,
    mut phases: ResMut<ViewBinnedRenderPhases<AoPeel3d>>,
    mut new_phases: ResMut<NewPeelPhases>,
    mut pending_queues: ResMut<PendingPeelQueues>,
    facing_phases: Res<PeelPhaseFacing>,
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
        let facing = facing_phases.0.contains(&view.retained_view_entity);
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
                facing,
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

/// A camera's per-layer bind groups and uniform offsets, and the bind group that copies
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
        &'static SsaoView,
        &'static SsaoViewResources,
        &'static ExtractedView,
        &'static ViewPrepassTextures,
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
    stale: Query<Entity, (With<PeelBindGroups>, Without<SsaoViewResources>)>,
) {
    let device = &bindings.device;
    for entity in &stale {
        commands.entity(entity).remove::<PeelBindGroups>();
    }
    uniforms.0.clear();
    let mut offsets = Vec::new();
    for (entity, view, resources, extracted_view, _, jitter) in &views {
        let Some(layers) = &resources.layers else {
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
                    separation: view.settings.layer_separation,
                    layer,
                })
            })
            .collect();
        offsets.push((entity, layer_offsets));
    }
    uniforms.0.write_buffer(device, &queue);
    let (Some(binding), Some((_, ssao_binding))) = (uniforms.0.binding(), bindings.uniforms())
    else {
        return;
    };
    let layout = bindings
        .pipeline_cache
        .get_bind_group_layout(&pipeline.layout);
    let copy_layout = bindings
        .pipeline_cache
        .get_bind_group_layout(&pipeline.prepass_copy_layout);
    for (entity, layer_offsets) in offsets {
        let Ok((_, _, resources, _, prepass, _)) = views.get(entity) else {
            continue;
        };
        let (Some(layers), Some(prepass_depth)) = (&resources.layers, prepass.depth_view()) else {
            commands.entity(entity).remove::<PeelBindGroups>();
            continue;
        };
        let groups = layer_offsets
            .into_iter()
            .enumerate()
            .map(|(layer, offset)| {
                let previous = match layer {
                    0 => &pipeline.no_previous_layer,
                    _ => &layers.layer_views[layer - 1],
                };
                let bind_group = device.create_bind_group(
                    "multilayer_ssao_peel_bind_group",
                    &layout,
                    &BindGroupEntries::sequential((binding.clone(), previous)),
                );
                (bind_group, offset)
            })
            .collect();
        let prepass_copy = device.create_bind_group(
            "multilayer_ssao_prepass_copy_bind_group",
            &copy_layout,
            &BindGroupEntries::sequential((ssao_binding.clone(), prepass_depth)),
        );
        commands.entity(entity).insert(PeelBindGroups {
            layers: groups,
            prepass_copy,
        });
    }
}

/// Marks a camera whose depth layers are written in full this frame: its peel has bind
/// groups, no visible mesh waits to be queued, every pipeline and alpha mask of its phase
/// is ready (a phase item whose pipeline is still compiling would silently be missing
/// from the layers), and, on the
/// half-resolution grid, the downsample stage copies them. Without the mark the HBAO
/// stage computes single-layer AO from the prepass, never AO from stale layers.
#[derive(Component)]
pub(crate) struct LayersWritten;

/// What [`mark_written_layers`] reads about each camera.
type WrittenLayersQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static ExtractedView,
        &'static SsaoViewResources,
        Has<PeelBindGroups>,
        Option<&'static crate::downsample::DownsampleBindGroup>,
        Has<LayersWritten>,
    ),
>;

fn mark_written_layers(
    mut commands: Commands,
    views: WrittenLayersQuery,
    (phases, pending_queues): (
        Res<ViewBinnedRenderPhases<AoPeel3d>>,
        Res<PendingPeelQueues>,
    ),
    peel_pipeline: Res<PeelPipeline>,
    downsample_pipeline: Res<crate::downsample::DownsamplePipeline>,
    pipeline_cache: Res<PipelineCache>,
    masks: Res<PeelMaskBindGroups>,
) {
    // A pipeline that failed to compile is never retried and never drawn: waiting for it
    // would keep the camera on one layer for good, so only compiling ones count.
    let ready = |key: &OpaqueNoLightmap3dBatchSetKey| {
        !matches!(
            pipeline_cache.get_render_pipeline_state(key.pipeline),
            CachedPipelineState::Queued | CachedPipelineState::Creating(_)
        ) && key
            .material_bind_group_index
            .is_none_or(|slot| masks.contains(slot))
    };
    for (entity, view, resources, has_bind_groups, downsample, marked) in &views {
        let peeled = resources.layers.as_ref().is_some_and(|layers| {
            pipeline_cache
                .get_render_pipeline(peel_pipeline.prepass_copy(layers.facing.is_some()))
                .is_some()
        }) && has_bind_groups
            // A mesh whose material or instance has not reached the render world yet is
            // not in the phase at all, as when it has just come into the border's view.
            && pending_queues
                .0
                .0
                .get(&view.retained_view_entity)
                .is_none_or(|pending| pending.current_frame.is_empty())
            && phases.get(&view.retained_view_entity).is_some_and(|phase| {
                phase.multidrawable_meshes.keys().all(ready)
                    && phase.batchable_meshes.keys().all(|(key, _)| ready(key))
                    && phase.unbatchable_meshes.keys().all(|(key, _)| ready(key))
            });
        let written = peeled
            && (resources.half.is_none()
                || crate::downsample::writes_half_layers(
                    downsample,
                    &downsample_pipeline,
                    &pipeline_cache,
                ));
        if written && !marked {
            commands.entity(entity).insert(LayersWritten);
        } else if !written && marked {
            commands.entity(entity).remove::<LayersWritten>();
        }
    }
}

/// The `Core3d` system of the peel stage: one depth-only pass per layer, after the
/// prepass (whose GPU preprocessing and culling it shares) and before the AO
/// stages. Layer 0's inner rectangle is then overwritten with the prepass depth, so
/// every layer behind it is peeled from exactly what single-layer AO sees.
pub(crate) fn peel(
    world: &World,
    view: ViewQuery<(&ExtractedView, &SsaoViewResources, &PeelBindGroups)>,
    phases: Res<ViewBinnedRenderPhases<AoPeel3d>>,
    peel_pipeline: Res<PeelPipeline>,
    pipeline_cache: Res<PipelineCache>,
    mut ctx: RenderContext,
) {
    let view_entity = view.entity();
    let (extracted_view, resources, bind_groups) = view.into_inner();
    let Some(layers) = &resources.layers else {
        return;
    };
    let (Some(phase), Some(prepass_copy)) = (
        phases.get(&extracted_view.retained_view_entity),
        pipeline_cache.get_render_pipeline(peel_pipeline.prepass_copy(layers.facing.is_some())),
    ) else {
        return;
    };
    let inner = resources.size.as_vec2();
    let border = layers.border as f32;
    let diagnostics = ctx.diagnostic_recorder();
    let diagnostics = diagnostics.as_deref();
    let time_span = diagnostics.time_span(ctx.command_encoder(), PEEL_SPAN);
    for (layer, (layer_view, (bind_group, offset))) in layers
        .layer_views
        .iter()
        .zip(&bind_groups.layers)
        .enumerate()
    {
        let facing: Vec<_> = layers
            .facing
            .iter()
            .map(|facing| {
                Some(RenderPassColorAttachment {
                    view: &facing.layer_views[layer],
                    depth_slice: None,
                    resolve_target: None,
                    ops: Operations {
                        load: LoadOp::Clear(Default::default()),
                        store: StoreOp::Store,
                    },
                })
            })
            .collect();
        let mut pass = ctx.begin_tracked_render_pass(RenderPassDescriptor {
            label: Some("multilayer_ssao_peel"),
            color_attachments: &facing,
            depth_stencil_attachment: Some(RenderPassDepthStencilAttachment {
                view: layer_view,
                depth_ops: Some(Operations {
                    load: LoadOp::Clear(0.0),
                    store: StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, bind_group, &[*offset]);
        if let Err(error) = phase.render(&mut pass, world, view_entity) {
            error!("MultiLayerSsao peel pass failed: {error:?}");
        }
        if layer == 0 {
            pass.set_viewport(border, border, inner.x, inner.y, 0.0, 1.0);
            pass.set_render_pipeline(prepass_copy);
            pass.set_bind_group(0, &bind_groups.prepass_copy, &[resources.uniform_offset]);
            pass.draw(0..3, 0..1);
        }
    }
    time_span.end(ctx.command_encoder());
}
