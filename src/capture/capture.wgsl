// Copies the final ambient occlusion of a camera's viewport into an `R32Float` image the
// app can read back.

@group(0) @binding(0) var ao_texture: texture_2d<f32>;
@group(0) @binding(1) var capture: texture_storage_2d<r32float, write>;
// Where the viewport's top-left pixel is in `ao_texture` (xy; zw unused padding, filling
// the 16-byte uniform buffer the Rust side creates and binds).
@group(0) @binding(2) var<uniform> origin: vec4<u32>;

// WORKGROUP_SIZE × WORKGROUP_SIZE, the shader def from `src/compute.rs`, which sizes the dispatch.
@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn capture_ao(@builtin(global_invocation_id) global_id: vec3<u32>) {
    let available = textureDimensions(ao_texture) - min(origin.xy, textureDimensions(ao_texture));
    let size = min(available, textureDimensions(capture));
    if any(global_id.xy >= size) {
        return;
    }
    let pixel = vec2<i32>(global_id.xy);
    textureStore(capture, pixel, textureLoad(ao_texture, vec2<i32>(origin.xy) + pixel, 0));
}
