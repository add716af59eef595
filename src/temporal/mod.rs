//! The temporal stage: the AO accumulated over frames, for cameras with
//! [`MultiLayerSsao::temporal_frames`](crate::MultiLayerSsao::temporal_frames) above 1.
//!
//! Each camera keeps two history textures ([`TemporalHistory`]) and swaps them every frame.
//! The `accumulate` pass reads the frame's AO (in the texture Bevy's PBR samples, after
//! the upsample and the refinement), reprojects last frame's history with the motion
//! vectors, keeps it where it comes from the pixel's own surface and blends, writing the
//! other history texture; the `resolve` pass copies the result back into the AO texture,
//! which the blur then filters. A history holds, per viewport pixel, the accumulated AO,
//! how many frames it averages, and the surface it was accumulated on (its normal and its
//! plane's offset from the camera), so that the next frame can tell a disocclusion.
//!
//! The history is not kept for cameras that do not accumulate: switching accumulation off
//! removes the component and its textures.

use core::sync::atomic::{AtomicBool, Ordering};

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::{prepass::MotionVectorPrepass, schedule::Core3d},
    pbr::ScreenSpaceAmbientOcclusionResources,
    prelude::*,
    render::{
        ExtractSchedule, GpuResourceAppExt, MainWorld, Render, RenderSystems,
        camera::ExtractedCamera,
        render_resource::{
            binding_types::{texture_2d, texture_depth_2d, texture_storage_2d, uniform_buffer},
            *,
        },
        renderer::{RenderContext, RenderDevice, RenderQueue, ViewQuery},
        view::{ExtractedView, ViewUniform, ViewUniformOffset},
    },
};

use crate::{
    AoTextureFormat, MultiLayerSsao,
    ao_texture::output_view_if_compatible,
    budget::StageTimer,
    compute::{ComputeDispatch, Workgroups, record_timed},
    diagnostics::TEMPORAL_SPAN,
    extract::gets_ambient_occlusion,
    texel_reads::{ReadCounting, TexelReadCounter},
    uniform::{AoSettingsUniform, StageBindings},
    view_contracts::{
        AccumulatedHistory, AoView, AoViewResources, StageBindGroupSystems, ViewCleanupSystems,
        remove_without_ao_view,
    },
    view_resources::{storage_texture_descriptor, viewport_size},
};

/// Drops a camera's ambient occlusion history for one frame, so that frame's AO is the
/// frame's own: insert it on a camera with
/// [`temporal_frames`](MultiLayerSsao::temporal_frames) above 1 on a camera cut (a jump
/// to another place, where the motion vectors say nothing about the last frame).
///
/// It acts on the next frame rendered, and the plugin removes it when that frame is
/// extracted. Changing a setting that changes the AO, or resizing the viewport, resets
/// the history without it; the blur's settings do not.
#[derive(Component, Reflect, Clone, Copy, Debug, Default)]
#[reflect(Component, Default, Debug, Clone)]
pub struct ResetAoHistory;

/// The label of the history textures.
pub(crate) const HISTORY_LABEL: &str = "multilayer_ssao_temporal_history";
/// The history's texel: AO, plane offset, normal and frame count in 4 × 16 bits.
const HISTORY_FORMAT: TextureFormat = TextureFormat::Rgba16Uint;

crate::stage_plugin! {
    /// The temporal stage, added by [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
    TemporalPlugin
}

fn build(app: &mut App) {
    embedded_asset!(app, "temporal.wgsl");
    app.register_type::<ResetAoHistory>()
        .add_systems(PostUpdate, add_motion_vector_prepass);
}

fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<TemporalPipelines>()
        .add_systems(
            ExtractSchedule,
            consume_history_resets.after(crate::extract::extract_ao_cameras),
        )
        .add_systems(
            Render,
            (
                remove_without_ao_view::<TemporalHistory>.in_set(ViewCleanupSystems),
                remove_without_ao_view::<TemporalBindGroups>.in_set(ViewCleanupSystems),
                remove_without_ao_view::<AccumulatedHistory>.in_set(ViewCleanupSystems),
                prepare_temporal_history.in_set(RenderSystems::PrepareResources),
                prepare_temporal_bind_groups.in_set(StageBindGroupSystems),
            ),
        )
        .add_systems(
            Core3d,
            temporal.in_set(crate::MultiLayerSsaoSystems::Temporal),
        );
}

/// [`ResetAoHistory`] acts on the frame it is extracted in: take it off the main-world
/// camera once that frame's extraction has seen it.
fn consume_history_resets(mut main_world: ResMut<MainWorld>) {
    let mut cameras = main_world.query_filtered::<Entity, With<ResetAoHistory>>();
    let cameras: Vec<Entity> = cameras.iter(&main_world).collect();
    for camera in cameras {
        main_world.entity_mut(camera).remove::<ResetAoHistory>();
    }
}

/// What [`add_motion_vector_prepass`] reads of a camera that lacks the motion vectors.
type CameraWithoutMotionVectors<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static Camera,
        &'static MultiLayerSsao,
        Option<&'static crate::AoDebugView>,
        crate::extract::UsableCamera,
    ),
    Without<MotionVectorPrepass>,
>;

/// Accumulation reprojects with Bevy's motion vectors: add their prepass to every camera
/// that accumulates and lacks it, as the component adds the depth and normal prepasses.
fn add_motion_vector_prepass(mut commands: Commands, cameras: CameraWithoutMotionVectors) {
    for (entity, camera, settings, debug_view, (depth, normal)) in &cameras {
        let debug_view = debug_view.copied().unwrap_or_default();
        if settings.clamped().accumulates(debug_view)
            && gets_ambient_occlusion(camera, depth, normal)
        {
            commands.entity(entity).insert(MotionVectorPrepass);
        }
    }
}

/// The accumulate and resolve pipelines and their layouts.
#[derive(Resource)]
pub(crate) struct TemporalPipelines {
    accumulate_layout: BindGroupLayoutDescriptor,
    resolve_layout: BindGroupLayoutDescriptor,
    accumulate: CachedComputePipelineId,
    resolve: CachedComputePipelineId,
}

impl FromWorld for TemporalPipelines {
    fn from_world(world: &mut World) -> Self {
        let format = *world.resource::<AoTextureFormat>();
        let float = || texture_2d(TextureSampleType::Float { filterable: false });
        let accumulate_layout = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_temporal_accumulate_bind_group_layout",
            &BindGroupLayoutEntries::sequential(
                ShaderStages::COMPUTE,
                (
                    uniform_buffer::<ViewUniform>(true),
                    uniform_buffer::<AoSettingsUniform>(true),
                    uniform_buffer::<TemporalUniform>(false),
                    texture_depth_2d(),
                    float(),
                    float(),
                    float(),
                    texture_2d(TextureSampleType::Uint),
                    texture_storage_2d(HISTORY_FORMAT, StorageTextureAccess::WriteOnly),
                ),
            ),
        );
        let resolve_layout = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_temporal_resolve_bind_group_layout",
            &BindGroupLayoutEntries::sequential(
                ShaderStages::COMPUTE,
                (
                    uniform_buffer::<AoSettingsUniform>(true),
                    texture_2d(TextureSampleType::Uint),
                    texture_storage_2d(format.texture_format(), StorageTextureAccess::WriteOnly),
                ),
            ),
        );
        let shader = load_embedded_asset!(world, "temporal.wgsl");
        let counting = ReadCounting::of(world);
        let pipeline_cache = world.resource::<PipelineCache>();
        let queue = |label: &'static str,
                     layout: &BindGroupLayoutDescriptor,
                     entry_point: &'static str,
                     def: &'static str| {
            let mut shader_defs = format.shader_defs();
            shader_defs.push(def.into());
            pipeline_cache.queue_compute_pipeline(ComputePipelineDescriptor {
                label: Some(label.into()),
                layout: counting.layouts(layout),
                shader: shader.clone(),
                shader_defs: counting.defs(shader_defs),
                entry_point: Some(entry_point.into()),
                ..default()
            })
        };
        let accumulate = queue(
            "multilayer_ssao_temporal_accumulate_pipeline",
            &accumulate_layout,
            "accumulate",
            "TEMPORAL_ACCUMULATE",
        );
        let resolve = queue(
            "multilayer_ssao_temporal_resolve_pipeline",
            &resolve_layout,
            "resolve",
            "TEMPORAL_RESOLVE",
        );
        Self {
            accumulate_layout,
            resolve_layout,
            accumulate,
            resolve,
        }
    }
}

/// The accumulate pass's own settings. Its WGSL twin is `TemporalSettings` in
/// `temporal.wgsl`.
#[derive(ShaderType, Clone, Copy, Debug, Default)]
pub(crate) struct TemporalUniform {
    /// The camera's displacement since the history was written (this frame's position
    /// minus last frame's), in world units.
    pub camera_offset: Vec3,
    /// The most frames a pixel's history averages (`temporal_frames`).
    pub max_frames: u32,
    /// 1 when the history is dropped this frame, else 0.
    pub reset: u32,
}

/// What a history was accumulated with: the settings that change the AO entering it. A
/// change resets it; any other change keeps it.
#[derive(Clone, Debug, PartialEq)]
struct HistoryKey(MultiLayerSsao);

impl HistoryKey {
    /// The key of `settings` (as extracted: clamped, and with the automatic count's
    /// layers). Left out, as fixed values:
    /// - the blur's radius and sharpness: the blur runs after this stage, on its output;
    /// - `temporal_frames`: it sets the blend's weight, not the AO blended;
    /// - with [`auto_count`](crate::DepthLayers::auto_count), the layers: the count
    ///   follows the scene, and where a layer comes or goes the neighbourhood clamp
    ///   drops the history that changed.
    fn new(settings: &MultiLayerSsao) -> Self {
        let fixed = MultiLayerSsao::BALANCED;
        let mut layers = settings.layers;
        if layers.auto_count {
            layers.count = 0;
        }
        Self(MultiLayerSsao {
            blur: fixed.blur,
            temporal_frames: fixed.temporal_frames,
            layers,
            ..settings.clone()
        })
    }
}

/// A camera's AO history: two textures, one read and one written each frame.
#[derive(Component)]
pub(crate) struct TemporalHistory {
    textures: [(Texture, TextureView); 2],
    size: UVec2,
    /// The texture this frame writes; the other holds last frame's history.
    written: usize,
    key: HistoryKey,
    /// The camera's world position in the frame the history was last written.
    camera_position: Vec3,
    /// Whether the stage's passes were recorded since the last preparation: where they
    /// were not (a pipeline or a bind group missing), the texture read next frame was not
    /// written, and the history starts again.
    dispatched: AtomicBool,
    uniform: UniformBuffer<TemporalUniform>,
}

impl TemporalHistory {
    fn new(device: &RenderDevice, size: UVec2, key: HistoryKey) -> Self {
        let texture = || {
            // Owned, not from the texture cache: the history must come back next frame.
            let texture = device.create_texture(&storage_texture_descriptor(
                HISTORY_LABEL,
                size,
                HISTORY_FORMAT,
            ));
            let view = texture.create_view(&TextureViewDescriptor::default());
            (texture, view)
        };
        Self {
            textures: [texture(), texture()],
            size,
            written: 0,
            key,
            camera_position: Vec3::ZERO,
            dispatched: AtomicBool::new(false),
            uniform: UniformBuffer::default(),
        }
    }
}

fn prepare_temporal_history(
    mut commands: Commands,
    (device, queue): (Res<RenderDevice>, Res<RenderQueue>),
    mut views: Query<(
        Entity,
        &AoView,
        &ExtractedCamera,
        &ExtractedView,
        Option<&mut TemporalHistory>,
    )>,
) {
    for (entity, view, camera, extracted_view, history) in &mut views {
        let size = viewport_size(camera);
        let (true, Some(size)) = (view.accumulates, size) else {
            if history.is_some() {
                commands
                    .entity(entity)
                    .remove::<(TemporalHistory, TemporalBindGroups, AccumulatedHistory)>();
            }
            continue;
        };
        let key = HistoryKey::new(&view.settings);
        let position = extracted_view.world_from_view.translation();
        let mut fresh = None;
        let is_new = !history.as_ref().is_some_and(|h| h.size == size);
        let history = match history {
            Some(history) if !is_new => history.into_inner(),
            _ => fresh.insert(TemporalHistory::new(&device, size, key.clone())),
        };
        // A history not written last frame (a camera that stops rendering loses its
        // history with its `AoView`), or accumulated with other settings, is not this
        // pixel's past: start again.
        let dispatched = history.dispatched.swap(false, Ordering::Relaxed);
        let continues = dispatched && history.key == key;
        let reset = is_new || view.reset_history || !continues;
        history.written = 1 - history.written;
        history.uniform.set(TemporalUniform {
            camera_offset: position - history.camera_position,
            max_frames: view.settings.temporal_frames,
            reset: reset as u32,
        });
        history.uniform.write_buffer(&device, &queue);
        history.key = key;
        history.camera_position = position;
        commands.entity(entity).insert(AccumulatedHistory(
            history.textures[history.written].1.clone(),
        ));
        if let Some(history) = fresh {
            commands.entity(entity).insert(history);
        }
    }
}

/// The bind groups of a camera's temporal stage.
#[derive(Component)]
pub(crate) struct TemporalBindGroups {
    accumulate: BindGroup,
    resolve: BindGroup,
}

fn prepare_temporal_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    pipelines: Res<TemporalPipelines>,
    views: Query<(
        Entity,
        &TemporalHistory,
        &crate::view_contracts::AoInputs,
        &ScreenSpaceAmbientOcclusionResources,
    )>,
) {
    let Some((view_binding, settings_binding)) = bindings.uniforms() else {
        return;
    };
    let cache = &bindings.pipeline_cache;
    let accumulate_layout = cache.get_bind_group_layout(&pipelines.accumulate_layout);
    let resolve_layout = cache.get_bind_group_layout(&pipelines.resolve_layout);
    for (entity, history, inputs, ssao_resources) in &views {
        let (depth, normal) = (&inputs.depth, &inputs.normal);
        let (Some(motion), Some(ao), Some(uniform)) = (
            inputs.motion_vectors.as_ref(),
            output_view_if_compatible(ssao_resources, *bindings.format),
            history.uniform.binding(),
        ) else {
            commands.entity(entity).remove::<TemporalBindGroups>();
            continue;
        };
        let read = &history.textures[1 - history.written].1;
        let written = &history.textures[history.written].1;
        let accumulate = bindings.device.create_bind_group(
            "multilayer_ssao_temporal_accumulate_bind_group",
            &accumulate_layout,
            &BindGroupEntries::sequential((
                view_binding.clone(),
                settings_binding.clone(),
                uniform,
                depth,
                normal,
                motion,
                ao,
                read,
                written,
            )),
        );
        let resolve = bindings.device.create_bind_group(
            "multilayer_ssao_temporal_resolve_bind_group",
            &resolve_layout,
            &BindGroupEntries::sequential((settings_binding.clone(), written, ao)),
        );
        commands.entity(entity).insert(TemporalBindGroups {
            accumulate,
            resolve,
        });
    }
}

/// The `Core3d` system of the temporal stage: after the AO is complete at full resolution,
/// before the blur; only for cameras that accumulate.
pub(crate) fn temporal(
    view: ViewQuery<(
        &ViewUniformOffset,
        &AoViewResources,
        &TemporalBindGroups,
        &TemporalHistory,
        Option<&StageTimer>,
    )>,
    pipelines: Res<TemporalPipelines>,
    pipeline_cache: Res<PipelineCache>,
    counter: Option<Res<TexelReadCounter>>,
    mut ctx: RenderContext,
) {
    let (view_offset, resources, bind_groups, history, timer) = view.into_inner();
    // A frame whose AO was not computed (its pipeline compiling) would blend an older
    // frame's output into the history: record nothing, and the history starts again from
    // the next computed frame.
    if !resources.fresh.full() {
        return;
    }
    let (Some(accumulate), Some(resolve)) = (
        pipeline_cache.get_compute_pipeline(pipelines.accumulate),
        pipeline_cache.get_compute_pipeline(pipelines.resolve),
    ) else {
        return;
    };
    let accumulate_offsets = [view_offset.offset, resources.uniform_offset];
    let resolve_offsets = [resources.uniform_offset];
    record_timed(
        &mut ctx,
        TEMPORAL_SPAN,
        timer,
        counter.as_deref(),
        &[
            ComputeDispatch {
                label: "multilayer_ssao_temporal_accumulate",
                pipeline: accumulate,
                bind_group: &bind_groups.accumulate,
                offsets: &accumulate_offsets,
                workgroups: Workgroups::Covering(resources.size),
            },
            ComputeDispatch {
                label: "multilayer_ssao_temporal_resolve",
                pipeline: resolve,
                bind_group: &bind_groups.resolve,
                offsets: &resolve_offsets,
                workgroups: Workgroups::Covering(resources.size),
            },
        ],
    );
    history.dispatched.store(true, Ordering::Relaxed);
}

/// Bytes of a `size` viewport's two history textures while `settings` accumulate under
/// `debug_view` (0 otherwise).
pub(crate) fn history_bytes(
    settings: &MultiLayerSsao,
    debug_view: crate::AoDebugView,
    size: UVec2,
) -> u64 {
    if settings.accumulates(debug_view) {
        // Two textures, one read and one written each frame.
        size.x as u64 * size.y as u64 * 2 * crate::compute::texel_bytes(HISTORY_FORMAT)
    } else {
        0
    }
}
