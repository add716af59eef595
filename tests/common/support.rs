//! Helpers shared by the examples and the GPU tests: a headless app pumped frame by frame,
//! and an image render target.

#![allow(dead_code)]

use bevy::{
    asset::RenderAssetUsages,
    prelude::*,
    render::{
        RenderPlugin,
        pipelined_rendering::PipelinedRenderingPlugin,
        render_resource::{Extent3d, PollType, TextureDimension, TextureFormat, TextureUsages},
        renderer::RenderDevice,
    },
    window::ExitCondition,
    winit::WinitPlugin,
};

/// What to tell someone whose machine has no GPU adapter wgpu can use.
pub const NO_ADAPTER: &str = "No GPU adapter found. Rendering needs a GPU with a Vulkan driver, or Mesa's \
    software Vulkan driver: install it with `apt-get install -y mesa-vulkan-drivers` (Debian/Ubuntu), \
    then run again.";

/// `DefaultPlugins` without a window or an event loop; frames are rendered by [`pump`].
pub fn headless_plugins() -> bevy::app::PluginGroupBuilder {
    headless_plugins_compiling(true)
}

/// [`headless_plugins`], compiling pipelines before the frame that needs them
/// (`synchronous`) or in the background, as a game does.
pub fn headless_plugins_compiling(synchronous: bool) -> bevy::app::PluginGroupBuilder {
    DefaultPlugins
        .set(WindowPlugin {
            primary_window: None,
            exit_condition: ExitCondition::DontExit,
            ..default()
        })
        .set(RenderPlugin {
            synchronous_pipeline_compilation: synchronous,
            ..default()
        })
        .disable::<WinitPlugin>()
        .disable::<PipelinedRenderingPlugin>()
}

/// Finishes building a headless app (waiting for the renderer) so it can be pumped.
pub fn finish_headless(app: &mut App) {
    while app.plugins_state() == bevy::app::PluginsState::Adding {
        bevy::tasks::tick_global_task_pools_on_main_thread();
    }
    app.finish();
    app.cleanup();
    assert!(
        app.world().get_resource::<RenderDevice>().is_some(),
        "{NO_ADAPTER}"
    );
}

/// Renders one frame and waits for the GPU to finish it.
pub fn pump(app: &mut App) {
    app.update();
    app.world()
        .resource::<RenderDevice>()
        .wgpu_device()
        .poll(PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .expect("device poll failed");
}

/// An sRGB colour image a camera can render into and a screenshot can read.
pub fn render_target(images: &mut Assets<Image>, width: u32, height: u32) -> Handle<Image> {
    let mut image = Image::new_uninit(
        Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::RENDER_WORLD,
    );
    image.texture_descriptor.usage |=
        TextureUsages::RENDER_ATTACHMENT | TextureUsages::COPY_SRC | TextureUsages::TEXTURE_BINDING;
    images.add(image)
}

/// The value following `flag` on the command line, if any.
pub fn arg_value(flag: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1).cloned())
}

/// Whether `flag` is on the command line.
pub fn has_flag(flag: &str) -> bool {
    std::env::args().any(|a| a == flag)
}

/// Reads a texture back to the CPU (pumping frames until it arrives), without the row
/// padding of the copy.
pub fn read_texture(app: &mut App, image: Handle<Image>, bytes_per_pixel: u32) -> Vec<u8> {
    read_textures(app, &[image], bytes_per_pixel).remove(0)
}

/// Reads textures back to the CPU, all copied in the same frame (pumping frames until
/// every copy arrives), without the row padding of the copies.
pub fn read_textures(
    app: &mut App,
    images: &[Handle<Image>],
    bytes_per_pixel: u32,
) -> Vec<Vec<u8>> {
    let pending = images
        .iter()
        .map(|image| request_readback(app, image, bytes_per_pixel))
        .collect();
    collect_readbacks(app, pending)
}

/// A texture readback requested for the next frame rendered (see [`request_readback`]).
pub struct PendingReadback {
    size: UVec2,
    bytes_per_pixel: u32,
    data: std::sync::Arc<std::sync::Mutex<Option<Vec<u8>>>>,
    reader: Entity,
}

/// Asks for `image` to be read back from the next frame rendered; [`collect_readbacks`]
/// waits for it.
pub fn request_readback(
    app: &mut App,
    image: &Handle<Image>,
    bytes_per_pixel: u32,
) -> PendingReadback {
    use bevy::render::gpu_readback::{Readback, ReadbackComplete};

    let size = {
        let images = app.world().resource::<Assets<Image>>();
        let image = images.get(image).expect("no such image");
        UVec2::new(image.width(), image.height())
    };
    let data: std::sync::Arc<std::sync::Mutex<Option<Vec<u8>>>> = default();
    let sink = data.clone();
    let reader = app
        .world_mut()
        .spawn(Readback::texture(image.clone()))
        // A `Readback` reads every frame while it lives: keep the first, which is the
        // frame it was requested for.
        .observe(move |event: On<ReadbackComplete>| {
            sink.lock()
                .unwrap()
                .get_or_insert_with(|| event.data.clone());
        })
        .id();
    PendingReadback {
        size,
        bytes_per_pixel,
        data,
        reader,
    }
}

/// Pumps frames until every readback of `pending` has arrived (at most 10), and returns
/// their bytes without the row padding of the copies.
pub fn collect_readbacks(app: &mut App, pending: Vec<PendingReadback>) -> Vec<Vec<u8>> {
    for _ in 0..10 {
        if pending.iter().all(|p| p.data.lock().unwrap().is_some()) {
            break;
        }
        pump(app);
    }
    pending
        .into_iter()
        .map(|p| {
            app.world_mut().despawn(p.reader);
            let data = p
                .data
                .lock()
                .unwrap()
                .take()
                .expect("texture readback did not complete within 10 frames");
            without_row_padding(data, p.size, p.bytes_per_pixel)
        })
        .collect()
}

/// A texture readback's bytes without the padding that rounds each row of the copy up to
/// 256 bytes.
pub fn without_row_padding(data: Vec<u8>, size: UVec2, bytes_per_pixel: u32) -> Vec<u8> {
    let row = (size.x * bytes_per_pixel) as usize;
    if data.len() == row * size.y as usize {
        return data;
    }
    let padded_row = row.next_multiple_of(256);
    assert_eq!(
        data.len(),
        padded_row * size.y as usize,
        "unexpected readback size"
    );
    data.chunks_exact(padded_row)
        .flat_map(|r| r[..row].iter().copied())
        .collect()
}

/// Reads an sRGB colour image back as RGBA pixels.
pub fn read_color(app: &mut App, image: Handle<Image>) -> Vec<[u8; 4]> {
    read_texture(app, image, 4)
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect()
}

/// Reads an `R32Float` image (such as an `SsaoCapture` target) back as floats.
pub fn read_r32(app: &mut App, image: Handle<Image>) -> Vec<f32> {
    r32_floats(&read_texture(app, image, 4))
}

/// The floats of an `R32Float` texture's bytes.
pub fn r32_floats(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// Parses `WxH`.
pub fn parse_size(text: &str) -> Option<UVec2> {
    let (w, h) = text.split_once('x')?;
    Some(UVec2::new(w.parse().ok()?, h.parse().ok()?))
}

/// The median of `values`, if any.
pub fn median(mut values: Vec<f64>) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    Some(values[values.len() / 2])
}

/// What [`measure`] saw.
pub struct Measurement {
    /// Median `render/<span>/elapsed_gpu` per span, in ms; `None` where none was recorded.
    pub span_ms: Vec<Option<f64>>,
    /// Median wall-clock time of a whole frame (update and waiting for the GPU), in ms.
    pub frame_ms: f64,
}

/// Renders `warmup` frames, then `frames` more from a clean diagnostics history, and
/// returns the median time of each span and of a whole frame.
pub fn measure(app: &mut App, spans: &[&str], warmup: usize, frames: usize) -> Measurement {
    use bevy::diagnostic::DiagnosticsStore;
    use bevy_multilayer_ssao::diagnostics::elapsed_gpu_path;

    for _ in 0..warmup {
        pump(app);
    }
    let paths: Vec<_> = spans.iter().map(|s| elapsed_gpu_path(s)).collect();
    let mut store = app.world_mut().resource_mut::<DiagnosticsStore>();
    for path in &paths {
        if let Some(d) = store.get_mut(path) {
            d.clear_history();
        }
    }
    let mut frame_ms = Vec::with_capacity(frames);
    for _ in 0..frames.max(1) {
        let start = std::time::Instant::now();
        pump(app);
        frame_ms.push(start.elapsed().as_secs_f64() * 1e3);
    }
    let store = app.world().resource::<DiagnosticsStore>();
    Measurement {
        span_ms: paths
            .iter()
            .map(|p| {
                store
                    .get(p)
                    .and_then(|d| median(d.values().copied().collect()))
            })
            .collect(),
        frame_ms: median(frame_ms).unwrap(),
    }
}

/// A startup system that spawns the showcase scene lit by `sun` from above and in front.
pub fn spawn_showcase(
    sun: DirectionalLight,
) -> impl FnMut(Commands, ResMut<Assets<Mesh>>, ResMut<Assets<StandardMaterial>>) {
    move |mut commands, mut meshes, mut materials| {
        crate::scenes::showcase().spawn(
            &mut commands,
            &mut meshes,
            &mut materials,
            Name::new("scene"),
        );
        commands.spawn((
            sun,
            Transform::from_xyz(3.0, 6.0, 4.0).looking_at(Vec3::ZERO, Vec3::Y),
        ));
    }
}

/// Despawns every entity that has component `M`.
pub fn despawn_all<M: Component>(world: &mut World) {
    let entities: Vec<Entity> = world
        .query_filtered::<Entity, With<M>>()
        .iter(world)
        .collect();
    for entity in entities {
        world.despawn(entity);
    }
}

/// Whether `name` is the path of a glTF file (`.gltf` or `.glb`).
pub fn is_gltf_path(name: &str) -> bool {
    std::path::Path::new(name)
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

/// The glTF scenes the examples know by name, and their files (from the crate's root, so
/// the tools run from any directory). `flight_helmet` is Khronos' "Flight Helmet" sample
/// (CC0), which is not shipped with the crate; assets/README.md says where to get it.
pub const GLTF_SCENES: [(&str, &str); 1] = [(
    "flight_helmet",
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/FlightHelmet/FlightHelmet.gltf"
    ),
)];

/// The file of the glTF scene called `name` in [`GLTF_SCENES`]: `None` for another name,
/// an error saying where to get it when the file is missing.
pub fn named_gltf(name: &str) -> Option<Result<&'static str, String>> {
    let (name, path) = GLTF_SCENES.into_iter().find(|(n, _)| *n == name)?;
    Some(if std::path::Path::new(path).is_file() {
        Ok(path)
    } else {
        Err(format!(
            "{name}: {path} is missing; assets/README.md says where to download it"
        ))
    })
}

/// Starts loading the first scene of the glTF file at `path` and spawns it tagged with
/// `marker`. The app's `AssetPlugin` must allow unapproved paths, as the file may be
/// anywhere on disk.
pub fn spawn_gltf(
    world: &mut World,
    path: &str,
    marker: impl Bundle,
) -> Result<UntypedHandle, String> {
    let absolute = std::fs::canonicalize(path).map_err(|e| format!("cannot open {path}: {e}"))?;
    let handle = world.resource::<AssetServer>().load(
        bevy::gltf::GltfAssetLabel::Scene(0).from_asset(absolute.to_string_lossy().into_owned()),
    );
    world.spawn((
        bevy::world_serialization::WorldAssetRoot(handle.clone()),
        marker,
    ));
    Ok(handle.untyped())
}

/// Where the loading of an asset stands.
pub enum Loading {
    Pending,
    Ready,
    Failed(String),
}

pub fn loading(world: &World, handle: &UntypedHandle) -> Loading {
    use bevy::asset::{LoadState, RecursiveDependencyLoadState};
    let server = world.resource::<AssetServer>();
    if server.is_loaded_with_dependencies(handle) {
        Loading::Ready
    } else if let Some(LoadState::Failed(error)) = server.get_load_state(handle) {
        Loading::Failed(with_feature_hint(error.to_string()))
    } else if let Some(RecursiveDependencyLoadState::Failed(error)) =
        server.get_recursive_dependency_load_state(handle)
    {
        // A texture the scene refers to by file failed, not the scene itself.
        Loading::Failed(with_feature_hint(error.to_string()))
    } else {
        Loading::Pending
    }
}

/// Bevy's cargo feature for each image format a glTF scene may use, and the names its
/// MIME type and file extensions contain.
const IMAGE_FEATURES: [(&str, &[&str]); 10] = [
    ("png", &["png"]),
    ("jpeg", &["jpeg", "jpg"]),
    ("ktx2", &["ktx2"]),
    ("webp", &["webp"]),
    ("basis-universal", &["basis"]),
    ("dds", &["dds"]),
    ("tga", &["tga"]),
    ("bmp", &["bmp"]),
    ("exr", &["exr"]),
    ("hdr", &["hdr"]),
];

/// `error`, and which of Bevy's cargo features would read the image format it names, if
/// it is Bevy's error for a format it was built without: the glTF loader's "invalid image
/// mime type: image/webp", the image loader's "invalid image extension: webp" for a
/// texture in a file of its own, or the asset server's "no `AssetLoader` found for the
/// following extension: webp". The examples' build enables
/// `png`, `jpeg` and `ktx2`.
pub fn with_feature_hint(error: String) -> String {
    let lower = error.to_lowercase();
    let Some((_, format)) = [
        "invalid image mime type:",
        "invalid image extension:",
        "no `assetloader` found for",
    ]
    .iter()
    .find_map(|marker| lower.split_once(marker)) else {
        return error;
    };
    match IMAGE_FEATURES
        .iter()
        .find(|(_, names)| names.iter().any(|name| format.contains(name)))
    {
        Some((feature, _)) => format!(
            "{error}\n(this image format needs Bevy's `{feature}` cargo feature: add it to the \
             features of the `bevy` dependency in Cargo.toml)"
        ),
        None => error,
    }
}

/// Pumps a headless app until `handle` has loaded with its dependencies (and a few frames
/// more, so its meshes are spawned and their bounds computed), or fails.
pub fn wait_until_loaded(app: &mut App, handle: &UntypedHandle) -> Result<(), String> {
    for _ in 0..600 {
        match loading(app.world(), handle) {
            Loading::Ready => {
                for _ in 0..3 {
                    pump(app);
                }
                return Ok(());
            }
            Loading::Failed(error) => return Err(error),
            Loading::Pending => pump(app),
        }
    }
    Err("did not load in 600 frames".into())
}

/// World-space bounds of every mesh in `world`, from the boxes Bevy computes for culling.
pub fn mesh_bounds(world: &mut World) -> Option<(Vec3, Vec3)> {
    let mut boxes =
        world.query_filtered::<(&bevy::camera::primitives::Aabb, &GlobalTransform), With<Mesh3d>>();
    boxes.iter(world).fold(None, |bounds, (aabb, transform)| {
        let (center, half) = (Vec3::from(aabb.center), Vec3::from(aabb.half_extents));
        let corners = (0..8).map(|i| {
            let sign = Vec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            transform.transform_point(center + sign * half)
        });
        Some(
            corners.fold(bounds.unwrap_or((Vec3::MAX, Vec3::MIN)), |(lo, hi), c| {
                (lo.min(c), hi.max(c))
            }),
        )
    })
}

/// A camera pose (eye, target) that shows the box `min..max` whole from above and to the
/// side, and the box's diagonal.
pub fn frame_bounds(min: Vec3, max: Vec3) -> (Vec3, Vec3, f32) {
    let center = (min + max) * 0.5;
    let diagonal = (max - min).length();
    let eye = center + Vec3::new(0.6, 0.35, 1.0).normalize() * diagonal * 0.9;
    (eye, center, diagonal)
}
