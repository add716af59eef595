//! The GPU-time budget: [`SsaoBudget`] picks, for its camera, the most accurate rung of a
//! ladder of settings whose AO fits a number of milliseconds on the GPU it runs on.
//!
//! The render world times each budgeted camera's stages with timestamps of its own
//! (`timing.rs`); the main world's controller ([`run_budgets`]) reads the times, calibrates
//! the ladder once, then steps down and up it, writing the rung's settings into the
//! camera's [`MultiLayerSsao`].

mod timing;

use std::borrow::Cow;

use bevy::{
    core_pipeline::{Core3dSystems, schedule::Core3d},
    ecs::lifecycle::HookContext,
    ecs::world::DeferredWorld,
    prelude::*,
    render::{
        ExtractSchedule, Render, RenderSystems, renderer::RenderDevice, sync_world::MainEntity,
    },
};

pub(crate) use timing::StageTimer;

use crate::{
    DepthLayers, LayerBorder, MultiLayerSsao, MultiLayerSsaoSystems, OcclusionEstimator,
    view_contracts::{ViewCleanupSystems, remove_without_ao_view},
};
use timing::{MeasuredStageTimes, StageTimeSample};

/// One rung of an [`SsaoBudget`]'s ladder: a name, and the settings the budget gives the
/// camera on it.
///
/// A rung sets only the fields that trade GPU time for accuracy (the ladder's knobs):
/// [`directions`](MultiLayerSsao::directions), [`steps`](MultiLayerSsao::steps),
/// [`resolution`](MultiLayerSsao::resolution), [`estimator`](MultiLayerSsao::estimator)
/// (with its parameters), the layers' [`count`](DepthLayers::count) and
/// [`border`](DepthLayers::border), the [blur's radius](crate::AoBlur::radius),
/// [`temporal_frames`](MultiLayerSsao::temporal_frames) and
/// [`sample_spread`](MultiLayerSsao::sample_spread). Every other field (the radius, the
/// intensity and power, the footprint clamp, the layers' separation, capture, automatic
/// count and skip rule, the blur's sharpness) stays what the camera's component says,
/// and so does its [`AoDebugView`](crate::AoDebugView).
#[derive(Reflect, Clone, Debug, PartialEq)]
#[reflect(Debug, PartialEq, Clone)]
pub struct BudgetRung {
    /// What the rung is called in [`SsaoBudgetStatus`] and the examples' overlays.
    pub name: Cow<'static, str>,
    /// The settings whose knobs (see above) the rung sets.
    pub settings: MultiLayerSsao,
}

impl BudgetRung {
    /// A rung called `name` with the knobs of `settings`.
    pub const fn new(name: &'static str, settings: MultiLayerSsao) -> Self {
        Self {
            name: Cow::Borrowed(name),
            settings,
        }
    }

    /// Writes the rung's knobs into `camera`, leaving its other fields.
    pub fn apply_to(&self, camera: &mut MultiLayerSsao) {
        let rung = &self.settings;
        camera.directions = rung.directions;
        camera.steps = rung.steps;
        camera.resolution = rung.resolution;
        camera.estimator = rung.estimator;
        camera.layers.count = rung.layers.count;
        camera.layers.border = rung.layers.border;
        camera.blur.radius = rung.blur.radius;
        camera.temporal_frames = rung.temporal_frames;
        camera.sample_spread = rung.sample_spread;
    }

    /// Whether `camera`'s knobs are this rung's.
    #[cfg(test)]
    fn is_applied_to(&self, camera: &MultiLayerSsao) -> bool {
        let mut applied = camera.clone();
        self.apply_to(&mut applied);
        applied == *camera
    }
}

/// A GPU-time budget for a camera's ambient occlusion: put it beside [`MultiLayerSsao`],
/// and the plugin gives the camera the most accurate rung of [`ladder`](Self::ladder)
/// whose AO takes at most [`gpu_ms`](Self::gpu_ms) on this GPU, measured as it renders.
///
/// ```
/// use bevy::prelude::*;
/// use bevy_multilayer_ssao::{MultiLayerSsao, SsaoBudget};
///
/// fn spawn_camera(mut commands: Commands) {
///     commands.spawn((Camera3d::default(), MultiLayerSsao::default(), SsaoBudget::new(2.0)));
/// }
/// # bevy::ecs::system::assert_is_system(spawn_camera);
/// ```
///
/// # What is counted
///
/// The GPU time of every stage of this camera that records a span in
/// [`diagnostics::AO_SPANS`](crate::diagnostics::AO_SPANS): the MSAA resolve, the reach
/// bounds, the layers' capture (the peel's mesh draws included), the layer count, the
/// downsample, the occlusion, the upsample, the refinement, the accumulation and the
/// blur. Not counted: Bevy's own depth, normal and motion-vector prepasses (which the AO
/// reads but the camera renders anyway, and which a rung changes only by adding the motion
/// vectors), Bevy's allocation of the SSAO textures that carry the AO, the
/// [`AoCapture`](crate::AoCapture) copy and the debug views. The time comes from
/// per-camera GPU timestamps of the plugin's own, so two cameras have two budgets, and
/// no diagnostics plugin is needed.
///
/// # How the rung is chosen
///
/// When the budget is added (or its ladder changes, or
/// [`SsaoBudgetStatus::recalibrate`] is called) the camera is **calibrated**: each rung,
/// from the cheapest, renders for [`SETTLE_FRAMES`](Self::SETTLE_FRAMES) frames that
/// are not measured (textures allocated, pipelines compiled, history reset) and
/// [`CALIBRATION_FRAMES`](Self::CALIBRATION_FRAMES) that are; the camera then takes the
/// most accurate rung whose median fits, or the first. From then on the
/// **controller** measures windows of [`WINDOW_FRAMES`](Self::WINDOW_FRAMES) frames (after
/// the settle frames of a change): when a window's median exceeds the budget it steps down
/// to the most accurate lower rung predicted to fit; when the next rung's predicted time
/// is within [`STEP_UP_MARGIN`](Self::STEP_UP_MARGIN) of the budget it steps up one
/// rung. A rung's prediction is the current median times the ratio between the rungs'
/// times, measured when both last ran one after the other (calibration measures every
/// adjacent pair), so a load that slows every rung alike (a larger window, a heavier
/// scene) moves the camera without trying the rungs again; a ratio measured under a load
/// [`STALE_FACTOR`](Self::STALE_FACTOR) times heavier than the current one (in
/// [`STALE_WINDOWS`](Self::STALE_WINDOWS) windows in a row) is measured again by stepping
/// up once, and any rung above that is predicted not to fit is tried
/// after [`PROBE_WINDOWS`](Self::PROBE_WINDOWS) windows, then after exponentially longer
/// intervals while it keeps failing. The margin between stepping up and stepping down is
/// the hysteresis that keeps it from oscillating; a change of rung restarts the window.
/// The rung and the times are in [`SsaoBudgetStatus`].
///
/// Times reach the CPU a frame or two late, and a frame whose layers or AO pipeline are
/// not ready yet is not counted, so a calibration takes about
/// `rungs × (SETTLE_FRAMES + CALIBRATION_FRAMES + 2)` frames (about 65 for the default
/// ladder), during which the AO changes as it tries the rungs.
///
/// # What the budget changes
///
/// While the budget is on, the camera's [`MultiLayerSsao`] knobs (see [`BudgetRung`]) are
/// the rung's: the plugin writes them, and a change of yours to them is overwritten at
/// the next change of rung. The other fields stay yours and may change at any time.
/// Removing the budget puts back the knobs the component had when the budget was added.
///
/// # Without timestamps
///
/// The times need the GPU features `TIMESTAMP_QUERY` and `TIMESTAMP_QUERY_INSIDE_ENCODERS`
/// (which WebGPU lacks, as do some mobile drivers). Without them the plugin logs one
/// warning, and budgeted cameras keep their settings
/// ([`BudgetPhase::Unmeasured`]).
///
/// # Cost
///
/// Per budgeted camera a 32-entry timestamp query set, four 256-byte buffers and up to 20
/// timestamps a frame; the calibration's frames render every rung once.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
#[require(MultiLayerSsao, SsaoBudgetStatus)]
#[component(on_remove = restore_knobs)]
pub struct SsaoBudget {
    /// The most GPU time the camera's AO stages may take a frame, in milliseconds.
    ///
    /// Range: [`GPU_MS_RANGE`](Self::GPU_MS_RANGE). Default: `2.0`. Below the first
    /// rung's time the camera stays on the first rung.
    pub gpu_ms: f32,
    /// The rungs, from the cheapest to the most accurate.
    ///
    /// Default: [`LADDER`](Self::LADDER). The controller takes the order as the order of
    /// accuracy; it measures the times. An empty ladder switches the budget off (one
    /// warning).
    pub ladder: Vec<BudgetRung>,
}

impl SsaoBudget {
    /// The default ladder, from the trade-off report's speed–accuracy front across its six
    /// built-in scenes (BENCHMARKS.md, 2026-12-22 full report, `llvmpipe` at 320×180):
    /// the median over the scenes of each configuration's GPU time and RMSE relative to
    /// `balanced`'s, keeping the configurations no other is both faster and more accurate
    /// than, and that differ from their neighbours by more than the run's noise.
    ///
    /// 1. `fast` ([`MultiLayerSsao::FAST`], the report's `fast`): 0.26 × `balanced`'s
    ///    time, 1.06 × its RMSE.
    /// 2. `balanced` ([`MultiLayerSsao::BALANCED`]): 1, 1.
    /// 3. `balanced_border`: `balanced` with [`LayerBorder::Auto`] (the report's
    ///    `cosine_horizon_l1_auto`): the occluders just outside the viewport; about 1 ×
    ///    the time on that device (the border's one-layer capture is within its noise),
    ///    0.88 × the RMSE.
    /// 4. `bitmask_border`: the [`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask)
    ///    estimator on `balanced`'s samples, one layer, with the border (the report's
    ///    `l1_auto`): 2.0 × the time, 0.77 × the RMSE.
    /// 5. `temporal` ([`MultiLayerSsao::TEMPORAL`], the report's `preset_temporal_n16`):
    ///    3.2 × the time, 0.62 × the RMSE on a still camera (after 16 frames; a moving
    ///    camera's disoccluded pixels get one frame's slice, blurred).
    ///
    /// [`MultiLayerSsao::QUALITY`] is not a rung: `temporal` is faster (3.2 × against
    /// 15 ×) and more accurate (0.62 against 0.67) on that front. For a camera that
    /// rarely rests, a ladder of your own can end with it.
    ///
    /// The order is the median scene's, not every scene's: on some content a later rung
    /// is less accurate than an earlier one (on the Flight Helmet every layered rung is
    /// less accurate than `balanced`; BENCHMARKS.md, "GPU-time budget"). For such content
    /// give the budget a ladder of your own ([`with_ladder`](Self::with_ladder)).
    pub const LADDER: [BudgetRung; 5] = [
        BudgetRung::new("fast", MultiLayerSsao::FAST),
        BudgetRung::new("balanced", MultiLayerSsao::BALANCED),
        BudgetRung::new(
            "balanced_border",
            MultiLayerSsao {
                layers: DepthLayers {
                    border: LayerBorder::Auto,
                    ..DepthLayers::DEFAULT
                },
                ..MultiLayerSsao::BALANCED
            },
        ),
        BudgetRung::new(
            "bitmask_border",
            MultiLayerSsao {
                estimator: OcclusionEstimator::VISIBILITY_BITMASK,
                layers: DepthLayers {
                    border: LayerBorder::Auto,
                    ..DepthLayers::DEFAULT
                },
                ..MultiLayerSsao::BALANCED
            },
        ),
        BudgetRung::new("temporal", MultiLayerSsao::TEMPORAL),
    ];

    /// Valid range of [`gpu_ms`](Self::gpu_ms), in milliseconds.
    pub const GPU_MS_RANGE: std::ops::RangeInclusive<f32> = 0.001..=10_000.0;
    /// Frames each rung is measured for in a calibration, after its settle frames.
    pub const CALIBRATION_FRAMES: usize = 8;
    /// Frames not measured after a change of rung: the new rung's textures, pipelines
    /// and (while accumulating) history are being made.
    pub const SETTLE_FRAMES: usize = 3;
    /// Frames whose median the controller compares with the budget.
    pub const WINDOW_FRAMES: usize = 16;
    /// The share of the budget the next rung's predicted time must fit within for the
    /// controller to step up: 0.85, so a rung that fits only within its noise (a window's
    /// median moves by a few per cent on a steady GPU) is not tried.
    pub const STEP_UP_MARGIN: f32 = 0.85;
    /// How much lighter the load may grow before a ratio between two rungs' times is
    /// measured again: a factor of 1.5 in the lower rung's time since the ratio was
    /// measured. Rungs do not all scale alike with the load (a half-resolution rung's fixed
    /// costs weigh more), so a ratio measured under a heavy load may keep the camera from
    /// stepping up once it is gone; with such a stale ratio the controller steps up
    /// whenever the current rung fits within the margin (in
    /// [`STALE_WINDOWS`](Self::STALE_WINDOWS) windows in a row), and the next window
    /// measures the ratio anew. (Under a heavier load a ratio that is off shows at once:
    /// the rung it let the camera step up to is over budget.)
    pub const STALE_FACTOR: f32 = 1.5;
    /// Windows in a row whose medians must find a ratio stale
    /// ([`STALE_FACTOR`](Self::STALE_FACTOR)) before the rung above is tried: 2, so that
    /// one window of fast frames on a noisy device (on lavapipe a rung's per-frame times
    /// spread twofold between their 10th and 90th percentiles) does not send the camera up
    /// and straight back down.
    pub const STALE_WINDOWS: u32 = 2;
    /// Windows after which a rung predicted not to fit is tried anyway, while the current
    /// rung fits within the margin: 16 (about 5 s at 60 frames a second). A prediction may
    /// be stale in ways the [`STALE_FACTOR`](Self::STALE_FACTOR) does not catch; each try
    /// that fails doubles the interval, up to
    /// [`MAX_PROBE_WINDOWS`](Self::MAX_PROBE_WINDOWS), and one that fits resets it. A
    /// failed try costs one window over budget.
    pub const PROBE_WINDOWS: u32 = 16;
    /// The longest interval between tries of a rung predicted not to fit: 256 windows
    /// (about 70 s at 60 frames a second).
    pub const MAX_PROBE_WINDOWS: u32 = 256;

    /// A budget of `gpu_ms` milliseconds over [`LADDER`](Self::LADDER).
    pub fn new(gpu_ms: f32) -> Self {
        Self {
            gpu_ms,
            ladder: Self::LADDER.to_vec(),
        }
    }

    /// A budget of `gpu_ms` milliseconds over `ladder`, cheapest rung first.
    pub fn with_ladder(gpu_ms: f32, ladder: impl Into<Vec<BudgetRung>>) -> Self {
        Self {
            gpu_ms,
            ladder: ladder.into(),
        }
    }

    /// The rung the camera is on, if the budget has put it on one.
    pub fn rung<'a>(&'a self, status: &SsaoBudgetStatus) -> Option<&'a BudgetRung> {
        self.ladder.get(status.rung?)
    }

    /// [`gpu_ms`](Self::gpu_ms) in its range; a non-finite value becomes the default.
    fn clamped_ms(&self) -> f32 {
        if self.gpu_ms.is_finite() {
            self.gpu_ms
                .clamp(*Self::GPU_MS_RANGE.start(), *Self::GPU_MS_RANGE.end())
        } else {
            Self::default().gpu_ms
        }
    }
}

impl Default for SsaoBudget {
    fn default() -> Self {
        Self::new(2.0)
    }
}

/// Where an [`SsaoBudget`] stands.
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq, Eq)]
#[reflect(Default, Debug, PartialEq, Clone)]
pub enum BudgetPhase {
    /// Not started: the camera has not rendered under the budget yet.
    #[default]
    Waiting,
    /// Trying each rung in turn (see [`SsaoBudget`]).
    Calibrating,
    /// On the rung the budget chose, measuring windows.
    Settled,
    /// The GPU cannot time the stages, or the ladder is empty: the camera keeps its
    /// settings.
    Unmeasured,
}

/// What an [`SsaoBudget`] chose and measured for its camera, readable from the main world.
/// The plugin adds and updates it; [`recalibrate`](Self::recalibrate) is the one thing to
/// call on it.
#[derive(Component, Clone, Debug, Default)]
pub struct SsaoBudgetStatus {
    phase: BudgetPhase,
    rung: Option<usize>,
    gpu_ms: Option<f32>,
    rung_gpu_ms: Vec<Option<f32>>,
    rung_changes: u32,
    last_frame_ms: Option<f32>,
    frames_measured: u64,
    controller: Controller,
}

impl SsaoBudgetStatus {
    /// Where the budget stands.
    pub fn phase(&self) -> BudgetPhase {
        self.phase
    }

    /// The index in the ladder of the rung the camera renders with, once the budget has
    /// put it on one (see [`SsaoBudget::rung`] for the rung itself).
    pub fn rung(&self) -> Option<usize> {
        self.rung
    }

    /// The median GPU time of the camera's AO stages over the last window (or
    /// calibration) measured, in milliseconds.
    pub fn gpu_ms(&self) -> Option<f32> {
        self.gpu_ms
    }

    /// The last median measured on rung `index`, in milliseconds (what the load was then).
    pub fn rung_gpu_ms(&self, index: usize) -> Option<f32> {
        self.rung_gpu_ms.get(index).copied().flatten()
    }

    /// The GPU time of the camera's AO stages in the latest frame measured, in
    /// milliseconds: a frame or two old, and not of the frames just after a change of rung
    /// (see [`SsaoBudget::SETTLE_FRAMES`]).
    pub fn last_frame_ms(&self) -> Option<f32> {
        self.last_frame_ms
    }

    /// How many frames have been measured since the budget was added; a new
    /// [`last_frame_ms`](Self::last_frame_ms) arrives when it changes.
    pub fn frames_measured(&self) -> u64 {
        self.frames_measured
    }

    /// How many times the budget has changed the camera's rung since it was added, the
    /// calibration's steps included.
    pub fn rung_changes(&self) -> u32 {
        self.rung_changes
    }

    /// Calibrates the ladder again from its first rung (for example after a change of
    /// scene or resolution that changes the rungs' relative costs).
    pub fn recalibrate(&mut self) {
        self.controller = Controller {
            original: self.controller.original.take(),
            ..default()
        };
        self.phase = BudgetPhase::Waiting;
    }

    /// The generation of the settings the render world should time, while the budget
    /// measures: the count of rung changes.
    fn timing_generation(&self) -> Option<u32> {
        matches!(self.phase, BudgetPhase::Calibrating | BudgetPhase::Settled)
            .then_some(self.rung_changes)
    }
}

/// The controller's memory (see [`SsaoBudget`]'s docs).
#[derive(Clone, Debug, Default)]
struct Controller {
    /// The ladder it was started on, to notice a new one.
    ladder: Vec<BudgetRung>,
    /// The knobs of the component before the budget wrote any, put back on removal.
    original: Option<MultiLayerSsao>,
    /// Samples still to skip on the current rung.
    settling: usize,
    /// The current rung's measured samples.
    window: Vec<f32>,
    /// `ratio[k]`: rung `k + 1`'s time over rung `k`'s when last measured one after the
    /// other, and rung `k`'s time then.
    ratio: Vec<Option<(f32, f32)>>,
    /// The rung and median of the window before the current rung's first, for the
    /// ratio between them.
    previous: Option<(usize, f32)>,
    /// Windows left before the rung above is tried whatever its prediction, and the
    /// interval they started from (see [`SsaoBudget::PROBE_WINDOWS`]).
    probe_in: u32,
    probe_interval: u32,
    /// Whether the current rung was reached by such a try.
    probing: bool,
    /// Windows in a row on the current rung that found the ratio to the rung above stale.
    stale_windows: u32,
}

/// Whether the render world can time the stages, found in the plugin's `finish`.
#[derive(Resource, Clone, Copy)]
struct StageTimingSupport {
    timestamps: bool,
}

/// Adds the budget: its controller in the main world, the stage timers in the render world.
pub(crate) struct BudgetPlugin;

impl Plugin for BudgetPlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<SsaoBudget>()
            .add_systems(PreUpdate, run_budgets);
    }

    fn finish(&self, app: &mut App) {
        let Some(render_app) = crate::supported_render_app(app) else {
            return;
        };
        let timestamps = timing::device_can_time(render_app.world().resource::<RenderDevice>());
        let measured = MeasuredStageTimes::default();
        render_app
            .insert_resource(measured.clone())
            .add_systems(ExtractSchedule, timing::extract_timed_views)
            .add_systems(
                Render,
                (
                    timing::prepare_stage_timers.in_set(RenderSystems::PrepareResources),
                    remove_without_ao_view::<StageTimer>.in_set(ViewCleanupSystems),
                    timing::read_stage_times.in_set(RenderSystems::Cleanup),
                ),
            )
            .add_systems(
                Core3d,
                timing::resolve_stage_times
                    .after(MultiLayerSsaoSystems::Blur)
                    .before(Core3dSystems::MainPass),
            );
        app.insert_resource(measured)
            .insert_resource(StageTimingSupport { timestamps });
    }
}

/// On removal of a budget: the knobs the component had before it.
fn restore_knobs(mut world: DeferredWorld, context: HookContext) {
    let original = world
        .get::<SsaoBudgetStatus>(context.entity)
        .and_then(|status| status.controller.original.clone());
    if let (Some(original), Some(mut settings)) =
        (original, world.get_mut::<MultiLayerSsao>(context.entity))
    {
        BudgetRung::new("", original).apply_to(&mut settings);
    }
    if let Some(mut status) = world.get_mut::<SsaoBudgetStatus>(context.entity) {
        *status = SsaoBudgetStatus::default();
    }
}

/// What [`run_budgets`] reads and writes of a budgeted camera.
type BudgetedCamera<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static SsaoBudget,
        &'static mut SsaoBudgetStatus,
        &'static mut MultiLayerSsao,
    ),
>;

/// The controller, every frame, for every budgeted camera: takes the times measured since
/// the last frame, and calibrates or steps (see [`SsaoBudget`]).
fn run_budgets(
    mut cameras: BudgetedCamera,
    support: Option<Res<StageTimingSupport>>,
    measured: Option<Res<MeasuredStageTimes>>,
    mut warned: Local<(bool, bevy::platform::collections::HashSet<Entity>)>,
) {
    let Some(support) = support else {
        return;
    };
    let mut samples = match &measured {
        Some(measured) => std::mem::take(&mut *measured.0.lock().unwrap()),
        None => Default::default(),
    };
    let (warned_timestamps, warned_cameras) = &mut *warned;
    for (entity, budget, mut status, mut settings) in &mut cameras {
        if !support.timestamps {
            if !*warned_timestamps {
                *warned_timestamps = true;
                warn!(
                    "SsaoBudget has no effect: this GPU or backend lacks TIMESTAMP_QUERY and TIMESTAMP_QUERY_INSIDE_ENCODERS, which the budget times the AO with. Budgeted cameras keep their MultiLayerSsao settings."
                );
            }
            if status.phase != BudgetPhase::Unmeasured {
                status.phase = BudgetPhase::Unmeasured;
            }
            continue;
        }
        if budget.ladder.is_empty() {
            if warned_cameras.insert(entity) {
                warn!(
                    "SsaoBudget on camera {entity} has an empty ladder and no effect; the camera keeps its MultiLayerSsao settings."
                );
            }
            status.phase = BudgetPhase::Unmeasured;
            continue;
        }
        let gpu_ms = budget.clamped_ms();
        if gpu_ms != budget.gpu_ms {
            if warned_cameras.insert(entity) {
                warn!(
                    "SsaoBudget::gpu_ms is {} on camera {entity}, outside {:?} ms; clamped to {gpu_ms}.",
                    budget.gpu_ms,
                    SsaoBudget::GPU_MS_RANGE
                );
            }
        } else {
            warned_cameras.remove(&entity);
        }
        let status = status.bypass_change_detection();
        if status.controller.ladder != budget.ladder || status.phase == BudgetPhase::Waiting {
            let mut knobs = settings.clone();
            start_calibration(status, budget, &mut knobs);
            if knobs != *settings {
                *settings = knobs;
            }
            continue;
        }
        let own = samples
            .remove(&MainEntity::from(entity))
            .unwrap_or_default();
        let mut knobs = settings.clone();
        step(status, budget, gpu_ms, &own, &mut knobs);
        if knobs != *settings {
            *settings = knobs;
        }
    }
}

/// Starts a calibration on the ladder's first rung.
fn start_calibration(
    status: &mut SsaoBudgetStatus,
    budget: &SsaoBudget,
    settings: &mut MultiLayerSsao,
) {
    let original = status
        .controller
        .original
        .take()
        .unwrap_or_else(|| settings.clone());
    let rung_changes = status.rung_changes;
    let frames_measured = status.frames_measured;
    *status = SsaoBudgetStatus {
        phase: BudgetPhase::Calibrating,
        rung: None,
        gpu_ms: None,
        rung_gpu_ms: vec![None; budget.ladder.len()],
        rung_changes,
        last_frame_ms: None,
        frames_measured,
        controller: Controller {
            ladder: budget.ladder.clone(),
            original: Some(original),
            ratio: vec![None; budget.ladder.len().saturating_sub(1)],
            ..default()
        },
    };
    go_to(status, budget, 0, settings);
}

/// Puts the camera on rung `index`: its knobs into the component, a new generation, and a
/// fresh window.
fn go_to(
    status: &mut SsaoBudgetStatus,
    budget: &SsaoBudget,
    index: usize,
    settings: &mut MultiLayerSsao,
) {
    budget.ladder[index].apply_to(settings);
    status.rung = Some(index);
    status.rung_changes += 1;
    status.controller.settling = SsaoBudget::SETTLE_FRAMES;
    status.controller.window.clear();
    status.controller.stale_windows = 0;
}

/// Takes this frame's samples of the current generation, and calibrates or steps once a
/// calibration or a window is full.
fn step(
    status: &mut SsaoBudgetStatus,
    budget: &SsaoBudget,
    gpu_ms: f32,
    samples: &[StageTimeSample],
    settings: &mut MultiLayerSsao,
) {
    let Some(rung) = status.rung else {
        return;
    };
    for sample in samples {
        if sample.generation != status.rung_changes {
            continue;
        }
        if status.controller.settling > 0 {
            status.controller.settling -= 1;
        } else {
            status.controller.window.push(sample.gpu_ms);
            status.last_frame_ms = Some(sample.gpu_ms);
            status.frames_measured += 1;
        }
    }
    let needed = match status.phase {
        BudgetPhase::Calibrating => SsaoBudget::CALIBRATION_FRAMES,
        _ => SsaoBudget::WINDOW_FRAMES,
    };
    if status.controller.window.len() < needed {
        return;
    }
    let median = median(&mut status.controller.window);
    status.controller.window.clear();
    status.gpu_ms = Some(median);
    status.rung_gpu_ms[rung] = Some(median);
    // The ratio to the rung measured just before, if it is a neighbour.
    if let Some((previous, previous_ms)) = status.controller.previous.take() {
        if previous + 1 == rung {
            status.controller.ratio[previous] = Some((median / previous_ms, previous_ms));
        } else if rung + 1 == previous {
            status.controller.ratio[rung] = Some((previous_ms / median, median));
        }
    }

    let controller = &mut status.controller;
    if status.phase == BudgetPhase::Settled && std::mem::take(&mut controller.probing) {
        // A try of this rung: kept if it fits, else tried again after twice as long.
        controller.probe_interval = if median > gpu_ms {
            (2 * controller.probe_interval).min(SsaoBudget::MAX_PROBE_WINDOWS)
        } else {
            SsaoBudget::PROBE_WINDOWS
        };
        controller.probe_in = controller.probe_interval;
    }
    let next = if status.phase == BudgetPhase::Calibrating {
        if rung + 1 < budget.ladder.len() {
            Some(rung + 1)
        } else {
            status.phase = BudgetPhase::Settled;
            status.controller.probe_interval = SsaoBudget::PROBE_WINDOWS;
            status.controller.probe_in = SsaoBudget::PROBE_WINDOWS;
            // The most accurate rung whose calibrated time fits.
            let best = (0..budget.ladder.len())
                .rev()
                .find(|&index| status.rung_gpu_ms[index].is_some_and(|ms| ms <= gpu_ms))
                .unwrap_or(0);
            (best != rung).then_some(best)
        }
    } else if median > gpu_ms && rung > 0 {
        // The most accurate lower rung predicted to fit, or the first.
        let mut predicted = median;
        let mut target = 0;
        for lower in (0..rung).rev() {
            predicted /= status.controller.ratio[lower].map_or(1.0, |(ratio, _)| ratio);
            if predicted <= gpu_ms {
                target = lower;
                break;
            }
        }
        Some(target)
    } else if rung + 1 < budget.ladder.len()
        && fits_one_rung_up(
            status.controller.ratio[rung],
            median,
            gpu_ms,
            &mut status.controller.stale_windows,
        )
    {
        Some(rung + 1)
    } else if rung + 1 < budget.ladder.len()
        && median <= SsaoBudget::STEP_UP_MARGIN * gpu_ms
        && median <= gpu_ms
    {
        // The rung above is predicted not to fit; its prediction may be stale, so it is
        // tried once the interval has passed.
        let controller = &mut status.controller;
        controller.probe_in = controller.probe_in.saturating_sub(1);
        (controller.probe_in == 0).then(|| {
            controller.probing = true;
            rung + 1
        })
    } else {
        None
    };
    if let Some(next) = next {
        status.controller.previous = Some((rung, median));
        if !status.controller.probing {
            status.controller.probe_in = status.controller.probe_interval;
        }
        go_to(status, budget, next, settings);
    }
}

/// Whether the rung above one whose window's median is `median` ms is to be tried under a
/// budget of `gpu_ms`: its time predicted from `ratio` fits within the step-up margin; or,
/// where the ratio was measured under a heavier load (the rung took more than
/// [`SsaoBudget::STALE_FACTOR`] times `median` then, in [`SsaoBudget::STALE_WINDOWS`]
/// windows in a row, counted in `stale_windows`) and this rung fits within the margin, to
/// measure the ratio again.
fn fits_one_rung_up(
    ratio: Option<(f32, f32)>,
    median: f32,
    gpu_ms: f32,
    stale_windows: &mut u32,
) -> bool {
    let margin = SsaoBudget::STEP_UP_MARGIN * gpu_ms;
    match ratio {
        Some((ratio, then)) if median * SsaoBudget::STALE_FACTOR >= then => {
            *stale_windows = 0;
            median * ratio <= margin
        }
        Some(_) => {
            *stale_windows += 1;
            *stale_windows >= SsaoBudget::STALE_WINDOWS && median <= margin
        }
        None => false,
    }
}

/// The median of `values` (not empty), reordering them.
fn median(values: &mut [f32]) -> f32 {
    values.sort_by(f32::total_cmp);
    let middle = values.len() / 2;
    if values.len() % 2 == 1 {
        values[middle]
    } else {
        0.5 * (values[middle - 1] + values[middle])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
    }

    /// A rung that sets the same knobs as the one below it could not be more accurate.
    #[test]
    fn default_ladder_rungs_differ_and_start_with_fast() {
        let ladder = SsaoBudget::LADDER;
        assert_eq!(ladder[0].settings, MultiLayerSsao::FAST);
        assert_eq!(ladder[1].settings, MultiLayerSsao::BALANCED);
        for pair in ladder.windows(2) {
            let mut applied = MultiLayerSsao::default();
            pair[0].apply_to(&mut applied);
            assert!(
                !pair[1].is_applied_to(&applied),
                "rungs {} and {} set the same knobs",
                pair[0].name,
                pair[1].name
            );
        }
    }

    /// Drives the controller over `frames` frames of a GPU on which rung `k` takes
    /// `cost(frame, k)` ms, each frame's sample arriving two frames late as the readback's
    /// do. Returns the rung of every frame after the first.
    fn simulate(
        budget: &SsaoBudget,
        frames: usize,
        cost: impl Fn(usize, usize) -> f32,
    ) -> (SsaoBudgetStatus, Vec<usize>) {
        let mut status = SsaoBudgetStatus::default();
        let mut settings = MultiLayerSsao::default();
        start_calibration(&mut status, budget, &mut settings);
        let mut in_flight: Vec<(usize, StageTimeSample)> = Vec::new();
        let mut rungs = Vec::new();
        for frame in 0..frames {
            let rung = status.rung.unwrap();
            in_flight.push((
                frame + 2,
                StageTimeSample {
                    generation: status.rung_changes,
                    gpu_ms: cost(frame, rung),
                },
            ));
            let arrived: Vec<_> = in_flight
                .iter()
                .filter(|(at, _)| *at == frame)
                .map(|(_, sample)| *sample)
                .collect();
            in_flight.retain(|(at, _)| *at > frame);
            step(&mut status, budget, budget.gpu_ms, &arrived, &mut settings);
            assert!(budget.ladder[status.rung.unwrap()].is_applied_to(&settings));
            rungs.push(status.rung.unwrap());
        }
        (status, rungs)
    }

    /// Rung times of a GPU where each rung costs twice the one below: 1, 2, 4, 8, 16 ms,
    /// with ±5 % of deterministic noise.
    fn doubling(frame: usize, rung: usize, load: f32) -> f32 {
        let noise = 1.0 + 0.05 * ((frame * 7919 % 13) as f32 / 6.0 - 1.0);
        load * (1 << rung) as f32 * noise
    }

    #[test]
    fn calibration_settles_on_the_most_accurate_rung_that_fits_and_stays() {
        // 5 ms lies between rung 2 (4 ms, up to 4.2 with noise) and rung 3 (8 ms).
        let budget = SsaoBudget::new(5.0);
        let (status, rungs) = simulate(&budget, 300, |frame, rung| doubling(frame, rung, 1.0));
        assert_eq!(status.phase(), BudgetPhase::Settled);
        assert_eq!(status.rung(), Some(2));
        // Calibration: 5 rungs × (settle + calibration + 2 frames late) frames at most.
        let calibration = 5 * (SsaoBudget::SETTLE_FRAMES + SsaoBudget::CALIBRATION_FRAMES + 2);
        assert!(rungs[calibration..].iter().all(|&r| r == 2), "{rungs:?}");
        // 4.2 ms × 2 (the measured ratio) exceeds 0.85 × 5: no step up is tried.
        assert_eq!(
            status.rung_changes(),
            6,
            "5 calibration steps and the choice"
        );
    }

    /// A load 3 times heavier for frames 200 to 399 (a larger window), then as before.
    fn threefold_from_200_to_400(frame: usize) -> f32 {
        if (200..400).contains(&frame) {
            3.0
        } else {
            1.0
        }
    }

    #[test]
    fn a_heavier_load_moves_down_and_a_lighter_one_back_up() {
        let budget = SsaoBudget::new(5.0);
        // Frames 200 to 399 are 3 times slower (a larger window), then the load returns.
        // (Both phases are shorter than the probe interval, which starts again at each
        // change of rung.)
        let (_, rungs) = simulate(&budget, 600, |frame, rung| {
            doubling(frame, rung, threefold_from_200_to_400(frame))
        });
        assert_eq!(rungs[199], 2);
        // Under 3× load rung 0 takes 3 ms and rung 1 6 ms: only rung 0 fits. The window
        // under way at frame 300 may step to rung 1 only (its median half light), the next
        // one down to rung 0.
        let per_step = SsaoBudget::WINDOW_FRAMES + SsaoBudget::SETTLE_FRAMES + 2;
        let bound = 200 + SsaoBudget::WINDOW_FRAMES + 2 + per_step;
        assert!(
            rungs[bound..400].iter().all(|&r| r == 0),
            "{:?}",
            &rungs[200..400]
        );
        // Back to 1×: rung 0's 1 ms predicts 2 ms for rung 1 and 4 ms for rung 2, each
        // within 0.85 × 5. The window under way at frame 400 may still hold heavy
        // frames; then one rung per window, after its settle frames and latency.
        let bound = 400 + SsaoBudget::WINDOW_FRAMES + 2 + 2 * per_step;
        assert!(
            rungs[bound..].iter().all(|&r| r == 2),
            "{:?}",
            &rungs[400..]
        );
    }

    /// Rungs whose time does not scale alike with the load: a fixed 1 ms, plus a part that
    /// does. A ratio measured under 3× the load understates the light load's headroom.
    #[test]
    fn a_ratio_measured_under_another_load_is_measured_again() {
        let budget = SsaoBudget::new(6.0);
        let per_load = [0.5, 1.5, 3.5, 7.5, 15.5];
        let (_, rungs) = simulate(&budget, 600, |frame, rung| {
            1.0 + per_load[rung] * threefold_from_200_to_400(frame)
        });
        // 1×: 1.5, 2.5, 4.5, 8.5, 16.5 ms; 3×: 2.5, 5.5, 11.5, … ms.
        assert_eq!(rungs[199], 2);
        assert_eq!(rungs[399], 1, "{:?}", &rungs[200..400]);
        // Rung 1's 2.5 ms times the ratio measured under 3× (11.5 / 5.5) predicts 5.2 ms,
        // over 0.85 × 6; the ratio is stale (2.5 against 5.5 ms), so rung 2 is tried,
        // and fits.
        assert!(rungs[500..].iter().all(|&r| r == 2), "{:?}", &rungs[400..]);
    }

    /// A ratio is found stale only in STALE_WINDOWS windows in a row: a burst of fast
    /// frames too short to fill two windows' majorities leaves the camera where it is,
    /// while a longer one measures the ratio again (a step up, over budget, and back).
    #[test]
    fn one_fast_window_does_not_find_a_ratio_stale() {
        let budget = SsaoBudget::with_ladder(6.0, SsaoBudget::LADDER[..2].to_vec());
        // Rung 0 takes 4 ms, 2 ms in a burst (under 4 / STALE_FACTOR, the time its ratio
        // was measured at); rung 1 takes 12 ms, never within the budget.
        let run = |burst: std::ops::Range<usize>| {
            simulate(&budget, 250, |frame, rung| match rung {
                0 if burst.contains(&frame) => 2.0,
                0 => 4.0,
                _ => 12.0,
            })
            .1
        };
        // 12 fast frames: a window's median (of 16) is fast with 9 of them, so at most one
        // window is. The check ends before the first probe (PROBE_WINDOWS windows).
        let rungs = run(100..112);
        assert!(rungs[40..].iter().all(|&r| r == 0), "{:?}", &rungs[40..]);
        // 48 fast frames fill at least two windows in a row.
        let rungs = run(100..148);
        assert!(rungs[100..200].contains(&1), "{:?}", &rungs[100..200]);
        assert_eq!(rungs[249], 0);
    }

    /// A load that slows the upper rung fourfold and the lower one by less than the stale
    /// factor: the ratio measured under it stays believed, and only the periodic try
    /// brings the camera back up; a steady load that keeps the rung above over budget is
    /// tried at doubling intervals.
    #[test]
    fn a_stale_prediction_is_tried_after_the_probe_interval() {
        let budget = SsaoBudget::with_ladder(6.0, SsaoBudget::LADDER[..2].to_vec());
        // The load lasts less than the interval, so the first try comes after it.
        let heavy = |frame: usize| (300..500).contains(&frame);
        let (_, rungs) = simulate(&budget, 3000, |frame, rung| match (rung, heavy(frame)) {
            (0, false) => 2.0,
            (0, true) => 2.8,
            (_, false) => 5.0,
            (_, true) => 20.0,
        });
        assert_eq!(rungs[299], 1);
        assert_eq!(rungs[499], 0);
        // Rung 0's 2 ms times the ratio measured under the load (20 / 2.8) predicts 14 ms;
        // 2.8 is under 1.5 × 2, so the ratio is not stale, and only the try brings rung 1
        // back: PROBE_WINDOWS windows after the step down (the window under way at frame
        // 300, the next, and their settle frames and latency).
        let per_window = SsaoBudget::WINDOW_FRAMES;
        let bound = 300 + (SsaoBudget::PROBE_WINDOWS as usize + 4) * per_window;
        assert!(
            rungs[bound..].iter().all(|&r| r == 1),
            "{:?}",
            &rungs[500..bound + 50]
        );

        // Under a steady load where rung 1 never fits, the tries double their interval.
        let (status, rungs) = simulate(&budget, 3000, |_, rung| [2.0, 20.0][rung]);
        let tries = rungs.windows(2).filter(|pair| pair == &[0, 1]).count();
        // Calibration's step, then tries after 16, 32 and 64 windows (of 16 frames and
        // the try's own window): 3 tries in 3000 frames, the next after 128 windows.
        assert_eq!(tries, 1 + 3, "{} rung changes", status.rung_changes());
    }

    #[test]
    fn a_budget_under_the_cheapest_rung_keeps_the_cheapest() {
        let budget = SsaoBudget::new(0.5);
        let (status, _) = simulate(&budget, 200, |frame, rung| doubling(frame, rung, 1.0));
        assert_eq!(status.rung(), Some(0));
        let budget = SsaoBudget::new(100.0);
        let (status, _) = simulate(&budget, 200, |frame, rung| doubling(frame, rung, 1.0));
        assert_eq!(status.rung(), Some(4));
    }

    /// The controller writes the first rung's knobs when the budget is added, keeps the
    /// user's other fields, and removing the budget puts the user's knobs back.
    #[test]
    fn removing_the_budget_puts_the_knobs_back() {
        use bevy::ecs::system::RunSystemOnce;
        let mut world = World::new();
        world.insert_resource(StageTimingSupport { timestamps: true });
        world.insert_resource(MeasuredStageTimes::default());
        let mine = MultiLayerSsao {
            radius: 3.0,
            ..MultiLayerSsao::QUALITY
        };
        let camera = world.spawn((mine.clone(), SsaoBudget::new(1.0))).id();
        world.run_system_once(run_budgets).unwrap();
        let calibrating = world.get::<MultiLayerSsao>(camera).unwrap().clone();
        assert!(SsaoBudget::LADDER[0].is_applied_to(&calibrating));
        assert_eq!(calibrating.radius, 3.0);
        let status = world.get::<SsaoBudgetStatus>(camera).unwrap();
        assert_eq!(status.phase(), BudgetPhase::Calibrating);
        assert_eq!(status.rung(), Some(0));
        world.entity_mut(camera).remove::<SsaoBudget>();
        assert_eq!(world.get::<MultiLayerSsao>(camera), Some(&mine));
    }

    /// Without timestamps the settings stay as they are.
    #[test]
    fn without_timestamps_the_settings_stay() {
        use bevy::ecs::system::RunSystemOnce;
        let mut world = World::new();
        world.insert_resource(StageTimingSupport { timestamps: false });
        let camera = world
            .spawn((MultiLayerSsao::QUALITY, SsaoBudget::new(1.0)))
            .id();
        for _ in 0..3 {
            world.run_system_once(run_budgets).unwrap();
        }
        assert_eq!(
            world.get::<MultiLayerSsao>(camera),
            Some(&MultiLayerSsao::QUALITY)
        );
        let status = world.get::<SsaoBudgetStatus>(camera).unwrap();
        assert_eq!(status.phase(), BudgetPhase::Unmeasured);
    }

    #[test]
    fn a_rung_keeps_the_fields_outside_its_knobs() {
        let mut camera = MultiLayerSsao {
            radius: 2.0,
            intensity: 1.5,
            max_footprint: Some(0.1),
            ..MultiLayerSsao::default()
        };
        camera.layers.separation = 0.2;
        camera.blur.sharpness = 10.0;
        SsaoBudget::LADDER[4].apply_to(&mut camera);
        assert_eq!(camera.radius, 2.0);
        assert_eq!(camera.intensity, 1.5);
        assert_eq!(camera.max_footprint, Some(0.1));
        assert_eq!(camera.layers.separation, 0.2);
        assert_eq!(camera.blur.sharpness, 10.0);
        assert_eq!(
            camera.temporal_frames,
            MultiLayerSsao::TEMPORAL.temporal_frames
        );
        assert_eq!(camera.layers.count, 3);
    }
}
