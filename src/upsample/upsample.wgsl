// Joint-bilateral upsampling (Kopf et al. 2007) of the half-resolution AO to every pixel
// of the viewport, guided by the full-resolution depth and normals; with DUAL, also the
// classification of dual resolution: a pixel whose window of half-resolution AO spans more
// than the threshold goes on the refine list, for the occlusion stage to recompute.

#import bevy_render::view::View
#import bevy_multilayer_ssao::common::{
    AoSettings, SKY_DEPTH, DEBUG_REFINEMENT_MASK, REFINE_MAX_WORKGROUPS, view_depth,
}
#import bevy_multilayer_ssao::texel_reads::count_texel_reads

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<uniform> settings: AoSettings;
@group(0) @binding(2) var depth_texture: texture_depth_2d;
@group(0) @binding(3) var normal_texture: texture_2d<f32>;
@group(0) @binding(4) var half_depth: texture_2d<f32>;
@group(0) @binding(5) var half_normal: texture_2d<f32>;
@group(0) @binding(6) var half_ao: texture_2d<f32>;
#ifdef AO_FORMAT_R16FLOAT
@group(0) @binding(7) var ao_output: texture_storage_2d<r16float, write>;
#else
@group(0) @binding(7) var ao_output: texture_storage_2d<r32float, write>;
#endif

#ifdef DUAL
struct RefineList {
    dispatch_x: atomic<u32>,
    dispatch_y: u32,
    dispatch_z: u32,
    count: atomic<u32>,
    pixels: array<u32>,
}
@group(0) @binding(8) var<storage, read_write> refine_list: RefineList;
// Workgroup size of the AO stage's refine entry point (`refine`): the shader def
// from `src/compute.rs`, which both get.
const REFINE_WORKGROUP: u32 = #{REFINE_WORKGROUP_SIZE}u;
#endif

// The normal prepass stores n · 0.5 + 0.5. The 1e-8 floor on |n|² (|n| = 1e-4, the guard
// of `view_normal` in occlusion/kernel.wgsl) keeps inverseSqrt finite; 10-bit normals never get there.
fn decode_normal(encoded: vec4<f32>) -> vec3<f32> {
    let n = encoded.xyz * 2.0 - 1.0;
    return n * inverseSqrt(max(dot(n, n), 1e-8));
}

// WORKGROUP_SIZE × WORKGROUP_SIZE, the shader def from `src/compute.rs`, which sizes the dispatch.
@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn upsample(@builtin(global_invocation_id) global_id: vec3<u32>) {
    let size = settings.size;
    if any(global_id.xy >= size) {
        return;
    }
    let pixel = vec2<i32>(global_id.xy);
    let target_pixel = vec2<i32>(settings.origin) + pixel;
    let inv_size = 1.0 / vec2<f32>(size);
    let grid = vec2<i32>(settings.half_size);

    // Texel t stands for pixel 2t, so pixel p lies at p / 2 in texel units: between
    // `base` and `base + 1` on each axis where p is odd.
    let base = pixel / 2;
    let frac = vec2<f32>(pixel % 2) * 0.5;

#ifdef DUAL
    // The range of the half-resolution AO in the window around `base`, starting from the
    // empty range (AO lies in [0, 1]).
    var lo = 1.0;
    var hi = 0.0;
    let r = settings.refine_window_radius;
    for (var y = -r; y <= r; y++) {
        for (var x = -r; x <= r; x++) {
            let t = clamp(base + vec2<i32>(x, y), vec2<i32>(0), grid - 1);
            let a = textureLoad(half_ao, t, 0).r;
            lo = min(lo, a);
            hi = max(hi, a);
        }
    }
    let refine = settings.refine_threshold <= 0.0
        || (settings.refine_threshold < 1.0 && hi - lo > settings.refine_threshold);
    if refine {
        let index = atomicAdd(&refine_list.count, 1u);
        // 16 bits per coordinate (see `RefineList` in occlusion/bindings.wgsl, which unpacks it).
        refine_list.pixels[index] = u32(pixel.x) | (u32(pixel.y) << 16u);
        // One more workgroup per REFINE_WORKGROUP pixels, up to the cap, past which the
        // refine entry point strides over the rest.
        if index % REFINE_WORKGROUP == 0u && index / REFINE_WORKGROUP < REFINE_MAX_WORKGROUPS {
            atomicAdd(&refine_list.dispatch_x, 1u);
        }
    }
    if (settings.debug_flags & DEBUG_REFINEMENT_MASK) != 0u {
        textureStore(ao_output, target_pixel, vec4<f32>(select(1.0, 0.0, refine)));
        return;
    }
#else
    if (settings.debug_flags & DEBUG_REFINEMENT_MASK) != 0u {
        textureStore(ao_output, target_pixel, vec4<f32>(1.0));
        return;
    }
#endif

    count_texel_reads(1u);
    let depth = textureLoad(depth_texture, target_pixel, 0);
    if depth <= SKY_DEPTH {
        textureStore(ao_output, target_pixel, vec4<f32>(1.0));
        return;
    }
    let uv = (vec2<f32>(pixel) + 0.5) * inv_size;
    let z = view_depth(view.view_from_clip, uv, depth);
    let n = decode_normal(textureLoad(normal_texture, target_pixel, 0));
    // The blur's depth weight, reused. 1e-30: a positive floor near f32's smallest normal
    // (1.2e-38) that no real view depth reaches, so the division cannot go infinite.
    let relative_sharpness = settings.blur_sharpness / max(z, 1e-30);

    var total = 0.0;
    var total_weight = 0.0;
    // The candidate of nearest depth, should every weight vanish.
    var nearest_ao = 1.0;
    // ≈ f32's largest value (3.40282e38): any candidate is nearer.
    var nearest_dz = 3.4e38;
    for (var j = 0; j < 2; j++) {
        for (var i = 0; i < 2; i++) {
            let t = min(base + vec2<i32>(i, j), grid - 1);
            count_texel_reads(1u);
            let t_depth = textureLoad(half_depth, t, 0).r;
            if t_depth <= SKY_DEPTH {
                continue;
            }
            let t_uv = (vec2<f32>(2 * t) + 0.5) * inv_size;
            let dz = abs(view_depth(view.view_from_clip, t_uv, t_depth) - z);
            let ao = textureLoad(half_ao, t, 0).r;
            if dz < nearest_dz {
                nearest_dz = dz;
                nearest_ao = ao;
            }
            // Bilinear weight (a texel the pixel does not lie toward still counts a
            // little, so edges can borrow from it), depth and normal similarity.
            let bx = select(1.0 - frac.x, frac.x, i == 1);
            let by = select(1.0 - frac.y, frac.y, j == 1);
            // The 1e-3 floor is a tuning choice: small beside the 0.25 to 1 of the texels
            // the pixel lies toward.
            let bilinear = max(bx * by, 1e-3);
            let d = dz * relative_sharpness;
            let t_n = decode_normal(textureLoad(half_normal, t, 0));
            // cos⁸ of the angle between the normals (0.5 at about 23°, 0 from 90°); the
            // exponent 8 is a tuning choice.
            let normal_weight = pow(max(dot(n, t_n), 0.0), 8.0);
            let weight = bilinear * exp2(-d * d) * normal_weight;
            total += weight * ao;
            total_weight += weight;
        }
    }
    // A total weight below 1e-6 (a tuning choice, which also rules out 0 / 0) means every
    // candidate was rejected: take the nearest-depth one instead.
    let ao = select(nearest_ao, total / total_weight, total_weight > 1e-6);
    textureStore(ao_output, target_pixel, vec4<f32>(saturate(ao)));
}
