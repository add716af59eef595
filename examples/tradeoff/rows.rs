//! The metrics rows: one [`Row`] per scene, configuration and reference, what each says
//! about its configuration, its GPU times and its accuracy, and their lines in
//! `tradeoff.csv`, whose columns the tests and earlier readers rely on.

use std::path::Path;

use bevy::math::UVec2;
use bevy_multilayer_ssao::{
    diagnostics,
    reference::{Estimator, metrics},
};

/// The `ao_estimator` column of Bevy's SSAO rows.
pub(crate) const BEVY_AO_ESTIMATOR: &str = "bevy";

/// One row of the CSV.
pub(crate) struct Row {
    pub(crate) scene: String,
    pub(crate) config: String,
    pub(crate) method: &'static str,
    pub(crate) directions: Option<u32>,
    pub(crate) steps: Option<u32>,
    /// Our `max_footprint`, when clamped.
    pub(crate) footprint: Option<f32>,
    /// `full`, `half` or `dual` (Bevy's SSAO: `full`).
    pub(crate) resolution: &'static str,
    /// The dual-resolution threshold.
    pub(crate) threshold: Option<f32>,
    /// The refined fraction reported by the diagnostic (dual resolution).
    pub(crate) refined_fraction: Option<f64>,
    /// The layers in use at the end of the measurement, for the automatic layer count
    /// (`diagnostics::LAYERS_IN_USE`).
    pub(crate) layers_in_use: Option<f64>,
    /// GPU time of each of our stages ([`diagnostics::AO_SPANS`]), where it ran.
    pub(crate) stage_ms: Vec<Option<f64>>,
    /// GPU time of Bevy's depth prepass in the same frames.
    pub(crate) prepass_ms: Option<f64>,
    /// Depth texels our stages read per viewport pixel per frame, counted on the GPU
    /// (`TexelReadCountPlugin`) in frames of their own.
    pub(crate) fetches_per_pixel: Option<f64>,
    /// Depth layers (Bevy's SSAO: 1).
    pub(crate) layers: u32,
    /// `0`, `auto` or a pixel count.
    pub(crate) border: String,
    pub(crate) radius: f32,
    pub(crate) size: UVec2,
    pub(crate) gpu_ms: Option<f64>,
    pub(crate) metrics: metrics::Metrics,
    /// The reference the metrics are against.
    pub(crate) estimator: Estimator,
    /// Our [`OcclusionEstimator::name`], or [`BEVY_AO_ESTIMATOR`].
    pub(crate) ao_estimator: &'static str,
    /// A budget row's budget and what the budget chose and measured.
    pub(crate) budget: Option<BudgetChoice>,
}

/// What an `SsaoBudget` chose on a budget row.
#[derive(Clone)]
pub(crate) struct BudgetChoice {
    /// The budget, ms.
    pub(crate) budget_ms: f64,
    /// The rung it was on when the row was measured.
    pub(crate) rung: String,
    /// The last median its own timer (per-stage timestamps) measured on that rung, ms.
    pub(crate) own_ms: Option<f64>,
    /// Each rung's last median by the budget's own timestamps (its calibration, unless
    /// a later window measured the rung again), `name ms` joined by ` · `.
    pub(crate) rungs_ms: String,
}

/// The stages that capture the depth layers: the reach bounds, the peel (or the single
/// pass) and the automatic count.
const CAPTURE_SPANS: [&str; 3] = [
    diagnostics::REACH_SPAN,
    diagnostics::PEEL_SPAN,
    diagnostics::LAYER_COUNT_SPAN,
];

impl Row {
    /// GPU time of the layers' capture: the stages of [`CAPTURE_SPANS`] that ran (`None`
    /// where none did: one layer without a border, or Bevy's SSAO).
    pub(crate) fn capture_ms(&self) -> Option<f64> {
        diagnostics::AO_SPANS
            .iter()
            .zip(&self.stage_ms)
            .filter(|(span, _)| CAPTURE_SPANS.contains(span))
            .filter_map(|(_, ms)| *ms)
            .reduce(|a, b| a + b)
    }
}

const CSV_HEADER: &str = "scene,config,method,layers,resolution,threshold,footprint,border,directions,steps,radius,width,height,gpu_ms,rmse,bias,ssim,p95,rmse_halo,rmse_border,rmse_hidden,refined_fraction,estimator,device,ao_estimator,capture_ms,prepass_ms,fetches_per_pixel,budget_ms,budget_rung,budget_own_ms";

fn opt<T: std::fmt::Display>(value: Option<T>) -> String {
    value.map_or_else(String::new, |v| v.to_string())
}

fn csv_line(row: &Row, device: &str) -> String {
    let m = &row.metrics;
    let f = |v: f32| format!("{v:.5}");
    [
        row.scene.clone(),
        row.config.clone(),
        row.method.into(),
        row.layers.to_string(),
        row.resolution.into(),
        opt(row.threshold),
        opt(row.footprint),
        row.border.clone(),
        opt(row.directions),
        opt(row.steps),
        format!("{}", row.radius),
        row.size.x.to_string(),
        row.size.y.to_string(),
        row.gpu_ms.map_or_else(String::new, |g| format!("{g:.3}")),
        f(m.rmse),
        f(m.bias),
        f(m.ssim),
        f(m.p95),
        opt(m.rmse_halo.map(f)),
        opt(m.rmse_border.map(f)),
        opt(m.rmse_hidden.map(f)),
        opt(row.refined_fraction.map(|r| format!("{r:.5}"))),
        row.estimator.name().into(),
        format!("\"{}\"", device.replace('"', "'")),
        // From here on appended, so that the earlier columns keep their positions.
        row.ao_estimator.into(),
        row.capture_ms()
            .map_or_else(String::new, |g| format!("{g:.3}")),
        row.prepass_ms
            .map_or_else(String::new, |g| format!("{g:.3}")),
        row.fetches_per_pixel
            .map_or_else(String::new, |n| format!("{n:.2}")),
        opt(row.budget.as_ref().map(|b| format!("{:.3}", b.budget_ms))),
        opt(row.budget.as_ref().map(|b| b.rung.clone())),
        opt(row
            .budget
            .as_ref()
            .and_then(|b| b.own_ms)
            .map(|ms| format!("{ms:.3}"))),
    ]
    .join(",")
}

/// Writes `tradeoff.csv` at `path`: the header, then one line per row.
pub(crate) fn write_csv(path: &Path, rows: &[Row], device: &str) {
    let mut csv = String::from(CSV_HEADER);
    csv.push('\n');
    for row in rows {
        csv.push_str(&csv_line(row, device));
        csv.push('\n');
    }
    std::fs::write(path, csv).expect("cannot write tradeoff.csv");
}
