//! A room corner with a table, boxes and a sphere, lit by ambient light and a sun, with
//! `MultiLayerSsao` on the camera.
//!
//! ```text
//! cargo run --example showcase                                # a window
//! cargo run --example showcase -- --headless --out ao.png     # no display needed
//! ```
//!
//! In the window: `1` to `6` switch scenes (showcase, corner, nave, grass, still_life,
//! corridor), `Space` switches the AO on and off, `P` cycles the presets, `V` shows the AO
//! alone, the arrow keys orbit the camera; the panel shows the settings and each stage's
//! GPU time. Options for both modes: `--scene NAME`, `--preset fast|balanced|quality`.
//! Headless options: `--out FILE.png` (default `showcase.png`), `--size WxH` (default
//! 640x360), `--no-ao`, `--debug-view`.

#[path = "../tests/common/scenes.rs"]
mod scenes;
mod support;

use bevy::{
    camera::RenderTarget,
    prelude::*,
    render::view::screenshot::{Screenshot, save_to_disk},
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
            .add_plugins((
                DefaultPlugins,
                MultiLayerSsaoPlugin,
                bevy::render::diagnostic::RenderDiagnosticsPlugin,
            ))
            .insert_resource(PresetIndex(1))
            .insert_resource(CurrentScene(scene_from_args()))
            .add_systems(Startup, (spawn_current_scene, spawn_window_camera).chain())
            .add_systems(Update, (switch_scene, controls, orbit, update_panel))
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
        .insert_resource(CurrentScene(scene_from_args()))
        .add_systems(Startup, spawn_current_scene);
    support::finish_headless(&mut app);

    let world = app.world_mut();
    let target = support::render_target(&mut world.resource_mut::<Assets<Image>>(), width, height);
    let mut camera = world.spawn((
        Camera3d::default(),
        RenderTarget::from(target.clone()),
        current_scene(world).camera_transform(),
        ambient_light(),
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

/// The scenes the keys 1 to 6 select.
const SCENES: [&str; 6] = [
    "showcase",
    "corner",
    "nave",
    "grass",
    "still_life",
    "corridor",
];

/// Index into [`SCENES`] of the scene on screen.
#[derive(Resource)]
struct CurrentScene(usize);

/// Tags the meshes of the scene on screen.
#[derive(Component, Clone)]
struct SceneMesh;

fn scene_from_args() -> usize {
    let name = support::arg_value("--scene").unwrap_or_else(|| "showcase".into());
    SCENES.iter().position(|s| *s == name).unwrap_or_else(|| {
        eprintln!("unknown scene `{name}`: use one of {SCENES:?}");
        std::process::exit(2);
    })
}

fn current_scene(world: &World) -> scenes::Scene {
    scenes::by_name(SCENES[world.resource::<CurrentScene>().0]).unwrap()
}

fn spawn_current_scene(world: &mut World) {
    let scene = current_scene(world);
    world.resource_scope(|world, mut meshes: Mut<Assets<Mesh>>| {
        world.resource_scope(|world, mut materials: Mut<Assets<StandardMaterial>>| {
            let mut commands = world.commands();
            scene.spawn(&mut commands, &mut meshes, &mut materials, SceneMesh);
            commands.spawn((
                sun(),
                Transform::from_xyz(3.0, 6.0, 4.0).looking_at(Vec3::ZERO, Vec3::Y),
                SceneMesh,
            ));
        });
    });
    world.flush();
}

/// Keys 1 to 6 replace the scene and move the camera to its default pose.
fn switch_scene(world: &mut World) {
    let keys = world.resource::<ButtonInput<KeyCode>>();
    let digits = [
        KeyCode::Digit1,
        KeyCode::Digit2,
        KeyCode::Digit3,
        KeyCode::Digit4,
        KeyCode::Digit5,
        KeyCode::Digit6,
    ];
    let Some(index) = digits.iter().position(|k| keys.just_pressed(*k)) else {
        return;
    };
    world.resource_mut::<CurrentScene>().0 = index;
    support::despawn_all::<SceneMesh>(world);
    spawn_current_scene(world);
    let pose = current_scene(world).camera_transform();
    let mut cameras = world.query_filtered::<&mut Transform, With<Camera3d>>();
    for mut transform in cameras.iter_mut(world) {
        *transform = pose;
    }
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

fn spawn_window_camera(
    mut commands: Commands,
    scene: Res<CurrentScene>,
    mut index: ResMut<PresetIndex>,
) {
    let mut camera = commands.spawn((
        Camera3d::default(),
        scenes::by_name(SCENES[scene.0]).unwrap().camera_transform(),
        ambient_light(),
    ));
    if let Some(settings) = settings_from_args() {
        let name = support::arg_value("--preset").unwrap_or_else(|| "balanced".into());
        index.0 = PRESETS.iter().position(|(n, _)| *n == name).unwrap_or(1);
        camera.insert(settings);
    }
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
    scene: Res<CurrentScene>,
    mut cameras: Query<&mut Transform, With<Camera3d>>,
) {
    let target = scenes::by_name(SCENES[scene.0]).unwrap().target;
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
    scene: Res<CurrentScene>,
    store: Res<bevy::diagnostic::DiagnosticsStore>,
    cameras: Query<Option<&MultiLayerSsao>, With<Camera3d>>,
    mut panel: Query<&mut Text, With<Panel>>,
) {
    let Ok(settings) = cameras.single() else {
        return;
    };
    let gpu_ms = |span: &str| {
        store
            .get(&bevy_multilayer_ssao::diagnostics::elapsed_gpu_path(span))
            .and_then(|d| d.smoothed())
            .map_or_else(|| "-".to_string(), |ms| format!("{ms:.2} ms"))
    };
    let keys = "[1-6] scene  [Space] AO on/off  [P] preset  [V] debug view  [arrows] orbit";
    let text = match settings {
        Some(s) => format!(
            "scene: {}\nMultiLayerSsao: {} ({} directions x {} steps, radius {}, blur {}), view: {:?}\nGPU: hbao {}, blur {}\n{keys}",
            SCENES[scene.0],
            PRESETS[index.0].0,
            s.directions,
            s.steps,
            s.radius,
            s.blur_radius,
            s.debug_view,
            gpu_ms(bevy_multilayer_ssao::diagnostics::HBAO_SPAN),
            gpu_ms(bevy_multilayer_ssao::diagnostics::BLUR_SPAN),
        ),
        None => format!("scene: {}\nAO off\n{keys}", SCENES[scene.0]),
    };
    for mut panel in &mut panel {
        panel.0.clone_from(&text);
    }
}
