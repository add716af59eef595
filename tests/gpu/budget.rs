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

/// The viewport of the ladders whose rungs lie far apart (and of the case without
/// timestamps): small, as lavapipe is slow, but large enough that each rung's per-pixel
/// work, not fixed costs, sets its time.
const SIZE: UVec2 = UVec2::new(160, 90);
/// The viewport the default ladder's rungs are timed at: four times SIZE's pixels, for on
/// lavapipe a frame's time spreads less the more work it holds (at 160×90 `fast`'s 90th
/// percentile read up to 2.8× its median, closing the gap to `balanced`; at 480×270 a
/// rung's 10th and 90th percentiles lay within −20 % and +30 % of its median).
const LADDER_SIZE: UVec2 = UVec2::new(320, 180);
/// Frames each rung is timed over: enough that the quantiles of [`RungTime`] (the 10th
/// and 90th percentiles for the default calibration) are each the 7th frame from an end.
const TIMED_FRAMES: usize = 64;

/// A rung's time, measured by the budget's own timer (what the controller compares with
/// the budget): the median of its per-frame times, and the quantiles of them that a median
/// of CALIBRATION_FRAMES frames stays within but for a chance of [`STRAY`] each side
/// ([`stray_quantile`]).
#[derive(Clone, Copy, Debug)]
struct RungTime {
    median: f64,
    low: f64,
    high: f64,
}

/// The chance, on each side, that the calibration's median of a rung lies beyond the
/// rung's [`RungTime`] range: small, for a budget placed clear of the ranges then decides
/// the rung the calibration must choose.
const STRAY: f64 = 0.005;

/// The quantile `f` of per-frame times that a median of `n` frames drawn independently
/// exceeds with a chance of at most [`STRAY`] (and, by symmetry, the quantile `1 − f`
/// it falls under with the same chance).
///
/// A median of `n` frames over `x` needs its upper middle value, the `(n/2 + 1)`-th
/// smallest, over `x`: at most `n/2` of the `n` frames at or under `x`, whose chance is
/// the binomial sum `Σ_{i ≤ n/2} C(n, i) f^i (1 − f)^(n − i)` for `f` the share of frames
/// at or under `x`. For n = 8 that is 0.005 at f = 0.90. Frames that are not independent
/// (the machine has slower and faster stretches) stray further: [`clear_budgets`] leaves
/// them room, and [`rungs_that_may_be_chosen`] takes the rungs' times again afterwards.
fn stray_quantile(n: usize) -> f64 {
    let tail = |f: f64| -> f64 {
        (0..=n / 2)
            .map(|i| {
                let choose: f64 = (0..i).map(|j| (n - j) as f64 / (j + 1) as f64).product();
                choose * f.powi(i as i32) * (1.0 - f).powi((n - i) as i32)
            })
            .sum()
    };
    (50..100)
        .map(|percent| f64::from(percent) / 100.0)
        .find(|&f| tail(f) <= STRAY)
        .unwrap_or(0.99)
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
            let mut seen = frames_measured(h, camera);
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
            rung_time(totals)
        })
        .collect()
}

/// How many frames `camera`'s budget has measured.
fn frames_measured(h: &mut Harness, camera: Entity) -> u64 {
    h.world_mut()
        .get::<SsaoBudgetStatus>(camera)
        .unwrap()
        .frames_measured()
}

/// The median of `totals` (per-frame times) and the quantiles [`stray_quantile`] names.
fn rung_time(mut totals: Vec<f64>) -> RungTime {
    totals.sort_by(f64::total_cmp);
    let f = stray_quantile(SsaoBudget::CALIBRATION_FRAMES);
    let at =
        |q: f64| totals[((q * totals.len() as f64).ceil() as usize).clamp(1, totals.len()) - 1];
    RungTime {
        median: median(totals.clone()),
        low: at(1.0 - f),
        high: at(f),
    }
}

/// The median of `values` (not empty).
fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// A budget between two rungs' times that every rung's range ([`RungTime`]) lies wholly
/// below or wholly above, the rung it must choose (the most accurate whose median fits),
/// and its room: the ratio between the lowest range above it and the highest below.
#[derive(Clone, Copy, Debug)]
struct ClearBudget {
    budget: f32,
    choice: usize,
    room: f64,
}

/// Every [`ClearBudget`] of `times` below the top rung's (the top rung is the choice of
/// any large budget, which tells nothing). For each gap between adjacent measured medians
/// the rungs below it and above it split; where the highest range below lies under the
/// lowest range above, the budget is the geometric mean of the two edges, which leaves a
/// drift of the machine's speed the square root of the room on either side.
fn clear_budgets(times: &[RungTime]) -> Vec<ClearBudget> {
    let mut medians: Vec<f64> = times.iter().map(|t| t.median).collect();
    medians.sort_by(f64::total_cmp);
    medians
        .windows(2)
        .filter_map(|pair| {
            let below = times.iter().filter(|t| t.median <= pair[0]);
            let above = times.iter().filter(|t| t.median >= pair[1]);
            let highest_below = below.map(|t| t.high).fold(0.0, f64::max);
            let lowest_above = above.map(|t| t.low).fold(f64::INFINITY, f64::min);
            let budget = (highest_below * lowest_above).sqrt();
            let choice = (0..times.len())
                .rev()
                .find(|&k| times[k].median <= budget)?;
            (highest_below < lowest_above && choice + 1 < times.len()).then_some(ClearBudget {
                budget: budget as f32,
                choice,
                room: lowest_above / highest_below,
            })
        })
        .collect()
}

/// The clear budget with the most room whose choice is rung `lowest_choice` or above:
/// on lavapipe the machine's speed drifts by a fifth between stretches of a few seconds,
/// more than the narrower gaps leave.
fn roomiest_budget(times: &[RungTime], lowest_choice: usize) -> ClearBudget {
    clear_budgets(times)
        .into_iter()
        .filter(|clear| clear.choice >= lowest_choice)
        .max_by(|a, b| a.room.total_cmp(&b.room))
        .unwrap_or_else(|| {
            panic!(
                "no budget choosing rung {lowest_choice} or above lies clear of every rung's \
                 frame times, {times:#?}"
            )
        })
}

/// The rungs a calibration between two timings of the ladder, `before` and `after`, may
/// choose under `budget`: a rung whose time may fit (its lower quantile under the budget
/// in either timing) with no more accurate rung that surely fits (its upper quantile
/// under the budget in both). The machine's speed between the two timings is taken to
/// lie between its speeds in them.
fn rungs_that_may_be_chosen(before: &[RungTime], after: &[RungTime], budget: f32) -> Vec<usize> {
    let budget = f64::from(budget);
    let may_fit = |k: usize| before[k].low.min(after[k].low) <= budget;
    let surely_fits = |k: usize| before[k].high.max(after[k].high) < budget;
    (0..before.len())
        .filter(|&k| may_fit(k) && !(k + 1..before.len()).any(surely_fits))
        .collect()
}

/// Prints each rung's measured time, for the test's log.
fn print_times(ladder: &[BudgetRung], times: &[RungTime]) {
    for (rung, time) in ladder.iter().zip(times) {
        println!(
            "    {:<16} median {:.3} ms (a median of {} frames within {:.3}–{:.3})",
            rung.name,
            time.median,
            SsaoBudget::CALIBRATION_FRAMES,
            time.low,
            time.high
        );
    }
}

/// What `camera`'s budget measured of each rung of a ladder of `rungs`: the last median of
/// each, in milliseconds, for a failure's message.
fn measured_by_budget(h: &mut Harness, camera: Entity, rungs: usize) -> Vec<Option<f32>> {
    let status = h.world_mut().get::<SsaoBudgetStatus>(camera).unwrap();
    (0..rungs).map(|k| status.rung_gpu_ms(k)).collect()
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
/// accurate one whose time (measured here, rung by rung, by the budget's own timer, before
/// and after) fits, and over the next 100 frames it changes at most once.
pub fn settles_on_the_most_accurate_rung_that_fits(h: &mut Harness) {
    let camera = spawn_scene(h, LADDER_SIZE);
    let before = time_rungs(h, camera, &SsaoBudget::LADDER);
    let ClearBudget { budget, choice, .. } = roomiest_budget(&before, 0);
    h.world_mut()
        .entity_mut(camera)
        .insert(SsaoBudget::new(budget));
    let frames = settle_budget(h, camera, calibration_bound());
    let chosen = rung(h, camera);
    let measured = measured_by_budget(h, camera, SsaoBudget::LADDER.len());
    let changes = |h: &mut Harness| {
        h.world_mut()
            .get::<SsaoBudgetStatus>(camera)
            .unwrap()
            .rung_changes()
    };
    let start = changes(h);
    h.step(100);
    let changed = changes(h) - start;
    h.assert_no_render_errors("budget");

    let after = time_rungs(h, camera, &SsaoBudget::LADDER);
    let allowed = rungs_that_may_be_chosen(&before, &after, budget);
    print_times(&SsaoBudget::LADDER, &before);
    print_times(&SsaoBudget::LADDER, &after);
    println!(
        "    budget {budget:.3} ms: settled on {chosen:?} after {frames} frames (rung {choice} \
         by the first timing, any of {allowed:?} by both), {changed} changes in 100 frames"
    );
    let context = format!(
        "budget {budget:.3} ms, rung times before {before:#?} and after {after:#?}, the \
         budget's own medians {measured:?}"
    );
    assert!(
        allowed.len() < SsaoBudget::LADDER.len(),
        "the machine's speed drifted so far between the timings that any rung may fit: {context}"
    );
    assert!(
        chosen.is_some_and(|rung| allowed.contains(&rung)),
        "settled on {chosen:?}, not one of {allowed:?}: {context}"
    );
    assert!(
        changed <= 1,
        "the rung changed {changed} times in 100 frames: {context}"
    );
}

/// The heavier load of [`follows_the_load_down_and_back_up`]: the viewport's width and
/// height times this.
const HEAVY: u32 = 3;

/// A ladder of the user's own whose rungs' times lie far apart: 4 × 8 samples on a
/// quarter of the pixels, on every pixel, then 16 × 32 (sixteen times the samples) on
/// every pixel. The first two differ by about 3× in time (the full-resolution pixels
/// quadruple the samples), the last two by more than that, so that a budget between
/// rungs 1 and 2 is clear of both despite lavapipe's spread of per-frame times (2× between
/// the 10th and 90th percentile), and nine times the pixels take rung 1 past it (on
/// lavapipe a rung's time grows slower than its pixels: 2–2.5× for four times as many).
fn far_apart_ladder() -> Vec<BudgetRung> {
    let full = |directions, steps| MultiLayerSsao {
        directions,
        steps,
        resolution: AoResolution::Full,
        ..MultiLayerSsao::BALANCED
    };
    vec![
        BudgetRung::new("half_4x8", MultiLayerSsao::FAST),
        BudgetRung::new("full_4x8", full(4, 8)),
        BudgetRung::new("full_16x32", full(16, 32)),
    ]
}

/// Nine times the viewport's pixels move the camera down the ladder within a bound of
/// frames, and going back moves it back up to where it was. On a ladder of the user's own
/// ([`far_apart_ladder`]).
pub fn follows_the_load_down_and_back_up(h: &mut Harness) {
    let camera = spawn_scene(h, SIZE);
    let ladder = far_apart_ladder();
    let times = time_rungs(h, camera, &ladder);
    // The clear budget with the most room over rung 1's time, so that a load can move the
    // camera down.
    let ClearBudget {
        budget,
        choice: expected,
        ..
    } = roomiest_budget(&times, 1);
    // The chosen rung's time at HEAVY times the size, to know the heavier load exceeds the
    // budget there.
    h.resize_target(camera, SIZE * HEAVY);
    let heavy = time_rungs(h, camera, std::slice::from_ref(&ladder[expected]))[0];
    h.resize_target(camera, SIZE);
    print_times(&ladder, &times);
    let pixels = HEAVY * HEAVY;
    println!("    budget {budget:.3} ms, rung {expected} at {pixels}× the pixels {heavy:?}");
    assert!(
        heavy.low > budget as f64,
        "at {pixels}× the pixels rung {expected} takes {heavy:?}, not over the budget {budget:.3} ms"
    );
    h.world_mut()
        .entity_mut(camera)
        .insert(SsaoBudget::with_ladder(budget, ladder));
    settle_budget(h, camera, calibration_bound());
    h.step(SsaoBudget::WINDOW_FRAMES as u32);
    let measured = measured_by_budget(h, camera, times.len());
    let status = h.world_mut().get::<SsaoBudgetStatus>(camera).unwrap();
    assert_eq!(
        status.rung(),
        Some(expected),
        "before the load changed: budget {budget:.3} ms, the budget measured {measured:?} \
         ({} changes of rung), the rungs timed one by one {times:#?}",
        status.rung_changes()
    );

    h.resize_target(camera, SIZE * HEAVY);
    // A window is over budget once more than half its frames are: at most a window and a
    // half of measured frames after the resize, plus the settle frames of the resize's
    // new textures. Counted in frames the budget measured: under the heavier load some
    // frames' readbacks are still mapped when the next frame would reuse them, and go
    // untimed. (Rendered frames are capped too, at four times as many.)
    let down_bound = (2 * SsaoBudget::WINDOW_FRAMES + SsaoBudget::SETTLE_FRAMES) as u64;
    let measured_since = {
        let start = frames_measured(h, camera);
        move |h: &mut Harness| frames_measured(h, camera) - start
    };
    let mut rendered = 0;
    while rung(h, camera) == Some(expected)
        && measured_since(h) < down_bound
        && rendered < 4 * down_bound
    {
        h.step(1);
        rendered += 1;
    }
    assert!(
        rung(h, camera).is_some_and(|r| r < expected),
        "still on rung {expected} {} measured frames ({rendered} rendered) after the pixels \
         grew {pixels}× (budget {budget:.3} ms, the budget measured {:?})",
        measured_since(h),
        measured_by_budget(h, camera, times.len())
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

/// Two cameras, one with a budget over every rung's time and one with a clear budget
/// ([`roomiest_budget`]) for its rungs' times measured while the first renders beside it,
/// settle on their own rungs: the top one, and one the second budget may choose
/// ([`rungs_that_may_be_chosen`]), which excludes the top. Were the cameras' times summed,
/// the second would see the top rung's time on top of its own, over its budget.
pub fn two_cameras_keep_their_own_budgets(h: &mut Harness) {
    let first = spawn_scene(h, LADDER_SIZE);
    let shot = Shot::new(scenes::still_life())
        .size(LADDER_SIZE.x, LADDER_SIZE.y)
        .ssao(Some(MultiLayerSsao::default()));
    let target = h.new_target(LADDER_SIZE);
    let second = h.spawn_camera(&shot, target);
    // Any budget over every rung's time chooses the top rung.
    let over_all = *SsaoBudget::GPU_MS_RANGE.end();
    h.world_mut()
        .entity_mut(first)
        .insert(SsaoBudget::new(over_all));
    settle_budget(h, first, calibration_bound());
    // The second camera's rungs, timed while the first renders its top rung: what the
    // second's calibration will see, each camera's work landing on the same device.
    let before = time_rungs(h, second, &SsaoBudget::LADDER);
    let ClearBudget { budget, .. } = roomiest_budget(&before, 0);
    h.world_mut()
        .entity_mut(second)
        .insert(SsaoBudget::new(budget));
    settle_budget(h, second, calibration_bound());
    h.step(SsaoBudget::WINDOW_FRAMES as u32);
    let chosen = (rung(h, first), rung(h, second));
    let measured = (
        measured_by_budget(h, first, SsaoBudget::LADDER.len()),
        measured_by_budget(h, second, SsaoBudget::LADDER.len()),
    );
    h.assert_no_render_errors("two budgets");

    let after = time_rungs(h, second, &SsaoBudget::LADDER);
    let allowed = rungs_that_may_be_chosen(&before, &after, budget);
    print_times(&SsaoBudget::LADDER, &before);
    print_times(&SsaoBudget::LADDER, &after);
    println!(
        "    the second camera's budget {budget:.3} ms: rungs {chosen:?}, allowed {allowed:?}"
    );
    let top = SsaoBudget::LADDER.len() - 1;
    let context = format!(
        "budgets {over_all:.3} and {budget:.3} ms, the second's rung times before {before:#?} \
         and after {after:#?}, the budgets' own medians {measured:?}"
    );
    assert_eq!(chosen.0, Some(top), "{context}");
    assert!(
        !allowed.contains(&top) && chosen.1.is_some_and(|rung| allowed.contains(&rung)),
        "the second camera settled on {:?}, not one of {allowed:?} below the top: {context}",
        chosen.1
    );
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
