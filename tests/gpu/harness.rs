//! A headless Bevy app that renders a scene to an image and reads back the lit colour and
//! the ambient occlusion, on whatever GPU adapter wgpu finds (Mesa's lavapipe on machines
//! without a GPU).

use bevy::{
    camera::{Hdr, RenderTarget, Viewport},
    core_pipeline::tonemapping::Tonemapping,
    diagnostic::DiagnosticsStore,
    prelude::*,
    render::{
        diagnostic::RenderDiagnosticsPlugin,
        error_handler::{RenderError, RenderErrorHandler, RenderErrorPolicy},
        renderer::RenderDevice,
        view::Msaa,
    },
};
use bevy_multilayer_ssao::{AoCapture, AoDebugView, MultiLayerSsao, MultiLayerSsaoPlugin};

use crate::{scenes::Scene, support};

/// Tags everything a render spawns, so the next render can clear it.
#[derive(Component, Clone)]
struct TestEntity;

/// What to render.
pub struct Shot {
    pub scene: Scene,
    pub size: UVec2,
    pub projection: Projection,
    /// Our AO on the camera, or none (the camera still gets both prepasses and
    /// `Msaa::Off`, so the two images differ by the AO alone).
    pub ssao: Option<MultiLayerSsao>,
    /// What the camera shows; `AoDebugView::None` puts no debug view component on it.
    pub debug_view: AoDebugView,
    /// Brightness of the camera's ambient light (cd/m²).
    pub ambient: f32,
    /// Illuminance of a directional light from above and behind the camera (lux); 0 = none.
    pub directional: f32,
    pub msaa: Msaa,
    pub hdr: bool,
    /// Where on the target the camera draws; the whole target when `None`.
    pub viewport: Option<Viewport>,
}

impl Shot {
    pub fn new(scene: Scene) -> Self {
        Self {
            scene,
            size: UVec2::new(160, 90),
            projection: Projection::Perspective(PerspectiveProjection::default()),
            ssao: Some(MultiLayerSsao::default()),
            debug_view: AoDebugView::None,
            ambient: 1000.0,
            directional: 0.0,
            msaa: Msaa::Off,
            hdr: false,
            viewport: None,
        }
    }

    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.size = UVec2::new(width, height);
        self
    }

    pub fn hdr(mut self, hdr: bool) -> Self {
        self.hdr = hdr;
        self
    }

    /// Draws into `size` pixels at `position` of the target (the shot's size stays the
    /// target's size).
    pub fn viewport(mut self, position: UVec2, size: UVec2) -> Self {
        self.viewport = Some(Viewport {
            physical_position: position,
            physical_size: size,
            ..default()
        });
        self
    }

    pub fn msaa(mut self, msaa: Msaa) -> Self {
        self.msaa = msaa;
        self
    }

    pub fn ssao(mut self, ssao: Option<MultiLayerSsao>) -> Self {
        self.ssao = ssao;
        self
    }

    pub fn debug_view(mut self, debug_view: AoDebugView) -> Self {
        self.debug_view = debug_view;
        self
    }

    pub fn projection(mut self, projection: Projection) -> Self {
        self.projection = projection;
        self
    }

    pub fn lights(mut self, ambient: f32, directional: f32) -> Self {
        self.ambient = ambient;
        self.directional = directional;
        self
    }
}

/// A rendered frame read back to the CPU.
pub struct Frame {
    pub size: UVec2,
    /// sRGB-encoded colour, row-major, top row first.
    pub color: Vec<[u8; 4]>,
    /// Final ambient occlusion per pixel of the camera's viewport (1 = unoccluded), when
    /// the shot had our AO.
    pub ao: Option<Vec<f32>>,
    /// Size of the AO image: the viewport's.
    pub ao_size: UVec2,
    /// The camera, to project world points to pixels.
    camera: (Camera, GlobalTransform),
}

impl Frame {
    fn dump(&self, dir: &std::path::Path, name: &str) {
        std::fs::create_dir_all(dir).unwrap();
        let header = |magic: &str, size: UVec2| format!("{magic}\n{} {}\n255\n", size.x, size.y);
        let mut ppm = header("P6", self.size).into_bytes();
        ppm.extend(self.color.iter().flat_map(|c| [c[0], c[1], c[2]]));
        std::fs::write(dir.join(format!("{name}_color.ppm")), ppm).unwrap();
        if let Some(ao) = &self.ao {
            let mut pgm = header("P5", self.ao_size).into_bytes();
            pgm.extend(ao.iter().map(|a| (a.clamp(0.0, 1.0) * 255.0).round() as u8));
            std::fs::write(dir.join(format!("{name}_ao.pgm")), pgm).unwrap();
        }
    }

    pub fn ao(&self) -> &[f32] {
        self.ao.as_deref().expect("this shot rendered no AO")
    }

    /// The smallest AO value: 1 where nothing is occluded.
    pub fn min_ao(&self) -> f32 {
        self.ao().iter().copied().fold(1.0, f32::min)
    }

    /// Largest and mean absolute per-pixel difference between this frame's AO and
    /// `other`'s.
    pub fn ao_difference(&self, other: &Frame) -> (f32, f32) {
        assert_eq!(self.ao_size, other.ao_size, "AO images of different sizes");
        let diffs = self.ao().iter().zip(other.ao()).map(|(x, y)| (x - y).abs());
        let (max, sum) = diffs.fold((0.0f32, 0.0f32), |(m, s), d| (m.max(d), s + d));
        (max, sum / self.ao().len() as f32)
    }

    /// AO at pixel (x, y).
    pub fn ao_at(&self, pixel: UVec2) -> f32 {
        self.ao()[(pixel.y * self.ao_size.x + pixel.x) as usize]
    }

    /// Where a world-space point lands in the viewport, in pixels (not rounded), if in
    /// front of the camera.
    pub fn project(&self, world: Vec3) -> Option<Vec2> {
        let (camera, transform) = &self.camera;
        camera.world_to_viewport(transform, world).ok()
    }

    /// The world-space ray through a viewport position, in pixels (`(x + 0.5, y + 0.5)`
    /// is the centre of pixel (x, y)).
    pub fn viewport_ray(&self, position: Vec2) -> Ray3d {
        let (camera, transform) = &self.camera;
        camera.viewport_to_world(transform, position).unwrap()
    }

    /// The pixel a world-space point lands on, if it is on screen.
    pub fn pixel_of(&self, world: Vec3) -> Option<UVec2> {
        let (camera, transform) = &self.camera;
        let p = camera.world_to_viewport(transform, world).ok()?;
        let p = p.floor();
        let size = self.ao_size.as_vec2();
        (p.x >= 0.0 && p.y >= 0.0 && p.x < size.x && p.y < size.y)
            .then(|| UVec2::new(p.x as u32, p.y as u32))
    }
}

pub struct Harness {
    app: App,
    dumped: u32,
}

/// wgpu errors (validation, out of memory, internal) raised while rendering, in order.
#[derive(Resource, Default)]
struct RenderErrors(Vec<String>);

/// Records the error and lets rendering go on, so the case that caused it fails with its
/// name instead of the whole app quitting.
fn record_render_error(
    error: &RenderError,
    main_world: &mut World,
    _: &mut World,
) -> RenderErrorPolicy {
    main_world
        .resource_mut::<RenderErrors>()
        .0
        .push(format!("{:?}: {}", error.ty, error.description));
    RenderErrorPolicy::Ignore
}

/// The warnings and errors our crate logged, in order: (level, message).
static LOGGED: std::sync::Mutex<Vec<(bevy::log::Level, String)>> =
    std::sync::Mutex::new(Vec::new());

/// A tracing layer that keeps the crate's warnings and errors in [`LOGGED`].
struct LogRecorder;

impl<S: bevy::log::tracing::Subscriber> bevy::log::tracing_subscriber::Layer<S> for LogRecorder {
    fn on_event(
        &self,
        event: &bevy::log::tracing::Event<'_>,
        _: bevy::log::tracing_subscriber::layer::Context<'_, S>,
    ) {
        let metadata = event.metadata();
        if *metadata.level() > bevy::log::Level::WARN
            || !metadata.target().starts_with("bevy_multilayer_ssao")
        {
            return;
        }
        struct Message(String);
        impl bevy::log::tracing::field::Visit for Message {
            fn record_debug(
                &mut self,
                field: &bevy::log::tracing::field::Field,
                value: &dyn std::fmt::Debug,
            ) {
                if field.name() == "message" {
                    self.0 = format!("{value:?}");
                }
            }
        }
        let mut message = Message(String::new());
        event.record(&mut message);
        LOGGED.lock().unwrap().push((*metadata.level(), message.0));
    }
}

fn record_log(_: &mut App) -> Option<bevy::log::BoxedLayer> {
    Some(Box::new(LogRecorder))
}

impl Harness {
    /// The warnings and errors the crate has logged since the harness started, as
    /// (level, message): read a slice of it from a length taken before.
    pub fn logged(&self) -> Vec<(bevy::log::Level, String)> {
        LOGGED.lock().unwrap().clone()
    }

    pub fn new() -> Self {
        let app = std::panic::catch_unwind(|| {
            let mut app = App::new();
            // Games compile pipelines asynchronously; the tests do so where they check
            // what happens before a pipeline is ready.
            let synchronous = std::env::var_os(crate::layers::ASYNC_PIPELINES_ENV).is_none();
            let mut plugins = support::headless_plugins_compiling(synchronous)
                .set(bevy::log::LogPlugin {
                    custom_layer: record_log,
                    ..default()
                })
                // glTF scenes load from the repository's `assets/` by absolute path.
                .set(AssetPlugin {
                    unapproved_path_mode: bevy::asset::UnapprovedPathMode::Allow,
                    ..default()
                });
            // A device constrained to a platform's limits, in the child processes of the
            // compatibility cases.
            // A device without timestamp queries, in the child process of the budget case.
            let disabled_features = crate::budget::disabled_features();
            let limits = crate::compatibility::constrained_limits();
            if limits.is_some() || disabled_features.is_some() {
                plugins = plugins.set(bevy::render::RenderPlugin {
                    render_creation: bevy::render::settings::WgpuSettings {
                        constrained_limits: limits,
                        disabled_features,
                        ..default()
                    }
                    .into(),
                    synchronous_pipeline_compilation: synchronous,
                    ..default()
                });
            }
            app.add_plugins((plugins, MultiLayerSsaoPlugin, RenderDiagnosticsPlugin));
            app
        });
        // Bevy panics while building the renderer when it finds no adapter.
        let mut app = app.unwrap_or_else(|_| panic!("{}", support::NO_ADAPTER));
        if std::env::var_os(crate::texel_reads::COUNT_TEXEL_READS_ENV).is_some() {
            app.add_plugins(bevy_multilayer_ssao::TexelReadCountPlugin);
        }
        app.init_resource::<RenderErrors>()
            .insert_resource(RenderErrorHandler(record_render_error));
        support::finish_headless(&mut app);
        Self { app, dumped: 0 }
    }

    /// Panics if wgpu raised an error since the last call, naming it and `what`.
    pub fn assert_no_render_errors(&mut self, what: &str) {
        let errors = std::mem::take(&mut self.app.world_mut().resource_mut::<RenderErrors>().0);
        assert!(errors.is_empty(), "{what}: wgpu raised {errors:#?}");
    }

    /// Bytes and count of the live GPU allocations whose label is one of `labels`, from
    /// wgpu's allocator report (sizes as the driver reserved them).
    pub fn allocated(&self, labels: &[&str]) -> (u64, usize) {
        self.allocations()
            .iter()
            .filter(|(name, _)| labels.contains(&name.as_str()))
            .fold((0, 0), |(bytes, count), (_, size)| {
                (bytes + size, count + 1)
            })
    }

    /// Label and size of every live GPU allocation, from wgpu's allocator report.
    pub fn allocations(&self) -> Vec<(String, u64)> {
        let report = self
            .app
            .world()
            .resource::<RenderDevice>()
            .wgpu_device()
            .generate_allocator_report()
            .expect("this backend gives no allocator report");
        report
            .allocations
            .iter()
            .map(|a| (a.name.clone(), a.size))
            .collect()
    }

    /// The adapter's name, for reports.
    pub fn adapter_name(&self) -> String {
        self.app
            .world()
            .resource::<bevy::render::renderer::RenderAdapterInfo>()
            .name
            .clone()
    }

    pub fn world_mut(&mut self) -> &mut World {
        self.app.world_mut()
    }

    /// Runs `frames` more frames with the current scene.
    pub fn step(&mut self, frames: u32) {
        for _ in 0..frames {
            support::pump(&mut self.app);
        }
    }

    /// Renders `shot` (after clearing the previous one) and reads the result back.
    ///
    /// With `SSAO_TEST_DUMP=DIR` in the environment, also writes the colour (PPM) and the
    /// AO (PGM) to DIR, for looking at what a test saw.
    pub fn render(&mut self, shot: Shot) -> Frame {
        let name = shot.scene.name;
        let camera = self.spawn(shot);
        self.step(3);
        self.settle();
        let frame = self.read_back(camera);
        self.assert_no_render_errors(name);
        if let Some(dir) = std::env::var_os("SSAO_TEST_DUMP") {
            self.dumped += 1;
            frame.dump(
                std::path::Path::new(&dir),
                &format!("{:02}_{name}", self.dumped),
            );
        }
        frame
    }

    /// Clears the previous shot and spawns this one; returns the camera.
    pub fn spawn(&mut self, shot: Shot) -> Entity {
        let target = self.spawn_scene(shot.scene.clone(), shot.size, shot.directional);
        self.spawn_camera(&shot, target)
    }

    /// Clears the previous shot, spawns `scene` (and a directional light of `directional`
    /// lux, if not 0) and returns a new colour target of `size`.
    pub fn spawn_scene(&mut self, scene: Scene, size: UVec2, directional: f32) -> Handle<Image> {
        let world = self.app.world_mut();
        support::despawn_all::<TestEntity>(world);
        scene.spawn_in_world(world, TestEntity);
        if directional > 0.0 {
            world.spawn((
                DirectionalLight {
                    illuminance: directional,
                    shadow_maps_enabled: false,
                    ..default()
                },
                Transform::from_xyz(1.0, 3.0, 2.0).looking_at(Vec3::ZERO, Vec3::Y),
                TestEntity,
            ));
        }
        self.new_target(size)
    }

    /// Clears the previous shot and spawns the first scene of the glTF file at `path`,
    /// waiting until it and its textures are loaded; returns it as a [`Scene`] with no
    /// objects of its own (they are in the world) and a camera pose that frames its
    /// triangles as the trade-off tool does, and its bounds' diagonal. Spawn cameras for
    /// it with [`spawn_camera`](Self::spawn_camera), which leaves the world's objects.
    pub fn spawn_gltf(&mut self, path: &str, name: &'static str) -> (Scene, f32) {
        support::despawn_all::<TestEntity>(self.app.world_mut());
        support::spawn_gltf(self.app.world_mut(), path, TestEntity)
            .and_then(|handle| support::wait_until_loaded(&mut self.app, &handle))
            .unwrap_or_else(|error| panic!("{name}: {error}"));
        let geometry = bevy_multilayer_ssao::reference::scene_geometry(self.app.world_mut());
        let (min, max) = geometry.triangles().iter().flatten().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), v| (lo.min(*v), hi.max(*v)),
        );
        assert!(min.x <= max.x, "{name} has no triangles");
        let (eye, target, diagonal) = support::frame_bounds(min, max);
        (
            Scene {
                name,
                objects: Vec::new(),
                eye,
                target,
            },
            diagonal,
        )
    }

    /// A new colour target of `size`.
    pub fn new_target(&mut self, size: UVec2) -> Handle<Image> {
        support::render_target(
            &mut self.app.world_mut().resource_mut::<Assets<Image>>(),
            size.x,
            size.y,
        )
    }

    /// Adds a camera as `shot` describes (its scene is not spawned: only its camera pose
    /// is used) drawing into `target`; with our AO, also an AO capture of the viewport's
    /// size, filled with NaN so that a pixel the AO stages miss shows.
    pub fn spawn_camera(&mut self, shot: &Shot, target: Handle<Image>) -> Entity {
        let world = self.app.world_mut();
        // Later cameras draw over earlier ones on a shared target, and only the first
        // clears it.
        let order = world.query::<&Camera>().iter(world).count() as isize;
        let clear_color = if shot.viewport.is_some() && order > 0 {
            ClearColorConfig::None
        } else {
            ClearColorConfig::Default
        };
        let mut camera = world.spawn((
            Camera3d::default(),
            Camera {
                viewport: shot.viewport.clone(),
                order,
                clear_color,
                ..default()
            },
            shot.projection.clone(),
            RenderTarget::from(target.clone()),
            shot.scene.camera_transform(),
            shot.msaa,
            Tonemapping::None,
            AmbientLight {
                color: Color::WHITE,
                brightness: shot.ambient,
                ..default()
            },
            bevy::core_pipeline::prepass::DepthPrepass,
            bevy::core_pipeline::prepass::NormalPrepass,
            TestEntity,
            RenderedImage(target),
        ));
        if shot.hdr {
            camera.insert(Hdr);
        }
        if let Some(ssao) = &shot.ssao {
            camera.insert(ssao.clone());
            if shot.debug_view != AoDebugView::None {
                camera.insert(shot.debug_view);
            }
            // Inserting the component may have added its required `Msaa::Off`.
            camera.insert(shot.msaa);
            let size = shot
                .viewport
                .as_ref()
                .map_or(shot.size, |v| v.physical_size);
            let mut capture = AoCapture::new_image(size.x, size.y);
            let nan = f32::NAN.to_le_bytes();
            if let Some(data) = capture.data.as_mut() {
                for texel in data.chunks_exact_mut(4) {
                    texel.copy_from_slice(&nan);
                }
            }
            let capture =
                camera.world_scope(|world| world.resource_mut::<Assets<Image>>().add(capture));
            camera.insert(AoCapture { image: capture });
        }
        camera.id()
    }

    /// Reads back the colour (and AO, if captured) of `camera`'s last frames.
    pub fn read_back(&mut self, camera: Entity) -> Frame {
        let world = self.app.world();
        let target = world.get::<RenderedImage>(camera).unwrap().0.clone();
        let capture = world.get::<AoCapture>(camera).map(|c| c.image.clone());
        let size_of = |image: &Handle<Image>| {
            let image = world.resource::<Assets<Image>>().get(image).unwrap();
            UVec2::new(image.width(), image.height())
        };
        let size = size_of(&target);
        let ao_size = capture.as_ref().map_or(size, size_of);
        let color = support::read_color(&mut self.app, target);
        let ao = capture.map(|image| support::read_r32(&mut self.app, image));
        let world = self.app.world();
        let camera_state = (
            world.get::<Camera>(camera).unwrap().clone(),
            *world.get::<GlobalTransform>(camera).unwrap(),
        );
        Frame {
            size,
            color,
            ao,
            ao_size,
            camera: camera_state,
        }
    }

    /// Whether any pipeline is still waiting to compile.
    fn pipelines_waiting(&self) -> bool {
        use bevy::render::{RenderApp, render_resource::PipelineCache};
        let render_world = self.app.sub_app(RenderApp).world();
        render_world
            .resource::<PipelineCache>()
            .waiting_pipelines()
            .next()
            .is_some()
    }

    /// Steps until no pipeline is waiting to compile, then once more, so that the frame
    /// after uses every pipeline the settings need. Pipelines are specialized when a
    /// camera first needs them, and some only once others are ready (the layered AO
    /// variant once the peel's are), so a fixed number of frames would not do.
    pub fn settle(&mut self) {
        if std::env::var_os(crate::layers::ASYNC_PIPELINES_ENV).is_some() {
            // Compiled in the background, pipelines take as many frames as they take.
            self.step_until_pipelines_are_ready(2000);
            self.step(1);
            return;
        }
        for _ in 0..30 {
            let waiting = self.pipelines_waiting();
            self.step(1);
            if !waiting {
                return;
            }
        }
        panic!("pipelines still compiling after 30 frames");
    }

    /// Runs frames until no pipeline is waiting to compile (at most `max_frames`).
    pub fn step_until_pipelines_are_ready(&mut self, max_frames: u32) {
        for _ in 0..max_frames {
            self.step(1);
            if !self.pipelines_waiting() {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        panic!("pipelines still compiling after {max_frames} frames");
    }

    /// The AO capture of `camera` from the next frame (one readback, no colour).
    pub fn read_ao(&mut self, camera: Entity) -> Vec<f32> {
        let capture = self.captures(&[camera]).remove(0);
        support::read_r32(&mut self.app, capture)
    }

    /// Resizes the colour target `camera` draws into to `size`.
    pub fn resize_target(&mut self, camera: Entity, size: UVec2) {
        let world = self.app.world_mut();
        let target = world
            .get::<bevy::camera::RenderTarget>(camera)
            .and_then(|t| t.as_image().cloned())
            .expect("the camera draws into an image");
        world
            .resource_mut::<Assets<Image>>()
            .get_mut(&target)
            .unwrap()
            .resize(bevy::render::render_resource::Extent3d {
                width: size.x,
                height: size.y,
                depth_or_array_layers: 1,
            });
    }

    /// The AO capture images of `cameras`.
    fn captures(&self, cameras: &[Entity]) -> Vec<Handle<Image>> {
        cameras
            .iter()
            .map(|&camera| {
                self.app
                    .world()
                    .get::<AoCapture>(camera)
                    .expect("the camera has no AO capture")
                    .image
                    .clone()
            })
            .collect()
    }

    /// The AO captures of `cameras`, all from the same frame (the next one).
    pub fn read_aos(&mut self, cameras: &[Entity]) -> Vec<Vec<f32>> {
        let captures = self.captures(cameras);
        support::read_textures(&mut self.app, &captures, 4)
            .iter()
            .map(|bytes| support::r32_floats(bytes))
            .collect()
    }

    /// The AO of each of `cameras` on each of the next `frames` frames, every frame read
    /// back from itself: `[frame][camera]`.
    pub fn read_ao_frames(&mut self, cameras: &[Entity], frames: usize) -> Vec<Vec<Vec<f32>>> {
        self.read_ao_frames_watching(cameras, frames, |_| {})
    }

    /// [`read_ao_frames`](Self::read_ao_frames), calling `watch` after each frame.
    pub fn read_ao_frames_watching(
        &mut self,
        cameras: &[Entity],
        frames: usize,
        mut watch: impl FnMut(&mut Self),
    ) -> Vec<Vec<Vec<f32>>> {
        let captures = self.captures(cameras);
        let mut pending = Vec::new();
        for _ in 0..frames {
            for capture in &captures {
                pending.push(support::request_readback(&mut self.app, capture, 4));
            }
            support::pump(&mut self.app);
            watch(self);
        }
        let floats: Vec<Vec<f32>> = support::collect_readbacks(&mut self.app, pending)
            .iter()
            .map(|bytes| support::r32_floats(bytes))
            .collect();
        floats.chunks(cameras.len()).map(<[_]>::to_vec).collect()
    }

    /// Overwrites `camera`'s AO capture image on the GPU with `value`, before the next
    /// frame's commands run (the image stays the same texture, so whatever still writes
    /// it shows).
    pub fn fill_capture(&mut self, camera: Entity, value: f32) {
        use bevy::render::{
            RenderApp,
            render_asset::RenderAssets,
            render_resource::{Extent3d, TexelCopyBufferLayout},
            renderer::RenderQueue,
            texture::GpuImage,
        };
        let handle = self.captures(&[camera]).remove(0);
        let render_world = self.app.sub_app(RenderApp).world();
        let image = render_world
            .resource::<RenderAssets<GpuImage>>()
            .get(&handle)
            .expect("the capture image is not on the GPU");
        let size = image.texture_descriptor.size;
        let data: Vec<u8> = (0..size.width * size.height)
            .flat_map(|_| value.to_le_bytes())
            .collect();
        render_world.resource::<RenderQueue>().write_texture(
            image.texture.as_image_copy(),
            &data,
            TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(size.width * 4),
                rows_per_image: None,
            },
            Extent3d {
                depth_or_array_layers: 1,
                ..size
            },
        );
    }

    /// The latest value of a diagnostic.
    pub fn diagnostic(&self, path: &bevy::diagnostic::DiagnosticPath) -> Option<f64> {
        self.app
            .world()
            .resource::<DiagnosticsStore>()
            .get(path)
            .and_then(|d| d.value())
    }

    /// Whether a GPU time span (or its CPU time, where timestamps are unsupported) has
    /// been recorded under `render/<span>/...`.
    pub fn span_recorded(&self, span: &str) -> bool {
        let store = self.app.world().resource::<DiagnosticsStore>();
        let prefix = format!("render/{span}/");
        store
            .iter()
            .any(|d| d.path().as_str().starts_with(&prefix) && d.measurement().is_some())
    }
}

/// Largest difference between the RGB channels of two sRGB colours, in 1/255.
pub fn channel_diff(a: &[u8; 4], b: &[u8; 4]) -> u8 {
    (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap()
}

/// The colour target of a test camera.
#[derive(Component)]
struct RenderedImage(Handle<Image>);
