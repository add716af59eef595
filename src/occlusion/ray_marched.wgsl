#define_import_path bevy_multilayer_ssao::occlusion::ray_marched

#import bevy_multilayer_ssao::common::clip_w
#import bevy_multilayer_ssao::occlusion::bindings::{view, settings, GRID_SCALE, grid_size, border_texels}
#import bevy_multilayer_ssao::occlusion::kernel::{
    Kernel, TAU, sample_uv, unit_stride, unit_weight,
}
#import bevy_multilayer_ssao::occlusion::intervals::next_interval

// The `RayMarched` estimator: `directions` cosine-distributed rays around the normal, each marched out
// to R (or as far as the viewport's diagonal reaches on screen) in `steps` points; a ray is blocked at the first point inside an occupied interval
// of a layer at the texel it projects to. Points closer than one texel's footprint to
// the front of an interval do not count, so a surface never blocks the rays leaving it
// where the texel grid misplaces it by up to half a texel.
fn ray_marched_visibility(kernel: Kernel, reach_px: ptr<function, f32>) -> f32 {
    // A basis around the normal, crossed with whichever of x and y is farther from it: with
    // the switch at |n.x| = 0.7 ≈ 1/√2 the cross product is never shorter than about 0.7.
    let helper = select(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), abs(kernel.n.x) > 0.7);
    let b1 = normalize(cross(kernel.n, helper));
    let b2 = cross(kernel.n, b1);
    let size = vec2<f32>(settings.size);
    let grid = vec2<i32>(grid_size());
    let border = border_texels();
    var blocked = 0u;
    for (var i = kernel.first_unit; i < settings.directions; i += unit_stride()) {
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
    return 1.0 - f32(blocked) * unit_weight(settings.directions);
}
