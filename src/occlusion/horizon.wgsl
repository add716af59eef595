// The `Horizon` estimator: HBAO's horizons (Bavoil, Sainz & Dimitrov 2008).

#define_import_path bevy_multilayer_ssao::occlusion::horizon

#import bevy_multilayer_ssao::common::{SKY_DEPTH, view_position}
#import bevy_multilayer_ssao::occlusion::bindings::{view, settings, layer_count, layer_depth}
#import bevy_multilayer_ssao::occlusion::kernel::{
    Kernel, TAU, tangent_sine, step_texel, sample_uv, unit_stride, unit_weight,
}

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
    for (var d = kernel.first_unit; d < settings.directions; d += unit_stride()) {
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
    return occlusion * unit_weight(settings.directions);
}
