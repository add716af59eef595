//! AO over time: the noise pattern with temporal jitter, and temporal accumulation.

use bevy::{prelude::*, render::camera::TemporalJitter};
use bevy_multilayer_ssao::{
    AoBlur, AoDebugView, AoResolution, LayerBorder, MultiLayerSsao, OcclusionEstimator,
    ResetAoHistory, SampleSpread,
    reference::{Estimator, ReferenceSettings},
};

use crate::{
    harness::{Harness, Shot},
    reference::{cosine_reference, trace_camera},
    scenes,
    stress::CACHE_FRAMES,
};

/// The label of the history textures (`src/temporal/mod.rs`).
const HISTORY_LABEL: &str = "multilayer_ssao_temporal_history";

/// Spawns `shot`'s scene with two cameras of its pose: one with `shot`'s settings, and one
/// with the same settings but without accumulation and with `TemporalJitter` (a zero
/// offset: the projection is not jittered), whose noise pattern moves along the same
/// per-frame sequence. In any frame the second shows the single-frame AO the first would
/// have without a history. Returns (accumulating, single-frame).
fn with_single_frame_twin(h: &mut Harness, shot: Shot) -> (Entity, Entity) {
    let mut single = shot.ssao.clone().expect("the shot has our AO");
    single.temporal_frames = 0;
    let twin = Shot {
        ssao: Some(single),
        projection: shot.projection.clone(),
        ..Shot::new(shot.scene.clone()).size(shot.size.x, shot.size.y)
    };
    let accumulating = h.spawn(shot);
    let target = h.new_target(twin.size);
    let single = h.spawn_camera(&twin, target);
    h.world_mut()
        .entity_mut(single)
        .insert(TemporalJitter::default());
    h.step(3);
    h.settle();
    (accumulating, single)
}

/// The `frames` frames after `accumulating`'s history is reset, each read back from
/// itself: `[frame][single, accumulating]`.
fn frames_after_a_reset(
    h: &mut Harness,
    accumulating: Entity,
    single: Entity,
    frames: usize,
) -> Vec<Vec<Vec<f32>>> {
    h.world_mut()
        .entity_mut(accumulating)
        .insert(ResetAoHistory);
    h.read_ao_frames(&[single, accumulating], frames)
}

/// Root mean square of `a − b`.
fn rmse(a: &[f32], b: &[f32]) -> f32 {
    let sum: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    (sum / a.len() as f32).sqrt()
}

/// Without temporal jitter the noise stays, so consecutive frames are equal (no shimmer on
/// a still image). With `TemporalJitter` (which TAA adds; here with a zero offset, so the
/// projection stays put) the pattern moves every frame, and consecutive frames must be no
/// more alike than independent ones: TAA then averages new samples, not the same error.
///
/// The blur is off and the resolution full so that the noise reaches the AO. Over N = 16
/// frames, each pixel's residuals r_i = f_i − mean about its own mean sum to zero, so for
/// independent (exchangeable) frames the correlation of two frames' residuals over the
/// pixels has the expectation −1/(N − 1); a pattern that moved little from one frame to
/// the next would correlate them positively, one that stayed would leave no residual.
/// The mean correlation of the 15 consecutive pairs must therefore stay at most
/// −1/(N − 1) plus four standard errors of one pair's correlation, 1/√n over the n
/// pixels with any residual (the mean over pairs only has a smaller one). It may lie
/// lower: a low-discrepancy sequence spreads consecutive patterns apart on purpose.
pub fn temporal_jitter_moves_the_noise(h: &mut Harness) {
    let settings = MultiLayerSsao {
        blur: AoBlur {
            radius: 0,
            ..default()
        },
        resolution: AoResolution::Full,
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
    let frames: Vec<Vec<f64>> = (0..16)
        .map(|_| h.read_back(camera).ao().iter().map(|&a| a as f64).collect())
        .collect();
    let n = frames.len() as f64;
    let pixels = frames[0].len();
    let mean: Vec<f64> = (0..pixels)
        .map(|i| frames.iter().map(|f| f[i]).sum::<f64>() / n)
        .collect();
    let residuals: Vec<Vec<f64>> = frames
        .iter()
        .map(|f| f.iter().zip(&mean).map(|(a, m)| a - m).collect())
        .collect();
    let noisy = (0..pixels)
        .filter(|&i| residuals.iter().any(|r| r[i] != 0.0))
        .count();
    assert!(
        noisy > pixels / 10,
        "with temporal jitter only {noisy} of {pixels} pixels change over the frames"
    );
    let correlation = |a: &[f64], b: &[f64]| {
        let ab: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
        let aa: f64 = a.iter().map(|x| x * x).sum();
        let bb: f64 = b.iter().map(|y| y * y).sum();
        ab / (aa * bb).sqrt()
    };
    let consecutive: f64 = residuals
        .windows(2)
        .map(|pair| correlation(&pair[0], &pair[1]))
        .sum::<f64>()
        / (n - 1.0);
    let independent = -1.0 / (n - 1.0);
    let bound = independent + 4.0 / (noisy as f64).sqrt();
    println!(
        "    consecutive frames' residuals correlate by {consecutive:.4} on average over {noisy} noisy pixels \
         (independent frames: {independent:.4}, bound {bound:.4})"
    );
    assert!(
        consecutive <= bound,
        "consecutive jittered frames correlate by {consecutive}, more than independent ones (bound {bound})"
    );
    h.assert_no_render_errors("temporal jitter");
}

/// Root mean square of one frame's error against the reference, after accumulation over
/// 16 still frames and without it.
///
/// The settings make the noise the larger part of one frame's error: 2 directions of 4
/// steps at full resolution and no blur, on `corner`, whose floor and wall one depth
/// layer sees whole (so the estimator's bias is small). Both cameras see the same frames'
/// noise patterns (see [`with_single_frame_twin`]): the accumulated one averages 16 of
/// them with equal weights (its first 16 frames), which divides the noise's variance by
/// up to 16 where the patterns are independent, while the bias and the reference's own
/// noise (512 rays: at most 0.5 / √512 ≈ 0.022 per pixel) stay. The bound, 0.7,
/// then holds while the noise's standard deviation exceeds about 1.1 × the bias and
/// reference noise together; the single-frame RMSE printed shows how far that is met.
pub fn accumulation_converges_on_a_still_camera(h: &mut Harness) {
    let settings = noisy_accumulation();
    let (accumulating, single) =
        with_single_frame_twin(h, Shot::new(scenes::corner()).ssao(Some(settings.clone())));
    // The history starts with the frame after the reset, so the last frame read is its
    // 16th.
    let all = frames_after_a_reset(h, accumulating, single, 16);
    let size = h.read_back(single).ao_size;
    assert_mean_where_unclamped(&all, size, "a still camera");
    let frames = all.last().unwrap().clone();
    let reference = trace_camera(
        h,
        accumulating,
        &ReferenceSettings {
            radius: settings.radius,
            samples: 512,
            estimator: Estimator::Cosine,
        },
    );
    let one = rmse(&frames[0], &reference.ao);
    let accumulated = rmse(&frames[1], &reference.ao);
    println!("    RMSE of one frame {one:.4}, after 16 accumulated frames {accumulated:.4}");
    assert!(
        accumulated <= 0.7 * one,
        "after 16 still frames the accumulated AO has RMSE {accumulated}, more than 0.7 × one frame's {one}"
    );
    h.assert_no_render_errors("accumulation on a still camera");
}

/// After a camera cut ([`ResetAoHistory`]) the first frame is the single-frame AO: the
/// history is dropped, so the frame's own AO is written and then blurred as without
/// accumulation. The history's unorm16 AO rounds by at most 0.5 / 65535 ≈ 8e-6, which can
/// move a value across a rounding boundary of the `R16Float` AO texture it is written
/// back to: one step of that format, 2⁻¹¹ ≈ 4.9e-4 just below 1, and the blur averages
/// such steps. So the two differ by at most about 4.9e-4, within 1e-3 (the issue's
/// bound); on a GPU with the `R32Float` AO texture, by about 8e-6. The
/// frame after it accumulates again, and must differ from the single-frame AO (else the
/// test would pass with accumulation doing nothing).
pub fn camera_cut_starts_from_the_frame(h: &mut Harness) {
    let settings = MultiLayerSsao {
        temporal_frames: 16,
        // The whole set every frame, as the single-frame twin takes it.
        sample_spread: SampleSpread::Off,
        ..MultiLayerSsao::default()
    };
    let scene = scenes::pole_before_crease();
    let pose = scene.camera_transform();
    let (accumulating, single) = with_single_frame_twin(h, Shot::new(scene).ssao(Some(settings)));
    // Accumulate elsewhere first: the history then holds another view.
    *h.world_mut().get_mut::<Transform>(accumulating).unwrap() =
        Transform::from_xyz(2.5, 1.2, 2.0).looking_at(Vec3::new(0.0, 0.4, 0.0), Vec3::Y);
    h.step(8);
    let mut camera = h.world_mut().entity_mut(accumulating);
    *camera.get_mut::<Transform>().unwrap() = pose;
    camera.insert(ResetAoHistory);
    let cut = h.read_aos(&[single, accumulating]);
    let largest = largest_difference(&cut[0], &cut[1]);
    println!("    first frame after the cut: largest difference {largest:.2e}");
    assert!(
        largest <= 1e-3,
        "the first frame after a camera cut differs from the single-frame AO by {largest}"
    );
    let next = h.read_aos(&[single, accumulating]);
    let accumulated = largest_difference(&next[0], &next[1]);
    assert!(
        accumulated > 1e-3,
        "the frame after the cut equals the single-frame AO (largest difference {accumulated}): nothing was accumulated"
    );
    h.assert_no_render_errors("camera cut");
}

/// The largest error the accumulated AO of a still camera may have against the mean of
/// the `n` single-frame AOs it averaged: each blend rounds the unorm16 history by at most
/// 0.5 / 65535, and the error carries into the next frame with a weight below 1; the
/// resolve then writes an `R16Float` AO texture, whose step is 2⁻¹¹ for values in
/// [0.5, 1]. A storage write may convert to it by truncation (lavapipe does), so a value
/// a unorm16 rounding below an `R16Float` value lands a whole step below it: one step.
/// The frames compared were written in that format, so they add nothing.
fn accumulation_rounding(n: usize) -> f32 {
    n as f32 * 0.5 / 65535.0 + 2f32.powi(-11)
}

/// Checks the exact truth of accumulation on a still camera: `frames[i]` holds the
/// single-frame twin's AO and the accumulated AO of the `i`-th frame after a reset (blur
/// off, so the twin's AO is what the temporal stage blends). Wherever the running mean of
/// the twin's frames stayed within each frame's 3 × 3 range (the neighbourhood clamp left
/// it alone), the accumulated AO of the last frame is that mean, within
/// [`accumulation_rounding`]. Not vacuous: somewhere there the mean differs from the last
/// frame by ten times that, so a history that was not kept shows.
fn assert_mean_where_unclamped(frames: &[Vec<Vec<f32>>], size: UVec2, what: &str) {
    assert_mean_along_tracks(frames, size, 0, 0.0, what);
}

/// [`assert_mean_where_unclamped`] for a camera whose image moves `shift` pixels left
/// per frame (an orthographic camera panning right by whole pixels): the point at pixel
/// x of the last frame was at x + shift · (n − 1 − j) in frame j, and the mean is taken
/// along that track; pixels whose track leaves the viewport are not checked. `extra` is
/// added to the bound (the reprojection's own error, argued by the caller).
fn assert_mean_along_tracks(
    frames: &[Vec<Vec<f32>>],
    size: UVec2,
    shift: i32,
    extra: f32,
    what: &str,
) {
    let n = frames.len();
    let tolerance = accumulation_rounding(n) + extra;
    let (w, h) = (size.x as i32, size.y as i32);
    let index = |x: i32, y: i32| (y * w + x) as usize;
    let (mut worst, mut telling, mut unclamped) = (0.0f32, 0.0f32, 0);
    for y in 0..h {
        for x in 0..w {
            let track = |j: usize| x + shift * (n - 1 - j) as i32;
            if (0..n).any(|j| !(0..w).contains(&track(j))) {
                continue;
            }
            let mut mean = frames[0][0][index(track(0), y)];
            let mut clamped = false;
            for (k, frame) in frames.iter().enumerate().skip(1) {
                let single = &frame[0];
                let tx = track(k);
                let (low, high) = range_3x3(single, size, tx, y);
                clamped |= mean < low || mean > high;
                mean += (single[index(tx, y)] - mean) / (k + 1) as f32;
            }
            if clamped {
                continue;
            }
            unclamped += 1;
            let last = &frames[n - 1];
            worst = worst.max((last[1][index(x, y)] - mean).abs());
            telling = telling.max((last[0][index(x, y)] - mean).abs());
        }
    }
    println!(
        "    {what}: {unclamped} pixels never clamped; accumulated minus the mean of {n} frames at most {worst:.2e} (bound {tolerance:.2e}); the last frame differs from the mean by up to {telling:.3}"
    );
    assert!(
        telling > 10.0 * tolerance,
        "{what}: the mean of {n} frames is the last frame wherever the clamp is idle (at most {telling} apart): the check cannot tell"
    );
    assert!(
        worst <= tolerance,
        "{what}: where the clamp is idle, the accumulated AO is {worst} from the mean of {n} frames (bound {tolerance})"
    );
}

/// The lowest and highest of `ao` (a `size` image) over the 3 × 3 pixels around `(x, y)`
/// that lie inside it: the range the accumulation clamps a history to.
fn range_3x3(ao: &[f32], size: UVec2, x: i32, y: i32) -> (f32, f32) {
    let (w, h) = (size.x as i32, size.y as i32);
    let mut range = (f32::MAX, f32::MIN);
    for (nx, ny) in (y - 1..=y + 1).flat_map(|ny| (x - 1..=x + 1).map(move |nx| (nx, ny))) {
        if (0..w).contains(&nx) && (0..h).contains(&ny) {
            let v = ao[(ny * w + nx) as usize];
            range = (range.0.min(v), range.1.max(v));
        }
    }
    range
}

/// Settings whose noise dominates one frame's AO and reaches the temporal stage as is: 2
/// directions of 4 steps at full resolution, no blur, 16 frames of history.
fn noisy_accumulation() -> MultiLayerSsao {
    MultiLayerSsao {
        directions: 2,
        steps: 4,
        blur: AoBlur {
            radius: 0,
            ..default()
        },
        resolution: AoResolution::Full,
        temporal_frames: 16,
        // Every frame the whole set, as the single-frame twin takes it, whatever the
        // estimator (`spread_cycle_equals_one_frame_of_the_whole_set` tests the spread).
        sample_spread: SampleSpread::Off,
        ..MultiLayerSsao::default()
    }
}

/// The plane test follows the pixel's footprint in world units, right for both
/// projections:
/// - an orthographic camera with a negative near plane accumulates the points behind its
///   position (view depth ≤ 0, where a tolerance proportional to the depth is ≤ 0): the
///   exact truth of [`assert_mean_where_unclamped`] holds there (`corner`, seen from 10
///   units past its geometry);
/// - an isometric camera at (50, 50, 50) (view depth about 87, so a tolerance of 1 % of
///   it would be 0.87) drops the history where a lid 0.5 above the floor slid away: the
///   floor and the small blocks it uncovered (0.2 high, so 0.3 below the lid's plane) are
///   new surfaces, and the first frame after is the single-frame AO there, within
///   [`accumulation_rounding`] of one frame. The tolerance there is 2 pixels of 6 / 90
///   world units plus 1e-3 of the planes' offsets from the eye (about 50): 0.18.
pub fn orthographic_history_follows_the_pixel_footprint(h: &mut Harness) {
    use bevy::camera::ScalingMode;
    let mut scene = scenes::corner();
    let forward = (scene.target - scene.eye).normalize();
    scene.eye += forward * 10.0;
    scene.target += forward * 10.0;
    let behind = Projection::Orthographic(OrthographicProjection {
        near: -40.0,
        scaling_mode: ScalingMode::FixedVertical {
            viewport_height: 3.0,
        },
        ..OrthographicProjection::default_3d()
    });
    let (accumulating, single) = with_single_frame_twin(
        h,
        Shot::new(scene)
            .projection(behind)
            .ssao(Some(noisy_accumulation())),
    );
    let frames = frames_after_a_reset(h, accumulating, single, 8);
    let size = h.read_back(single).ao_size;
    assert_mean_where_unclamped(&frames, size, "behind an orthographic camera");

    // The lid and the blocks under it.
    let lid = scenes::SceneObject::new(
        Cuboid::new(4.0, 0.05, 4.0),
        Transform::from_xyz(0.0, 0.475, 0.0),
        Color::srgb(0.7, 0.7, 0.7),
    );
    let mut objects = vec![scenes::floor(20.0), lid];
    for (x, z) in [
        (-1.0, -1.0),
        (-1.0, 0.6),
        (0.4, -0.8),
        (0.8, 0.9),
        (0.0, 0.0),
    ] {
        objects.push(scenes::SceneObject::new(
            Cuboid::new(0.3, 0.2, 0.3),
            Transform::from_xyz(x, 0.1, z),
            Color::srgb(0.5, 0.5, 0.6),
        ));
    }
    let isometric = Projection::Orthographic(OrthographicProjection {
        scaling_mode: ScalingMode::FixedVertical {
            viewport_height: 6.0,
        },
        ..OrthographicProjection::default_3d()
    });
    let scene = scenes::Scene {
        name: "lid_over_blocks",
        objects,
        eye: Vec3::splat(50.0),
        target: Vec3::ZERO,
    };
    let (accumulating, single) = with_single_frame_twin(
        h,
        Shot::new(scene)
            .projection(isometric)
            .ssao(Some(noisy_accumulation())),
    );
    h.step(10);
    // The pixels that showed the lid's top well inside its edges.
    let frame = h.read_back(accumulating);
    let uncovered: Vec<usize> = (-6..=6)
        .flat_map(|i| (-6..=6).map(move |j| Vec3::new(i as f32 * 0.25, 0.5, j as f32 * 0.25)))
        .filter_map(|point| frame.pixel_of(point))
        .map(|pixel| (pixel.y * frame.ao_size.x + pixel.x) as usize)
        .collect();
    assert!(uncovered.len() > 100, "the lid is off screen");
    move_mesh(h, Vec3::new(0.0, 0.475, 0.0), Vec3::X * 30.0);
    let after = h.read_aos(&[single, accumulating]);
    let worst = uncovered
        .iter()
        .map(|&i| (after[0][i] - after[1][i]).abs())
        .fold(0.0f32, f32::max);
    let tolerance = accumulation_rounding(1);
    println!(
        "    isometric view, the frame the lid slid away: accumulated minus single-frame at most {worst:.2e} over {} uncovered pixels (bound {tolerance:.2e})",
        uncovered.len()
    );
    assert!(
        worst <= tolerance,
        "an isometric camera kept the lid's history on the surfaces it uncovered: {worst} from the single-frame AO"
    );
    h.assert_no_render_errors("orthographic accumulation");
}

/// The history follows the camera: an orthographic camera panning right by exactly one
/// pixel's world size per frame (1/30 of a unit on `corner` at 3 units over 90 rows) sees
/// every static point one pixel further left each frame, so its reprojected history is
/// one texel, and the exact truth of [`assert_mean_where_unclamped`] holds along each
/// point's track. Bevy's motion vectors are `Rg16Float`: the one-pixel motion, 1/160 in
/// uv, carries a relative error of up to one f16 step, 2⁻¹⁰ (a store may truncate, see
/// [`accumulation_rounding`]), so the bilinear tap lands up to 160 · (1/160) · 2⁻¹⁰ ≈
/// 9.8e-4 of a texel off, weighting a neighbour whose AO differs by at most 1 by that
/// much per frame: 8 × 9.8e-4 over 8 frames, added to the bound.
pub fn history_follows_a_panning_camera(h: &mut Harness) {
    use bevy::camera::ScalingMode;
    let projection = Projection::Orthographic(OrthographicProjection {
        scaling_mode: ScalingMode::FixedVertical {
            viewport_height: 3.0,
        },
        ..OrthographicProjection::default_3d()
    });
    let (accumulating, single) = with_single_frame_twin(
        h,
        Shot::new(scenes::corner())
            .projection(projection)
            .ssao(Some(noisy_accumulation())),
    );
    let size = h.read_back(single).ao_size;
    let pixel = 3.0 / size.y as f32;
    h.world_mut()
        .entity_mut(accumulating)
        .insert(ResetAoHistory);
    let frames = 8;
    // Every frame rendered moves the cameras, so frame j + 1 sees the scene one pixel
    // further than frame j.
    let all = h.read_ao_frames_watching(&[single, accumulating], frames, |h| {
        for camera in [accumulating, single] {
            let mut transform = h.world_mut().get_mut::<Transform>(camera).unwrap();
            let right = transform.right().as_vec3();
            transform.translation += right * pixel;
        }
    });
    assert_mean_along_tracks(
        &all,
        size,
        1,
        frames as f32 * 2f32.powi(-10),
        "a camera panning by whole pixels",
    );
    h.assert_no_render_errors("panning camera");
}

/// A change of a setting that changes the AO (the radius), and a resize, start the
/// history again: the first frame they reach is the single-frame AO, within
/// [`accumulation_rounding`] of one frame (over the pixels the resized viewport still
/// covers; the capture image keeps its size), where the frame before was an accumulated
/// one (checked: more than 1e-3 from the single-frame AO).
pub fn settings_changes_and_resizes_restart_the_history(h: &mut Harness) {
    let settings = noisy_accumulation();
    let (accumulating, single) = with_single_frame_twin(
        h,
        Shot::new(scenes::pole_before_crease()).ssao(Some(settings.clone())),
    );
    let width = h.read_back(single).ao_size.x;
    let tolerance = accumulation_rounding(1);
    let check = |h: &mut Harness, what: &str, change: &dyn Fn(&mut Harness), covered: UVec2| {
        h.step(6);
        let before = h.read_aos(&[single, accumulating]);
        assert!(
            largest_difference(&before[0], &before[1]) > 1e-3,
            "{what}: the frame before equals the single-frame AO: nothing was accumulated"
        );
        change(h);
        // A resized target reaches the camera's viewport a frame later (Bevy updates
        // camera sizes on the image's change event): the restart is within 3 frames.
        let after = h.read_ao_frames(&[single, accumulating], 3);
        let index = |x: u32, y: u32| (y * width + x) as usize;
        let difference = |frame: &Vec<Vec<f32>>| {
            (0..covered.y)
                .flat_map(|y| (0..covered.x).map(move |x| (x, y)))
                .map(|(x, y)| (frame[0][index(x, y)] - frame[1][index(x, y)]).abs())
                .fold(0.0f32, f32::max)
        };
        let largest = after.iter().map(difference).fold(f32::MAX, f32::min);
        println!(
            "    first frame after {what}: largest difference {largest:.2e} (bound {tolerance:.2e})"
        );
        assert!(
            largest <= tolerance,
            "no frame of the 3 after {what} is the single-frame AO (the closest differs by {largest})"
        );
    };
    let radius = MultiLayerSsao {
        radius: 0.7,
        ..settings
    };
    check(
        h,
        "a change of radius",
        &|h: &mut Harness| {
            h.world_mut()
                .entity_mut(accumulating)
                .insert(radius.clone());
            h.world_mut().entity_mut(single).insert(MultiLayerSsao {
                temporal_frames: 0,
                ..radius.clone()
            });
        },
        UVec2::new(160, 90),
    );
    let smaller = UVec2::new(120, 68);
    check(
        h,
        "a resize",
        &|h: &mut Harness| {
            h.resize_target(accumulating, smaller);
            h.resize_target(single, smaller);
        },
        smaller,
    );
    h.assert_no_render_errors("history restarts");
}

/// What a moving object looks like under accumulation, as the docs say: the plane test
/// follows the camera's motion only, so a surface moving along its normal by more than
/// the tolerance per frame (here 0.2 a frame toward the camera, against two pixels'
/// world size of about 0.05 at that depth) keeps no history, and its pixels show the
/// frame's own AO, within [`accumulation_rounding`] of one frame; a surface of the same
/// object moving within its own plane keeps its history (its AO differs from the single
/// frame's by more than 1e-3). An L of two panels slides toward the camera: the upright
/// one moves along its normal, the lying one within its plane; both are measured beside
/// their crease, where the AO is occluded and noisy.
pub fn movers_keep_history_only_within_their_plane(h: &mut Harness) {
    let panel = scenes::grey_box;
    let scene = scenes::Scene {
        name: "sliding_l",
        objects: vec![
            panel(Vec3::new(3.0, 0.05, 1.5), Vec3::new(0.0, 0.0, 0.0)),
            panel(Vec3::new(3.0, 1.5, 0.05), Vec3::new(0.0, 0.75, -0.75)),
        ],
        eye: Vec3::new(0.0, 1.5, 4.0),
        target: Vec3::new(0.0, 0.3, 0.0),
    };
    let (accumulating, single) =
        with_single_frame_twin(h, Shot::new(scene).ssao(Some(noisy_accumulation())));
    let frame = h.read_back(single);
    let (step, frames) = (0.2, 6);
    let movers: Vec<Entity> = {
        let world = h.world_mut();
        let mut meshes = world.query::<(Entity, &Transform, &Mesh3d)>();
        meshes
            .iter(world)
            .filter(|(_, transform, _)| {
                [Vec3::ZERO, Vec3::new(0.0, 0.75, -0.75)].contains(&transform.translation)
            })
            .map(|(entity, ..)| entity)
            .collect()
    };
    assert_eq!(movers.len(), 2, "the L's panels");
    let all = h.read_ao_frames_watching(&[single, accumulating], frames, |h| {
        for &mover in &movers {
            h.world_mut()
                .get_mut::<Transform>(mover)
                .unwrap()
                .translation
                .z += step;
        }
    });
    let last = &all[frames - 1];
    // In the last frame the L has moved (frames − 1) steps toward the camera.
    let offset = Vec3::Z * step * (frames - 1) as f32;
    let pixels = |points: Vec<Vec3>| -> Vec<usize> {
        points
            .into_iter()
            .filter_map(|p| frame.pixel_of(p + offset))
            .map(|pixel| (pixel.y * frame.ao_size.x + pixel.x) as usize)
            .collect()
    };
    let largest = |indices: &[usize]| {
        indices
            .iter()
            .map(|&i| (last[0][i] - last[1][i]).abs())
            .fold(0.0f32, f32::max)
    };
    let grid = |f: &dyn Fn(f32, f32) -> Vec3| -> Vec<Vec3> {
        (-8..=8)
            .flat_map(|i| (1..=4).map(move |j| (i as f32 * 0.1, j as f32 * 0.05)))
            .map(|(x, d)| f(x, d))
            .collect()
    };
    // Upright: its front face (z = −0.725) just above the crease; lying: its top
    // (y = 0.025) just in front of it.
    let upright = pixels(grid(&|x, d| Vec3::new(x, 0.025 + d, -0.725)));
    let lying = pixels(grid(&|x, d| Vec3::new(x, 0.025, -0.725 + d)));
    assert!(
        upright.len() > 30 && lying.len() > 30,
        "the crease is off screen"
    );
    let (along_normal, in_plane) = (largest(&upright), largest(&lying));
    let tolerance = accumulation_rounding(1);
    println!(
        "    sliding L: the face moving along its normal is {along_normal:.2e} from the single frame (bound {tolerance:.2e}), the one moving in its plane {in_plane:.3}"
    );
    assert!(
        along_normal <= tolerance,
        "a surface moving along its normal kept history: {along_normal} from the single-frame AO"
    );
    assert!(
        in_plane > 1e-3,
        "a surface moving in its own plane kept no history ({in_plane} from the single-frame AO)"
    );
    h.assert_no_render_errors("movers");
}

/// The blur runs after the temporal stage, so its settings cannot change the history,
/// and neither can the debug view between the lit image and the AO, nor
/// `temporal_frames` within the frames accumulated so far: changing them keeps it. Two
/// cameras accumulate the same view from the same reset, one with other values of those
/// settings; once it takes the other's, the two render the same inputs with the same
/// arithmetic, so their AO is equal bit for bit. A reset would give the changed one the
/// single-frame AO instead.
pub fn blur_and_display_settings_keep_the_history(h: &mut Harness) {
    let kept = MultiLayerSsao {
        directions: 2,
        steps: 4,
        blur: AoBlur {
            radius: 2,
            ..default()
        },
        resolution: AoResolution::Full,
        temporal_frames: 16,
        ..MultiLayerSsao::default()
    };
    let changed = MultiLayerSsao {
        blur: AoBlur {
            radius: 5,
            sharpness: 10.0,
        },
        temporal_frames: 32,
        ..kept.clone()
    };
    let shot = |settings: &MultiLayerSsao| {
        Shot::new(scenes::pole_before_crease()).ssao(Some(settings.clone()))
    };
    let reference = h.spawn(shot(&kept));
    let target = h.new_target(UVec2::new(160, 90));
    let other = h.spawn_camera(
        &shot(&changed).debug_view(AoDebugView::AmbientOcclusion),
        target,
    );
    h.step(3);
    h.settle();
    for camera in [reference, other] {
        h.world_mut().entity_mut(camera).insert(ResetAoHistory);
    }
    h.step(6);
    let before = h.read_aos(&[reference, other]);
    assert!(
        largest_difference(&before[0], &before[1]) > 1e-3,
        "the blur's settings do not change the AO: the case shows nothing"
    );
    // The other camera takes the kept settings and, like the reference camera, shows no
    // debug view.
    h.world_mut()
        .entity_mut(other)
        .insert(kept)
        .remove::<AoDebugView>();
    let after = h.read_aos(&[reference, other]);
    let largest = largest_difference(&after[0], &after[1]);
    println!("    after taking the other blur settings: largest difference {largest:.2e}");
    assert!(
        largest == 0.0,
        "changing the blur's settings changed the accumulated AO by {largest}: the history was reset"
    );
    h.assert_no_render_errors("blur settings changed under accumulation");
}

/// A frame whose AO the AO stage did not compute (its new pipeline compiling after the
/// estimator changed) never enters the history. In a child process whose pipelines
/// compile asynchronously, as a game's do, an accumulating camera and its single-frame
/// twin switch from the cosine horizon to HBAO's, whose mean AO differs. Until the new
/// pipeline is ready the AO texture holds an older frame's output; the first frame the
/// twin shows the new estimator's AO, the accumulating camera must show the same
/// (nothing before it is a history of that AO), within [`accumulation_rounding`] of one
/// frame, and the frame after must differ (accumulation resumed).
pub fn frames_the_ao_stage_skipped_never_enter_the_history(h: &mut Harness) {
    if !crate::layers::in_child_with_async_pipelines(
        "temporal::frames_the_ao_stage_skipped_never_enter_the_history",
    ) {
        return;
    }
    let settings = noisy_accumulation();
    let (accumulating, single) = with_single_frame_twin(
        h,
        Shot::new(scenes::pole_before_crease()).ssao(Some(settings.clone())),
    );
    h.step_until_pipelines_are_ready(2000);
    h.step(4);
    let mean = |ao: &[f32]| ao.iter().sum::<f32>() / ao.len() as f32;
    // The mean moves a little from frame to frame (the noise pattern moves); the switch
    // must move it by far more, to tell its frames apart.
    let olds: Vec<f32> = (0..4)
        .map(|_| mean(&h.read_aos(&[single]).remove(0)))
        .collect();
    let old = olds.iter().sum::<f32>() / olds.len() as f32;
    let spread = olds.iter().fold(0.0f32, |m, o| m.max((o - old).abs()));
    let horizon = MultiLayerSsao {
        estimator: OcclusionEstimator::HORIZON,
        ..settings
    };
    h.world_mut()
        .entity_mut(accumulating)
        .insert(horizon.clone());
    h.world_mut().entity_mut(single).insert(MultiLayerSsao {
        temporal_frames: 0,
        ..horizon
    });
    let frames = h.read_ao_frames(&[single, accumulating], 60);
    h.step_until_pipelines_are_ready(2000);
    let new = mean(&h.read_aos(&[single]).remove(0));
    println!("    mean AO: cosine horizon {old:.5} (± {spread:.1e} over frames), HBAO {new:.5}");
    assert!(
        (new - old).abs() > 10.0 * spread,
        "HBAO's mean AO {new} is too close to the cosine horizon's {old} (frame to frame ± {spread}): the switch cannot be told"
    );
    let first = frames
        .iter()
        .position(|frame| (mean(&frame[0]) - new).abs() < (mean(&frame[0]) - old).abs())
        .expect("the new estimator's AO did not appear within 60 frames");
    println!("    the new estimator's pipeline took {first} frames to compile");
    assert!(
        first >= 1,
        "the new estimator's AO appeared in the first frame: no frame went without it, the case shows nothing"
    );
    assert!(
        first + 1 < frames.len(),
        "no frame after the first computed one"
    );
    let largest = largest_difference(&frames[first][0], &frames[first][1]);
    let tolerance = accumulation_rounding(1);
    println!(
        "    first computed frame: accumulated minus single-frame at most {largest:.2e} (bound {tolerance:.2e})"
    );
    assert!(
        largest <= tolerance,
        "the first frame computed after the estimator changed differs from the single-frame AO by {largest}: skipped frames entered the history"
    );
    let resumed = largest_difference(&frames[first + 1][0], &frames[first + 1][1]);
    assert!(
        resumed > 1e-3,
        "the frame after equals the single-frame AO (largest difference {resumed}): nothing was accumulated"
    );
    h.assert_no_render_errors("estimator changed under accumulation");
}

/// Moves the mesh standing at `at` by `by`.
fn move_mesh(h: &mut Harness, at: Vec3, by: Vec3) {
    let world = h.world_mut();
    let mut meshes = world.query::<(Entity, &Transform, &Mesh3d)>();
    let mesh = meshes
        .iter(world)
        .find(|(_, transform, _)| transform.translation == at)
        .map(|(entity, ..)| entity)
        .unwrap_or_else(|| panic!("no mesh at {at}"));
    world.get_mut::<Transform>(mesh).unwrap().translation += by;
}

/// Largest |a − b| over pixels where both are finite numbers.
fn largest_difference(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// A moving object leaves no trail: the pole of `pole` moves 2 units aside, and two frames
/// later the AO where it stood (the floor within its radius plus the AO radius of its
/// axis, whose AO it darkened) is within a quarter of the pole's darkening of the
/// single-frame AO there, as a mean over those pixels. The floor there keeps its depth and
/// normal, so only the neighbourhood test can drop its history; a history that stayed
/// would keep the pole's darkening, weighted by the frames it holds against one new frame
/// (15 to 1 at 16 frames, 0.94 of it); a quarter is far below that and above what the
/// blur can carry in from the pole's new place. The darkening must be measurable: above
/// 0.05.
pub fn moving_object_leaves_no_trail(h: &mut Harness) {
    check_no_trail(h, false);
}

/// [`moving_object_leaves_no_trail`] with Bevy's TAA on the accumulating camera: its
/// jitter moves the depth under the history every frame, and the history must still be
/// dropped where the pole stood, so that TAA, which accumulates the lit image after it,
/// is not handed a trail to accumulate a second time.
pub fn moving_object_leaves_no_trail_under_taa(h: &mut Harness) {
    check_no_trail(h, true);
}

fn check_no_trail(h: &mut Harness, taa: bool) {
    let settings = MultiLayerSsao {
        temporal_frames: 16,
        ..MultiLayerSsao::default()
    };
    let (accumulating, single) =
        with_single_frame_twin(h, Shot::new(scenes::pole()).ssao(Some(settings.clone())));
    if taa {
        h.world_mut()
            .entity_mut(accumulating)
            .insert(bevy::anti_alias::taa::TemporalAntiAliasing::default());
    }
    h.step(20);
    let frame = h.read_back(accumulating);
    let reach = settings.radius + 0.1;
    let region: Vec<usize> = (0..frame.ao_size.y)
        .flat_map(|y| (0..frame.ao_size.x).map(move |x| UVec2::new(x, y)))
        .filter_map(|pixel| {
            let ray = frame.viewport_ray(pixel.as_vec2() + 0.5);
            let t = ray.intersect_plane(Vec3::ZERO, InfinitePlane3d::new(Vec3::Y))?;
            let floor = ray.get_point(t);
            (Vec2::new(floor.x, floor.z).length() <= reach)
                .then_some((pixel.y * frame.ao_size.x + pixel.x) as usize)
        })
        .collect();
    assert!(!region.is_empty(), "the pole's base is off screen");
    let mean = |ao: &[f32]| region.iter().map(|&i| ao[i]).sum::<f32>() / region.len() as f32;
    let before = h.read_aos(&[single]).remove(0);
    move_mesh(h, Vec3::new(0.0, 1.0, 0.0), Vec3::X * 2.0);
    // The move's first frame, then the second, which is read.
    h.step(1);
    let after = h.read_aos(&[single, accumulating]);
    let (darkening, trail) = (
        mean(&after[0]) - mean(&before),
        (mean(&after[1]) - mean(&after[0])).abs(),
    );
    println!(
        "    where the pole stood: it darkened the AO by {darkening:.3}; two frames after it moved, accumulated minus single-frame {trail:.4}"
    );
    assert!(
        darkening > 0.05,
        "the pole darkened the floor where it stood by only {darkening}: no trail could show"
    );
    assert!(
        trail <= 0.25 * darkening,
        "two frames after the pole moved, the AO where it stood is {trail} from the single-frame AO, more than a quarter of the pole's darkening {darkening}"
    );
    h.assert_no_render_errors("moving object");
}

/// Resizing the target and switching accumulation on and off every few frames, for 100
/// frames, across the resolutions and with layers and a border, raises no wgpu error and
/// keeps the AO finite in [0, 1]; while accumulation is on the camera has its two history
/// textures and no more, and when it is switched off they go.
pub fn accumulation_toggled_and_resized_for_a_hundred_frames(h: &mut Harness) {
    let camera = h.spawn(
        Shot::new(scenes::showcase())
            .size(64, 36)
            .ssao(Some(MultiLayerSsao::default())),
    );
    h.step(3);
    let mut most = 0;
    for frame in 0..100u32 {
        if frame % 3 == 0 {
            let step = frame / 3;
            let mut entity = h.world_mut().entity_mut(camera);
            let mut settings = entity.get_mut::<MultiLayerSsao>().unwrap();
            settings.temporal_frames = if step % 2 == 0 { 16 } else { 0 };
            settings.resolution = [AoResolution::Full, AoResolution::Half, AoResolution::DUAL]
                [(step / 2 % 3) as usize];
            settings.layers.count = if step / 3 % 2 == 0 { 1 } else { 3 };
            settings.layers.border = if step / 4 % 2 == 0 {
                LayerBorder::NONE
            } else {
                LayerBorder::Auto
            };
        }
        if frame % 5 == 0 {
            h.resize_target(camera, crate::stress::churn_size(frame));
        }
        h.step(1);
        most = most.max(h.allocated(&[HISTORY_LABEL]).1);
    }
    h.assert_no_render_errors("accumulation toggled and resized");
    // A resize replaces both textures; the old ones may still be alive for the frame whose
    // commands use them.
    assert!(
        (2..=4).contains(&most),
        "{most} history textures lived at once for one camera"
    );
    crate::ao::assert_finite_unit(&h.read_back(camera), "after toggling accumulation");
    h.world_mut()
        .get_mut::<MultiLayerSsao>(camera)
        .unwrap()
        .temporal_frames = 0;
    h.step(CACHE_FRAMES);
    let (bytes, count) = h.allocated(&[HISTORY_LABEL]);
    assert_eq!(
        count, 0,
        "{count} history textures ({bytes} bytes) left after switching accumulation off"
    );
    h.assert_no_render_errors("accumulation switched off");
}

/// With the sample set spread over frames ([`SampleSpread::Auto`], the default: the
/// default's 4 directions are 2 slices, one a frame), one cycle integrates exactly one
/// frame of the whole set: each frame's AO is 1 − 2 · its slice's occlusion share
/// (`visibility_of` in `slices.wgsl`), so the two frames' mean is the whole set's
/// visible-to-hemisphere ratio, for every pixel whose frames were not clipped at 0.
///
/// Three cameras of one pose, blur off, at full resolution: one without accumulation with
/// `TemporalJitter` (the whole set, with the noise pattern of the cycle),
/// one accumulating, and one accumulating whose history is dropped every frame (each
/// frame's own part). The cycle starts at a frame whose count is a multiple of 2. The
/// tolerance is rounding only: each part went through the unorm16 history and an
/// `R16Float` write ([`accumulation_rounding`] of one frame), and the whole set through
/// one `R16Float` write (one step, 2⁻¹¹), halved and summed for the mean:
/// `accumulation_rounding(1) + 2⁻¹¹`. Not vacuous: a part differs from the whole by ten
/// times that somewhere. The accumulating camera's second frame is the parts' mean
/// wherever the neighbourhood clamp left the first part alone (it lies in the second
/// part's 3 × 3 range), within [`accumulation_rounding`] of two frames.
pub fn spread_cycle_equals_one_frame_of_the_whole_set(h: &mut Harness) {
    use bevy::diagnostic::FrameCount;
    const CYCLE: u32 = 2;
    let settings = MultiLayerSsao {
        blur: AoBlur::OFF,
        resolution: AoResolution::Full,
        temporal_frames: 16,
        ..MultiLayerSsao::default()
    };
    assert_eq!(settings.sample_spread, SampleSpread::Auto);
    let shot = Shot::new(scenes::corner()).ssao(Some(settings));
    let size = shot.size;
    let parts_shot = Shot {
        ssao: shot.ssao.clone(),
        ..Shot::new(shot.scene.clone()).size(size.x, size.y)
    };
    let (accumulating, whole) = with_single_frame_twin(h, shot);
    let target = h.new_target(size);
    let parts = h.spawn_camera(&parts_shot, target);
    h.step(3);
    h.settle();
    // The frame the next update renders has the count that update's `Last` sets: one more.
    // The cycles take consecutive points of the noise sequence (frame / CYCLE), the twin
    // the frame's own point (frame mod 1024): both take the first at a multiple of
    // 1024 · CYCLE, which the count is set to reach at the cycle's first frame.
    h.world_mut().resource_mut::<FrameCount>().0 = 2 * 1024 * CYCLE - 2;
    h.step(1);
    h.world_mut()
        .entity_mut(accumulating)
        .insert(ResetAoHistory);
    h.world_mut().entity_mut(parts).insert(ResetAoHistory);
    let frames = h.read_ao_frames_watching(&[whole, parts, accumulating], 2, |h| {
        h.world_mut().entity_mut(parts).insert(ResetAoHistory);
    });
    let (whole, first, second, accumulated) =
        (&frames[0][0], &frames[0][1], &frames[1][1], &frames[1][2]);
    let tolerance = accumulation_rounding(1) + 2f32.powi(-11);
    let (mut compared, mut clipped, mut worst, mut part_change) = (0, 0, 0.0f32, 0.0f32);
    let (mut unclamped, mut worst_accumulated) = (0, 0.0f32);
    let width = size.x as usize;
    for i in 0..whole.len() {
        part_change = part_change.max((first[i] - whole[i]).abs());
        if first[i] <= 0.0 || second[i] <= 0.0 {
            clipped += 1;
            continue;
        }
        compared += 1;
        let mean = 0.5 * (first[i] + second[i]);
        worst = worst.max((mean - whole[i]).abs());
        let (low, high) = range_3x3(second, size, (i % width) as i32, (i / width) as i32);
        if (low..=high).contains(&first[i]) {
            unclamped += 1;
            worst_accumulated = worst_accumulated.max((accumulated[i] - mean).abs());
        }
    }
    println!(
        "    one cycle against the whole set: largest difference {worst:.2e} over {compared} pixels ({clipped} clipped at 0), bound {tolerance:.2e}; a part differs by up to {part_change:.3}; accumulated against the parts' mean {worst_accumulated:.2e} over {unclamped} unclamped pixels"
    );
    assert!(
        worst <= tolerance,
        "one spread cycle differs from one frame of the whole set by {worst} (bound {tolerance})"
    );
    assert!(
        part_change > 10.0 * tolerance,
        "each frame evaluated the whole set (a part differs from it by only {part_change})"
    );
    assert!(
        worst_accumulated <= accumulation_rounding(2),
        "the accumulated AO differs from the parts' mean by {worst_accumulated} where the clamp was inactive"
    );
    // Each part alone is unbiased over the image: which unit a pixel evaluates is white
    // noise independent of its directions, so a part's mean differs from the whole set's
    // by noise alone, within four standard errors of the per-pixel differences (the
    // pixels' choices are independent). A choice that followed the rotation would favour
    // some directions in each part, darkening the crease in one and lightening it in the
    // other.
    for (name, part) in [("first", first), ("second", second)] {
        let differences: Vec<f64> = part
            .iter()
            .zip(whole.iter())
            .map(|(p, w)| f64::from(p - w))
            .collect();
        let n = differences.len() as f64;
        let mean = differences.iter().sum::<f64>() / n;
        let deviation =
            (differences.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let bound = 4.0 * deviation / n.sqrt();
        println!(
            "    the {name} part's mean minus the whole set's: {mean:+.5} (bound ±{bound:.5})"
        );
        assert!(
            mean.abs() <= bound,
            "the {name} part's mean AO differs from the whole set's by {mean}, more than four standard errors ({bound}): the part favours some directions"
        );
    }
    h.assert_no_render_errors("spread cycle");
}

/// Whether `ray` meets the side of `pole_before_crease`'s pole (radius 0.15, 4 long,
/// along the x axis) with its axis `height` above the floor, 1 in front of the wall.
fn hits_pole(ray: Ray3d, height: f32) -> bool {
    const RADIUS: f32 = 0.15;
    let (o, d) = (ray.origin - Vec3::new(0.0, height, 1.0), *ray.direction);
    let (a, b, c) = (
        d.y * d.y + d.z * d.z,
        o.y * d.y + o.z * d.z,
        o.y * o.y + o.z * o.z - RADIUS * RADIUS,
    );
    let discriminant = b * b - a * c;
    if a == 0.0 || discriminant < 0.0 {
        return false;
    }
    let t = (-b - discriminant.sqrt()) / a;
    t > 0.0 && (-2.0..=2.0).contains(&(o.x + t * d.x))
}

/// A disoccluded pixel's first frame is filtered. The pole of `pole_before_crease` rises
/// by 1 after 20 still frames; on the move's first frame, the wall above the crease that
/// it uncovered (pixels whose ray met the pole and does not meet it now), whose AO varies
/// with the height, has no history, and its accumulated AO is compared with the
/// ray-traced reference (128 rays a pixel) against the single-frame blurred AO of the twin
/// camera ([`with_single_frame_twin`]) in the same frame, whose noise pattern it shares.
///
/// The sample set is evaluated whole every frame ([`SampleSpread::Off`]): a spread
/// frame evaluates a part of it, whose error the trade-off report's camera paths measure
/// in the disoccluded pixels. The bound is the twin's MSE there plus four standard errors
/// of the per-pixel MSE difference: its standard deviation over √(N / 4πσ²), since the
/// blur (σ = 2.5 px) correlates pixels over about 4πσ². It can fail: the unfiltered frame
/// (a third camera, with the blur off) must exceed the bound.
pub fn disoccluded_pixels_are_filtered_on_their_first_frame(h: &mut Harness) {
    let settings = MultiLayerSsao {
        temporal_frames: 16,
        sample_spread: SampleSpread::Off,
        ..MultiLayerSsao::default()
    };
    let shot = Shot::new(scenes::pole_before_crease()).ssao(Some(settings.clone()));
    let size = shot.size;
    let (accumulating, single) = with_single_frame_twin(h, shot);
    let raw_shot = Shot::new(scenes::pole_before_crease())
        .size(size.x, size.y)
        .ssao(Some(MultiLayerSsao {
            blur: AoBlur::OFF,
            temporal_frames: 0,
            ..settings.clone()
        }));
    let target = h.new_target(size);
    let raw = h.spawn_camera(&raw_shot, target);
    h.world_mut()
        .entity_mut(raw)
        .insert(TemporalJitter::default());
    h.step(20);
    let still = h.read_back(accumulating);
    move_mesh(h, Vec3::new(0.0, 0.67, 1.0), Vec3::Y);
    let frame = h.read_aos(&[single, accumulating, raw]);
    let reference = cosine_reference(h, accumulating, settings.radius);
    let uncovered: Vec<usize> = (0..size.y)
        .flat_map(|y| (0..size.x).map(move |x| UVec2::new(x, y)))
        .filter(|&pixel| {
            let ray = still.viewport_ray(pixel.as_vec2() + 0.5);
            hits_pole(ray, 0.67) && !hits_pole(ray, 1.67)
        })
        .map(|pixel| (pixel.y * size.x + pixel.x) as usize)
        .collect();
    let n = uncovered.len() as f32;
    assert!(n >= 100.0, "the pole uncovered only {n} pixels");
    let squared_error = |ao: &[f32], i: usize| (ao[i] - reference.ao[i]).powi(2);
    let mse = |ao: &[f32]| uncovered.iter().map(|&i| squared_error(ao, i)).sum::<f32>() / n;
    let (twin, first, unfiltered) = (&frame[0], &frame[1], &frame[2]);
    let differences: Vec<f32> = uncovered
        .iter()
        .map(|&i| squared_error(first, i) - squared_error(twin, i))
        .collect();
    let mean_difference = differences.iter().sum::<f32>() / n;
    let deviation = (differences
        .iter()
        .map(|d| (d - mean_difference).powi(2))
        .sum::<f32>()
        / (n - 1.0))
        .sqrt();
    let sigma = (AoBlur::DEFAULT.radius as f32 + 1.0) / 2.0;
    let independent = n / (4.0 * core::f32::consts::PI * sigma * sigma);
    let standard_error = deviation / independent.max(1.0).sqrt();
    let bound = mse(twin) + 4.0 * standard_error;
    println!(
        "    {n} uncovered pixels: first frame's MSE {:.5}, single-frame blurred {:.5}, bound {bound:.5} (standard error {standard_error:.5}); unfiltered {:.5}",
        mse(first),
        mse(twin),
        mse(unfiltered),
    );
    assert!(
        mse(first) <= bound,
        "the uncovered pixels' first frame has MSE {} against the reference, above the single-frame blurred AO's {} plus four standard errors (bound {bound})",
        mse(first),
        mse(twin)
    );
    assert!(
        mse(unfiltered) > bound,
        "an unfiltered frame's MSE {} is within the bound {bound}: the test could not tell",
        mse(unfiltered)
    );
    h.assert_no_render_errors("disocclusion");
}
