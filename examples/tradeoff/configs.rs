//! The configuration matrix: every configuration the report can measure (our presets, the
//! directions × steps grid, the resolution modes, the footprint clamp, the depth layers and
//! border, the layer capture, the occlusion estimators and the cosine horizon's tuning,
//! temporal accumulation, our presets under MSAA, and Bevy's SSAO at each quality level),
//! the constants that span it, the names of its rows, and the groups `--configs` selects
//! them by. Each configuration carries its groups, and its role where the report picks it
//! out within them, from the code that builds it: neither is recovered from a row's name.

use std::sync::OnceLock;

use bevy::{pbr::ScreenSpaceAmbientOcclusionQualityLevel as Quality, render::view::Msaa};
use bevy_multilayer_ssao::{
    AoResolution, DepthLayers, LayerBorder, LayerCapture, MultiLayerSsao, OcclusionEstimator,
    RefinementWindow,
};

use crate::args::usage;

/// The row of the default preset, [`MultiLayerSsao::BALANCED`]: what `--configs default`
/// selects, and what most tables compare the other rows with.
pub(crate) const BALANCED: &str = "balanced";
/// The row of the quality preset, [`MultiLayerSsao::QUALITY`].
pub(crate) const QUALITY: &str = "quality";
/// The row of the default preset's samples at full resolution, the reference for the other
/// resolution modes.
pub(crate) const FULL: &str = "full";
/// The row of the default preset at half resolution.
pub(crate) const HALF: &str = "half";
/// The row of the quality preset's samples with one layer and no border.
pub(crate) const QUALITY_L1: &str = "quality_l1";
/// The prefix of the temporal preset's rows (`preset_temporal_n<N>`, `preset_temporal_l1_n16`).
pub(crate) const TEMPORAL_PRESET: &str = "preset_temporal";
/// The row of Bevy's SSAO at its High quality level.
pub(crate) const BEVY_HIGH: &str = "bevy_high";
/// The rows of the automatic layer count up to 8 layers without a border, peeled and
/// captured in one pass.
const AUTO_L8: &str = "auto_l8";
const SP_AUTO_L8: &str = "sp_auto_l8";

/// What the layer and capture rows (`lN`, `sp_lN`, `auto_l8`, …) measure: the default
/// preset's samples with the [`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask)
/// estimator, which counts what the layers occupy (the default estimator reads only the
/// first layer, so its layer rows, `cosine_horizon_lN`, capture none).
pub(crate) const LAYER_BASE: MultiLayerSsao = MultiLayerSsao {
    estimator: OcclusionEstimator::VISIBILITY_BITMASK,
    ..MultiLayerSsao::BALANCED
};

/// The still frames after which the temporal rows are measured.
pub(crate) const TEMPORAL_STILL_FRAMES: [u32; 4] = [1, 4, 16, 64];

/// The depth layer counts the report measures.
const LAYER_COUNTS: [u32; 5] = [1, 2, 3, 4, 8];

/// The dual-resolution thresholds the report measures.
const DUAL_THRESHOLDS: [f32; 6] = [0.0, 0.05, 0.1, 0.2, 0.5, 1.0];

/// The borders the layer and estimator rows are measured with, and their names' suffixes.
const BORDERS: [(&str, LayerBorder); 2] = [("", LayerBorder::NONE), ("_auto", LayerBorder::Auto)];
/// The depth layer counts each occlusion estimator is measured at: 8 layers would double
/// the estimator rows' time for what `l8` already shows of the horizon estimator.
const ESTIMATOR_LAYER_COUNTS: [u32; 4] = [1, 2, 3, 4];
/// The cosine horizon's angle biases (degrees) and falloffs the tuning rows measure, on one
/// layer without a border; `balanced` has 0 degrees and falloff 0 (its row is the tuning
/// grid's `b0_f0`).
pub(crate) const COSINE_TUNING_ANGLE_BIASES: [u32; 3] = [0, 5, 10];
pub(crate) const COSINE_TUNING_FALLOFFS: [f32; 3] = [0.0, 0.5, 1.0];

/// What follows a row's name in the name of the same row under MSAA
/// (`balanced_msaa4`), before the sample count.
const MSAA_INFIX: &str = "_msaa";

/// The prefix of the rows that keep every surface
/// ([`DepthLayers::skip_unreachable`] off).
pub(crate) const KEEP_PREFIX: &str = "keep_";

#[derive(Clone)]
pub(crate) enum Method {
    Ours(MultiLayerSsao),
    Bevy(Quality),
}

/// The groups `--configs` selects configurations by. Each configuration lists the groups
/// it is in where it is built; a row may be in several, as `balanced` is in every group
/// that compares its rows with the default preset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Group {
    /// `presets`: `fast`, `balanced`, `quality`, and `full`, `quality_full` (the `balanced`
    /// and `quality` samples at full resolution).
    Presets,
    /// `grid`: directions × steps on the default preset at full resolution
    /// (`d<directions>s<steps>`).
    Grid,
    /// `resolution`: `half`, and Dual at each threshold with either window (`dual_t<T>`,
    /// `dual5_t<T>`).
    Resolution,
    /// `footprint`: `fp10`, `fp5`, the footprint clamped to 10 % and 5 % of the width.
    Footprint,
    /// `layers`: `balanced` (one layer), `lN` and `lN_auto`, `l1_p2` (one layer with a
    /// 2-pixel border) and `quality_l1`.
    Layers,
    /// `capture`: `balanced`, the layer rows peeled (`lN`, `lN_auto`, `l1_p2`) and captured
    /// in one pass (`sp_lN`, `sp_lN_auto`), the automatic layer count peeled and in one
    /// pass, the rows keeping every surface (`keep_`), and `quality` with both captures.
    Capture,
    /// `temporal`: the temporal rows, and `balanced` and `quality_l1`, which the report
    /// compares them with. The group also runs the camera path and the flicker measure
    /// (see [`measures_over_time`]).
    Temporal,
    /// `estimators`: every estimator at each of [`ESTIMATOR_LAYER_COUNTS`] without and
    /// with the border (the default estimator's are `balanced` and `lN`), the
    /// cosine-horizon tuning rows, and `bevy_high`, which the report compares the
    /// estimators with.
    Estimators,
    /// `msaa`: `balanced` without MSAA and at 2, 4 and 8 samples (`balanced_msaa<N>`), and
    /// `quality` without and at 4 (`quality_msaa4`): what the resolve stage costs, and how
    /// the AO it reads compares with the single-sample one.
    Msaa,
    /// `bevy`: Bevy's SSAO at each quality level.
    Bevy,
    /// `budget`: the rungs of [`SsaoBudget::LADDER`](bevy_multilayer_ssao::SsaoBudget::LADDER) (`fast`, `balanced`,
    /// `cosine_horizon_l1_auto`, `l1_auto`, `preset_temporal_n16`), then the budget itself
    /// at `fast`'s, `balanced`'s and 3 × `balanced`'s time (`budget_*`, see
    /// [`BUDGETS`]).
    Budget,
}

impl Group {
    const ALL: [Self; 11] = [
        Self::Presets,
        Self::Grid,
        Self::Resolution,
        Self::Footprint,
        Self::Layers,
        Self::Capture,
        Self::Temporal,
        Self::Estimators,
        Self::Msaa,
        Self::Bevy,
        Self::Budget,
    ];

    /// The group's name in `--configs`.
    fn name(self) -> &'static str {
        match self {
            Self::Presets => "presets",
            Self::Grid => "grid",
            Self::Resolution => "resolution",
            Self::Footprint => "footprint",
            Self::Layers => "layers",
            Self::Capture => "capture",
            Self::Temporal => "temporal",
            Self::Estimators => "estimators",
            Self::Msaa => "msaa",
            Self::Bevy => "bevy",
            Self::Budget => "budget",
        }
    }

    /// The group `--configs` calls `name`, if there is one.
    fn named(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|group| group.name() == name)
    }
}

/// What the report picks a configuration out for within its groups, set where it is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Role {
    /// Nothing beyond its groups.
    Plain,
    /// A Dual-resolution row of the `resolution` group (`dual_t<T>`, `dual5_t<T>`), which
    /// the Pareto plot leaves unlabelled, like the grid.
    DualThreshold,
    /// One of the automatic layer count's rows (`auto_l8`, `sp_auto_l8`, each with `_auto`
    /// for the border; not their `keep_` rows).
    AutoCount,
    /// One of the cosine horizon's tuning rows (`cosine_horizon_b<degrees>_f<falloff>`).
    CosineTuning,
    /// A temporal row (`temporal_n<N>`), whose AO is read after `still_frames` frames of a
    /// still camera.
    Temporal { still_frames: u32 },
}

#[derive(Clone)]
pub(crate) struct Config {
    pub(crate) name: String,
    pub(crate) method: Method,
    /// The `--configs` groups that select it.
    pub(crate) groups: Vec<Group>,
    /// What the report picks it out for within its groups.
    pub(crate) role: Role,
    /// The camera's MSAA while it runs: off except in the `msaa` group (Bevy's SSAO
    /// needs it off).
    pub(crate) msaa: Msaa,
}

impl Config {
    /// Our AO with `settings`, in `groups`, with no role.
    fn ours(name: impl Into<String>, settings: MultiLayerSsao, groups: &[Group]) -> Self {
        Self {
            name: name.into(),
            method: Method::Ours(settings),
            groups: groups.to_vec(),
            role: Role::Plain,
            msaa: Msaa::Off,
        }
    }

    /// The configuration with `role`.
    fn with_role(self, role: Role) -> Self {
        Self { role, ..self }
    }

    /// The configuration on a camera with `msaa`.
    fn with_msaa(self, msaa: Msaa) -> Self {
        Self { msaa, ..self }
    }
}

/// Every configuration, in the order they run, each with its groups and role: built once,
/// by one builder per group of rows.
fn all_configs() -> &'static [Config] {
    static CONFIGS: OnceLock<Vec<Config>> = OnceLock::new();
    CONFIGS.get_or_init(|| {
        let mut configs = Vec::new();
        push_presets(&mut configs);
        push_grid(&mut configs);
        push_resolution(&mut configs);
        push_footprint(&mut configs);
        push_layers(&mut configs);
        push_capture(&mut configs);
        push_layer_comparisons(&mut configs);
        push_estimators(&mut configs);
        push_temporal(&mut configs);
        push_temporal_preset(&mut configs);
        push_msaa(&mut configs);
        push_bevy(&mut configs);
        // The budget's rungs are rows of other groups.
        for config in &mut configs {
            if LADDER_ROWS.contains(&config.name.as_str()) {
                config.groups.push(Group::Budget);
            }
        }
        configs
    })
}

/// The rows of the rungs of [`SsaoBudget::LADDER`](bevy_multilayer_ssao::SsaoBudget::LADDER), in its order (the temporal rung read
/// after 16 still frames, as the budget rows are).
pub(crate) const LADDER_ROWS: [&str; 5] = [
    "fast",
    BALANCED,
    "cosine_horizon_l1_auto",
    "l1_auto",
    "preset_temporal_n16",
];

/// The budget rows: each row's name, and its budget as a multiple of a row's GPU time in
/// the same run.
pub(crate) const BUDGETS: [(&str, f64, &str); 3] = [
    ("budget_fast", 1.0, "fast"),
    ("budget_balanced", 1.0, BALANCED),
    ("budget_3x_balanced", 3.0, BALANCED),
];

/// Whether `list` (the `--configs` value) asks for the budget rows: `all` or `budget`.
pub(crate) fn measures_budgets(list: &str) -> bool {
    list.split(',')
        .map(str::trim)
        .any(|item| item == "all" || Group::named(item) == Some(Group::Budget))
}

/// The presets, and the default and quality presets' samples at full resolution, the
/// reference for the other modes.
fn push_presets(configs: &mut Vec<Config>) {
    configs.extend([
        Config::ours("fast", MultiLayerSsao::FAST, &[Group::Presets]),
        // The default preset, which the layers, the captures, the temporal rows and the
        // estimators are compared with (it is the default estimator's one-layer row).
        Config::ours(
            BALANCED,
            MultiLayerSsao::BALANCED,
            &[
                Group::Presets,
                Group::Layers,
                Group::Capture,
                Group::Temporal,
                Group::Estimators,
                Group::Msaa,
            ],
        ),
        // The quality preset with the other capture, and the temporal preset, are
        // compared with it.
        Config::ours(
            QUALITY,
            MultiLayerSsao::QUALITY,
            &[Group::Presets, Group::Capture, Group::Temporal, Group::Msaa],
        ),
        Config::ours(
            FULL,
            MultiLayerSsao {
                resolution: AoResolution::Full,
                ..MultiLayerSsao::BALANCED
            },
            &[Group::Presets],
        ),
        Config::ours(
            "quality_full",
            MultiLayerSsao {
                resolution: AoResolution::Full,
                ..MultiLayerSsao::QUALITY
            },
            &[Group::Presets],
        ),
    ]);
}

/// Directions × steps on the default preset at full resolution: `d<directions>s<steps>`.
fn push_grid(configs: &mut Vec<Config>) {
    for directions in [2, 4, 8, 16] {
        for steps in [2, 4, 8, 16] {
            configs.push(Config::ours(
                format!("d{directions}s{steps}"),
                MultiLayerSsao {
                    directions,
                    steps,
                    resolution: AoResolution::Full,
                    ..MultiLayerSsao::BALANCED
                },
                &[Group::Grid],
            ));
        }
    }
}

/// Resolution modes on the default preset: Half, and Dual at each threshold with both
/// windows.
fn push_resolution(configs: &mut Vec<Config>) {
    configs.push(Config::ours(
        HALF,
        MultiLayerSsao {
            resolution: AoResolution::Half,
            ..MultiLayerSsao::BALANCED
        },
        &[Group::Resolution],
    ));
    // (`dual_t0.1` has the `balanced` preset's settings.)
    for (prefix, window) in [
        ("dual", RefinementWindow::Texels3x3),
        ("dual5", RefinementWindow::Texels5x5),
    ] {
        for threshold in DUAL_THRESHOLDS {
            configs.push(
                Config::ours(
                    format!("{prefix}_t{threshold}"),
                    MultiLayerSsao {
                        resolution: AoResolution::Dual { threshold, window },
                        ..MultiLayerSsao::BALANCED
                    },
                    &[Group::Resolution],
                )
                .with_role(Role::DualThreshold),
            );
        }
    }
}

/// Footprint clamping at 10 % and 5 % of the width, on the default preset's samples at
/// full resolution.
fn push_footprint(configs: &mut Vec<Config>) {
    for (name, footprint) in [("fp10", 0.1), ("fp5", 0.05)] {
        configs.push(Config::ours(
            name,
            MultiLayerSsao {
                max_footprint: Some(footprint),
                resolution: AoResolution::Full,
                ..MultiLayerSsao::BALANCED
            },
            &[Group::Footprint],
        ));
    }
}

/// Depth layers and the border on the default preset (`l1` is `balanced` itself): in the
/// `layers` and `capture` groups and, up to 4 layers, as the default estimator's rows, in
/// `estimators`.
fn push_layers(configs: &mut Vec<Config>) {
    for layers in LAYER_COUNTS {
        for (suffix, border) in BORDERS {
            let mut groups = vec![Group::Layers, Group::Capture];
            if ESTIMATOR_LAYER_COUNTS.contains(&layers) {
                groups.push(Group::Estimators);
            }
            configs.push(Config::ours(
                format!("l{layers}{suffix}"),
                MultiLayerSsao {
                    layers: DepthLayers {
                        count: layers,
                        border,
                        ..LAYER_BASE.layers
                    },
                    ..LAYER_BASE
                },
                &groups,
            ));
        }
    }
}

/// The `capture` group's own rows: the layer rows captured in one pass, the automatic
/// layer count, the rows keeping every surface, and the quality preset with the other
/// capture.
fn push_capture(configs: &mut Vec<Config>) {
    // The same layers and borders captured in one pass: `sp_lN` beside `lN`.
    for layers in LAYER_COUNTS {
        for (suffix, border) in BORDERS {
            if layers == 1 && border == LayerBorder::NONE {
                continue;
            }
            configs.push(Config::ours(
                single_pass_name(layers, suffix),
                MultiLayerSsao {
                    layers: DepthLayers {
                        count: layers,
                        border,
                        capture: LayerCapture::SinglePass,
                        ..LAYER_BASE.layers
                    },
                    ..LAYER_BASE
                },
                &[Group::Capture],
            ));
        }
    }
    // The automatic layer count up to 8 layers, without and with the border, peeled and
    // captured in one pass.
    for (prefix, layer_capture) in [
        (AUTO_L8, LayerCapture::DepthPeeling),
        (SP_AUTO_L8, LayerCapture::SinglePass),
    ] {
        for (suffix, border) in BORDERS {
            configs.push(
                Config::ours(
                    format!("{prefix}{suffix}"),
                    MultiLayerSsao {
                        layers: DepthLayers {
                            count: 8,
                            auto_count: true,
                            border,
                            capture: layer_capture,
                            ..LAYER_BASE.layers
                        },
                        ..LAYER_BASE
                    },
                    &[Group::Capture],
                )
                .with_role(Role::AutoCount),
            );
        }
    }
    // Without skipping unreachable surfaces, to measure the rule: `keep_` before the name.
    for name in ["l3_auto", "sp_l3_auto", AUTO_L8, SP_AUTO_L8] {
        let Some(Method::Ours(settings)) = configs
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.method.clone())
        else {
            continue;
        };
        configs.push(Config::ours(
            format!("{KEEP_PREFIX}{name}"),
            MultiLayerSsao {
                layers: DepthLayers {
                    skip_unreachable: false,
                    ..settings.layers
                },
                ..settings
            },
            &[Group::Capture],
        ));
    }
    // The quality preset with the other capture.
    let other_capture = match MultiLayerSsao::QUALITY.layers.capture {
        LayerCapture::DepthPeeling => ("quality_sp", LayerCapture::SinglePass),
        LayerCapture::SinglePass => ("quality_peel", LayerCapture::DepthPeeling),
    };
    configs.push(Config::ours(
        other_capture.0,
        MultiLayerSsao {
            layers: DepthLayers {
                capture: other_capture.1,
                ..MultiLayerSsao::QUALITY.layers
            },
            ..MultiLayerSsao::QUALITY
        },
        &[Group::Capture],
    ));
}

/// The layer group's last rows: `l1_p2`, one layer with a 2-pixel border (in the `capture`
/// group too, like the other peeled layer rows), and `quality_l1`, the quality preset's
/// samples on one layer, which the temporal rows are also compared with.
fn push_layer_comparisons(configs: &mut Vec<Config>) {
    configs.push(Config::ours(
        "l1_p2",
        MultiLayerSsao {
            layers: DepthLayers {
                border: LayerBorder::Pixels(2),
                ..LAYER_BASE.layers
            },
            ..LAYER_BASE
        },
        &[Group::Layers, Group::Capture],
    ));
    // The quality preset's samples with one layer and no border.
    configs.push(Config::ours(
        QUALITY_L1,
        MultiLayerSsao {
            layers: DepthLayers {
                count: 1,
                border: LayerBorder::NONE,
                ..MultiLayerSsao::QUALITY.layers
            },
            ..MultiLayerSsao::QUALITY
        },
        &[Group::Layers, Group::Temporal],
    ));
}

/// The other occlusion estimators at each layer count, and the cosine horizon's tuning.
fn push_estimators(configs: &mut Vec<Config>) {
    // The other occlusion estimators on the default preset's settings, at each layer count,
    // without and with the border (the default estimator's rows are `balanced` and `lN`).
    // The horizon estimator gets the HBAO SDK's angle bias and falloff, as the seed had;
    // the bitmask and the ray marcher their constants' thickness (the presets' 0.25).
    for estimator in OcclusionEstimator::ALL {
        if same_estimator(estimator, LAYER_BASE.estimator) {
            continue;
        }
        let base = match estimator {
            OcclusionEstimator::Horizon { .. } => hbao_sdk_horizon(),
            _ => MultiLayerSsao {
                estimator,
                ..MultiLayerSsao::BALANCED
            },
        };
        for layers in ESTIMATOR_LAYER_COUNTS {
            for (suffix, border) in BORDERS {
                // The default preset is its estimator's one-layer row.
                if estimator_config_name(estimator, layers, suffix) == BALANCED {
                    continue;
                }
                configs.push(Config::ours(
                    estimator_config_name(estimator, layers, suffix),
                    MultiLayerSsao {
                        layers: DepthLayers {
                            count: layers,
                            border,
                            ..base.layers
                        },
                        ..base.clone()
                    },
                    &[Group::Estimators],
                ));
            }
        }
    }
    // The cosine horizon's angle bias and falloff, which the horizon estimator's defaults
    // were chosen for, not the cosine-weighted AO it estimates.
    for degrees in COSINE_TUNING_ANGLE_BIASES {
        for falloff in COSINE_TUNING_FALLOFFS {
            configs.push(
                Config::ours(
                    cosine_tuning_name(degrees, falloff),
                    MultiLayerSsao {
                        estimator: OcclusionEstimator::CosineHorizon {
                            angle_bias: (degrees as f32).to_radians(),
                            falloff,
                        },
                        ..MultiLayerSsao::BALANCED
                    },
                    &[Group::Estimators],
                )
                .with_role(Role::CosineTuning),
            );
        }
    }
}

/// `balanced` with accumulation, measured after N frames of a still camera.
fn push_temporal(configs: &mut Vec<Config>) {
    for frames in TEMPORAL_STILL_FRAMES {
        configs.push(
            Config::ours(
                temporal_name(frames),
                MultiLayerSsao {
                    temporal_frames: crate::temporal::TEMPORAL_FRAMES,
                    ..MultiLayerSsao::BALANCED
                },
                &[Group::Temporal],
            )
            .with_role(Role::Temporal {
                still_frames: frames,
            }),
        );
    }
}

/// The temporal preset, measured after N frames of a still camera, and at one layer
/// without a border after 16.
fn push_temporal_preset(configs: &mut Vec<Config>) {
    for frames in TEMPORAL_STILL_FRAMES {
        configs.push(
            Config::ours(
                format!("{TEMPORAL_PRESET}_n{frames}"),
                MultiLayerSsao::TEMPORAL,
                &[Group::Presets, Group::Temporal],
            )
            .with_role(Role::Temporal {
                still_frames: frames,
            }),
        );
    }
    configs.push(
        Config::ours(
            format!("{TEMPORAL_PRESET}_l1_n16"),
            MultiLayerSsao {
                layers: DepthLayers::DEFAULT,
                ..MultiLayerSsao::TEMPORAL
            },
            &[Group::Presets, Group::Temporal],
        )
        .with_role(Role::Temporal { still_frames: 16 }),
    );
}

/// The default preset at each MSAA sample count, and the quality preset at 4 (Bevy's
/// default): the resolve's time, and the AO against the same reference as without MSAA.
fn push_msaa(configs: &mut Vec<Config>) {
    for msaa in [Msaa::Sample2, Msaa::Sample4, Msaa::Sample8] {
        configs.push(
            Config::ours(
                format!("{BALANCED}{MSAA_INFIX}{}", msaa.samples()),
                MultiLayerSsao::BALANCED,
                &[Group::Msaa],
            )
            .with_msaa(msaa),
        );
    }
    configs.push(
        Config::ours(
            format!("{QUALITY}{MSAA_INFIX}4"),
            MultiLayerSsao::QUALITY,
            &[Group::Msaa],
        )
        .with_msaa(Msaa::Sample4),
    );
}

/// Bevy's SSAO at each quality level.
fn push_bevy(configs: &mut Vec<Config>) {
    let levels: [(&str, Quality, &[Group]); 4] = [
        ("bevy_low", Quality::Low, &[Group::Bevy]),
        ("bevy_medium", Quality::Medium, &[Group::Bevy]),
        // The estimators are compared with Bevy's High.
        (BEVY_HIGH, Quality::High, &[Group::Bevy, Group::Estimators]),
        ("bevy_ultra", Quality::Ultra, &[Group::Bevy]),
    ];
    for (name, quality, groups) in levels {
        configs.push(Config {
            name: name.into(),
            method: Method::Bevy(quality),
            groups: groups.to_vec(),
            role: Role::Plain,
            msaa: Msaa::Off,
        });
    }
}

/// The default preset with the seed's estimator: HBAO's horizons with the HBAO SDK's
/// 10° angle bias and falloff 1.
fn hbao_sdk_horizon() -> MultiLayerSsao {
    MultiLayerSsao {
        // `10f32.to_radians()` rather than `OcclusionEstimator::HBAO_SDK`'s `π/18`, which
        // may differ from it in the last bit.
        estimator: OcclusionEstimator::Horizon {
            angle_bias: 10f32.to_radians(),
            falloff: 1.0,
        },
        ..MultiLayerSsao::BALANCED
    }
}

/// Whether `a` and `b` are the same estimator, whatever their parameters: the rows are
/// named after the estimator alone.
pub(crate) fn same_estimator(a: OcclusionEstimator, b: OcclusionEstimator) -> bool {
    core::mem::discriminant(&a) == core::mem::discriminant(&b)
}

/// The name of the row with `estimator` on the default preset with `layers` layers and the
/// border of `border_suffix` (see [`BORDERS`]): `<estimator>_l<N><suffix>`, except for the
/// default preset itself (`balanced`, one layer and no border) and for the layer rows'
/// estimator ([`LAYER_BASE`]), whose rows are `l<N><suffix>`.
pub(crate) fn estimator_config_name(
    estimator: OcclusionEstimator,
    layers: u32,
    border_suffix: &str,
) -> String {
    if same_estimator(estimator, LAYER_BASE.estimator) {
        format!("l{layers}{border_suffix}")
    } else if same_estimator(estimator, MultiLayerSsao::BALANCED.estimator)
        && layers == 1
        && border_suffix.is_empty()
    {
        BALANCED.into()
    } else {
        format!("{}_l{layers}{border_suffix}", estimator.name())
    }
}

/// The name of the row with the default preset's `layers` and border of `border_suffix`
/// captured in one pass: `sp_l<N><suffix>`.
pub(crate) fn single_pass_name(layers: u32, border_suffix: &str) -> String {
    format!("sp_l{layers}{border_suffix}")
}

/// The name of the temporal row measured after `frames` still frames: `temporal_n<N>`.
pub(crate) fn temporal_name(frames: u32) -> String {
    format!("temporal_n{frames}")
}

/// The name of the cosine-horizon tuning row: `cosine_horizon_b<degrees>_f<falloff>`.
pub(crate) fn cosine_tuning_name(angle_bias_degrees: u32, falloff: f32) -> String {
    format!(
        "{}_b{angle_bias_degrees}_f{falloff}",
        OcclusionEstimator::COSINE_HORIZON.name()
    )
}

/// The configuration named `name`, if there is one (every row the runner measured has
/// one).
fn named(name: &str) -> Option<&'static Config> {
    all_configs().iter().find(|config| config.name == name)
}

/// Whether the configuration named `name` is in `group`, as it was built (false for a
/// name that is no configuration's).
pub(crate) fn in_group(name: &str, group: Group) -> bool {
    named(name).is_some_and(|config| config.groups.contains(&group))
}

/// The role of the configuration named `name`, as it was built ([`Role::Plain`] for a
/// name that is no configuration's).
pub(crate) fn role_of(name: &str) -> Role {
    named(name).map_or(Role::Plain, |config| config.role)
}

/// The camera MSAA of the configuration named `name` and the name of the row without
/// MSAA it is compared with; `None` for a row without MSAA or a name that is no
/// configuration's.
pub(crate) fn msaa_of(name: &str) -> Option<(Msaa, &str)> {
    let config = named(name)?;
    let base = name.split_once(MSAA_INFIX)?.0;
    (config.msaa != Msaa::Off).then_some((config.msaa, base))
}

/// Whether `list` (the `--configs` value) asks for the camera path and the flicker
/// measure: `all` or `temporal`.
pub(crate) fn measures_over_time(list: &str) -> bool {
    list.split(',')
        .map(str::trim)
        .any(|item| item == "all" || Group::named(item) == Some(Group::Temporal))
}

/// The configurations `list` (the `--configs` value) selects, in the order its items name
/// them and, within an item, the order they run, each once: `all`, `default` (`balanced`),
/// a [`Group`] by its name (the configurations built in it), or a configuration by its
/// name. An unknown name, or a list that selects nothing, ends with the usage message.
pub(crate) fn select_configs(list: &str) -> Vec<Config> {
    let all = all_configs();
    let mut chosen: Vec<Config> = Vec::new();
    for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let picked: Vec<&Config> = match item {
            "all" => all.iter().collect(),
            "default" => all.iter().filter(|c| c.name == BALANCED).collect(),
            name => match Group::named(name) {
                Some(group) => all.iter().filter(|c| c.groups.contains(&group)).collect(),
                None => {
                    let found: Vec<&Config> = all.iter().filter(|c| c.name == name).collect();
                    if found.is_empty() {
                        usage(&format!("unknown configuration `{name}`"));
                    }
                    found
                }
            },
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
