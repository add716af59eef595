// Replaces the tonemapped image with the final ambient occlusion as grey levels
// (white = unoccluded) inside the camera's viewport, and copies the image through outside
// it. The AO is written so that it is displayed as itself on an sRGB target.

#import bevy_core_pipeline::fullscreen_vertex_shader::FullscreenVertexOutput
#import bevy_multilayer_ssao::common::{AoSettings, srgb_to_linear}

@group(0) @binding(0) var<uniform> settings: AoSettings;
// Addressed in render target pixels, like the fragment position.
@group(0) @binding(1) var ao_texture: texture_2d<f32>;
@group(0) @binding(2) var source: texture_2d<f32>;

@fragment
fn fragment(in: FullscreenVertexOutput) -> @location(0) vec4<f32> {
    let pixel = vec2<u32>(in.position.xy);
    if any(pixel < settings.origin) || any(pixel >= settings.origin + settings.size) {
        return textureLoad(source, vec2<i32>(pixel), 0);
    }
    let ao = srgb_to_linear(saturate(textureLoad(ao_texture, vec2<i32>(pixel), 0).r));
    return vec4<f32>(ao, ao, ao, 1.0);
}
