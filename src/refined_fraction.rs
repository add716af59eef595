//! The [`REFINED_FRACTION`] diagnostic: how many pixels `Dual` resolution recomputed.
//!
//! The count lives on the GPU, in the refine list's header. After the refinement, the
//! count is copied into a small mappable buffer per camera; once the frame is submitted
//! that buffer is mapped, and when the mapping completes (a frame or two later) the count
//! is read and handed to the main world. A buffer that is still being mapped is not
//! copied into again, so nothing waits on the GPU.

use std::sync::{
    Arc, Mutex,
    atomic::{AtomicU32, Ordering},
};

use bevy::{
    diagnostic::{Diagnostic, Diagnostics, RegisterDiagnostic},
    platform::collections::HashMap,
    prelude::*,
    render::{
        Render, RenderApp, RenderSystems,
        render_resource::{Buffer, BufferDescriptor, BufferUsages, CommandEncoder, MapMode},
        renderer::RenderDevice,
        sync_world::MainEntity,
    },
};

use crate::{diagnostics::REFINED_FRACTION, upsample::RefineList};

/// The readback buffer's state.
const IDLE: u32 = 0;
const COPIED: u32 = 1;
const MAPPING: u32 = 2;
const MAPPED: u32 = 3;

/// The refined and total pixel counts of each `Dual` camera, last read.
#[derive(Resource, Clone, Default)]
struct RefinedCounts(Arc<Mutex<HashMap<MainEntity, (u32, u32)>>>);

/// A camera's mappable copy of its refine count.
pub(crate) struct CountReadback {
    buffer: Buffer,
    state: Arc<AtomicU32>,
}

impl CountReadback {
    pub fn new(device: &RenderDevice) -> Self {
        Self {
            buffer: device.create_buffer(&BufferDescriptor {
                label: Some("multilayer_ssao_refined_count_readback"),
                size: 4,
                usage: BufferUsages::MAP_READ | BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            state: Arc::new(AtomicU32::new(IDLE)),
        }
    }

    /// Records the copy of the refine list's count, unless the last copy is still being
    /// read.
    pub fn record_copy(&self, encoder: &mut CommandEncoder, list: &Buffer) {
        if self
            .state
            .compare_exchange(IDLE, COPIED, Ordering::AcqRel, Ordering::Acquire)
            .is_ok()
        {
            encoder.copy_buffer_to_buffer(list, 12, &self.buffer, 0, 4);
        }
    }
}

pub(crate) fn build(app: &mut App) {
    app.register_diagnostic(Diagnostic::new(REFINED_FRACTION).with_suffix(""));
}

pub(crate) fn finish(app: &mut App) {
    let counts = RefinedCounts::default();
    app.insert_resource(counts.clone())
        .add_systems(Update, publish_refined_fraction);
    app.sub_app_mut(RenderApp)
        .insert_resource(counts)
        .add_systems(Render, read_counts.in_set(RenderSystems::Cleanup));
}

/// After the frame's submission: maps the buffers copied into, and reads the mapped ones.
fn read_counts(views: Query<(&MainEntity, &RefineList)>, counts: Res<RefinedCounts>) {
    let mut counts = counts.0.lock().unwrap();
    counts.retain(|main, _| views.iter().any(|(m, _)| m == main));
    for (main, list) in &views {
        let readback = &list.readback;
        match readback.state.load(Ordering::Acquire) {
            COPIED => {
                readback.state.store(MAPPING, Ordering::Release);
                let state = readback.state.clone();
                readback.buffer.map_async(MapMode::Read, .., move |result| {
                    state.store(
                        if result.is_ok() { MAPPED } else { IDLE },
                        Ordering::Release,
                    );
                });
            }
            MAPPED => {
                let bytes = readback.buffer.get_mapped_range(..);
                let count = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
                drop(bytes);
                readback.buffer.unmap();
                readback.state.store(IDLE, Ordering::Release);
                counts.insert(*main, (count, list.pixels));
            }
            _ => {}
        }
    }
}

/// Publishes the refined fraction over every `Dual` camera, weighted by pixel count.
fn publish_refined_fraction(counts: Res<RefinedCounts>, mut diagnostics: Diagnostics) {
    let counts = counts.0.lock().unwrap();
    let (refined, pixels) = counts
        .values()
        .fold((0u64, 0u64), |(r, p), &(count, total)| {
            (r + count as u64, p + total as u64)
        });
    if pixels > 0 {
        diagnostics.add_measurement(&REFINED_FRACTION, || refined as f64 / pixels as f64);
    }
}
