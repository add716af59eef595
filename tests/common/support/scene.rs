//! Scenes to render: the built-in showcase, glTF files (loading, errors that name a missing feature), and clearing them.

use bevy::prelude::*;

use super::pump;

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
/// (CC0), in the repository but not in the published crate (see assets/README.md).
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
            "{name}: {path} is missing; assets/README.md says where it comes from"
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
