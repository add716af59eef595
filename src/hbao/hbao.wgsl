// Horizon-based ambient occlusion (Bavoil, Sainz & Dimitrov 2008) from the prepass depth and,
// with MULTI_LAYER, the depth layers.
//
// For each of `directions` screen-space directions, rotated by a per-pixel angle, the pass
// walks up to `steps` texels outward and tracks the highest horizon elevation h seen within
// the world-space radius R. Each rise of the horizon adds W(r) · (sin h − sin h_prev), with
// W(r) = 1 − falloff · r² / R², starting from the tangent plane's elevation t plus the
// angle bias. AO = 1 − intensity · mean over directions, then ^power. This discretises
//     A = 1 − 1/(2π) ∫ ∫_{t(θ)}^{h(θ)} W(ω) cos φ dφ dθ,
// elevations being measured from the view plane toward the eye (view-space +z).
//
// With MULTI_LAYER (Bavoil & Sainz 2009), each sample texel offers the depth of every
// layer as a candidate, nearest first: each passes the radius test on its own, and each
// that rises above the horizon raises it. Layer 0 inside the viewport is the prepass
// depth (the peel copies it there), so one layer gives the AO of the prepass alone.
//
// The structure follows NVIDIA's SDK shader (HBAO_PS.hlsl): samples snapped to texel
// centres so xy and z agree, the radius projected to pixels from the view depth, and its
// step computation `numSteps = min(Ns, radius_px)`, `step = radius_px / (numSteps + 1)` so
// the farthest sample is not fully attenuated.

#import bevy_render::view::View
#import bevy_multilayer_ssao::common::{
    AoSettings, SKY_DEPTH, DEBUG_SAMPLE_REACH, DEBUG_REFINEMENT_MASK, DEBUG_DEPTH_LAYER,
    DEBUG_BORDER, DEBUG_LAYER_FACING, ViewRay, view_position, view_ray, clip_w, view_depth,
}

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<uniform> settings: AoSettings;
#ifdef AO_FORMAT_R16FLOAT
@group(0) @binding(4) var ao_output: texture_storage_2d<r16float, write>;
#else
@group(0) @binding(4) var ao_output: texture_storage_2d<r32float, write>;
#endif

// The grid the pass computes AO on: every pixel at full resolution, or one pixel of each
// 2×2 (its top-left one, never an average) at half resolution. A grid texel t stands for
// the full-resolution pixel t · GRID_SCALE of the viewport.
#ifdef HALF_RESOLUTION
// Device depth and normal-prepass values of the grid's pixels (the downsample stage).
@group(0) @binding(2) var depth_texture: texture_2d<f32>;
@group(0) @binding(3) var normal_texture: texture_2d<f32>;
// Full-resolution pixels per grid texel along each axis: one texel per 2×2 block.
const GRID_SCALE: i32 = 2;
fn grid_size() -> vec2<u32> { return settings.half_size; }
fn load_depth(t: vec2<i32>) -> f32 { return textureLoad(depth_texture, t, 0).r; }
fn load_normal(t: vec2<i32>) -> vec4<f32> { return textureLoad(normal_texture, t, 0); }
fn output_texel(t: vec2<i32>) -> vec2<i32> { return t; }
#else
@group(0) @binding(2) var depth_texture: texture_depth_2d;
@group(0) @binding(3) var normal_texture: texture_2d<f32>;
// Full-resolution pixels per grid texel: the grid is the viewport itself.
const GRID_SCALE: i32 = 1;
fn grid_size() -> vec2<u32> { return settings.size; }
fn load_depth(t: vec2<i32>) -> f32 {
    return textureLoad(depth_texture, vec2<i32>(settings.origin) + t, 0);
}
fn load_normal(t: vec2<i32>) -> vec4<f32> {
    return textureLoad(normal_texture, vec2<i32>(settings.origin) + t, 0);
}
// The AO texture Bevy's PBR reads is addressed in render target pixels.
fn output_texel(t: vec2<i32>) -> vec2<i32> { return vec2<i32>(settings.origin) + t; }
#endif

// The depth layers: (size + 2 · border) pixels per layer at full resolution; at half
// resolution one texel per 2×2 of them (the downsample stage), border / 2 on each side.
// With LAYER_FACING each layer texel also says whether its surface is a back face: an
// R8Uint array at full resolution (1 = front), the sign of the stored depth at half
// resolution (negative = back).
#ifdef MULTI_LAYER
#ifdef HALF_RESOLUTION
@group(0) @binding(6) var layer_textures: texture_2d_array<f32>;
fn load_layer(t: vec2<i32>, k: u32) -> f32 {
    return abs(textureLoad(layer_textures, t + border_texels(), k, 0).r);
}
#ifdef LAYER_FACING
fn layer_is_back_face(t: vec2<i32>, k: u32) -> bool {
    return textureLoad(layer_textures, t + border_texels(), k, 0).r < 0.0;
}
#endif
#else
@group(0) @binding(6) var layer_textures: texture_depth_2d_array;
fn load_layer(t: vec2<i32>, k: u32) -> f32 {
    return textureLoad(layer_textures, t + border_texels(), k, 0);
}
#ifdef LAYER_FACING
@group(0) @binding(7) var layer_facing: texture_2d_array<u32>;
fn layer_is_back_face(t: vec2<i32>, k: u32) -> bool {
    return textureLoad(layer_facing, t + border_texels(), k, 0).r == 0u;
}
#endif
#endif
fn layer_count() -> u32 { return settings.layer_count; }
// The border in grid texels.
fn border_texels() -> i32 { return i32(settings.border) / GRID_SCALE; }
#else
fn layer_count() -> u32 { return 1u; }
fn border_texels() -> i32 { return 0; }
#endif

#ifndef LAYER_FACING
// Without facing every surface counts as a front face.
fn layer_is_back_face(t: vec2<i32>, k: u32) -> bool { return false; }
#endif

// Device depth of layer k at grid texel t, which may lie in the border (0: nothing).
fn layer_depth(t: vec2<i32>, k: u32) -> f32 {
#ifdef MULTI_LAYER
    return load_layer(t, k);
#else
    return load_depth(t);
#endif
}

// Full-resolution pixels the upsample stage marked for recomputation (dual resolution),
// packed x | y << 16 (16 bits each: a viewport lies in a render target, and adapters'
// largest texture side is far below 65 536 px); the refine dispatch reads its size from
// `dispatch_x`.
struct RefineList {
    dispatch_x: u32,
    dispatch_y: u32,
    dispatch_z: u32,
    count: u32,
    pixels: array<u32>,
}
@group(0) @binding(5) var<storage, read> refine_list: RefineList;

// 2π: the full circle the HBAO directions and the ray marcher's azimuths span.
const TAU: f32 = 6.283185307179586;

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

// "Nothing occludes": AO 1, or a reach of 0 in the sample reach debug view.
fn unoccluded() -> f32 {
    return select(1.0, 0.0, (settings.debug_flags & DEBUG_SAMPLE_REACH) != 0u);
}

// Grey level of a depth in the layer debug views: 1 / (1 + z / 8R), 0 for nothing. The 8
// is a display tuning choice: mid grey at eight kernel radii from the eye.
fn depth_shade(t: vec2<i32>, depth: f32) -> f32 {
    if depth <= SKY_DEPTH {
        return 0.0;
    }
    let uv = (vec2<f32>(t * GRID_SCALE) + 0.5) / vec2<f32>(settings.size);
    let z = view_depth(view.view_from_clip, uv, depth);
    return 1.0 / (1.0 + z / (8.0 * settings.radius));
}

// The depth layer and border debug views at grid texel `t`.
fn layer_debug_view(t: vec2<i32>) -> f32 {
    if (settings.debug_flags & DEBUG_BORDER) != 0u {
        // The whole enlarged grid, scaled onto the viewport's.
        let grid = vec2<i32>(grid_size());
        let b = border_texels();
        let enlarged = vec2<f32>(grid + 2 * b);
        let e = vec2<i32>(floor((vec2<f32>(t) + 0.5) * enlarged / vec2<f32>(grid))) - b;
        let shade = depth_shade(e, layer_depth(e, 0u));
        let inside = all(e >= vec2<i32>(0)) && all(e < grid);
        // The border at half brightness (0.5), to tell it from the viewport.
        return select(0.5 * shade, shade, inside);
    }
    let k = min(settings.debug_layer, layer_count() - 1u);
    if (settings.debug_flags & DEBUG_LAYER_FACING) != 0u {
        if layer_depth(t, k) <= SKY_DEPTH {
            return 0.0;
        }
        return select(1.0, 0.5, layer_is_back_face(t, k));
    }
    return depth_shade(t, layer_depth(t, k));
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

fn sample_uv(texel: vec2<i32>) -> vec2<f32> {
    return (vec2<f32>(texel * GRID_SCALE) + 0.5) / vec2<f32>(settings.size);
}

// ---------------------------------------------------------------------------------------
// Horizon (HBAO): the occlusion a sample at `uv` with device depth `depth` adds to the
// horizon `sin_h` of the centre, raising the horizon when it rises above it:
// W(r) · (sin s − sin h) if it lies within the radius and clears the tangent plane.
fn horizon_rise(kernel: Kernel, uv: vec2<f32>, depth: f32, sin_h: ptr<function, f32>) -> f32 {
    let v = view_position(view.view_from_clip, uv, depth) - kernel.p;
    let dist_squared = dot(v, v);
    if dist_squared >= settings.radius * settings.radius || dist_squared <= 0.0 {
        return 0.0;
    }
    let inv_dist = inverseSqrt(dist_squared);
    let sin_s = v.z * inv_dist;
    // Snapping to texel centres moves a sample off the slice by up to half a texel, onto
    // directions where the tangent plane has another elevation; a sample must also clear
    // the tangent plane itself by the bias, or a tilted plane would occlude itself where
    // the kernel spans few pixels.
    let above_tangent_plane = dot(kernel.n, v) * inv_dist > settings.sin_angle_bias;
    if sin_s <= *sin_h || !above_tangent_plane {
        return 0.0;
    }
    let rise = (1.0 - settings.falloff * dist_squared * settings.inv_radius_squared)
        * (sin_s - *sin_h);
    *sin_h = sin_s;
    return rise;
}

// HBAO's occlusion summed over `directions` directions, and the farthest sample's
// distance in pixels.
fn horizon_occlusion(kernel: Kernel, reach_px: ptr<function, f32>) -> f32 {
    let inv_size = 1.0 / vec2<f32>(settings.size);
    var occlusion = 0.0;
    for (var d = 0u; d < settings.directions; d++) {
        let angle = (f32(d) + kernel.rotation) * (TAU / f32(settings.directions));
        let dir = vec2<f32>(cos(angle), sin(angle));
        let uv_step = (kernel.pixel_center + dir * kernel.step_px) * inv_size;
        let sin_t = tangent_sine(kernel.p, kernel.n, uv_step, dir);
        let cos_t = sqrt(max(1.0 - sin_t * sin_t, 0.0));
        // sin(t + bias); the horizon starts there, at most straight up.
        var sin_h = min(sin_t * settings.cos_angle_bias + cos_t * settings.sin_angle_bias, 1.0);
        for (var s = 0u; s < kernel.num_steps; s++) {
            var texel: vec2<i32>;
            if !step_texel(kernel, dir, s, reach_px, &texel) {
                continue;
            }
            let uv = sample_uv(texel);
            // Every layer's surface at this texel, nearest first, is a candidate.
            for (var k = 0u; k < layer_count(); k++) {
                let depth = layer_depth(texel, k);
                if depth <= SKY_DEPTH {
                    // Nothing here, nor in the layers behind.
                    break;
                }
                occlusion += horizon_rise(kernel, uv, depth, &sin_h);
            }
        }
    }
    return occlusion / f32(settings.directions);
}

// ---------------------------------------------------------------------------------------
// Occupied depth intervals. The layers hold, per texel, surfaces nearest first, each a
// front or a back face (LAYER_FACING). Space is occupied from a front face to the next
// layer when that is a back face: the object's own back. Any other surface (an open,
// single-sided mesh such as a plane or a leaf card, seen from either side; an object
// thinner than the peel's separation, whose back face was skipped; the last layer) is
// taken to be `thickness` deep, but never deeper than the next surface. Without facing,
// no surface pairs with the next, so each is `thickness` deep (or up to the next).

// The next occupied interval at `texel` (view depths of its front and back, along the
// view ray through `uv`), starting at layer `*k`; `front < 0` when none is left.
fn next_interval(texel: vec2<i32>, uv: vec2<f32>, k: ptr<function, u32>) -> vec2<f32> {
    let count = layer_count();
    let none = vec2<f32>(-1.0, -1.0);
    if *k >= count {
        return none;
    }
    let depth = layer_depth(texel, *k);
    if depth <= SKY_DEPTH {
        *k = count;
        return none;
    }
    let z = view_depth(view.view_from_clip, uv, depth);
    let front_face = !layer_is_back_face(texel, *k);
    *k += 1u;
    var back = z + settings.thickness;
    if *k < count {
        let next_depth = layer_depth(texel, *k);
        if next_depth > SKY_DEPTH {
            let next = view_depth(view.view_from_clip, uv, next_depth);
            if front_face && layer_is_back_face(texel, *k) {
                back = next;
                *k += 1u;
            } else {
                back = min(back, next);
            }
        }
    }
    return vec2<f32>(z, back);
}

// The point at view depth `z` on the view ray through `uv`.
fn point_at_depth(ray: ViewRay, z: f32) -> vec3<f32> {
    // Along the ray, view depth −position.z grows linearly: solve for its parameter.
    let s = (-z - ray.origin.z) / ray.direction.z;
    return ray.origin + ray.direction * s;
}

// ---------------------------------------------------------------------------------------
// Slices (CosineHorizon, VisibilityBitmask): each pair of opposite screen directions,
// with the view vector V, spans a plane through the pixel. Angles θ in it are measured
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
const HALF_PI: f32 = 1.5707963267948966;
const PI: f32 = 3.141592653589793;

#ifdef ESTIMATOR_COSINE_HORIZON
// The cosine of the angle from V of a sample at `uv`, depth `depth`, or `low` (the side's
// lowest horizon) when it is out of range; the falloff pulls it toward `low`.
fn horizon_cosine(kernel: Kernel, s: Slice, uv: vec2<f32>, depth: f32, low: f32) -> f32 {
    let w = view_position(view.view_from_clip, uv, depth) - kernel.p;
    let dist_squared = dot(w, w);
    if dist_squared >= settings.radius * settings.radius || dist_squared <= 0.0 {
        return low;
    }
    let inv_dist = inverseSqrt(dist_squared);
    // As in HBAO, a sample must clear the tangent plane by the bias.
    if dot(kernel.n, w) * inv_dist <= settings.sin_angle_bias {
        return low;
    }
    let weight = 1.0 - settings.falloff * dist_squared * settings.inv_radius_squared;
    return mix(low, dot(w, s.v) * inv_dist, weight);
}
#endif

#ifdef ESTIMATOR_BITMASK
// Angular sectors per slice: one bit each of one u32 mask, the visibility bitmask of
// Therrien, Levesque & Gilet 2023 (u32 is WGSL's widest integer; π / 32 ≈ 5.6° a sector).
const SECTORS: u32 = 32u;

// The sectors of the slice's hemisphere between the angles `a` and `b`: sector i spans
// γ − π/2 + [i, i + 1) · π / 32. Its ends round to the nearest sector boundary, so that
// partial coverage is counted without bias on average over the rotated slices.
fn sector_bits(s: Slice, a: f32, b: f32) -> u32 {
    let lo = (min(a, b) - (s.gamma - HALF_PI)) / PI;
    let hi = (max(a, b) - (s.gamma - HALF_PI)) / PI;
    let first = u32(clamp(round(lo * f32(SECTORS)), 0.0, f32(SECTORS)));
    let last = u32(clamp(round(hi * f32(SECTORS)), 0.0, f32(SECTORS)));
    if last <= first {
        return 0u;
    }
    let count = last - first;
    // All 32 bits set by hand: WGSL takes shift amounts modulo 32, so 1u << 32 would be 1.
    let run = select((1u << count) - 1u, 0xffffffffu, count >= 32u);
    return run << first;
}

// The sectors a surface interval [front, back] at a sample texel hides from the pixel:
// the part of the segment between its points inside the sphere of radius R.
fn interval_bits(kernel: Kernel, s: Slice, ray: ViewRay, interval: vec2<f32>) -> u32 {
    let a = point_at_depth(ray, interval.x);
    let b = point_at_depth(ray, interval.y);
    // |a + u (b − a) − p|² ≤ R², u ∈ [0, 1].
    let e = b - a;
    let f = a - kernel.p;
    let qa = dot(e, e);
    let qb = dot(e, f);
    let qc = dot(f, f) - settings.radius * settings.radius;
    var u0 = 0.0;
    var u1 = 1.0;
    if qa > 0.0 {
        let discriminant = qb * qb - qa * qc;
        if discriminant <= 0.0 {
            return 0u;
        }
        let root = sqrt(discriminant);
        u0 = max((-qb - root) / qa, 0.0);
        u1 = min((-qb + root) / qa, 1.0);
    } else if qc > 0.0 {
        return 0u;
    }
    if u1 <= u0 {
        return 0u;
    }
    return sector_bits(s, slice_angle(s, kernel, a + e * u0), slice_angle(s, kernel, a + e * u1));
}

// Cosine-weighted share of the slice's hemisphere in the sectors of `mask`, walked one
// run of set bits at a time.
fn occluded_arc(s: Slice, mask: u32) -> f32 {
    var m = mask;
    var sum = 0.0;
    let base = s.gamma - HALF_PI;
    let width = PI / f32(SECTORS);
    while m != 0u {
        let first = firstTrailingBit(m);
        let rest = ~(m >> first);
        let count = select(firstTrailingBit(rest), SECTORS - first, rest == 0u);
        let last = first + count;
        sum += arc_integral(base + f32(last) * width, s.gamma)
            - arc_integral(base + f32(first) * width, s.gamma);
        m = select(m & ~(((1u << count) - 1u) << first), 0u, last >= SECTORS);
    }
    return sum;
}
#endif

// Cosine-weighted visibility over ceil(directions / 2) slices (CosineHorizon,
// VisibilityBitmask), each walked to both sides: Σ |n_p| · visible arc over
// Σ |n_p| · hemisphere arc, so that a plane gets exactly 1 for any slice count (the
// expectation of both sums is the GTAO integral's, and their ratio converges to it).
fn slice_visibility(kernel: Kernel, reach_px: ptr<function, f32>) -> f32 {
    let slices = (settings.directions + 1u) / 2u;
    var visible = 0.0;
    var total = 0.0;
    for (var i = 0u; i < slices; i++) {
        let angle = (f32(i) + kernel.rotation) * (PI / f32(slices));
        let dir = vec2<f32>(cos(angle), sin(angle));
        let s = make_slice(kernel, dir);
        let lowest = s.gamma - HALF_PI;
        let highest = s.gamma + HALF_PI;
#ifdef ESTIMATOR_COSINE_HORIZON
        // Side +: angles up to γ + π/2 − bias; side −: down to γ − π/2 + bias.
        let low_plus = cos(highest - settings_angle_bias());
        let low_minus = cos(lowest + settings_angle_bias());
        var cos_plus = low_plus;
        var cos_minus = low_minus;
#endif
#ifdef ESTIMATOR_BITMASK
        var mask = 0u;
#endif
        for (var side = 0; side < 2; side++) {
            let side_dir = select(dir, -dir, side == 1);
            for (var st = 0u; st < kernel.num_steps; st++) {
                var texel: vec2<i32>;
                if !step_texel(kernel, side_dir, st, reach_px, &texel) {
                    continue;
                }
                let uv = sample_uv(texel);
#ifdef ESTIMATOR_COSINE_HORIZON
                for (var k = 0u; k < layer_count(); k++) {
                    let depth = layer_depth(texel, k);
                    if depth <= SKY_DEPTH {
                        break;
                    }
                    if side == 0 {
                        cos_plus = max(cos_plus, horizon_cosine(kernel, s, uv, depth, low_plus));
                    } else {
                        cos_minus = max(cos_minus, horizon_cosine(kernel, s, uv, depth, low_minus));
                    }
                }
#endif
#ifdef ESTIMATOR_BITMASK
                let ray = view_ray(view.view_from_clip, uv);
                var k = 0u;
                loop {
                    let interval = next_interval(texel, uv, &k);
                    if interval.x < 0.0 {
                        break;
                    }
                    mask |= interval_bits(kernel, s, ray, interval);
                }
#endif
            }
        }
        let hemisphere = arc_integral(highest, s.gamma) - arc_integral(lowest, s.gamma);
        var arc = hemisphere;
#ifdef ESTIMATOR_COSINE_HORIZON
        // Occluded: from each side's horizon down to where its search began, the bias
        // above the tangent plane (the bias band itself counts as visible, as in HBAO).
        let top = highest - settings_angle_bias();
        let bottom = lowest + settings_angle_bias();
        let h_plus = min(acos(clamp(cos_plus, -1.0, 1.0)), top);
        let h_minus = max(-acos(clamp(cos_minus, -1.0, 1.0)), bottom);
        arc -= arc_integral(top, s.gamma) - arc_integral(h_plus, s.gamma);
        arc -= arc_integral(h_minus, s.gamma) - arc_integral(bottom, s.gamma);
#endif
#ifdef ESTIMATOR_BITMASK
        arc -= occluded_arc(s, mask);
#endif
        visible += s.normal_length * max(arc, 0.0);
        total += s.normal_length * hemisphere;
    }
    return select(1.0, visible / total, total > 0.0);
}

// ---------------------------------------------------------------------------------------
// RayMarched: `directions` cosine-distributed rays around the normal, each marched out
// to R (or as far as the viewport's diagonal reaches on screen) in `steps` points; a ray is blocked at the first point inside an occupied interval
// of a layer at the texel it projects to. Points closer than one texel's footprint to
// the front of an interval do not count, so a surface never blocks the rays leaving it
// where the texel grid misplaces it by up to half a texel.
#ifdef ESTIMATOR_RAY_MARCHED
fn ray_visibility(kernel: Kernel, reach_px: ptr<function, f32>) -> f32 {
    // A basis around the normal, crossed with whichever of x and y is farther from it: with
    // the switch at |n.x| = 0.7 ≈ 1/√2 the cross product is never shorter than about 0.7.
    let helper = select(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), abs(kernel.n.x) > 0.7);
    let b1 = normalize(cross(kernel.n, helper));
    let b2 = cross(kernel.n, b1);
    let size = vec2<f32>(settings.size);
    let grid = vec2<i32>(grid_size());
    let border = border_texels();
    var blocked = 0u;
    for (var i = 0u; i < settings.directions; i++) {
        // Stratified in the cosine-weighted disk's radius², golden-ratio spread in angle,
        // both rotated per pixel. 0.618… = 1/φ: stepping by it mod 1 spreads azimuths
        // evenly for any count, and with the stratified u1 makes (u1, u2) a Fibonacci
        // lattice. r = √u1 and the height √(1 − u1) lift a uniform disk point onto a
        // cosine-distributed direction (Malley's method).
        let u1 = (f32(i) + kernel.jitter) / f32(settings.directions);
        let u2 = fract(kernel.rotation + f32(i) * 0.6180339887498949);
        let r = sqrt(u1);
        let phi = TAU * u2;
        let omega = b1 * (r * cos(phi)) + b2 * (r * sin(phi)) + kernel.n * sqrt(max(1.0 - u1, 0.0));
        var hit = false;
        for (var st = 0u; st < settings.steps && !hit; st++) {
            // Jittered strata of width reach / (steps + 0.5) covering [width / 2, reach):
            // no point on the surface itself, none past R. The half-stratum offset is a
            // tuning choice.
            let travel = kernel.ray_reach * (f32(st) + kernel.jitter + 0.5)
                / (f32(settings.steps) + 0.5);
            let q = kernel.p + omega * travel;
            let clip = view.clip_from_view * vec4<f32>(q, 1.0);
            if clip.w <= 0.0 {
                break;
            }
            let ndc = clip.xy / clip.w;
            // NDC to uv (the inverse of `uv_to_ndc`), then to pixels.
            let pixel = vec2<f32>(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5) * size;
            let texel = vec2<i32>(floor(pixel / f32(GRID_SCALE)));
            if any(texel < vec2<i32>(-border)) || any(texel >= grid + border) {
                break;
            }
            let offset_px = length(vec2<f32>(texel * GRID_SCALE) + 0.5 - kernel.pixel_center);
            if offset_px > settings.max_footprint_px {
                break;
            }
            if all(texel == kernel.t) {
                continue;
            }
            *reach_px = max(*reach_px, offset_px);
            let uv = sample_uv(texel);
            let zq = -q.z;
            // One grid texel's footprint at the point's depth, in world units.
            let texel_world = f32(GRID_SCALE) * max(clip_w(view.clip_from_view, q), 0.0)
                / settings.pixels_per_unit;
            var k = 0u;
            loop {
                let interval = next_interval(texel, uv, &k);
                if interval.x < 0.0 {
                    break;
                }
                if zq > interval.x + texel_world && zq < interval.y {
                    hit = true;
                    break;
                }
            }
        }
        if hit {
            blocked += 1u;
        }
    }
    return 1.0 - f32(blocked) / f32(settings.directions);
}
#endif

fn settings_angle_bias() -> f32 {
    return atan2(settings.sin_angle_bias, settings.cos_angle_bias);
}

// The AO of grid texel `t` (or, in the sample reach debug view, its farthest sample's
// distance as a fraction of the viewport's width).
fn ambient_occlusion(t: vec2<i32>) -> f32 {
    if (settings.debug_flags & (DEBUG_DEPTH_LAYER | DEBUG_BORDER | DEBUG_LAYER_FACING)) != 0u {
        return layer_debug_view(t);
    }
    let depth = load_depth(t);
    if depth <= SKY_DEPTH {
        return unoccluded();
    }
    let size = settings.size;
    let scale = f32(GRID_SCALE);
    let inv_size = 1.0 / vec2<f32>(size);
    // Offsets and radii are in full-resolution pixels; samples snap to grid texels.
    let pixel_center = vec2<f32>(t * GRID_SCALE) + 0.5;
    let p = view_position(view.view_from_clip, pixel_center * inv_size, depth);
    let toward_eye = -normalize(view_ray(view.view_from_clip, pixel_center * inv_size).direction);
    let n = view_normal(t, toward_eye);

    // Project the world radius to pixels at this depth. The 1e-30 floor (near f32's
    // smallest normal, 1.2e-38, so no real w is touched) keeps the divisor positive: a
    // point at or behind the eye gets a huge radius, capped below, never a negative one.
    let w = max(clip_w(view.clip_from_view, p), 1e-30);
    // A kernel wider than the viewport's diagonal would put its samples off screen (and,
    // for huge radii, overflow the integer texel coordinates): spread them over the
    // viewport instead. W(r) still uses the world-space distance.
    let diagonal_px = length(vec2<f32>(size));
    let unclamped_radius_px = settings.radius * settings.pixels_per_unit / w;
    let radius_px = min(unclamped_radius_px, diagonal_px);
    if !(min(radius_px, settings.max_footprint_px) >= scale) {
        // The kernel (or its clamp) covers less than a grid texel, or the projection
        // degenerated: no neighbour can be sampled, so nothing occludes.
        return unoccluded();
    }

    let grid_center = vec2<f32>(t) + 0.5;
    // Offsets into the noise decorrelate its three uses. (47, 17) and (23, 71) are
    // arbitrary, a tuning choice: any shift that does not map the pattern onto itself does.
    // With `noise_offset` the pattern moves every frame (TemporalJitter), so that an
    // accumulation over frames sees other samples, not the same error again.
    let rotation = fract(interleaved_gradient_noise(grid_center) + settings.noise_offset.x);
    let jitter = fract(
        interleaved_gradient_noise(grid_center + vec2<f32>(47.0, 17.0)) + settings.noise_offset.y,
    );
    let dither = interleaved_gradient_noise(grid_center + vec2<f32>(23.0, 71.0));

    // The HBAO SDK's step computation, in grid texels. Avoid oversampling when the kernel
    // spans fewer texels than `steps`; divide by steps + 1 so the farthest sample keeps
    // some weight.
    var num_steps = u32(min(f32(settings.steps), radius_px / scale));
    var step_px = radius_px / f32(num_steps + 1u);
    // Footprint clamping (Bavoil & Sainz 2009, as in the SDK's ComputeSteps): where the
    // kernel reaches past the clamp, take only as many steps as fit, dithered per pixel so
    // the count changes without bands, spread over the clamped radius. The jittered
    // offsets reach step · (num_steps + jitter) < step · (num_steps + 1) = radius, so
    // the test is on the radius, not on num_steps · step, which a kernel just wider than
    // the clamp would pass while its last samples land beyond it.
    let max_footprint_px = settings.max_footprint_px;
    if radius_px > max_footprint_px {
        let steps_within_clamp = max_footprint_px / step_px;
        // At least one step, as `max_footprint`'s documentation promises; at most the
        // unclamped count.
        num_steps = clamp(u32(floor(steps_within_clamp + dither)), 1u, num_steps);
        step_px = max_footprint_px / f32(num_steps + 1u);
    }
    let ray_reach = settings.radius * min(radius_px / unclamped_radius_px, 1.0);
    let kernel = Kernel(
        t,
        pixel_center,
        p,
        n,
        toward_eye,
        rotation,
        jitter,
        num_steps,
        step_px,
        ray_reach,
    );

    // The farthest sample taken, in full-resolution pixels (sample reach debug view).
    var reach_px = 0.0;
#ifdef ESTIMATOR_RAY_MARCHED
    let occlusion = 1.0 - ray_visibility(kernel, &reach_px);
#else ifdef ESTIMATOR_COSINE_HORIZON
    let occlusion = 1.0 - slice_visibility(kernel, &reach_px);
#else ifdef ESTIMATOR_BITMASK
    let occlusion = 1.0 - slice_visibility(kernel, &reach_px);
#else
    let occlusion = horizon_occlusion(kernel, &reach_px);
#endif

    if (settings.debug_flags & DEBUG_SAMPLE_REACH) != 0u {
        return reach_px / f32(size.x);
    }
    return pow(saturate(1.0 - settings.intensity * occlusion), settings.power);
}

// Every texel of the grid, in workgroups of WORKGROUP_SIZE² (the shader def from
// `src/compute.rs`, which sizes the dispatches).
@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn hbao(@builtin(global_invocation_id) global_id: vec3<u32>) {
    if any(global_id.xy >= grid_size()) {
        return;
    }
    let t = vec2<i32>(global_id.xy);
#ifndef HALF_RESOLUTION
    // At full resolution no pixel is refined: the refinement mask is white.
    if (settings.debug_flags & DEBUG_REFINEMENT_MASK) != 0u {
        textureStore(ao_output, output_texel(t), vec4<f32>(1.0));
        return;
    }
#endif
    textureStore(ao_output, output_texel(t), vec4<f32>(ambient_occlusion(t)));
}

// The full-resolution pixels in the refine list (dual resolution), 64 per workgroup.
// The upsample stage caps the dispatch at REFINE_MAX_WORKGROUPS (`common.wgsl`), the
// smallest workgroup count per dimension every GPU allows, so a list longer than
// 64 × 65 535 pixels (a 4K frame refined in full) is walked with a grid stride.
// REFINE_WORKGROUP_SIZE (64) is the shader def from `src/compute.rs`, which the upsample
// counts the workgroups in.
@compute @workgroup_size(#{REFINE_WORKGROUP_SIZE}, 1, 1)
fn hbao_refine(
    @builtin(global_invocation_id) global_id: vec3<u32>,
    @builtin(num_workgroups) workgroups: vec3<u32>,
) {
    if (settings.debug_flags & DEBUG_REFINEMENT_MASK) != 0u {
        return;
    }
    // 64: this entry point's workgroup size.
    let stride = workgroups.x * 64u;
    for (var i = global_id.x; i < refine_list.count; i += stride) {
        let packed = refine_list.pixels[i];
        // Unpacks x | y << 16 (the upsample stage's packing).
        let t = vec2<i32>(vec2<u32>(packed & 0xffffu, packed >> 16u));
        textureStore(ao_output, output_texel(t), vec4<f32>(ambient_occlusion(t)));
    }
}
