//! The frame runner: the headless app, the scenes (built-in, named glTF scenes such as
//! `flight_helmet`, or a glTF file) spawned and framed in it, their references traced from
//! exactly what Bevy draws, and every configuration rendered, timed and compared with the
//! references on one camera, writing each scene's images and its strip on the way.

use std::path::{Path, PathBuf};

use bevy::{
    camera::RenderTarget,
    pbr::ScreenSpaceAmbientOcclusion,
    prelude::*,
    render::{diagnostic::RenderDiagnosticsPlugin, view::Msaa},
};
use bevy_multilayer_ssao::{
    AoCapture, AoResolution, LayerBorder, MultiLayerSsao, MultiLayerSsaoPlugin,
    TexelReadCountPlugin, TexelReads, diagnostics,
    reference::{
        Estimator, Reference, ReferenceCache, ReferenceSettings, ReferenceView, Tracer, images,
        metrics,
    },
};

use crate::{
    args::{Args, usage},
    configs::{BALANCED, BEVY_HIGH, Config, Method, Role},
    rows::{BEVY_AO_ESTIMATOR, BudgetChoice, Row},
    scenes, support,
};

/// Bevy's span of the depth prepass, which the peel stage repeats once per layer.
const PREPASS_SPAN: &str = "early prepass";

/// Bevy 0.19.1's SSAO radius, which it does not let users change.
pub(crate) const BEVY_SSAO_RADIUS: f32 = 0.7285;
pub(crate) const WARMUP_FRAMES: usize = 4;
pub(crate) const MEASURED_FRAMES: usize = 10;

/// Tags what one scene spawns, so the next scene starts clean.
#[derive(Component, Clone)]
struct SceneEntity;

pub(crate) struct SceneSetup {
    pub(crate) name: String,
    pub(crate) eye: Vec3,
    pub(crate) target: Vec3,
    pub(crate) radius: f32,
}

/// Everything the report shows for one scene.
pub(crate) struct Strip {
    pub(crate) scene: String,
    pub(crate) path: PathBuf,
}

/// The camera one scene is measured through, and the images it renders into.
struct SceneCamera {
    entity: Entity,
    /// The lit colour image.
    target: Handle<Image>,
    /// Our AO alone, through [`AoCapture`].
    capture: Handle<Image>,
}

/// What every configuration of one scene is measured with and compared against.
struct SceneRun<'a> {
    setup: &'a SceneSetup,
    size: UVec2,
    /// Where the scene's images go.
    dir: PathBuf,
    camera: SceneCamera,
    /// The cosine-weighted reference, then the HBAO-definition one.
    references: Vec<(Estimator, Reference)>,
    /// Each reference's bands, in the same order.
    bands: Vec<metrics::Bands>,
}

impl SceneRun<'_> {
    /// The cosine-weighted reference, which the strip and the printed metrics show.
    fn cosine(&self) -> &Reference {
        &self.references[0].1
    }
}

/// The strip's images that the configurations' runs gather.
struct StripImages {
    lit_without_ao: Vec<[u8; 4]>,
    /// Lit with `balanced`, and `balanced`'s AO.
    lit_ours: Option<Vec<[u8; 4]>>,
    ao_ours: Option<Vec<f32>>,
    /// Lit with Bevy's SSAO High.
    lit_bevy: Option<Vec<[u8; 4]>>,
}

/// What a configuration's rows say about its settings.
struct ConfigColumns {
    method: &'static str,
    directions: Option<u32>,
    steps: Option<u32>,
    layers: u32,
    /// `0`, `auto` or a pixel count.
    border: String,
    footprint: Option<f32>,
    /// `full`, `half` or `dual`.
    resolution: &'static str,
    threshold: Option<f32>,
    ao_estimator: &'static str,
}

impl ConfigColumns {
    fn of(method: &Method) -> Self {
        match method {
            Method::Ours(settings) => Self {
                method: "mlssao",
                directions: Some(settings.directions),
                steps: Some(settings.steps),
                layers: settings.layers.count,
                border: match settings.layers.border {
                    LayerBorder::Auto => "auto".to_string(),
                    LayerBorder::Pixels(pixels) => pixels.to_string(),
                },
                footprint: settings.max_footprint,
                resolution: match settings.resolution {
                    AoResolution::Full => "full",
                    AoResolution::Half => "half",
                    AoResolution::Dual { .. } => "dual",
                },
                threshold: match settings.resolution {
                    AoResolution::Dual { threshold, .. } => Some(threshold),
                    _ => None,
                },
                ao_estimator: settings.estimator.name(),
            },
            Method::Bevy(_) => Self {
                method: "bevy_ssao",
                directions: None,
                steps: None,
                layers: 1,
                border: "0".to_string(),
                footprint: None,
                resolution: "full",
                threshold: None,
                ao_estimator: BEVY_AO_ESTIMATOR,
            },
        }
    }
}

/// The headless app every scene is rendered in, with our AO and the render diagnostics.
pub(crate) fn headless_app() -> App {
    app_with(false)
}

/// The app the depth texel reads are counted in: [`headless_app`] with
/// [`TexelReadCountPlugin`], whose atomic per read slows the stages, so nothing is timed
/// in it.
pub(crate) fn counting_app() -> App {
    app_with(true)
}

fn app_with(counting: bool) -> App {
    let mut app = App::new();
    // Scenes may be given as paths anywhere on disk.
    let plugins = support::headless_plugins().set(AssetPlugin {
        unapproved_path_mode: bevy::asset::UnapprovedPathMode::Allow,
        ..default()
    });
    if counting {
        // The timing app set the process's one logger.
        app.add_plugins((
            plugins.disable::<bevy::log::LogPlugin>(),
            MultiLayerSsaoPlugin,
            TexelReadCountPlugin,
        ));
    } else {
        app.add_plugins((plugins, MultiLayerSsaoPlugin, RenderDiagnosticsPlugin));
    }
    support::finish_headless(&mut app);
    app
}

/// Frames a configuration renders in the counting app before its count is read: as many
/// as the timed frames' warm-up, so that the automatic layer count and the dual
/// resolution's refine list have settled as they had when timed.
const COUNTED_AFTER_FRAMES: usize = WARMUP_FRAMES;
/// Frames the count may take to come back (the readback maps a frame or two later).
const COUNT_READBACK_FRAMES: usize = 10;

/// Depth texels each of our configurations reads per viewport pixel per frame on the
/// scene loaded in `app` (a [`counting_app`]), by configuration name; Bevy's SSAO rows
/// have none.
pub(crate) fn count_texel_reads(
    app: &mut App,
    setup: &SceneSetup,
    args: &Args,
    configs: &[Config],
) -> Vec<(String, f64)> {
    let camera = spawn_camera(app, setup, args);
    let reads = app.world().resource::<TexelReads>().clone();
    let pixels = f64::from(args.size.x * args.size.y);
    let mut counts = Vec::new();
    for config in configs {
        if matches!(config.method, Method::Bevy(_)) {
            continue;
        }
        apply_method(app, camera.entity, &config.method, setup.radius);
        for _ in 0..COUNTED_AFTER_FRAMES {
            support::pump(app);
        }
        // A temporal row reads fewer texels as its history grows (the blur narrows): it is
        // counted where its AO is read, N frames after a reset (the count that comes back
        // first is of that frame or the one before).
        if let Role::Temporal { still_frames } = config.role {
            app.world_mut()
                .entity_mut(camera.entity)
                .insert(bevy_multilayer_ssao::ResetAoHistory);
            for _ in 1..still_frames {
                support::pump(app);
            }
        }
        reads.forget();
        let count = (0..COUNT_READBACK_FRAMES).find_map(|_| {
            support::pump(app);
            reads.last()
        });
        match count {
            Some(count) => counts.push((config.name.clone(), count as f64 / pixels)),
            None => warn!("{}: no texel read count came back", config.name),
        }
    }
    app.world_mut().despawn(camera.entity);
    counts
}

/// Spawns a built-in scene, a named glTF scene or a glTF file and frames the camera.
pub(crate) fn load_scene(app: &mut App, name: &str, args: &Args) -> SceneSetup {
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
        scene.spawn_in_world(world, SceneEntity);
        return SceneSetup {
            name: scene_name,
            eye,
            target,
            radius: args.radius.unwrap_or(BEVY_SSAO_RADIUS),
        };
    }

    // A glTF scene known by name loads as a glTF path given to `--scene` does, and is
    // not among the built-in scenes run without `--scene`.
    if let Some(path) = support::named_gltf(name) {
        let path = path.unwrap_or_else(|missing| usage(&missing));
        return load_gltf(app, path, name.to_string(), args);
    }

    if !support::is_gltf_path(name) {
        usage(&format!(
            "unknown scene `{name}`: use corner, nave, grass, still_life, corridor, foliage, flight_helmet or a .gltf/.glb path"
        ));
    }
    let scene_name = Path::new(name)
        .file_stem()
        .map_or_else(|| "gltf".into(), |s| s.to_string_lossy().into_owned());
    load_gltf(app, name, scene_name, args)
}

/// Spawns the glTF file at `path` as the scene `name` and, unless `--camera` is given,
/// frames the camera from its bounding box; the radius is 5 % of the box's diagonal
/// unless `--radius` is given.
fn load_gltf(app: &mut App, path: &str, name: String, args: &Args) -> SceneSetup {
    let loaded = support::spawn_gltf(app.world_mut(), path, SceneEntity)
        .and_then(|handle| support::wait_until_loaded(app, &handle));
    let path = Path::new(path);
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
        name,
        eye,
        target,
        radius: args.radius.unwrap_or(diagonal * 0.05),
    }
}

/// Measures every configuration on the scene: its references, then each configuration's
/// rows against them, then the strip.
pub(crate) fn run_scene(
    app: &mut App,
    setup: &SceneSetup,
    args: &Args,
    configs: &[Config],
    cache: &ReferenceCache,
    strips: &mut Vec<Strip>,
    temporal: &mut crate::temporal::TemporalResults,
) -> Vec<Row> {
    let camera = spawn_camera(app, setup, args);
    let references = render_references(app, camera.entity, setup, args, cache);
    let bands: Vec<metrics::Bands> = references
        .iter()
        .map(|(_, r)| metrics::Bands::new(r))
        .collect();
    let run = SceneRun {
        setup,
        size: args.size,
        dir: args.out.join(&setup.name),
        camera,
        references,
        bands,
    };
    let sky = write_references(&run);

    let mut strip_images = StripImages {
        lit_without_ao: support::read_color(app, run.camera.target.clone()),
        lit_ours: None,
        ao_ours: None,
        lit_bevy: None,
    };
    let mut rows = Vec::new();
    for config in configs {
        if !support::msaa_supported(app.world(), config.msaa.samples()) {
            println!(
                "  {:<22} skipped: this device cannot render {} samples per pixel",
                config.name,
                config.msaa.samples()
            );
            continue;
        }
        rows.extend(run_config(app, &run, config, &mut strip_images));
    }
    if crate::configs::measures_budgets(&args.configs) {
        let budget_rows = run_budgets(app, &run, &rows);
        rows.extend(budget_rows);
    }
    // The measures over time run without MSAA, whichever configuration ran last.
    app.world_mut()
        .entity_mut(run.camera.entity)
        .insert(Msaa::Off);
    if crate::configs::measures_over_time(&args.configs) {
        let capture = &run.camera.capture;
        temporal.flicker.extend(crate::temporal::measure_flicker(
            app,
            run.camera.entity,
            capture,
            setup,
            &sky,
        ));
        if args.scene.is_some() || crate::temporal::PATH_SCENES.contains(&setup.name.as_str()) {
            let frames = crate::temporal::run_motion(
                app,
                run.camera.entity,
                capture,
                setup,
                args,
                cache,
                crate::temporal::Motion::Camera,
            );
            temporal.paths.push((setup.name.clone(), frames));
        }
    }
    app.world_mut().despawn(run.camera.entity);

    strips.push(write_strip(&run, &sky, &strip_images));
    rows
}

/// The moving object on the loaded [`MOVING_SCENE`](crate::temporal::MOVING_SCENE),
/// through a camera of its own.
pub(crate) fn run_moving_object(
    app: &mut App,
    setup: &SceneSetup,
    args: &Args,
    cache: &ReferenceCache,
) -> Vec<crate::temporal::PathFrame> {
    let camera = spawn_camera(app, setup, args);
    let motion = crate::temporal::Motion::moving_object(app);
    let frames = crate::temporal::run_motion(
        app,
        camera.entity,
        &camera.capture,
        setup,
        args,
        cache,
        motion,
    );
    app.world_mut().despawn(camera.entity);
    frames
}

/// Spawns the scene's camera, rendering into a colour image and capturing our AO, and
/// renders a few frames before anything is read from it.
fn spawn_camera(app: &mut App, setup: &SceneSetup, args: &Args) -> SceneCamera {
    let size = args.size;
    let target = support::render_target(
        &mut app.world_mut().resource_mut::<Assets<Image>>(),
        size.x,
        size.y,
    );
    let capture = app
        .world_mut()
        .resource_mut::<Assets<Image>>()
        .add(AoCapture::new_image(size.x, size.y));
    let entity = app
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
            AoCapture {
                image: capture.clone(),
            },
            SceneEntity,
        ))
        .id();
    for _ in 0..3 {
        support::pump(app);
    }
    SceneCamera {
        entity,
        target,
        capture,
    }
}

/// The scene's references seen through `camera`, cosine-weighted first, then the HBAO
/// definition; traced, or read from `cache`.
fn render_references(
    app: &mut App,
    camera: Entity,
    setup: &SceneSetup,
    args: &Args,
    cache: &ReferenceCache,
) -> Vec<(Estimator, Reference)> {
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
    [Estimator::Cosine, Estimator::Hbao]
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
        .collect()
}

/// Writes the scene's references and its sky mask, and returns the mask.
fn write_references(run: &SceneRun<'_>) -> Vec<bool> {
    for (estimator, reference) in &run.references {
        write_or_warn(images::write_ao_png(
            &run.dir.join(format!("reference_{}.png", estimator.name())),
            run.size,
            &reference.ao,
        ));
    }
    let cosine = run.cosine();
    let sky: Vec<bool> = (0..cosine.ao.len()).map(|i| cosine.is_sky(i)).collect();
    write_or_warn(images::write_mask_png(
        &run.dir.join("sky.png"),
        run.size,
        &sky,
    ));
    sky
}

/// Puts `method`'s AO on `camera` in place of the previous configuration's (ours with the
/// scene's `radius`), and returns the spans that time it.
pub(crate) fn apply_method(
    app: &mut App,
    camera: Entity,
    method: &Method,
    radius: f32,
) -> Vec<&'static str> {
    let mut entity = app.world_mut().entity_mut(camera);
    entity.remove::<(MultiLayerSsao, ScreenSpaceAmbientOcclusion)>();
    match method {
        Method::Ours(settings) => {
            entity.insert(MultiLayerSsao {
                radius,
                ..settings.clone()
            });
            diagnostics::AO_SPANS.to_vec()
        }
        Method::Bevy(quality_level) => {
            entity.insert(ScreenSpaceAmbientOcclusion {
                quality_level: *quality_level,
                ..default()
            });
            vec!["ssao"]
        }
    }
}

/// Renders `config` on the scene's camera and returns its rows, one per reference: its GPU
/// times, and its AO (written to `ao_<config>.png`) compared with each reference. Keeps
/// the images of `balanced` and `bevy_high` that the strip shows.
fn run_config(
    app: &mut App,
    run: &SceneRun<'_>,
    config: &Config,
    strip_images: &mut StripImages,
) -> Vec<Row> {
    let mut spans = apply_method(app, run.camera.entity, &config.method, run.setup.radius);
    // Every configuration sets the camera's MSAA, so none inherits the previous one's.
    app.world_mut()
        .entity_mut(run.camera.entity)
        .insert(config.msaa);
    let columns = ConfigColumns::of(&config.method);
    // Bevy's depth prepass is measured alongside, and not counted in the AO's time.
    spans.push(PREPASS_SPAN);
    let mut measured = support::measure(app, &spans, WARMUP_FRAMES, MEASURED_FRAMES);
    // A temporal row's AO is read after N frames of a still camera, from a reset history
    // (its time is per frame, measured above like every row's).
    if let Role::Temporal { still_frames } = config.role {
        app.world_mut()
            .entity_mut(run.camera.entity)
            .insert(bevy_multilayer_ssao::ResetAoHistory);
        // The reset frame is the first; the readback below reads the N-th.
        for _ in 1..still_frames {
            support::pump(app);
        }
    }
    let (prepass_ms, gpu_ms) = prepass_and_total(&mut measured);
    let stage_ms = match &config.method {
        Method::Ours(_) => measured.span_ms.clone(),
        Method::Bevy(_) => Vec::new(),
    };
    let refined_fraction = (columns.resolution == "dual").then(|| {
        app.world()
            .resource::<bevy::diagnostic::DiagnosticsStore>()
            .get(&diagnostics::REFINED_FRACTION)
            .and_then(|d| d.value())
            .unwrap_or(f64::NAN)
    });
    let layers_in_use =
        matches!(&config.method, Method::Ours(s) if s.layers.auto_count).then(|| {
            app.world()
                .resource::<bevy::diagnostic::DiagnosticsStore>()
                .get(&diagnostics::LAYERS_IN_USE)
                .and_then(|d| d.value())
                .unwrap_or(f64::NAN)
        });
    let ao = support::read_r32(app, run.camera.capture.clone());
    write_or_warn(images::write_ao_png(
        &run.dir.join(format!("ao_{}.png", config.name)),
        run.size,
        &ao,
    ));
    if config.name == BALANCED {
        strip_images.lit_ours = Some(support::read_color(app, run.camera.target.clone()));
        strip_images.ao_ours = Some(ao.clone());
    } else if config.name == BEVY_HIGH {
        strip_images.lit_bevy = Some(support::read_color(app, run.camera.target.clone()));
    }
    let rows = rows_against_references(
        run,
        &ao,
        &RowParts {
            config: config.name.clone(),
            columns,
            refined_fraction,
            layers_in_use,
            stage_ms,
            prepass_ms,
            gpu_ms,
            budget: None,
        },
    );
    // The row against the cosine-weighted reference, the first.
    let m = &rows[0].metrics;
    println!(
        "  {:22} gpu {:>9} ms  rmse {:.4}  bias {:+.4}  ssim {:.3}",
        config.name,
        gpu_ms.map_or_else(|| "-".into(), |g| format!("{g:.2}")),
        m.rmse,
        m.bias,
        m.ssim
    );
    rows
}

/// Takes the prepass's span off the end of `measured` (where the callers put it), and
/// returns its time and the sum of the rest. The stages a mode does not run have no time;
/// none at all means no timestamps.
fn prepass_and_total(measured: &mut support::Measurement) -> (Option<f64>, Option<f64>) {
    let prepass_ms = measured.span_ms.pop().flatten();
    let total = measured
        .span_ms
        .iter()
        .flatten()
        .copied()
        .reduce(|a, b| a + b);
    (prepass_ms, total)
}

/// What a configuration's rows share: all but the reference and the metrics against it.
struct RowParts {
    config: String,
    columns: ConfigColumns,
    refined_fraction: Option<f64>,
    layers_in_use: Option<f64>,
    stage_ms: Vec<Option<f64>>,
    prepass_ms: Option<f64>,
    gpu_ms: Option<f64>,
    budget: Option<BudgetChoice>,
}

/// One row per reference of `run`, with `ao`'s metrics against it (the cosine-weighted
/// reference's first).
fn rows_against_references(run: &SceneRun<'_>, ao: &[f32], parts: &RowParts) -> Vec<Row> {
    let columns = &parts.columns;
    run.references
        .iter()
        .zip(&run.bands)
        .map(|((estimator, reference), bands)| Row {
            scene: run.setup.name.clone(),
            config: parts.config.clone(),
            method: columns.method,
            directions: columns.directions,
            steps: columns.steps,
            footprint: columns.footprint,
            resolution: columns.resolution,
            threshold: columns.threshold,
            refined_fraction: parts.refined_fraction,
            layers_in_use: parts.layers_in_use,
            stage_ms: parts.stage_ms.clone(),
            prepass_ms: parts.prepass_ms,
            fetches_per_pixel: None,
            layers: columns.layers,
            border: columns.border.clone(),
            radius: run.setup.radius,
            size: run.size,
            gpu_ms: parts.gpu_ms,
            metrics: metrics::compare(ao, reference, bands),
            estimator: *estimator,
            ao_estimator: columns.ao_estimator,
            budget: parts.budget.clone(),
        })
        .collect()
}

/// The budget rows ([`BUDGETS`](crate::configs::BUDGETS)): the default preset under an
/// [`SsaoBudget`] over the default ladder, at a multiple of a row's GPU time in `rows`
/// (this run's), calibrated and settled, then measured like every row (the temporal rung
/// after 16 still frames, as its ladder row is); the rung it is on at the end is named in
/// the row.
fn run_budgets(app: &mut App, run: &SceneRun<'_>, rows: &[Row]) -> Vec<Row> {
    use bevy_multilayer_ssao::{BudgetPhase, SsaoBudget, SsaoBudgetStatus};
    let camera = run.camera.entity;
    let mut budget_rows = Vec::new();
    let mut budget_ao = Vec::new();
    for (name, factor, base) in crate::configs::BUDGETS {
        let Some(base_ms) = rows
            .iter()
            .find(|r| r.config == base && r.estimator == Estimator::Cosine)
            .and_then(|r| r.gpu_ms)
        else {
            continue;
        };
        let budget_ms = factor * base_ms;
        let mut spans = apply_method(
            app,
            camera,
            &Method::Ours(MultiLayerSsao::BALANCED),
            run.setup.radius,
        );
        app.world_mut()
            .entity_mut(camera)
            .insert((Msaa::Off, SsaoBudget::new(budget_ms as f32)));
        // The calibration, then two windows for the controller's corrections.
        for _ in 0..400 {
            support::pump(app);
            let status = app.world().get::<SsaoBudgetStatus>(camera).unwrap();
            if status.phase() == BudgetPhase::Settled {
                break;
            }
        }
        for _ in 0..2 * (SsaoBudget::WINDOW_FRAMES + SsaoBudget::SETTLE_FRAMES + 4) {
            support::pump(app);
        }
        spans.push(PREPASS_SPAN);
        let rung_name = |app: &App| {
            let world = app.world();
            let status = world.get::<SsaoBudgetStatus>(camera).unwrap();
            let budget = world.get::<SsaoBudget>(camera).unwrap();
            let name = budget
                .rung(status)
                .map_or_else(|| "none".to_string(), |rung| rung.name.to_string());
            (name, status.rung_changes())
        };
        let (rung_before, changes_before) = rung_name(app);
        let mut measured = support::measure(app, &spans, WARMUP_FRAMES, MEASURED_FRAMES);
        let (prepass_ms, gpu_ms) = prepass_and_total(&mut measured);
        app.world_mut()
            .entity_mut(camera)
            .insert(bevy_multilayer_ssao::ResetAoHistory);
        for _ in 1..16 {
            support::pump(app);
        }
        // A change of rung while the row was measured shows as both rungs: its time and AO
        // may be either's.
        let rung = match rung_name(app) {
            (after, changes) if changes == changes_before => after,
            (after, _) => format!("{rung_before}→{after}"),
        };
        let world = app.world();
        let status = world.get::<SsaoBudgetStatus>(camera).unwrap();
        let budget = world.get::<SsaoBudget>(camera).unwrap();
        // The last median measured on the rung it is on (`gpu_ms` may be the rung it
        // just left).
        let own_ms = status
            .rung()
            .and_then(|index| status.rung_gpu_ms(index))
            .map(f64::from);
        let rungs_ms = budget
            .ladder
            .iter()
            .enumerate()
            .map(|(index, rung)| match status.rung_gpu_ms(index) {
                Some(ms) => format!("{} {ms:.2}", rung.name),
                None => format!("{} –", rung.name),
            })
            .collect::<Vec<_>>()
            .join(" · ");
        let settings = world.get::<MultiLayerSsao>(camera).unwrap().clone();
        let ao = support::read_r32(app, run.camera.capture.clone());
        write_or_warn(images::write_ao_png(
            &run.dir.join(format!("ao_{name}.png")),
            run.size,
            &ao,
        ));
        budget_ao.push(images::ao_to_rgba(&ao));
        app.world_mut().entity_mut(camera).remove::<SsaoBudget>();
        let columns = ConfigColumns::of(&Method::Ours(settings));
        budget_rows.extend(rows_against_references(
            run,
            &ao,
            &RowParts {
                config: name.to_string(),
                columns,
                refined_fraction: None,
                layers_in_use: None,
                stage_ms: measured.span_ms.clone(),
                prepass_ms,
                gpu_ms,
                budget: Some(BudgetChoice {
                    budget_ms,
                    rung: rung.clone(),
                    own_ms,
                    rungs_ms: rungs_ms.clone(),
                }),
            },
        ));
        let m = &budget_rows[budget_rows.len() - run.references.len()].metrics;
        println!(
            "  {name:22} gpu {:>9} ms  rmse {:.4}  budget {budget_ms:.2} ms: {rung} (by its own timer {}; rungs {rungs_ms})",
            gpu_ms.map_or_else(|| "-".into(), |g| format!("{g:.2}")),
            m.rmse,
            own_ms.map_or_else(|| "-".into(), |g| format!("{g:.2} ms")),
        );
    }
    // `budget_strip.png`: the AO under each budget, from the smallest, then the reference.
    if !budget_ao.is_empty() {
        let reference = images::ao_to_rgba(&run.cosine().ao);
        let mut panels: Vec<&[[u8; 4]]> = budget_ao.iter().map(Vec::as_slice).collect();
        panels.push(&reference);
        let (strip_size, strip) = images::strip(run.size, &panels);
        write_or_warn(images::write_rgb_png(
            &run.dir.join("budget_strip.png"),
            strip_size,
            &strip,
        ));
    }
    budget_rows
}

/// Writes the scene's strip, `strip.png`: no AO | Bevy SSAO High | ours (default preset) |
/// reference | error of ours.
fn write_strip(run: &SceneRun<'_>, sky: &[bool], strip_images: &StripImages) -> Strip {
    let size = run.size;
    let cosine = run.cosine();
    // no AO | Bevy SSAO High | ours (default preset) | reference | error of ours
    let reference_rgba = images::ao_to_rgba(&cosine.ao);
    let geometry: Vec<bool> = sky.iter().map(|s| !s).collect();
    let heat = strip_images
        .ao_ours
        .as_ref()
        .map(|ao| images::error_heat_map(ao, &cosine.ao, &geometry, 0.3));
    let blank = vec![[0, 0, 0, 255]; (size.x * size.y) as usize];
    let panels: Vec<&[[u8; 4]]> = vec![
        &strip_images.lit_without_ao,
        strip_images.lit_bevy.as_deref().unwrap_or(&blank),
        strip_images.lit_ours.as_deref().unwrap_or(&blank),
        &reference_rgba,
        heat.as_deref().unwrap_or(&blank),
    ];
    let (strip_size, strip) = images::strip(size, &panels);
    let path = run.dir.join("strip.png");
    write_or_warn(images::write_rgb_png(&path, strip_size, &strip));
    Strip {
        scene: run.setup.name.clone(),
        path,
    }
}

pub(crate) fn write_or_warn(result: std::io::Result<()>) {
    if let Err(error) = result {
        eprintln!("tradeoff: could not write an image: {error}");
    }
}
