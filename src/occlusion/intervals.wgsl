// Occupied depth intervals, which the bitmask and the ray marcher test samples against.

#define_import_path bevy_multilayer_ssao::occlusion::intervals

#import bevy_multilayer_ssao::common::{SKY_DEPTH, ViewRay, view_depth}
#import bevy_multilayer_ssao::occlusion::bindings::{
    view, settings, layer_count, layer_depth, layer_is_back_face,
}

// The layers hold, per texel, surfaces nearest first, each a front or a back face
// (LAYER_FACING). Space is occupied from a front face to the next
// layer when that is a back face: the object's own back. Any other surface (an open,
// single-sided mesh such as a plane or a leaf card, seen from either side; an object
// thinner than the peel's separation, whose back face was skipped; the last layer) is
// taken to be `thickness` deep, but never deeper than the next surface. Without facing,
// no surface pairs with the next, so each is `thickness` deep (or up to the next).

// The next occupied interval at `texel` (view depths of its front and back, along the
// view ray through `uv`), starting at layer `*k`; `front < 0` when none is left.
fn next_interval(texel: vec2<i32>, uv: vec2<f32>, k: ptr<function, u32>) -> vec2<f32> {
    let count = layer_count();
    let none = vec2<f32>(-1.0, -1.0);
    if *k >= count {
        return none;
    }
    let depth = layer_depth(texel, *k);
    if depth <= SKY_DEPTH {
        *k = count;
        return none;
    }
    let z = view_depth(view.view_from_clip, uv, depth);
    let front_face = !layer_is_back_face(texel, *k);
    *k += 1u;
    var back = z + settings.thickness;
    if *k < count {
        let next_depth = layer_depth(texel, *k);
        if next_depth > SKY_DEPTH {
            let next = view_depth(view.view_from_clip, uv, next_depth);
            if front_face && layer_is_back_face(texel, *k) {
                back = next;
                *k += 1u;
            } else {
                back = min(back, next);
            }
        }
    }
    return vec2<f32>(z, back);
}

// The point at view depth `z` on the view ray through `uv`.
fn point_at_depth(ray: ViewRay, z: f32) -> vec3<f32> {
    // Along the ray, view depth −position.z grows linearly: solve for its parameter.
    let s = (-z - ray.origin.z) / ray.direction.z;
    return ray.origin + ray.direction * s;
}
