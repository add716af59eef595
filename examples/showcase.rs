//! A room corner with a table, boxes and a sphere, lit by ambient light and a sun, with
//! `MultiLayerSsao` on the camera.
//!
//! ```text
//! cargo run --example showcase                                # a window
//! cargo run --example showcase -- --headless --out ao.png     # no display needed
//! ```
//!
//! In the window: `Space` switches the AO on and off, `P` cycles the presets, `V` shows
//! the AO alone, the arrow keys orbit the camera.
//! Headless options: `--out FILE.png` (default `showcase.png`), `--size WxH` (default
//! 640x360), `--preset fast|balanced|quality`, `--no-ao`, `--debug-view`.

#[path = "../tests/common/scenes.rs"]
mod scenes;
mod support;

use bevy::{
    camera::RenderTarget,
    prelude::*,
    render::view::{
        Msaa,
        screenshot::{Screenshot, save_to_disk},
    },
};
use bevy_multilayer_ssao::{MultiLayerSsao, MultiLayerSsaoPlugin, SsaoDebugView};

type Preset = (&'static str, fn() -> MultiLayerSsao);

const PRESETS: [Preset; 3] = [
    ("fast", MultiLayerSsao::fast),
    ("balanced", MultiLayerSsao::balanced),
    ("quality", MultiLayerSsao::quality),
];

fn main() {
    if support::has_flag("--headless") {
        run_headless();
    } else {
        App::new()
            .add_plugins((DefaultPlugins, MultiLayerSsaoPlugin))
            .insert_resource(PresetIndex(1))
            .add_systems(
                Startup,
                (support::spawn_showcase(sun()), spawn_window_camera),
            )
            .add_systems(Update, (controls, orbit, update_panel))
            .run();
    }
}

fn settings_from_args() -> Option<MultiLayerSsao> {
    if support::has_flag("--no-ao") {
        return None;
    }
    let name = support::arg_value("--preset").unwrap_or_else(|| "balanced".into());
    let Some((_, preset)) = PRESETS.iter().find(|(n, _)| *n == name) else {
        eprintln!("unknown preset `{name}`: use fast, balanced or quality");
        std::process::exit(2);
    };
    let mut settings = preset();
    if support::has_flag("--debug-view") {
        settings.debug_view = SsaoDebugView::AmbientOcclusion;
    }
    Some(settings)
}

fn run_headless() {
    let out = support::arg_value("--out").unwrap_or_else(|| "showcase.png".into());
    let (width, height) = support::arg_value("--size")
        .and_then(|s| {
            let (w, h) = s.split_once('x')?;
            Some((w.parse().ok()?, h.parse().ok()?))
        })
        .unwrap_or((640, 360));
    let settings = settings_from_args();

    let mut app = App::new();
    app.add_plugins((support::headless_plugins(), MultiLayerSsaoPlugin))
        .add_systems(Startup, support::spawn_showcase(sun()));
    support::finish_headless(&mut app);

    let world = app.world_mut();
    let target = support::render_target(&mut world.resource_mut::<Assets<Image>>(), width, height);
    let mut camera = world.spawn((
        Camera3d::default(),
        RenderTarget::from(target.clone()),
        scenes::showcase().camera_transform(),
        ambient_light(),
        // The AO needs MSAA off; set it here because the component is inserted below,
        // after `Camera3d` has already brought in its default MSAA.
        Msaa::Off,
    ));
    if let Some(settings) = settings {
        camera.insert(settings);
    }

    // Let meshes, materials and pipelines get ready, then take the picture.
    for _ in 0..4 {
        support::pump(&mut app);
    }
    let _ = std::fs::remove_file(&out);
    app.world_mut()
        .spawn(Screenshot::image(target))
        .observe(save_to_disk(out.clone()));
    for _ in 0..30 {
        support::pump(&mut app);
        if std::fs::metadata(&out).is_ok_and(|m| m.len() > 0) {
            println!("wrote {out} ({width}x{height})");
            return;
        }
    }
    eprintln!("the screenshot was not written");
    std::process::exit(1);
}

fn sun() -> DirectionalLight {
    DirectionalLight {
        illuminance: 4000.0,
        shadow_maps_enabled: true,
        ..default()
    }
}

fn ambient_light() -> AmbientLight {
    AmbientLight {
        color: Color::WHITE,
        brightness: 1500.0,
        ..default()
    }
}

#[derive(Resource)]
struct PresetIndex(usize);

#[derive(Component)]
struct Panel;

fn spawn_window_camera(mut commands: Commands) {
    commands.spawn((
        Camera3d::default(),
        scenes::showcase().camera_transform(),
        ambient_light(),
        MultiLayerSsao::balanced(),
    ));
    commands.spawn((
        Text::default(),
        Node {
            position_type: PositionType::Absolute,
            top: px(8),
            left: px(8),
            ..default()
        },
        Panel,
    ));
}

fn controls(
    mut commands: Commands,
    keys: Res<ButtonInput<KeyCode>>,
    mut index: ResMut<PresetIndex>,
    mut cameras: Query<(Entity, Option<&mut MultiLayerSsao>), With<Camera3d>>,
) {
    for (entity, settings) in &mut cameras {
        match settings {
            Some(mut settings) => {
                if keys.just_pressed(KeyCode::Space) {
                    commands.entity(entity).remove::<MultiLayerSsao>();
                } else if keys.just_pressed(KeyCode::KeyP) {
                    index.0 = (index.0 + 1) % PRESETS.len();
                    let debug_view = settings.debug_view;
                    *settings = MultiLayerSsao {
                        debug_view,
                        ..PRESETS[index.0].1()
                    };
                } else if keys.just_pressed(KeyCode::KeyV) {
                    settings.debug_view = match settings.debug_view {
                        SsaoDebugView::None => SsaoDebugView::AmbientOcclusion,
                        SsaoDebugView::AmbientOcclusion => SsaoDebugView::None,
                    };
                }
            }
            None if keys.just_pressed(KeyCode::Space) => {
                commands.entity(entity).insert(PRESETS[index.0].1());
            }
            None => {}
        }
    }
}

fn orbit(
    keys: Res<ButtonInput<KeyCode>>,
    time: Res<Time>,
    mut cameras: Query<&mut Transform, With<Camera3d>>,
) {
    let target = scenes::showcase().target;
    let speed = time.delta_secs();
    let yaw = speed
        * (keys.pressed(KeyCode::ArrowLeft) as i32 - keys.pressed(KeyCode::ArrowRight) as i32)
            as f32;
    let pitch = speed
        * (keys.pressed(KeyCode::ArrowUp) as i32 - keys.pressed(KeyCode::ArrowDown) as i32) as f32;
    for mut transform in &mut cameras {
        let offset = transform.translation - target;
        let right = transform.right();
        let offset = Quat::from_rotation_y(yaw) * Quat::from_axis_angle(*right, pitch) * offset;
        if offset.normalize().y.abs() < 0.98 {
            *transform = Transform::from_translation(target + offset).looking_at(target, Vec3::Y);
        }
    }
}

fn update_panel(
    index: Res<PresetIndex>,
    cameras: Query<Option<&MultiLayerSsao>, With<Camera3d>>,
    mut panel: Query<&mut Text, With<Panel>>,
) {
    let Ok(settings) = cameras.single() else {
        return;
    };
    let text = match settings {
        Some(s) => format!(
            "MultiLayerSsao: {} ({} directions x {} steps, radius {}, blur {})\nview: {:?}\n[Space] AO off  [P] preset  [V] debug view  [arrows] orbit",
            PRESETS[index.0].0, s.directions, s.steps, s.radius, s.blur_radius, s.debug_view
        ),
        None => "AO off\n[Space] AO on  [arrows] orbit".to_string(),
    };
    for mut panel in &mut panel {
        panel.0.clone_from(&text);
    }
}
