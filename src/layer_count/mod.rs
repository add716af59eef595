//! The automatic layer count ([`DepthLayers::auto_count`]): the count of the pixels each
//! captured layer holds, made on the GPU after the peel (`coverage.rs`), and from each
//! camera's last count, how many layers the next frames capture and sample.
//!
//! A camera with `auto_count` samples the leading layers that each hold more than
//! [`DepthLayers::AUTO_MIN_COVERAGE`] of its pixels, and captures one layer more,
//! whose count says when the scene needs more layers; when even that one is covered, it
//! captures and samples every layer up to `count` until the next count says how many
//! hold something. Every stage reads the outcome from the camera's
//! [`AoView`](crate::view_contracts::AoView), which extraction fills from
//! [`LayerCoverage::settings_for`].

use std::sync::{Arc, Mutex};

use bevy::{platform::collections::HashMap, prelude::*, render::sync_world::MainEntity};

use crate::{DepthLayers, MultiLayerSsao};

mod coverage;

/// The automatic layer count: the count of each layer's pixels after the peel, its
/// readback, and the layers the next frames capture; added by
/// [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
pub(crate) struct LayerCountPlugin;

impl bevy::app::Plugin for LayerCountPlugin {
    fn build(&self, app: &mut bevy::app::App) {
        coverage::build(app);
    }

    fn finish(&self, app: &mut bevy::app::App) {
        if crate::supported_render_app(app).is_some() {
            // The counts are shared by the main and the render world.
            coverage::finish(app);
        }
    }
}

/// The most layers a camera can have: the length of the counts.
pub(crate) const MAX_LAYERS: usize = *DepthLayers::COUNT_RANGE.end() as usize;

/// What a camera's last count found: the viewport pixels each captured layer holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Coverage {
    /// Pixels of the viewport where layer `k` holds a surface.
    pub covered: [u32; MAX_LAYERS],
    /// Pixels of the viewport.
    pub pixels: u32,
    /// The layers the counted frame captured.
    pub captured: u32,
}

impl Coverage {
    /// The leading layers that each hold more than
    /// [`DepthLayers::AUTO_MIN_COVERAGE`] of the pixels (layer 0 always counts).
    pub fn layers_in_use(&self) -> u32 {
        let min = DepthLayers::AUTO_MIN_COVERAGE * self.pixels as f32;
        let captured = (self.captured as usize).min(MAX_LAYERS);
        (1..captured)
            .take_while(|&k| self.covered[k] as f32 > min)
            .count() as u32
            + 1
    }
}

/// Each `auto_layers` camera's last count, shared by the render world (which decides
/// with it) and the main world (which publishes
/// [`LAYERS_IN_USE`](crate::diagnostics::LAYERS_IN_USE)).
#[derive(Resource, Clone, Default)]
pub(crate) struct LayerCoverage(Arc<Mutex<HashMap<MainEntity, Coverage>>>);

/// How many layers a camera captures and how many of them its AO samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct LayerCount {
    pub captured: u32,
    pub sampled: u32,
}

/// The layers an `auto_layers` camera with at most `max` layers captures and samples,
/// from its last count: before any, all of them; where even the layer captured to watch
/// for more is covered, all of them again; otherwise the layers in use, and one more.
pub(crate) fn auto_layer_count(max: u32, coverage: Option<&Coverage>) -> LayerCount {
    let all = LayerCount {
        captured: max,
        sampled: max,
    };
    let Some(coverage) = coverage else {
        return all;
    };
    let captured = coverage.captured.min(max);
    let in_use = coverage.layers_in_use().min(max);
    if in_use == captured && captured < max {
        return all;
    }
    LayerCount {
        captured: (in_use + 1).min(max),
        sampled: in_use,
    }
}

impl LayerCoverage {
    /// The counts, to read or replace.
    pub(crate) fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<MainEntity, Coverage>> {
        self.0.lock().unwrap()
    }

    /// The clamped settings a camera renders with this frame, `layers` being the layers it
    /// captures, and the layers its AO samples.
    pub(crate) fn settings_for(
        &self,
        camera: MainEntity,
        settings: &MultiLayerSsao,
    ) -> (MultiLayerSsao, u32) {
        let mut settings = settings.rendered();
        if !settings.layers.auto_count {
            let layers = settings.layers.count;
            return (settings, layers);
        }
        let count = auto_layer_count(settings.layers.count, self.lock().get(&camera));
        settings.layers.count = count.captured;
        (settings, count.sampled)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A count of 1000 pixels with `covered` pixels in the leading layers.
    fn counted(captured: u32, covered: &[u32]) -> Coverage {
        let mut all = [0; MAX_LAYERS];
        all[..covered.len()].copy_from_slice(covered);
        Coverage {
            covered: all,
            pixels: 1000,
            captured,
        }
    }

    #[test]
    fn layers_in_use_are_the_leading_covered_layers() {
        // 1 % of 1000 pixels is 10: a layer needs more than that.
        assert_eq!(counted(4, &[1000, 0, 0, 0]).layers_in_use(), 1);
        assert_eq!(counted(4, &[1000, 10, 0, 0]).layers_in_use(), 1);
        assert_eq!(counted(4, &[1000, 11, 11, 0]).layers_in_use(), 3);
        // Only captured layers count.
        assert_eq!(counted(2, &[1000, 500, 500]).layers_in_use(), 2);
    }

    #[test]
    fn the_count_captures_one_layer_more_than_it_samples() {
        let count =
            |captured, covered: &[u32]| auto_layer_count(8, Some(&counted(captured, covered)));
        // Before any count: everything.
        assert_eq!(
            auto_layer_count(8, None),
            LayerCount {
                captured: 8,
                sampled: 8
            }
        );
        // A plane: one layer sampled, one more captured to watch.
        assert_eq!(
            count(8, &[1000]),
            LayerCount {
                captured: 2,
                sampled: 1
            }
        );
        // The watching layer is covered: everything, until the next count.
        assert_eq!(
            count(2, &[1000, 300]),
            LayerCount {
                captured: 8,
                sampled: 8
            }
        );
        assert_eq!(
            count(8, &[1000, 300, 200]),
            LayerCount {
                captured: 4,
                sampled: 3
            }
        );
        // Never more than the maximum.
        assert_eq!(
            auto_layer_count(3, Some(&counted(3, &[1000, 300, 200]))),
            LayerCount {
                captured: 3,
                sampled: 3
            }
        );
    }
}
