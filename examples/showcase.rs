//! Procedural scenes (or your glTF file) with `MultiLayerSsao` on the camera, to explore
//! the speed–quality trade by eye.
//!
//! ```text
//! cargo run --example showcase                                # a window
//! cargo run --example showcase -- --headless --out ao.png     # no display needed
//! cargo run --example showcase -- --scene path/to/model.glb   # your own scene
//! ```
//!
//! In the window: `1` to `7` switch scenes (showcase, corner, nave, grass, still_life,
//! corridor, foliage), `8` opens Khronos' Flight Helmet from `assets/FlightHelmet/`
//! (see `assets/README.md`), `Space` cycles the AO between ours, Bevy's built-in SSAO and
//! none, `C` splits the screen (the right half without AO, then Bevy's SSAO on the left
//! half beside ours, then no split), `A` switches the lighting (ambient light alone, where
//! AO is the only shading, or a sun with a weaker ambient light), `P` cycles the presets,
//! `+`/`-` scale the radius, `R` cycles the resolution (full, half, dual), `[`/`]` step the
//! dual threshold, `W` switches its window, `F` cycles the footprint clamp (none, 10 %,
//! 5 %), `L` cycles the depth layers (1, 2, 3, 4, 8), `N` switches their automatic count (the
//! layers being its maximum), `K` switches how they are captured (peeled, single pass), `T`
//! switches temporal accumulation (16 frames), `B` switches the border (none, auto), `G`
//! steps through GPU-time budgets (none, 1, 2, 4, 8 ms: an `SsaoBudget` over the default
//! ladder, which then sets the samples, resolution, estimator, layers and border), `V`
//! cycles the debug views (AO alone, sample reach, refinement mask, each depth layer, each
//! layer's facing, the border), `S` saves a screenshot, the arrow keys orbit the camera.
//! The panel shows the settings, each stage's GPU time, the refined fraction, the AO's
//! texture memory, and under a budget its rung and measured time.
//!
//! Options for both modes: `--scene NAME|flight_helmet|PATH.gltf|PATH.glb`, `--preset
//! fast|balanced|quality`, `--radius R` (world units; a glTF scene defaults to 5 % of its
//! bounding box diagonal), `--resolution full|half|dual`, `--footprint F` (a fraction of
//! the width), `--layers N` (1 to 8), `--capture peel|single-pass`,
//! `--auto-layers`, `--temporal`, `--border PIXELS|auto`,
//! `--bevy-ssao` (start with
//! Bevy's SSAO), `--no-ao`, `--split off|ao-off|bevy`, `--lighting ambient|sun` (default
//! ambient), `--msaa off|2|4|8` (default 4, Bevy's; Bevy's SSAO always runs without). Headless
//! options: `--out FILE.png` (default `showcase.png`), `--size WxH` (default 640x360),
//! `--debug-view [ao|reach|mask|layerK|facingK|border]` (the AO alone if none is named). Window
//! option: `--screenshot FILE.png` saves the window once the scene is ready, then exits.

#[path = "../tests/common/scenes.rs"]
mod scenes;
#[path = "../tests/common/support/mod.rs"]
mod support;

use bevy::{
    asset::UnapprovedPathMode,
    camera::RenderTarget,
    diagnostic::DiagnosticsStore,
    pbr::ScreenSpaceAmbientOcclusion,
    prelude::*,
    render::view::{
        Msaa,
        screenshot::{Screenshot, save_to_disk},
    },
};
use bevy_multilayer_ssao::{
    AoDebugView, AoResolution, AoTextureFormat, DepthLayers, LayerBorder, LayerCapture,
    MultiLayerSsao, MultiLayerSsaoPlugin, RefinementWindow, SsaoBudget, SsaoBudgetStatus,
    diagnostics,
};

type Preset = (&'static str, MultiLayerSsao);

/// The history length `T` and `--temporal` switch accumulation on with.
const TEMPORAL_FRAMES: u32 = 16;
/// The GPU-time budgets `G` steps through (ms), after none.
const BUDGETS_MS: [f32; 4] = [1.0, 2.0, 4.0, 8.0];

/// The dual-resolution thresholds `[` and `]` step through.
const THRESHOLDS: [f32; 6] = [0.0, 0.05, 0.1, 0.2, 0.5, 1.0];

const PRESETS: [Preset; 3] = [
    ("fast", MultiLayerSsao::FAST),
    ("balanced", MultiLayerSsao::BALANCED),
    ("quality", MultiLayerSsao::QUALITY),
];

/// The scenes the keys 1 to 7 select.
const SCENES: [&str; 7] = [
    "showcase",
    "corner",
    "nave",
    "grass",
    "still_life",
    "corridor",
    "foliage",
];

/// The glTF scene the key `8` opens (one of `support::GLTF_SCENES`).
const FLIGHT_HELMET: &str = "flight_helmet";

/// Which ambient occlusion a camera has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum AoMode {
    Ours,
    BevySsao,
    Off,
}

impl AoMode {
    fn name(self) -> &'static str {
        match self {
            AoMode::Ours => "ours",
            AoMode::BevySsao => "Bevy's SSAO",
            AoMode::Off => "no AO",
        }
    }
}

/// What the other half of the screen shows (`C`, `--split`), beside the AO that `Space`
/// picks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Split {
    /// One camera, the whole screen.
    Off,
    /// The right half without AO.
    AoOff,
    /// The left half with Bevy's built-in SSAO (ours moves to the right half).
    ///
    /// Bevy 0.19's PBR reads its SSAO texture at render-target pixel coordinates, but its
    /// SSAO allocates and fills that texture at the viewport's size from the viewport's
    /// corner (the crate works around this for its own AO: `hand_off_ao_texture`). In a
    /// viewport that does not start at the target's origin, Bevy's PBR then reads past the
    /// texture, gets 0, and the ambient light of the whole half goes black. Its SSAO is
    /// right only in a viewport at the origin, so it takes the left half.
    Bevy,
}

impl Split {
    /// The AO of the split camera's half, if the screen is split.
    fn right(self) -> Option<AoMode> {
        match self {
            Split::Off => None,
            Split::AoOff => Some(AoMode::Off),
            Split::Bevy => Some(AoMode::BevySsao),
        }
    }
}

/// How the scene is lit (`A`, `--lighting`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Lighting {
    /// Ambient light alone: AO is the only shading, so its effect is plain to see.
    Ambient,
    /// A shadowing sun and a weaker ambient light, as in a game.
    Sun,
}

impl Lighting {
    /// The sun's illuminance, in lux.
    fn sun_lux(self) -> f32 {
        match self {
            Lighting::Ambient => 0.0,
            Lighting::Sun => 4000.0,
        }
    }

    fn ambient(self) -> AmbientLight {
        AmbientLight {
            color: Color::WHITE,
            brightness: match self {
                Lighting::Ambient => 4000.0,
                Lighting::Sun => 1500.0,
            },
            ..default()
        }
    }
}

/// The camera of our AO (or none, or Bevy's: `Space`): the whole screen, or one half of
/// a split screen, the other half's camera being a [`SplitCamera`].
#[derive(Component)]
struct MainCamera;

/// The camera of the second half of a split screen: the right half, or the left with
/// Bevy's SSAO (see [`Split::Bevy`]).
#[derive(Component)]
struct SplitCamera;

/// What is on screen and how it is rendered.
#[derive(Resource, Clone)]
struct Showcase {
    /// An index into [`SCENES`], or a glTF path.
    scene: Result<usize, String>,
    mode: AoMode,
    preset: usize,
    radius: f32,
    debug_view: AoDebugView,
    resolution: AoResolution,
    max_footprint: Option<f32>,
    layers: u32,
    layer_capture: LayerCapture,
    auto_layers: bool,
    /// [`MultiLayerSsao::temporal_frames`]: 0 (off) or [`TEMPORAL_FRAMES`].
    temporal_frames: u32,
    /// `G`: an [`SsaoBudget`] of this many ms on our camera, over the default ladder.
    budget_ms: Option<f32>,
    border: LayerBorder,
    split: Split,
    lighting: Lighting,
    /// `--msaa`: the cameras' MSAA while no half shows Bevy's SSAO (see
    /// [`Showcase::camera_msaa`]).
    msaa: Msaa,
    /// The point the camera orbits.
    orbit_target: Vec3,
}

impl Showcase {
    /// The MSAA of every camera: `--msaa` (Bevy's default 4×), or off while either half
    /// shows Bevy's SSAO, which needs it off. The two halves of a split screen share the
    /// target and with it Bevy's prepass textures, so their MSAA must match.
    fn camera_msaa(&self) -> Msaa {
        let bevy_ssao =
            self.mode == AoMode::BevySsao || self.split.right() == Some(AoMode::BevySsao);
        if bevy_ssao { Msaa::Off } else { self.msaa }
    }

    fn from_args() -> Self {
        let name = support::arg_value("--scene").unwrap_or_else(|| "showcase".into());
        let scene = match SCENES.iter().position(|s| *s == name) {
            Some(index) => Ok(index),
            None => match support::named_gltf(&name) {
                Some(path) => Err(path.unwrap_or_else(|missing| exit_with(&missing)).into()),
                None if support::is_gltf_path(&name) => Err(name),
                None => exit_with(&format!(
                    "unknown scene `{name}`: use one of {SCENES:?}, {FLIGHT_HELMET} or a .gltf/.glb path"
                )),
            },
        };
        let preset_name = support::arg_value("--preset").unwrap_or_else(|| "balanced".into());
        let preset = PRESETS
            .iter()
            .position(|(n, _)| *n == preset_name)
            .unwrap_or_else(|| {
                exit_with(&format!(
                    "unknown preset `{preset_name}`: use fast, balanced or quality"
                ))
            });
        let mode = if support::has_flag("--no-ao") {
            AoMode::Off
        } else if support::has_flag("--bevy-ssao") {
            AoMode::BevySsao
        } else {
            AoMode::Ours
        };
        let radius = support::arg_value("--radius").map_or(PRESETS[preset].1.radius, |r| {
            r.parse()
                .unwrap_or_else(|_| exit_with(&format!("--radius {r}: not a number")))
        });
        Self {
            scene,
            mode,
            preset,
            radius,
            debug_view: debug_view_from_args(),
            // Without the flag, the preset's own resolution.
            resolution: match support::arg_value("--resolution").as_deref() {
                None => PRESETS[preset].1.resolution,
                Some("full") => AoResolution::Full,
                Some("half") => AoResolution::Half,
                Some("dual") => AoResolution::DUAL,
                Some(other) => exit_with(&format!(
                    "unknown resolution `{other}`: use full, half or dual"
                )),
            },
            max_footprint: support::arg_value("--footprint").map(|f| {
                f.parse()
                    .unwrap_or_else(|_| exit_with(&format!("--footprint {f}: not a number")))
            }),
            layers: support::arg_value("--layers").map_or(PRESETS[preset].1.layers.count, |n| {
                n.parse()
                    .unwrap_or_else(|_| exit_with(&format!("--layers {n}: not a whole number")))
            }),
            layer_capture: match support::arg_value("--capture").as_deref() {
                None => PRESETS[preset].1.layers.capture,
                Some("peel") => LayerCapture::DepthPeeling,
                Some("single-pass") => LayerCapture::SinglePass,
                Some(other) => exit_with(&format!("--capture {other}: use peel or single-pass")),
            },
            auto_layers: support::has_flag("--auto-layers") || PRESETS[preset].1.layers.auto_count,
            budget_ms: None,
            temporal_frames: if support::has_flag("--temporal") {
                TEMPORAL_FRAMES
            } else {
                PRESETS[preset].1.temporal_frames
            },
            border: match support::arg_value("--border").as_deref() {
                None => PRESETS[preset].1.layers.border,
                Some("auto") => LayerBorder::Auto,
                Some(pixels) => LayerBorder::Pixels(pixels.parse().unwrap_or_else(|_| {
                    exit_with(&format!("--border {pixels}: use a pixel count or auto"))
                })),
            },
            split: match support::arg_value("--split").as_deref() {
                None | Some("off") => Split::Off,
                Some("ao-off") => Split::AoOff,
                Some("bevy") => Split::Bevy,
                Some(other) => {
                    exit_with(&format!("unknown split `{other}`: use off, ao-off or bevy"))
                }
            },
            lighting: match support::arg_value("--lighting").as_deref() {
                None | Some("ambient") => Lighting::Ambient,
                Some("sun") => Lighting::Sun,
                Some(other) => {
                    exit_with(&format!("unknown lighting `{other}`: use ambient or sun"))
                }
            },
            msaa: match support::arg_value("--msaa").as_deref() {
                None | Some("4") => Msaa::Sample4,
                Some("off" | "1") => Msaa::Off,
                Some("2") => Msaa::Sample2,
                Some("8") => Msaa::Sample8,
                Some(other) => exit_with(&format!("--msaa {other}: use off, 2, 4 or 8")),
            },
            orbit_target: Vec3::ZERO,
        }
    }

    fn scene_name(&self) -> &str {
        match &self.scene {
            Ok(index) => SCENES[*index],
            Err(path) => path,
        }
    }

    /// The camera's AO settings; the debug view is not among them but the camera's
    /// [`AoDebugView`] component (see `set_camera_ao`).
    fn settings(&self) -> MultiLayerSsao {
        MultiLayerSsao {
            radius: self.radius,
            resolution: self.resolution,
            max_footprint: self.max_footprint,
            layers: DepthLayers {
                count: self.layers,
                capture: self.layer_capture,
                auto_count: self.auto_layers,
                border: self.border,
                ..PRESETS[self.preset].1.layers
            },
            temporal_frames: self.temporal_frames,
            ..PRESETS[self.preset].1
        }
    }
}

/// `--debug-view [ao|reach|mask|layerK|facingK|border]`: the AO alone when no view is named.
fn debug_view_from_args() -> AoDebugView {
    if !support::has_flag("--debug-view") {
        return AoDebugView::None;
    }
    let name = support::arg_value("--debug-view").filter(|v| !v.starts_with("--"));
    match name.as_deref() {
        None | Some("ao") => AoDebugView::AmbientOcclusion,
        Some("reach") => AoDebugView::SampleReach,
        Some("mask") => AoDebugView::RefinementMask,
        Some("border") => AoDebugView::Border,
        Some(other) => {
            let layer = |prefix: &str| other.strip_prefix(prefix).and_then(|k| k.parse().ok());
            match (layer("layer"), layer("facing")) {
                (Some(k), _) => AoDebugView::DepthLayer(k),
                (_, Some(k)) => AoDebugView::LayerFacing(k),
                _ => exit_with(&format!(
                    "unknown debug view `{other}`: use ao, reach, mask, layerK, facingK or border"
                )),
            }
        }
    }
}

fn exit_with(message: &str) -> ! {
    eprintln!("{message}");
    std::process::exit(2);
}

/// Loading plugins that also accept a glTF path anywhere on disk.
fn asset_plugin() -> AssetPlugin {
    AssetPlugin {
        unapproved_path_mode: UnapprovedPathMode::Allow,
        ..default()
    }
}

fn main() {
    let showcase = Showcase::from_args();
    if support::has_flag("--headless") {
        run_headless(showcase);
    } else {
        App::new()
            .add_plugins((
                DefaultPlugins.set(asset_plugin()),
                MultiLayerSsaoPlugin,
                bevy::render::diagnostic::RenderDiagnosticsPlugin,
            ))
            .insert_resource(showcase)
            .insert_resource(WindowScreenshot(support::arg_value("--screenshot")))
            .add_systems(Startup, (spawn_window_camera, spawn_scene).chain())
            .add_systems(
                Update,
                (
                    frame_loaded_gltf,
                    switch_scene,
                    controls,
                    apply_settings,
                    lay_out_split,
                    orbit,
                    update_panel,
                    take_window_screenshot,
                )
                    .chain(),
            )
            .run();
    }
}

/// The glTF scene being loaded; the camera is framed on it once it is ready.
#[derive(Resource)]
struct PendingGltf(UntypedHandle);

/// Tags the meshes and lights of the scene on screen.
#[derive(Component, Clone)]
struct SceneMesh;

fn run_headless(mut showcase: Showcase) {
    let out = support::arg_value("--out").unwrap_or_else(|| "showcase.png".into());
    let (width, height) = support::arg_value("--size")
        .and_then(|s| support::parse_size(&s))
        .map_or((640, 360), |size| (size.x, size.y));

    let mut app = App::new();
    app.add_plugins((
        support::headless_plugins().set(asset_plugin()),
        MultiLayerSsaoPlugin,
    ))
    .add_systems(Update, lay_out_split);
    support::finish_headless(&mut app);

    let world = app.world_mut();
    let target = support::render_target(&mut world.resource_mut::<Assets<Image>>(), width, height);
    world.spawn((
        Camera3d::default(),
        RenderTarget::from(target.clone()),
        MainCamera,
    ));
    world.insert_resource(showcase.clone());
    spawn_scene(world);
    if let Some(pending) = world.remove_resource::<PendingGltf>() {
        if let Err(error) = support::wait_until_loaded(&mut app, &pending.0) {
            exit_with(&format!("cannot load {}: {error}", showcase.scene_name()));
        }
        frame_gltf(app.world_mut(), &mut showcase);
    }
    let world = app.world_mut();
    world.insert_resource(showcase.clone());
    apply_showcase(world, &showcase);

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

/// Spawns the current scene and a sun, and puts the camera at the scene's pose (a glTF
/// scene is framed once it has loaded).
fn spawn_scene(world: &mut World) {
    support::despawn_all::<SceneMesh>(world);
    let showcase = world.resource::<Showcase>().clone();
    world.spawn((
        DirectionalLight {
            illuminance: showcase.lighting.sun_lux(),
            // No shadow maps for a sun that gives no light.
            shadow_maps_enabled: showcase.lighting == Lighting::Sun,
            ..default()
        },
        Transform::from_xyz(3.0, 6.0, 4.0).looking_at(Vec3::ZERO, Vec3::Y),
        SceneMesh,
    ));
    match &showcase.scene {
        Ok(index) => {
            let scene = scenes::by_name(SCENES[*index]).unwrap();
            let pose = scene.camera_transform();
            world.resource_mut::<Showcase>().orbit_target = scene.target;
            scene.spawn_in_world(world, SceneMesh);
            set_camera_pose(world, pose);
        }
        Err(path) => match support::spawn_gltf(world, path, SceneMesh) {
            Ok(handle) => world.insert_resource(PendingGltf(handle)),
            Err(error) => exit_with(&error),
        },
    }
}

fn set_camera_pose(world: &mut World, pose: Transform) {
    let mut cameras = world.query_filtered::<&mut Transform, With<Camera3d>>();
    for mut transform in cameras.iter_mut(world) {
        *transform = pose;
    }
}

/// Frames the camera on the loaded glTF scene and, unless `--radius` was given, sets the
/// radius to 5 % of its diagonal.
fn frame_gltf(world: &mut World, showcase: &mut Showcase) {
    let Some((min, max)) = support::mesh_bounds(world) else {
        exit_with(&format!("{} has no meshes", showcase.scene_name()));
    };
    let (eye, target, diagonal) = support::frame_bounds(min, max);
    if support::arg_value("--radius").is_none() {
        showcase.radius = diagonal * 0.05;
    }
    showcase.orbit_target = target;
    set_camera_pose(
        world,
        Transform::from_translation(eye).looking_at(target, Vec3::Y),
    );
}

/// In the window: waits for a glTF scene to load, then frames it.
fn frame_loaded_gltf(world: &mut World) {
    let Some(pending) = world.get_resource::<PendingGltf>() else {
        return;
    };
    match support::loading(world, &pending.0) {
        support::Loading::Pending => {}
        support::Loading::Failed(error) => exit_with(&format!("cannot load the scene: {error}")),
        // Meshes need a frame after loading to get their bounds.
        support::Loading::Ready if support::mesh_bounds(world).is_none() => {}
        support::Loading::Ready => {
            world.remove_resource::<PendingGltf>();
            let mut showcase = world.resource::<Showcase>().clone();
            frame_gltf(world, &mut showcase);
            world.insert_resource(showcase);
        }
    }
}

/// Gives `camera` the AO `mode` with `showcase`'s settings, and takes the others away.
fn set_camera_ao(world: &mut World, camera: Entity, mode: AoMode, showcase: &Showcase) {
    let mut entity = world.entity_mut(camera);
    entity.insert((showcase.lighting.ambient(), showcase.camera_msaa()));
    match mode {
        AoMode::Ours => {
            let mut settings = showcase.settings();
            match showcase.budget_ms {
                Some(gpu_ms) => {
                    // The budget owns the ladder's knobs: keep the rung it is on.
                    if let (Some(budget), Some(status)) =
                        (entity.get::<SsaoBudget>(), entity.get::<SsaoBudgetStatus>())
                        && let Some(rung) = budget.rung(status)
                    {
                        rung.apply_to(&mut settings);
                    }
                    if entity.get::<SsaoBudget>().map(|b| b.gpu_ms) != Some(gpu_ms) {
                        entity.insert(SsaoBudget::new(gpu_ms));
                    }
                }
                None => {
                    entity.remove::<SsaoBudget>();
                }
            }
            entity
                .remove::<ScreenSpaceAmbientOcclusion>()
                .insert(settings);
            // The debug view is a component of its own, inserted when it changes; a
            // camera without it shows the lit image.
            if showcase.debug_view == AoDebugView::None {
                entity.remove::<AoDebugView>();
            } else if entity.get::<AoDebugView>() != Some(&showcase.debug_view) {
                entity.insert(showcase.debug_view);
            }
        }
        AoMode::BevySsao => {
            entity
                .remove::<(SsaoBudget, MultiLayerSsao, AoDebugView)>()
                .insert(ScreenSpaceAmbientOcclusion::default());
        }
        AoMode::Off => {
            entity.remove::<(
                SsaoBudget,
                MultiLayerSsao,
                AoDebugView,
                ScreenSpaceAmbientOcclusion,
            )>();
        }
    }
}

/// Applies the [`Showcase`] to the cameras and the sun whenever it changes: the split
/// camera comes and goes with the split, and each half gets its own AO.
fn apply_settings(world: &mut World) {
    let showcase = world.resource_ref::<Showcase>();
    if !showcase.is_changed() {
        return;
    }
    let showcase = Showcase::clone(&showcase);
    apply_showcase(world, &showcase);
}

/// Gives the cameras and the sun what `showcase` asks for.
fn apply_showcase(world: &mut World, showcase: &Showcase) {
    let Ok((main, pose, target)) = world
        .query_filtered::<(Entity, &Transform, &RenderTarget), With<MainCamera>>()
        .single(world)
        .map(|(entity, pose, target)| (entity, *pose, target.clone()))
    else {
        return;
    };
    set_camera_ao(world, main, showcase.mode, showcase);
    let split = world
        .query_filtered::<Entity, With<SplitCamera>>()
        .iter(world)
        .next();
    match (showcase.split.right(), split) {
        (Some(mode), split) => {
            let split = split.unwrap_or_else(|| {
                world
                    .spawn((
                        Camera3d::default(),
                        Camera {
                            order: 1,
                            // The left camera clears the whole target first.
                            clear_color: ClearColorConfig::None,
                            ..default()
                        },
                        target,
                        pose,
                        SplitCamera,
                    ))
                    .id()
            });
            set_camera_ao(world, split, mode, showcase);
        }
        (None, Some(split)) => {
            world.entity_mut(split).despawn();
            world.entity_mut(main).get_mut::<Camera>().unwrap().viewport = None;
        }
        (None, None) => {}
    }
    let mut suns = world.query::<&mut DirectionalLight>();
    for mut sun in suns.iter_mut(world) {
        sun.illuminance = showcase.lighting.sun_lux();
        sun.shadow_maps_enabled = showcase.lighting == Lighting::Sun;
    }
}

/// Gives each half of a split screen its viewport, following the target's size: the
/// split camera takes the right half, or the left one with Bevy's SSAO (see
/// [`Split::Bevy`]). The main camera (order 0) clears the whole target either way.
fn lay_out_split(
    showcase: Option<Res<Showcase>>,
    mut main: Query<&mut Camera, (With<MainCamera>, Without<SplitCamera>)>,
    mut split: Query<&mut Camera, With<SplitCamera>>,
) {
    let (Ok(mut main), Ok(mut split)) = (main.single_mut(), split.single_mut()) else {
        return;
    };
    let Some(size) = main.physical_target_size() else {
        return;
    };
    let left = UVec2::new(size.x / 2, size.y);
    let right = UVec2::new(size.x - left.x, size.y);
    let viewport = |position, size| {
        Some(bevy::camera::Viewport {
            physical_position: position,
            physical_size: size,
            ..default()
        })
    };
    let halves = [(UVec2::ZERO, left), (UVec2::new(left.x, 0), right)];
    let [main_half, split_half] = if showcase.is_some_and(|s| s.split == Split::Bevy) {
        [halves[1], halves[0]]
    } else {
        halves
    };
    for (camera, (position, size)) in [(&mut main, main_half), (&mut split, split_half)] {
        let current = camera.viewport.as_ref();
        if current.map(|v| (v.physical_position, v.physical_size)) != Some((position, size)) {
            camera.viewport = viewport(position, size);
        }
    }
}

#[derive(Component)]
struct Panel;

fn spawn_window_camera(mut commands: Commands) {
    commands.spawn((Camera3d::default(), MainCamera, IsDefaultUiCamera));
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

/// Keys 1 to 7 replace the scene and move the camera to its default pose; 8 opens
/// [`FLIGHT_HELMET`] if it is there.
fn switch_scene(world: &mut World) {
    let keys = world.resource::<ButtonInput<KeyCode>>();
    let digits = [
        KeyCode::Digit1,
        KeyCode::Digit2,
        KeyCode::Digit3,
        KeyCode::Digit4,
        KeyCode::Digit5,
        KeyCode::Digit6,
        KeyCode::Digit7,
    ];
    let scene = match digits.iter().position(|k| keys.just_pressed(*k)) {
        Some(index) => Ok(index),
        None if keys.just_pressed(KeyCode::Digit8) => {
            match support::named_gltf(FLIGHT_HELMET).expect("a named glTF scene") {
                Ok(path) => Err(path.into()),
                Err(missing) => {
                    warn!("{missing}");
                    return;
                }
            }
        }
        None => return,
    };
    world.remove_resource::<PendingGltf>();
    let mut showcase = world.resource_mut::<Showcase>();
    showcase.scene = scene;
    showcase.radius = PRESETS[showcase.preset].1.radius;
    spawn_scene(world);
}

fn controls(
    mut commands: Commands,
    keys: Res<ButtonInput<KeyCode>>,
    mut showcase: ResMut<Showcase>,
    mut shots: Local<u32>,
) {
    if keys.just_pressed(KeyCode::Space) {
        showcase.mode = match showcase.mode {
            AoMode::Ours => AoMode::BevySsao,
            AoMode::BevySsao => AoMode::Off,
            AoMode::Off => AoMode::Ours,
        };
    }
    if keys.just_pressed(KeyCode::KeyC) {
        showcase.split = match showcase.split {
            Split::Off => Split::AoOff,
            Split::AoOff => Split::Bevy,
            Split::Bevy => Split::Off,
        };
    }
    if keys.just_pressed(KeyCode::KeyA) {
        showcase.lighting = match showcase.lighting {
            Lighting::Ambient => Lighting::Sun,
            Lighting::Sun => Lighting::Ambient,
        };
    }
    if keys.just_pressed(KeyCode::KeyP) {
        // A preset brings its own resolution; the radius stays (it suits the scene).
        showcase.preset = (showcase.preset + 1) % PRESETS.len();
        let preset = &PRESETS[showcase.preset].1;
        showcase.resolution = preset.resolution;
        showcase.layers = preset.layers.count;
        showcase.layer_capture = preset.layers.capture;
        showcase.auto_layers = preset.layers.auto_count;
        showcase.border = preset.layers.border;
    }
    if keys.just_pressed(KeyCode::KeyV) {
        let last_layer = showcase.layers.saturating_sub(1);
        showcase.debug_view = match showcase.debug_view {
            AoDebugView::None => AoDebugView::AmbientOcclusion,
            AoDebugView::AmbientOcclusion => AoDebugView::SampleReach,
            AoDebugView::SampleReach => AoDebugView::RefinementMask,
            AoDebugView::RefinementMask => AoDebugView::DepthLayer(0),
            AoDebugView::DepthLayer(k) if k < last_layer => AoDebugView::DepthLayer(k + 1),
            AoDebugView::DepthLayer(_) => AoDebugView::LayerFacing(0),
            AoDebugView::LayerFacing(k) if k < last_layer => AoDebugView::LayerFacing(k + 1),
            AoDebugView::LayerFacing(_) => AoDebugView::Border,
            AoDebugView::Border => AoDebugView::None,
        };
    }
    if keys.just_pressed(KeyCode::KeyL) {
        showcase.layers = match showcase.layers {
            1 => 2,
            2 => 3,
            3 => 4,
            4 => 8,
            _ => 1,
        };
        let last_layer = showcase.layers - 1;
        if let AoDebugView::DepthLayer(k) | AoDebugView::LayerFacing(k) = &mut showcase.debug_view {
            *k = (*k).min(last_layer);
        }
    }
    if keys.just_pressed(KeyCode::KeyN) {
        showcase.auto_layers = !showcase.auto_layers;
    }
    if keys.just_pressed(KeyCode::KeyG) {
        showcase.budget_ms = match showcase.budget_ms {
            None => Some(BUDGETS_MS[0]),
            Some(ms) => BUDGETS_MS.iter().copied().find(|&next| next > ms),
        };
    }
    if keys.just_pressed(KeyCode::KeyT) {
        showcase.temporal_frames = if showcase.temporal_frames > 1 {
            0
        } else {
            TEMPORAL_FRAMES
        };
    }
    if keys.just_pressed(KeyCode::KeyK) {
        showcase.layer_capture = match showcase.layer_capture {
            LayerCapture::DepthPeeling => LayerCapture::SinglePass,
            LayerCapture::SinglePass => LayerCapture::DepthPeeling,
        };
    }
    if keys.just_pressed(KeyCode::KeyB) {
        showcase.border = match showcase.border {
            LayerBorder::Auto => LayerBorder::NONE,
            LayerBorder::Pixels(_) => LayerBorder::Auto,
        };
    }
    if keys.just_pressed(KeyCode::KeyR) {
        showcase.resolution = match showcase.resolution {
            AoResolution::Full => AoResolution::Half,
            AoResolution::Half => AoResolution::DUAL,
            AoResolution::Dual { .. } => AoResolution::Full,
        };
    }
    if keys.just_pressed(KeyCode::KeyW)
        && let AoResolution::Dual { window, .. } = &mut showcase.resolution
    {
        *window = match window {
            RefinementWindow::Texels3x3 => RefinementWindow::Texels5x5,
            RefinementWindow::Texels5x5 => RefinementWindow::Texels3x3,
        };
    }
    let threshold_step = keys.just_pressed(KeyCode::BracketRight) as i32
        - keys.just_pressed(KeyCode::BracketLeft) as i32;
    if threshold_step != 0
        && let AoResolution::Dual { threshold, .. } = &mut showcase.resolution
    {
        let steps = THRESHOLDS.iter().position(|t| t >= threshold).unwrap_or(0) as i32;
        let index = (steps + threshold_step).clamp(0, THRESHOLDS.len() as i32 - 1);
        *threshold = THRESHOLDS[index as usize];
    }
    if keys.just_pressed(KeyCode::KeyF) {
        showcase.max_footprint = match showcase.max_footprint {
            None => Some(0.1),
            Some(f) if f > 0.06 => Some(0.05),
            Some(_) => None,
        };
    }
    if keys.any_just_pressed([KeyCode::Equal, KeyCode::NumpadAdd]) {
        showcase.radius *= 1.25;
    }
    if keys.any_just_pressed([KeyCode::Minus, KeyCode::NumpadSubtract]) {
        showcase.radius /= 1.25;
    }
    if keys.just_pressed(KeyCode::KeyS) {
        *shots += 1;
        let path = format!("showcase_{}.png", *shots);
        println!("saving {path}");
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(path));
    }
}

/// `--screenshot FILE.png` in the window: the file to save the window to once the scene
/// has had time to load and its pipelines to compile, after which the showcase exits.
#[derive(Resource)]
struct WindowScreenshot(Option<String>);

/// Frames the window renders before [`WindowScreenshot`] is taken: enough for a glTF scene
/// to load and every pipeline to compile on a software renderer.
const SCREENSHOT_AFTER_FRAMES: u32 = 120;

fn take_window_screenshot(
    mut commands: Commands,
    shot: Res<WindowScreenshot>,
    pending: Option<Res<PendingGltf>>,
    mut frames: Local<u32>,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(path) = &shot.0 else {
        return;
    };
    if pending.is_some() {
        return;
    }
    *frames += 1;
    if *frames == SCREENSHOT_AFTER_FRAMES {
        let _ = std::fs::remove_file(path);
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(path.clone()));
    } else if *frames > SCREENSHOT_AFTER_FRAMES
        && std::fs::metadata(path).is_ok_and(|m| m.len() > 0)
    {
        println!("wrote {path}");
        exit.write(AppExit::Success);
    }
}

fn orbit(
    keys: Res<ButtonInput<KeyCode>>,
    time: Res<Time>,
    showcase: Res<Showcase>,
    mut cameras: Query<&mut Transform, With<Camera3d>>,
) {
    let target = showcase.orbit_target;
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

/// What the panel shows of the main camera: its AO settings and debug view, if any.
type PanelCamera<'w, 's> = Query<
    'w,
    's,
    (
        &'static Camera,
        Option<&'static MultiLayerSsao>,
        Option<&'static AoDebugView>,
        Option<(&'static SsaoBudget, &'static SsaoBudgetStatus)>,
    ),
    With<MainCamera>,
>;

fn update_panel(
    showcase: Res<Showcase>,
    store: Res<DiagnosticsStore>,
    format: Option<Res<AoTextureFormat>>,
    cameras: PanelCamera,
    mut panel: Query<&mut Text, With<Panel>>,
) {
    let Ok((camera, settings, debug_view, budget)) = cameras.single() else {
        return;
    };
    // A camera without the component shows the lit image.
    let debug_view = debug_view.copied().unwrap_or_default();
    let gpu_ms = |span: &str| {
        store
            .get(&diagnostics::elapsed_gpu_path(span))
            .and_then(|d| d.smoothed())
            .map_or_else(|| "-".to_string(), |ms| format!("{ms:.2} ms"))
    };
    let keys = "[1-7] scene  [8] Flight Helmet  [Space] ours / Bevy SSAO / off  [C] split  [A] lighting  [P] preset  [+/-] radius  [S] screenshot  [arrows] orbit\n[R] resolution  [ and ] threshold  [W] window  [F] footprint  [L] layers  [N] auto layers  [K] capture  [B] border  [T] temporal  [G] GPU budget  [V] debug view";
    let scene = match showcase.split.right() {
        Some(right) => format!(
            "{}, split: {} left, {} right",
            showcase.scene_name(),
            showcase.mode.name(),
            right.name()
        ),
        None => showcase.scene_name().to_string(),
    };
    let text = match (showcase.mode, settings) {
        (AoMode::Ours, Some(s)) => {
            let memory = match (camera.physical_viewport_rect(), format) {
                (Some(rect), Some(format)) => {
                    format!("{:.1} MB", s.gpu_memory(rect, *format).total() as f64 / 1e6)
                }
                _ => "-".into(),
            };
            let layers_in_use = store
                .get(&diagnostics::LAYERS_IN_USE)
                .and_then(|d| d.value())
                .map_or_else(|| "-".into(), |n| format!("{n:.0}"));
            let refined = store
                .get(&diagnostics::REFINED_FRACTION)
                .and_then(|d| d.smoothed())
                .filter(|_| matches!(s.resolution, AoResolution::Dual { .. }))
                .map_or_else(|| "-".into(), |f| format!("{:.1} %", f * 100.0));
            let footprint = s
                .max_footprint
                .map_or_else(|| "none".into(), |f| format!("{:.0} %", f * 100.0));
            let border = match s.layers.border {
                LayerBorder::Auto => "auto".to_string(),
                LayerBorder::Pixels(pixels) => format!("{pixels} px"),
            };
            let budget = budget.map_or_else(String::new, |(budget, status)| {
                format!(
                    "budget {:.1} ms ({:?}): rung {}, measured {}\n",
                    budget.gpu_ms,
                    status.phase(),
                    budget.rung(status).map_or("-", |rung| &rung.name),
                    status
                        .gpu_ms()
                        .map_or_else(|| "-".into(), |ms| format!("{ms:.2} ms")),
                )
            });
            format!(
                "scene: {scene}\n{budget}MultiLayerSsao {}: {} directions x {} steps, radius {:.3}, blur {}, footprint {footprint}, {} layers ({:?}{}), border {border}, temporal {}\n{:?}, refined {refined}, view {:?}, textures {memory}\nGPU: peel {}, downsample {}, occlusion {}, upsample {}, refine {}, temporal {}, blur {}\n{keys}",
                PRESETS[showcase.preset].0,
                s.directions,
                s.steps,
                s.radius,
                s.blur.radius,
                s.layers.count,
                s.layers.capture,
                if s.layers.auto_count {
                    format!(", auto: {layers_in_use} in use")
                } else {
                    String::new()
                },
                if s.temporal_frames > 1 {
                    format!("{} frames", s.temporal_frames)
                } else {
                    "off".into()
                },
                s.resolution,
                debug_view,
                gpu_ms(diagnostics::PEEL_SPAN),
                gpu_ms(diagnostics::DOWNSAMPLE_SPAN),
                gpu_ms(diagnostics::OCCLUSION_SPAN),
                gpu_ms(diagnostics::UPSAMPLE_SPAN),
                gpu_ms(diagnostics::REFINE_SPAN),
                gpu_ms(diagnostics::TEMPORAL_SPAN),
                gpu_ms(diagnostics::BLUR_SPAN),
            )
        }
        (AoMode::BevySsao, _) => format!(
            "scene: {scene}\nBevy's built-in SSAO (default quality)\nGPU: ssao {}\n{keys}",
            gpu_ms("ssao")
        ),
        _ => format!("scene: {scene}\nno ambient occlusion\n{keys}"),
    };
    for mut panel in &mut panel {
        panel.0.clone_from(&text);
    }
}
