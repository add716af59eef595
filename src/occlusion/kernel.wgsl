// What every estimator shares: the pixel's kernel (position, normal, noise, steps), the
// steps along a screen direction, and the angles and noise the estimators use.

#define_import_path bevy_multilayer_ssao::occlusion::kernel

#import bevy_multilayer_ssao::common::view_ray
#import bevy_multilayer_ssao::occlusion::bindings::{
    view, settings, GRID_SCALE, grid_size, load_normal, border_texels,
}

// 2π: the full circle the HBAO directions and the ray marcher's azimuths span.
const TAU: f32 = 6.283185307179586;
// π/2 and π: a slice's hemisphere spans γ ± π/2, and its slices share a half circle.
const HALF_PI: f32 = 1.5707963267948966;
const PI: f32 = 3.141592653589793;


// Interleaved gradient noise (Jimenez 2014, "Next Generation Post Processing in Call of
// Duty: Advanced Warfare", SIGGRAPH course): a per-pixel value in [0, 1) whose 3×3
// neighbourhoods are well spread, so the blur removes the pattern. The three magic numbers
// (0.06711056, 0.00583715, 52.9829189) are that talk's, taken unchanged.
fn interleaved_gradient_noise(pixel: vec2<f32>) -> f32 {
    return fract(52.9829189 * fract(dot(pixel, vec2<f32>(0.06711056, 0.00583715))));
}

// View-space normal of grid texel `t`, turned to face the viewer.
fn view_normal(t: vec2<i32>, toward_eye: vec3<f32>) -> vec3<f32> {
    // The normal prepass stores world-space normals as n · 0.5 + 0.5.
    let world_normal = load_normal(t).xyz * 2.0 - 1.0;
    var n = (view.view_from_world * vec4<f32>(world_normal, 0.0)).xyz;
    let len = length(n);
    // Division guard. The Rgb10a2Unorm prepass cannot store 0.5 exactly, so a decoded
    // normal is never shorter than √3 / 1023 ≈ 1.7e-3: 1e-4 only catches degenerate input.
    if len < 1e-4 {
        return toward_eye;
    }
    n /= len;
    return select(n, -n, dot(n, toward_eye) < 0.0);
}

// Sine of the elevation of the surface's tangent along the screen direction that reaches
// `uv_step`: the tangent vector runs from `p` to where the view ray through `uv_step`
// meets the plane through `p` with normal `n` (the SDK's T, exact for planar surfaces
// under perspective and orthographic projection alike).
fn tangent_sine(p: vec3<f32>, n: vec3<f32>, uv_step: vec2<f32>, screen_dir: vec2<f32>) -> f32 {
    let ray = view_ray(view.view_from_clip, uv_step);
    let denom = dot(n, ray.direction);
    var tangent: vec3<f32>;
    // |cos| between n and the ray above 1e-4 (the plane more than ~0.006° from edge-on):
    // below it the ray parameter 1 / denom explodes. The threshold is a tuning choice.
    if abs(denom) > 1e-4 * length(ray.direction) {
        tangent = ray.origin + ray.direction * (dot(n, p - ray.origin) / denom) - p;
    } else {
        // The plane is seen edge-on: project the screen direction onto it instead.
        let d = vec3<f32>(screen_dir.x, -screen_dir.y, 0.0);
        tangent = d - n * dot(n, d);
    }
    let len = length(tangent);
    if len <= 0.0 {
        return 0.0;
    }
    // Rounding can push the ratio just past ±1; a sine must stay in [−1, 1].
    return clamp(tangent.z / len, -1.0, 1.0);
}


// What every estimator needs to know about the pixel it computes AO for.
struct Kernel {
    // The grid texel, and its full-resolution pixel's centre.
    t: vec2<i32>,
    pixel_center: vec2<f32>,
    // View-space position, unit normal (facing the eye) and unit vector toward the eye.
    p: vec3<f32>,
    n: vec3<f32>,
    toward_eye: vec3<f32>,
    // Per-pixel noise in [0, 1): the directions' rotation and the steps' jitter.
    rotation: f32,
    jitter: f32,
    // The steps along a direction, and their spacing in full-resolution pixels.
    num_steps: u32,
    step_px: f32,
    // How far the ray-marched estimator's rays reach, in world units: the radius, or less
    // where the kernel is capped at the viewport's diagonal.
    ray_reach: f32,
    // The first sample unit this frame evaluates (see `unit_stride`).
    first_unit: u32,
}

// Step `index` along `dir` (at step_px · (index + 1 + jitter), so at most
// step_px · (num_steps + 1): within the radius, and within the clamp): sets `*texel` to the
// grid texel it lands on and returns whether that sample is taken (not off the layers, not
// the centre itself, not past the footprint clamp), widening `*reach_px` to its
// full-resolution pixel's distance from the centre when it is.
fn step_texel(
    kernel: Kernel,
    dir: vec2<f32>,
    index: u32,
    reach_px: ptr<function, f32>,
    texel: ptr<function, vec2<i32>>,
) -> bool {
    let scale = f32(GRID_SCALE);
    let grid = vec2<i32>(grid_size());
    let border = border_texels();
    let offset_px = kernel.step_px * (f32(index) + 1.0 + kernel.jitter);
    let t = vec2<i32>(floor((kernel.pixel_center + dir * offset_px) / scale));
    *texel = t;
    // Samples may reach into the layers' border, if there is one.
    if any(t < vec2<i32>(-border)) || any(t >= grid + border) || all(t == kernel.t) {
        return false;
    }
    // Snapping to a texel centre moves a sample by up to 0.71 texel, so one offset just
    // inside the clamp may land just past it: drop it.
    let sample_px = length(vec2<f32>(t * GRID_SCALE) + 0.5 - kernel.pixel_center);
    if sample_px > settings.max_footprint_px {
        return false;
    }
    *reach_px = max(*reach_px, sample_px);
    return true;
}

// The sample units (slices, directions or rays) a pixel evaluates this frame are
// `kernel.first_unit`, `kernel.first_unit + unit_stride()`, …: all of them, or one part of
// a `SampleSpread` cycle.
fn unit_stride() -> u32 {
    return max(settings.spread_cycle, 1u);
}

// The share of the whole set's occlusion that this frame's units carry, `count` units in
// all: `unit_stride() / count`. Each unit's occlusion is scaled by the cycle, so the mean
// over a cycle (whose frames evaluate every unit once) is exactly one frame of the whole
// set, even where the cycle does not divide the units.
fn unit_weight(count: u32) -> f32 {
    return f32(unit_stride()) / f32(max(count, 1u));
}

fn sample_uv(texel: vec2<i32>) -> vec2<f32> {
    return (vec2<f32>(texel * GRID_SCALE) + 0.5) / vec2<f32>(settings.size);
}

// The angle bias (radians) from its sine and cosine in the settings.
fn settings_angle_bias() -> f32 {
    return atan2(settings.sin_angle_bias, settings.cos_angle_bias);
}
