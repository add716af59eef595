//! The configuration matrix: every configuration the report can measure (our presets, the
//! directions × steps grid, the resolution modes, the footprint clamp, the depth layers and
//! border, the occlusion estimators and the cosine horizon's tuning, and Bevy's SSAO at
//! each quality level), the constants that span it, the names of its rows, and the groups
//! `--configs` selects them by.

use bevy::pbr::ScreenSpaceAmbientOcclusionQualityLevel as Quality;
use bevy_multilayer_ssao::{
    LayerCapture, MultiLayerSsao, OcclusionEstimator, RefinementWindow, SsaoBorder, SsaoResolution,
};

use crate::args::usage;

/// The still frames after which the temporal rows are measured.
pub(crate) const TEMPORAL_STILL_FRAMES: [u32; 4] = [1, 4, 16, 64];

/// The depth layer counts the report measures.
const LAYER_COUNTS: [u32; 5] = [1, 2, 3, 4, 8];

/// The dual-resolution thresholds the report measures.
const DUAL_THRESHOLDS: [f32; 6] = [0.0, 0.05, 0.1, 0.2, 0.5, 1.0];

/// The borders the layer and estimator rows are measured with, and their names' suffixes.
const BORDERS: [(&str, SsaoBorder); 2] = [("", SsaoBorder::NONE), ("_auto", SsaoBorder::Auto)];
/// The depth layer counts each occlusion estimator is measured at: 8 layers would double
/// the estimator rows' time for what `l8` already shows of the horizon estimator.
const ESTIMATOR_LAYER_COUNTS: [u32; 4] = [1, 2, 3, 4];
/// The cosine horizon's angle biases (degrees) and falloffs the tuning rows measure, on one
/// layer without a border; `balanced` has 0 degrees and falloff 0 (its row is the tuning
/// grid's `b0_f0`).
pub(crate) const COSINE_TUNING_ANGLE_BIASES: [u32; 3] = [0, 5, 10];
pub(crate) const COSINE_TUNING_FALLOFFS: [f32; 3] = [0.0, 0.5, 1.0];

#[derive(Clone)]
pub(crate) enum Method {
    Ours(MultiLayerSsao),
    Bevy(Quality),
}

#[derive(Clone)]
pub(crate) struct Config {
    pub(crate) name: String,
    pub(crate) method: Method,
}

fn all_configs() -> Vec<Config> {
    let ours = |name: &str, settings| Config {
        name: name.into(),
        method: Method::Ours(settings),
    };
    let mut configs = vec![
        ours("fast", MultiLayerSsao::FAST),
        ours("balanced", MultiLayerSsao::BALANCED),
        ours("quality", MultiLayerSsao::QUALITY),
        // The presets' samples at full resolution, the reference for the other modes.
        ours(
            "full",
            MultiLayerSsao {
                resolution: SsaoResolution::Full,
                ..MultiLayerSsao::BALANCED
            },
        ),
        ours(
            "quality_full",
            MultiLayerSsao {
                resolution: SsaoResolution::Full,
                ..MultiLayerSsao::QUALITY
            },
        ),
    ];
    for directions in [2, 4, 8, 16] {
        for steps in [2, 4, 8, 16] {
            configs.push(ours(
                &format!("d{directions}s{steps}"),
                MultiLayerSsao {
                    directions,
                    steps,
                    resolution: SsaoResolution::Full,
                    ..MultiLayerSsao::BALANCED
                },
            ));
        }
    }
    // Resolution modes on the default preset: Half, and Dual at each threshold with both
    // windows.
    configs.push(ours(
        "half",
        MultiLayerSsao {
            resolution: SsaoResolution::Half,
            ..MultiLayerSsao::BALANCED
        },
    ));
    // (`dual_t0.1` has the `balanced` preset's settings.)
    for (prefix, window) in [
        ("dual", RefinementWindow::Texels3x3),
        ("dual5", RefinementWindow::Texels5x5),
    ] {
        for threshold in DUAL_THRESHOLDS {
            configs.push(ours(
                &format!("{prefix}_t{threshold}"),
                MultiLayerSsao {
                    resolution: SsaoResolution::Dual { threshold, window },
                    ..MultiLayerSsao::BALANCED
                },
            ));
        }
    }
    // Footprint clamping at 10 % and 5 % of the width, on the default preset's samples at
    // full resolution.
    for (name, footprint) in [("fp10", 0.1), ("fp5", 0.05)] {
        configs.push(ours(
            name,
            MultiLayerSsao {
                max_footprint: Some(footprint),
                resolution: SsaoResolution::Full,
                ..MultiLayerSsao::BALANCED
            },
        ));
    }
    // Depth layers and the border on the default preset (`l1` is `balanced` itself).
    for layers in LAYER_COUNTS {
        for (suffix, border) in BORDERS {
            if layers == 1 && border == SsaoBorder::NONE {
                continue;
            }
            configs.push(ours(
                &format!("l{layers}{suffix}"),
                MultiLayerSsao {
                    layers,
                    border,
                    ..MultiLayerSsao::BALANCED
                },
            ));
        }
    }
    // The same layers and borders captured in one pass: `sp_lN` beside `lN`.
    for layers in LAYER_COUNTS {
        for (suffix, border) in BORDERS {
            if layers == 1 && border == SsaoBorder::NONE {
                continue;
            }
            configs.push(ours(
                &single_pass_name(layers, suffix),
                MultiLayerSsao {
                    layers,
                    border,
                    layer_capture: LayerCapture::SinglePass,
                    ..MultiLayerSsao::BALANCED
                },
            ));
        }
    }
    // The automatic layer count up to 8 layers, without and with the border, peeled and
    // captured in one pass.
    for (prefix, layer_capture) in [
        ("auto_l8", LayerCapture::DepthPeeling),
        ("sp_auto_l8", LayerCapture::SinglePass),
    ] {
        for (suffix, border) in BORDERS {
            configs.push(ours(
                &format!("{prefix}{suffix}"),
                MultiLayerSsao {
                    layers: 8,
                    auto_layers: true,
                    border,
                    layer_capture,
                    ..MultiLayerSsao::BALANCED
                },
            ));
        }
    }
    // Without skipping unreachable surfaces, to measure the rule: `keep_` before the name.
    for name in ["l3_auto", "sp_l3_auto", "auto_l8", "sp_auto_l8"] {
        let Some(Method::Ours(settings)) = configs
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.method.clone())
        else {
            continue;
        };
        configs.push(ours(
            &format!("{KEEP_PREFIX}{name}"),
            MultiLayerSsao {
                skip_unreachable: false,
                ..settings
            },
        ));
    }
    // The quality preset with the other capture.
    let other_capture = match MultiLayerSsao::QUALITY.layer_capture {
        LayerCapture::DepthPeeling => ("quality_sp", LayerCapture::SinglePass),
        LayerCapture::SinglePass => ("quality_peel", LayerCapture::DepthPeeling),
    };
    configs.push(ours(
        other_capture.0,
        MultiLayerSsao {
            layer_capture: other_capture.1,
            ..MultiLayerSsao::QUALITY
        },
    ));
    configs.push(ours(
        "l1_p2",
        MultiLayerSsao {
            border: SsaoBorder::Pixels(2),
            ..MultiLayerSsao::BALANCED
        },
    ));
    // The quality preset's samples with one layer and no border.
    configs.push(ours(
        "quality_l1",
        MultiLayerSsao {
            layers: 1,
            border: SsaoBorder::NONE,
            ..MultiLayerSsao::QUALITY
        },
    ));
    // The other occlusion estimators on the default preset's settings, at each layer count,
    // without and with the border (the default estimator's rows are `balanced` and `lN`).
    // The horizon estimator gets the HBAO SDK's angle bias and falloff, as the seed had.
    let default_estimator = MultiLayerSsao::BALANCED.estimator;
    for estimator in OcclusionEstimator::ALL {
        if estimator == default_estimator {
            continue;
        }
        let base = match estimator {
            OcclusionEstimator::Horizon => hbao_sdk_horizon(),
            _ => MultiLayerSsao::BALANCED,
        };
        for layers in ESTIMATOR_LAYER_COUNTS {
            for (suffix, border) in BORDERS {
                configs.push(ours(
                    &estimator_config_name(estimator, layers, suffix),
                    MultiLayerSsao {
                        estimator,
                        layers,
                        border,
                        ..base.clone()
                    },
                ));
            }
        }
    }
    // The cosine horizon's angle bias and falloff, which the horizon estimator's defaults
    // were chosen for, not the cosine-weighted AO it estimates.
    for degrees in COSINE_TUNING_ANGLE_BIASES {
        for falloff in COSINE_TUNING_FALLOFFS {
            configs.push(ours(
                &cosine_tuning_name(degrees, falloff),
                MultiLayerSsao {
                    estimator: OcclusionEstimator::CosineHorizon,
                    angle_bias: (degrees as f32).to_radians(),
                    falloff,
                    ..MultiLayerSsao::BALANCED
                },
            ));
        }
    }
    // `balanced` with accumulation, measured after N frames of a still camera.
    for frames in TEMPORAL_STILL_FRAMES {
        configs.push(ours(
            &temporal_name(frames),
            MultiLayerSsao {
                temporal_frames: crate::temporal::TEMPORAL_FRAMES,
                ..MultiLayerSsao::BALANCED
            },
        ));
    }
    for (name, quality) in [
        ("bevy_low", Quality::Low),
        ("bevy_medium", Quality::Medium),
        ("bevy_high", Quality::High),
        ("bevy_ultra", Quality::Ultra),
    ] {
        configs.push(Config {
            name: name.into(),
            method: Method::Bevy(quality),
        });
    }
    configs
}

/// The default preset with the seed's estimator: HBAO's horizons with the HBAO SDK's
/// 10° angle bias and falloff 1.
fn hbao_sdk_horizon() -> MultiLayerSsao {
    MultiLayerSsao {
        estimator: OcclusionEstimator::Horizon,
        angle_bias: 10f32.to_radians(),
        falloff: 1.0,
        ..MultiLayerSsao::BALANCED
    }
}

/// The name of the row with `estimator` on the default preset with `layers` layers and the
/// border of `border_suffix` (see [`BORDERS`]): `<estimator>_l<N><suffix>`, except for the
/// default preset's own estimator, whose rows are `balanced` (one layer, no border) and
/// `l<N><suffix>`.
pub(crate) fn estimator_config_name(
    estimator: OcclusionEstimator,
    layers: u32,
    border_suffix: &str,
) -> String {
    if estimator != MultiLayerSsao::BALANCED.estimator {
        format!("{}_l{layers}{border_suffix}", estimator.name())
    } else if layers == 1 && border_suffix.is_empty() {
        "balanced".into()
    } else {
        format!("l{layers}{border_suffix}")
    }
}

/// The name of the row with the default preset's `layers` and border of `border_suffix`
/// captured in one pass: `sp_l<N><suffix>`.
pub(crate) fn single_pass_name(layers: u32, border_suffix: &str) -> String {
    format!("sp_l{layers}{border_suffix}")
}

/// The configurations of the `capture` group: `balanced`, the layer rows peeled (`lN`,
/// `lN_auto`) and captured in one pass (`sp_lN`, `sp_lN_auto`), and `quality` with both
/// captures.
/// The prefix of the rows that keep every surface
/// ([`MultiLayerSsao::skip_unreachable`] off).
pub(crate) const KEEP_PREFIX: &str = "keep_";

fn in_capture_group(name: &str) -> bool {
    in_layer_group(name) && name != "quality_l1"
        || name.starts_with("sp_l")
        || name.starts_with(KEEP_PREFIX)
        || is_auto_count(name)
        || ["quality", "quality_sp", "quality_peel"].contains(&name)
}

/// Whether `name` is one of the automatic layer count's rows (`auto_l8`, `sp_auto_l8`,
/// each with `_auto` for the border).
pub(crate) fn is_auto_count(name: &str) -> bool {
    name.starts_with("auto_l") || name.starts_with("sp_auto_l")
}

/// The name of the temporal row measured after `frames` still frames: `temporal_n<N>`.
pub(crate) fn temporal_name(frames: u32) -> String {
    format!("temporal_n{frames}")
}

/// The still frames a temporal row is measured after, if `name` is one.
pub(crate) fn still_frames(name: &str) -> Option<u32> {
    TEMPORAL_STILL_FRAMES
        .into_iter()
        .find(|&frames| temporal_name(frames) == name)
}

/// The configurations of the `temporal` group: the temporal rows, and `balanced` and
/// `quality_l1`, which the report compares them with. The group also runs the camera path
/// and the flicker measure.
fn in_temporal_group(name: &str) -> bool {
    still_frames(name).is_some() || name == "balanced" || name == "quality_l1"
}

/// Whether `list` (the `--configs` value) asks for the camera path and the flicker
/// measure: `all` or `temporal`.
pub(crate) fn measures_over_time(list: &str) -> bool {
    list.split(',')
        .any(|g| matches!(g.trim(), "all" | "temporal"))
}

/// The name of the cosine-horizon tuning row: `cosine_horizon_b<degrees>_f<falloff>`.
pub(crate) fn cosine_tuning_name(angle_bias_degrees: u32, falloff: f32) -> String {
    format!(
        "{}_b{angle_bias_degrees}_f{falloff}",
        OcclusionEstimator::CosineHorizon.name()
    )
}

/// Whether `name` is one of the cosine-horizon tuning rows.
pub(crate) fn is_cosine_tuning(name: &str) -> bool {
    COSINE_TUNING_ANGLE_BIASES.into_iter().any(|degrees| {
        COSINE_TUNING_FALLOFFS
            .into_iter()
            .any(|falloff| cosine_tuning_name(degrees, falloff) == name)
    })
}

/// The configurations of the `estimators` group: every estimator at each of
/// [`ESTIMATOR_LAYER_COUNTS`] without and with the border (the horizon's are `balanced` and
/// `lN`), the cosine-horizon tuning rows, and `bevy_high`, which the report compares the
/// estimators with.
fn in_estimator_group(name: &str) -> bool {
    let grid_row = OcclusionEstimator::ALL.into_iter().any(|estimator| {
        ESTIMATOR_LAYER_COUNTS.into_iter().any(|layers| {
            BORDERS
                .iter()
                .any(|(suffix, _)| estimator_config_name(estimator, layers, suffix) == name)
        })
    });
    grid_row || is_cosine_tuning(name) || name == "bevy_high"
}

/// The configurations of the `layers` group: `balanced` (one layer), the `lN` and
/// `lN_auto` rows, and `quality_l1`.
pub(crate) fn in_layer_group(name: &str) -> bool {
    name == "balanced"
        || name == "quality_l1"
        || (name.starts_with('l') && name[1..].starts_with(|d: char| d.is_ascii_digit()))
}

pub(crate) fn select_configs(list: &str) -> Vec<Config> {
    let all = all_configs();
    let mut chosen: Vec<Config> = Vec::new();
    for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let picked: Vec<&Config> = match item {
            "all" => all.iter().collect(),
            "default" => all.iter().filter(|c| c.name == "balanced").collect(),
            "presets" => all
                .iter()
                .filter(|c| {
                    ["fast", "balanced", "quality", "full", "quality_full"]
                        .contains(&c.name.as_str())
                })
                .collect(),
            "grid" => all
                .iter()
                .filter(|c| {
                    c.name.starts_with('d') && c.name[1..].starts_with(|d: char| d.is_ascii_digit())
                })
                .collect(),
            "footprint" => all.iter().filter(|c| c.name.starts_with("fp")).collect(),
            "layers" => all.iter().filter(|c| in_layer_group(&c.name)).collect(),
            "capture" => all.iter().filter(|c| in_capture_group(&c.name)).collect(),
            "temporal" => all.iter().filter(|c| in_temporal_group(&c.name)).collect(),
            "estimators" => all.iter().filter(|c| in_estimator_group(&c.name)).collect(),
            "resolution" => all
                .iter()
                .filter(|c| c.name == "half" || c.name.starts_with("dual"))
                .collect(),
            "bevy" => all
                .iter()
                .filter(|c| matches!(c.method, Method::Bevy(_)))
                .collect(),
            name => {
                let found: Vec<&Config> = all.iter().filter(|c| c.name == name).collect();
                if found.is_empty() {
                    usage(&format!("unknown configuration `{name}`"));
                }
                found
            }
        };
        for config in picked {
            if !chosen.iter().any(|c| c.name == config.name) {
                chosen.push(config.clone());
            }
        }
    }
    if chosen.is_empty() {
        usage("--configs selects no configuration");
    }
    chosen
}
