//! The [`REFINED_FRACTION`] diagnostic: how many pixels `Dual` resolution recomputed.
//!
//! The count lives on the GPU, in the refine list's header. After the refinement, the
//! count is copied into a small mappable buffer per camera (the list's
//! [`BufferReadback`](crate::readback::BufferReadback)), read a frame or two later and
//! handed to the main world.

use std::sync::{Arc, Mutex};

use bevy::{
    diagnostic::{Diagnostic, Diagnostics, RegisterDiagnostic},
    platform::collections::HashMap,
    prelude::*,
    render::{Render, RenderApp, RenderSystems, sync_world::MainEntity},
};

use crate::{diagnostics::REFINED_FRACTION, view_contracts::RefineList};

/// The refined and total pixel counts of each `Dual` camera, last read.
#[derive(Resource, Clone, Default)]
struct RefinedCounts(Arc<Mutex<HashMap<MainEntity, (u32, u32)>>>);

/// The refined fraction diagnostic, added by
/// [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
pub(crate) struct RefinedFractionPlugin;

impl Plugin for RefinedFractionPlugin {
    fn build(&self, app: &mut App) {
        build(app);
    }

    fn finish(&self, app: &mut App) {
        if crate::supported_render_app(app).is_some() {
            finish(app);
        }
    }
}

fn build(app: &mut App) {
    app.register_diagnostic(Diagnostic::new(REFINED_FRACTION).with_suffix(""));
}

fn finish(app: &mut App) {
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
        list.readback.poll(|bytes| {
            let count = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
            counts.insert(*main, (count, list.pixels));
        });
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
