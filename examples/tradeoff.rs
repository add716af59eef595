//! The speed–accuracy trade-off report: our configurations and Bevy's built-in SSAO on the
//! same scenes, on the same device, in one process, against a CPU ray-traced reference.
//!
//! ```text
//! cargo run --example tradeoff -- [--scene NAME|PATH.gltf|PATH.glb]
//!     [--camera EX,EY,EZ:TX,TY,TZ] [--fov DEG] [--radius R] [--size WxH] [--spp N]
//!     [--configs LIST] [--out DIR]
//! ```
//!
//! - `--scene`: one of `corner`, `nave`, `grass`, `still_life`, `corridor`, `foliage`
//!   (all six without the flag), or a glTF file, framed from its bounding box unless
//!   `--camera` is given.
//! - `--configs`: comma-separated names: `default` (the default preset), `presets` (and
//!   `full`, `quality_full`: the `balanced` and `quality` samples at full resolution),
//!   `grid` (directions × steps at full resolution), `footprint` (`fp10`, `fp5`: the
//!   default preset with `max_footprint` 10 % and 5 %), `resolution` (`half`, and
//!   `dual_t<T>` / `dual5_t<T>`: Dual with a 3×3 / 5×5 window at thresholds T = 0, 0.05,
//!   0.1, 0.2, 0.5, 1), `layers` (`lN` and `lN_auto`: the default preset with N = 1, 2, 3,
//!   4, 8 depth layers, without a border and with `border = Auto`; `l1` is `balanced`; and
//!   `quality_l1`), `estimators` (`<E>_lN` and `<E>_lN_auto`: the default preset with the
//!   occlusion estimator E = `horizon` (with the HBAO SDK's 10° angle bias and falloff 1),
//!   `bitmask`, `ray_marched` at N = 1, 2, 3, 4 layers, without and with `border = Auto`
//!   (the default estimator, `cosine_horizon`, is `lN`); `cosine_horizon_b<B>_f<F>`: the cosine
//!   horizon at one layer without a border, angle bias B = 0, 5, 10 degrees, falloff
//!   F = 0, 0.5, 1; and, to compare with, `balanced`, its `lN` and `lN_auto` for N = 1 to
//!   4, and `bevy_high`), `bevy` (Bevy's SSAO at each quality
//!   level), `all` (everything, the default), or single names such as `fast`, `d8s4`,
//!   `bitmask_l3_auto`, `bevy_high`.
//! - `--radius`: defaults to 0.7285, Bevy 0.19's fixed SSAO radius, so the comparison is
//!   fair; for a glTF scene without `--radius`, 5 % of the scene's diagonal.
//! - `--spp`: reference rays per pixel (default 256); references are cached in
//!   `DIR/cache`.
//!
//! Writes `tradeoff.csv`, `report.md`, `pareto.png` and, per scene, the AO images
//! (`<scene>/ao_<config>.png`, 16-bit, 65535 = unoccluded), the references
//! (`<scene>/reference_<estimator>.png`), the sky mask (`<scene>/sky.png`) and an image
//! strip (`<scene>/strip.png`: no AO, Bevy SSAO High, ours, reference, error heat map).
//!
//! `tradeoff.csv` has one line per scene, configuration and reference (`estimator`:
//! `cosine` or `hbao`). Its last column, `ao_estimator`, is the configuration's occlusion
//! estimator (`OcclusionEstimator::name`: `horizon`, `cosine_horizon`, `bitmask`,
//! `ray_marched`), or `bevy` for Bevy's SSAO; it comes after `device` so that readers of
//! the earlier columns by position still work.
//!
//! Besides the tables of every row, stage times, the dual-resolution cost model and the
//! layers, `report.md` has, per scene: the lowest RMSE any of our rows reaches within
//! `balanced`'s GPU time (against `balanced` and Bevy's High), each estimator at one layer
//! and at three layers with the border (overall, hidden-occluder and halo RMSE), and the
//! cosine horizon's angle bias and falloff.

#[path = "../tests/common/scenes.rs"]
mod scenes;
mod support;

use std::{fmt::Write as _, path::PathBuf};

use bevy::{
    camera::RenderTarget,
    pbr::{ScreenSpaceAmbientOcclusion, ScreenSpaceAmbientOcclusionQualityLevel as Quality},
    prelude::*,
    render::{diagnostic::RenderDiagnosticsPlugin, renderer::RenderAdapterInfo, view::Msaa},
};
use bevy_multilayer_ssao::{
    MultiLayerSsao, MultiLayerSsaoPlugin, OcclusionEstimator, RefinementWindow, SsaoBorder,
    SsaoCapture, SsaoResolution, diagnostics,
    reference::{
        Estimator, Reference, ReferenceCache, ReferenceSettings, ReferenceView, Tracer, images,
        metrics,
    },
};

/// The depth layer counts the report measures.
const LAYER_COUNTS: [u32; 5] = [1, 2, 3, 4, 8];
/// Bevy's span of the depth prepass, which the peel stage repeats once per layer.
const PREPASS_SPAN: &str = "early prepass";

/// The dual-resolution thresholds the report measures.
const DUAL_THRESHOLDS: [f32; 6] = [0.0, 0.05, 0.1, 0.2, 0.5, 1.0];

/// The borders the layer and estimator rows are measured with, and their names' suffixes.
const BORDERS: [(&str, SsaoBorder); 2] = [("", SsaoBorder::NONE), ("_auto", SsaoBorder::Auto)];
/// The depth layer counts each occlusion estimator is measured at: 8 layers would double
/// the estimator rows' time for what `l8` already shows of the horizon estimator.
const ESTIMATOR_LAYER_COUNTS: [u32; 4] = [1, 2, 3, 4];
/// The cosine horizon's angle biases (degrees) and falloffs the tuning rows measure, on one
/// layer without a border; `balanced` has 10 degrees and falloff 1.
const COSINE_TUNING_ANGLE_BIASES: [u32; 3] = [0, 5, 10];
const COSINE_TUNING_FALLOFFS: [f32; 3] = [0.0, 0.5, 1.0];
/// The `ao_estimator` column of Bevy's SSAO rows.
const BEVY_AO_ESTIMATOR: &str = "bevy";

/// Bevy 0.19.1's SSAO radius, which it does not let users change.
const BEVY_SSAO_RADIUS: f32 = 0.7285;
const WARMUP_FRAMES: usize = 4;
const MEASURED_FRAMES: usize = 10;

struct Args {
    scene: Option<String>,
    camera: Option<(Vec3, Vec3)>,
    fov_degrees: f32,
    radius: Option<f32>,
    size: UVec2,
    spp: u32,
    configs: String,
    out: PathBuf,
}

fn parse_vec3(text: &str) -> Option<Vec3> {
    let v: Vec<f32> = text
        .split(',')
        .map(|c| c.trim().parse().ok())
        .collect::<Option<_>>()?;
    (v.len() == 3).then(|| Vec3::new(v[0], v[1], v[2]))
}

fn usage(message: &str) -> ! {
    eprintln!("tradeoff: {message}");
    eprintln!(
        "usage: tradeoff [--scene NAME|PATH.gltf|PATH.glb] [--camera EX,EY,EZ:TX,TY,TZ] [--fov DEG] [--radius R] [--size WxH] [--spp N] [--configs LIST] [--out DIR]"
    );
    std::process::exit(2);
}

fn parse_args() -> Args {
    let value = support::arg_value;
    let number = |flag: &str| {
        value(flag).map(|v| {
            v.parse::<f32>()
                .ok()
                .filter(|x| x.is_finite() && *x > 0.0)
                .unwrap_or_else(|| usage(&format!("{flag} needs a positive number, got `{v}`")))
        })
    };
    Args {
        scene: value("--scene"),
        camera: value("--camera").map(|c| {
            c.split_once(':')
                .and_then(|(e, t)| Some((parse_vec3(e)?, parse_vec3(t)?)))
                .unwrap_or_else(|| usage("--camera needs EX,EY,EZ:TX,TY,TZ"))
        }),
        fov_degrees: number("--fov").unwrap_or(45.0),
        radius: number("--radius"),
        size: value("--size")
            .map(|s| support::parse_size(&s).unwrap_or_else(|| usage("--size needs WxH")))
            .unwrap_or(UVec2::new(640, 360)),
        spp: number("--spp").map_or(256, |n| n as u32).max(1),
        configs: value("--configs").unwrap_or_else(|| "all".into()),
        out: value("--out").map_or_else(|| PathBuf::from("target/tradeoff"), PathBuf::from),
    }
}

#[derive(Clone)]
enum Method {
    Ours(MultiLayerSsao),
    Bevy(Quality),
}

#[derive(Clone)]
struct Config {
    name: String,
    method: Method,
}

fn all_configs() -> Vec<Config> {
    let ours = |name: &str, settings| Config {
        name: name.into(),
        method: Method::Ours(settings),
    };
    let mut configs = vec![
        ours("fast", MultiLayerSsao::fast()),
        ours("balanced", MultiLayerSsao::balanced()),
        ours("quality", MultiLayerSsao::quality()),
        // The presets' samples at full resolution, the reference for the other modes.
        ours(
            "full",
            MultiLayerSsao {
                resolution: SsaoResolution::Full,
                ..MultiLayerSsao::balanced()
            },
        ),
        ours(
            "quality_full",
            MultiLayerSsao {
                resolution: SsaoResolution::Full,
                ..MultiLayerSsao::quality()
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
                    ..MultiLayerSsao::balanced()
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
            ..MultiLayerSsao::balanced()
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
                    ..MultiLayerSsao::balanced()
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
                ..MultiLayerSsao::balanced()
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
                    ..MultiLayerSsao::balanced()
                },
            ));
        }
    }
    configs.push(ours(
        "l1_p2",
        MultiLayerSsao {
            border: SsaoBorder::Pixels(2),
            ..MultiLayerSsao::balanced()
        },
    ));
    // The quality preset's samples with one layer and no border.
    configs.push(ours(
        "quality_l1",
        MultiLayerSsao {
            layers: 1,
            border: SsaoBorder::NONE,
            ..MultiLayerSsao::quality()
        },
    ));
    // The other occlusion estimators on the default preset's settings, at each layer count,
    // without and with the border (the default estimator's rows are `balanced` and `lN`).
    // The horizon estimator gets the HBAO SDK's angle bias and falloff, as the seed had.
    let default_estimator = MultiLayerSsao::balanced().estimator;
    for estimator in OcclusionEstimator::ALL {
        if estimator == default_estimator {
            continue;
        }
        let base = match estimator {
            OcclusionEstimator::Horizon => hbao_sdk_horizon(),
            _ => MultiLayerSsao::balanced(),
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
                    ..MultiLayerSsao::balanced()
                },
            ));
        }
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
        ..MultiLayerSsao::balanced()
    }
}

/// The name of the row with `estimator` on the default preset with `layers` layers and the
/// border of `border_suffix` (see [`BORDERS`]): `<estimator>_l<N><suffix>`, except for the
/// default preset's own estimator, whose rows are `balanced` (one layer, no border) and
/// `l<N><suffix>`.
fn estimator_config_name(
    estimator: OcclusionEstimator,
    layers: u32,
    border_suffix: &str,
) -> String {
    if estimator != MultiLayerSsao::balanced().estimator {
        format!("{}_l{layers}{border_suffix}", estimator.name())
    } else if layers == 1 && border_suffix.is_empty() {
        "balanced".into()
    } else {
        format!("l{layers}{border_suffix}")
    }
}

/// The name of the cosine-horizon tuning row: `cosine_horizon_b<degrees>_f<falloff>`.
fn cosine_tuning_name(angle_bias_degrees: u32, falloff: f32) -> String {
    format!(
        "{}_b{angle_bias_degrees}_f{falloff}",
        OcclusionEstimator::CosineHorizon.name()
    )
}

/// Whether `name` is one of the cosine-horizon tuning rows.
fn is_cosine_tuning(name: &str) -> bool {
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
fn in_layer_group(name: &str) -> bool {
    name == "balanced"
        || name == "quality_l1"
        || (name.starts_with('l') && name[1..].starts_with(|d: char| d.is_ascii_digit()))
}

fn select_configs(list: &str) -> Vec<Config> {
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

/// Tags what one scene spawns, so the next scene starts clean.
#[derive(Component, Clone)]
struct SceneEntity;

/// One row of the CSV.
struct Row {
    scene: String,
    config: String,
    method: &'static str,
    directions: Option<u32>,
    steps: Option<u32>,
    /// Our `max_footprint`, when clamped.
    footprint: Option<f32>,
    /// `full`, `half` or `dual` (Bevy's SSAO: `full`).
    resolution: &'static str,
    /// The dual-resolution threshold.
    threshold: Option<f32>,
    /// The refined fraction reported by the diagnostic (dual resolution).
    refined_fraction: Option<f64>,
    /// GPU time of each of our stages ([`diagnostics::AO_SPANS`]), where it ran.
    stage_ms: Vec<Option<f64>>,
    /// GPU time of Bevy's depth prepass in the same frames.
    prepass_ms: Option<f64>,
    /// Depth layers (Bevy's SSAO: 1).
    layers: u32,
    /// `0`, `auto` or a pixel count.
    border: String,
    radius: f32,
    size: UVec2,
    gpu_ms: Option<f64>,
    metrics: metrics::Metrics,
    /// The reference the metrics are against.
    estimator: Estimator,
    /// Our [`OcclusionEstimator::name`], or [`BEVY_AO_ESTIMATOR`].
    ao_estimator: &'static str,
}

const CSV_HEADER: &str = "scene,config,method,layers,resolution,threshold,footprint,border,directions,steps,radius,width,height,gpu_ms,rmse,bias,ssim,p95,rmse_halo,rmse_border,rmse_hidden,refined_fraction,estimator,device,ao_estimator";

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
        // Last, so that the earlier columns keep their positions.
        row.ao_estimator.into(),
    ]
    .join(",")
}

struct SceneSetup {
    name: String,
    eye: Vec3,
    target: Vec3,
    radius: f32,
}

fn main() {
    let args = parse_args();
    let configs = select_configs(&args.configs);

    let mut app = App::new();
    app.add_plugins((
        // Scenes may be given as paths anywhere on disk.
        support::headless_plugins().set(AssetPlugin {
            unapproved_path_mode: bevy::asset::UnapprovedPathMode::Allow,
            ..default()
        }),
        MultiLayerSsaoPlugin,
        RenderDiagnosticsPlugin,
    ));
    support::finish_headless(&mut app);
    let device = app.world().resource::<RenderAdapterInfo>().name.clone();
    let cache = ReferenceCache::new(args.out.join("cache"));
    std::fs::create_dir_all(&args.out).expect("cannot create the output directory");

    let scene_names: Vec<String> = match &args.scene {
        Some(scene) => vec![scene.clone()],
        None => scenes::report_scenes()
            .iter()
            .map(|s| s.name.to_string())
            .collect(),
    };

    let mut rows = Vec::new();
    let mut strips = Vec::new();
    for scene_name in &scene_names {
        let setup = load_scene(&mut app, scene_name, &args);
        println!("scene {}: radius {}", setup.name, setup.radius);
        let scene_rows = run_scene(&mut app, &setup, &args, &configs, &cache, &mut strips);
        rows.extend(scene_rows);
    }

    // tradeoff.csv
    let mut csv = String::from(CSV_HEADER);
    csv.push('\n');
    for row in &rows {
        csv.push_str(&csv_line(row, &device));
        csv.push('\n');
    }
    std::fs::write(args.out.join("tradeoff.csv"), csv).expect("cannot write tradeoff.csv");

    write_report(&args, &device, &rows, &strips);
    plot_pareto(&args.out.join("pareto.png"), &rows);
    println!("wrote {}", args.out.display());
}

/// Spawns a built-in scene or a glTF file and frames the camera.
fn load_scene(app: &mut App, name: &str, args: &Args) -> SceneSetup {
    let world = app.world_mut();
    support::despawn_all::<SceneEntity>(world);
    world.spawn((
        DirectionalLight {
            illuminance: 3000.0,
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::from_xyz(3.0, 8.0, 5.0).looking_at(Vec3::ZERO, Vec3::Y),
        SceneEntity,
    ));

    if let Some(scene) = scenes::by_name(name) {
        let (eye, target) = args.camera.unwrap_or((scene.eye, scene.target));
        let scene_name = scene.name.to_string();
        world.resource_scope(|world, mut meshes: Mut<Assets<Mesh>>| {
            world.resource_scope(|world, mut materials: Mut<Assets<StandardMaterial>>| {
                let mut commands = world.commands();
                scene.spawn(&mut commands, &mut meshes, &mut materials, SceneEntity);
            });
        });
        world.flush();
        return SceneSetup {
            name: scene_name,
            eye,
            target,
            radius: args.radius.unwrap_or(BEVY_SSAO_RADIUS),
        };
    }

    if !support::is_gltf_path(name) {
        usage(&format!(
            "unknown scene `{name}`: use corner, nave, grass, still_life, corridor or a .gltf/.glb path"
        ));
    }
    let path = PathBuf::from(name);
    let loaded = support::spawn_gltf(world, name, SceneEntity)
        .and_then(|handle| support::wait_until_loaded(app, &handle));
    if let Err(error) = loaded {
        usage(&format!("cannot load {}: {error}", path.display()));
    }
    let geometry = bevy_multilayer_ssao::reference::scene_geometry(app.world_mut());
    let triangles = geometry.triangles();
    if triangles.is_empty() {
        usage(&format!("{} has no triangles", path.display()));
    }
    let (min, max) = triangles.iter().flatten().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), v| (lo.min(*v), hi.max(*v)),
    );
    let (framed_eye, framed_target, diagonal) = support::frame_bounds(min, max);
    let (eye, target) = args.camera.unwrap_or((framed_eye, framed_target));
    SceneSetup {
        name: path
            .file_stem()
            .map_or_else(|| "gltf".into(), |s| s.to_string_lossy().into_owned()),
        eye,
        target,
        radius: args.radius.unwrap_or(diagonal * 0.05),
    }
}

/// Everything the report shows for one scene.
struct Strip {
    scene: String,
    path: PathBuf,
}

fn run_scene(
    app: &mut App,
    setup: &SceneSetup,
    args: &Args,
    configs: &[Config],
    cache: &ReferenceCache,
    strips: &mut Vec<Strip>,
) -> Vec<Row> {
    let size = args.size;
    let dir = args.out.join(&setup.name);
    let target = support::render_target(
        &mut app.world_mut().resource_mut::<Assets<Image>>(),
        size.x,
        size.y,
    );
    let capture = app
        .world_mut()
        .resource_mut::<Assets<Image>>()
        .add(SsaoCapture::new_image(size.x, size.y));
    let camera = app
        .world_mut()
        .spawn((
            Camera3d::default(),
            RenderTarget::from(target.clone()),
            Projection::Perspective(PerspectiveProjection {
                fov: args.fov_degrees.to_radians(),
                ..default()
            }),
            Transform::from_translation(setup.eye).looking_at(setup.target, Vec3::Y),
            Msaa::Off,
            AmbientLight {
                color: Color::WHITE,
                brightness: 1500.0,
                ..default()
            },
            SsaoCapture {
                image: capture.clone(),
            },
            SceneEntity,
        ))
        .id();
    for _ in 0..3 {
        support::pump(app);
    }

    // The reference, from exactly what Bevy draws.
    let geometry = bevy_multilayer_ssao::reference::scene_geometry(app.world_mut());
    let view = {
        let world = app.world();
        ReferenceView::from_camera(
            world.get::<Camera>(camera).unwrap(),
            world.get::<GlobalTransform>(camera).unwrap(),
        )
        .expect("the camera has no size")
    };
    let mut tracer = None;
    let references: Vec<(Estimator, Reference)> = [Estimator::Cosine, Estimator::Hbao]
        .into_iter()
        .map(|estimator| {
            let settings = ReferenceSettings {
                radius: setup.radius,
                samples: args.spp,
                estimator,
            };
            let reference = cache.get_or_render(
                &geometry,
                || {
                    tracer
                        .take()
                        .unwrap_or_else(|| Tracer::from_geometry(&geometry))
                },
                &view,
                &settings,
                true,
            );
            (estimator, reference)
        })
        .collect();
    let bands: Vec<metrics::Bands> = references
        .iter()
        .map(|(_, r)| metrics::Bands::new(r))
        .collect();
    let cosine = &references[0].1;
    for (estimator, reference) in &references {
        write_or_warn(images::write_ao_png(
            &dir.join(format!("reference_{}.png", estimator.name())),
            size,
            &reference.ao,
        ));
    }
    let sky: Vec<bool> = (0..cosine.ao.len()).map(|i| cosine.is_sky(i)).collect();
    write_or_warn(images::write_mask_png(&dir.join("sky.png"), size, &sky));

    let lit_without_ao = support::read_color(app, target.clone());
    let mut lit_ours = None;
    let mut ao_ours = None;
    let mut lit_bevy = None;

    let mut rows = Vec::new();
    for config in configs {
        let mut entity = app.world_mut().entity_mut(camera);
        entity.remove::<(MultiLayerSsao, ScreenSpaceAmbientOcclusion)>();
        let (method, spans, directions, steps) = match &config.method {
            Method::Ours(settings) => {
                entity.insert(MultiLayerSsao {
                    radius: setup.radius,
                    ..settings.clone()
                });
                (
                    "mlssao",
                    diagnostics::AO_SPANS.to_vec(),
                    Some(settings.directions),
                    Some(settings.steps),
                )
            }
            Method::Bevy(quality_level) => {
                entity.insert(ScreenSpaceAmbientOcclusion {
                    quality_level: *quality_level,
                    ..default()
                });
                ("bevy_ssao", vec!["ssao"], None, None)
            }
        };
        let (layers, border) = match &config.method {
            Method::Ours(settings) => (
                settings.layers,
                match settings.border {
                    SsaoBorder::Auto => "auto".to_string(),
                    SsaoBorder::Pixels(pixels) => pixels.to_string(),
                },
            ),
            Method::Bevy(_) => (1, "0".to_string()),
        };
        let (footprint, resolution, threshold) = match &config.method {
            Method::Ours(settings) => (
                settings.max_footprint,
                match settings.resolution {
                    SsaoResolution::Full => "full",
                    SsaoResolution::Half => "half",
                    SsaoResolution::Dual { .. } => "dual",
                },
                match settings.resolution {
                    SsaoResolution::Dual { threshold, .. } => Some(threshold),
                    _ => None,
                },
            ),
            Method::Bevy(_) => (None, "full", None),
        };
        let ao_estimator = match &config.method {
            Method::Ours(settings) => settings.estimator.name(),
            Method::Bevy(_) => BEVY_AO_ESTIMATOR,
        };
        // Bevy's depth prepass is measured alongside, and not counted in the AO's time.
        let mut spans = spans;
        spans.push(PREPASS_SPAN);
        let mut measured = support::measure(app, &spans, WARMUP_FRAMES, MEASURED_FRAMES);
        let prepass_ms = measured.span_ms.pop().flatten();
        // The stages the mode does not run have no time; none at all means no timestamps.
        let gpu_ms = measured
            .span_ms
            .iter()
            .flatten()
            .copied()
            .reduce(|a, b| a + b);
        let stage_ms = match &config.method {
            Method::Ours(_) => measured.span_ms.clone(),
            Method::Bevy(_) => Vec::new(),
        };
        let refined_fraction = (resolution == "dual").then(|| {
            app.world()
                .resource::<bevy::diagnostic::DiagnosticsStore>()
                .get(&diagnostics::REFINED_FRACTION)
                .and_then(|d| d.value())
                .unwrap_or(f64::NAN)
        });
        let ao = support::read_r32(app, capture.clone());
        write_or_warn(images::write_ao_png(
            &dir.join(format!("ao_{}.png", config.name)),
            size,
            &ao,
        ));
        if config.name == "balanced" {
            lit_ours = Some(support::read_color(app, target.clone()));
            ao_ours = Some(ao.clone());
        } else if config.name == "bevy_high" {
            lit_bevy = Some(support::read_color(app, target.clone()));
        }
        for ((estimator, reference), bands) in references.iter().zip(&bands) {
            let metrics = metrics::compare(&ao, reference, bands);
            rows.push(Row {
                scene: setup.name.clone(),
                config: config.name.clone(),
                method,
                directions,
                steps,
                footprint,
                resolution,
                threshold,
                refined_fraction,
                stage_ms: stage_ms.clone(),
                prepass_ms,
                layers,
                border: border.clone(),
                radius: setup.radius,
                size,
                gpu_ms,
                metrics,
                estimator: *estimator,
                ao_estimator,
            });
        }
        let m = &rows[rows.len() - 2].metrics;
        println!(
            "  {:22} gpu {:>9} ms  rmse {:.4}  bias {:+.4}  ssim {:.3}",
            config.name,
            gpu_ms.map_or_else(|| "-".into(), |g| format!("{g:.2}")),
            m.rmse,
            m.bias,
            m.ssim
        );
    }
    app.world_mut().despawn(camera);

    // no AO | Bevy SSAO High | ours (default preset) | reference | error of ours
    let reference_rgba = images::ao_to_rgba(&cosine.ao);
    let geometry: Vec<bool> = sky.iter().map(|s| !s).collect();
    let heat = ao_ours
        .as_ref()
        .map(|ao| images::error_heat_map(ao, &cosine.ao, &geometry, 0.3));
    let blank = vec![[0, 0, 0, 255]; (size.x * size.y) as usize];
    let panels: Vec<&[[u8; 4]]> = vec![
        &lit_without_ao,
        lit_bevy.as_deref().unwrap_or(&blank),
        lit_ours.as_deref().unwrap_or(&blank),
        &reference_rgba,
        heat.as_deref().unwrap_or(&blank),
    ];
    let (strip_size, strip) = images::strip(size, &panels);
    let path = dir.join("strip.png");
    write_or_warn(images::write_rgb_png(&path, strip_size, &strip));
    strips.push(Strip {
        scene: setup.name.clone(),
        path,
    });
    rows
}

fn write_or_warn(result: std::io::Result<()>) {
    if let Err(error) = result {
        eprintln!("tradeoff: could not write an image: {error}");
    }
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
            find(scene, "full"),
            find(scene, "half"),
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
        .filter(|r| in_layer_group(&r.config) || r.config == "quality")
        .collect();
    if layered.iter().all(|r| r.config == "balanced") {
        return;
    }
    let ms = |v: Option<f64>| v.map_or_else(|| "–".into(), |v| format!("{v:.2}"));
    let f = |v: Option<f32>| v.map_or_else(|| "–".into(), |v| format!("{v:.4}"));
    let _ = writeln!(md, "\n## Depth layers and border\n");
    let _ = writeln!(
        md,
        "The default preset with N layers, without a border and with `border = Auto`. `peel` is the peel stage's GPU time, \
         `prepass` Bevy's depth prepass in the same frames; `peel / layer` is the peel's time per layer as a multiple of the prepass.\n"
    );
    let _ = writeln!(
        md,
        "| scene | config | layers | border | GPU ms | peel ms | prepass ms | peel / layer | RMSE | RMSE halo | RMSE border | RMSE hidden |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for row in layered {
        let peel = row.stage_ms.first().copied().flatten();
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

/// `numerator / denominator` to two decimals, or a dash where either is missing or the
/// denominator is not positive.
fn ratio_cell(numerator: Option<f32>, denominator: Option<f32>) -> String {
    match (numerator, denominator) {
        (Some(n), Some(d)) if d > 0.0 => format!("{:.2}", n / d),
        _ => "–".into(),
    }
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
        let Some(balanced) = find(&scene, "balanced") else {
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
        let bevy_high = find(&scene, "bevy_high");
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
            .all(|r| r.method != "mlssao" || r.config == "balanced")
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

/// Our rows, measured against the cosine-weighted reference.
fn our_cosine_rows(rows: &[Row]) -> Vec<&Row> {
    rows.iter()
        .filter(|r| r.estimator == Estimator::Cosine && r.method == "mlssao")
        .collect()
}

/// The row of `config` on `scene` among `rows`.
fn find_row<'a>(rows: &[&'a Row], scene: &str, config: &str) -> Option<&'a Row> {
    rows.iter()
        .find(|r| r.scene == scene && r.config == config)
        .copied()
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
                shows_other_estimators |= estimator != MultiLayerSsao::balanced().estimator;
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
        "`cosine_horizon_b<degrees>_f<falloff>`: one layer, no border, otherwise the default preset (which has 10° and \
         falloff 1, as `cosine_horizon_l1`). Each cell: RMSE / bias / GPU ms.\n"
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

fn write_report(args: &Args, device: &str, rows: &[Row], strips: &[Strip]) {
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
         Bias > 0 means too dark.\n"
    );
    let _ = writeln!(
        md,
        "| scene | config | method | directions×steps | GPU ms | RMSE | bias | SSIM | p95 | RMSE halo | RMSE border | RMSE hidden |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let f = |v: Option<f32>| v.map_or_else(|| "–".into(), |v| format!("{v:.4}"));
    for row in rows.iter().filter(|r| r.estimator == Estimator::Cosine) {
        let m = &row.metrics;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:.4} | {:+.4} | {:.3} | {:.4} | {} | {} | {} |",
            row.scene,
            row.config,
            row.method,
            match (row.directions, row.steps) {
                (Some(d), Some(s)) => format!("{d}×{s}"),
                _ => "–".into(),
            },
            row.gpu_ms.map_or_else(|| "–".into(), |g| format!("{g:.2}")),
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
    write_budget_table(&mut md, rows);
    write_estimator_table(&mut md, rows);
    write_cosine_tuning_table(&mut md, rows);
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

/// Error against GPU time, one panel per scene, with the Pareto front over all methods and
/// one colour per occlusion estimator (Bevy's SSAO in red).
fn plot_pareto(path: &std::path::Path, rows: &[Row]) {
    use plotters::prelude::*;

    let _ = plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        bevy::text::DEFAULT_FONT_DATA,
    );
    let mut scenes: Vec<&str> = rows.iter().map(|r| r.scene.as_str()).collect();
    scenes.dedup();
    let palette: [(&str, RGBColor); 5] = [
        (OcclusionEstimator::Horizon.name(), BLUE),
        (
            OcclusionEstimator::CosineHorizon.name(),
            RGBColor(0, 150, 0),
        ),
        (
            OcclusionEstimator::VisibilityBitmask.name(),
            RGBColor(190, 0, 190),
        ),
        (OcclusionEstimator::RayMarched.name(), RGBColor(230, 130, 0)),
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
            // The grid and the tuning rows stay unlabelled: too many, and in their tables.
            chart
                .draw_series(
                    points
                        .iter()
                        .filter(|p| !p.3.starts_with('d') && !is_cosine_tuning(p.3))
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
