// Replaces the tonemapped image with the final ambient occlusion as grey levels
// (white = unoccluded). The value is written so that it is displayed as itself on an sRGB
// target.

#import bevy_core_pipeline::fullscreen_vertex_shader::FullscreenVertexOutput
#import bevy_multilayer_ssao::common::srgb_to_linear

@group(0) @binding(0) var ao_texture: texture_2d<f32>;

@fragment
fn fragment(in: FullscreenVertexOutput) -> @location(0) vec4<f32> {
    let size = vec2<f32>(textureDimensions(ao_texture));
    let pixel = vec2<i32>(clamp(in.uv * size, vec2<f32>(0.0), size - 1.0));
    let ao = srgb_to_linear(saturate(textureLoad(ao_texture, pixel, 0).r));
    return vec4<f32>(ao, ao, ao, 1.0);
}
