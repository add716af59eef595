//! AO over time: the noise pattern with temporal jitter, and temporal accumulation.

use bevy::{prelude::*, render::camera::TemporalJitter};
use bevy_multilayer_ssao::{
    MultiLayerSsao, ResetSsaoHistory, SsaoBorder, SsaoResolution,
    reference::{Estimator, ReferenceSettings},
};

use crate::{
    harness::{Harness, Shot},
    reference::trace_camera,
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
    let settings = MultiLayerSsao {
        directions: 2,
        steps: 4,
        blur_radius: 0,
        resolution: SsaoResolution::Full,
        temporal_frames: 16,
        ..MultiLayerSsao::default()
    };
    let (accumulating, single) =
        with_single_frame_twin(h, Shot::new(scenes::corner()).ssao(Some(settings.clone())));
    // The history starts with the frame after the reset, so the frame read is its 16th.
    h.world_mut()
        .entity_mut(accumulating)
        .insert(ResetSsaoHistory);
    h.step(15);
    let frames = h.read_aos(&[single, accumulating]);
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

/// After a camera cut ([`ResetSsaoHistory`]) the first frame is the single-frame AO: the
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
    camera.insert(ResetSsaoHistory);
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

/// Largest |a − b| over pixels where both are finite numbers.
fn largest_difference(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// A moving object leaves no trail: the pole of `pole` moves 2 units aside, and two frames
/// later the AO where it stood (the floor within its radius plus the AO radius of its
/// axis, whose AO it darkened) is within 0.05 of the single-frame AO there, as a mean over
/// those pixels (the bound). The floor there keeps its depth and normal, so only
/// the neighbourhood test can drop its history; a history that stayed would keep the
/// pole's darkening, which the test first checks is larger than 0.05 there.
pub fn moving_object_leaves_no_trail(h: &mut Harness) {
    let settings = MultiLayerSsao {
        temporal_frames: 16,
        ..MultiLayerSsao::default()
    };
    let (accumulating, single) =
        with_single_frame_twin(h, Shot::new(scenes::pole()).ssao(Some(settings.clone())));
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
    let pole = {
        let world = h.world_mut();
        let mut meshes = world.query::<(Entity, &Transform, &Mesh3d)>();
        meshes
            .iter(world)
            .find(|(_, transform, _)| transform.translation == Vec3::new(0.0, 1.0, 0.0))
            .map(|(entity, ..)| entity)
            .expect("the pole")
    };
    h.world_mut()
        .get_mut::<Transform>(pole)
        .unwrap()
        .translation
        .x += 2.0;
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
        trail <= 0.05,
        "two frames after the pole moved, the AO where it stood is {trail} from the single-frame AO"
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
            settings.resolution = [
                SsaoResolution::Full,
                SsaoResolution::Half,
                SsaoResolution::DUAL,
            ][(step / 2 % 3) as usize];
            settings.layers = if step / 3 % 2 == 0 { 1 } else { 3 };
            settings.border = if step / 4 % 2 == 0 {
                SsaoBorder::NONE
            } else {
                SsaoBorder::Auto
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
