//! The report and the plot: `report.md` (every row against the cosine-weighted reference,
//! then the stage times and the dual-resolution cost model, the depth layers, the lowest
//! RMSE within `balanced`'s GPU time, the occlusion estimators and the cosine horizon's
//! tuning, and each scene's strip) and `pareto.png` (error against GPU time per scene),
//! both from the rows the runner measured.

use std::fmt::Write as _;

use bevy::math::UVec2;
use bevy_multilayer_ssao::{
    MultiLayerSsao, OcclusionEstimator, diagnostics,
    reference::{Estimator, images},
};
use plotters::prelude::*;

use crate::{
    args::Args,
    configs::{
        BALANCED, BEVY_HIGH, COSINE_TUNING_ANGLE_BIASES, COSINE_TUNING_FALLOFFS, FULL, Group, HALF,
        KEEP_PREFIX, QUALITY, QUALITY_L1, Role, TEMPORAL_PRESET, TEMPORAL_STILL_FRAMES,
        cosine_tuning_name, estimator_config_name, in_group, role_of, same_estimator,
        temporal_name,
    },
    rows::{BEVY_AO_ESTIMATOR, Row},
    runner::{BEVY_SSAO_RADIUS, MEASURED_FRAMES, Strip, WARMUP_FRAMES, write_or_warn},
    temporal::{
        BALANCED_TEMPORAL, FLICKER_FRAMES, PATH_FRAMES, PATH_STEP, TEMPORAL_FRAMES, TemporalResults,
    },
};

/// Writes `report.md` in the output directory: the table of every row against the
/// cosine-weighted reference, the other tables, the Pareto plot and each scene's strip.
pub(crate) fn write_report(
    args: &Args,
    device: &str,
    rows: &[Row],
    strips: &[Strip],
    temporal: &TemporalResults,
) {
    let mut md = String::new();
    let date = std::process::Command::new("date")
        .arg("+%Y-%m-%d")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .unwrap_or_default();
    let _ = writeln!(md, "# Trade-off report\n");
    let _ = writeln!(
        md,
        "Device: **{device}**. Date: {}. Size {}×{}, reference {} rays per pixel.\n",
        date.trim(),
        args.size.x,
        args.size.y,
        args.spp
    );
    let _ = writeln!(
        md,
        "Metrics against the cosine-weighted reference (rows for the HBAO-definition reference are in `tradeoff.csv`). \
         GPU time: median over {MEASURED_FRAMES} frames after {WARMUP_FRAMES} warm-up frames, summed over our AO stages \
         (`render/multilayer_ssao_*/elapsed_gpu`) or Bevy's `render/ssao/elapsed_gpu`. Bevy 0.19.1's SSAO radius is fixed \
         at {BEVY_SSAO_RADIUS} world units; the built-in scenes use that radius for our AO and the reference too. \
         Bias > 0 means too dark. Texels/px: the depth texels our stages read per viewport pixel per frame, counted on \
         the GPU in frames of their own (`TexelReadCountPlugin`), a cost that carries to any GPU.\n"
    );
    let _ = writeln!(
        md,
        "| scene | config | method | directions×steps | GPU ms | texels/px | RMSE | bias | SSIM | p95 | RMSE halo | RMSE border | RMSE hidden |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let f = |v: Option<f32>| v.map_or_else(|| "–".into(), |v| format!("{v:.4}"));
    for row in rows.iter().filter(|r| r.estimator == Estimator::Cosine) {
        let m = &row.metrics;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {:.4} | {:+.4} | {:.3} | {:.4} | {} | {} | {} |",
            row.scene,
            row.config,
            row.method,
            match (row.directions, row.steps) {
                (Some(d), Some(s)) => format!("{d}×{s}"),
                _ => "–".into(),
            },
            row.gpu_ms.map_or_else(|| "–".into(), |g| format!("{g:.2}")),
            row.fetches_per_pixel
                .map_or_else(|| "–".into(), |n| format!("{n:.1}")),
            m.rmse,
            m.bias,
            m.ssim,
            m.p95,
            f(m.rmse_halo),
            f(m.rmse_border),
            f(m.rmse_hidden)
        );
    }
    write_stage_tables(&mut md, rows);
    write_layer_table(&mut md, rows);
    write_capture_table(&mut md, rows);
    write_skip_table(&mut md, rows);
    write_budget_table(&mut md, rows);
    write_gpu_budget_table(&mut md, rows);
    write_estimator_table(&mut md, rows);
    write_cosine_tuning_table(&mut md, rows);
    write_temporal_tables(&mut md, rows, temporal);
    write_temporal_preset_table(&mut md, rows);
    write_msaa_table(&mut md, rows);
    let _ = writeln!(md, "\n![Pareto plot](pareto.png)\n");
    for strip in strips {
        let relative = strip
            .path
            .strip_prefix(&args.out)
            .unwrap_or(&strip.path)
            .display()
            .to_string();
        let _ = writeln!(
            md,
            "**{}**: no AO, Bevy SSAO High, ours (balanced), reference (cosine), error of ours (red = too dark, blue = too bright)\n\n![{}]({relative})\n",
            strip.scene, strip.scene
        );
    }
    std::fs::write(args.out.join("report.md"), md).expect("cannot write report.md");
}

/// Each of our configurations' stage times, and the dual-resolution cost model: Dual's
/// time against Half's plus the refined fraction of Full's.
fn write_stage_tables(md: &mut String, rows: &[Row]) {
    let ours = our_cosine_rows(rows);
    let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
    let _ = writeln!(md, "\n## Stage times (GPU ms)\n");
    let _ = writeln!(
        md,
        "| scene | config | {} | total | refined |",
        diagnostics::AO_SPANS
            .map(|s| s.trim_start_matches("multilayer_ssao_"))
            .join(" | ")
    );
    let _ = writeln!(md, "|{}", "---|".repeat(diagnostics::AO_SPANS.len() + 4));
    for row in &ours {
        let stages: Vec<String> = row.stage_ms.iter().map(|v| ms(*v)).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            row.scene,
            row.config,
            stages.join(" | "),
            ms(row.gpu_ms),
            row.refined_fraction
                .map_or_else(|| "–".into(), |f| format!("{:.1} %", f * 100.0))
        );
    }
    let find = |scene: &str, config: &str| {
        ours.iter()
            .find(|r| r.scene == scene && r.config == config)
            .copied()
    };
    let _ = writeln!(md, "\n## Dual-resolution cost model\n");
    let _ = writeln!(
        md,
        "Dual at threshold 0.1 (3×3) against Half + refined fraction × Full: the difference is what classification, \
         compaction and the indirect dispatch cost on top.\n"
    );
    let _ = writeln!(
        md,
        "| scene | Full ms | Half ms | Dual ms | refined | Half + f × Full | Dual − model |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    let mut scenes: Vec<&str> = ours.iter().map(|r| r.scene.as_str()).collect();
    scenes.dedup();
    for scene in scenes {
        let (Some(full), Some(half), Some(dual)) = (
            find(scene, FULL),
            find(scene, HALF),
            find(scene, "dual_t0.1"),
        ) else {
            continue;
        };
        let (Some(tf), Some(th), Some(td), Some(f)) =
            (full.gpu_ms, half.gpu_ms, dual.gpu_ms, dual.refined_fraction)
        else {
            continue;
        };
        let model = th + f * tf;
        let _ = writeln!(
            md,
            "| {scene} | {tf:.2} | {th:.2} | {td:.2} | {:.1} % | {model:.2} | {:+.2} |",
            f * 100.0,
            td - model
        );
    }
}

/// Depth layers and the border: accuracy per band, the peel stage's time, and each
/// layer's cost against Bevy's depth prepass.
fn write_layer_table(md: &mut String, rows: &[Row]) {
    let layered: Vec<&Row> = rows
        .iter()
        .filter(|r| r.estimator == Estimator::Cosine && r.method == "mlssao")
        // The group, and `quality` to compare `quality_l1` with.
        .filter(|r| in_group(&r.config, Group::Layers) || r.config == QUALITY)
        .collect();
    if layered.iter().all(|r| r.config == BALANCED) {
        return;
    }
    let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
    let f = |v: Option<f32>| v.map_or_else(|| "–".into(), |v| format!("{v:.4}"));
    let _ = writeln!(md, "\n## Depth layers and border\n");
    let _ = writeln!(
        md,
        "The default preset's samples with the `VisibilityBitmask` estimator (the default estimator reads only the first \
         layer: its rows are `cosine_horizon_lN` in the estimator table) and N layers, without a border and with \
         `border = Auto`. `peel` is the layers' capture's GPU time (the reach bounds, the peel and the automatic count), \
         `prepass` Bevy's depth prepass in the same frames; `peel / layer` is the capture's time per layer as a multiple \
         of the prepass.\n"
    );
    let _ = writeln!(
        md,
        "| scene | config | layers | border | GPU ms | peel ms | prepass ms | peel / layer | RMSE | RMSE halo | RMSE border | RMSE hidden |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for row in layered {
        let peel = row.capture_ms();
        let per_layer = match (peel, row.prepass_ms) {
            (Some(peel), Some(prepass)) if prepass > 0.0 => {
                format!("{:.2}", peel / row.layers as f64 / prepass)
            }
            _ => "–".into(),
        };
        let m = &row.metrics;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {per_layer} | {:.4} | {} | {} | {} |",
            row.scene,
            row.config,
            row.layers,
            row.border,
            ms(row.gpu_ms),
            ms(peel),
            ms(row.prepass_ms),
            m.rmse,
            f(m.rmse_halo),
            f(m.rmse_border),
            f(m.rmse_hidden),
        );
    }
}

/// Per scene and layer row, the layers peeled (`lN`) beside the same layers captured in one
/// pass (`sp_lN`): the capture stage's time, the whole AO's time as a multiple of
/// `balanced`'s (one layer, no capture), and the RMSE of both.
fn write_capture_table(md: &mut String, rows: &[Row]) {
    let ours = our_cosine_rows(rows);
    let pairs = prefixed_pairs(&ours, "sp_");
    if pairs.is_empty() {
        return;
    }
    let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
    let _ = writeln!(md, "\n## Layer capture: peeled and single-pass\n");
    let _ = writeln!(
        md,
        "`lN` peels its N layers (one geometry pass per layer), `sp_lN` captures the same layers in one pass. `capture ms` is \
         the peel stage's GPU time (either capture), `× balanced` the whole AO's GPU time over `balanced`'s (one layer, no \
         border, no capture) in the same run. `auto_l8` and `sp_auto_l8` count their layers automatically, up to the 8 in \
         the `layers` column.\n"
    );
    let _ = writeln!(
        md,
        "| scene | layers | border | peeled capture ms | single-pass capture ms | single / peeled | peeled × balanced | single-pass × balanced | peeled RMSE | single-pass RMSE | ΔRMSE |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
    for (peeled, single) in pairs {
        let balanced = find_row(&ours, &single.scene, BALANCED).and_then(|r| r.gpu_ms);
        let times = |r: &Row| {
            let total = r.gpu_ms.zip(balanced).map(|(t, b)| t / b);
            (r.capture_ms(), total)
        };
        let (peeled_capture, peeled_total) = times(peeled);
        let (single_capture, single_total) = times(single);
        let ratio = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.4} | {:.4} | {:+.4} |",
            single.scene,
            if role_of(&single.config) == Role::AutoCount {
                auto_layers_cell(peeled, single)
            } else {
                single.layers.to_string()
            },
            single.border,
            ms(peeled_capture),
            ms(single_capture),
            ratio_cell(
                single_capture.map(|v| v as f32),
                peeled_capture.map(|v| v as f32)
            ),
            ratio(peeled_total),
            ratio(single_total),
            peeled.metrics.rmse,
            single.metrics.rmse,
            single.metrics.rmse - peeled.metrics.rmse,
        );
    }
}

/// The layers in use of an automatic count's peeled and single-pass rows, out of their
/// maximum.
fn auto_layers_cell(peeled: &Row, single: &Row) -> String {
    let in_use = |r: &Row| {
        r.layers_in_use
            .map_or_else(|| "–".into(), |v| format!("{v:.0}"))
    };
    format!(
        "auto {} / {} of {}",
        in_use(peeled),
        in_use(single),
        single.layers
    )
}

/// Per scene, the rows that skip unreachable surfaces (the default) beside the same rows
/// keeping every surface (`keep_`): the whole AO's GPU time, the capture's, the layers in
/// use of the automatic count, and the RMSE, which the rule must not change.
fn write_skip_table(md: &mut String, rows: &[Row]) {
    let pairs = prefixed_pairs(&our_cosine_rows(rows), KEEP_PREFIX);
    if pairs.is_empty() {
        return;
    }
    let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
    let _ = writeln!(md, "\n## Skipping unreachable surfaces\n");
    let _ = writeln!(
        md,
        "Each row with `skip_unreachable` (the default) beside the same settings keeping every surface (`keep_`). \
         `capture ms` is the peel stage's GPU time, the bounds' passes included; `in use` the automatic count's layers \
         at the end of the measurement.\n"
    );
    let _ = writeln!(
        md,
        "| scene | config | GPU ms skipping / keeping | ratio | capture ms skipping / keeping | in use skipping / keeping | RMSE skipping / keeping | ΔRMSE |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    for (skipped, kept) in pairs {
        let capture = |r: &Row| r.capture_ms();
        let in_use = |r: &Row| {
            r.layers_in_use
                .map_or_else(|| "–".into(), |v| format!("{v:.0}"))
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} / {} | {} | {} / {} | {} / {} | {:.4} / {:.4} | {:+.4} |",
            skipped.scene,
            skipped.config,
            ms(skipped.gpu_ms),
            ms(kept.gpu_ms),
            ratio_cell(
                skipped.gpu_ms.map(|v| v as f32),
                kept.gpu_ms.map(|v| v as f32)
            ),
            ms(capture(skipped)),
            ms(capture(kept)),
            in_use(skipped),
            in_use(kept),
            skipped.metrics.rmse,
            kept.metrics.rmse,
            skipped.metrics.rmse - kept.metrics.rmse,
        );
    }
}

/// Each row under MSAA beside the same settings without: the resolve stage's time, the
/// AO's time and error, and Bevy's prepass, which MSAA makes dearer whatever the AO.
fn write_msaa_table(md: &mut String, rows: &[Row]) {
    let ours = our_cosine_rows(rows);
    let pairs: Vec<(&Row, &Row, u32)> = ours
        .iter()
        .filter_map(|row| {
            let (msaa, base) = crate::configs::msaa_of(&row.config)?;
            Some((find_row(&ours, &row.scene, base)?, *row, msaa.samples()))
        })
        .collect();
    if pairs.is_empty() {
        return;
    }
    let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
    let resolve_ms = |r: &Row| {
        diagnostics::AO_SPANS
            .iter()
            .zip(&r.stage_ms)
            .find(|(span, _)| **span == diagnostics::RESOLVE_SPAN)
            .and_then(|(_, ms)| *ms)
    };
    let _ = writeln!(md, "\n## MSAA\n");
    let _ = writeln!(
        md,
        "Each row on a camera with MSAA beside the same settings without. `resolve ms` is the resolve stage's GPU time \
         (one sample per pixel from the multisampled prepass), counted in the AO's; the prepass is Bevy's, not counted. \
         Both rows' RMSE are against the same reference.\n"
    );
    let _ = writeln!(
        md,
        "| scene | config | samples | resolve ms | AO GPU ms with / without | ratio | prepass ms with / without | RMSE with / without | ΔRMSE |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    for (without, with, samples) in pairs {
        let _ = writeln!(
            md,
            "| {} | {} | {samples} | {} | {} / {} | {} | {} / {} | {:.4} / {:.4} | {:+.4} |",
            with.scene,
            with.config,
            ms(resolve_ms(with)),
            ms(with.gpu_ms),
            ms(without.gpu_ms),
            ratio_cell(
                with.gpu_ms.map(|v| v as f32),
                without.gpu_ms.map(|v| v as f32)
            ),
            ms(with.prepass_ms),
            ms(without.prepass_ms),
            with.metrics.rmse,
            without.metrics.rmse,
            with.metrics.rmse - without.metrics.rmse,
        );
    }
}

/// The temporal preset (`MultiLayerSsao::TEMPORAL`) on a still camera, against its goals:
/// after 16 frames at or below `quality`'s RMSE, after 4 at or below `balanced`'s, at one
/// layer without a border at or below `quality_l1`'s; per frame, without the layers'
/// capture, at most 1.2 × `balanced`'s GPU time, and the capture at most one depth prepass
/// of the same frames.
fn write_temporal_preset_table(md: &mut String, rows: &[Row]) {
    let ours = our_cosine_rows(rows);
    let name = |frames: u32| format!("{TEMPORAL_PRESET}_n{frames}");
    let one_layer = format!("{TEMPORAL_PRESET}_l1_n16");
    let scenes: Vec<String> = scene_names(&ours)
        .into_iter()
        .filter(|scene| find_row(&ours, scene, &name(16)).is_some())
        .collect();
    if scenes.is_empty() {
        return;
    }
    let rmse = |r: Option<&Row>| r.map_or_else(|| "–".into(), |r| format!("{:.4}", r.metrics.rmse));
    let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
    let texels = |r: Option<&Row>| {
        r.and_then(|r| r.fetches_per_pixel)
            .map_or_else(|| "–".into(), |n| format!("{n:.1}"))
    };
    let at_most = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) if a <= b => "yes",
        (Some(_), Some(_)) => "no",
        _ => "–",
    };
    let _ = writeln!(md, "\n## The temporal preset: still camera\n");
    let _ = writeln!(
        md,
        "`MultiLayerSsao::TEMPORAL` read after N frames of a still camera from a reset history (`{TEMPORAL_PRESET}_nN`), \
         and at one layer without a border after 16 (`l1 n16`), beside `balanced`, `quality` and `quality_l1`. `AO ms` \
         is the preset's GPU time per frame without the layers' capture, `capture ms` the capture's (reach bounds, peel, \
         count), `prepass ms` Bevy's depth prepass in the same frames. Goals: n16 ≤ `quality`, n4 ≤ `balanced`, \
         l1 n16 ≤ `quality_l1` (RMSE); AO ms ≤ 1.2 × `balanced`'s GPU ms; capture ≤ 1 prepass; depth texels read per \
         pixel per frame ≤ `balanced`'s.\n"
    );
    let _ = writeln!(
        md,
        "| scene | balanced | quality | quality_l1 | n1 | n4 | n16 | n64 | l1 n16 | n16 ≤ quality | n4 ≤ balanced | l1 ≤ quality_l1 | balanced GPU ms | AO ms | AO / balanced | capture ms | prepass ms | capture / prepass | texels/px balanced / n16 | ≤ balanced |"
    );
    let _ = writeln!(md, "|{}", "---|".repeat(20));
    for scene in &scenes {
        let find = |config: &str| find_row(&ours, scene, config);
        let balanced = find(BALANCED);
        let quality = find(QUALITY);
        let quality_l1 = find(QUALITY_L1);
        let n16 = find(&name(16));
        let value = |r: Option<&Row>| r.map(|r| r.metrics.rmse as f64);
        let capture = n16.and_then(Row::capture_ms);
        let ao_ms = n16
            .and_then(|r| r.gpu_ms)
            .map(|total| total - capture.unwrap_or(0.0));
        let balanced_ms = balanced.and_then(|r| r.gpu_ms);
        let prepass = n16.and_then(|r| r.prepass_ms);
        let cells: Vec<String> = TEMPORAL_STILL_FRAMES
            .iter()
            .map(|&frames| rmse(find(&name(frames))))
            .collect();
        let _ = writeln!(
            md,
            "| {scene} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} |",
            rmse(balanced),
            rmse(quality),
            rmse(quality_l1),
            cells.join(" | "),
            rmse(find(&one_layer)),
            at_most(value(n16), value(quality)),
            at_most(value(find(&name(4))), value(balanced)),
            at_most(value(find(&one_layer)), value(quality_l1)),
            ms(balanced_ms),
            ms(ao_ms),
            ratio_cell(ao_ms.map(|v| v as f32), balanced_ms.map(|v| v as f32)),
            ms(capture),
            ms(prepass),
            ratio_cell(capture.map(|v| v as f32), prepass.map(|v| v as f32)),
            texels(balanced),
            texels(n16),
            at_most(
                n16.and_then(|r| r.fetches_per_pixel),
                balanced.and_then(|r| r.fetches_per_pixel)
            ),
        );
    }
}

/// The temporal measurements: the still-camera rows against `balanced` and `quality_l1`,
/// the camera path frame by frame, and the flicker with TAA's jitter.
fn write_temporal_tables(md: &mut String, rows: &[Row], temporal: &TemporalResults) {
    let ours = our_cosine_rows(rows);
    let still: Vec<String> = TEMPORAL_STILL_FRAMES.map(temporal_name).to_vec();
    let scenes: Vec<String> = scene_names(&ours)
        .into_iter()
        .filter(|scene| {
            still
                .iter()
                .any(|name| find_row(&ours, scene, name).is_some())
        })
        .collect();
    let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
    let rmse = |r: Option<&Row>| r.map_or_else(|| "–".into(), |r| format!("{:.4}", r.metrics.rmse));
    if !scenes.is_empty() {
        let _ = writeln!(md, "\n## Temporal accumulation: still camera\n");
        let _ = writeln!(
            md,
            "`balanced` with `temporal_frames = {TEMPORAL_FRAMES}`, its AO read after N frames of a still camera from a reset \
             history (`temporal_nN`; the first N frames are averaged with equal weights), beside `balanced` (one frame, a \
             static noise pattern) and `quality_l1` (`quality`'s samples on one layer). GPU time is per frame, the temporal \
             stage included. The goal: `temporal_n16` at or below `quality_l1`'s RMSE, at ≤ 1.2× `balanced`'s time.\n"
        );
        let _ = writeln!(
            md,
            "| scene | balanced | {} | quality_l1 | n16 ≤ quality_l1 | GPU ms balanced / temporal | ratio |",
            still.join(" | ")
        );
        let _ = writeln!(
            md,
            "|---|---|{}---|---|---|---|",
            "---|".repeat(still.len())
        );
        for scene in &scenes {
            let balanced = find_row(&ours, scene, BALANCED);
            let quality = find_row(&ours, scene, QUALITY_L1);
            let n16 = find_row(&ours, scene, &temporal_name(16));
            let met = match (n16, quality) {
                (Some(n), Some(q)) if n.metrics.rmse <= q.metrics.rmse => "yes",
                (Some(_), Some(_)) => "no",
                _ => "–",
            };
            let cells: Vec<String> = still
                .iter()
                .map(|name| rmse(find_row(&ours, scene, name)))
                .collect();
            let _ = writeln!(
                md,
                "| {scene} | {} | {} | {} | {met} | {} / {} | {} |",
                rmse(balanced),
                cells.join(" | "),
                rmse(quality),
                ms(balanced.and_then(|r| r.gpu_ms)),
                ms(n16.and_then(|r| r.gpu_ms)),
                ratio_cell(
                    n16.and_then(|r| r.gpu_ms).map(|v| v as f32),
                    balanced.and_then(|r| r.gpu_ms).map(|v| v as f32)
                ),
            );
        }
    }
    for (scene, frames) in &temporal.paths {
        let _ = writeln!(
            md,
            "\n## Temporal accumulation: moving camera through `{scene}`\n"
        );
        let _ = writeln!(
            md,
            "`{scene}`: the eye and its target move sideways together by {PATH_STEP} × their distance per frame, \
             {PATH_FRAMES} frames, after the camera rested at the start; a reference traced per frame. RMSE over the \
             pixels that see geometry, of `balanced` without and with accumulation (`temporal_frames = {TEMPORAL_FRAMES}`) \
             and of the temporal preset (`MultiLayerSsao::TEMPORAL`), and over the pixels each frame disoccludes (whose \
             surface the previous frame did not see at that depth): the ghosting. Goals: accumulated `balanced` never more \
             than 10 % above one frame; the preset at or below one frame of `balanced` after the fourth frame, and within \
             1.25 × it in the disoccluded pixels.\n"
        );
        let _ = writeln!(
            md,
            "| frame | RMSE one frame | RMSE accumulated | ratio | RMSE preset | preset / one frame | disoccluded px | disoccluded RMSE one frame / accumulated / preset | preset / one frame there |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
        let f = |v: Option<f32>| v.map_or_else(|| "–".into(), |v| format!("{v:.4}"));
        for (i, frame) in frames.iter().enumerate() {
            let _ = writeln!(
                md,
                "| {i} | {:.4} | {:.4} | {} | {:.4} | {} | {} | {} / {} / {} | {} |",
                frame.single_rmse,
                frame.accumulated_rmse,
                ratio_cell(Some(frame.accumulated_rmse), Some(frame.single_rmse)),
                frame.preset_rmse,
                ratio_cell(Some(frame.preset_rmse), Some(frame.single_rmse)),
                frame.disoccluded,
                f(frame.single_disoccluded_rmse),
                f(frame.accumulated_disoccluded_rmse),
                f(frame.preset_disoccluded_rmse),
                ratio_cell(frame.preset_disoccluded_rmse, frame.single_disoccluded_rmse),
            );
        }
    }
    if let Some(frames) = &temporal.moving_object {
        write_moving_object(md, frames);
    }
    if !temporal.flicker.is_empty() {
        let _ = writeln!(md, "\n## Flicker with TAA's jitter\n");
        let _ = writeln!(
            md,
            "A still camera with `TemporalJitter` set every frame as Bevy's TAA sets it (Halton (2, 3), 8 points): \
             the mean per-pixel change of the AO between consecutive frames, over {FLICKER_FRAMES} frame pairs and the \
             pixels that see geometry. This is the AO each method hands to the shading, before TAA's own blend of the \
             shaded image.\n"
        );
        let _ = writeln!(
            md,
            "| scene | balanced | balanced, accumulated | temporal preset | Bevy SSAO High |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|");
        let mut scenes: Vec<&str> = temporal.flicker.iter().map(|f| f.scene.as_str()).collect();
        scenes.dedup();
        for scene in scenes {
            let cell = |config: &str| {
                temporal
                    .flicker
                    .iter()
                    .find(|f| f.scene == scene && f.config == config)
                    .map_or_else(|| "–".into(), |f| format!("{:.4}", f.mean_change))
            };
            let _ = writeln!(
                md,
                "| {scene} | {} | {} | {} | {} |",
                cell(BALANCED),
                cell(BALANCED_TEMPORAL),
                cell(TEMPORAL_PRESET),
                cell(BEVY_HIGH)
            );
        }
    }
}

/// Per scene, the most accurate of our rows (any estimator, any settings) that costs no more
/// GPU time than `balanced`: what the default's budget can buy, against the default and
/// Bevy's High.
fn write_budget_table(md: &mut String, rows: &[Row]) {
    let cosine: Vec<&Row> = rows
        .iter()
        .filter(|r| r.estimator == Estimator::Cosine)
        .collect();
    let find = |scene: &str, config: &str| {
        cosine
            .iter()
            .find(|r| r.scene == scene && r.config == config)
            .copied()
    };
    let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
    let f = |v: Option<f32>| v.map_or_else(|| "–".into(), |v| format!("{v:.4}"));
    let mut lines = Vec::new();
    for scene in scene_names(&cosine) {
        let Some(balanced) = find(&scene, BALANCED) else {
            continue;
        };
        let Some(budget) = balanced.gpu_ms else {
            continue;
        };
        let within_budget = cosine.iter().filter(|r| {
            r.scene == scene && r.method == "mlssao" && r.gpu_ms.is_some_and(|t| t <= budget)
        });
        // `balanced` itself is within its budget, so there always is a best row.
        let Some(best) = within_budget.min_by(|a, b| a.metrics.rmse.total_cmp(&b.metrics.rmse))
        else {
            continue;
        };
        let bevy_high = find(&scene, BEVY_HIGH);
        let bevy_rmse = bevy_high.map(|r| r.metrics.rmse);
        lines.push(format!(
            "| {scene} | {budget:.2} | {:.4} | {} | {} | {:.4} | {:+.4} | {} | {} | {} | {} | {} |",
            balanced.metrics.rmse,
            best.config,
            best.ao_estimator,
            best.metrics.rmse,
            best.metrics.bias,
            ms(best.gpu_ms),
            ratio_cell(Some(best.metrics.rmse), Some(balanced.metrics.rmse)),
            f(bevy_rmse),
            ms(bevy_high.and_then(|r| r.gpu_ms)),
            ratio_cell(Some(best.metrics.rmse), bevy_rmse),
        ));
    }
    // With `balanced` the only row of ours, the table would only repeat it.
    if lines.is_empty()
        || cosine
            .iter()
            .all(|r| r.method != "mlssao" || r.config == BALANCED)
    {
        return;
    }
    let _ = writeln!(md, "\n## Lowest RMSE within `balanced`'s GPU time\n");
    let _ = writeln!(
        md,
        "Per scene, the row of ours (any estimator and settings) with the lowest RMSE among those whose GPU time is at \
         most `balanced`'s. GPU times are single runs, so a row close to the budget may fall on either side of it.\n"
    );
    let _ = writeln!(
        md,
        "| scene | `balanced` GPU ms | `balanced` RMSE | best config | estimator | RMSE | bias | GPU ms | RMSE / `balanced` | Bevy High RMSE | Bevy High GPU ms | RMSE / Bevy High |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for line in lines {
        let _ = writeln!(md, "{line}");
    }
}

/// Per scene and budget row ([`crate::configs::BUDGETS`]): the rung the budget settled on,
/// its time and RMSE, against the most accurate other row of ours in the run whose time
/// fits the same budget, and the RMSE the budget gives up to it.
fn write_gpu_budget_table(md: &mut String, rows: &[Row]) {
    let cosine = our_cosine_rows(rows);
    let budget_rows: Vec<&Row> = cosine
        .iter()
        .copied()
        .filter(|r| r.budget.is_some())
        .collect();
    if budget_rows.is_empty() {
        return;
    }
    let _ = writeln!(md, "\n## GPU-time budget (`SsaoBudget`)\n");
    let _ = writeln!(
        md,
        "Per scene, the default preset under `SsaoBudget::new(budget)` over `SsaoBudget::LADDER`, at `fast`'s, \
         `balanced`'s and 3 × `balanced`'s GPU time in this run: the rung it settled on (after its calibration and two \
         windows), its RMSE measured like every row (a temporal rung after 16 still frames), against the row of ours in \
         this run with the lowest RMSE among those whose GPU time is at most the budget. RMSE given up: the budget's \
         RMSE minus that row's (0 where the budget chose it; negative where the budget's rung fit by its own timer \
         where the row did not). `own ms`: the last median the budget's own timer (per-stage timestamps) measured \
         on that rung, what it compares with the budget; `spans ms`: the stages' diagnostics spans in the \
         same frames, which the budget's extra timestamps perturb on a software rasterizer. `rungs (own ms)`: each \
         rung's last median by the budget's timer. GPU times are single runs, so a budget equal to a row's time \
         falls on either side of it.\n"
    );
    let _ = writeln!(
        md,
        "| scene | budget | budget ms | rung | own ms | spans ms | RMSE | best row within the budget | its GPU ms | its RMSE | RMSE given up | rungs (own ms) |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for row in budget_rows {
        let Some(choice) = &row.budget else {
            continue;
        };
        let budget_ms = &choice.budget_ms;
        let best = cosine
            .iter()
            .filter(|r| {
                r.scene == row.scene
                    && r.budget.is_none()
                    && r.gpu_ms.is_some_and(|t| t <= *budget_ms)
            })
            .min_by(|a, b| a.metrics.rmse.total_cmp(&b.metrics.rmse));
        let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
        let _ = writeln!(
            md,
            "| {} | {} | {budget_ms:.2} | {} | {} | {} | {:.4} | {} | {} | {} | {} | {} |",
            row.scene,
            row.config,
            choice.rung,
            ms(choice.own_ms),
            ms(row.gpu_ms),
            row.metrics.rmse,
            best.map_or_else(|| "none".into(), |b| b.config.clone()),
            ms(best.and_then(|b| b.gpu_ms)),
            best.map_or_else(|| "–".into(), |b| format!("{:.4}", b.metrics.rmse)),
            best.map_or_else(
                || "–".into(),
                |b| format!("{:+.4}", row.metrics.rmse - b.metrics.rmse)
            ),
            choice.rungs_ms,
        );
    }
}

/// Per scene, each occlusion estimator at one layer and at three layers with the border:
/// accuracy overall and in the bands the layers are for (occluders hidden behind the first
/// surface, halos), and what the layers cost.
fn write_estimator_table(md: &mut String, rows: &[Row]) {
    let ours = our_cosine_rows(rows);
    let find = |scene: &str, config: &str| find_row(&ours, scene, config);
    let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
    let f = |v: Option<f32>| v.map_or_else(|| "–".into(), |v| format!("{v:.4}"));
    let mut lines = Vec::new();
    let mut shows_other_estimators = false;
    for scene in scene_names(&ours) {
        for estimator in OcclusionEstimator::ALL {
            let one_layer = find(&scene, &estimator_config_name(estimator, 1, ""));
            // Three layers with the border where it ran, else without.
            let three_layers = find(&scene, &estimator_config_name(estimator, 3, "_auto"))
                .or_else(|| find(&scene, &estimator_config_name(estimator, 3, "")));
            for (row, layered) in [(one_layer, false), (three_layers, true)] {
                let Some(row) = row else {
                    continue;
                };
                shows_other_estimators |=
                    !same_estimator(estimator, MultiLayerSsao::BALANCED.estimator);
                let m = &row.metrics;
                let (hidden_ratio, halo_ratio) = match one_layer {
                    Some(one) if layered => (
                        ratio_cell(m.rmse_hidden, one.metrics.rmse_hidden),
                        ratio_cell(m.rmse_halo, one.metrics.rmse_halo),
                    ),
                    _ => ("–".into(), "–".into()),
                };
                lines.push(format!(
                    "| {scene} | {} | {} | {} | {} | {} | {:.4} | {:+.4} | {} | {} | {hidden_ratio} | {halo_ratio} |",
                    estimator.name(),
                    row.config,
                    row.layers,
                    row.border,
                    ms(row.gpu_ms),
                    m.rmse,
                    m.bias,
                    f(m.rmse_hidden),
                    f(m.rmse_halo),
                ));
            }
        }
    }
    // Without the other estimators' rows this is the layer table's again.
    if !shows_other_estimators {
        return;
    }
    let _ = writeln!(md, "\n## Occlusion estimators\n");
    let _ = writeln!(
        md,
        "Each estimator on the default preset's settings, with one layer and no border, and with three layers and \
         `border = Auto`. `hidden` and `halo` are the RMSE in the hidden-occluder and halo bands; the last two columns \
         divide the three-layer row's by the one-layer row's (below 1: the layers help).\n"
    );
    let _ = writeln!(
        md,
        "| scene | estimator | config | layers | border | GPU ms | RMSE | bias | RMSE hidden | RMSE halo | hidden / 1 layer | halo / 1 layer |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for line in lines {
        let _ = writeln!(md, "{line}");
    }
}

/// Per scene, the cosine horizon's RMSE, bias and GPU time at each angle bias and falloff
/// (one layer, no border).
fn write_cosine_tuning_table(md: &mut String, rows: &[Row]) {
    let ours = our_cosine_rows(rows);
    let find = |scene: &str, config: &str| find_row(&ours, scene, config);
    let mut lines = Vec::new();
    for scene in scene_names(&ours) {
        for degrees in COSINE_TUNING_ANGLE_BIASES {
            let cells: Vec<Option<&Row>> = COSINE_TUNING_FALLOFFS
                .into_iter()
                .map(|falloff| find(&scene, &cosine_tuning_name(degrees, falloff)))
                .collect();
            if cells.iter().all(Option::is_none) {
                continue;
            }
            let cells: Vec<String> = cells
                .into_iter()
                .map(|row| {
                    row.map_or_else(
                        || "–".into(),
                        |r| {
                            format!(
                                "{:.4} / {:+.4} / {}",
                                r.metrics.rmse,
                                r.metrics.bias,
                                r.gpu_ms.map_or_else(|| "–".into(), |g| format!("{g:.2}"))
                            )
                        },
                    )
                })
                .collect();
            lines.push(format!("| {scene} | {degrees}° | {} |", cells.join(" | ")));
        }
    }
    if lines.is_empty() {
        return;
    }
    let _ = writeln!(md, "\n## Cosine horizon: angle bias and falloff\n");
    let _ = writeln!(
        md,
        "`cosine_horizon_b<degrees>_f<falloff>`: one layer, no border, otherwise the default preset (whose \
         cosine horizon has 0° and falloff 0: its row is `b0_f0`). Each cell: RMSE / bias / GPU ms.\n"
    );
    let _ = writeln!(
        md,
        "| scene | angle bias | {} |",
        COSINE_TUNING_FALLOFFS
            .map(|f| format!("falloff {f}"))
            .join(" | ")
    );
    let _ = writeln!(
        md,
        "|---|---|{}",
        "---|".repeat(COSINE_TUNING_FALLOFFS.len())
    );
    for line in lines {
        let _ = writeln!(md, "{line}");
    }
}

/// Our rows, measured against the cosine-weighted reference.
fn our_cosine_rows(rows: &[Row]) -> Vec<&Row> {
    rows.iter()
        .filter(|r| r.estimator == Estimator::Cosine && r.method == "mlssao")
        .collect()
}

/// Each row of `rows` named `prefix` + the name of another row of its scene, after that
/// row: (the other row, the prefixed one).
fn prefixed_pairs<'a>(rows: &[&'a Row], prefix: &str) -> Vec<(&'a Row, &'a Row)> {
    rows.iter()
        .filter_map(|row| {
            let base = row.config.strip_prefix(prefix)?;
            Some((find_row(rows, &row.scene, base)?, *row))
        })
        .collect()
}

/// The row of `config` on `scene` among `rows`.
fn find_row<'a>(rows: &[&'a Row], scene: &str, config: &str) -> Option<&'a Row> {
    rows.iter()
        .find(|r| r.scene == scene && r.config == config)
        .copied()
}

/// The scenes of `rows`, in the order they ran.
fn scene_names(rows: &[&Row]) -> Vec<String> {
    let mut scenes: Vec<String> = Vec::new();
    for row in rows {
        if !scenes.contains(&row.scene) {
            scenes.push(row.scene.clone());
        }
    }
    scenes
}

/// `numerator / denominator` to two decimals, or a dash where either is missing or the
/// denominator is not positive.
fn ratio_cell(numerator: Option<f32>, denominator: Option<f32>) -> String {
    match (numerator, denominator) {
        (Some(n), Some(d)) if d > 0.0 => format!("{:.2}", n / d),
        _ => "–".into(),
    }
}

/// Error against GPU time, one panel per scene, with the Pareto front over all methods and
/// one colour per occlusion estimator (Bevy's SSAO in red).
pub(crate) fn plot_pareto(path: &std::path::Path, rows: &[Row]) {
    let _ = plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        bevy::text::DEFAULT_FONT_DATA,
    );
    let mut scenes: Vec<&str> = rows.iter().map(|r| r.scene.as_str()).collect();
    scenes.dedup();
    let palette: [(&str, RGBColor); 5] = [
        (OcclusionEstimator::HORIZON.name(), BLUE),
        (
            OcclusionEstimator::COSINE_HORIZON.name(),
            RGBColor(0, 150, 0),
        ),
        (
            OcclusionEstimator::VISIBILITY_BITMASK.name(),
            RGBColor(190, 0, 190),
        ),
        (
            OcclusionEstimator::RAY_MARCHED.name(),
            RGBColor(230, 130, 0),
        ),
        (BEVY_AO_ESTIMATOR, RED),
    ];
    let panel = (520u32, 380u32);
    let columns = scenes.len().clamp(1, 3) as u32;
    let rows_of_panels = (scenes.len() as u32).div_ceil(columns).max(1);
    let size = (panel.0 * columns, panel.1 * rows_of_panels);
    let mut buffer = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
        root.fill(&WHITE).ok();
        let areas = root.split_evenly((rows_of_panels as usize, columns as usize));
        for (scene, area) in scenes.iter().zip(areas) {
            let points: Vec<(f64, f64, &str, &str)> = rows
                .iter()
                .filter(|r| r.scene == *scene && r.estimator == Estimator::Cosine)
                .filter_map(|r| {
                    Some((
                        r.gpu_ms?,
                        r.metrics.rmse as f64,
                        r.ao_estimator,
                        r.config.as_str(),
                    ))
                })
                .collect();
            if points.is_empty() {
                continue;
            }
            let max_x = points.iter().map(|p| p.0).fold(0.0, f64::max) * 1.1 + 1e-3;
            let max_y = points.iter().map(|p| p.1).fold(0.0, f64::max) * 1.15 + 1e-3;
            let Ok(mut chart) = ChartBuilder::on(&area)
                .caption(*scene, ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(32)
                .y_label_area_size(48)
                .build_cartesian_2d(0.0..max_x, 0.0..max_y)
            else {
                continue;
            };
            chart
                .configure_mesh()
                .x_desc("GPU time (ms)")
                .y_desc("RMSE vs reference")
                .label_style(("sans-serif", 12))
                .draw()
                .ok();
            // Pareto front: sorted by time, keep points that lower the error.
            let mut sorted = points.clone();
            sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut front = Vec::new();
            let mut best = f64::MAX;
            for p in &sorted {
                if p.1 < best {
                    best = p.1;
                    front.push((p.0, p.1));
                }
            }
            chart
                .draw_series(LineSeries::new(front, BLACK.stroke_width(1)))
                .ok();
            let mut estimators_drawn = 0;
            for (ao_estimator, color) in palette {
                let group: Vec<(f64, f64)> = points
                    .iter()
                    .filter(|p| p.2 == ao_estimator)
                    .map(|p| (p.0, p.1))
                    .collect();
                if group.is_empty() {
                    continue;
                }
                estimators_drawn += 1;
                if let Ok(series) = chart.draw_series(
                    group
                        .into_iter()
                        .map(|point| Circle::new(point, 4, color.filled())),
                ) {
                    series
                        .label(ao_estimator)
                        .legend(move |(x, y)| Circle::new((x, y), 4, color.filled()));
                }
            }
            if estimators_drawn > 1 {
                chart
                    .configure_series_labels()
                    .label_font(("sans-serif", 11))
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .ok();
            }
            // The grid, the dual-resolution thresholds and the tuning rows stay unlabelled:
            // too many, and in their tables.
            chart
                .draw_series(
                    points
                        .iter()
                        .filter(|p| {
                            !in_group(p.3, Group::Grid)
                                && !matches!(role_of(p.3), Role::DualThreshold | Role::CosineTuning)
                        })
                        .map(|p| Text::new(p.3.to_string(), (p.0, p.1), ("sans-serif", 11))),
                )
                .ok();
        }
        root.present().ok();
    }
    let rgba: Vec<[u8; 4]> = buffer
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2], 255])
        .collect();
    write_or_warn(images::write_rgb_png(
        path,
        UVec2::new(size.0, size.1),
        &rgba,
    ));
}

/// The moving object's table: per frame, the RMSE over the geometry, on the object and
/// in the pixels it uncovered, of `balanced` without and with accumulation and of the
/// temporal preset.
fn write_moving_object(md: &mut String, frames: &[crate::temporal::PathFrame]) {
    use crate::temporal::{MOVING_SCENE, MOVING_STEP};
    let _ = writeln!(md, "\n## Temporal accumulation: a moving object\n");
    let _ = writeln!(
        md,
        "`{MOVING_SCENE}`: its pole (radius 0.1) slides {MOVING_STEP} along x per frame over the floor, \
         {PATH_FRAMES} frames, before a still camera that rested with the pole at the start; a reference traced per \
         frame. RMSE of `balanced` without and with accumulation (`temporal_frames = {TEMPORAL_FRAMES}`) and of the \
         temporal preset over the pixels that see geometry, over the pixels that see the pole, and over the floor the \
         pole uncovered this frame (its history is the pole's).\n"
    );
    let _ = writeln!(
        md,
        "| frame | RMSE one frame / accumulated / preset | pole px | on the pole: one frame / accumulated / preset | uncovered px | uncovered: one frame / accumulated / preset |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    let f = |v: Option<f32>| v.map_or_else(|| "–".into(), |v| format!("{v:.4}"));
    for (i, frame) in frames.iter().enumerate() {
        let _ = writeln!(
            md,
            "| {i} | {:.4} / {:.4} / {:.4} | {} | {} / {} / {} | {} | {} / {} / {} |",
            frame.single_rmse,
            frame.accumulated_rmse,
            frame.preset_rmse,
            frame.object,
            f(frame.single_object_rmse),
            f(frame.accumulated_object_rmse),
            f(frame.preset_object_rmse),
            frame.disoccluded,
            f(frame.single_disoccluded_rmse),
            f(frame.accumulated_disoccluded_rmse),
            f(frame.preset_disoccluded_rmse),
        );
    }
}
