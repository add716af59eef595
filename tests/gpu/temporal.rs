//! AO over time: the noise pattern with temporal jitter.

use bevy::{prelude::*, render::camera::TemporalJitter};
use bevy_multilayer_ssao::{
    MultiLayerSsao, SsaoResolution,
    reference::{Estimator, ReferenceSettings},
};

use crate::{
    harness::{Harness, Shot},
    reference::trace_camera,
    scenes,
};

/// Root mean square of `a − b`.
fn rmse(a: &[f32], b: &[f32]) -> f32 {
    let sum: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    (sum / a.len() as f32).sqrt()
}

/// Without temporal jitter the noise stays, so consecutive frames are equal (no shimmer on
/// a still image). With `TemporalJitter` (which TAA adds; here with a zero offset, so the
/// projection stays the reference's) the pattern moves every frame: frames differ, and the
/// mean of 16 frames is closer to the ray-traced reference than one frame is, because the
/// part of one frame's error that is the noise pattern's averages out over 16 patterns
/// while the estimator's bias stays. The blur is off and the resolution full so that the
/// noise reaches the AO; the reference (128 rays per pixel) is common to both RMSEs, so
/// its own noise cannot decide the comparison.
pub fn temporal_jitter_moves_the_noise(h: &mut Harness) {
    let settings = MultiLayerSsao {
        blur_radius: 0,
        resolution: SsaoResolution::Full,
        ..MultiLayerSsao::default()
    };
    let camera = h.spawn(Shot::new(scenes::pole()).ssao(Some(settings.clone())));
    h.step(3);
    h.settle();
    let still = [h.read_back(camera), h.read_back(camera)];
    assert_eq!(
        still[0].ao(),
        still[1].ao(),
        "without temporal jitter two frames differ"
    );
    h.world_mut()
        .entity_mut(camera)
        .insert(TemporalJitter::default());
    h.step(2);
    h.settle();
    let frames: Vec<Vec<f32>> = (0..16).map(|_| h.read_back(camera).ao().to_vec()).collect();
    let changed = frames[0]
        .iter()
        .zip(&frames[1])
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        changed > frames[0].len() / 10,
        "with temporal jitter only {changed} pixels changed between frames"
    );
    let reference = trace_camera(
        h,
        camera,
        &ReferenceSettings {
            radius: settings.radius,
            samples: 128,
            estimator: Estimator::Cosine,
        },
    );
    let mean: Vec<f32> = (0..frames[0].len())
        .map(|i| frames.iter().map(|f| f[i]).sum::<f32>() / frames.len() as f32)
        .collect();
    let one = rmse(&frames[0], &reference.ao);
    let averaged = rmse(&mean, &reference.ao);
    println!("    RMSE of one frame {one:.4}, of the mean of 16 frames {averaged:.4}");
    assert!(
        averaged < one,
        "the mean of 16 jittered frames (RMSE {averaged}) is no closer to the reference than one frame ({one})"
    );
    h.assert_no_render_errors("temporal jitter");
}
