#define_import_path bevy_multilayer_ssao::occlusion::slices

#import bevy_multilayer_ssao::occlusion::kernel::Kernel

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
    return Slice(v, d, gamma, normal_length);
}

// The angle in the slice of the direction from the pixel to `q`.
fn slice_angle(s: Slice, kernel: Kernel, q: vec3<f32>) -> f32 {
    let w = q - kernel.p;
    return atan2(dot(w, s.d), dot(w, s.v));
}

// π/2 and π: a slice's hemisphere spans γ ± π/2, and its slices share a half circle.
