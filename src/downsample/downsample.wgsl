// The half-resolution grid: for each 2×2 block of the viewport, the device depth and the
// normal-prepass value of its top-left pixel. One sample, never an average: an average of
// depths across an edge is a surface that does not exist.

#import bevy_multilayer_ssao::common::SsaoUniform

@group(0) @binding(0) var<uniform> settings: SsaoUniform;
@group(0) @binding(1) var depth_texture: texture_depth_2d;
@group(0) @binding(2) var normal_texture: texture_2d<f32>;
@group(0) @binding(3) var half_depth: texture_storage_2d<r32float, write>;
@group(0) @binding(4) var half_normal: texture_storage_2d<rgba16float, write>;

@compute @workgroup_size(8, 8, 1)
fn downsample(@builtin(global_invocation_id) global_id: vec3<u32>) {
    if any(global_id.xy >= settings.half_size) {
        return;
    }
    let t = vec2<i32>(global_id.xy);
    // Inside the viewport for odd sizes too: ceil(size / 2) texels start at 2t ≤ size − 1.
    let pixel = vec2<i32>(settings.origin) + 2 * t;
    textureStore(half_depth, t, vec4<f32>(textureLoad(depth_texture, pixel, 0)));
    textureStore(half_normal, t, textureLoad(normal_texture, pixel, 0));
}
