//! Each occlusion estimator against what it estimates.
//!
//! - The cosine-weighted ones (`CosineHorizon`, `VisibilityBitmask`, `RayMarched`) against
//!   the cosine-weighted closed form of the 90° corner, within bounds derived from their
//!   sampling (`Horizon` has its own: `reference::horizon_matches_the_corner_closed_form`).
//! - The layer-aware ones (`VisibilityBitmask`, `RayMarched`) against the ray-traced
//!   cosine-weighted reference, under a thin pole that light passes beneath and behind a
//!   pole that hides occluders from the first layer.

use std::{
    collections::BTreeMap,
    f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, PI, TAU},
    ops::Range,
};

use bevy::{
    math::{DVec2, DVec3},
    prelude::*,
};
use bevy_multilayer_ssao::{
    AoBlur, AoResolution, DepthLayers, MultiLayerSsao, OcclusionEstimator, ResetAoHistory,
    SampleSpread,
    reference::{Estimator, Reference, ReferenceSettings, metrics},
};

use crate::{
    ao::assert_finite_unit,
    harness::{Frame, Harness, Shot},
    reference::render_frames_with_reference,
    scenes::{self, Scene},
};

/// Size of the closed-form renders: the default radius spans 60 to 70 pixels across the
/// floor rows compared, and the middle half of a row holds 20 blocks of 16 columns.
const CLOSED_FORM_SIZE: UVec2 = UVec2::new(640, 360);
/// Steps per direction in the closed-form renders: the most the settings allow, so that
/// the occlusion the steps can miss is small.
const CLOSED_FORM_STEPS: u32 = 32;
/// Directions in the closed-form renders: 4 slices of two opposite directions each (and
/// 8 rays for `RayMarched`).
const CLOSED_FORM_DIRECTIONS: u32 = 8;
/// Sectors of a bitmask slice, spanning its half of the hemisphere (π).
const BITMASK_SECTORS: f64 = 32.0;
/// Slice angles over [0, π) on which the slice geometry is integrated (a multiple of every
/// slice count used).
const SLICE_ANGLES: usize = 512;
/// Largest distance from a point to the centre of its pixel, in pixels: how far a
/// full-resolution sample moves when it snaps to a texel centre.
const SNAP_PX: f64 = FRAC_1_SQRT_2;

/// Cosine-weighted AO of a floor point a·R from an infinite wall: the horizontal part of
/// a cosine-distributed direction is uniform on the unit disk, so its component x toward
/// the wall has the density (2/π)√(1 − x²), and the ray reaches the wall within R when
/// x > a: AO = 1 − (acos a − a√(1 − a²)) / π (`corner_closed_form` in `src/reference`).
fn cosine_corner_ao(a: f64) -> f64 {
    if a >= 1.0 {
        return 1.0;
    }
    1.0 - (a.acos() - a * (1.0 - a * a).sqrt()) / PI
}

/// The cosine-weighted measure of the directions from a floor point a·R from the wall that
/// reach the wall within R, each weighted by `weight(r)` of its hit distance r = a / x (in
/// units of R); with `weight = 1`, it is 1 − [`cosine_corner_ao`].
fn cosine_corner_occlusion(a: f64, weight: impl Fn(f64) -> f64) -> f64 {
    if a >= 1.0 {
        return 0.0;
    }
    const N: usize = 2000;
    let dx = (1.0 - a) / N as f64;
    (0..N)
        .map(|i| {
            let x = a + (i as f64 + 0.5) * dx;
            weight(a / x) * 2.0 / PI * (1.0 - x * x).sqrt() * dx
        })
        .sum()
}

/// The cosine-weighted measure of the directions whose component toward the wall lies in
/// [x0, x1]: ∫ (2/π)√(1 − x²) dx = [(x√(1 − x²) + asin x) / π].
fn cosine_measure(x0: f64, x1: f64) -> f64 {
    let (x0, x1) = (x0.clamp(0.0, 1.0), x1.clamp(0.0, 1.0));
    let f = |x: f64| (x * (1.0 - x * x).sqrt() + x.asin()) / PI;
    (f(x1) - f(x0)).max(0.0)
}

/// ∫ cos(θ − n) |sin θ| dθ over [t0, t1] ⊂ [−π, π]: the slice integrand of GTAO (Jimenez
/// et al. 2016), whose antiderivative where sin θ ≥ 0 is −cos(2θ − n) / 4 + θ sin n / 2.
fn slice_integral(t0: f64, t1: f64, n: f64) -> f64 {
    let f = |t: f64| -(2.0 * t - n).cos() / 4.0 + t * n.sin() / 2.0;
    let mut sum = 0.0;
    let negative_end = t1.min(0.0);
    if negative_end > t0 {
        sum -= f(negative_end) - f(t0);
    }
    let positive_start = t0.max(0.0);
    if t1 > positive_start {
        sum += f(t1) - f(positive_start);
    }
    sum
}

/// The settings of the closed-form renders: `estimator`'s variant at full resolution (no
/// upsampling to bound), without angle bias or falloff (so that it estimates the plain
/// cosine-weighted AO within R), with one layer, and with a blur without depth weights,
/// whose mix of neighbouring rows is then a known linear filter.
///
/// The wall is a plane, which one layer shows as a surface with nothing known behind it:
/// the bitmask and the ray marcher take the space up to `thickness`
/// ([`closed_form_thickness`]) behind it along each view ray as solid. A point behind the
/// wall within R of a floor pixel lies less than R / cos ψ behind the wall along its view
/// ray, ψ being the view ray's angle to the wall's normal (under 40° here; [`row_terms`]
/// checks it), so with 10 R every such point is inside the solid. The wall then lets no
/// light through within the kernel, as in the closed form, where rays stop at the wall; a
/// thickness under R would let light pass behind the wall's thin slab.
fn closed_form_settings(estimator: OcclusionEstimator) -> MultiLayerSsao {
    let thickness = closed_form_thickness();
    let estimator = match estimator {
        OcclusionEstimator::Horizon { .. } => OcclusionEstimator::Horizon {
            angle_bias: 0.0,
            falloff: 0.0,
        },
        OcclusionEstimator::CosineHorizon { .. } => OcclusionEstimator::CosineHorizon {
            angle_bias: 0.0,
            falloff: 0.0,
        },
        OcclusionEstimator::VisibilityBitmask { .. } => {
            OcclusionEstimator::VisibilityBitmask { thickness }
        }
        OcclusionEstimator::RayMarched { .. } => OcclusionEstimator::RayMarched { thickness },
    };
    MultiLayerSsao {
        estimator,
        directions: CLOSED_FORM_DIRECTIONS,
        steps: CLOSED_FORM_STEPS,
        resolution: AoResolution::Full,
        blur: AoBlur {
            sharpness: 0.0,
            ..default()
        },
        layers: DepthLayers {
            count: 1,
            ..default()
        },
        ..MultiLayerSsao::default()
    }
}

/// The thickness of the closed-form renders' bitmask and ray marcher, 10 R (see
/// [`closed_form_settings`]).
fn closed_form_thickness() -> f32 {
    10.0 * MultiLayerSsao::default().radius
}

/// [`scenes::corner`] without its wall: the same floor and camera.
fn corner_floor() -> Scene {
    let mut scene = scenes::corner();
    scene.name = "corner_floor";
    scene.objects.truncate(1);
    scene
}

/// The camera of a closed-form render, in double precision.
struct CornerView<'a> {
    frame: &'a Frame,
    /// Whether the projection is orthographic: every view ray is parallel to `forward`,
    /// and a pixel spans the same world length at every depth.
    orthographic: bool,
    eye: DVec3,
    forward: DVec3,
    right: DVec3,
    up: DVec3,
    radius: f64,
    thickness: f64,
    /// The columns compared: the middle half of the width.
    columns: Range<u32>,
}

/// A slice's occluded arc: the directions of the slice that reach the wall within R.
#[derive(Clone, Copy)]
struct OccludedArc {
    /// The side of the view vector it lies on: +1 toward the slice direction s, −1 away.
    side: f64,
    /// Angle to the view vector of its highest direction (the horizon).
    polar: f64,
    /// Its ends, in θ.
    ends: (f64, f64),
    /// Whether it ends short of the tangent plane: near a = 1 a slice may reach the wall
    /// within R only above the crease.
    floating: bool,
    /// Screen distance from the pixel to the horizon's point at distance R, in pixels.
    reach_px: f64,
}

/// One slice of a pixel's hemisphere: directions ω(θ) = v cos θ + s sin θ, v being the
/// view vector and s the slice's screen direction made orthogonal to it.
struct Slice {
    s: DVec3,
    /// Length |n_p| and angle n (from v, toward s) of the normal's projection on the
    /// slice: n·ω = |n_p| cos(θ − n).
    normal_length: f64,
    normal_angle: f64,
    arc: Option<OccludedArc>,
}

impl Slice {
    /// The slice's measure of the directions θ in [t0, t1].
    fn measure(&self, t0: f64, t1: f64) -> f64 {
        self.normal_length * slice_integral(t0, t1, self.normal_angle)
    }

    /// The measure of the slice's half of the hemisphere.
    fn total(&self) -> f64 {
        let n = self.normal_angle;
        self.measure(n - FRAC_PI_2, n + FRAC_PI_2)
    }

    /// What a horizon at angle `polar` from v on `side` occludes: everything below it, down
    /// to the tangent plane.
    fn below_horizon(&self, side: f64, polar: f64) -> f64 {
        let n = self.normal_angle;
        if side > 0.0 {
            self.measure(polar.max(n - FRAC_PI_2), n + FRAC_PI_2)
        } else {
            self.measure(n - FRAC_PI_2, (-polar).min(n + FRAC_PI_2))
        }
    }

    /// The weight |n_p| cos(θ − n) |sin θ| of direction θ in the hemisphere.
    fn weight(&self, theta: f64) -> f64 {
        self.normal_length * (theta - self.normal_angle).cos().max(0.0) * theta.sin().abs()
    }

    /// The largest weight within `width` of `theta`, in the hemisphere: at an end, or
    /// where cos(θ − n) sin θ = (sin(2θ − n) + sin n) / 2 peaks, at θ = (n ± π/2) / 2.
    fn largest_weight_near(&self, theta: f64, width: f64) -> f64 {
        let n = self.normal_angle;
        let (t0, t1) = (
            (theta - width).max(n - FRAC_PI_2),
            (theta + width).min(n + FRAC_PI_2),
        );
        [t0, t1, (n + FRAC_PI_2) / 2.0, (n - FRAC_PI_2) / 2.0]
            .into_iter()
            .filter(|t| (t0..=t1).contains(t))
            .map(|t| self.weight(t))
            .fold(0.0, f64::max)
    }
}

/// What the slice estimators see at one floor pixel of the corner, each occlusion as a
/// share of the hemisphere in their own weighting (see [`CornerView::slices`]).
struct SliceLimits {
    /// A horizon estimator's continuous limit: per slice, from the tangent plane up to
    /// the highest direction that reaches the wall within R.
    horizon: f64,
    /// The bitmask's: per slice, the directions that reach the wall within R.
    arcs: f64,
    /// Half a bitmask sector's weight at each end of the arcs that is not the tangent plane.
    half_sector: f64,
    /// What samples snapped onto neighbouring slices' higher horizons can add.
    snap: f64,
    /// Largest ratio of the slices' weight of a direction to its cosine-weighted measure.
    distortion: f64,
    /// Largest relative deviation of the hemisphere's sum over the pixel's evenly spaced
    /// slices from its mean over their rotations.
    spread: f64,
}

impl CornerView<'_> {
    /// Where a world point lands in the viewport, in pixels.
    fn project(&self, p: DVec3) -> DVec2 {
        self.frame
            .project(p.as_vec3())
            .expect("point behind the eye")
            .as_dvec2()
    }

    /// The point where the view ray through viewport position `at` meets the plane
    /// where coordinate `axis` is 0 (1: the floor, 2: the wall).
    fn on_plane(&self, at: DVec2, axis: usize) -> DVec3 {
        let ray = self.frame.viewport_ray(at.as_vec2());
        let (origin, direction) = (ray.origin.as_dvec3(), ray.direction.as_dvec3());
        origin + direction * (-origin[axis] / direction[axis])
    }

    /// The floor point seen at horizontal position `x` (pixels) of row `y`.
    fn floor(&self, x: f64, y: u32) -> DVec3 {
        self.on_plane(DVec2::new(x, y as f64 + 0.5), 1)
    }

    fn view_depth(&self, p: DVec3) -> f64 {
        (p - self.eye).dot(self.forward)
    }

    /// The unit vector from `p` toward the eye along its view ray: the view vector V.
    fn toward_eye(&self, p: DVec3) -> DVec3 {
        if self.orthographic {
            -self.forward
        } else {
            (self.eye - p).normalize()
        }
    }

    /// The cosine of the angle between the view ray through `p` and the optical axis.
    fn cos_off_axis(&self, p: DVec3) -> f64 {
        -self.toward_eye(p).dot(self.forward)
    }

    /// The slice estimators' view of the floor point `p`, from the exact geometry of its
    /// slices.
    ///
    /// A slice is the plane through the view vector v and a screen direction at angle φ:
    /// the plane of the points seen along that screen line. In it, the directions
    /// ω(θ) = v cos θ + s sin θ carry the cosine-weighted measure
    /// (1/π) (n·ω)⁺ |sin θ| dθ dψ, ψ being the slice's angle around v. The estimators take
    /// φ evenly spaced on the screen, which off the optical axis is not evenly spaced
    /// around v, and divide by a plane's sum over the same slices (its ratio of sums): in
    /// the limit, Σ occluded / Σ hemisphere over evenly spaced φ. On the wall side of each
    /// slice, −ω_z = −(v_z cos θ + s_z sin θ) = ρ cos(θ − β), and a direction reaches the
    /// wall within R where −ω_z > a: an arc of half-width acos(a / ρ) around β, cut by the
    /// hemisphere |θ − n| ≤ π/2.
    fn slices(&self, p: DVec3, step_px: f64, slice_count: usize) -> SliceLimits {
        let a = p.z / self.radius;
        let v = self.toward_eye(p);
        let p_px = self.project(p);
        let all: Vec<Slice> = (0..SLICE_ANGLES)
            .map(|i| {
                let phi = (i as f64 + 0.5) * PI / SLICE_ANGLES as f64;
                let d = self.right * phi.cos() + self.up * phi.sin();
                let s = (d - v * d.dot(v)).normalize();
                let mut slice = Slice {
                    s,
                    normal_length: v.y.hypot(s.y),
                    normal_angle: s.y.atan2(v.y),
                    arc: None,
                };
                slice.arc = self.occluded_arc(&slice, p, v, a, p_px);
                slice
            })
            .collect();
        let totals: Vec<f64> = all.iter().map(Slice::total).collect();
        let total: f64 = totals.iter().sum();

        // Each slice's share of the angle around v (slice φ + π is slice φ reversed).
        let k = SLICE_ANGLES;
        let widths: Vec<f64> = (0..k)
            .map(|i| {
                let before = if i == 0 { -all[k - 1].s } else { all[i - 1].s };
                let after = if i == k - 1 { -all[0].s } else { all[i + 1].s };
                before.dot(after).clamp(-1.0, 1.0).acos() / 2.0
            })
            .collect();
        // The cosine-weighted hemisphere is π in these units.
        let true_total: f64 = totals.iter().zip(&widths).map(|(t, w)| t * w).sum();
        assert!(
            (true_total - PI).abs() < 1e-3,
            "slice geometry: the hemisphere measures {true_total}, not π"
        );

        let sector = PI / BITMASK_SECTORS;
        let (mut horizon, mut arcs, mut exact, mut half_sector) = (0.0, 0.0, 0.0, 0.0);
        for (slice, width) in all.iter().zip(&widths) {
            let Some(arc) = slice.arc else {
                continue;
            };
            horizon += slice.below_horizon(arc.side, arc.polar);
            let occluded = slice.measure(arc.ends.0, arc.ends.1);
            arcs += occluded;
            exact += occluded * width;
            let mut weight = slice.largest_weight_near(arc.side * arc.polar, sector);
            if arc.floating {
                let far_end = if arc.side > 0.0 {
                    arc.ends.1
                } else {
                    arc.ends.0
                };
                weight += slice.largest_weight_near(far_end, sector);
            }
            half_sector += 0.5 * sector * weight;
        }
        // In the cosine-weighted measure the arcs are the closed form's occluded directions.
        let exact = exact / true_total;
        assert!(
            (exact - (1.0 - cosine_corner_ao(a))).abs() < 1e-3,
            "slice geometry at a = {a}: the arcs occlude {exact}, the closed form {}",
            1.0 - cosine_corner_ao(a)
        );

        // A sample snaps to its texel centre, up to SNAP_PX off its slice: seen from a
        // screen distance ρ, onto a slice up to asin(SNAP_PX / ρ) away. Its direction is a
        // real one within R, so it raises the horizon at most to that of the slices it may
        // come from. The horizon's sample lies at most a step and a snap nearer than its
        // point at distance R.
        let angle_step = PI / k as f64;
        let own: Vec<f64> = all
            .iter()
            .map(|slice| {
                slice
                    .arc
                    .map_or(0.0, |arc| slice.below_horizon(arc.side, arc.polar))
            })
            .collect();
        let mut raised = own.clone();
        for (j, slice) in all.iter().enumerate() {
            let Some(arc) = slice.arc else {
                continue;
            };
            let distance = (arc.reach_px - step_px - SNAP_PX).max(1.0);
            let window = ((SNAP_PX / distance).min(1.0).asin() / angle_step).ceil() as i64;
            for offset in -window..=window {
                let index = j as i64 + offset;
                let (i, side) = if index < 0 {
                    (index + k as i64, -arc.side)
                } else if index >= k as i64 {
                    (index - k as i64, -arc.side)
                } else {
                    (index, arc.side)
                };
                let i = i as usize;
                raised[i] = raised[i].max(all[i].below_horizon(side, arc.polar));
            }
        }
        let snap: f64 = raised.iter().zip(&own).map(|(r, o)| r - o).sum();

        // The estimators weight slice i by 1 / Σ totals, the cosine-weighted measure by
        // its width / Σ totals · widths: their ratio is at most this.
        let narrowest = widths.iter().copied().fold(f64::INFINITY, f64::min);
        let distortion = true_total / (total * narrowest);

        assert!(SLICE_ANGLES.is_multiple_of(slice_count));
        let stride = SLICE_ANGLES / slice_count;
        let sums: Vec<f64> = (0..stride)
            .map(|m| {
                (0..slice_count)
                    .map(|l| totals[m + l * stride])
                    .sum::<f64>()
            })
            .collect();
        let mean = sums.iter().sum::<f64>() / sums.len() as f64;
        let spread = sums
            .iter()
            .map(|s| (s / mean - 1.0).abs())
            .fold(0.0, f64::max);

        SliceLimits {
            horizon: horizon / total,
            arcs: arcs / total,
            half_sector: half_sector / total,
            snap: snap / total,
            distortion,
            spread,
        }
    }

    /// The arc of `slice` (at the floor point `p`, a·R from the wall, view vector `v`)
    /// whose directions reach the wall within R (see [`CornerView::slices`]).
    fn occluded_arc(
        &self,
        slice: &Slice,
        p: DVec3,
        v: DVec3,
        a: f64,
        p_px: DVec2,
    ) -> Option<OccludedArc> {
        let s = slice.s;
        let rho = v.z.hypot(s.z);
        if a >= rho {
            return None;
        }
        let beta = (-s.z).atan2(-v.z);
        let half_width = (a / rho).acos();
        let n = slice.normal_angle;
        let (low, high) = (n - FRAC_PI_2, n + FRAC_PI_2);
        let pieces: Vec<(f64, f64)> = [-TAU, 0.0, TAU]
            .into_iter()
            .map(|turn| {
                (
                    (beta - half_width + turn).max(low),
                    (beta + half_width + turn).min(high),
                )
            })
            .filter(|(t0, t1)| t1 > t0)
            .collect();
        // An arc under π and a half circle meet in one piece.
        assert!(pieces.len() <= 1, "slice geometry: an arc in two pieces");
        let &(t0, t1) = pieces.first()?;
        // The view vector points away from the wall: the arc lies on one side of it.
        assert!(
            t0 >= 0.0 || t1 <= 0.0,
            "slice geometry: an occluded arc holds the view vector"
        );
        let side = if t1 > 0.0 { 1.0 } else { -1.0 };
        let (polar, floating) = if side > 0.0 {
            (t0, t1 < high)
        } else {
            (-t1, t0 > low)
        };
        let horizon = side * polar;
        let omega = v * horizon.cos() + s * horizon.sin();
        let reach_px = (self.project(p + omega * self.radius) - p_px).length();
        Some(OccludedArc {
            side,
            polar,
            ends: (t0, t1),
            floating,
            reach_px,
        })
    }
}

/// What bounds the mean AO of one floor row of a closed-form render, before the blur.
#[derive(Default)]
struct RowTerms {
    /// The estimator's continuous limit.
    expected: f64,
    /// Occlusion the sampling can miss (the AO can be this much brighter).
    loss: f64,
    /// Occlusion it can add (this much darker).
    gain: f64,
}

/// The terms of floor row `row` for `estimator` (see [`check_corner_closed_form`]).
fn row_terms(view: &CornerView, estimator: OcclusionEstimator, row: u32) -> RowTerms {
    let radius = view.radius;
    let steps = CLOSED_FORM_STEPS as f64;
    let width = view.frame.ao_size.x as f64;
    let centre = view.floor(width / 2.0, row);
    let a = centre.z / radius;
    let edge = view.floor(view.columns.start as f64 + 0.5, row);
    // R on screen at the row's depth: the pass's radius in pixels.
    let r_px = (view.project(centre + DVec3::X * radius) - view.project(centre)).length();
    assert!(
        r_px >= steps,
        "R spans {r_px} px, fewer than the {steps} steps, which the step rule would drop"
    );
    assert!(r_px < width / 4.0, "the kernel reaches off screen");
    // The wall within R of the row's pixels: |x| up to |edge.x| + R, y up to R.
    let corners: Vec<DVec3> = [-1.0f64, 1.0]
        .into_iter()
        .flat_map(|sx| [0.0, radius].map(|y| DVec3::new(sx * (edge.x.abs() + radius), y, 0.0)))
        .collect();
    // The view rays' angle ψ to the wall's normal is largest at its lower corners.
    let cos_psi = corners
        .iter()
        .map(|c| view.toward_eye(*c).z)
        .fold(1.0, f64::min);
    assert!(
        view.thickness * cos_psi > radius,
        "a thickness of {} leaves points behind the wall within R out of the solid (cos ψ = {cos_psi})",
        view.thickness
    );

    match estimator {
        OcclusionEstimator::CosineHorizon { .. } | OcclusionEstimator::VisibilityBitmask { .. } => {
            // Missed occlusion, as in the `Horizon` closed-form test: along a slice the
            // wall's samples rise in elevation and distance together, so a direction that
            // reaches the wall at r is counted only if the slice has a sample beyond it
            // within R. With the SDK's 32 steps of R_px / 33 and the per-pixel jitter, the
            // next sample lies u · step farther on screen, u uniform in [0, 1), plus up to
            // SNAP_PX of snapping; a screen length s at a wall point is at most
            // s · (D / z) / cos ψ on the wall, in units of R s / R_px times that (D: the
            // farthest wall point's distance from the eye, z: the row's view depth; under an
            // orthographic projection a pixel spans the same length at every depth, D / z =
            // 1). The farthest sample lies at least (32/33 R_px − SNAP_PX) · cos θ away
            // (θ: off the optical axis, 0 when orthographic); beyond it everything may be
            // lost. This is in the cosine-weighted measure; the slices weight no direction
            // more than `distortion` times that.
            let z = view.view_depth(centre);
            let depth_ratio = if view.orthographic {
                1.0
            } else {
                ((edge - view.eye).length() + radius) / z
            };
            let cos_theta = view.cos_off_axis(edge);
            let per_px = depth_ratio / cos_psi / r_px;
            let step_px = r_px / (steps + 1.0);
            let step = step_px * per_px;
            let snap = SNAP_PX * per_px;
            let reach = (steps / (steps + 1.0) - SNAP_PX / r_px) * cos_theta;
            // The bitmask marks each wall sample's arc from its front down to where its view
            // ray leaves the kernel behind the wall (the 10 R solid reaches past it). That
            // point lies below the previous sample's front, just behind the wall, except
            // when the sample is within about a sample spacing of R: there may be a gap
            // below the farthest sample, so the bitmask counts a direction for sure only
            // with two samples beyond it within R.
            let bitmask = matches!(estimator, OcclusionEstimator::VisibilityBitmask { .. });
            let second = if bitmask { step + snap } else { 0.0 };
            let missed = cosine_corner_occlusion(a, |r| {
                if r >= reach {
                    1.0
                } else {
                    ((r + step + snap + second - 1.0) / step).clamp(0.0, 1.0)
                }
            });
            // The slices' limit and angular terms, on every 8th column (they vary smoothly
            // along the row, by under 0.005 from its middle to its ends).
            let limits: Vec<SliceLimits> = view
                .columns
                .clone()
                .step_by(8)
                .map(|x| {
                    let p = view.floor(x as f64 + 0.5, row);
                    view.slices(p, step_px, (CLOSED_FORM_DIRECTIONS / 2) as usize)
                })
                .collect();
            let mean = |f: fn(&SliceLimits) -> f64| {
                limits.iter().map(f).sum::<f64>() / limits.len() as f64
            };
            let largest = |f: fn(&SliceLimits) -> f64| limits.iter().map(f).fold(0.0, f64::max);
            let occlusion = if bitmask {
                mean(|l| l.arcs)
            } else {
                mean(|l| l.horizon)
            };
            // The slices of a pixel are evenly spaced from a per-pixel rotation: their
            // plane sum D is within `spread` of its mean D̄, so the mean over rotations of
            // the ratio N / D is within occlusion · spread / (1 − spread) of N̄ / D̄.
            let spread = largest(|l| l.spread);
            let rotation = occlusion * spread / (1.0 - spread);
            // Sectors π/32 wide: whatever rounding marks them, a horizon's sector is off by
            // less than one, and its position within the sector runs through the sector
            // many times over the row's slices, so that on the row's mean the rounding
            // weighs at most half a sector at the horizon (both ends of floating arcs).
            let sectors = if bitmask {
                mean(|l| l.half_sector)
            } else {
                0.0
            };
            // A horizon that misses a floating arc also drops the gap below it, which its
            // limit counts and the closed form does not.
            let gaps = mean(|l| l.horizon - l.arcs);
            RowTerms {
                expected: 1.0 - occlusion,
                loss: largest(|l| l.distortion) * missed + rotation + sectors + gaps,
                gain: mean(|l| l.snap) + rotation + sectors,
            }
        }
        OcclusionEstimator::RayMarched { .. } => {
            // A marched point counts as inside the wall when it lies more than one pixel's
            // footprint (z / f at its view depth z, f: pixels per unit at depth 1; R / R_px
            // at every depth when orthographic) behind
            // the depth the wall has at its pixel's centre, which differs from the wall's
            // depth on the point's own view ray by up to half a pixel of the wall's depth
            // gradient on each axis, ε. So it counts if it lies more than z / f + ε behind
            // the wall on its view ray, and never if it lies in front by more than
            // ε − z / f. A point δ past the wall along a ray whose component toward the wall
            // is x = a / r lies δ · x behind the wall, δ · x · cos θ / cos ψ in view depth
            // (θ: off the optical axis): a margin m in view depth is δ = m / cos θ · r / a at
            // most (cos ψ ≤ 1), in units of R `slack_in` · r / a for the first margin and
            // `slack_out` · r / a for the second.
            let pixels_per_unit = r_px * view.view_depth(centre) / radius;
            let footprint = |z: f64| {
                if view.orthographic {
                    radius / r_px
                } else {
                    z / pixels_per_unit
                }
            };
            let (mut depth_error, mut cos_theta, mut nearest, mut farthest) =
                (0.0f64, 1.0f64, f64::INFINITY, 0.0f64);
            for corner in &corners {
                let at = view.project(*corner);
                let depth = |offset: DVec2| view.view_depth(view.on_plane(at + offset, 2));
                let (d0, dx, dy) = (depth(DVec2::ZERO), depth(DVec2::X), depth(DVec2::Y));
                depth_error = depth_error.max(0.5 * ((dx - d0).abs() + (dy - d0).abs()));
                let z = view.view_depth(*corner);
                cos_theta = cos_theta.min(view.cos_off_axis(*corner));
                nearest = nearest.min(z);
                farthest = farthest.max(z);
            }
            let inside = footprint(farthest) + depth_error;
            let outside = (depth_error - footprint(nearest)).max(0.0);
            let (slack_in, slack_out) = (inside / cos_theta / radius, outside / cos_theta / radius);
            // Missed: the points lie at most R / 32 apart along the ray from a jittered
            // start, the last within R, so the first beyond r + slack_in · r / a lies
            // u · R / 32 farther, u uniform in [0, 1), and must be within R.
            let spacing = 1.0 / steps;
            let missed = cosine_corner_occlusion(a, |r| {
                ((r + slack_in * r / a + spacing - 1.0) / spacing).clamp(0.0, 1.0)
            });
            // Added: a ray that reaches the wall just beyond R has its last points in front
            // of the wall by less than the outside margin where r < 1 + slack_out · r / a,
            // i.e. x > a − slack_out.
            RowTerms {
                expected: cosine_corner_ao(a),
                loss: missed,
                gain: cosine_measure(a - slack_out, a),
            }
        }
        OcclusionEstimator::Horizon { .. } => {
            unreachable!("Horizon has its own closed-form test (reference.rs)")
        }
    }
}

/// The vertical pass of the blur without depth weights: tap offsets and their weights
/// exp2(−k² / 2σ²), σ = (radius + 1) / 2 (`blur.wgsl`).
fn blur_taps(radius: u32) -> Vec<(i32, f64)> {
    blur_taps_narrowed(radius, 1.0)
}

/// [`blur_taps`] with σ multiplied by `narrowing`, as the blur narrows over a long
/// history (`inv_two_sigma_squared` in `blur.wgsl`), and the taps with it: ⌈radius ·
/// narrowing⌉ on each side, at least one (`tap_radius`).
fn blur_taps_narrowed(radius: u32, narrowing: f64) -> Vec<(i32, f64)> {
    let sigma = narrowing * (radius as f64 + 1.0) / 2.0;
    let r = ((radius as f64 * narrowing).ceil() as i32).clamp(1, radius as i32);
    (-r..=r)
        .map(|k| (k, (-f64::from(k * k) / (2.0 * sigma * sigma)).exp2()))
        .collect()
}

/// Mean AO over `columns` of `row`, and four standard errors of it: the blur correlates
/// neighbours over fewer than 16 columns, so the means of 16-column blocks are independent
/// samples of the row's mean.
pub fn row_mean_and_noise(frame: &Frame, row: u32, columns: &Range<u32>) -> (f64, f64) {
    let ao: Vec<f64> = columns
        .clone()
        .map(|x| frame.ao_at(UVec2::new(x, row)) as f64)
        .collect();
    let blocks: Vec<f64> = ao
        .chunks_exact(16)
        .map(|b| b.iter().sum::<f64>() / 16.0)
        .collect();
    let n = blocks.len() as f64;
    let mean = blocks.iter().sum::<f64>() / n;
    let variance = blocks.iter().map(|b| (b - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, 4.0 * (variance / n).sqrt())
}

/// `estimator` on the 90° corner, against the cosine-weighted closed form, on the floor
/// rows nearest a = 0.25, 0.5 and 0.9 (distance from the wall in R), each compared at its
/// own a: the mean over the middle half of the row lies in a band around the estimator's
/// continuous limit, whose terms are derived here and in [`row_terms`].
///
/// - The limit. Every surface within R is visible, so the closed form is what an exact
///   estimator gives. The ray marcher's cosine-distributed rays have it as their limit.
///   The slice estimators' is computed from the slice geometry ([`CornerView::slices`]):
///   their slices are evenly spaced on screen rather than around the view vector, and
///   near a = 1 a slice may reach the wall within R only above the crease, where a horizon
///   counts the gap below as occluded; both move the limit by up to 0.005 here.
/// - Missed and added occlusion: the sampling's, bounded in [`row_terms`]. A flat floor
///   does not occlude itself: a floor sample, snapped to any texel, lies in the pixel's
///   tangent plane, at the horizon the estimators start from. The band allows the
///   rounding of the stores below for it, not what the GPU measures: the bare floor's
///   loss (every floor sample of the corner is one of its, at the same pixel) is printed
///   beside the band.
/// - The blur: without depth weights it mixes the 9 rows around each with fixed weights, so
///   every term is the blur-weighted mean of those rows' terms (the horizontal pass mixes
///   pixels of the same row only).
/// - Rounding: three R16Float stores (AO, blur intermediate, blur output) of values above
///   0.5, each within 2⁻¹².
/// - Noise: the per-pixel rotation and jitter; four standard errors of the 16-column
///   block means.
fn check_corner_closed_form(h: &mut Harness, estimator: OcclusionEstimator) {
    let perspective = Projection::Perspective(PerspectiveProjection::default());
    check_corner_closed_form_with(h, estimator, perspective);
}

/// [`check_corner_closed_form`] through `projection`: the closed form holds for any
/// projection, and the band's terms follow the view rays and pixel footprints of a
/// perspective or an orthographic one.
pub fn check_corner_closed_form_with(
    h: &mut Harness,
    estimator: OcclusionEstimator,
    projection: Projection,
) {
    let orthographic = matches!(projection, Projection::Orthographic(_));
    let name = format!(
        "{}{}",
        estimator.name(),
        if orthographic { ", orthographic" } else { "" }
    );
    let name = name.as_str();
    let settings = closed_form_settings(estimator);
    let size = CLOSED_FORM_SIZE;
    let scene = scenes::corner();
    let shot = |scene: Scene| {
        Shot::new(scene)
            .size(size.x, size.y)
            .projection(projection.clone())
            .ssao(Some(settings.clone()))
    };
    let frame = h.render(shot(scene.clone()));
    assert_finite_unit(&frame, &format!("corner, {name}"));
    let bare = h.render(shot(corner_floor()));
    assert_finite_unit(&bare, &format!("bare floor, {name}"));

    let taps = blur_taps(settings.blur.radius);
    let rounding = 3.0 * 2f64.powi(-12);
    for row in corner_rows(
        &scene,
        &frame,
        &settings,
        estimator,
        orthographic,
        &[taps],
        rounding,
    ) {
        let (bare_mean, bare_noise) = row_mean_and_noise(&bare, row.row, &row.columns);
        // The stores' rounding only; see the list above.
        println!(
            "    {name}, bare floor at a = {}: loses {:.5} below 1 (noise {bare_noise:.5})",
            row.a,
            1.0 - bare_mean
        );
        row.print(name);
        assert!(
            row.contains_mean(),
            "{name}, corner floor at a = {:.3}: GPU AO {:.4} outside [{:.4}, {:.4}] \
             around the closed form {:.4} (the estimator's limit {:.4})",
            row.a_row,
            row.mean,
            row.low,
            row.high,
            row.exact,
            row.limit
        );
    }
}

/// One floor row of a closed-form render: the GPU's mean over the middle half of the
/// row, the band the estimator's terms allow around its limit, and the closed form.
struct CornerRow {
    /// The distance from the wall, in R, the row was picked for, and the row's own.
    a: f32,
    a_row: f64,
    row: u32,
    columns: Range<u32>,
    mean: f64,
    low: f64,
    high: f64,
    limit: f64,
    exact: f64,
    missed: f64,
    added: f64,
    noise: f64,
}

impl CornerRow {
    fn contains_mean(&self) -> bool {
        (self.low..=self.high).contains(&self.mean)
    }

    fn print(&self, name: &str) {
        println!(
            "    {name}, a = {:.3}: GPU {:.4}, closed form {:.4}, band [{:.4}, {:.4}] \
             (limit {:.4}, missed {:.4}, added {:.4}, noise {:.4})",
            self.a_row,
            self.mean,
            self.exact,
            self.low,
            self.high,
            self.limit,
            self.missed,
            self.added,
            self.noise
        );
    }
}

/// The floor rows nearest a = 0.25, 0.5 and 0.9 of `frame` (the corner rendered with
/// `settings`), each with its band (see [`check_corner_closed_form`]): the blur mixes
/// the rows with one of `tap_sets` (a set of weights per row offset), the band spanning
/// them all, and the stores round by up to `rounding`.
fn corner_rows(
    scene: &Scene,
    frame: &Frame,
    settings: &MultiLayerSsao,
    estimator: OcclusionEstimator,
    orthographic: bool,
    tap_sets: &[Vec<(i32, f64)>],
    rounding: f64,
) -> Vec<CornerRow> {
    let size = frame.size;
    let transform = scene.camera_transform();
    let view = CornerView {
        frame,
        orthographic,
        eye: scene.eye.as_dvec3(),
        forward: transform.forward().as_dvec3(),
        right: transform.right().as_dvec3(),
        up: transform.up().as_dvec3(),
        radius: settings.radius as f64,
        thickness: closed_form_thickness() as f64,
        columns: (size.x / 4)..(3 * size.x / 4),
    };
    [0.25f32, 0.5, 0.9]
        .into_iter()
        .map(|a| {
            let row = frame
                .pixel_of(Vec3::new(0.0, 0.0, a * settings.radius))
                .expect("floor point off screen")
                .y;
            let a_row = view.floor(size.x as f64 / 2.0, row).z / view.radius;
            let (mean, noise) = row_mean_and_noise(frame, row, &view.columns);
            // The band of each tap set, and their union.
            let (mut low, mut high) = (f64::MAX, f64::MIN);
            let mut mixed = RowTerms::default();
            for taps in tap_sets {
                let weights: f64 = taps.iter().map(|(_, w)| w).sum();
                mixed = RowTerms::default();
                for &(offset, weight) in taps {
                    let tap_row = row.checked_add_signed(offset).expect("blur tap off screen");
                    let terms = row_terms(&view, estimator, tap_row);
                    let share = weight / weights;
                    mixed.expected += share * terms.expected;
                    mixed.loss += share * terms.loss;
                    mixed.gain += share * terms.gain;
                }
                // The bare floor's self-occlusion: the stores' rounding only.
                let self_occlusion = rounding;
                low = low.min(mixed.expected - mixed.gain - self_occlusion - noise - rounding);
                high = high.max(mixed.expected + mixed.loss + noise + rounding);
            }
            CornerRow {
                a,
                a_row,
                row,
                columns: view.columns.clone(),
                mean,
                low,
                high,
                limit: mixed.expected,
                exact: cosine_corner_ao(a_row),
                missed: mixed.loss,
                added: mixed.gain,
                noise,
            }
        })
        .collect()
}

/// Accumulation converges on creases: on the 90° corner, with the closed-form settings
/// of [`check_corner_closed_form`] (the cosine horizon, 4 slices of 32 steps, full
/// resolution) accumulated with the default spread (one slice a frame, a 4-frame cycle),
/// the floor's profile 16 still frames after a reset lies in the closed form's band with
/// the blur the history leaves: σ √(cycle / frames) = σ / 2 (for 16 to 20 frames, the
/// frames a readback may take; the band spans both). The band's other terms are those of
/// [`check_corner_closed_form`], the rounding three more stores' worth (the history's
/// unorm16 blends, 16 · 0.5 / 65535, and the resolve's `R16Float` write, 2⁻¹²), and its
/// noise is measured on the row as there. A spread cycle whose slices were clipped at 0,
/// or a history the clamp kept dropping, would leave the band. The single-frame blurred
/// profile is printed beside it: on these rows the full blur moves the limit by under
/// 0.001, far inside the band the steps' missed occlusion sets, so it cannot be told apart
/// here.
pub fn accumulated_creases_converge_to_the_closed_form(h: &mut Harness) {
    let estimator = OcclusionEstimator::COSINE_HORIZON;
    let single = closed_form_settings(estimator);
    let settings = MultiLayerSsao {
        temporal_frames: 64,
        ..single.clone()
    };
    assert_eq!(settings.sample_spread, SampleSpread::Auto);
    let cycle = 4.0;
    let scene = scenes::corner();
    let size = CLOSED_FORM_SIZE;
    let camera = h.spawn(
        Shot::new(scene.clone())
            .size(size.x, size.y)
            .ssao(Some(settings.clone())),
    );
    h.step(3);
    h.settle();
    h.world_mut().entity_mut(camera).insert(ResetAoHistory);
    let sixteenth = h.read_ao_frames(&[camera], 16).pop().unwrap().remove(0);
    let mut frame = h.read_back(camera);
    frame.ao = Some(sixteenth);
    assert_finite_unit(&frame, "corner, accumulated");
    let narrowed = |frames: f64| blur_taps_narrowed(settings.blur.radius, (cycle / frames).sqrt());
    let rounding = 3.0 * 2f64.powi(-12) + 16.0 * 0.5 / 65535.0 + 2f64.powi(-12);
    let rows = corner_rows(
        &scene,
        &frame,
        &settings,
        estimator,
        false,
        &[narrowed(16.0), narrowed(20.0)],
        rounding,
    );
    let single_frame = h.render(
        Shot::new(scene.clone())
            .size(size.x, size.y)
            .ssao(Some(single)),
    );
    for row in &rows {
        row.print("accumulated 16 frames");
        let (single_mean, _) = row_mean_and_noise(&single_frame, row.row, &row.columns);
        println!(
            "    single frame, a = {:.3}: {single_mean:.4} against the accumulated band [{:.4}, {:.4}]",
            row.a_row, row.low, row.high
        );
        assert!(
            row.contains_mean(),
            "accumulated corner floor at a = {:.3}: {:.4} outside [{:.4}, {:.4}] around the closed form {:.4}",
            row.a_row,
            row.mean,
            row.low,
            row.high,
            row.exact
        );
    }
    h.assert_no_render_errors("accumulated corner");
}

/// `CosineHorizon` on the corner's floor matches the cosine-weighted closed form (see
/// [`check_corner_closed_form`]).
pub fn cosine_horizon_matches_the_corner_closed_form(h: &mut Harness) {
    check_corner_closed_form(h, OcclusionEstimator::COSINE_HORIZON);
}

/// `VisibilityBitmask` on the corner's floor matches the cosine-weighted closed form (see
/// [`check_corner_closed_form`]).
pub fn bitmask_matches_the_corner_closed_form(h: &mut Harness) {
    check_corner_closed_form(h, OcclusionEstimator::VISIBILITY_BITMASK);
}

/// `RayMarched` on the corner's floor matches the cosine-weighted closed form (see
/// [`check_corner_closed_form`]).
pub fn ray_marched_matches_the_corner_closed_form(h: &mut Harness) {
    check_corner_closed_form(h, OcclusionEstimator::RAY_MARCHED);
}

/// Mean of `values` over the pixels of `mask`, and four standard errors of it from the
/// means of its 16-column blocks (each holds every masked row of its columns; the blur
/// correlates pixels over fewer columns).
fn band_mean(values: &[f32], mask: &[bool], width: u32) -> (f64, f64) {
    let mut blocks: BTreeMap<u32, (f64, u32)> = BTreeMap::new();
    for (i, (&value, &inside)) in values.iter().zip(mask).enumerate() {
        if inside {
            let block = blocks.entry(i as u32 % width / 16).or_default();
            block.0 += value as f64;
            block.1 += 1;
        }
    }
    let (sum, count) = blocks
        .values()
        .fold((0.0, 0), |(s, c), (bs, bc)| (s + bs, c + bc));
    let means: Vec<f64> = blocks.values().map(|(s, c)| s / *c as f64).collect();
    let n = means.len() as f64;
    assert!(n >= 4.0, "the band spans only {n} blocks of 16 columns");
    let block_mean = means.iter().sum::<f64>() / n;
    let variance = means.iter().map(|m| (m - block_mean).powi(2)).sum::<f64>() / (n - 1.0);
    (sum / count as f64, 4.0 * (variance / n).sqrt())
}

/// The floor pixels of [`scenes::thin_pole_over_floor`] within 0.2 R of the pole's foot
/// line, in the middle half of the width, whose view rays pass the pole's axis farther than
/// twice its radius: floor the pole does not cover, even at its silhouette's pixels.
/// Checks that the reference sees the floor there.
fn under_the_pole(frame: &Frame, reference: &Reference, radius: f32) -> Vec<bool> {
    let scene = scenes::thin_pole_over_floor();
    let forward = *scene.camera_transform().forward();
    let axis_height = scenes::THIN_POLE_GAP + scenes::THIN_POLE_RADIUS;
    let size = frame.ao_size;
    (0..size.x * size.y)
        .map(|i| {
            let (x, y) = (i % size.x, i / size.x);
            if !(size.x / 4..3 * size.x / 4).contains(&x) {
                return false;
            }
            let ray = frame.viewport_ray(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            if ray.direction.y >= 0.0 {
                return false;
            }
            let floor = ray.origin + *ray.direction * (-ray.origin.y / ray.direction.y);
            // The axis runs along x: the ray's closest approach to it, in the y-z plane.
            let (oy, oz) = (ray.origin.y - axis_height, ray.origin.z);
            let (dy, dz) = (ray.direction.y, ray.direction.z);
            let t = -(oy * dy + oz * dz) / (dy * dy + dz * dz);
            let miss = (oy + t * dy).hypot(oz + t * dz);
            let inside = floor.z.abs() <= 0.2 * radius && miss > 2.0 * scenes::THIN_POLE_RADIUS;
            if inside {
                let depth = (floor - scene.eye).dot(forward);
                let seen = reference.view_depth[i as usize];
                assert!(
                    (seen - depth).abs() <= 1e-3 * depth,
                    "pixel ({x}, {y}) under the pole: the reference sees depth {seen}, the floor is at {depth}"
                );
            }
            inside
        })
        .collect()
}

/// Under a pole 0.05 R thick lying 0.4 R above the floor, the floor beside the pole's foot
/// line gets light through the gap: with 3 layers (the pole's front, its back, the floor
/// behind it) `VisibilityBitmask` and `RayMarched`, with the default thickness, are within
/// 0.05 of the cosine-weighted reference on average over that floor, where `Horizon`, which
/// takes everything below its horizon for solid, is measurably darker.
///
/// The pole occludes about 0.1 of that floor's cosine-weighted hemisphere (checked: more
/// than 0.05, so that ignoring it would fail), so 0.05 asks an estimator to get the pole and
/// the gap under it about right; the reference's noise on the band's mean is at most
/// 4 · 0.5 / √(samples · pixels), under 0.01 (checked). At 320×180 the pole is about 3.5 px
/// tall on screen and R about 54 px: 32 steps are 1.6 px apart, so every slice that crosses
/// the pole's image samples it (8 steps, 6 px apart, would skip it in about half of them),
/// and the ray marcher's points, R / 32 apart, fall inside its 0.1 R deep interval. Full
/// resolution keeps the pole's thin image out of the upsampling. The layers' separation is
/// a tenth of the pole's diameter: the default (0.05) equals it, and would skip the back
/// faces, which then count as `thickness` (R / 2) deep and close the gap.
pub fn layer_aware_estimators_let_light_under_a_thin_pole(h: &mut Harness) {
    let radius = MultiLayerSsao::default().radius;
    assert!(
        (scenes::THIN_POLE_RADIUS - 0.05 * radius).abs() < 1e-6
            && (scenes::THIN_POLE_GAP - 0.4 * radius).abs() < 1e-6,
        "the thin pole is not 0.05 R thick and 0.4 R above the floor"
    );
    let size = UVec2::new(320, 180);
    let estimators = [
        OcclusionEstimator::VISIBILITY_BITMASK,
        OcclusionEstimator::RAY_MARCHED,
        OcclusionEstimator::HORIZON,
    ];
    let settings: Vec<MultiLayerSsao> = estimators
        .iter()
        .map(|&estimator| MultiLayerSsao {
            estimator,
            layers: DepthLayers {
                count: 3,
                separation: 0.1 * 2.0 * scenes::THIN_POLE_RADIUS,
                ..default()
            },
            directions: 8,
            steps: 32,
            resolution: AoResolution::Full,
            ..MultiLayerSsao::default()
        })
        .collect();
    let (frames, reference) = render_frames_with_reference(
        h,
        |ssao| {
            Shot::new(scenes::thin_pole_over_floor())
                .size(size.x, size.y)
                .ssao(Some(ssao.clone()))
        },
        &settings,
        ReferenceSettings {
            radius,
            samples: 64,
            estimator: Estimator::Cosine,
        },
    );
    let band = under_the_pole(&frames[0], &reference, radius);
    let pixels = band.iter().filter(|b| **b).count();
    assert!(pixels >= 1000, "only {pixels} floor pixels under the pole");
    let reference_mean = band
        .iter()
        .zip(&reference.ao)
        .filter(|(b, _)| **b)
        .map(|(_, r)| *r as f64)
        .sum::<f64>()
        / pixels as f64;
    let reference_noise =
        4.0 * 0.5 / ((reference.settings.samples as usize * pixels) as f64).sqrt();
    println!(
        "    under the pole ({pixels} px): reference AO {reference_mean:.4} (noise of the mean ≤ {reference_noise:.4})"
    );
    assert!(
        reference_noise < 0.01,
        "the reference's noise on the band's mean, {reference_noise}, is not well below 0.05"
    );
    assert!(
        1.0 - reference_mean > 0.05 + reference_noise,
        "the pole occludes only {:.4} of the floor under it: no AO at all would be within 0.05",
        1.0 - reference_mean
    );
    for (estimator, frame) in estimators.into_iter().zip(&frames) {
        let name = estimator.name();
        assert_finite_unit(frame, &format!("thin pole, {name}"));
        let difference: Vec<f32> = frame
            .ao()
            .iter()
            .zip(&reference.ao)
            .map(|(ao, r)| ao - r)
            .collect();
        let (mean, noise) = band_mean(&difference, &band, size.x);
        println!(
            "    {name}: mean AO under the pole {:.4}, {mean:+.4} (± {noise:.4}) from the reference",
            reference_mean + mean
        );
        if matches!(estimator, OcclusionEstimator::Horizon { .. }) {
            assert!(
                mean < -noise,
                "Horizon is not measurably darker than the reference under the pole: {mean:+.4} ± {noise:.4}"
            );
            println!(
                "    Horizon is {:.4} darker than the reference there",
                -mean
            );
        } else {
            assert!(
                mean.abs() <= 0.05,
                "{name}: mean AO under the pole is {mean:+.4} from the reference, more than 0.05"
            );
        }
    }
}

/// Behind the pole of `pole_before_crease`, 3 layers (its front, its back, the wall) show
/// the wall above the crease that one layer hides: for `VisibilityBitmask` and
/// `RayMarched` (default preset and thickness), 3 layers have at most 0.4 times the
/// single-layer RMSE against the cosine-weighted reference in the hidden-occluder band
/// (as in `layers::three_layers_halve_the_hidden_occluder_error`). Both RMSEs include the
/// reference's noise, at most 0.5 / √256 = 0.031 per pixel, and the estimator's own, which
/// only make the ratio harder to reach: 16 directions instead of 4 keep the latter small
/// (4 marched rays leave a pixel's AO a standard deviation of up to 0.25 before the blur).
pub fn layer_aware_estimators_recover_hidden_occluders(h: &mut Harness) {
    let with = |estimator, count| MultiLayerSsao {
        estimator,
        layers: DepthLayers { count, ..default() },
        directions: 16,
        ..MultiLayerSsao::default()
    };
    let settings = [
        with(OcclusionEstimator::VISIBILITY_BITMASK, 1),
        with(OcclusionEstimator::VISIBILITY_BITMASK, 3),
        with(OcclusionEstimator::RAY_MARCHED, 1),
        with(OcclusionEstimator::RAY_MARCHED, 3),
    ];
    let (frames, reference) = render_frames_with_reference(
        h,
        |ssao| Shot::new(scenes::pole_before_crease()).ssao(Some(ssao.clone())),
        &settings,
        ReferenceSettings {
            radius: MultiLayerSsao::default().radius,
            samples: 256,
            estimator: Estimator::Cosine,
        },
    );
    let bands = metrics::Bands::new(&reference);
    let hidden = bands.hidden.iter().filter(|b| **b).count();
    println!(
        "    {hidden} hidden-occluder pixels; reference noise ≤ {:.4} per pixel",
        0.5 / (reference.settings.samples as f32).sqrt()
    );
    for (estimator, pair) in [
        OcclusionEstimator::VISIBILITY_BITMASK,
        OcclusionEstimator::RAY_MARCHED,
    ]
    .into_iter()
    .zip(frames.chunks_exact(2))
    {
        let name = estimator.name();
        let rmse = |frame: &Frame| {
            assert_finite_unit(frame, name);
            metrics::masked_rmse(frame.ao(), &reference.ao, &bands.hidden)
                .expect("the pole hides no occluder")
        };
        let (one, three) = (rmse(&pair[0]), rmse(&pair[1]));
        println!("    {name}: hidden-occluder band RMSE, 1 layer {one:.4}, 3 layers {three:.4}");
        assert!(
            three <= 0.4 * one,
            "{name}: hidden-occluder band RMSE with 3 layers {three:.4} is above 0.4 × the single layer's {one:.4}"
        );
    }
}

/// Largest amount by which `darker` is brighter than `lighter` at any pixel, and the
/// number of pixels where it is darker by more than `by`.
fn darkening(darker: &Frame, lighter: &Frame, by: f32) -> (f32, usize) {
    darker
        .ao()
        .iter()
        .zip(lighter.ao())
        .fold((0.0f32, 0), |(brighter, count), (d, l)| {
            (brighter.max(d - l), count + usize::from(l - d > by))
        })
}

/// Renders `settings` on the thin pole over the floor, one layer, full resolution, no
/// blur: each pixel's AO from its own samples, the same ones whatever `settings` change.
fn thin_pole(h: &mut Harness, settings: MultiLayerSsao) -> Frame {
    let frame = h.render(
        Shot::new(scenes::thin_pole_over_floor())
            .size(320, 180)
            .ssao(Some(MultiLayerSsao {
                layers: DepthLayers {
                    count: 1,
                    ..settings.layers
                },
                blur: AoBlur {
                    radius: 0,
                    ..settings.blur
                },
                resolution: AoResolution::Full,
                ..settings
            })),
    );
    assert_finite_unit(&frame, "thin pole");
    frame
}

/// `thickness` is how deep a surface is taken to be where no back face says: with one
/// layer, a thicker surface occupies a superset of the space a thinner one does, so the
/// bitmask marks a superset of sectors and a marched ray meets a superset of intervals:
/// per pixel, on the same samples, the AO can only fall as the thickness grows (within
/// one step of the AO format, each value being rounded once). And under the pole of
/// `thin_pole_over_floor`, 0.4 R above the floor, a thickness of 0.1 R leaves the gap open
/// while R closes it: light passes behind the thin surface, and the floor there is
/// brighter (more than 1 % of the pixels by more than 0.05: one ray of 8, or a sector run).
pub fn thickness_lets_light_pass_behind_thin_surfaces(h: &mut Harness) {
    let step = crate::layers::format_step(h);
    let radius = MultiLayerSsao::default().radius;
    let estimators: [fn(f32) -> OcclusionEstimator; 2] = [
        |thickness| OcclusionEstimator::VisibilityBitmask { thickness },
        |thickness| OcclusionEstimator::RayMarched { thickness },
    ];
    for estimator in estimators {
        let name = estimator(radius).name();
        let with = |thickness| MultiLayerSsao {
            estimator: estimator(thickness),
            directions: 8,
            steps: 32,
            ..MultiLayerSsao::default()
        };
        let thin = thin_pole(h, with(0.1 * radius));
        let thick = thin_pole(h, with(radius));
        let (brighter, darker) = darkening(&thick, &thin, 0.05);
        println!(
            "    {}: thickness R against 0.1 R: {darker} pixels darker by over 0.05, at most {brighter:.2e} brighter",
            name
        );
        assert!(
            brighter <= step,
            "{}: a thicker surface made a pixel brighter by {brighter}",
            name
        );
        assert!(
            darker > thin.ao().len() / 100,
            "{}: a thickness of R darkens only {darker} pixels against 0.1 R: no light passed behind the pole",
            name
        );
    }
}

/// The cosine horizon's `falloff` pulls each sample's horizon toward the tangent plane by
/// 1 − W(r), W(r) = 1 − falloff · r² / R²: a lower horizon occludes less, so per pixel, on
/// the same samples, the AO can only rise with the falloff (within one step of the AO
/// format), and it does where occluders lie inside the radius (the floor around the
/// pole's foot line: more than 1 % of the pixels brighter by over 0.02).
pub fn falloff_only_brightens_the_cosine_horizon(h: &mut Harness) {
    let step = crate::layers::format_step(h);
    let with = |falloff| MultiLayerSsao {
        estimator: OcclusionEstimator::CosineHorizon {
            angle_bias: 0.0,
            falloff,
        },
        ..MultiLayerSsao::default()
    };
    let none = thin_pole(h, with(0.0));
    let full = thin_pole(h, with(1.0));
    let (darker_with_falloff, brighter) = darkening(&none, &full, 0.02);
    // `darkening(none, full)` is how much `none` is brighter than `full` (must not be),
    // and where it is darker (must be, somewhere).
    println!(
        "    falloff 1 against 0: {brighter} pixels brighter by over 0.02, at most {darker_with_falloff:.2e} darker"
    );
    assert!(
        darker_with_falloff <= step,
        "the falloff darkened a pixel by {darker_with_falloff}"
    );
    assert!(
        brighter > none.ao().len() / 100,
        "the falloff brightens only {brighter} pixels"
    );
}
