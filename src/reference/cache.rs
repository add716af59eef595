//! An on-disk cache of traced references.

use std::{
    hash::{Hash, Hasher},
    io::{Read, Write},
    path::PathBuf,
};

use bevy::prelude::*;

use super::{Reference, ReferenceSettings, ReferenceView, SceneGeometry, Tracer};

/// Bumped whenever the tracer's output for the same input changes.
const FORMAT_VERSION: u32 = 2;

/// Caches references in a directory, keyed by the scene's geometry (triangles and alpha
/// masks), the view, the radius, the estimator and the sample count.
pub struct ReferenceCache {
    dir: PathBuf,
}

impl ReferenceCache {
    /// A cache in `dir` (created when first written).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    /// The cached reference, or a new trace stored for next time.
    pub fn get_or_render(
        &self,
        geometry: &SceneGeometry,
        tracer: impl FnOnce() -> Tracer,
        view: &ReferenceView,
        settings: &ReferenceSettings,
        progress: bool,
    ) -> Reference {
        let path = self
            .dir
            .join(format!("{:016x}.ref", key(geometry, view, settings)));
        if let Some(reference) = read(&path, view, settings) {
            return reference;
        }
        let reference = tracer().render(view, settings, progress);
        if let Err(error) = write(&path, &reference) {
            warn!(
                "could not cache the reference in {}: {error}",
                path.display()
            );
        }
        reference
    }
}

fn key(geometry: &SceneGeometry, view: &ReferenceView, settings: &ReferenceSettings) -> u64 {
    let mut hasher = std::hash::DefaultHasher::new();
    FORMAT_VERSION.hash(&mut hasher);
    geometry.hash_into(&mut hasher);
    let floats = view
        .clip_from_view
        .to_cols_array()
        .into_iter()
        .chain(view.world_from_view.to_cols_array())
        .chain([settings.radius]);
    for f in floats {
        f.to_bits().hash(&mut hasher);
    }
    view.size.to_array().hash(&mut hasher);
    settings.samples.hash(&mut hasher);
    settings.estimator.hash(&mut hasher);
    hasher.finish()
}

fn write(path: &PathBuf, reference: &Reference) -> std::io::Result<()> {
    std::fs::create_dir_all(path.parent().unwrap())?;
    let mut bytes = Vec::with_capacity(reference.ao.len() * 12 + 8);
    bytes.extend(reference.size.x.to_le_bytes());
    bytes.extend(reference.size.y.to_le_bytes());
    for values in [
        &reference.ao,
        &reference.first_layer_ao,
        &reference.view_depth,
    ] {
        bytes.extend(values.iter().flat_map(|v| v.to_le_bytes()));
    }
    std::fs::File::create(path)?.write_all(&bytes)
}

fn read(path: &PathBuf, view: &ReferenceView, settings: &ReferenceSettings) -> Option<Reference> {
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .ok()?
        .read_to_end(&mut bytes)
        .ok()?;
    let word = |i: usize| u32::from_le_bytes(bytes[i * 4..i * 4 + 4].try_into().unwrap());
    let n = (view.size.x * view.size.y) as usize;
    if bytes.len() != 8 + n * 12 || UVec2::new(word(0), word(1)) != view.size {
        return None;
    }
    let values = |k: usize| {
        (0..n)
            .map(|i| f32::from_bits(word(2 + k * n + i)))
            .collect()
    };
    Some(Reference {
        size: view.size,
        ao: values(0),
        first_layer_ao: values(1),
        view_depth: values(2),
        settings: *settings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::Estimator;

    #[test]
    fn a_cached_reference_reads_back_identically() {
        let geometry = SceneGeometry::opaque(vec![[
            Vec3::new(-5.0, -5.0, 0.0),
            Vec3::new(5.0, -5.0, 0.0),
            Vec3::new(0.0, 5.0, 0.0),
        ]]);
        let view = ReferenceView {
            size: UVec2::new(8, 4),
            clip_from_view: Mat4::perspective_infinite_reverse_rh(1.0, 2.0, 0.1),
            world_from_view: Mat4::from_translation(Vec3::new(0.0, 0.0, 3.0)),
        };
        let settings = ReferenceSettings {
            radius: 0.5,
            samples: 4,
            estimator: Estimator::Hbao,
        };
        let dir = std::env::temp_dir().join(format!("mlssao-cache-test-{}", std::process::id()));
        let cache = ReferenceCache::new(&dir);
        let first = cache.get_or_render(
            &geometry,
            || Tracer::from_geometry(&geometry),
            &view,
            &settings,
            false,
        );
        let second = cache.get_or_render(
            &geometry,
            || panic!("the second call must come from the cache"),
            &view,
            &settings,
            false,
        );
        assert_eq!(first, second);
        let _ = std::fs::remove_dir_all(dir);
    }
}
