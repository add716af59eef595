// The occlusion stage's bindings and how it reads them: the grid it computes AO on, the
// prepass (or its half-resolution copy), the depth layers and their facing, the refine
// list. Every estimator module imports what it reads from here.

#define_import_path bevy_multilayer_ssao::occlusion::bindings

#import bevy_render::view::View
#import bevy_multilayer_ssao::common::AoSettings
#import bevy_multilayer_ssao::texel_reads::count_texel_reads

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<uniform> settings: AoSettings;
#ifdef AO_FORMAT_R16FLOAT
@group(0) @binding(4) var ao_output: texture_storage_2d<r16float, write>;
#else
@group(0) @binding(4) var ao_output: texture_storage_2d<r32float, write>;
#endif

// The grid the pass computes AO on: every pixel at full resolution, or one pixel of each
// 2×2 (its top-left one, never an average) at half resolution. A grid texel t stands for
// the full-resolution pixel t · GRID_SCALE of the viewport.
#ifdef HALF_RESOLUTION
// Device depth and normal-prepass values of the grid's pixels (the downsample stage).
@group(0) @binding(2) var depth_texture: texture_2d<f32>;
@group(0) @binding(3) var normal_texture: texture_2d<f32>;
// Full-resolution pixels per grid texel along each axis: one texel per 2×2 block.
const GRID_SCALE: i32 = 2;
fn grid_size() -> vec2<u32> { return settings.half_size; }
fn load_depth(t: vec2<i32>) -> f32 {
    count_texel_reads(1u);
    return textureLoad(depth_texture, t, 0).r;
}
fn load_normal(t: vec2<i32>) -> vec4<f32> { return textureLoad(normal_texture, t, 0); }
fn output_texel(t: vec2<i32>) -> vec2<i32> { return t; }
#else
@group(0) @binding(2) var depth_texture: texture_depth_2d;
@group(0) @binding(3) var normal_texture: texture_2d<f32>;
// Full-resolution pixels per grid texel: the grid is the viewport itself.
const GRID_SCALE: i32 = 1;
fn grid_size() -> vec2<u32> { return settings.size; }
fn load_depth(t: vec2<i32>) -> f32 {
    count_texel_reads(1u);
    return textureLoad(depth_texture, vec2<i32>(settings.origin) + t, 0);
}
fn load_normal(t: vec2<i32>) -> vec4<f32> {
    return textureLoad(normal_texture, vec2<i32>(settings.origin) + t, 0);
}
// The AO texture Bevy's PBR reads is addressed in render target pixels.
fn output_texel(t: vec2<i32>) -> vec2<i32> { return vec2<i32>(settings.origin) + t; }
#endif

// The depth layers: (size + 2 · border) pixels per layer at full resolution; at half
// resolution one texel per 2×2 of them (the downsample stage), border / 2 on each side.
// With LAYER_FACING each layer texel also says whether its surface is a back face: an
// R8Uint array at full resolution (1 = front), the sign of the stored depth at half
// resolution (negative = back).
#ifdef MULTI_LAYER
#ifdef HALF_RESOLUTION
@group(0) @binding(6) var layer_textures: texture_2d_array<f32>;
fn load_layer(t: vec2<i32>, k: u32) -> f32 {
    count_texel_reads(1u);
    return abs(textureLoad(layer_textures, t + border_texels(), k, 0).r);
}
#ifdef LAYER_FACING
fn layer_is_back_face(t: vec2<i32>, k: u32) -> bool {
    count_texel_reads(1u);
    return textureLoad(layer_textures, t + border_texels(), k, 0).r < 0.0;
}
#endif
#else
@group(0) @binding(6) var layer_textures: texture_depth_2d_array;
fn load_layer(t: vec2<i32>, k: u32) -> f32 {
    count_texel_reads(1u);
    return textureLoad(layer_textures, t + border_texels(), k, 0);
}
#ifdef LAYER_FACING
@group(0) @binding(7) var layer_facing: texture_2d_array<u32>;
fn layer_is_back_face(t: vec2<i32>, k: u32) -> bool {
    return textureLoad(layer_facing, t + border_texels(), k, 0).r == 0u;
}
#endif
#endif
fn layer_count() -> u32 { return settings.layer_count; }
// The border in grid texels.
fn border_texels() -> i32 { return i32(settings.border) / GRID_SCALE; }
#else
fn layer_count() -> u32 { return 1u; }
fn border_texels() -> i32 { return 0; }
#endif

#ifndef LAYER_FACING
// Without facing every surface counts as a front face.
fn layer_is_back_face(t: vec2<i32>, k: u32) -> bool { return false; }
#endif

// Device depth of layer k at grid texel t, which may lie in the border (0: nothing).
fn layer_depth(t: vec2<i32>, k: u32) -> f32 {
#ifdef MULTI_LAYER
    return load_layer(t, k);
#else
    return load_depth(t);
#endif
}

// Full-resolution pixels the upsample stage marked for recomputation (dual resolution),
// packed x | y << 16 (16 bits each: a viewport lies in a render target, and adapters'
// largest texture side is far below 65 536 px); the refine dispatch reads its size from
// `dispatch_x`.
struct RefineList {
    dispatch_x: u32,
    dispatch_y: u32,
    dispatch_z: u32,
    count: u32,
    pixels: array<u32>,
}
@group(0) @binding(5) var<storage, read> refine_list: RefineList;
