//! The AO stages' GPU time per camera, for cameras under an [`SsaoBudget`](super::SsaoBudget).
//!
//! Bevy's render diagnostics sum a span over every camera that records it, so a camera's
//! own time cannot be read from them. A camera under a budget gets a [`StageTimer`]
//! instead: each stage writes a timestamp where it begins and where it ends (inside its
//! diagnostics span), the pairs are resolved after the last stage, copied into a small
//! readback, and a frame or two later the sum of the pairs reaches the main world tagged
//! with the rung it was measured on. Timestamps around the whole chain instead would also
//! count whatever other plugins' systems run between the prepass and the main pass.
//!
//! On a software rasterizer (lavapipe) each timestamp flushes the work queued before it,
//! so under a budget Bevy's own spans of the camera's stages read higher (the flushes of
//! the pairs land in them); the pairs themselves stay closer to what the stages read
//! without a budget (within −33 % to +64 % on the scenes of BENCHMARKS.md, "GPU-time
//! budget").

use std::sync::{
    Arc, Mutex,
    atomic::{AtomicBool, AtomicU32, Ordering},
};

use bevy::{
    platform::collections::HashMap,
    prelude::*,
    render::{
        Extract,
        render_resource::{Buffer, BufferDescriptor, BufferUsages, CommandEncoder, WgpuFeatures},
        renderer::{RenderContext, RenderDevice, RenderQueue, ViewQuery},
        sync_world::{MainEntity, RenderEntity},
    },
};

use crate::{
    readback::BufferReadback,
    view_contracts::{AoView, AoViewResources, LayersWritten},
};

/// Timestamps a camera can write in a frame: a begin and an end for each of up to 16
/// spans (the AO stages record at most 10).
const CAPACITY: u32 = 32;
/// Bytes of one resolved timestamp.
const TIMESTAMP_BYTES: u64 = 8;
/// Readbacks per camera: a readback is mapped a frame or two after its copy, so with three
/// in turn every frame's times come back.
const READBACKS: usize = 3;

/// What the stage timestamps need of the GPU: timestamp queries, written between passes.
pub(crate) const TIMESTAMP_FEATURES: WgpuFeatures =
    WgpuFeatures::TIMESTAMP_QUERY.union(WgpuFeatures::TIMESTAMP_QUERY_INSIDE_ENCODERS);

/// Whether the render device can time the stages ([`TIMESTAMP_FEATURES`]).
pub(crate) fn device_can_time(device: &RenderDevice) -> bool {
    device.features().contains(TIMESTAMP_FEATURES)
}

/// One frame's AO time of a camera: the sum of its stages' spans, in milliseconds, and the
/// generation of the settings it rendered with ([`TimedView`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct StageTimeSample {
    pub generation: u32,
    pub gpu_ms: f32,
}

/// The samples read back since the main world last took them, per camera.
#[derive(Resource, Clone, Default)]
pub(crate) struct MeasuredStageTimes(pub Arc<Mutex<HashMap<MainEntity, Vec<StageTimeSample>>>>);

/// A render-world camera whose stages are timed, and the generation of the settings it
/// renders with this frame (the budget's count of rung changes, so a late sample is
/// never credited to the next rung). Written by [`extract_timed_views`].
#[derive(Component, Clone, Copy)]
pub(crate) struct TimedView {
    pub generation: u32,
}

/// The per-camera timestamps of the AO stages (see the module's docs). Made for a camera
/// with [`TimedView`] and [`AoView`], removed when it loses either; every stage that
/// records a span writes into it.
#[derive(Component)]
pub(crate) struct StageTimer {
    query_set: wgpu::QuerySet,
    resolved: Buffer,
    readbacks: [BufferReadback; READBACKS],
    /// Timestamps written so far this frame.
    written: AtomicU32,
    /// Whether the occlusion stage recorded its span this frame: without it (its
    /// pipeline compiling) the frame's time is not the settings' time.
    occlusion_ran: AtomicBool,
    generation: AtomicU32,
    /// The copy in each readback: timestamps written, generation, whether the frame was
    /// complete.
    in_flight: [Mutex<Option<(u32, u32, bool)>>; READBACKS],
    /// Nanoseconds per timestamp tick.
    period_ns: f32,
}

/// A stage's span in a [`StageTimer`], begun by [`StageTimer::begin`].
pub(crate) struct StageSpan<'a> {
    timer: Option<&'a StageTimer>,
}

impl StageTimer {
    fn new(device: &RenderDevice, queue: &RenderQueue) -> Self {
        let size = CAPACITY as u64 * TIMESTAMP_BYTES;
        Self {
            query_set: device
                .wgpu_device()
                .create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("multilayer_ssao_stage_timestamps"),
                    ty: wgpu::QueryType::Timestamp,
                    count: CAPACITY,
                }),
            resolved: device.create_buffer(&BufferDescriptor {
                label: Some("multilayer_ssao_stage_timestamps_resolved"),
                size,
                usage: BufferUsages::QUERY_RESOLVE | BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            readbacks: std::array::from_fn(|_| {
                BufferReadback::new(device, "multilayer_ssao_stage_timestamps_readback", size)
            }),
            written: AtomicU32::new(0),
            occlusion_ran: AtomicBool::new(false),
            generation: AtomicU32::new(0),
            in_flight: Default::default(),
            period_ns: queue.get_timestamp_period(),
        }
    }

    /// Writes the timestamp that begins a span of `timer`'s camera (nothing without a
    /// timer). `occlusion` marks the occlusion stage's span.
    pub fn begin<'a>(
        timer: Option<&'a Self>,
        encoder: &mut CommandEncoder,
        occlusion: bool,
    ) -> StageSpan<'a> {
        let timer = timer.filter(|timer| timer.write(encoder, 2));
        if let Some(timer) = timer
            && occlusion
        {
            timer.occlusion_ran.store(true, Ordering::Relaxed);
        }
        StageSpan { timer }
    }

    /// Writes the next timestamp, if `room` more fit this frame.
    fn write(&self, encoder: &mut CommandEncoder, room: u32) -> bool {
        let index = self.written.load(Ordering::Relaxed);
        if index + room > CAPACITY {
            return false;
        }
        encoder.write_timestamp(&self.query_set, index);
        self.written.store(index + 1, Ordering::Relaxed);
        true
    }
}

impl StageSpan<'_> {
    /// Writes the timestamp that ends the span.
    pub fn end(self, encoder: &mut CommandEncoder) {
        if let Some(timer) = self.timer {
            timer.write(encoder, 1);
        }
    }
}

/// The 3D cameras, with their budget's status where they have one.
type BudgetedCameras<'w, 's> =
    Query<'w, 's, (RenderEntity, Option<&'static super::SsaoBudgetStatus>), With<Camera3d>>;

/// Extraction: tags the render entity of every camera whose budget measures with the
/// generation of its settings; takes the tag from the others.
pub(crate) fn extract_timed_views(mut commands: Commands, cameras: Extract<BudgetedCameras>) {
    for (render, status) in &cameras {
        let Ok(mut entity) = commands.get_entity(render) else {
            continue;
        };
        match status.and_then(super::SsaoBudgetStatus::timing_generation) {
            Some(generation) => {
                entity.insert(TimedView { generation });
            }
            None => {
                entity.remove::<TimedView>();
            }
        }
    }
}

/// Makes the timer of every timed camera that gets AO, sets the generation it measures,
/// and drops the timers of cameras no longer timed.
pub(crate) fn prepare_stage_timers(
    mut commands: Commands,
    device: Res<RenderDevice>,
    queue: Res<RenderQueue>,
    timed: Query<(Entity, &TimedView, Option<&StageTimer>), With<AoView>>,
    untimed: Query<Entity, (With<StageTimer>, Without<TimedView>)>,
) {
    for (entity, view, timer) in &timed {
        match timer {
            Some(timer) => timer.generation.store(view.generation, Ordering::Relaxed),
            None => {
                let timer = StageTimer::new(&device, &queue);
                timer.generation.store(view.generation, Ordering::Relaxed);
                commands.entity(entity).insert(timer);
            }
        }
    }
    for entity in &untimed {
        commands.entity(entity).remove::<StageTimer>();
    }
}

/// The `Core3d` system after the last AO stage: resolves the frame's timestamps and
/// copies them into a free readback (none, if all three are still being read).
pub(crate) fn resolve_stage_times(
    view: ViewQuery<(&StageTimer, &AoView, &AoViewResources, Has<LayersWritten>)>,
    mut ctx: RenderContext,
) {
    let (timer, ao_view, resources, layers_written) = view.into_inner();
    let written = timer.written.swap(0, Ordering::Relaxed);
    let occlusion_ran = timer.occlusion_ran.swap(false, Ordering::Relaxed);
    if written < 2 {
        return;
    }
    let written = written & !1;
    // A frame whose layers were not all drawn (their pipelines compiling) rendered
    // single-layer AO: not the settings' cost.
    let complete = occlusion_ran && (layers_written || !ao_view.settings.peels(resources.size.x));
    let encoder = ctx.command_encoder();
    encoder.resolve_query_set(&timer.query_set, 0..written, &timer.resolved, 0);
    let generation = timer.generation.load(Ordering::Relaxed);
    for (readback, in_flight) in timer.readbacks.iter().zip(&timer.in_flight) {
        if readback.record_copy(encoder, &timer.resolved, 0) {
            *in_flight.lock().unwrap() = Some((written, generation, complete));
            break;
        }
    }
}

/// After the frame's submission: maps the readbacks copied into, and hands the complete
/// frames' times of the mapped ones to the main world.
pub(crate) fn read_stage_times(
    timers: Query<(&MainEntity, &StageTimer)>,
    measured: Res<MeasuredStageTimes>,
) {
    let mut measured = measured.0.lock().unwrap();
    for (main, timer) in &timers {
        for (readback, in_flight) in timer.readbacks.iter().zip(&timer.in_flight) {
            readback.poll(|bytes| {
                let Some((written, generation, complete)) = in_flight.lock().unwrap().take() else {
                    return;
                };
                if !complete {
                    return;
                }
                let ticks: u64 = bytes[..written as usize * TIMESTAMP_BYTES as usize]
                    .chunks_exact(2 * TIMESTAMP_BYTES as usize)
                    .map(|pair| {
                        let begin = u64::from_le_bytes(pair[..8].try_into().unwrap());
                        let end = u64::from_le_bytes(pair[8..].try_into().unwrap());
                        end.saturating_sub(begin)
                    })
                    .sum();
                let gpu_ms = (ticks as f64 * timer.period_ns as f64 / 1e6) as f32;
                measured
                    .entry(*main)
                    .or_default()
                    .push(StageTimeSample { generation, gpu_ms });
            });
        }
    }
}
