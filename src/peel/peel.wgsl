// Depth peeling (Everitt 2001) into the layers multi-layer HBAO reads: layer k keeps, per
// pixel, the nearest surface at least `separation` (view depth) behind layer k − 1.
// Reverse-Z: the depth test keeps the largest device depth, the nearest surface; the
// layers are cleared to 0, "nothing". Layer 0 keeps the nearest surface, as the prepass
// does; inside the viewport `prepass_copy.wgsl` then replaces it with the prepass itself.
//
// Every layer honours the material's alpha mask (ALPHA_MASK); layer 0 also culls the
// faces the material culls (CULL_BACK_IN_LAYER_0, CULL_FRONT_IN_LAYER_0), so the border
// shows what the prepass would draw there. Deeper layers keep both faces: behind a
// closed object's front face lies its back face, where the object ends. The pipeline
// itself culls nothing, so all layers share it.

#import bevy_pbr::{mesh_bindings::mesh, skinning, morph}
#import bevy_render::maths::affine3_to_square

struct PeelUniform {
    // The camera's clip_from_world, scaled in x and y so its viewport lands on the
    // layers' inner rectangle: viewport pixel i is layer pixel i + border.
    clip_from_world: mat4x4<f32>,
    // The camera's view_from_clip, to turn device depths into view depths.
    view_from_clip: mat4x4<f32>,
    // Minimum view-depth gap to the previous layer, in world units.
    separation: f32,
    // Which layer this pass renders.
    layer: u32,
}

@group(0) @binding(0) var<uniform> peel: PeelUniform;
// Layer k − 1 (unused by layer 0).
@group(0) @binding(1) var previous_layer: texture_depth_2d;

#ifdef ALPHA_MASK
// A fragment is kept where base_alpha × texture alpha at uv_transform · uv reaches the
// cutoff, as Bevy's `prepass_alpha_discard` decides for `AlphaMode::Mask`.
struct PeelMask {
    uv_transform: mat3x3<f32>,
    base_alpha: f32,
    cutoff: f32,
}
@group(3) @binding(0) var<uniform> mask: PeelMask;
@group(3) @binding(1) var mask_texture: texture_2d<f32>;
@group(3) @binding(2) var mask_sampler: sampler;
#endif

struct Vertex {
    @builtin(instance_index) instance_index: u32,
    @location(0) position: vec3<f32>,
#ifdef SKINNED
    @location(1) joint_indices: vec4<u32>,
    @location(2) joint_weights: vec4<f32>,
#endif
#ifdef VERTEX_UVS
    @location(3) uv: vec2<f32>,
#endif
#ifdef MORPH_TARGETS
    @builtin(vertex_index) index: u32,
#endif
}

struct VertexOutput {
    @builtin(position) position: vec4<f32>,
#ifdef VERTEX_UVS
    @location(0) uv: vec2<f32>,
#endif
}

#ifdef MORPH_TARGETS
// The morphed position, as Bevy's prepass computes it.
fn morphed_position(vertex: Vertex) -> vec3<f32> {
    var position = vertex.position;
    let vertex_index = vertex.index - mesh[vertex.instance_index].first_vertex_index;
    let weight_count = morph::layer_count(vertex.instance_index);
    for (var i = 0u; i < weight_count; i++) {
        let weight = morph::weight_at(i, vertex.instance_index);
        if weight != 0.0 {
            position += weight * morph::morph_position(vertex_index, i, vertex.instance_index);
        }
    }
    return position;
}
#endif

@vertex
fn vertex(vertex: Vertex) -> VertexOutput {
#ifdef MORPH_TARGETS
    let position = morphed_position(vertex);
#else
    let position = vertex.position;
#endif
#ifdef SKINNED
    let world_from_local = skinning::skin_model(
        vertex.joint_indices,
        vertex.joint_weights,
        vertex.instance_index,
    );
#else
    let world_from_local = affine3_to_square(mesh[vertex.instance_index].world_from_local);
#endif
    var out: VertexOutput;
    out.position = peel.clip_from_world * (world_from_local * vec4<f32>(position, 1.0));
#ifdef VERTEX_UVS
    out.uv = vertex.uv;
#endif
    return out;
}

// View depth (distance in front of the eye) of a device depth. Projections map view
// depth alone to device depth, so the centre of the screen serves for every pixel.
fn view_depth(depth: f32) -> f32 {
    let p = peel.view_from_clip * vec4<f32>(0.0, 0.0, depth, 1.0);
    return -p.z / p.w;
}

#ifdef LAYER_FACING
// Which way the kept surface faces, for the estimators that tell an object's front from
// its back: 1 for a front face, 0 for a back face (and where nothing was drawn).
struct FragmentOutput {
    @location(0) facing: u32,
}
#endif

// Whether the fragment is kept, before the layer's depth test.
fn kept(in: VertexOutput, front_facing: bool) -> bool {
    let frag = in.position;
#ifdef ALPHA_MASK
    var alpha = mask.base_alpha;
#ifdef VERTEX_UVS
    // Sampled before any discard: implicit derivatives need uniform control flow.
    let uv = (mask.uv_transform * vec3<f32>(in.uv, 1.0)).xy;
    alpha *= textureSample(mask_texture, mask_sampler, uv).a;
#endif
    if alpha < mask.cutoff {
        return false;
    }
#endif
    if peel.layer == 0u {
#ifdef CULL_BACK_IN_LAYER_0
        if !front_facing {
            return false;
        }
#endif
#ifdef CULL_FRONT_IN_LAYER_0
        if front_facing {
            return false;
        }
#endif
        return true;
    }
    let previous = textureLoad(previous_layer, vec2<i32>(frag.xy), 0);
    // Nothing in the previous layer (0, the layers' clear value and SKY_DEPTH in
    // common.wgsl): nothing behind it either.
    return previous > 0.0 && view_depth(frag.z) >= view_depth(previous) + peel.separation;
}

#ifdef LAYER_FACING
@fragment
fn fragment(in: VertexOutput, @builtin(front_facing) front_facing: bool) -> FragmentOutput {
    if !kept(in, front_facing) {
        discard;
    }
    // 1 front, 0 back: the R8Uint facing convention the Rust side and hbao.wgsl share.
    return FragmentOutput(select(0u, 1u, front_facing));
}
#else
@fragment
fn fragment(in: VertexOutput, @builtin(front_facing) front_facing: bool) {
    if !kept(in, front_facing) {
        discard;
    }
}
#endif
