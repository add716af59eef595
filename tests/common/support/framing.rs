//! Framing a loaded scene: the bounds of its meshes and a camera pose that sees them.

use bevy::prelude::*;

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
