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
    SsaoUniform, SKY_DEPTH, DEBUG_SAMPLE_REACH, DEBUG_REFINEMENT_MASK, DEBUG_DEPTH_LAYER,
    DEBUG_BORDER, view_position, view_ray, clip_w, view_depth,
}

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<uniform> settings: SsaoUniform;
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
const GRID_SCALE: i32 = 2;
fn grid_size() -> vec2<u32> { return settings.half_size; }
fn load_depth(t: vec2<i32>) -> f32 { return textureLoad(depth_texture, t, 0).r; }
fn load_normal(t: vec2<i32>) -> vec4<f32> { return textureLoad(normal_texture, t, 0); }
fn output_texel(t: vec2<i32>) -> vec2<i32> { return t; }
#else
@group(0) @binding(2) var depth_texture: texture_depth_2d;
@group(0) @binding(3) var normal_texture: texture_2d<f32>;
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
#ifdef MULTI_LAYER
#ifdef HALF_RESOLUTION
@group(0) @binding(6) var layer_textures: texture_2d_array<f32>;
fn load_layer(t: vec2<i32>, k: u32) -> f32 {
    return textureLoad(layer_textures, t + border_texels(), k, 0).r;
}
#else
@group(0) @binding(6) var layer_textures: texture_depth_2d_array;
fn load_layer(t: vec2<i32>, k: u32) -> f32 {
    return textureLoad(layer_textures, t + border_texels(), k, 0);
}
#endif
fn layer_count() -> u32 { return settings.layer_count; }
// The border in grid texels.
fn border_texels() -> i32 { return i32(settings.border) / GRID_SCALE; }
#else
fn layer_count() -> u32 { return 1u; }
fn border_texels() -> i32 { return 0; }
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
// packed x | y << 16; the refine dispatch reads its size from `dispatch_x`.
struct RefineList {
    dispatch_x: u32,
    dispatch_y: u32,
    dispatch_z: u32,
    count: u32,
    pixels: array<u32>,
}
@group(0) @binding(5) var<storage, read> refine_list: RefineList;

const TAU: f32 = 6.283185307179586;

// Interleaved gradient noise (Jimenez 2014): a per-pixel value in [0, 1) whose 3×3
// neighbourhoods are well spread, so the blur removes the pattern.
fn interleaved_gradient_noise(pixel: vec2<f32>) -> f32 {
    return fract(52.9829189 * fract(dot(pixel, vec2<f32>(0.06711056, 0.00583715))));
}

// View-space normal of grid texel `t`, turned to face the viewer.
fn view_normal(t: vec2<i32>, toward_eye: vec3<f32>) -> vec3<f32> {
    // The normal prepass stores world-space normals as n · 0.5 + 0.5.
    let world_normal = load_normal(t).xyz * 2.0 - 1.0;
    var n = (view.view_from_world * vec4<f32>(world_normal, 0.0)).xyz;
    let len = length(n);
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
    return clamp(tangent.z / len, -1.0, 1.0);
}

// "Nothing occludes": AO 1, or a reach of 0 in the sample reach debug view.
fn unoccluded() -> f32 {
    return select(1.0, 0.0, (settings.debug_flags & DEBUG_SAMPLE_REACH) != 0u);
}

// Grey level of a depth in the layer debug views: 1 / (1 + z / 8R), 0 for nothing.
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
        return select(0.5 * shade, shade, inside);
    }
    let k = min(settings.debug_layer, layer_count() - 1u);
    return depth_shade(t, layer_depth(t, k));
}

// The occlusion a sample at `sample_uv` with device depth `depth` adds to the horizon
// `sin_h` of the centre `p` (normal `n`), raising the horizon when it rises above it:
// W(r) · (sin s − sin h) if it lies within the radius and clears the tangent plane.
fn horizon_rise(
    p: vec3<f32>,
    n: vec3<f32>,
    sample_uv: vec2<f32>,
    depth: f32,
    sin_h: ptr<function, f32>,
) -> f32 {
    let v = view_position(view.view_from_clip, sample_uv, depth) - p;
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
    let above_tangent_plane = dot(n, v) * inv_dist > settings.sin_angle_bias;
    if sin_s <= *sin_h || !above_tangent_plane {
        return 0.0;
    }
    let rise = (1.0 - settings.falloff * dist_squared * settings.inv_radius_squared)
        * (sin_s - *sin_h);
    *sin_h = sin_s;
    return rise;
}

// The AO of grid texel `t` (or, in the sample reach debug view, its farthest sample's
// distance as a fraction of the viewport's width).
fn ambient_occlusion(t: vec2<i32>) -> f32 {
    if (settings.debug_flags & (DEBUG_DEPTH_LAYER | DEBUG_BORDER)) != 0u {
        return layer_debug_view(t);
    }
    let depth = load_depth(t);
    if depth <= SKY_DEPTH {
        return unoccluded();
    }
    let size = settings.size;
    let grid = vec2<i32>(grid_size());
    let scale = f32(GRID_SCALE);
    let inv_size = 1.0 / vec2<f32>(size);
    // Offsets and radii are in full-resolution pixels; samples snap to grid texels.
    let pixel_center = vec2<f32>(t * GRID_SCALE) + 0.5;
    let p = view_position(view.view_from_clip, pixel_center * inv_size, depth);
    let toward_eye = -normalize(view_ray(view.view_from_clip, pixel_center * inv_size).direction);
    let n = view_normal(t, toward_eye);

    // Project the world radius to pixels at this depth.
    let w = max(clip_w(view.clip_from_view, p), 1e-30);
    // A kernel wider than the viewport's diagonal would put its samples off screen (and,
    // for huge radii, overflow the integer texel coordinates): spread them over the
    // viewport instead. W(r) still uses the world-space distance.
    let diagonal_px = length(vec2<f32>(size));
    let radius_px = min(settings.radius * settings.pixels_per_unit / w, diagonal_px);
    if !(min(radius_px, settings.max_footprint_px) >= scale) {
        // The kernel (or its clamp) covers less than a grid texel, or the projection
        // degenerated: no neighbour can be sampled, so nothing occludes.
        return unoccluded();
    }

    let grid_center = vec2<f32>(t) + 0.5;
    let rotation = interleaved_gradient_noise(grid_center);
    let jitter = interleaved_gradient_noise(grid_center + vec2<f32>(47.0, 17.0));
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
        num_steps = clamp(u32(floor(steps_within_clamp + dither)), 1u, num_steps);
        step_px = max_footprint_px / f32(num_steps + 1u);
    }
    let border = border_texels();

    var occlusion = 0.0;
    // The farthest sample taken, in full-resolution pixels (sample reach debug view).
    var reach_px = 0.0;
    for (var d = 0u; d < settings.directions; d++) {
        let angle = (f32(d) + rotation) * (TAU / f32(settings.directions));
        let dir = vec2<f32>(cos(angle), sin(angle));

        let sin_t = tangent_sine(p, n, (pixel_center + dir * step_px) * inv_size, dir);
        let cos_t = sqrt(max(1.0 - sin_t * sin_t, 0.0));
        // sin(t + bias); the horizon starts there, at most straight up.
        var sin_h = min(sin_t * settings.cos_angle_bias + cos_t * settings.sin_angle_bias, 1.0);

        for (var s = 0u; s < num_steps; s++) {
            // At most step · (num_steps + 1): within the radius, and within the clamp.
            let offset_px = step_px * (f32(s) + 1.0 + jitter);
            let texel = vec2<i32>(floor((pixel_center + dir * offset_px) / scale));
            // Samples may reach into the layers' border, if there is one.
            if any(texel < vec2<i32>(-border)) || any(texel >= grid + border)
                || all(texel == t) {
                continue;
            }
            let sample_center = vec2<f32>(texel * GRID_SCALE) + 0.5;
            // Snapping to a texel centre moves a sample by up to 0.71 texel, so one
            // offset just inside the clamp may land just past it: drop it.
            let sample_px = length(sample_center - pixel_center);
            if sample_px > max_footprint_px {
                continue;
            }
            reach_px = max(reach_px, sample_px);
            let sample_uv = sample_center * inv_size;
            // Layer 0, then (with layers) every deeper layer's surface at this texel,
            // nearest first, is a candidate.
            let depth0 = layer_depth(texel, 0u);
            if depth0 <= SKY_DEPTH {
                continue;
            }
            occlusion += horizon_rise(p, n, sample_uv, depth0, &sin_h);
#ifdef MULTI_LAYER
            for (var k = 1u; k < settings.layer_count; k++) {
                let depth = load_layer(texel, k);
                if depth <= SKY_DEPTH {
                    // Nothing here, nor in the layers behind.
                    break;
                }
                occlusion += horizon_rise(p, n, sample_uv, depth, &sin_h);
            }
#endif
        }
    }

    if (settings.debug_flags & DEBUG_SAMPLE_REACH) != 0u {
        return reach_px / f32(size.x);
    }
    return pow(saturate(1.0 - settings.intensity * occlusion / f32(settings.directions)), settings.power);
}

// Every texel of the grid.
@compute @workgroup_size(8, 8, 1)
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
@compute @workgroup_size(64, 1, 1)
fn hbao_refine(
    @builtin(global_invocation_id) global_id: vec3<u32>,
    @builtin(num_workgroups) workgroups: vec3<u32>,
) {
    if (settings.debug_flags & DEBUG_REFINEMENT_MASK) != 0u {
        return;
    }
    let stride = workgroups.x * 64u;
    for (var i = global_id.x; i < refine_list.count; i += stride) {
        let packed = refine_list.pixels[i];
        let t = vec2<i32>(vec2<u32>(packed & 0xffffu, packed >> 16u));
        textureStore(ao_output, output_texel(t), vec4<f32>(ambient_occlusion(t)));
    }
}
