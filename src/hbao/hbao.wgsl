// Horizon-based ambient occlusion (Bavoil, Sainz & Dimitrov 2008) from one depth layer.
//
// For each of `directions` screen-space directions, rotated by a per-pixel angle, the pass
// walks up to `steps` texels outward and tracks the highest horizon elevation h seen within
// the world-space radius R. Each rise of the horizon adds W(r) · (sin h − sin h_prev), with
// W(r) = 1 − falloff · r² / R², starting from the tangent plane's elevation t plus the
// angle bias. AO = 1 − intensity · mean over directions, then ^power. This discretises
//     A = 1 − 1/(2π) ∫ ∫_{t(θ)}^{h(θ)} W(ω) cos φ dφ dθ,
// elevations being measured from the view plane toward the eye (view-space +z).
//
// The structure follows NVIDIA's SDK shader (HBAO_PS.hlsl): samples snapped to texel
// centres so xy and z agree, the radius projected to pixels from the view depth, and its
// step computation `numSteps = min(Ns, radius_px)`, `step = radius_px / (numSteps + 1)` so
// the farthest sample is not fully attenuated.

#import bevy_render::view::View
#import bevy_multilayer_ssao::common::{
    SsaoUniform, SKY_DEPTH, DEBUG_SAMPLE_REACH, view_position, view_ray, clip_w,
}

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<uniform> settings: SsaoUniform;
@group(0) @binding(2) var depth_texture: texture_depth_2d;
@group(0) @binding(3) var normal_texture: texture_2d<f32>;
#ifdef AO_FORMAT_R16FLOAT
@group(0) @binding(4) var ao_output: texture_storage_2d<r16float, write>;
#else
@group(0) @binding(4) var ao_output: texture_storage_2d<r32float, write>;
#endif

const TAU: f32 = 6.283185307179586;

// Interleaved gradient noise (Jimenez 2014): a per-pixel value in [0, 1) whose 3×3
// neighbourhoods are well spread, so the blur removes the pattern.
fn interleaved_gradient_noise(pixel: vec2<f32>) -> f32 {
    return fract(52.9829189 * fract(dot(pixel, vec2<f32>(0.06711056, 0.00583715))));
}

// View-space normal of the pixel at `target_pixel`, turned to face the viewer.
fn view_normal(target_pixel: vec2<i32>, toward_eye: vec3<f32>) -> vec3<f32> {
    // The normal prepass stores world-space normals as n · 0.5 + 0.5.
    let world_normal = textureLoad(normal_texture, target_pixel, 0).xyz * 2.0 - 1.0;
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

// Writes "nothing occludes": AO 1, or a reach of 0 in the sample reach debug view.
fn store_unoccluded(target_pixel: vec2<i32>) {
    let reach_view = (settings.debug_flags & DEBUG_SAMPLE_REACH) != 0u;
    textureStore(ao_output, target_pixel, vec4<f32>(select(1.0, 0.0, reach_view)));
}

@compute @workgroup_size(8, 8, 1)
fn hbao(@builtin(global_invocation_id) global_id: vec3<u32>) {
    let size = settings.size;
    if any(global_id.xy >= size) {
        return;
    }
    // `pixel` is local to the viewport; textures are addressed at `origin + pixel`.
    let pixel = vec2<i32>(global_id.xy);
    let origin = vec2<i32>(settings.origin);
    let depth = textureLoad(depth_texture, origin + pixel, 0);
    if depth <= SKY_DEPTH {
        store_unoccluded(origin + pixel);
        return;
    }

    let inv_size = 1.0 / vec2<f32>(size);
    let pixel_center = vec2<f32>(pixel) + 0.5;
    let p = view_position(view.view_from_clip, pixel_center * inv_size, depth);
    let toward_eye = -normalize(view_ray(view.view_from_clip, pixel_center * inv_size).direction);
    let n = view_normal(origin + pixel, toward_eye);

    // Project the world radius to pixels at this depth.
    let w = max(clip_w(view.clip_from_view, p), 1e-30);
    // A kernel wider than the viewport's diagonal would put its samples off screen (and,
    // for huge radii, overflow the integer texel coordinates): spread them over the
    // viewport instead. W(r) still uses the world-space distance.
    let diagonal_px = length(vec2<f32>(size));
    let radius_px = min(settings.radius * settings.pixels_per_unit / w, diagonal_px);
    if !(min(radius_px, settings.max_footprint_px) >= 1.0) {
        // The kernel (or its clamp) covers less than a pixel, or the projection
        // degenerated: no neighbour can be sampled, so nothing occludes.
        store_unoccluded(origin + pixel);
        return;
    }

    let rotation = interleaved_gradient_noise(pixel_center);
    let jitter = interleaved_gradient_noise(pixel_center + vec2<f32>(47.0, 17.0));
    let dither = interleaved_gradient_noise(pixel_center + vec2<f32>(23.0, 71.0));

    // The HBAO SDK's step computation. Avoid oversampling when the kernel spans fewer
    // pixels than `steps`; divide by steps + 1 so the farthest sample keeps some weight.
    var num_steps = u32(min(f32(settings.steps), radius_px));
    var step_px = radius_px / f32(num_steps + 1u);
    // Footprint clamping (Bavoil & Sainz 2009, as in the SDK's ComputeSteps): where the
    // steps would reach past the clamp, take only as many as fit, dithered per pixel so
    // the count changes without bands, spread over the clamped radius.
    let steps_within_clamp = settings.max_footprint_px / step_px;
    if steps_within_clamp < f32(num_steps) {
        num_steps = max(u32(floor(steps_within_clamp + dither)), 1u);
        step_px = settings.max_footprint_px / f32(num_steps + 1u);
    }
    let radius_squared = settings.radius * settings.radius;

    var occlusion = 0.0;
    // The farthest sample taken, in pixels (for the sample reach debug view).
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
            let texel = vec2<i32>(floor(pixel_center + dir * offset_px));
            if any(texel < vec2<i32>(0)) || any(texel >= vec2<i32>(size)) || all(texel == pixel) {
                continue;
            }
            reach_px = max(reach_px, length(vec2<f32>(texel) + 0.5 - pixel_center));
            let sample_depth = textureLoad(depth_texture, origin + texel, 0);
            if sample_depth <= SKY_DEPTH {
                continue;
            }
            let s_pos = view_position(
                view.view_from_clip, (vec2<f32>(texel) + 0.5) * inv_size, sample_depth
            );
            let v = s_pos - p;
            let dist_squared = dot(v, v);
            if dist_squared >= radius_squared || dist_squared <= 0.0 {
                continue;
            }
            let inv_dist = inverseSqrt(dist_squared);
            let sin_s = v.z * inv_dist;
            // Snapping to texel centres moves a sample off the slice by up to half a
            // texel, onto directions where the tangent plane has another elevation; a
            // sample must also clear the tangent plane itself by the bias, or a tilted
            // plane would occlude itself where the kernel spans few pixels.
            let above_tangent_plane = dot(n, v) * inv_dist > settings.sin_angle_bias;
            if sin_s > sin_h && above_tangent_plane {
                let weight = 1.0 - settings.falloff * dist_squared * settings.inv_radius_squared;
                occlusion += weight * (sin_s - sin_h);
                sin_h = sin_s;
            }
        }
    }

    var ao = pow(saturate(1.0 - settings.intensity * occlusion / f32(settings.directions)), settings.power);
    if (settings.debug_flags & DEBUG_SAMPLE_REACH) != 0u {
        ao = reach_px / f32(size.x);
    }
    textureStore(ao_output, origin + pixel, vec4<f32>(ao));
}
