//! GPU time of each stage of our AO, next to Bevy's built-in SSAO at each quality level,
//! on the showcase scene, all in one process on one device.
//!
//! ```text
//! cargo run --example benchmark -- [--size 640x360] [--frames 24]
//! ```
//!
//! Then the footprint clamp's effect on a close-up with 32 × 32 samples, with one depth
//! layer and with three.
//!
//! Prints the median over `--frames` frames (after a warm-up) of each stage's
//! `render/<span>/elapsed_gpu`, in milliseconds, the median wall-clock time of a whole
//! frame (update plus waiting for the GPU), and the adapter's name. Compare configurations
//! within one run only: absolute times depend on the machine and its load.
//!
//! `--scaling` prints the scaling table instead: each stage's GPU time at 320×180,
//! 640×360, 1280×720 and 1920×1080 on the dense scenes of about 10 k, 100 k and 1 M
//! triangles (`scenes::DENSE_SCENES`), for `BALANCED` with 1 and 3 layers, and the slopes:
//! the AO stages' time per megapixel, and the peel's per million triangles per layer it
//! draws. `--frames` defaults to 5 there (after 2 warm-up frames).
//!
//! `--capture` prints the layer capture comparison instead: on the same dense scenes at
//! 320×180, `BALANCED` with one layer and a border and with three layers, without and
//! with a border, the layers peeled and captured in one pass (`LayerCapture`), each
//! configuration's summed stages and their ratio to `balanced`'s.
//!
//! On Mesa's lavapipe, timestamps measure CPU execution and work is attributed to spans
//! loosely (a stage's time can land in its neighbour's span); there, compare the sum of
//! the stages and the whole-frame time against the "no AO" row.

#[path = "../tests/common/scenes.rs"]
mod scenes;
#[path = "../tests/common/support/mod.rs"]
mod support;

use bevy::{
    camera::RenderTarget,
    pbr::{ScreenSpaceAmbientOcclusion, ScreenSpaceAmbientOcclusionQualityLevel},
    prelude::*,
    render::{diagnostic::RenderDiagnosticsPlugin, renderer::RenderAdapterInfo},
};
use bevy_multilayer_ssao::{
    DepthLayers, LayerBorder, LayerCapture, MultiLayerSsao, MultiLayerSsaoPlugin, diagnostics,
};

#[derive(Component)]
struct BenchCamera;

enum Config {
    NoAo,
    Ours(&'static str, MultiLayerSsao),
    Bevy(&'static str, ScreenSpaceAmbientOcclusionQualityLevel),
}

fn main() {
    if support::has_flag("--scaling") {
        scaling();
        return;
    }
    if support::has_flag("--capture") {
        capture_comparison();
        return;
    }
    let (width, height) = support::arg_value("--size")
        .and_then(|s| support::parse_size(&s))
        .map_or((640, 360), |size| (size.x, size.y));
    let frames: usize = support::arg_value("--frames")
        .and_then(|f| f.parse().ok())
        .unwrap_or(24)
        .max(20);

    let mut app = App::new();
    app.add_plugins((
        support::headless_plugins(),
        MultiLayerSsaoPlugin,
        RenderDiagnosticsPlugin,
    ))
    .add_systems(
        Startup,
        support::spawn_showcase(DirectionalLight {
            illuminance: 4000.0,
            ..default()
        }),
    );
    support::finish_headless(&mut app);
    let adapter = app.world().resource::<RenderAdapterInfo>().name.clone();
    let target = support::render_target(
        &mut app.world_mut().resource_mut::<Assets<Image>>(),
        width,
        height,
    );

    use ScreenSpaceAmbientOcclusionQualityLevel as Q;
    let configs = [
        Config::NoAo,
        Config::Ours("ours fast", MultiLayerSsao::FAST),
        Config::Ours("ours balanced", MultiLayerSsao::BALANCED),
        Config::Ours("ours quality", MultiLayerSsao::QUALITY),
        Config::Ours(
            "ours quality, one layer, no border",
            MultiLayerSsao {
                layers: DepthLayers {
                    count: 1,
                    border: LayerBorder::NONE,
                    ..MultiLayerSsao::QUALITY.layers
                },
                ..MultiLayerSsao::QUALITY
            },
        ),
        Config::Bevy("bevy low", Q::Low),
        Config::Bevy("bevy medium", Q::Medium),
        Config::Bevy("bevy high", Q::High),
        Config::Bevy("bevy ultra", Q::Ultra),
    ];

    println!("showcase scene, {width}x{height}, median of {frames} frames, adapter: {adapter}");
    println!("| configuration | stage | time (ms) |");
    println!("|---|---|---|");
    for config in configs {
        let world = app.world_mut();
        support::despawn_all::<BenchCamera>(world);
        let mut camera = world.spawn((
            Camera3d::default(),
            RenderTarget::from(target.clone()),
            scenes::showcase().camera_transform(),
            bevy::render::view::Msaa::Off,
            BenchCamera,
        ));
        let (name, spans): (&str, Vec<&str>) = match config {
            Config::NoAo => ("no AO", Vec::new()),
            Config::Ours(name, settings) => {
                camera.insert(settings);
                (name, diagnostics::AO_SPANS.to_vec())
            }
            Config::Bevy(name, quality_level) => {
                camera.insert(ScreenSpaceAmbientOcclusion {
                    quality_level,
                    ..default()
                });
                (name, vec!["ssao"])
            }
        };
        // Warm up (pipelines, caches), then measure from a clean history.
        let measured = support::measure(&mut app, &spans, 6, frames);
        let mut total = 0.0;
        for (span, ms) in spans.iter().zip(&measured.span_ms) {
            match ms {
                Some(ms) => {
                    total += ms;
                    println!("| {name} | {span} | {ms:.3} |");
                }
                None => println!("| {name} | {span} | no GPU timestamps |"),
            }
        }
        if spans.len() > 1 {
            println!("| {name} | sum of stages | {total:.3} |");
        }
        println!(
            "| {name} | whole frame, wall clock | {:.3} |",
            measured.frame_ms
        );
    }

    // Footprint clamping where it matters: a close-up, 32 directions × 32 steps, a kernel
    // of 1.5 world units (most of the screen), clamped to none, 10 % and 5 % of the width.
    let close_up = {
        let scene = scenes::showcase();
        let eye = scene.target + (scene.eye - scene.target) * 0.45;
        Transform::from_translation(eye).looking_at(scene.target, Vec3::Y)
    };
    let heavy = MultiLayerSsao {
        directions: 32,
        steps: 32,
        radius: 1.5,
        ..MultiLayerSsao::BALANCED
    };
    println!();
    println!(
        "footprint clamp, close-up of the showcase scene, 32 directions x 32 steps, radius 1.5"
    );
    println!("| layers | clamp | occlusion (ms) | whole frame, wall clock (ms) |");
    println!("|---|---|---|---|");
    // One layer, and three as in the paper's experiment.
    let mut runs = vec![("-", "no AO", None)];
    for (layers, label) in [(1, "1"), (3, "3")] {
        for (clamp, max_footprint) in [("none", None), ("10 %", Some(0.1)), ("5 %", Some(0.05))] {
            runs.push((
                label,
                clamp,
                Some(MultiLayerSsao {
                    layers: DepthLayers {
                        count: layers,
                        ..heavy.layers
                    },
                    max_footprint,
                    ..heavy.clone()
                }),
            ));
        }
    }
    for (layers, name, settings) in runs {
        let world = app.world_mut();
        support::despawn_all::<BenchCamera>(world);
        let mut camera = world.spawn((
            Camera3d::default(),
            RenderTarget::from(target.clone()),
            close_up,
            bevy::render::view::Msaa::Off,
            BenchCamera,
        ));
        let spans = if let Some(settings) = settings {
            camera.insert(settings);
            vec![diagnostics::OCCLUSION_SPAN]
        } else {
            Vec::new()
        };
        let measured = support::measure(&mut app, &spans, 6, frames);
        let occlusion = measured
            .span_ms
            .first()
            .copied()
            .flatten()
            .map_or_else(|| "-".into(), |ms| format!("{ms:.3}"));
        println!(
            "| {layers} | {name} | {occlusion} | {:.3} |",
            measured.frame_ms
        );
    }
}

/// The sizes of the scaling table.
const SCALING_SIZES: [(u32, u32); 4] = [(320, 180), (640, 360), (1280, 720), (1920, 1080)];

/// The AO stages, whose work follows the pixel count: every span but the peel's.
fn ao_spans() -> Vec<&'static str> {
    diagnostics::AO_SPANS
        .iter()
        .copied()
        .filter(|span| *span != diagnostics::PEEL_SPAN)
        .collect()
}

/// Least-squares slope of `y` over `x`.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
    });
    if sxx > 0.0 { sxy / sxx } else { f64::NAN }
}

/// A headless app with the plugin and GPU timings, and its adapter's name, for the dense
/// scenes' tables.
fn dense_scene_app() -> (App, String) {
    let mut app = App::new();
    app.add_plugins((
        support::headless_plugins(),
        MultiLayerSsaoPlugin,
        RenderDiagnosticsPlugin,
    ));
    support::finish_headless(&mut app);
    let adapter = app.world().resource::<RenderAdapterInfo>().name.clone();
    (app, adapter)
}

/// Replaces the app's scene with the dense scene `name` and a sun; returns its triangle
/// count and its camera pose.
fn spawn_dense_scene(app: &mut App, name: &'static str, triangles: u32) -> (usize, Transform) {
    let scene = scenes::dense_relief(name, triangles);
    let triangles = scene
        .objects
        .iter()
        .map(|o| o.mesh.indices().map_or(0, |i| i.len() / 3))
        .sum();
    let pose = scene.camera_transform();
    let world = app.world_mut();
    support::despawn_all::<Name>(world);
    scene.spawn_in_world(world, Name::new("scene"));
    world.spawn((
        DirectionalLight::default(),
        Transform::from_xyz(3.0, 6.0, 4.0).looking_at(Vec3::ZERO, Vec3::Y),
        Name::new("sun"),
    ));
    (triangles, pose)
}

/// Every AO span's median GPU time over `frames` frames (after 2) of one camera with
/// `settings` at `pose`, rendering into `target`, in place of the previous one.
fn measure_dense(
    app: &mut App,
    target: &Handle<Image>,
    pose: Transform,
    settings: &MultiLayerSsao,
    frames: usize,
) -> support::Measurement {
    let world = app.world_mut();
    support::despawn_all::<BenchCamera>(world);
    world.spawn((
        Camera3d::default(),
        RenderTarget::from(target.clone()),
        pose,
        bevy::render::view::Msaa::Off,
        settings.clone(),
        BenchCamera,
    ));
    support::measure(app, &diagnostics::AO_SPANS, 2, frames)
}

/// `--capture`: the layers peeled and captured in one pass on the dense scenes at
/// 320×180, each configuration's stages summed and over `balanced`'s in the same run.
fn capture_comparison() {
    let frames: usize = support::arg_value("--frames")
        .and_then(|f| f.parse().ok())
        .unwrap_or(5)
        .max(1);
    let (mut app, adapter) = dense_scene_app();
    let with = |count, border, capture| MultiLayerSsao {
        layers: DepthLayers {
            count,
            border,
            capture,
            ..MultiLayerSsao::BALANCED.layers
        },
        ..MultiLayerSsao::BALANCED
    };
    let (peel, single) = (LayerCapture::DepthPeeling, LayerCapture::SinglePass);
    let configs = [
        ("balanced", MultiLayerSsao::BALANCED),
        (
            "1 layer, auto border, peeled",
            with(1, LayerBorder::Auto, peel),
        ),
        (
            "1 layer, auto border, single pass",
            with(1, LayerBorder::Auto, single),
        ),
        ("3 layers, peeled", with(3, LayerBorder::NONE, peel)),
        ("3 layers, single pass", with(3, LayerBorder::NONE, single)),
        (
            "3 layers, auto border, peeled",
            with(3, LayerBorder::Auto, peel),
        ),
        (
            "3 layers, auto border, single pass",
            with(3, LayerBorder::Auto, single),
        ),
    ];
    let spans = diagnostics::AO_SPANS;
    let (width, height) = SCALING_SIZES[0];
    println!(
        "dense scenes at {width}x{height}, median of {frames} frames after 2, adapter: {adapter}"
    );
    println!("| scene | triangles | configuration | peel ms | sum of stages ms | × balanced |");
    println!("|---|---|---|---|---|---|");
    for (name, target_triangles) in scenes::DENSE_SCENES {
        let (triangles, pose) = spawn_dense_scene(&mut app, name, target_triangles);
        let target = support::render_target(
            &mut app.world_mut().resource_mut::<Assets<Image>>(),
            width,
            height,
        );
        let mut balanced = None;
        for (config, settings) in &configs {
            let measured = measure_dense(&mut app, &target, pose, settings, frames);
            let total: f64 = measured.span_ms.iter().flatten().sum();
            let balanced = *balanced.get_or_insert(total);
            let peel = spans
                .iter()
                .position(|s| *s == diagnostics::PEEL_SPAN)
                .and_then(|i| measured.span_ms[i])
                .map_or_else(|| "-".into(), |ms| format!("{ms:.3}"));
            println!(
                "| {name} | {triangles} | {config} | {peel} | {total:.3} | {:.2} |",
                total / balanced
            );
        }
        app.world_mut()
            .resource_mut::<Assets<Image>>()
            .remove(&target);
    }
}

/// `--scaling`: each stage's GPU time over sizes and triangle counts, and the slopes.
fn scaling() {
    let frames: usize = support::arg_value("--frames")
        .and_then(|f| f.parse().ok())
        .unwrap_or(5)
        .max(1);
    let (mut app, adapter) = dense_scene_app();
    let three_layers = MultiLayerSsao {
        layers: DepthLayers {
            count: 3,
            ..MultiLayerSsao::BALANCED.layers
        },
        ..MultiLayerSsao::BALANCED
    };
    let configs = [
        ("balanced", MultiLayerSsao::BALANCED),
        ("balanced, 3 layers", three_layers),
    ];
    let spans = diagnostics::AO_SPANS;
    println!("dense scenes, median of {frames} frames after 2, adapter: {adapter}");
    println!(
        "| scene | triangles | size | configuration | {} | sum of stages | whole frame, wall clock |",
        spans.join(" | ")
    );
    println!("|---|---|---|---|{}---|---|", "---|".repeat(spans.len()));
    // (megapixels, AO stages' ms) of one layer on the middle scene, and (million
    // triangles, peel ms per peeled layer) of three layers at the smallest size.
    let (mut per_pixel, mut per_triangle) = (Vec::new(), Vec::new());
    for (name, target_triangles) in scenes::DENSE_SCENES {
        let (triangles, pose) = spawn_dense_scene(&mut app, name, target_triangles);
        for (width, height) in SCALING_SIZES {
            let target = support::render_target(
                &mut app.world_mut().resource_mut::<Assets<Image>>(),
                width,
                height,
            );
            for (config, settings) in &configs {
                let measured = measure_dense(&mut app, &target, pose, settings, frames);
                let cells: Vec<String> = measured
                    .span_ms
                    .iter()
                    .map(|ms| ms.map_or_else(|| "-".into(), |ms| format!("{ms:.3}")))
                    .collect();
                let stage = |span: &str| {
                    spans
                        .iter()
                        .position(|s| *s == span)
                        .and_then(|i| measured.span_ms[i])
                        .unwrap_or(0.0)
                };
                let total: f64 = measured.span_ms.iter().flatten().sum();
                println!(
                    "| {name} | {triangles} | {width}x{height} | {config} | {} | {total:.3} | {:.3} |",
                    cells.join(" | "),
                    measured.frame_ms
                );
                let megapixels = (width * height) as f64 / 1e6;
                if settings.layers.count == 1 && name == scenes::DENSE_SCENES[1].0 {
                    let ao: f64 = ao_spans().iter().map(|s| stage(s)).sum();
                    per_pixel.push((megapixels, ao));
                }
                if settings.layers.count == 3 && (width, height) == SCALING_SIZES[0] {
                    // The peel draws the scene once per layer, the first included (whose
                    // inside is then replaced by the prepass depth).
                    let peeled = settings.layers.count as f64;
                    per_triangle.push((
                        triangles as f64 / 1e6,
                        stage(diagnostics::PEEL_SPAN) / peeled,
                    ));
                }
            }
            app.world_mut()
                .resource_mut::<Assets<Image>>()
                .remove(&target);
        }
    }
    println!();
    println!(
        "AO stages (all but the peel), balanced, {}: {:.3} ms per megapixel",
        scenes::DENSE_SCENES[1].0,
        slope(&per_pixel)
    );
    println!(
        "peel, 3 layers at {}x{}: {:.3} ms per million triangles per peeled layer",
        SCALING_SIZES[0].0,
        SCALING_SIZES[0].1,
        slope(&per_triangle)
    );
}
