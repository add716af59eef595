// The `CosineHorizon` estimator: each slice's horizons, the occluded arcs weighted by the
// cosine to the normal projected onto the slice (Jimenez et al. 2016, GTAO).

#define_import_path bevy_multilayer_ssao::occlusion::cosine_horizon

#import bevy_multilayer_ssao::common::{SKY_DEPTH, view_position}
#import bevy_multilayer_ssao::occlusion::bindings::{view, settings, layer_depth}
#import bevy_multilayer_ssao::occlusion::kernel::{
    Kernel, HALF_PI, sample_uv, settings_angle_bias, unit_stride,
}
#import bevy_multilayer_ssao::occlusion::slices::{
    Slice, arc_integral, hemisphere_arc, nth_slice, slice_count, slice_step, slice_sums,
    visibility_of,
}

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

// Cosine-weighted visibility over the pixel's slices, each walked to both sides up to its
// horizons (see `slice_sums`).
fn cosine_horizon_visibility(kernel: Kernel, reach_px: ptr<function, f32>) -> f32 {
    let count = slice_count();
    var sums = vec2<f32>(0.0);
    for (var i = kernel.first_unit; i < count; i += unit_stride()) {
        let s = nth_slice(kernel, i, count);
        let lowest = s.gamma - HALF_PI;
        let highest = s.gamma + HALF_PI;
        // Side +: angles up to γ + π/2 − bias; side −: down to γ − π/2 + bias.
        let low_plus = cos(highest - settings_angle_bias());
        let low_minus = cos(lowest + settings_angle_bias());
        var cos_plus = low_plus;
        var cos_minus = low_minus;
        for (var side = 0; side < 2; side++) {
            for (var st = 0u; st < kernel.num_steps; st++) {
                var texel: vec2<i32>;
                if !slice_step(kernel, s, side, st, reach_px, &texel) {
                    continue;
                }
                let uv = sample_uv(texel);
                // The first layer only (with the border): see `OcclusionEstimator::CosineHorizon`.
                let depth = layer_depth(texel, 0u);
                if depth <= SKY_DEPTH {
                    continue;
                }
                let low = select(low_plus, low_minus, side == 1);
                let cosine = horizon_cosine(kernel, s, uv, depth, low);
                if side == 0 {
                    cos_plus = max(cos_plus, cosine);
                } else {
                    cos_minus = max(cos_minus, cosine);
                }
            }
        }
        var arc = hemisphere_arc(s);
        // Occluded: from each side's horizon down to where its search began, the bias
        // above the tangent plane (the bias band itself counts as visible, as in HBAO).
        let top = highest - settings_angle_bias();
        let bottom = lowest + settings_angle_bias();
        let h_plus = min(acos(clamp(cos_plus, -1.0, 1.0)), top);
        let h_minus = max(-acos(clamp(cos_minus, -1.0, 1.0)), bottom);
        arc -= arc_integral(top, s.gamma) - arc_integral(h_plus, s.gamma);
        arc -= arc_integral(h_minus, s.gamma) - arc_integral(bottom, s.gamma);
        sums += slice_sums(s, arc);
    }
    return visibility_of(kernel, sums);
}
