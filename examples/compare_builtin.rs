//! Ours and Bevy's built-in SSAO side by side, from the same camera pose.
//!
//! ```text
//! cargo run --example compare_builtin                               # a window
//! cargo run --example compare_builtin -- --headless --out cmp.png  # no display needed
//! ```
//!
//! Each side is its own camera rendering into an image (so neither depends on viewport
//! offsets); the window shows the two images next to each other. The arrow keys orbit
//! both cameras together. Headless options: `--out FILE.png` (default
//! `compare_builtin.png`), `--size WxH` of each half (default 640x360).

#[path = "../tests/common/scenes.rs"]
mod scenes;
#[path = "../tests/common/support/mod.rs"]
mod support;

use bevy::{
    camera::RenderTarget,
    pbr::{ScreenSpaceAmbientOcclusion, ScreenSpaceAmbientOcclusionQualityLevel},
    prelude::*,
    render::view::Msaa,
};
use bevy_multilayer_ssao::{
    MultiLayerSsao, MultiLayerSsaoPlugin,
    reference::images::{strip, write_rgb_png},
};

/// The two cameras, and the images they render into.
#[derive(Resource)]
struct Halves {
    ours: Handle<Image>,
    builtin: Handle<Image>,
}

#[derive(Component)]
struct ComparedCamera;

fn main() {
    let size = support::arg_value("--size")
        .and_then(|s| support::parse_size(&s))
        .unwrap_or(UVec2::new(640, 360));
    if support::has_flag("--headless") {
        let out = support::arg_value("--out").unwrap_or_else(|| "compare_builtin.png".into());
        let mut app = App::new();
        app.add_plugins((support::headless_plugins(), MultiLayerSsaoPlugin))
            .add_systems(Startup, support::spawn_showcase(sun()));
        support::finish_headless(&mut app);
        let halves = spawn_cameras(app.world_mut(), size);
        for _ in 0..4 {
            support::pump(&mut app);
        }
        let ours = support::read_color(&mut app, halves.ours.clone());
        let builtin = support::read_color(&mut app, halves.builtin.clone());
        let (strip_size, pixels) = strip(size, &[&ours, &builtin]);
        write_rgb_png(std::path::Path::new(&out), strip_size, &pixels)
            .unwrap_or_else(|e| panic!("cannot write {out}: {e}"));
        println!("wrote {out} (left: MultiLayerSsao balanced, right: Bevy SSAO High)");
        return;
    }
    App::new()
        .add_plugins((DefaultPlugins, MultiLayerSsaoPlugin))
        .add_systems(
            Startup,
            (support::spawn_showcase(sun()), move |world: &mut World| {
                let halves = spawn_cameras(world, size);
                spawn_ui(world, &halves);
                world.insert_resource(halves);
            }),
        )
        .add_systems(Update, orbit)
        .run();
}

fn sun() -> DirectionalLight {
    DirectionalLight {
        illuminance: 2500.0,
        shadow_maps_enabled: true,
        ..default()
    }
}

/// Two cameras with the same pose and light, one with our AO, one with Bevy's.
fn spawn_cameras(world: &mut World, size: UVec2) -> Halves {
    let mut images = world.resource_mut::<Assets<Image>>();
    let halves = Halves {
        ours: support::render_target(&mut images, size.x, size.y),
        builtin: support::render_target(&mut images, size.x, size.y),
    };
    let camera = |target: &Handle<Image>| {
        (
            Camera3d::default(),
            RenderTarget::from(target.clone()),
            scenes::showcase().camera_transform(),
            Msaa::Off,
            AmbientLight {
                color: Color::WHITE,
                brightness: 1500.0,
                ..default()
            },
            ComparedCamera,
        )
    };
    world.spawn((camera(&halves.ours), MultiLayerSsao::BALANCED));
    world.spawn((
        camera(&halves.builtin),
        ScreenSpaceAmbientOcclusion {
            quality_level: ScreenSpaceAmbientOcclusionQualityLevel::High,
            ..default()
        },
    ));
    halves
}

fn spawn_ui(world: &mut World, halves: &Halves) {
    world.spawn(Camera2d);
    let half = |image: &Handle<Image>, label: &str| {
        (
            Node {
                width: percent(50),
                flex_direction: FlexDirection::Column,
                ..default()
            },
            children![
                (
                    ImageNode::new(image.clone()),
                    Node {
                        width: percent(100),
                        ..default()
                    }
                ),
                Text::new(label.to_string()),
            ],
        )
    };
    world.spawn((
        Node {
            width: percent(100),
            height: percent(100),
            flex_direction: FlexDirection::Row,
            ..default()
        },
        children![
            half(&halves.ours, "MultiLayerSsao (balanced)"),
            half(&halves.builtin, "Bevy SSAO (High)"),
        ],
    ));
}

fn orbit(
    keys: Res<ButtonInput<KeyCode>>,
    time: Res<Time>,
    mut cameras: Query<&mut Transform, With<ComparedCamera>>,
) {
    let target = scenes::showcase().target;
    let turn = time.delta_secs()
        * (keys.pressed(KeyCode::ArrowLeft) as i32 - keys.pressed(KeyCode::ArrowRight) as i32)
            as f32;
    for mut transform in &mut cameras {
        let offset = Quat::from_rotation_y(turn) * (transform.translation - target);
        *transform = Transform::from_translation(target + offset).looking_at(target, Vec3::Y);
    }
}
