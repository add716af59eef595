// The `VisibilityBitmask` estimator: 32 angular sectors per slice, each sample marking
// the sectors its occupied interval hides (Therrien, Levesque & Gilet 2023).

#define_import_path bevy_multilayer_ssao::occlusion::bitmask

#import bevy_multilayer_ssao::common::{ViewRay, view_ray}
#import bevy_multilayer_ssao::occlusion::bindings::{view, settings}
#import bevy_multilayer_ssao::occlusion::kernel::{Kernel, HALF_PI, PI, sample_uv, unit_stride}
#import bevy_multilayer_ssao::occlusion::slices::{
    Slice, arc_integral, hemisphere_arc, nth_slice, slice_angle, slice_count, slice_step, slice_sums,
    visibility_of,
}
#import bevy_multilayer_ssao::occlusion::intervals::{next_interval, point_at_depth}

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

// Cosine-weighted visibility over the pixel's slices, each walked to both sides marking
// the sectors the samples' intervals hide (see `slice_sums`).
fn bitmask_visibility(kernel: Kernel, reach_px: ptr<function, f32>) -> f32 {
    let count = slice_count();
    var sums = vec2<f32>(0.0);
    for (var i = kernel.first_unit; i < count; i += unit_stride()) {
        let s = nth_slice(kernel, i, count);
        var mask = 0u;
        for (var side = 0; side < 2; side++) {
            for (var st = 0u; st < kernel.num_steps; st++) {
                var texel: vec2<i32>;
                if !slice_step(kernel, s, side, st, reach_px, &texel) {
                    continue;
                }
                let uv = sample_uv(texel);
                let ray = view_ray(view.view_from_clip, uv);
                var k = 0u;
                loop {
                    let interval = next_interval(texel, uv, &k);
                    if interval.x < 0.0 {
                        break;
                    }
                    mask |= interval_bits(kernel, s, ray, interval);
                }
            }
        }
        sums += slice_sums(s, hemisphere_arc(s) - occluded_arc(s, mask));
    }
    return visibility_of(kernel, sums);
}
