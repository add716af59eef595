//! A headless Bevy app that renders a scene to an image and reads back the lit colour and
//! the ambient occlusion, on whatever GPU adapter wgpu finds (Mesa's lavapipe on machines
//! without a GPU).

use bevy::{
    camera::RenderTarget,
    core_pipeline::tonemapping::Tonemapping,
    diagnostic::DiagnosticsStore,
    prelude::*,
    render::{diagnostic::RenderDiagnosticsPlugin, view::Msaa},
};
use bevy_multilayer_ssao::{MultiLayerSsao, MultiLayerSsaoPlugin, SsaoCapture};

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
    /// Brightness of the camera's ambient light (cd/m²).
    pub ambient: f32,
    /// Illuminance of a directional light from above and behind the camera (lux); 0 = none.
    pub directional: f32,
    pub msaa: Msaa,
}

impl Shot {
    pub fn new(scene: Scene) -> Self {
        Self {
            scene,
            size: UVec2::new(160, 90),
            projection: Projection::Perspective(PerspectiveProjection::default()),
            ssao: Some(MultiLayerSsao::default()),
            ambient: 1000.0,
            directional: 0.0,
            msaa: Msaa::Off,
        }
    }

    pub fn msaa(mut self, msaa: Msaa) -> Self {
        self.msaa = msaa;
        self
    }

    pub fn ssao(mut self, ssao: Option<MultiLayerSsao>) -> Self {
        self.ssao = ssao;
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
    /// Final ambient occlusion per pixel (1 = unoccluded), when the shot had our AO.
    pub ao: Option<Vec<f32>>,
    /// The camera, to project world points to pixels.
    camera: (Camera, GlobalTransform),
}

impl Frame {
    fn dump(&self, dir: &std::path::Path, name: &str) {
        std::fs::create_dir_all(dir).unwrap();
        let header = |magic: &str| format!("{magic}\n{} {}\n255\n", self.size.x, self.size.y);
        let mut ppm = header("P6").into_bytes();
        ppm.extend(self.color.iter().flat_map(|c| [c[0], c[1], c[2]]));
        std::fs::write(dir.join(format!("{name}_color.ppm")), ppm).unwrap();
        if let Some(ao) = &self.ao {
            let mut pgm = header("P5").into_bytes();
            pgm.extend(ao.iter().map(|a| (a.clamp(0.0, 1.0) * 255.0).round() as u8));
            std::fs::write(dir.join(format!("{name}_ao.pgm")), pgm).unwrap();
        }
    }

    pub fn ao(&self) -> &[f32] {
        self.ao.as_deref().expect("this shot rendered no AO")
    }

    /// AO at pixel (x, y).
    pub fn ao_at(&self, pixel: UVec2) -> f32 {
        self.ao()[(pixel.y * self.size.x + pixel.x) as usize]
    }

    /// The pixel a world-space point lands on, if it is on screen.
    pub fn pixel_of(&self, world: Vec3) -> Option<UVec2> {
        let (camera, transform) = &self.camera;
        let p = camera.world_to_viewport(transform, world).ok()?;
        let p = p.floor();
        (p.x >= 0.0 && p.y >= 0.0 && p.x < self.size.x as f32 && p.y < self.size.y as f32)
            .then(|| UVec2::new(p.x as u32, p.y as u32))
    }
}

pub struct Harness {
    app: App,
    dumped: u32,
}

impl Harness {
    pub fn new() -> Self {
        let app = std::panic::catch_unwind(|| {
            let mut app = App::new();
            app.add_plugins((
                support::headless_plugins(),
                MultiLayerSsaoPlugin,
                RenderDiagnosticsPlugin,
            ));
            app
        });
        // Bevy panics while building the renderer when it finds no adapter.
        let mut app = app.unwrap_or_else(|_| panic!("{}", support::NO_ADAPTER));
        support::finish_headless(&mut app);
        Self { app, dumped: 0 }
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
        let frame = self.read_back(camera);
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
        let world = self.app.world_mut();
        support::despawn_all::<TestEntity>(world);

        let size = shot.size;
        let target =
            support::render_target(&mut world.resource_mut::<Assets<Image>>(), size.x, size.y);

        let camera_transform = shot.scene.camera_transform();
        world.resource_scope(|world, mut meshes: Mut<Assets<Mesh>>| {
            world.resource_scope(|world, mut materials: Mut<Assets<StandardMaterial>>| {
                let mut commands = world.commands();
                shot.scene
                    .spawn(&mut commands, &mut meshes, &mut materials, TestEntity);
            });
        });
        world.flush();

        if shot.directional > 0.0 {
            world.spawn((
                DirectionalLight {
                    illuminance: shot.directional,
                    shadow_maps_enabled: false,
                    ..default()
                },
                Transform::from_xyz(1.0, 3.0, 2.0).looking_at(Vec3::ZERO, Vec3::Y),
                TestEntity,
            ));
        }

        let mut camera = world.spawn((
            Camera3d::default(),
            shot.projection,
            RenderTarget::from(target.clone()),
            camera_transform,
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
        if let Some(ssao) = shot.ssao {
            camera.insert(ssao);
            // Inserting the component may have added its required `Msaa::Off`.
            camera.insert(shot.msaa);
            let capture = SsaoCapture::new_image(size.x, size.y);
            let capture =
                camera.world_scope(|world| world.resource_mut::<Assets<Image>>().add(capture));
            camera.insert(SsaoCapture { image: capture });
        }
        camera.id()
    }

    /// Reads back the colour (and AO, if captured) of `camera`'s last frames.
    pub fn read_back(&mut self, camera: Entity) -> Frame {
        let world = self.app.world();
        let target = world.get::<RenderedImage>(camera).unwrap().0.clone();
        let capture = world.get::<SsaoCapture>(camera).map(|c| c.image.clone());
        let size = {
            let image = world.resource::<Assets<Image>>().get(&target).unwrap();
            UVec2::new(image.width(), image.height())
        };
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
            camera: camera_state,
        }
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

/// The colour target of a test camera.
#[derive(Component)]
struct RenderedImage(Handle<Image>);
