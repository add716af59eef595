// How far behind the visible surfaces a layer texel can hold an occluder
// (`DepthLayers::skip_unreachable`, `reach/mod.rs`). A surface occludes a visible point p
// only within the radius R of it, so never deeper than p's view depth + R, and only where
// p's kernel lands on screen. Per tile of TILE × TILE layer texels, `tile_bounds` finds
// the farthest visible view depth + R + separation and how many tiles its nearest point's
// kernel reaches; `dilate_bounds` then gives every tile the largest bound of the tiles
// whose kernels reach it. The separation is added so that a back face the peel keeps
// behind a reachable front face is never nearer than the separation to it.

#import bevy_multilayer_ssao::common::SKY_DEPTH
#import bevy_multilayer_ssao::texel_reads::count_texel_reads

struct ReachUniform {
    view_from_clip: mat4x4<f32>,
    // Clip w of a point at view depth z: w_from_depth.x · z + w_from_depth.y.
    w_from_depth: vec2<f32>,
    // R in pixels at clip w = 1.
    radius_px_at_unit_w: f32,
    // The ray marcher projects its points where they are, not within the radius at the
    // point's depth (`ray_marcher_reach` in reach/mod.rs derives both): its points reach
    // ray_w_reach nearer in clip w, and ray_stretch times farther sideways. 0 and 1 for
    // the slice estimators.
    ray_w_reach: f32,
    ray_stretch: f32,
    // The widest any kernel reaches, in pixels: the footprint clamp or the viewport's
    // diagonal.
    max_reach_px: f32,
    // How far past its kernel a sample can land, in pixels: a sample snaps to its grid
    // texel, and a half-resolution texel holds one of its 2 × 2 pixels.
    snap_px: f32,
    // R + the layer separation, in world units.
    reach_depth: f32,
    // Pixels past each side of the viewport.
    border: u32,
    // The viewport's origin in the render target, where the prepass depth is addressed.
    origin: vec2<u32>,
    // The viewport's size, in pixels.
    viewport: vec2<u32>,
    // The tile grid over the layers (viewport and border).
    tiles: vec2<u32>,
}

@group(0) @binding(0) var<uniform> reach: ReachUniform;
@group(0) @binding(1) var prepass_depth: texture_depth_2d;
// Per tile: x, the farthest view depth its visible points reach (−1 with none); y, how
// many tiles their kernels reach, as a float.
@group(0) @binding(2) var<storage, read_write> tiles: array<vec2<f32>>;
// Per tile: the farthest view depth an occluder can have there (−1: none can be).
@group(0) @binding(3) var<storage, read_write> bounds: array<f32>;
// The largest bound of the tiles whose kernels reach past GATHER_TILES, as an ordered
// u32 (`ordered_bits`): those tiles serve every tile; cleared to 0 (none) each frame.
@group(0) @binding(4) var<storage, read_write> far_reaching: atomic<u32>;

// TILE_SIZE in mod.rs.
const TILE: u32 = 16u;
// Tiles gathered on each side: a kernel reaching farther counts for the whole grid.
const GATHER_TILES: i32 = 8;

fn view_depth(depth: f32) -> f32 {
    let p = reach.view_from_clip * vec4<f32>(0.0, 0.0, depth, 1.0);
    return -p.z / p.w;
}

// f32 bits that order as the floats do, negative ones included.
fn ordered_bits(x: f32) -> u32 {
    let bits = bitcast<u32>(x);
    return select(bits | 0x80000000u, ~bits, (bits & 0x80000000u) != 0u);
}

fn from_ordered_bits(bits: u32) -> f32 {
    return bitcast<f32>(select(~bits, bits & 0x7fffffffu, (bits & 0x80000000u) != 0u));
}

@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn tile_bounds(@builtin(global_invocation_id) id: vec3<u32>) {
    if any(id.xy >= reach.tiles) {
        return;
    }
    // Reverse-Z: the nearest surface has the largest device depth.
    var nearest = SKY_DEPTH;
    var farthest = 2.0;
    for (var y = 0u; y < TILE; y++) {
        for (var x = 0u; x < TILE; x++) {
            let texel = id.xy * TILE + vec2<u32>(x, y);
            // Only viewport pixels are visible points; layer texel t is pixel t − border.
            if any(texel < vec2<u32>(reach.border)) || any(texel >= reach.viewport + reach.border) {
                continue;
            }
            let pixel = texel - reach.border + reach.origin;
            count_texel_reads(1u);
            let depth = textureLoad(prepass_depth, vec2<i32>(pixel), 0);
            if depth > SKY_DEPTH {
                nearest = max(nearest, depth);
                farthest = min(farthest, depth);
            }
        }
    }
    let index = id.y * reach.tiles.x + id.x;
    if nearest <= SKY_DEPTH {
        tiles[index] = vec2<f32>(-1.0, 0.0);
        return;
    }
    // The occlusion.wgsl kernel's radius in pixels, R · pixels per unit / w, is widest at the
    // tile's nearest point; the 1e-30 floor is that shader's too. The ray marcher's
    // points reach farther, and without bound where they can reach the eye's plane.
    let w = max(reach.w_from_depth.x * view_depth(nearest) + reach.w_from_depth.y, 1e-30);
    let w_near = w - reach.ray_w_reach;
    var kernel_px = reach.max_reach_px;
    if w_near > 0.0 {
        kernel_px = min(reach.radius_px_at_unit_w * reach.ray_stretch / w_near, kernel_px);
    }
    let reach_px = kernel_px + reach.snap_px;
    let reach_tiles = ceil(reach_px / f32(TILE));
    let bound = view_depth(farthest) + reach.reach_depth;
    tiles[index] = vec2<f32>(bound, reach_tiles);
    if reach_tiles > f32(GATHER_TILES) {
        atomicMax(&far_reaching, ordered_bits(bound));
    }
}

@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn dilate_bounds(@builtin(global_invocation_id) id: vec3<u32>) {
    if any(id.xy >= reach.tiles) {
        return;
    }
    var bound = -1.0;
    let far = atomicLoad(&far_reaching);
    if far != 0u {
        bound = from_ordered_bits(far);
    }
    // A texel of tile i and a point of tile j, |i − j| tiles apart on an axis, are at
    // least (|i − j| − 1) · TILE + 1 pixels apart: a kernel of r pixels reaches at most
    // ceil(r / TILE) tiles.
    let tile = vec2<i32>(id.xy);
    let grid = vec2<i32>(reach.tiles);
    for (var dy = -GATHER_TILES; dy <= GATHER_TILES; dy++) {
        for (var dx = -GATHER_TILES; dx <= GATHER_TILES; dx++) {
            let source = tile + vec2<i32>(dx, dy);
            if any(source < vec2<i32>(0)) || any(source >= grid) {
                continue;
            }
            let entry = tiles[u32(source.y) * reach.tiles.x + u32(source.x)];
            if f32(max(abs(dx), abs(dy))) <= entry.y {
                bound = max(bound, entry.x);
            }
        }
    }
    bounds[id.y * reach.tiles.x + id.x] = bound;
}
