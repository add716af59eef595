//! A CPU ray-traced ambient occlusion reference, and metrics that compare AO images with it.
//!
//! The reference traces exactly what Bevy's depth prepass draws ([`scene_geometry`] reads
//! the `Assets<Mesh>`, `GlobalTransform`s and `StandardMaterial`s of the main world; hits
//! that an alpha-masked material discards are passed through) from the same camera
//! ([`ReferenceView::from_camera`], any Bevy projection, including the infinite reverse-Z
//! perspective): one primary ray per pixel centre, then hemisphere rays of length R around
//! the geometric normal of the first hit. Two estimators ([`Estimator`]):
//!
//! - [`Estimator::Cosine`]: cosine-weighted directions, `AO = 1 − hits / N`, the physically
//!   meaningful AO for Lambertian ambient light (as XeGTAO's reference);
//! - [`Estimator::Hbao`]: the HBAO definition, uniform in solid angle with the falloff
//!   `W(r) = 1 − r²/R²` of the closest hit: `AO = 1 − Σ W(r_i) / N`.
//!
//! Directions follow the R2 low-discrepancy sequence with a per-pixel Cranley–Patterson
//! rotation. Pixels run in parallel (rayon) over a BVH from `obvhs`; results can be cached
//! on disk ([`ReferenceCache`]). Available with the `reference` cargo feature (off by
//! default, so games do not compile it).
//!
//! Cost: `width × height × (samples + 1)` rays; about 3 M rays/s on two cores, so a
//! 640×360 reference at 256 samples takes about 20 s. Alpha-masked triangles cost a texture
//! lookup per candidate hit.

mod cache;
pub mod images;
pub mod metrics;
mod scene;

use std::{
    io::{IsTerminal, Write},
    sync::atomic::{AtomicUsize, Ordering},
    time::{Duration, Instant},
};

use bevy::{
    math::{Vec3A, Vec4Swizzles},
    prelude::*,
};
use obvhs::{
    BvhBuildParams,
    cwbvh::{CwBvh, builder::build_cwbvh_from_tris},
    ray::{Ray, RayHit},
    triangle::Triangle,
};
use rayon::prelude::*;

pub use cache::ReferenceCache;
pub use scene::{SceneGeometry, scene_geometry};

use scene::{AlphaMask, MaskedTriangle};

/// Float rounding the hemisphere rays' origin offset must clear, in units of
/// `f32::EPSILON ×` the scene's largest coordinate magnitude M. A hit point rebuilt on its
/// triangle is exact to a few ulps of M, and the intersection test's own rounding is of
/// the same order, so 16 leaves a margin of several times both.
const PRECISION_OFFSET: f32 = 16.0;

/// Most the hemisphere rays' origin offset may be, as a fraction of R. Lifting the origin
/// by ε misses occluders within ε of the surface and shifts hit distances by about ε, an
/// AO error of the order of ε / R: 10⁻³ stays well below the Monte Carlo noise of any
/// practical sample count (`0.5 / √N ≥ 0.0078` for N ≤ 4096).
const RADIUS_OFFSET: f32 = 1e-3;

/// How the reference weights the hemisphere.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Reflect)]
pub enum Estimator {
    /// Cosine-weighted directions, no falloff: `AO = 1 − hits / N`.
    Cosine,
    /// Uniform solid angle with the HBAO falloff `W(r) = 1 − r²/R²` of the closest hit.
    Hbao,
}

impl Estimator {
    /// Lower-case name, as used in file names and reports (`cosine`, `hbao`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Cosine => "cosine",
            Self::Hbao => "hbao",
        }
    }
}

/// What to trace.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceSettings {
    /// Ray length R, in world units (the AO radius).
    pub radius: f32,
    /// Hemisphere rays per pixel. Noise is at most `0.5 / √samples` per pixel.
    pub samples: u32,
    /// The hemisphere weighting.
    pub estimator: Estimator,
}

/// A camera as the reference sees it: pixel size and the matrices of the render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceView {
    /// Size of the image in pixels.
    pub size: UVec2,
    /// Projection of the render (`Camera::clip_from_view`).
    pub clip_from_view: Mat4,
    /// The camera's world transform (`GlobalTransform::to_matrix`).
    pub world_from_view: Mat4,
}

impl ReferenceView {
    /// The view of a Bevy camera, at its current target size.
    pub fn from_camera(camera: &Camera, transform: &GlobalTransform) -> Option<Self> {
        Some(Self {
            size: camera.physical_viewport_size()?,
            clip_from_view: camera.clip_from_view(),
            world_from_view: transform.to_matrix(),
        })
    }

    /// The world point that `pixel`'s centre sees at view depth `view_depth` (as
    /// [`Reference::view_depth`] gives it).
    pub fn point_at(&self, pixel: UVec2, view_depth: f32) -> Vec3 {
        let (origin, direction) = self.primary_ray(&self.world_from_clip(), pixel);
        let forward = -self.world_from_view.z_axis.xyz().normalize();
        // The ray starts on the near plane: advance it to the depth along the forward axis.
        let t = (view_depth - self.view_depth(origin)) / direction.dot(forward);
        origin + direction * t
    }

    /// Where a world point lands in the image, in pixels from the top-left corner (pixel
    /// `(i, j)` spans `[i, i + 1) × [j, j + 1)`), if it is in front of the camera, and its
    /// view depth.
    pub fn project(&self, world: Vec3) -> Option<(Vec2, f32)> {
        let clip = self.clip_from_view * self.world_from_view.inverse() * world.extend(1.0);
        if clip.w <= 0.0 {
            return None;
        }
        let ndc = clip.xy() / clip.w;
        let position = Vec2::new((ndc.x + 1.0) * 0.5, (1.0 - ndc.y) * 0.5) * self.size.as_vec2();
        Some((position, self.view_depth(world)))
    }

    fn world_from_clip(&self) -> Mat4 {
        self.world_from_view * self.clip_from_view.inverse()
    }

    /// The primary ray through the centre of `pixel`: origin on the near plane.
    fn primary_ray(&self, world_from_clip: &Mat4, pixel: UVec2) -> (Vec3, Vec3) {
        let uv = (pixel.as_vec2() + 0.5) / self.size.as_vec2();
        let ndc = Vec2::new(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0);
        // Device depth 1 is the near plane; 0.5 lies beyond it for every Bevy projection.
        let unproject = |depth: f32| {
            let p = *world_from_clip * Vec4::new(ndc.x, ndc.y, depth, 1.0);
            p.xyz() / p.w
        };
        let near = unproject(1.0);
        (near, (unproject(0.5) - near).normalize())
    }

    /// View depth (distance along the camera's forward axis) of a world point.
    fn view_depth(&self, world: Vec3) -> f32 {
        let forward = -self.world_from_view.z_axis.xyz().normalize();
        (world - self.world_from_view.w_axis.xyz()).dot(forward)
    }

    /// The pixel a world point projects to, if it is on screen.
    fn pixel_of(&self, clip_from_world: &Mat4, world: Vec3) -> Option<UVec2> {
        let clip = *clip_from_world * world.extend(1.0);
        if clip.w <= 0.0 {
            return None;
        }
        let ndc = clip.xy() / clip.w;
        let px = Vec2::new((ndc.x + 1.0) * 0.5, (1.0 - ndc.y) * 0.5) * self.size.as_vec2();
        (px.x >= 0.0 && px.y >= 0.0 && px.x < self.size.x as f32 && px.y < self.size.y as f32)
            .then(|| px.as_uvec2())
    }
}

/// A traced reference image.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// Image size in pixels.
    pub size: UVec2,
    /// Reference AO per pixel, row-major from the top; 1 = unoccluded and 1 for sky.
    pub ao: Vec<f32>,
    /// The same AO counting only occluders that the first depth layer shows (or that lie
    /// off screen): what a single depth buffer could know. Their difference locates
    /// hidden occluders.
    pub first_layer_ao: Vec<f32>,
    /// View depth of the first hit per pixel; 0 where the pixel sees the sky.
    pub view_depth: Vec<f32>,
    /// The settings it was traced with.
    pub settings: ReferenceSettings,
}

impl Reference {
    /// Whether pixel `i` sees the sky (no geometry).
    pub fn is_sky(&self, i: usize) -> bool {
        self.view_depth[i] <= 0.0
    }
}

/// A BVH over world-space triangles, with their alpha masks.
pub struct Tracer {
    bvh: CwBvh,
    /// The triangles in BVH order.
    triangles: Vec<Triangle>,
    /// Each triangle's mask in BVH order, or empty when no triangle is masked.
    masked: Vec<Option<MaskedTriangle>>,
    masks: Vec<AlphaMask>,
    /// Distance off a surface that clears the scene's float rounding, in world units:
    /// `PRECISION_OFFSET × f32::EPSILON ×` its largest coordinate magnitude.
    precision: f32,
}

impl Tracer {
    /// Builds the BVH over opaque triangles in world space.
    pub fn new(triangles: &[[Vec3; 3]]) -> Self {
        Self::build(triangles, &[], Vec::new())
    }

    /// Builds the BVH over a scene's geometry, alpha masks included.
    pub fn from_geometry(geometry: &SceneGeometry) -> Self {
        Self::build(
            &geometry.triangles,
            &geometry.masked,
            geometry.masks.clone(),
        )
    }

    fn build(
        triangles: &[[Vec3; 3]],
        masked: &[Option<MaskedTriangle>],
        masks: Vec<AlphaMask>,
    ) -> Self {
        let tris: Vec<Triangle> = triangles
            .iter()
            .map(|t| Triangle {
                v0: t[0].into(),
                v1: t[1].into(),
                v2: t[2].into(),
            })
            .collect();
        let bvh = build_cwbvh_from_tris(
            &tris,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let order = &bvh.primitive_indices;
        let ordered = order.iter().map(|&i| tris[i as usize]).collect();
        let masked = if masked.is_empty() {
            Vec::new()
        } else {
            order.iter().map(|&i| masked[i as usize]).collect()
        };
        let magnitude = triangles
            .iter()
            .flatten()
            .fold(0.0f32, |m, v| m.max(v.abs().max_element()));
        Self {
            bvh,
            triangles: ordered,
            masked,
            masks,
            precision: (PRECISION_OFFSET * f32::EPSILON * magnitude).max(f32::MIN_POSITIVE),
        }
    }

    /// Closest hit along a ray: distance and the hit triangle's geometric normal. Hits that
    /// an alpha mask discards do not count.
    pub fn closest_hit(&self, origin: Vec3, direction: Vec3, max: f32) -> Option<(f32, Vec3)> {
        self.trace(origin, direction, max).map(|(t, id)| {
            let normal: Vec3A = self.triangles[id].compute_normal();
            (t, normal.into())
        })
    }

    /// Closest kept hit along a ray: distance and triangle (BVH order).
    fn trace(&self, origin: Vec3, direction: Vec3, max: f32) -> Option<(f32, usize)> {
        let mut hit = RayHit::none();
        let ray = Ray::new(origin.into(), direction.into(), 0.0, max);
        // The traversal keeps the nearest finite t, so a discarded hit returns infinity and
        // the ray goes on to farther triangles.
        self.bvh
            .ray_traverse(ray, &mut hit, |ray, id| {
                let t = self.triangles[id].intersect(ray);
                if t.is_finite() && self.discards(id, ray, t) {
                    f32::INFINITY
                } else {
                    t
                }
            })
            .then_some((hit.t, hit.primitive_id as usize))
    }

    /// Whether triangle `id`'s alpha mask discards the hit at distance `t` along `ray`.
    fn discards(&self, id: usize, ray: &Ray, t: f32) -> bool {
        let Some(Some(masked)) = self.masked.get(id) else {
            return false;
        };
        let w = barycentric(&self.triangles[id], (ray.origin + ray.direction * t).into());
        let uv = masked.uv[0] * w.x + masked.uv[1] * w.y + masked.uv[2] * w.z;
        self.masks[masked.mask as usize].discards(uv)
    }

    /// The ray-origin offset off a surface for radius `radius`: enough to clear the
    /// scene's float rounding, but at most `RADIUS_OFFSET × radius`, so that it stays small
    /// against R in a large scene traced with a small radius.
    fn offset(&self, radius: f32) -> f32 {
        self.precision.min(RADIUS_OFFSET * radius.max(0.0))
    }

    /// AO at a surface point with unit normal `normal`, from `settings.samples` rays.
    /// `rotation` (two numbers in [0, 1)) decorrelates neighbouring pixels.
    /// `is_hidden(hit)` says whether an occluder at `hit` is invisible to the first depth
    /// layer; the second value returned ignores those occluders.
    ///
    /// The rays start `min(16 ulps of the scene's largest coordinate, 10⁻³ R)` off the
    /// surface: clear of the surface's own rounding, and an AO bias of the order of 10⁻³ at
    /// most. Where 10⁻³ R is below the scene's float precision (R within about a thousand
    /// ulps of its coordinates), rays may hit their own surface.
    pub fn ambient_occlusion(
        &self,
        point: Vec3,
        normal: Vec3,
        settings: &ReferenceSettings,
        rotation: Vec2,
        is_hidden: impl Fn(Vec3) -> bool,
    ) -> (f32, f32) {
        let (tangent, bitangent) = normal.any_orthonormal_pair();
        let origin = point + normal * self.offset(settings.radius);
        let n = settings.samples.max(1);
        let (mut occlusion, mut first_layer_occlusion) = (0.0f64, 0.0f64);
        for i in 0..n {
            let u = (r2(i) + rotation).fract();
            let (cos_theta, sin_theta) = match settings.estimator {
                // Malley's method: a uniform disk lifted to the hemisphere.
                Estimator::Cosine => ((1.0 - u.x).max(0.0).sqrt(), u.x.sqrt()),
                // Uniform solid angle: cos θ uniform in [0, 1].
                Estimator::Hbao => (u.x, (1.0 - u.x * u.x).max(0.0).sqrt()),
            };
            let phi = core::f32::consts::TAU * u.y;
            let dir =
                (tangent * phi.cos() + bitangent * phi.sin()) * sin_theta + normal * cos_theta;
            let Some((t, _)) = self.closest_hit(origin, dir, settings.radius) else {
                continue;
            };
            let weight = match settings.estimator {
                Estimator::Cosine => 1.0,
                Estimator::Hbao => 1.0 - (t * t) / (settings.radius * settings.radius),
            } as f64;
            occlusion += weight;
            if !is_hidden(origin + dir * t) {
                first_layer_occlusion += weight;
            }
        }
        (
            (1.0 - occlusion / n as f64) as f32,
            (1.0 - first_layer_occlusion / n as f64) as f32,
        )
    }

    /// Traces the reference image of `view`. With `progress`, prints a progress line on
    /// stderr when it is a terminal.
    pub fn render(
        &self,
        view: &ReferenceView,
        settings: &ReferenceSettings,
        progress: bool,
    ) -> Reference {
        let (w, h) = (view.size.x as usize, view.size.y as usize);
        let world_from_clip = view.world_from_clip();
        let clip_from_world = world_from_clip.inverse();

        // First hits: position, facing normal and view depth per pixel.
        let hits: Vec<Option<(Vec3, Vec3)>> = (0..w * h)
            .into_par_iter()
            .map(|i| {
                let pixel = UVec2::new((i % w) as u32, (i / w) as u32);
                let (origin, dir) = view.primary_ray(&world_from_clip, pixel);
                let (t, id) = self.trace(origin, dir, f32::INFINITY)?;
                let triangle = &self.triangles[id];
                let normal: Vec3 = triangle.compute_normal().into();
                let normal = if normal.dot(dir) > 0.0 {
                    -normal
                } else {
                    normal
                };
                // `origin + dir · t` carries the rounding of t, which grows with the
                // camera's distance; put the point back on the triangle's plane so that
                // its error is that of the scene's coordinates, which the ray offset clears.
                let p = origin + dir * t;
                Some((p - normal * normal.dot(p - Vec3::from(triangle.v0)), normal))
            })
            .collect();
        let view_depth: Vec<f32> = hits
            .iter()
            .map(|hit| hit.map_or(0.0, |(p, _)| view.view_depth(p).max(f32::MIN_POSITIVE)))
            .collect();

        // An occluder is hidden from the first layer when the surface seen at its pixel
        // lies clearly in front of it (2 %, plus a slack of float rounding near the camera).
        let is_hidden = |q: Vec3| match view.pixel_of(&clip_from_world, q) {
            Some(px) => {
                let seen = view_depth[px.y as usize * w + px.x as usize];
                let depth = view.view_depth(q);
                seen > 0.0 && depth > seen * 1.02 + self.precision * 10.0
            }
            None => false,
        };

        let done = AtomicUsize::new(0);
        let show = progress && std::io::stderr().is_terminal();
        let start = Instant::now();
        let rows: Vec<Vec<(f32, f32)>> = (0..h)
            .into_par_iter()
            .map(|y| {
                let row = (0..w)
                    .map(|x| {
                        let i = y * w + x;
                        let Some((p, n)) = hits[i] else {
                            return (1.0, 1.0);
                        };
                        let rotation = pixel_rotation(x as u32, y as u32);
                        self.ambient_occlusion(p, n, settings, rotation, is_hidden)
                    })
                    .collect();
                let finished = done.fetch_add(1, Ordering::Relaxed) + 1;
                if show && (finished.is_multiple_of(8) || finished == h) {
                    eprint!(
                        "\rreference ({}, {} spp): {:3}% after {:.0} s ",
                        settings.estimator.name(),
                        settings.samples,
                        finished * 100 / h,
                        start.elapsed().as_secs_f32()
                    );
                    let _ = std::io::stderr().flush();
                }
                row
            })
            .collect();
        if show {
            eprintln!();
        }
        let (ao, first_layer_ao) = rows.into_iter().flatten().unzip();
        Reference {
            size: view.size,
            ao,
            first_layer_ao,
            view_depth,
            settings: *settings,
        }
    }
}

/// The `i`-th point of the R2 sequence (Roberts 2018) in [0, 1)².
fn r2(i: u32) -> Vec2 {
    // 1/g and 1/g² for the plastic number g, the root of x³ = x + 1.
    const A: f64 = 0.754_877_666_246_692_7;
    const B: f64 = 0.569_840_290_998_053_3;
    let i = i as f64;
    Vec2::new((0.5 + A * i).fract() as f32, (0.5 + B * i).fract() as f32)
}

/// A per-pixel offset in [0, 1)² for the Cranley–Patterson rotation (a PCG-style hash).
fn pixel_rotation(x: u32, y: u32) -> Vec2 {
    let hash = |mut v: u32| {
        v = v.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
        let word = ((v >> ((v >> 28) + 4)) ^ v).wrapping_mul(277_803_737);
        (word >> 22) ^ word
    };
    let a = hash(x.wrapping_mul(1_973).wrapping_add(y.wrapping_mul(9_277)));
    let b = hash(a ^ 0x9e37_79b9);
    Vec2::new(a as f32 / 4_294_967_296.0, b as f32 / 4_294_967_296.0)
}

/// Barycentric weights of the corners `v0`, `v1`, `v2` at a point in the triangle's plane.
fn barycentric(triangle: &Triangle, p: Vec3) -> Vec3 {
    let (a, b, c) = (
        Vec3::from(triangle.v0),
        Vec3::from(triangle.v1),
        Vec3::from(triangle.v2),
    );
    let (e1, e2, d) = (b - a, c - a, p - a);
    let (d11, d12, d22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let (dp1, dp2) = (d.dot(e1), d.dot(e2));
    let denominator = d11 * d22 - d12 * d12;
    let v = (d22 * dp1 - d12 * dp2) / denominator;
    let w = (d11 * dp2 - d12 * dp1) / denominator;
    Vec3::new(1.0 - v - w, v, w)
}

#[cfg(test)]
mod tests {
    use bevy::{
        asset::RenderAssetUsages,
        image::ImageAddressMode,
        math::Affine2,
        mesh::{Indices, PrimitiveTopology},
        render::render_resource::{Extent3d, TextureDimension, TextureFormat},
    };

    use super::{scene::AlphaTexture, *};

    /// A floor (y = 0, x ≥ 0) meeting a wall (x = 0), both `size` wide: an "infinite"
    /// corner for radii much smaller than `size`.
    fn corner(size: f32) -> Vec<[Vec3; 3]> {
        let quad = |a: Vec3, b: Vec3, c: Vec3, d: Vec3| [[a, b, c], [a, c, d]];
        let mut tris = Vec::new();
        tris.extend(quad(
            Vec3::new(0.0, 0.0, -size),
            Vec3::new(0.0, 0.0, size),
            Vec3::new(size, 0.0, size),
            Vec3::new(size, 0.0, -size),
        ));
        tris.extend(quad(
            Vec3::new(0.0, 0.0, -size),
            Vec3::new(0.0, size, -size),
            Vec3::new(0.0, size, size),
            Vec3::new(0.0, 0.0, size),
        ));
        tris
    }

    /// Closed forms for a floor point at distance a·R from the wall (a in [0, 1]):
    /// - cosine-weighted, the horizontal part of the direction is uniform on the unit
    ///   disk, and the ray reaches the wall within R when its component toward the wall
    ///   exceeds a: AO = 1 − (acos a − a√(1 − a²)) / π;
    /// - uniform solid angle, that component x is uniform on [−1, 1] (Archimedes), the hit
    ///   distance is a·R / x, so the occlusion is ½ ∫ₐ¹ (1 − a²/x²) dx = ½ (1 − a)²:
    ///   AO = 1 − (1 − a)² / 2.
    fn corner_closed_form(estimator: Estimator, a: f32) -> f32 {
        match estimator {
            Estimator::Cosine => {
                1.0 - (a.acos() - a * (1.0 - a * a).sqrt()) / core::f32::consts::PI
            }
            Estimator::Hbao => 1.0 - (1.0 - a).powi(2) / 2.0,
        }
    }

    #[test]
    fn corner_matches_closed_form_within_monte_carlo_error() {
        let tracer = Tracer::new(&corner(100.0));
        let samples = 4096;
        let tolerance = tolerance(samples);
        for settings in both_estimators(1.0, samples) {
            let estimator = settings.estimator;
            // The crease itself (a → 0), points on the floor, one beyond the radius.
            for a in [0.002, 0.25, 0.5, 0.9, 1.5] {
                let point = Vec3::new(a * settings.radius, 0.0, 0.0);
                let (ao, _) = tracer.ambient_occlusion(
                    point,
                    Vec3::Y,
                    &settings,
                    Vec2::new(0.3, 0.7),
                    |_| false,
                );
                let expected = if a >= 1.0 {
                    1.0
                } else {
                    corner_closed_form(estimator, a)
                };
                assert!(
                    (ao - expected).abs() <= tolerance,
                    "{estimator:?} at a = {a}: traced {ao}, closed form {expected} (tolerance {tolerance})"
                );
            }
        }
    }

    #[test]
    fn plane_is_unoccluded_everywhere() {
        let plane = [
            [
                Vec3::new(-50.0, 0.0, -50.0),
                Vec3::new(-50.0, 0.0, 50.0),
                Vec3::new(50.0, 0.0, 50.0),
            ],
            [
                Vec3::new(-50.0, 0.0, -50.0),
                Vec3::new(50.0, 0.0, 50.0),
                Vec3::new(50.0, 0.0, -50.0),
            ],
        ];
        let tracer = Tracer::new(&plane);
        let view = ReferenceView {
            size: UVec2::new(32, 18),
            clip_from_view: Mat4::perspective_infinite_reverse_rh(0.8, 16.0 / 9.0, 0.1),
            world_from_view: Transform::from_xyz(0.0, 3.0, 3.0)
                .looking_at(Vec3::ZERO, Vec3::Y)
                .to_matrix(),
        };
        for estimator in [Estimator::Cosine, Estimator::Hbao] {
            let settings = ReferenceSettings {
                radius: 0.5,
                samples: 64,
                estimator,
            };
            let reference = tracer.render(&view, &settings, false);
            assert!(
                (0..reference.ao.len()).all(|i| !reference.is_sky(i)),
                "the plane fills the view"
            );
            assert!(
                reference.ao.iter().all(|&ao| ao == 1.0),
                "{estimator:?}: a plane occludes itself"
            );
        }
    }

    #[test]
    fn view_depth_matches_the_projection() {
        let view = ReferenceView {
            size: UVec2::new(16, 16),
            clip_from_view: Mat4::perspective_infinite_reverse_rh(1.0, 1.0, 0.1),
            world_from_view: Mat4::from_translation(Vec3::new(0.0, 0.0, 5.0)),
        };
        let tracer = Tracer::new(&[[
            Vec3::new(-10.0, -10.0, 0.0),
            Vec3::new(10.0, -10.0, 0.0),
            Vec3::new(0.0, 10.0, 0.0),
        ]]);
        let reference = tracer.render(
            &view,
            &ReferenceSettings {
                radius: 1.0,
                samples: 1,
                estimator: Estimator::Cosine,
            },
            false,
        );
        let centre = reference.view_depth[8 * 16 + 8];
        assert!(
            (centre - 5.0).abs() < 1e-3,
            "view depth {centre}, expected 5"
        );
    }

    /// Monte Carlo standard error of a [0, 1] estimate is at most 0.5 / √N; four of them
    /// is a bound a correct tracer fails about once in 15 000 runs.
    fn tolerance(samples: u32) -> f32 {
        4.0 * 0.5 / (samples as f32).sqrt()
    }

    /// The settings of both estimators at `radius` and `samples`.
    fn both_estimators(radius: f32, samples: u32) -> [ReferenceSettings; 2] {
        [Estimator::Cosine, Estimator::Hbao].map(|estimator| ReferenceSettings {
            radius,
            samples,
            estimator,
        })
    }

    /// AO at a floor point (normal +Y).
    fn floor_ao(tracer: &Tracer, point: Vec3, settings: &ReferenceSettings) -> f32 {
        let rotation = Vec2::new(0.3, 0.7);
        tracer
            .ambient_occlusion(point, Vec3::Y, settings, rotation, |_| false)
            .0
    }

    /// A quad mesh over `corners`, with UVs (0, 0), (1, 0), (1, 1), (0, 1) in that order.
    fn quad_mesh(corners: [Vec3; 4]) -> Mesh {
        Mesh::new(
            PrimitiveTopology::TriangleList,
            RenderAssetUsages::default(),
        )
        .with_inserted_attribute(
            Mesh::ATTRIBUTE_POSITION,
            corners.map(|c| c.to_array()).to_vec(),
        )
        .with_inserted_attribute(
            Mesh::ATTRIBUTE_UV_0,
            vec![[0.0f32, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        )
        .with_inserted_indices(Indices::U32(vec![0, 1, 2, 0, 2, 3]))
    }

    /// A one-row RGBA8 sRGB texture, white, with the given alpha per texel.
    fn alpha_row(alpha: &[u8]) -> Image {
        Image::new(
            Extent3d {
                width: alpha.len() as u32,
                height: 1,
                depth_or_array_layers: 1,
            },
            TextureDimension::D2,
            alpha.iter().flat_map(|&a| [255, 255, 255, a]).collect(),
            TextureFormat::Rgba8UnormSrgb,
            RenderAssetUsages::default(),
        )
    }

    /// An empty world with the assets [`scene_geometry`] reads.
    fn asset_world() -> World {
        let mut world = World::new();
        world.insert_resource(Assets::<Mesh>::default());
        world.insert_resource(Assets::<StandardMaterial>::default());
        world.insert_resource(Assets::<Image>::default());
        world
    }

    /// A visible mesh entity at the origin; without a material, opaque.
    fn spawn(world: &mut World, mesh: Mesh, material: Option<StandardMaterial>) {
        let mesh = world.resource_mut::<Assets<Mesh>>().add(mesh);
        let mut entity = world.spawn((
            Mesh3d(mesh),
            GlobalTransform::IDENTITY,
            InheritedVisibility::VISIBLE,
        ));
        if let Some(material) = material {
            let material =
                entity.world_scope(|w| w.resource_mut::<Assets<StandardMaterial>>().add(material));
            entity.insert(MeshMaterial3d(material));
        }
    }

    /// A masked material over `texture` (added to `world`'s images).
    fn masked(world: &mut World, texture: Image, cutoff: f32) -> StandardMaterial {
        StandardMaterial {
            base_color_texture: Some(world.resource_mut::<Assets<Image>>().add(texture)),
            alpha_mode: AlphaMode::Mask(cutoff),
            ..default()
        }
    }

    /// The corner of [`corner`] as mesh entities: an opaque floor, and a wall with the
    /// material `wall` makes, whose u runs along z (u = 0 at z = −size) and v up the wall.
    fn corner_world(size: f32, wall: impl FnOnce(&mut World) -> StandardMaterial) -> World {
        let mut world = asset_world();
        let material = wall(&mut world);
        let floor = [(0.0, -size), (0.0, size), (size, size), (size, -size)]
            .map(|(x, z)| Vec3::new(x, 0.0, z));
        let wall = [(0.0, -size), (0.0, size), (size, size), (size, -size)]
            .map(|(y, z)| Vec3::new(0.0, y, z));
        spawn(&mut world, quad_mesh(floor), None);
        spawn(&mut world, quad_mesh(wall), Some(material));
        world
    }

    #[test]
    fn a_cut_out_wall_occludes_nothing_and_a_kept_one_all() {
        let samples = 4096;
        let base_alpha = |alpha: f32| {
            move |_: &mut World| StandardMaterial {
                base_color: Color::WHITE.with_alpha(alpha),
                alpha_mode: AlphaMode::Mask(0.5),
                ..default()
            }
        };
        type Wall = Box<dyn FnOnce(&mut World) -> StandardMaterial>;
        // Bevy keeps a fragment where alpha ≥ cutoff, so alpha exactly at the cutoff stays.
        let cases: [(&str, Wall, bool); 5] = [
            (
                "texture alpha 0",
                Box::new(|w| masked(w, alpha_row(&[0]), 0.5)),
                false,
            ),
            ("base alpha 0.4", Box::new(base_alpha(0.4)), false),
            (
                "texture alpha 1",
                Box::new(|w| masked(w, alpha_row(&[255]), 0.5)),
                true,
            ),
            (
                "texture alpha at the cutoff",
                Box::new(|w| masked(w, alpha_row(&[128]), 128.0 / 255.0)),
                true,
            ),
            ("base alpha at the cutoff", Box::new(base_alpha(0.5)), true),
        ];
        for (name, wall, solid) in cases {
            let tracer = Tracer::from_geometry(&scene_geometry(&mut corner_world(100.0, wall)));
            for settings in both_estimators(1.0, samples) {
                let estimator = settings.estimator;
                for a in [0.25, 0.5, 0.9] {
                    let ao = floor_ao(&tracer, Vec3::new(a, 0.0, 0.0), &settings);
                    if solid {
                        let expected = corner_closed_form(estimator, a);
                        assert!(
                            (ao - expected).abs() <= tolerance(samples),
                            "{name}, {estimator:?} at a = {a}: traced {ao}, closed form {expected}"
                        );
                    } else {
                        assert_eq!(
                            ao, 1.0,
                            "{name}, {estimator:?} at a = {a}: the wall occludes"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_hole_in_a_masked_wall_occludes_nothing() {
        // Alpha 0, 0, 1, 1 across u, filtered bilinearly: 0.5 (the cutoff) exactly at
        // u = 0.5, z = 0. The hole is z < 0; a mirrored `uv_transform` moves it to z > 0.
        let texture = alpha_row(&[0, 0, 255, 255]);
        let mirror = Affine2::from_scale_angle_translation(Vec2::new(-1.0, 1.0), 0.0, Vec2::X);
        let samples = 4096;
        for (uv_transform, hole_side) in [(Affine2::IDENTITY, -1.0), (mirror, 1.0)] {
            let world = &mut corner_world(100.0, |w| StandardMaterial {
                uv_transform,
                ..masked(w, texture.clone(), 0.5)
            });
            let geometry = scene_geometry(world);
            assert_eq!(
                geometry.masked_count(),
                2,
                "the wall's two triangles are masked"
            );
            let tracer = Tracer::from_geometry(&geometry);
            for settings in both_estimators(1.0, samples) {
                let estimator = settings.estimator;
                for a in [0.25, 0.5, 0.9] {
                    // 50 units from the hole's edge, far beyond R.
                    let hole = floor_ao(&tracer, Vec3::new(a, 0.0, 50.0 * hole_side), &settings);
                    let solid = floor_ao(&tracer, Vec3::new(a, 0.0, -50.0 * hole_side), &settings);
                    let expected = corner_closed_form(estimator, a);
                    assert_eq!(hole, 1.0, "{estimator:?} at a = {a}: the hole occludes");
                    assert!(
                        (solid - expected).abs() <= tolerance(samples),
                        "{estimator:?} at a = {a}: solid half traced {solid}, closed form {expected}"
                    );
                }
            }
        }
    }

    #[test]
    fn primary_rays_see_through_cut_out_texels() {
        // An opaque plane at z = 0 behind a masked quad at z = 2 whose half x < 0 (u < 0.5)
        // is cut out, seen from z = 5.
        let quad = |z: f32| {
            [(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)]
                .map(|(x, y)| Vec3::new(x, y, z))
        };
        let mut world = asset_world();
        let material = masked(&mut world, alpha_row(&[0, 0, 255, 255]), 0.5);
        spawn(&mut world, quad_mesh(quad(0.0)), None);
        spawn(&mut world, quad_mesh(quad(2.0)), Some(material));
        let tracer = Tracer::from_geometry(&scene_geometry(&mut world));
        let view = ReferenceView {
            size: UVec2::new(16, 16),
            clip_from_view: Mat4::perspective_infinite_reverse_rh(1.0, 1.0, 0.1),
            world_from_view: Mat4::from_translation(Vec3::new(0.0, 0.0, 5.0)),
        };
        let settings = ReferenceSettings {
            radius: 0.5,
            samples: 1,
            estimator: Estimator::Cosine,
        };
        let reference = tracer.render(&view, &settings, false);
        let (left, right) = (
            reference.view_depth[8 * 16 + 2],
            reference.view_depth[8 * 16 + 13],
        );
        assert!(
            (left - 5.0).abs() < 1e-3,
            "through the hole: depth {left}, expected 5"
        );
        assert!(
            (right - 3.0).abs() < 1e-3,
            "on the quad: depth {right}, expected 3"
        );
    }

    #[test]
    fn alpha_texture_filters_and_wraps_like_a_sampler() {
        let texture = |address: ImageAddressMode, nearest: bool| AlphaTexture {
            size: UVec2::new(2, 1),
            alpha: vec![0.0, 1.0],
            address_mode: [address; 2],
            border_alpha: 0.0,
            nearest,
        };
        // (address mode, nearest, u, alpha): texel centres at u = 0.25 and 0.75.
        let cases = [
            (ImageAddressMode::ClampToEdge, false, 0.25, 0.0),
            (ImageAddressMode::ClampToEdge, false, 0.5, 0.5),
            (ImageAddressMode::ClampToEdge, false, 0.625, 0.75),
            (ImageAddressMode::ClampToEdge, false, 0.0, 0.0),
            (ImageAddressMode::ClampToEdge, false, 1.0, 1.0),
            (ImageAddressMode::Repeat, false, 0.0, 0.5),
            (ImageAddressMode::Repeat, false, 1.25, 0.0),
            (ImageAddressMode::MirrorRepeat, false, -0.25, 0.0),
            (ImageAddressMode::MirrorRepeat, false, 1.25, 1.0),
            (ImageAddressMode::ClampToBorder, false, 1.0, 0.5),
            (ImageAddressMode::ClampToEdge, true, 0.49, 0.0),
            (ImageAddressMode::ClampToEdge, true, 0.51, 1.0),
        ];
        for (address, nearest, u, expected) in cases {
            let alpha = texture(address, nearest).sample(Vec2::new(u, 0.5));
            assert!(
                (alpha - expected).abs() < 1e-6,
                "{address:?}, nearest {nearest}, u = {u}: alpha {alpha}, expected {expected}"
            );
        }
    }

    #[test]
    fn a_small_radius_in_a_large_scene_keeps_its_closed_forms() {
        // A scene 10⁴ units across traced with R = 10⁻³. A ray offset of 10⁻⁵ × the
        // diagonal (about 0.14) would start the rays above a ceiling at 0.5 R.
        let (size, radius, samples) = (5_000.0, 1e-3, 4096);
        let tolerance = tolerance(samples);
        let plane = |y: f32| {
            let quad = [(-size, -size), (-size, size), (size, size), (size, -size)]
                .map(|(x, z)| Vec3::new(x, y, z));
            [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]]
        };
        for settings in both_estimators(radius, samples) {
            let estimator = settings.estimator;
            let corner = Tracer::new(&corner(size));
            for a in [0.25, 0.5, 0.9] {
                let ao = floor_ao(&corner, Vec3::new(a * radius, 0.0, 0.0), &settings);
                let expected = corner_closed_form(estimator, a);
                assert!(
                    (ao - expected).abs() <= tolerance,
                    "corner, {estimator:?} at a = {a}: traced {ao}, closed form {expected}"
                );
            }
            for b in [0.25, 0.5] {
                let slab = Tracer::new(&[plane(0.0), plane(b * radius)].concat());
                // Off the quads' diagonals, where a ray could slip between two triangles.
                let ao = floor_ao(&slab, Vec3::new(size * 0.5, 0.0, 0.0), &settings);
                let expected = slab_closed_form(estimator, b);
                assert!(
                    (ao - expected).abs() <= tolerance,
                    "slab, {estimator:?} at b = {b}: traced {ao}, closed form {expected}"
                );
            }
        }
    }

    /// Closed forms for a floor point under a parallel ceiling at height b·R (b in [0, 1]):
    /// a direction at angle θ from the normal reaches the ceiling at distance b·R / cos θ,
    /// within R when cos θ ≥ b.
    /// - cosine-weighted, P(cos θ ≥ b) = 1 − b²: AO = b²;
    /// - uniform solid angle, cos θ = x is uniform on [0, 1] and the occlusion is
    ///   ∫_b^1 (1 − b²/x²) dx = (1 − b)²: AO = 1 − (1 − b)².
    fn slab_closed_form(estimator: Estimator, b: f32) -> f32 {
        match estimator {
            Estimator::Cosine => b * b,
            Estimator::Hbao => 1.0 - (1.0 - b).powi(2),
        }
    }
}
