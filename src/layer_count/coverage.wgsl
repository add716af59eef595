// Counts, per depth layer, the viewport pixels where the layer holds a surface, for the
// automatic layer count (`coverage.rs`). A layer is empty wherever the one before it is
// (each is found behind the previous), so a pixel's count stops at its first empty layer.

#import bevy_multilayer_ssao::common::{AoSettings, SKY_DEPTH}
#import bevy_multilayer_ssao::texel_reads::count_texel_reads

@group(0) @binding(0) var<uniform> settings: AoSettings;
@group(0) @binding(1) var layers: texture_depth_2d_array;
// One count per layer, up to the most layers a camera can have (8, `MAX_LAYERS` in
// coverage.rs); cleared before the pass.
@group(0) @binding(2) var<storage, read_write> counts: array<atomic<u32>, 8>;

// The workgroup's counts, added to `counts` once per workgroup rather than once per pixel.
var<workgroup> workgroup_counts: array<atomic<u32>, 8>;

// WORKGROUP_SIZE × WORKGROUP_SIZE, the shader def from `src/compute.rs`, which sizes the dispatch.
@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn count_layers(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) index: u32,
) {
    if index < 8u {
        atomicStore(&workgroup_counts[index], 0u);
    }
    workgroupBarrier();
    if all(id.xy < settings.size) {
        // Viewport pixel p is layer pixel p + border.
        let texel = vec2<i32>(id.xy) + i32(settings.border);
        let count = min(textureNumLayers(layers), 8u);
        for (var k = 0u; k < count; k++) {
            count_texel_reads(1u);
            if textureLoad(layers, texel, k, 0) <= SKY_DEPTH {
                break;
            }
            atomicAdd(&workgroup_counts[k], 1u);
        }
    }
    workgroupBarrier();
    if index < 8u {
        let count = atomicLoad(&workgroup_counts[index]);
        if count > 0u {
            atomicAdd(&counts[index], count);
        }
    }
}
