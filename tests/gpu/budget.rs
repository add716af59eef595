//! `SsaoBudget`: the rung it settles on against the rungs' times measured here, one rung
//! at a time, by the budget's own timestamps (on lavapipe Bevy's diagnostics spans read
//! the layered rungs up to 1.5× apart from them, so they cannot say which rung a budget
//! between two rungs must choose), how it follows the load, two cameras with two budgets,
//! and a device without timestamps.

use bevy::{prelude::*, render::render_resource::WgpuFeatures};
use bevy_multilayer_ssao::{
    AoResolution, BudgetPhase, BudgetRung, MultiLayerSsao, SsaoBudget, SsaoBudgetStatus,
};

use crate::{
    harness::{Harness, Shot},
    layers::in_child,
    scenes,
};

/// Set in the child process of [`without_timestamps_one_warning_and_the_settings_stay`].
const NO_TIMESTAMPS_ENV: &str = "MLSSAO_TEST_NO_TIMESTAMPS";

/// The features the harness disables on the device: the timestamp queries, in the child
/// process of the case without them.
pub fn disabled_features() -> Option<WgpuFeatures> {
    std::env::var_os(NO_TIMESTAMPS_ENV).map(|_| {
        WgpuFeatures::TIMESTAMP_QUERY
            | WgpuFeatures::TIMESTAMP_QUERY_INSIDE_ENCODERS
            | WgpuFeatures::TIMESTAMP_QUERY_INSIDE_PASSES
    })
}

/// The viewport the rungs are timed at: small, as lavapipe is slow, but large enough that
/// each rung's per-pixel work, not fixed costs, sets its time.
const SIZE: UVec2 = UVec2::new(160, 90);
/// Frames each rung is timed over: 57 runs of CALIBRATION_FRAMES consecutive frames.
const TIMED_FRAMES: usize = 64;

/// A rung's time, measured by the budget's own timer (what the controller compares with
/// the budget): the median over frames of the AO stages' time, and the lowest and highest
/// median of any CALIBRATION_FRAMES consecutive frames.
#[derive(Clone, Copy, Debug)]
struct RungTime {
    median: f64,
    low: f64,
    high: f64,
}

/// The scene: the still life (objects before objects, so the layers and the border do
/// work) with the default radius.
fn spawn_scene(h: &mut Harness, size: UVec2) -> Entity {
    h.spawn(
        Shot::new(scenes::still_life())
            .size(size.x, size.y)
            .ssao(Some(MultiLayerSsao::default())),
    )
}

/// Per-frame AO time of `camera` on each rung of `ladder`, each under a budget of that rung
/// alone and larger than any time, so that the budget keeps the rung and times it with its
/// own timestamps. (Bevy's diagnostics spans read the same stages differently on lavapipe,
/// where the budget's extra timestamps change where queued work finishes: up to 1.5× apart
/// for the layered rungs, BENCHMARKS.md, "GPU-time budget".)
fn time_rungs(h: &mut Harness, camera: Entity, ladder: &[BudgetRung]) -> Vec<RungTime> {
    ladder
        .iter()
        .map(|rung| {
            h.world_mut()
                .entity_mut(camera)
                .insert(SsaoBudget::with_ladder(
                    *SsaoBudget::GPU_MS_RANGE.end(),
                    vec![rung.clone()],
                ));
            h.step(1);
            let frames_measured = |h: &mut Harness| {
                h.world_mut()
                    .get::<SsaoBudgetStatus>(camera)
                    .unwrap()
                    .frames_measured()
            };
            let mut seen = frames_measured(h);
            let mut totals = Vec::new();
            // A frame's time arrives a frame or two late; a few frames bring none.
            for _ in 0..3 * TIMED_FRAMES {
                h.step(1);
                let status = h.world_mut().get::<SsaoBudgetStatus>(camera).unwrap();
                if status.frames_measured() != seen {
                    seen = status.frames_measured();
                    totals.push(f64::from(status.last_frame_ms().unwrap()));
                }
                if totals.len() == TIMED_FRAMES {
                    break;
                }
            }
            h.world_mut().entity_mut(camera).remove::<SsaoBudget>();
            assert!(
                totals.len() >= TIMED_FRAMES / 2,
                "{} frames timed of {TIMED_FRAMES} on {}",
                totals.len(),
                rung.name
            );
            range_of_medians(totals)
        })
        .collect()
}

/// The median of `totals` (per-frame times) and the range of its medians of
/// CALIBRATION_FRAMES consecutive frames.
fn range_of_medians(totals: Vec<f64>) -> RungTime {
    // The calibration compares medians of CALIBRATION_FRAMES frames with the budget, and
    // its choice stands: a rung it read over the budget is not stepped up to while its
    // prediction is over the step-up margin. The range of every such median of
    // consecutive frames is the noise a budget must stay clear of. (The windows after it
    // compare longer medians, which stray less.)
    let medians: Vec<f64> = totals
        .windows(SsaoBudget::CALIBRATION_FRAMES)
        .map(|window| median(window.to_vec()))
        .collect();
    RungTime {
        median: median(totals),
        low: medians.iter().copied().fold(f64::INFINITY, f64::min),
        high: medians.iter().copied().fold(0.0, f64::max),
    }
}

/// The median of `values` (not empty).
fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// A budget between two rungs' times that every rung's medians stay clear of (each rung's
/// range of medians lies wholly below or wholly above it), and the rung it must choose: the
/// most accurate whose median fits. For each gap between adjacent measured times, the
/// rungs below it and above it split; where the highest median below lies under the
/// lowest median above, the budget is their geometric mean. Of those, the one whose
/// choice is the most accurate below the top rung (the top rung is the choice of any large
/// budget, which tells nothing).
fn clear_budget(times: &[RungTime]) -> Option<(f32, usize)> {
    let mut medians: Vec<f64> = times.iter().map(|t| t.median).collect();
    medians.sort_by(f64::total_cmp);
    medians
        .windows(2)
        .filter_map(|pair| {
            let below = times.iter().filter(|t| t.median <= pair[0]);
            let above = times.iter().filter(|t| t.median >= pair[1]);
            let highest_below = below.map(|t| t.high).fold(0.0, f64::max);
            let lowest_above = above.map(|t| t.low).fold(f64::INFINITY, f64::min);
            (highest_below < lowest_above).then(|| (highest_below * lowest_above).sqrt())
        })
        .filter_map(|budget| {
            let choice = (0..times.len())
                .rev()
                .find(|&k| times[k].median <= budget)?;
            (choice + 1 < times.len()).then_some((budget as f32, choice))
        })
        .max_by_key(|&(_, choice)| choice)
}

/// The rung `camera`'s budget is on.
fn rung(h: &mut Harness, camera: Entity) -> Option<usize> {
    h.world_mut().get::<SsaoBudgetStatus>(camera)?.rung()
}

/// Steps until `camera`'s budget has calibrated (at most `max_frames`), then through two
/// windows, in which the controller corrects a calibration that a few slow frames misled
/// (it measured medians of CALIBRATION_FRAMES frames); returns the frames.
fn settle_budget(h: &mut Harness, camera: Entity, max_frames: u32) -> u32 {
    let corrections = 2 * (SsaoBudget::WINDOW_FRAMES + SsaoBudget::SETTLE_FRAMES + 4) as u32;
    for frame in 0..max_frames {
        h.step(1);
        let status = h.world_mut().get::<SsaoBudgetStatus>(camera).unwrap();
        if status.phase() == BudgetPhase::Settled {
            h.step(corrections);
            return frame + 1 + corrections;
        }
    }
    panic!("the budget had not calibrated after {max_frames} frames");
}

/// Frames a calibration of the default ladder may take: each rung's settle and calibration
/// frames, two frames of readback latency, and a frame or two that render nothing new
/// while a rung's pipelines compile (synchronously in these tests), doubled for frames
/// whose readback was still mapped.
fn calibration_bound() -> u32 {
    let per_rung = SsaoBudget::SETTLE_FRAMES + SsaoBudget::CALIBRATION_FRAMES + 4;
    2 * (SsaoBudget::LADDER.len() * per_rung) as u32
}

/// After the calibration and the windows that follow it, the budget's rung is the most
/// accurate one whose time (measured here by Bevy's diagnostics) fits, and over the next
/// 100 frames it changes at most once.
pub fn settles_on_the_most_accurate_rung_that_fits(h: &mut Harness) {
    let camera = spawn_scene(h, SIZE);
    let times = time_rungs(h, camera, &SsaoBudget::LADDER);
    let (budget, expected) = clear_budget(&times)
        .unwrap_or_else(|| panic!("no budget lies clear of every rung's frame times, {times:#?}"));
    h.world_mut()
        .entity_mut(camera)
        .insert(SsaoBudget::new(budget));
    let frames = settle_budget(h, camera, calibration_bound());
    let chosen = rung(h, camera);
    for (rung, time) in SsaoBudget::LADDER.iter().zip(&times) {
        println!(
            "    {:<16} median {:.3} ms (medians of {} frames: {:.3}–{:.3})",
            rung.name,
            time.median,
            SsaoBudget::CALIBRATION_FRAMES,
            time.low,
            time.high
        );
    }
    println!(
        "    budget {budget:.3} ms: settled on {chosen:?} after {frames} frames (expected {expected})"
    );
    assert_eq!(
        chosen,
        Some(expected),
        "budget {budget:.3} ms, rung times {times:#?}, settled after {frames} frames"
    );
    let before = h
        .world_mut()
        .get::<SsaoBudgetStatus>(camera)
        .unwrap()
        .rung_changes();
    h.step(100);
    let after = h
        .world_mut()
        .get::<SsaoBudgetStatus>(camera)
        .unwrap()
        .rung_changes();
    assert!(
        after - before <= 1,
        "the rung changed {} times in 100 frames (budget {budget:.3} ms, rung times {times:#?})",
        after - before
    );
    h.assert_no_render_errors("budget");
}

/// A ladder of the user's own whose rungs' work per pixel grows about fourfold each:
/// 4 × 8 samples on a quarter of the pixels, on every pixel, then 16 × 8 on every pixel.
/// Quadrupling the pixels then takes a rung's time past the budget between it and the next.
fn fourfold_ladder() -> Vec<BudgetRung> {
    let full = |directions| MultiLayerSsao {
        directions,
        resolution: AoResolution::Full,
        ..MultiLayerSsao::BALANCED
    };
    vec![
        BudgetRung::new("half_4x8", MultiLayerSsao::FAST),
        BudgetRung::new("full_4x8", full(4)),
        BudgetRung::new("full_16x8", full(16)),
    ]
}

/// Quadrupling the viewport's pixels moves the camera down the ladder within a bound of
/// frames, and going back moves it back up to where it was. On a ladder of the user's own
/// ([`fourfold_ladder`]).
pub fn follows_the_load_down_and_back_up(h: &mut Harness) {
    let camera = spawn_scene(h, SIZE);
    let ladder = fourfold_ladder();
    let times = time_rungs(h, camera, &ladder);
    let (budget, expected) = clear_budget(&times)
        .unwrap_or_else(|| panic!("no budget lies clear of every rung's frame times, {times:#?}"));
    // The chosen rung's time at 4× the pixels, to know the heavier load exceeds the
    // budget there.
    h.resize_target(camera, SIZE * 2);
    let heavy = time_rungs(h, camera, std::slice::from_ref(&ladder[expected]))[0];
    h.resize_target(camera, SIZE);
    assert!(
        expected >= 1,
        "the clear budget {budget:.3} ms is under rung 1's time, so no load can move the camera down: {times:#?}"
    );
    assert!(
        heavy.low > budget as f64,
        "at 4× the pixels rung {expected} takes {heavy:?}, not over the budget {budget:.3} ms"
    );
    h.world_mut()
        .entity_mut(camera)
        .insert(SsaoBudget::with_ladder(budget, ladder));
    settle_budget(h, camera, calibration_bound());
    h.step(SsaoBudget::WINDOW_FRAMES as u32);
    let status = h.world_mut().get::<SsaoBudgetStatus>(camera).unwrap();
    let measured: Vec<_> = (0..3).map(|k| status.rung_gpu_ms(k)).collect();
    assert_eq!(
        status.rung(),
        Some(expected),
        "before the load changed: budget {budget:.3} ms, the budget measured {measured:?}, the diagnostics {times:#?}"
    );

    h.resize_target(camera, SIZE * 2);
    // A window is over budget once more than half its frames are: at most a window and a
    // half after the resize, plus the readback's latency and the settle frames of the
    // resize's new textures.
    let down_bound = 2 * SsaoBudget::WINDOW_FRAMES as u32 + 8;
    let down = (1..=down_bound).find(|_| {
        h.step(1);
        rung(h, camera).is_some_and(|r| r < expected)
    });
    assert!(
        down.is_some(),
        "still on rung {expected} {down_bound} frames after the load quadrupled (budget {budget:.3} ms)"
    );

    h.resize_target(camera, SIZE);
    // One rung up per window, each after its settle frames and latency; a ratio measured
    // under the heavy load may keep the controller from stepping up until the rung above
    // is tried, PROBE_WINDOWS windows after the last change.
    let per_step = (SsaoBudget::WINDOW_FRAMES + SsaoBudget::SETTLE_FRAMES + 4) as u32;
    let up_bound = per_step * (SsaoBudget::PROBE_WINDOWS + expected as u32 + 2);
    let up = (1..=up_bound).find(|_| {
        h.step(1);
        rung(h, camera) == Some(expected)
    });
    assert!(
        up.is_some(),
        "not back on rung {expected} {up_bound} frames after the load went back (now on {:?}, budget {budget:.3} ms)",
        rung(h, camera)
    );
    h.assert_no_render_errors("budget under a changing load");
}

/// Two cameras, one with a budget over every rung's time and one with the clear budget of
/// [`settles_on_the_most_accurate_rung_that_fits`], settle on their own rungs: the top
/// one, and the one the second budget picks when its camera renders alone. Were the
/// cameras' times summed, the second would see the top rung's time on top of its own,
/// over its budget.
pub fn two_cameras_keep_their_own_budgets(h: &mut Harness) {
    let first = spawn_scene(h, SIZE);
    let times = time_rungs(h, first, &SsaoBudget::LADDER);
    let (budget, expected) = clear_budget(&times)
        .unwrap_or_else(|| panic!("no budget lies clear of every rung's frame times, {times:#?}"));
    let over_all = 2.0 * times.iter().map(|t| t.high).fold(0.0, f64::max) as f32;
    let shot = Shot::new(scenes::still_life())
        .size(SIZE.x, SIZE.y)
        .ssao(Some(MultiLayerSsao::default()));
    let target = h.new_target(SIZE);
    let second = h.spawn_camera(&shot, target);
    h.world_mut()
        .entity_mut(first)
        .insert(SsaoBudget::new(over_all));
    h.world_mut()
        .entity_mut(second)
        .insert(SsaoBudget::new(budget));
    settle_budget(h, first, calibration_bound());
    settle_budget(h, second, calibration_bound());
    h.step(SsaoBudget::WINDOW_FRAMES as u32);
    let top = SsaoBudget::LADDER.len() - 1;
    assert_eq!(
        (rung(h, first), rung(h, second)),
        (Some(top), Some(expected)),
        "budgets {over_all:.3} and {budget:.3} ms, rung times {times:#?}"
    );
    h.assert_no_render_errors("two budgets");
}

/// On a device without timestamp queries the budget logs one warning, leaves the camera's
/// settings as they were, and the camera renders its AO.
pub fn without_timestamps_one_warning_and_the_settings_stay(h: &mut Harness) {
    if !in_child(
        NO_TIMESTAMPS_ENV,
        "no timestamp queries",
        "budget::without_timestamps_one_warning_and_the_settings_stay",
    ) {
        return;
    }
    let logged = h.logged().len();
    let settings = MultiLayerSsao::QUALITY;
    let camera = h.spawn(
        Shot::new(scenes::corner())
            .size(SIZE.x, SIZE.y)
            .ssao(Some(settings.clone())),
    );
    h.world_mut()
        .entity_mut(camera)
        .insert(SsaoBudget::new(1.0));
    h.step(30);
    let frame = h.read_back(camera);
    h.assert_no_render_errors("budget without timestamps");
    let warnings = h.logged()[logged..]
        .iter()
        .filter(|(_, message)| message.contains("TIMESTAMP_QUERY"))
        .count();
    assert_eq!(warnings, 1, "{:#?}", &h.logged()[logged..]);
    assert_eq!(h.world_mut().get::<MultiLayerSsao>(camera), Some(&settings));
    let status = h.world_mut().get::<SsaoBudgetStatus>(camera).unwrap();
    assert_eq!(status.phase(), BudgetPhase::Unmeasured);
    assert_eq!(status.rung(), None);
    assert!(
        frame.min_ao() < 0.9 && frame.ao().iter().all(|ao| ao.is_finite()),
        "the camera rendered no AO without timestamps"
    );
}
