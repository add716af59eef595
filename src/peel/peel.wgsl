// Depth peeling (Everitt 2001) into the layers multi-layer HBAO reads: layer k keeps, per
// pixel, the nearest surface at least `separation` (view depth) behind layer k − 1.
// With SINGLE_PASS, the same fragments are instead inserted into a per-texel list of the
// nearest surfaces in one draw (a k-buffer, Bavoil et al. 2007), and `resolve_layer`
// reads the lists into the same layers (see the end of this file).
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
#import bevy_core_pipeline::fullscreen_vertex_shader::FullscreenVertexOutput

struct PeelUniform {
    // The camera's clip_from_world, scaled in x and y so its viewport lands on the
    // layers' inner rectangle: viewport pixel i is layer pixel i + border.
    clip_from_world: mat4x4<f32>,
    // The camera's view_from_clip, to turn device depths into view depths.
    view_from_clip: mat4x4<f32>,
    // Minimum view-depth gap to the previous layer, in world units.
    separation: f32,
    // Which layer this pass renders (the resolve's layer with SINGLE_PASS).
    layer: u32,
    // Pixels past each side of the viewport.
    border: u32,
    // Entries per texel of the lists (SINGLE_PASS).
    slots: u32,
    // The viewport's origin in the render target, where the prepass depth is addressed.
    origin: vec2<u32>,
    // The viewport's size, in pixels.
    viewport: vec2<u32>,
    // The layers' size, viewport and border.
    grid: vec2<u32>,
    // The tile grid of `reach_bounds`; 0 × 0 when the layers keep every surface.
    reach_tiles: vec2<u32>,
}

@group(0) @binding(0) var<uniform> peel: PeelUniform;
#ifdef SINGLE_PASS
@group(0) @binding(1) var prepass_depth: texture_depth_2d;
// `slots` entries per layer texel, slot s of texel (x, y) at (s · grid.y + y) · grid.x + x,
// sorted nearest first (reverse-Z: largest first); 0 is an empty slot. An entry is the
// device depth with its two lowest mantissa bits replaced by FACING_BIT and LAYER_0_BIT.
@group(0) @binding(2) var<storage, read_write> layer_list: array<atomic<u32>>;
// Per tile of REACH_TILE × REACH_TILE layer texels, the farthest view depth at which a
// surface can occlude a visible point (`reach.wgsl`).
@group(0) @binding(3) var<storage, read> reach_bounds: array<f32>;
#else
// Layer k − 1 (unused by layer 0).
@group(0) @binding(1) var previous_layer: texture_depth_2d;
@group(0) @binding(2) var<storage, read> reach_bounds: array<f32>;
#endif

// TILE_SIZE in reach/mod.rs.
const REACH_TILE: u32 = 16u;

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

// Whether the material's alpha mask keeps the fragment.
fn passes_alpha_mask(in: VertexOutput) -> bool {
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
    return true;
}

// Whether layer 0 keeps a face that faces this way: the faces the material culls are
// left out of it, as the prepass leaves them out.
fn in_layer_0(front_facing: bool) -> bool {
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

// The farthest view depth at which a surface at this fragment's texel can occlude a
// visible point (`DepthLayers::skip_unreachable`, `reach.wgsl`); the largest f32 when
// the layers keep every surface. Every estimator gives a surface behind it no weight.
// Without facing, such surfaces are dropped. With facing, the nearest one per texel is
// kept: it may be the back face that ends the occupied interval of a reachable front
// face (and is otherwise as harmless as the ones dropped behind it), so the surfaces
// within reach pair with the next one as they would with every surface kept.
fn reach_bound(position: vec4<f32>) -> f32 {
    if peel.reach_tiles.x == 0u {
        return 3.4e38;
    }
    let tile = vec2<u32>(position.xy) / REACH_TILE;
    return reach_bounds[tile.y * peel.reach_tiles.x + tile.x];
}

#ifndef SINGLE_PASS
// Whether the fragment is kept, before the layer's depth test.
fn kept(in: VertexOutput, front_facing: bool) -> bool {
    let frag = in.position;
    if !passes_alpha_mask(in) {
        return false;
    }
    let bound = reach_bound(frag);
    if view_depth(frag.z) > bound {
#ifdef LAYER_FACING
        // Kept only as the first surface beyond the bound (see `reach_bound`).
        if peel.layer > 0u
            && view_depth(textureLoad(previous_layer, vec2<i32>(frag.xy), 0)) > bound {
            return false;
        }
#else
        return false;
#endif
    }
    if peel.layer == 0u {
        return in_layer_0(front_facing);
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
    // 1 front, 0 back: the R8Uint facing convention the Rust side and occlusion/bindings.wgsl share.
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
#endif // not SINGLE_PASS

#ifdef SINGLE_PASS
// An entry's bit 0: the surface faces the camera.
const FACING_BIT: u32 = 1u;
// An entry's bit 1: layer 0 keeps the surface (the material does not cull this face).
const LAYER_0_BIT: u32 = 2u;
// The entry's device depth: positive floats order as their bits do, so entries compare
// as depths; the two bits above cost 2 of 23 mantissa bits (relative error < 2^-21).
const DEPTH_BITS: u32 = 0xfffffffcu;
// Relative view-depth difference within which a fragment is the prepass's own surface.
const FIRST_SURFACE_MATCH: f32 = 1e-4;

fn list_index(texel: vec2<u32>, slot: u32) -> u32 {
    return (slot * peel.grid.y + texel.y) * peel.grid.x + texel.x;
}

fn in_viewport(texel: vec2<u32>) -> bool {
    return all(texel >= vec2<u32>(peel.border)) && all(texel < peel.viewport + peel.border);
}

// The prepass depth at a layer texel inside the viewport.
fn prepass_depth_at(texel: vec2<u32>) -> f32 {
    let pixel = vec2<i32>(texel) - i32(peel.border) + vec2<i32>(peel.origin);
    return textureLoad(prepass_depth, pixel, 0);
}

fn entry_depth(entry: u32) -> f32 {
    return bitcast<f32>(entry & DEPTH_BITS);
}

// Inserts the fragment into its texel's list: each slot keeps the larger (nearer) of its
// entry and the one coming down, and passes the other on, so the list stays sorted and
// holds the `slots` nearest entries whatever order the fragments arrive in.
@fragment
fn fragment(in: VertexOutput, @builtin(front_facing) front_facing: bool) {
    if !passes_alpha_mask(in) {
        discard;
    }
    let bound = reach_bound(in.position);
#ifndef LAYER_FACING
    if view_depth(in.position.z) > bound {
        discard;
    }
#endif
    let texel = vec2<u32>(in.position.xy);
    let layer_0 = in_layer_0(front_facing);
    if in_viewport(texel) {
        // Layer 0 is the prepass here. Only surfaces the separation behind it can be
        // deeper layers, so nothing in front of that is inserted, and nothing behind the
        // sky. (One layer, a border alone, is always peeled: `captures_in_one_pass`.)
        let first = prepass_depth_at(texel);
        if first <= 0.0 {
            discard;
        }
        let first_depth = view_depth(first);
        let depth = view_depth(in.position.z);
        var inserted = depth >= first_depth + peel.separation;
#ifdef LAYER_FACING
        // Which way layer 0 faces is that of the surface the prepass drew, the nearest
        // one layer 0 keeps: inserted too, found by its depth. Two pipelines compute it
        // with the same matrices grouped differently, a few f32 roundings apart (about
        // 1e-6 relative); FIRST_SURFACE_MATCH leaves room for that and for nothing a
        // separation would keep apart.
        inserted = inserted
            || (layer_0 && abs(depth - first_depth) <= FIRST_SURFACE_MATCH * first_depth);
#endif
        if !inserted {
            discard;
        }
    }
    var entry = (bitcast<u32>(in.position.z) & DEPTH_BITS)
        | select(0u, LAYER_0_BIT, layer_0)
        | select(0u, FACING_BIT, front_facing);
    // The last slot only ever grows: an entry no nearer than it now can never be kept,
    // and is left out without an atomic operation (most fragments, once the list fills).
    if atomicLoad(&layer_list[list_index(texel, peel.slots - 1u)]) >= entry {
        discard;
    }
    for (var slot = 0u; slot < peel.slots; slot++) {
        let previous = atomicMax(&layer_list[list_index(texel, slot)], entry);
        if previous == 0u {
            break;
        }
#ifdef LAYER_FACING
        // Of the surfaces beyond the bound only the nearest stays (see `reach_bound`):
        // where two meet, the farther one, passed on, is dropped.
        if view_depth(entry_depth(max(previous, entry))) > bound {
            break;
        }
#endif
        entry = min(previous, entry);
    }
}

struct ResolveOutput {
    @builtin(frag_depth) depth: f32,
#ifdef LAYER_FACING
    // As peeling writes it: 1 front, 0 back or nothing.
    @location(0) facing: u32,
#endif
}

// Layer `peel.layer` of a texel, read from its list as peeling would find it: layer 0 is
// the prepass inside the viewport and the nearest entry layer 0 keeps in the border;
// each deeper layer is the nearest entry at least the separation behind the layer before.
@fragment
fn resolve_layer(in: FullscreenVertexOutput) -> ResolveOutput {
    let texel = vec2<u32>(in.position.xy);
    var out: ResolveOutput;
    out.depth = 0.0;
#ifdef LAYER_FACING
    out.facing = 0u;
#endif
    // The layer the next entry taken would be, and the view depth of the last one taken.
    var layer = 0u;
    var last_depth = 0.0;
    if in_viewport(texel) {
        let first = prepass_depth_at(texel);
        last_depth = view_depth(first);
        if peel.layer == 0u {
            out.depth = first;
#ifdef LAYER_FACING
            for (var slot = 0u; slot < peel.slots; slot++) {
                let entry = atomicLoad(&layer_list[list_index(texel, slot)]);
                if entry == 0u || view_depth(entry_depth(entry)) >= last_depth + peel.separation {
                    break;
                }
                if (entry & LAYER_0_BIT) != 0u {
                    out.facing = entry & FACING_BIT;
                    break;
                }
            }
#endif
            return out;
        }
        if first <= 0.0 {
            return out;
        }
        layer = 1u;
    }
    for (var slot = 0u; slot < peel.slots; slot++) {
        let entry = atomicLoad(&layer_list[list_index(texel, slot)]);
        if entry == 0u {
            break;
        }
        let depth = view_depth(entry_depth(entry));
        let taken = select(
            depth >= last_depth + peel.separation,
            (entry & LAYER_0_BIT) != 0u,
            layer == 0u,
        );
        if !taken {
            continue;
        }
        if layer == peel.layer {
            out.depth = entry_depth(entry);
#ifdef LAYER_FACING
            out.facing = entry & FACING_BIT;
#endif
            return out;
        }
        last_depth = depth;
        layer += 1u;
    }
    return out;
}
#endif
