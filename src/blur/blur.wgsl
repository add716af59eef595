// Depth-aware separable blur of the ambient occlusion (one axis per dispatch).
//
// A cross-bilateral filter as in the HBAO SDK and HBAO+ (Blur_Common.hlsl): a tap at
// distance r with view depth z gets the weight
//     exp2(−r² / (2σ²) − (Δz / z_centre · sharpness)²),   σ = (radius + 1) / 2,
// so occlusion does not bleed across depth edges. The depth difference is relative to the
// centre's depth, which keeps one sharpness right for every scene scale.

#import bevy_render::view::View
#import bevy_multilayer_ssao::common::{AoSettings, SKY_DEPTH, history_frames, view_depth}
#import bevy_multilayer_ssao::texel_reads::count_texel_reads

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<uniform> settings: AoSettings;
@group(0) @binding(2) var depth_texture: texture_depth_2d;
@group(0) @binding(3) var ao_input: texture_2d<f32>;
#ifdef AO_FORMAT_R16FLOAT
@group(0) @binding(4) var ao_output: texture_storage_2d<r16float, write>;
#else
@group(0) @binding(4) var ao_output: texture_storage_2d<r32float, write>;
#endif
#ifdef BLUR_FOLLOWS_HISTORY
// The temporal stage's history of this frame, one texel per viewport pixel.
@group(0) @binding(5) var history: texture_2d<u32>;
#endif

// 1 / (2σ²) of the pixel's spatial Gaussian. A pixel whose history averages n frames of a
// `SampleSpread` cycle of c frames holds n / c frames' worth of the whole sample set, whose
// noise has c / n of one frame's variance; a Gaussian of σ averages about 2πσ² pixels'
// worth of it. So σ √(c / n) (never wider than σ) keeps the pixel as smooth as one frame
// of the whole set under the full σ, and a long history, whose noise is gone, keeps its
// creases (at 16 cycles a neighbour keeps 0.4 of the centre's weight, at 64 0.03, for the
// default σ).
fn inv_two_sigma_squared(pixel: vec2<i32>) -> f32 {
#ifdef BLUR_FOLLOWS_HISTORY
    let frames = history_frames(textureLoad(history, pixel, 0));
    let cycles = f32(frames) / f32(max(settings.spread_cycle, 1u));
    return settings.blur_inv_two_sigma_squared * max(cycles, 1.0);
#else
    return settings.blur_inv_two_sigma_squared;
#endif
}

// Taps on each side of the centre: the configured radius, scaled as σ is narrowed
// (`spatial_scale` is the pixel's 1 / (2σ²)), so that the narrowed kernel is the
// configured one scaled down (it ends as many of its σ out) and a converged pixel reads
// fewer texels; at least one.
fn tap_radius(spatial_scale: f32) -> i32 {
#ifdef BLUR_FOLLOWS_HISTORY
    let narrowing = sqrt(settings.blur_inv_two_sigma_squared / spatial_scale);
    return min(max(i32(ceil(f32(settings.blur_radius) * narrowing)), 1), settings.blur_radius);
#else
    return settings.blur_radius;
#endif
}

// The AO texture Bevy's PBR reads is addressed in render target pixels (viewport origin +
// local pixel), the intermediate texture in local pixels: the horizontal pass reads the
// former and writes the latter, the vertical pass the reverse.
#ifdef BLUR_HORIZONTAL
const AXIS: vec2<i32> = vec2<i32>(1, 0);
fn input_texel(pixel: vec2<i32>) -> vec2<i32> { return vec2<i32>(settings.origin) + pixel; }
fn output_texel(pixel: vec2<i32>) -> vec2<i32> { return pixel; }
#else
const AXIS: vec2<i32> = vec2<i32>(0, 1);
fn input_texel(pixel: vec2<i32>) -> vec2<i32> { return pixel; }
fn output_texel(pixel: vec2<i32>) -> vec2<i32> { return vec2<i32>(settings.origin) + pixel; }
#endif

// View depth of a viewport pixel; −1 (a depth no surface in front of the eye has) marks
// sky, which the `z <= 0` tests below skip.
fn linear_depth(pixel: vec2<i32>, inv_size: vec2<f32>) -> f32 {
    count_texel_reads(1u);
    let depth = textureLoad(depth_texture, vec2<i32>(settings.origin) + pixel, 0);
    if depth <= SKY_DEPTH {
        return -1.0;
    }
    return view_depth(view.view_from_clip, (vec2<f32>(pixel) + 0.5) * inv_size, depth);
}

// WORKGROUP_SIZE × WORKGROUP_SIZE, the shader def from `src/compute.rs`, which sizes the dispatch.
@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn blur(@builtin(global_invocation_id) global_id: vec3<u32>) {
    let size = vec2<i32>(settings.size);
    let pixel = vec2<i32>(global_id.xy);
    if any(pixel >= size) {
        return;
    }
    let inv_size = 1.0 / vec2<f32>(settings.size);
    let center_ao = textureLoad(ao_input, input_texel(pixel), 0).r;
    let center_z = linear_depth(pixel, inv_size);
    if center_z <= 0.0 {
        // Sky, or a surface behind the eye: nothing to blur with.
        textureStore(ao_output, output_texel(pixel), vec4<f32>(center_ao));
        return;
    }

    var total = center_ao;
    var total_weight = 1.0;
    let relative_sharpness = settings.blur_sharpness / center_z;
    let spatial_scale = inv_two_sigma_squared(pixel);
    let taps = tap_radius(spatial_scale);
    for (var r = 1; r <= taps; r++) {
        let spatial = f32(r * r) * spatial_scale;
        for (var side = -1; side <= 1; side += 2) {
            let tap = pixel + AXIS * (r * side);
            if any(tap < vec2<i32>(0)) || any(tap >= size) {
                continue;
            }
            let z = linear_depth(tap, inv_size);
            if z <= 0.0 {
                continue;
            }
            let dz = (z - center_z) * relative_sharpness;
            // exp2 as in HBAO+'s blur, so the Gaussian's actual σ is σ / √ln 2 ≈ 1.2 σ.
            let weight = exp2(-spatial - dz * dz);
            total += weight * textureLoad(ao_input, input_texel(tap), 0).r;
            total_weight += weight;
        }
    }
    textureStore(ao_output, output_texel(pixel), vec4<f32>(saturate(total / total_weight)));
}
