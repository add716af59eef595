// Copies the final ambient occlusion into an `R32Float` image the app can read back.

@group(0) @binding(0) var ao_texture: texture_2d<f32>;
@group(0) @binding(1) var capture: texture_storage_2d<r32float, write>;

@compute @workgroup_size(8, 8, 1)
fn capture_ao(@builtin(global_invocation_id) global_id: vec3<u32>) {
    let size = min(textureDimensions(ao_texture), textureDimensions(capture));
    if any(global_id.xy >= size) {
        return;
    }
    let pixel = vec2<i32>(global_id.xy);
    textureStore(capture, pixel, textureLoad(ao_texture, pixel, 0));
}
