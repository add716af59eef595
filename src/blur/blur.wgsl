// Depth-aware separable blur of the ambient occlusion (one axis per dispatch).
//
// A cross-bilateral filter as in the HBAO SDK and HBAO+ (Blur_Common.hlsl): a tap at
// distance r with view depth z gets the weight
//     exp2(−r² / (2σ²) − (Δz / z_centre · sharpness)²),   σ = (radius + 1) / 2,
// so occlusion does not bleed across depth edges. The depth difference is relative to the
// centre's depth, which keeps one sharpness right for every scene scale.

#import bevy_render::view::View
#import bevy_multilayer_ssao::common::{AoSettings, SKY_DEPTH, view_depth}

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<uniform> settings: AoSettings;
@group(0) @binding(2) var depth_texture: texture_depth_2d;
@group(0) @binding(3) var ao_input: texture_2d<f32>;
#ifdef AO_FORMAT_R16FLOAT
@group(0) @binding(4) var ao_output: texture_storage_2d<r16float, write>;
#else
@group(0) @binding(4) var ao_output: texture_storage_2d<r32float, write>;
#endif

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
    for (var r = 1; r <= settings.blur_radius; r++) {
        let spatial = f32(r * r) * settings.blur_inv_two_sigma_squared;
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
