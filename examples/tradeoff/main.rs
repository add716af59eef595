//! The speed–accuracy trade-off report: our configurations and Bevy's built-in SSAO on the
//! same scenes, on the same device, in one process, against a CPU ray-traced reference.
//!
//! ```text
//! cargo run --example tradeoff -- [--scene NAME|PATH.gltf|PATH.glb]
//!     [--camera EX,EY,EZ:TX,TY,TZ] [--fov DEG] [--radius R] [--size WxH] [--spp N]
//!     [--configs LIST] [--out DIR]
//! ```
//!
//! - `--scene`: one of `corner`, `nave`, `grass`, `still_life`, `corridor`, `foliage`,
//!   `flight_helmet` (Khronos' Flight Helmet in `assets/FlightHelmet/`; all seven
//!   without the flag), or a glTF file; a glTF scene is framed from its bounding box
//!   unless `--camera` is given.
//! - `--configs`: comma-separated names: `default` (the default preset), `presets` (and
//!   `full`, `quality_full`: the `balanced` and `quality` samples at full resolution),
//!   `grid` (directions × steps at full resolution), `footprint` (`fp10`, `fp5`: the
//!   default preset with `max_footprint` 10 % and 5 %), `resolution` (`half`, and
//!   `dual_t<T>` / `dual5_t<T>`: Dual with a 3×3 / 5×5 window at thresholds T = 0, 0.05,
//!   0.1, 0.2, 0.5, 1), `layers` (`lN` and `lN_auto`: the default preset's samples with the
//!   `VisibilityBitmask` estimator, which counts what the layers occupy (the default
//!   estimator reads only the first layer), with N = 1, 2, 3, 4, 8 depth layers, without a
//!   border and with `layers.border = Auto`; `l1_p2`: that with one layer and a 2-pixel
//!   border; and `quality_l1`), `estimators` (`<E>_lN`
//!   and `<E>_lN_auto`: the default preset with the occlusion estimator E = `horizon`
//!   (with the HBAO SDK's 10° angle bias and falloff 1), `cosine_horizon` (the default's;
//!   its one-layer row is `balanced`), `ray_marched` at N = 1, 2, 3, 4 layers, without and
//!   with `layers.border = Auto` (the bitmask's rows are `lN`); `cosine_horizon_b<B>_f<F>`: the cosine
//!   horizon at one layer without a border, angle bias B = 0, 5, 10 degrees, falloff
//!   F = 0, 0.5, 1; and, to compare with, `balanced`, its `lN` and `lN_auto` for N = 1 to
//!   4, and `bevy_high`), `capture` (`sp_lN` and `sp_lN_auto`: the `lN` rows with the
//!   layers captured in one pass; `quality_sp`: `quality` captured in one pass (or
//!   `quality_peel`, peeled, where `quality` captures in one pass); `auto_l8`, `auto_l8_auto`,
//!   `sp_auto_l8`, `sp_auto_l8_auto`: the automatic layer count up to 8 layers, peeled and in
//!   one pass, without and with the border; `keep_l3_auto`, `keep_sp_l3_auto`,
//!   `keep_auto_l8`, `keep_sp_auto_l8`: those rows keeping every surface
//!   (`layers.skip_unreachable = false`); and, to compare with, `balanced`, `lN`, `lN_auto`,
//!   `l1_p2` and `quality`), `temporal` (`temporal_nN`: `balanced` with
//!   `temporal_frames = 64`, read after N = 1, 4, 16, 64 frames of a still camera;
//!   `preset_temporal_nN`: `MultiLayerSsao::TEMPORAL` read alike, and
//!   `preset_temporal_l1_n16` at one layer without a border (in `presets` too); and, to
//!   compare with, `balanced` and `quality_l1`; the group, and `all`, also run the camera
//!   paths through `nave` and `still_life` (or the `--scene`) with a reference per frame, and the flicker
//!   of a still camera with TAA's jitter on every scene), `bevy` (Bevy's SSAO at each quality
//!   level), `all` (everything, the default), or single names such as `fast`, `d8s4`,
//!   `horizon_l3_auto`, `bevy_high`.
//! - `--radius`: defaults to 0.7285, Bevy 0.19's fixed SSAO radius, so the comparison is
//!   fair; for a glTF scene (`flight_helmet` included) without `--radius`, 5 % of the
//!   scene's diagonal.
//! - `--spp`: reference rays per pixel (default 256); references are cached in
//!   `DIR/cache`.
//!
//! Writes `tradeoff.csv`, `report.md`, `pareto.png` and, per scene, the AO images
//! (`<scene>/ao_<config>.png`, 16-bit, 65535 = unoccluded), the references
//! (`<scene>/reference_<estimator>.png`), the sky mask (`<scene>/sky.png`) and an image
//! strip (`<scene>/strip.png`: no AO, Bevy SSAO High, ours, reference, error heat map);
//! with the `budget` group, `<scene>/budget_strip.png` (the AO under each budget, smallest
//! first, then the reference).
//!
//! `tradeoff.csv` has one line per scene, configuration and reference (`estimator`:
//! `cosine` or `hbao`). After `device` come, appended so that readers of the earlier
//! columns by position still work, `ao_estimator`, the configuration's occlusion estimator
//! (`OcclusionEstimator::name`: `horizon`, `cosine_horizon`, `bitmask`, `ray_marched`), or
//! `bevy` for Bevy's SSAO; `capture_ms`, the layers' capture's GPU time (the reach bounds,
//! the peel or single pass, and the automatic count; empty where no layer is captured);
//! and `prepass_ms`, Bevy's depth prepass in the same frames, the unit a capture's cost
//! carries to other GPUs in.
//!
//! Besides the tables of every row, stage times, the dual-resolution cost model and the
//! layers, `report.md` has, per scene: the lowest RMSE any of our rows reaches within
//! `balanced`'s GPU time (against `balanced` and Bevy's High), each estimator at one layer
//! and at three layers with the border (overall, hidden-occluder and halo RMSE), and the
//! cosine horizon's angle bias and falloff; and the temporal tables (still camera, moving
//! camera, flicker).

//!
//! The tool's modules, one concern each: `args` (the command line), `configs` (the
//! matrix of configurations), `runner` (the scenes and the frames measured on them),
//! `rows` (the metrics rows and `tradeoff.csv`), `temporal` (the camera path and the
//! flicker measure) and `report` (`report.md` and `pareto.png`).

#[path = "../../tests/common/scenes.rs"]
mod scenes;
#[path = "../../tests/common/support/mod.rs"]
mod support;

mod args;
mod configs;
mod report;
mod rows;
mod runner;
mod temporal;

use bevy::render::renderer::RenderAdapterInfo;
use bevy_multilayer_ssao::reference::ReferenceCache;

fn main() {
    let args = args::parse_args();
    let configs = configs::select_configs(&args.configs);

    let mut app = runner::headless_app();
    let mut counting = runner::counting_app();
    let device = app.world().resource::<RenderAdapterInfo>().name.clone();
    let cache = ReferenceCache::new(args.out.join("cache"));
    std::fs::create_dir_all(&args.out).expect("cannot create the output directory");

    let scene_names: Vec<String> = match &args.scene {
        Some(scene) => vec![scene.clone()],
        // The built-in scenes, then the real one in assets/.
        None => scenes::report_scenes()
            .iter()
            .map(|s| s.name.to_string())
            .chain(["flight_helmet".to_string()])
            .collect(),
    };

    let mut rows = Vec::new();
    let mut strips = Vec::new();
    let mut temporal = temporal::TemporalResults::default();
    for scene_name in &scene_names {
        let setup = runner::load_scene(&mut app, scene_name, &args);
        println!("scene {}: radius {}", setup.name, setup.radius);
        let scene_rows = runner::run_scene(
            &mut app,
            &setup,
            &args,
            &configs,
            &cache,
            &mut strips,
            &mut temporal,
        );
        runner::load_scene(&mut counting, scene_name, &args);
        let reads = runner::count_texel_reads(&mut counting, &setup, &args, &configs);
        rows.extend(scene_rows.into_iter().map(|mut row| {
            row.fetches_per_pixel = reads
                .iter()
                .find(|(config, _)| *config == row.config)
                .map(|(_, n)| *n);
            row
        }));
    }
    // The moving object has a scene of its own, which the built-in scenes' rows do not
    // measure; `--scene pole` measures it alone.
    let moving = args
        .scene
        .as_deref()
        .is_none_or(|s| s == temporal::MOVING_SCENE);
    if moving && configs::measures_over_time(&args.configs) {
        let setup = runner::load_scene(&mut app, temporal::MOVING_SCENE, &args);
        println!("moving object on {}", setup.name);
        temporal.moving_object = Some(runner::run_moving_object(&mut app, &setup, &args, &cache));
    }

    rows::write_csv(&args.out.join("tradeoff.csv"), &rows, &device);
    report::write_report(&args, &device, &rows, &strips, &temporal);
    report::plot_pareto(&args.out.join("pareto.png"), &rows);
    println!("wrote {}", args.out.display());
}
