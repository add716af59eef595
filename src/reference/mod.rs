//! A CPU ray-traced ambient occlusion reference, and metrics that compare AO images with it.
//!
//! The reference traces exactly the triangles Bevy draws ([`scene_triangles`] reads the
//! `Assets<Mesh>` and `GlobalTransform`s of the main world) from the same camera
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
//! on disk ([`ReferenceCache`]). Available with the `reference` cargo feature (on by
//! default).
//!
//! Cost: `width × height × (samples + 1)` rays; about 3 M rays/s on two cores, so a
//! 640×360 reference at 256 samples takes about 20 s.

mod cache;
pub mod images;
pub mod metrics;

use std::{
    io::{IsTerminal, Write},
    sync::atomic::{AtomicUsize, Ordering},
    time::{Duration, Instant},
};

use bevy::{
    math::{Vec3A, Vec4Swizzles},
    mesh::{Indices, PrimitiveTopology, VertexAttributeValues},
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

/// A BVH over world-space triangles.
pub struct Tracer {
    bvh: CwBvh,
    /// The triangles in BVH order.
    triangles: Vec<Triangle>,
    /// Ray origin offset off the surface, in world units.
    epsilon: f32,
}

impl Tracer {
    /// Builds the BVH. `triangles` are in world space.
    pub fn new(triangles: &[[Vec3; 3]]) -> Self {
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
        let ordered = bvh
            .primitive_indices
            .iter()
            .map(|&i| tris[i as usize])
            .collect();
        let (min, max) = triangles.iter().flatten().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), v| (lo.min(*v), hi.max(*v)),
        );
        let diagonal = if triangles.is_empty() {
            1.0
        } else {
            (max - min).length()
        };
        Self {
            bvh,
            triangles: ordered,
            epsilon: (diagonal * 1e-5).max(1e-7),
        }
    }

    /// Closest hit along a ray: distance and the hit triangle's geometric normal.
    pub fn closest_hit(&self, origin: Vec3, direction: Vec3, max: f32) -> Option<(f32, Vec3)> {
        let mut hit = RayHit::none();
        let ray = Ray::new(origin.into(), direction.into(), 0.0, max);
        self.bvh
            .ray_traverse(ray, &mut hit, |ray, id| self.triangles[id].intersect(ray))
            .then(|| {
                let normal: Vec3A = self.triangles[hit.primitive_id as usize].compute_normal();
                (hit.t, normal.into())
            })
    }

    /// AO at a surface point with unit normal `normal`, from `settings.samples` rays.
    /// `rotation` (two numbers in [0, 1)) decorrelates neighbouring pixels.
    /// `is_hidden(hit)` says whether an occluder at `hit` is invisible to the first depth
    /// layer; the second value returned ignores those occluders.
    pub fn ambient_occlusion(
        &self,
        point: Vec3,
        normal: Vec3,
        settings: &ReferenceSettings,
        rotation: Vec2,
        is_hidden: impl Fn(Vec3) -> bool,
    ) -> (f32, f32) {
        let (tangent, bitangent) = normal.any_orthonormal_pair();
        let origin = point + normal * self.epsilon;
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
                let (t, normal) = self.closest_hit(origin, dir, f32::INFINITY)?;
                let normal = if normal.dot(dir) > 0.0 {
                    -normal
                } else {
                    normal
                };
                Some((origin + dir * t, normal))
            })
            .collect();
        let view_depth: Vec<f32> = hits
            .iter()
            .map(|hit| hit.map_or(0.0, |(p, _)| view.view_depth(p).max(f32::MIN_POSITIVE)))
            .collect();

        // An occluder is hidden from the first layer when the surface seen at its pixel
        // lies clearly in front of it.
        let is_hidden = |q: Vec3| match view.pixel_of(&clip_from_world, q) {
            Some(px) => {
                let seen = view_depth[px.y as usize * w + px.x as usize];
                let depth = view.view_depth(q);
                seen > 0.0 && depth > seen * 1.02 + self.epsilon * 10.0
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

/// The world-space triangles of every mesh entity in `world`, as Bevy draws them.
///
/// Reads `Mesh3d` + `GlobalTransform` with the `Assets<Mesh>` (meshes must keep their
/// main-world copy, which is Bevy's default). Skips hidden entities, meshes that are not
/// triangle lists or strips, and `StandardMaterial`s with `AlphaMode::Blend` (Bevy's
/// prepass does not draw them). Alpha-masked materials count as opaque.
///
/// The tracer is two-sided, while Bevy culls the back faces of single-sided materials: an
/// open single-sided surface seen from behind is invisible in the render but occludes in
/// the reference. Keep such surfaces facing the camera, or make them double-sided.
pub fn scene_triangles(world: &mut World) -> Vec<[Vec3; 3]> {
    let mut query = world.query::<(
        &Mesh3d,
        &GlobalTransform,
        Option<&InheritedVisibility>,
        Option<&MeshMaterial3d<StandardMaterial>>,
    )>();
    let meshes = world.resource::<Assets<Mesh>>();
    let materials = world.get_resource::<Assets<StandardMaterial>>();
    let mut triangles = Vec::new();
    for (mesh, transform, visibility, material) in query.iter(world) {
        if visibility.is_some_and(|v| !v.get()) {
            continue;
        }
        let blended = material
            .and_then(|m| materials?.get(&m.0))
            .is_some_and(|m| matches!(m.alpha_mode, AlphaMode::Blend));
        let Some(mesh) = meshes.get(&mesh.0).filter(|_| !blended) else {
            continue;
        };
        let Some(VertexAttributeValues::Float32x3(positions)) =
            mesh.attribute(Mesh::ATTRIBUTE_POSITION)
        else {
            continue;
        };
        let affine = transform.affine();
        let positions: Vec<Vec3> = positions
            .iter()
            .map(|p| affine.transform_point3(Vec3::from(*p)))
            .collect();
        let indices: Vec<usize> = match mesh.indices() {
            Some(Indices::U16(i)) => i.iter().map(|&i| i as usize).collect(),
            Some(Indices::U32(i)) => i.iter().map(|&i| i as usize).collect(),
            None => (0..positions.len()).collect(),
        };
        let corners = |a: usize, b: usize, c: usize| {
            Some([*positions.get(a)?, *positions.get(b)?, *positions.get(c)?])
        };
        match mesh.primitive_topology() {
            PrimitiveTopology::TriangleList => triangles.extend(
                indices
                    .chunks_exact(3)
                    .filter_map(|t| corners(t[0], t[1], t[2])),
            ),
            PrimitiveTopology::TriangleStrip => {
                triangles.extend(indices.windows(3).filter_map(|t| corners(t[0], t[1], t[2])))
            }
            _ => {}
        }
    }
    triangles
}

#[cfg(test)]
mod tests {
    use super::*;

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
        // Monte Carlo standard error of a [0, 1] estimate is at most 0.5 / √N; four of
        // them is a bound a correct tracer fails about once in 15 000 runs.
        let tolerance = 4.0 * 0.5 / (samples as f32).sqrt();
        for estimator in [Estimator::Cosine, Estimator::Hbao] {
            let settings = ReferenceSettings {
                radius: 1.0,
                samples,
                estimator,
            };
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
}
