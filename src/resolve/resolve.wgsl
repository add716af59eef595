// One sample per pixel of a multisampled prepass, for the AO stages, which read
// single-sample depth and normals. Of a pixel's samples it keeps the nearest to the
// camera (the largest reverse-Z depth), and that sample's normal and motion vector:
// the three always come from one surface, so an edge pixel gets the foreground's AO
// and never that of a point between foreground and background, which no surface has.

#import bevy_core_pipeline::fullscreen_vertex_shader::FullscreenVertexOutput

@group(0) @binding(0) var prepass_depth: texture_depth_multisampled_2d;
@group(0) @binding(1) var prepass_normal: texture_multisampled_2d<f32>;
#ifdef MOTION_VECTORS
@group(0) @binding(2) var prepass_motion: texture_multisampled_2d<f32>;
#endif

struct Resolved {
    @builtin(frag_depth) depth: f32,
    @location(0) normal: vec4<f32>,
#ifdef MOTION_VECTORS
    @location(1) motion: vec2<f32>,
#endif
}

@fragment
fn resolve_prepass(in: FullscreenVertexOutput) -> Resolved {
    let pixel = vec2<i32>(in.position.xy);
    // The first sample wins a tie, so a pixel inside one surface keeps sample 0.
    var nearest = 0u;
    var depth = textureLoad(prepass_depth, pixel, 0);
    for (var sample = 1u; sample < #{SAMPLE_COUNT}u; sample += 1u) {
        let sample_depth = textureLoad(prepass_depth, pixel, sample);
        if sample_depth > depth {
            depth = sample_depth;
            nearest = sample;
        }
    }
    var out: Resolved;
    out.depth = depth;
    out.normal = textureLoad(prepass_normal, pixel, nearest);
#ifdef MOTION_VECTORS
    out.motion = textureLoad(prepass_motion, pixel, nearest).xy;
#endif
    return out;
}
