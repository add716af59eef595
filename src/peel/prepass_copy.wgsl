// Layer 0 inside the viewport becomes the prepass depth itself, so the first layer is
// exactly what single-layer AO sees (alpha masks and face culling included) and the
// layers behind it are peeled from it. Drawn over the layer's inner rectangle, after the
// peel has filled the border.

#import bevy_core_pipeline::fullscreen_vertex_shader::FullscreenVertexOutput
#import bevy_multilayer_ssao::common::AoSettings

@group(0) @binding(0) var<uniform> settings: AoSettings;
@group(0) @binding(1) var prepass_depth: texture_depth_2d;

@fragment
fn copy_prepass_depth(in: FullscreenVertexOutput) -> @builtin(frag_depth) f32 {
    // Layer pixel l is viewport pixel l − border, render target pixel origin + that.
    let layer_pixel = vec2<i32>(in.position.xy);
    let pixel = layer_pixel - i32(settings.border) + vec2<i32>(settings.origin);
    return textureLoad(prepass_depth, pixel, 0);
}
