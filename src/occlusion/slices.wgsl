#define_import_path bevy_multilayer_ssao::occlusion::slices

#import bevy_multilayer_ssao::occlusion::bindings::settings
#import bevy_multilayer_ssao::occlusion::kernel::{Kernel, HALF_PI, PI, step_texel, unit_stride}

// Slices, which CosineHorizon and VisibilityBitmask walk: each pair of opposite screen
// directions, with the view vector V, spans a plane through the pixel. Angles θ in it are measured
// from V, positive toward the direction. With the normal's projection n_p onto the plane
// at angle γ, cosine-weighted visibility is (Jimenez et al. 2016)
//     V = 1/π ∫ |n_p| ∫ visible(θ) cos(θ − γ) |sin θ| dθ dφ,
// the inner integral over the hemisphere θ ∈ [γ − π/2, γ + π/2]. Its antiderivative:

fn arc_integral(theta: f32, gamma: f32) -> f32 {
    // ∫₀^θ cos(t − γ) |sin t| dt.
    let h = 0.5 * theta * sin(gamma) - 0.25 * cos(2.0 * theta - gamma) + 0.25 * cos(gamma);
    return select(h, -h, theta < 0.0);
}

// A slice's plane: the unit vectors V and D (in the plane, perpendicular to V, toward
// the screen direction), the normal's angle γ and its projected length.
struct Slice {
    v: vec3<f32>,
    d: vec3<f32>,
    gamma: f32,
    normal_length: f32,
    // The screen direction the slice was made from (side + of it; side − is its opposite).
    dir: vec2<f32>,
}

fn make_slice(kernel: Kernel, dir: vec2<f32>) -> Slice {
    let v = kernel.toward_eye;
    // Screen y runs down, view y up.
    let direction = vec3<f32>(dir.x, -dir.y, 0.0);
    let d = normalize(direction - v * dot(direction, v));
    let axis = cross(d, v);
    let projected = kernel.n - axis * dot(kernel.n, axis);
    let normal_length = length(projected);
    let gamma = atan2(dot(projected, d), dot(projected, v));
    return Slice(v, d, gamma, normal_length, dir);
}

// The angle in the slice of the direction from the pixel to `q`.
fn slice_angle(s: Slice, kernel: Kernel, q: vec3<f32>) -> f32 {
    let w = q - kernel.p;
    return atan2(dot(w, s.d), dot(w, s.v));
}

// π/2 and π: a slice's hemisphere spans γ ± π/2, and its slices share a half circle.

// The slices a pixel walks: ceil(directions / 2), each a pair of opposite directions.
fn slice_count() -> u32 {
    return (settings.directions + 1u) / 2u;
}

// Slice `i` of `count`, spread over the half circle from the pixel's rotation.
fn nth_slice(kernel: Kernel, i: u32, count: u32) -> Slice {
    let angle = (f32(i) + kernel.rotation) * (PI / f32(count));
    return make_slice(kernel, vec2<f32>(cos(angle), sin(angle)));
}

// Step `index` of `side` (0: along the slice's direction, 1: against it), as `step_texel`.
fn slice_step(
    kernel: Kernel,
    s: Slice,
    side: i32,
    index: u32,
    reach_px: ptr<function, f32>,
    texel: ptr<function, vec2<i32>>,
) -> bool {
    return step_texel(kernel, select(s.dir, -s.dir, side == 1), index, reach_px, texel);
}

// The cosine-weighted measure of the slice's hemisphere, γ ± π/2.
fn hemisphere_arc(s: Slice) -> f32 {
    return arc_integral(s.gamma + HALF_PI, s.gamma) - arc_integral(s.gamma - HALF_PI, s.gamma);
}

// A slice's share of the pixel's sums, |n_p| · visible arc and |n_p| · hemisphere arc,
// whose ratio is the visibility (`visibility_of`): so that a plane gets exactly 1 for
// any slice count (the expectation of both sums is the GTAO integral's, and their ratio
// converges to it).
fn slice_sums(s: Slice, visible_arc: f32) -> vec2<f32> {
    return s.normal_length * vec2<f32>(max(visible_arc, 0.0), hemisphere_arc(s));
}

// The visibility of the sums of `slice_sums` over the slices this frame evaluated: 1
// where no slice had a hemisphere. With every slice it is their ratio. With a
// `SampleSpread` cycle of n frames it is 1 − n · occluded / (the hemisphere sum of all
// the pixel's slices), occluded being this frame's hemisphere sum less its visible one:
// linear in each slice's occlusion, so the mean over a cycle (whose frames evaluate
// every slice once) is exactly the ratio of one frame of the whole set, and a surface
// nothing occludes stays at 1 every frame.
fn visibility_of(kernel: Kernel, sums: vec2<f32>) -> f32 {
    let stride = unit_stride();
    if stride == 1u {
        return select(1.0, sums.x / sums.y, sums.y > 0.0);
    }
    let count = slice_count();
    var hemisphere = 0.0;
    for (var i = 0u; i < count; i++) {
        hemisphere += slice_sums(nth_slice(kernel, i, count), 0.0).y;
    }
    let occluded = max(sums.y - sums.x, 0.0);
    return select(1.0, 1.0 - f32(stride) * occluded / hemisphere, hemisphere > 0.0);
}
