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
//! On Mesa's lavapipe, timestamps measure CPU execution and work is attributed to spans
//! loosely (a stage's time can land in its neighbour's span); there, compare the sum of
//! the stages and the whole-frame time against the "no AO" row.

#[path = "../tests/common/scenes.rs"]
mod scenes;
#[path = "../tests/common/support.rs"]
mod support;

use bevy::{
    camera::RenderTarget,
    pbr::{ScreenSpaceAmbientOcclusion, ScreenSpaceAmbientOcclusionQualityLevel},
    prelude::*,
    render::{diagnostic::RenderDiagnosticsPlugin, renderer::RenderAdapterInfo},
};
use bevy_multilayer_ssao::{MultiLayerSsao, MultiLayerSsaoPlugin, diagnostics};

#[derive(Component)]
struct BenchCamera;

enum Config {
    NoAo,
    Ours(&'static str, MultiLayerSsao),
    Bevy(&'static str, ScreenSpaceAmbientOcclusionQualityLevel),
}

fn main() {
    let (width, height) = support::arg_value("--size")
        .and_then(|s| {
            let (w, h) = s.split_once('x')?;
            Some((w.parse().ok()?, h.parse().ok()?))
        })
        .unwrap_or((640u32, 360u32));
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
                layers: 1,
                border: bevy_multilayer_ssao::SsaoBorder::NONE,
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
    println!("| layers | clamp | hbao (ms) | whole frame, wall clock (ms) |");
    println!("|---|---|---|---|");
    // One layer, and three as in the paper's experiment.
    let mut runs = vec![("-", "no AO", None)];
    for (layers, label) in [(1, "1"), (3, "3")] {
        for (clamp, max_footprint) in [("none", None), ("10 %", Some(0.1)), ("5 %", Some(0.05))] {
            runs.push((
                label,
                clamp,
                Some(MultiLayerSsao {
                    layers,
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
            vec![diagnostics::HBAO_SPAN]
        } else {
            Vec::new()
        };
        let measured = support::measure(&mut app, &spans, 6, frames);
        let hbao = measured
            .span_ms
            .first()
            .copied()
            .flatten()
            .map_or_else(|| "-".into(), |ms| format!("{ms:.3}"));
        println!("| {layers} | {name} | {hbao} | {:.3} |", measured.frame_ms);
    }
}
