// The half-resolution grid: for each 2×2 block of the viewport, the device depth and the
// normal-prepass value of its top-left pixel. One sample, never an average: an average of
// depths across an edge is a surface that does not exist.

#import bevy_multilayer_ssao::common::AoSettings
#import bevy_multilayer_ssao::texel_reads::count_texel_reads

@group(0) @binding(0) var<uniform> settings: AoSettings;
@group(0) @binding(1) var depth_texture: texture_depth_2d;
@group(0) @binding(2) var normal_texture: texture_2d<f32>;
// r32float holds the Depth32Float value bit for bit; rgba16float's 11-bit significand is
// enough to keep every level of the 10-bit (Rgb10a2Unorm) normal prepass apart.
@group(0) @binding(3) var half_depth: texture_storage_2d<r32float, write>;
@group(0) @binding(4) var half_normal: texture_storage_2d<rgba16float, write>;

// WORKGROUP_SIZE × WORKGROUP_SIZE, the shader def from `src/compute.rs`, which sizes the dispatch.
@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn downsample(@builtin(global_invocation_id) global_id: vec3<u32>) {
    if any(global_id.xy >= settings.half_size) {
        return;
    }
    let t = vec2<i32>(global_id.xy);
    // Inside the viewport for odd sizes too: ceil(size / 2) texels start at 2t ≤ size − 1.
    let pixel = vec2<i32>(settings.origin) + 2 * t;
    count_texel_reads(1u);
    textureStore(half_depth, t, vec4<f32>(textureLoad(depth_texture, pixel, 0)));
    textureStore(half_normal, t, textureLoad(normal_texture, pixel, 0));
}

// The depth layers on the half-resolution grid, border included: half-resolution layer
// texel t is layer pixel 2t (the border is even, so grid texel t − border / 2 keeps its
// top-left pixel, as above). With LAYER_FACING a back face's depth is stored negated:
// the sign is exact, and depths are never negative.
@group(0) @binding(1) var layer_textures: texture_depth_2d_array;
@group(0) @binding(2) var half_layers: texture_storage_2d_array<r32float, write>;
#ifdef LAYER_FACING
@group(0) @binding(3) var layer_facing: texture_2d_array<u32>;
#endif

// As above.
@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn downsample_layers(@builtin(global_invocation_id) global_id: vec3<u32>) {
    if any(global_id.xy >= settings.half_size + settings.border) {
        return;
    }
    let t = vec2<i32>(global_id.xy);
    for (var k = 0u; k < settings.layer_count; k++) {
        count_texel_reads(1u);
        var depth = textureLoad(layer_textures, 2 * t, k, 0);
#ifdef LAYER_FACING
        if textureLoad(layer_facing, 2 * t, k, 0).r == 0u {
            depth = -depth;
        }
#endif
        textureStore(half_layers, t, k, vec4<f32>(depth));
    }
}
