//! The peel's part in the main world: the culling [`Frustum`] of each camera whose layers
//! have a border, widened to the border so meshes that are only in the border are drawn,
//! and the widened projection the layers are rendered with.

use bevy::{
    camera::{Projection, primitives::Frustum},
    math::primitives::ViewFrustum,
    prelude::*,
};

use crate::{
    MultiLayerSsao,
    extract::{UsableCamera, gets_ambient_occlusion},
};

/// Widens the culling frustum of every camera whose layers have a border, so meshes that
/// are only in the border reach the peel phase; puts back the plain frustum once a camera
/// no longer needs it. Runs every frame after Bevy's `update_frusta`, which recomputes
/// the frustum only when the camera moves or its projection changes.
pub(super) fn widen_frusta(mut commands: Commands, mut cameras: FrustumQuery) {
    for (entity, camera, transform, projection, mut frustum, settings, widened, usable) in
        &mut cameras
    {
        let size = camera.physical_viewport_size().unwrap_or_default();
        let border = settings
            .filter(|_| gets_ambient_occlusion(camera, usable.0, usable.1))
            .map(MultiLayerSsao::clamped)
            .filter(|settings| settings.peels(size.x))
            .map_or(0, |settings| settings.border_pixels(size.x));
        if border == 0 {
            if widened {
                *frustum = projection.compute_frustum(transform);
                commands.entity(entity).remove::<WidenedFrustum>();
            }
            continue;
        }
        let clip_from_world = widened_clip_from_view(projection.get_clip_from_view(), size, border)
            * transform.affine().inverse();
        *frustum = Frustum(ViewFrustum::from_clip_from_world_custom_far(
            &clip_from_world,
            &transform.translation(),
            &transform.back(),
            projection.far(),
        ));
        if !widened {
            commands.entity(entity).insert(WidenedFrustum);
        }
    }
}

/// The cameras [`widen_frusta`] looks after: those with our component, and those whose
/// frustum it widened.
type FrustumQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static Camera,
        &'static GlobalTransform,
        &'static Projection,
        &'static mut Frustum,
        Option<&'static MultiLayerSsao>,
        Has<WidenedFrustum>,
        UsableCamera,
    ),
    Or<(With<MultiLayerSsao>, With<WidenedFrustum>)>,
>;

/// Marks a camera whose [`Frustum`] [`widen_frusta`] has widened.
#[derive(Component)]
pub(super) struct WidenedFrustum;

/// `clip_from_view` scaled in x and y so that a `size` viewport covers the inner
/// rectangle of `size + 2 · border` pixels: viewport pixel `i` lands on pixel
/// `i + border`, at the same depth.
pub(crate) fn widened_clip_from_view(clip_from_view: Mat4, size: UVec2, border: u32) -> Mat4 {
    let size = size.as_vec2();
    let scale = size / (size + Vec2::splat(2.0 * border as f32));
    Mat4::from_scale(scale.extend(1.0)) * clip_from_view
}
