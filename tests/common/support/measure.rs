//! GPU time spans measured over frames: medians of the diagnostics.

use bevy::prelude::*;

use super::pump;

/// The median of `values`, if any.
pub fn median(mut values: Vec<f64>) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    Some(values[values.len() / 2])
}

/// What [`measure`] saw.
pub struct Measurement {
    /// Median `render/<span>/elapsed_gpu` per span, in ms; `None` where none was recorded.
    pub span_ms: Vec<Option<f64>>,
    /// Median wall-clock time of a whole frame (update and waiting for the GPU), in ms.
    pub frame_ms: f64,
}

/// Renders `warmup` frames, then `frames` more from a clean diagnostics history, and
/// returns the median time of each span and of a whole frame.
pub fn measure(app: &mut App, spans: &[&str], warmup: usize, frames: usize) -> Measurement {
    use bevy::diagnostic::DiagnosticsStore;
    use bevy_multilayer_ssao::diagnostics::elapsed_gpu_path;

    for _ in 0..warmup {
        pump(app);
    }
    let paths: Vec<_> = spans.iter().map(|s| elapsed_gpu_path(s)).collect();
    let mut store = app.world_mut().resource_mut::<DiagnosticsStore>();
    for path in &paths {
        if let Some(d) = store.get_mut(path) {
            d.clear_history();
        }
    }
    let mut frame_ms = Vec::with_capacity(frames);
    for _ in 0..frames.max(1) {
        let start = std::time::Instant::now();
        pump(app);
        frame_ms.push(start.elapsed().as_secs_f64() * 1e3);
    }
    let store = app.world().resource::<DiagnosticsStore>();
    Measurement {
        span_ms: paths
            .iter()
            .map(|p| {
                store
                    .get(p)
                    .and_then(|d| median(d.values().copied().collect()))
            })
            .collect(),
        frame_ms: median(frame_ms).unwrap(),
    }
}
