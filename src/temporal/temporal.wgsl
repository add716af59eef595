// Temporal accumulation of the ambient occlusion (src/temporal/mod.rs).
//
// `accumulate` blends the frame's AO into last frame's history, reprojected with the
// motion vectors, where the history comes from the pixel's own surface; `resolve` copies
// the result into the AO texture the blur and Bevy's PBR read. One shader def per entry
// point (TEMPORAL_ACCUMULATE, TEMPORAL_RESOLVE) selects its bindings.
//
// A history texel (Rgba16Uint) holds
//     x: the accumulated AO, unorm16 (its step, 1.5e-5, stalls the blend only on changes
//        below step · frames / 2 ≤ 5e-4 at 64 frames);
//     y: the offset of the surface's plane from the camera that wrote it, dot(n, p − eye)
//        in world units: a sign bit and 15 bits of log2 |offset| over 2⁻²⁰ to 2²⁰ (a
//        relative step of 2^(40 / 32767) − 1 ≈ 8.5e-4, as fine as f16's, without the f16
//        conversions some backends lack);
//     z, w: the world normal, octahedral, 12 bits a coordinate (about 0.05°), and the
//        frames the AO averages (0: no history) in the low 4 bits of each.

#import bevy_multilayer_ssao::common::{AoSettings, SKY_DEPTH, clip_w, history_frames, view_position}
#import bevy_multilayer_ssao::texel_reads::count_texel_reads

#ifdef TEMPORAL_ACCUMULATE
#import bevy_render::view::View

struct TemporalSettings {
    // The camera's displacement since the history was written (world).
    camera_offset: vec3<f32>,
    // The most frames a history averages: from then on the new frame weighs 1 / max_frames.
    max_frames: u32,
    // 1: drop the history this frame.
    reset: u32,
}

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<uniform> settings: AoSettings;
@group(0) @binding(2) var<uniform> temporal: TemporalSettings;
@group(0) @binding(3) var depth_texture: texture_depth_2d;
@group(0) @binding(4) var normal_texture: texture_2d<f32>;
@group(0) @binding(5) var motion_vectors: texture_2d<f32>;
@group(0) @binding(6) var current_ao: texture_2d<f32>;
@group(0) @binding(7) var previous_history: texture_2d<u32>;
@group(0) @binding(8) var next_history: texture_storage_2d<rgba16uint, write>;
#endif

#ifdef TEMPORAL_RESOLVE
@group(0) @binding(0) var<uniform> settings: AoSettings;
@group(0) @binding(1) var history: texture_2d<u32>;
#ifdef AO_FORMAT_R16FLOAT
@group(0) @binding(2) var ao_output: texture_storage_2d<r16float, write>;
#else
@group(0) @binding(2) var ao_output: texture_storage_2d<r32float, write>;
#endif
#endif

// A history tap is the pixel's surface when the pixel's point lies within this many
// pixel footprints (the world size of one pixel at the point's depth, right for
// perspective and orthographic views alike) of the tap's plane. A plane's texels lie on
// each other's planes exactly. On a curved surface of radius r, a tap d away along it
// lies d² / 2r off the pixel's tangent plane; the taps are within 1.5 footprints on
// screen, so d ≤ 1.5 f / cos α at a slope α, and the normal test below keeps d / r ≤ 25° ≈
// 0.44, so the offset is at most 0.33 f / cos α: within 2 footprints up to α ≈ 80°. A
// disoccluded surface lies behind the occluder by more than 2 footprints except where the
// two nearly touch.
const PLANE_TOLERANCE_PIXELS: f32 = 2.0;
// ... plus the plane offset's rounding in the history (half its relative step, 4.3e-4),
// twice over.
const PLANE_OFFSET_PRECISION: f32 = 1e-3;
// ... and when the normals agree to within about 25° (cos 25° ≈ 0.9).
const NORMAL_AGREEMENT: f32 = 0.9;
// The most the history's unorm16 AO drifts from the exact running mean: half a step per
// blend, over the longest history (64 frames).
const HISTORY_ROUNDING: f32 = 64.0 * 0.5 / 65535.0;
// The plane offsets the history holds, log2 |offset| from -20 to 20: planes farther from
// the eye than 2²⁰ ≈ 1e6 world units keep no history, nearer than 2⁻²⁰ are taken to pass
// through it.
const PLANE_OFFSET_OCTAVES: f32 = 40.0;
const MAX_PLANE_OFFSET: f32 = 1048576.0;

fn encode_plane_offset(offset: f32) -> u32 {
    let level = (log2(max(abs(offset), 1.0 / MAX_PLANE_OFFSET)) / PLANE_OFFSET_OCTAVES + 0.5) * 32767.0;
    let sign = select(0u, 0x8000u, offset < 0.0);
    return sign | u32(clamp(round(level), 0.0, 32767.0));
}

fn decode_plane_offset(code: u32) -> f32 {
    let magnitude = exp2((f32(code & 0x7fffu) / 32767.0 - 0.5) * PLANE_OFFSET_OCTAVES);
    return select(magnitude, -magnitude, (code & 0x8000u) != 0u);
}

struct History {
    ao: f32,
    frames: u32,
    normal: vec3<f32>,
    plane_offset: f32,
}

fn history_from_texel(t: vec4<u32>) -> History {
    let frames = history_frames(t);
    let octahedral = vec2<f32>(f32(t.z >> 4u), f32(t.w >> 4u)) / 4095.0;
    return History(f32(t.x) / 65535.0, frames, octahedral_decode(octahedral), decode_plane_offset(t.y));
}

#ifdef TEMPORAL_ACCUMULATE
fn texel_from_history(h: History) -> vec4<u32> {
    let ao = u32(round(saturate(h.ao) * 65535.0));
    let offset = encode_plane_offset(h.plane_offset);
    let octahedral = vec2<u32>(round(octahedral_encode(h.normal) * 4095.0));
    let frames = min(h.frames, 255u);
    return vec4<u32>(ao, offset, (octahedral.x << 4u) | (frames & 15u), (octahedral.y << 4u) | (frames >> 4u));
}

// A unit vector as a point of [0, 1]² (the octahedral map: the octahedron |x|+|y|+|z| = 1
// unfolded onto a square).
fn octahedral_encode(n: vec3<f32>) -> vec2<f32> {
    let p = n.xy / (abs(n.x) + abs(n.y) + abs(n.z));
    let sign = select(vec2<f32>(-1.0), vec2<f32>(1.0), p >= vec2<f32>(0.0));
    let folded = select(p, (1.0 - abs(p.yx)) * sign, n.z < 0.0);
    return folded * 0.5 + 0.5;
}
#endif

fn octahedral_decode(e: vec2<f32>) -> vec3<f32> {
    let f = e * 2.0 - 1.0;
    var n = vec3<f32>(f, 1.0 - abs(f.x) - abs(f.y));
    let t = saturate(-n.z);
    n.x += select(t, -t, n.x >= 0.0);
    n.y += select(t, -t, n.y >= 0.0);
    return normalize(n);
}

#ifdef TEMPORAL_ACCUMULATE
// WORKGROUP_SIZE × WORKGROUP_SIZE, the shader def from `src/compute.rs`, which sizes the dispatch.
@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn accumulate(@builtin(global_invocation_id) global_id: vec3<u32>) {
    let size = vec2<i32>(settings.size);
    let pixel = vec2<i32>(global_id.xy);
    if any(pixel >= size) {
        return;
    }
    let target_pixel = vec2<i32>(settings.origin) + pixel;
    let current = textureLoad(current_ao, target_pixel, 0).r;
    count_texel_reads(1u);
    let depth = textureLoad(depth_texture, target_pixel, 0);
    if depth <= SKY_DEPTH {
        // Sky: AO 1, nothing to remember.
        textureStore(next_history, pixel, texel_from_history(History(current, 0u, vec3<f32>(0.0, 0.0, 1.0), 0.0)));
        return;
    }
    let uv = (vec2<f32>(pixel) + 0.5) / vec2<f32>(settings.size);
    let position = view_position(view.view_from_clip, uv, depth);
    // One pixel's world size at the point: clip w over the pixels per world unit at w = 1.
    let footprint = clip_w(view.clip_from_view, position) / settings.pixels_per_unit;
    // The normal prepass stores world-space normals as n · 0.5 + 0.5.
    let normal = normalize(textureLoad(normal_texture, target_pixel, 0).xyz * 2.0 - 1.0);
    // The point relative to this frame's eye, and relative to the eye that wrote the
    // history (the planes' offsets are relative to the eye, so 16 bits keep them precise).
    let from_eye = (view.world_from_view * vec4<f32>(position, 0.0)).xyz;
    let from_previous_eye = from_eye + temporal.camera_offset;

    // Last frame's history at the reprojected point: bilinear over the 2 × 2 texels
    // around it, each kept only where it is the pixel's surface.
    var history_ao = 0.0;
    var history_frames = 0.0;
    var weight = 0.0;
    if temporal.reset == 0u {
        // Bevy's motion vectors are this frame's uv minus last frame's.
        let motion = textureLoad(motion_vectors, target_pixel, 0).xy;
        let previous = (uv - motion) * vec2<f32>(settings.size) - 0.5;
        let base = vec2<i32>(floor(previous));
        let fraction = previous - floor(previous);
        for (var i = 0; i < 4; i++) {
            let corner = vec2<i32>(i & 1, i >> 1);
            let tap = base + corner;
            if any(tap < vec2<i32>(0)) || any(tap >= size) {
                continue;
            }
            let h = history_from_texel(textureLoad(previous_history, tap, 0));
            let plane_distance = abs(dot(h.normal, from_previous_eye) - h.plane_offset);
            let tolerance = PLANE_TOLERANCE_PIXELS * footprint
                + PLANE_OFFSET_PRECISION * abs(h.plane_offset);
            if h.frames == 0u || dot(h.normal, normal) < NORMAL_AGREEMENT
                || !(plane_distance <= tolerance) {
                continue;
            }
            let w = select(1.0 - fraction.x, fraction.x, corner.x == 1)
                * select(1.0 - fraction.y, fraction.y, corner.y == 1);
            history_ao += w * h.ao;
            history_frames += w * f32(h.frames);
            weight += w;
        }
    }

    var accumulated = current;
    var frames = 1u;
    // Taps of less than 1/1000 of a texel's weight are the bilinear's rounding, not history.
    if weight > 1e-3 {
        history_ao /= weight;
        // The range of the frame's AO around the pixel: a history inside it is noise the
        // blend averages; a little outside, noise's tail, clamped; outside by more than the
        // range is wide, AO that changed (an occluder moved), and dropped.
        var low = current;
        var high = current;
        for (var dy = -1; dy <= 1; dy++) {
            for (var dx = -1; dx <= 1; dx++) {
                let neighbour = pixel + vec2<i32>(dx, dy);
                if any(neighbour < vec2<i32>(0)) || any(neighbour >= size) {
                    continue;
                }
                let ao = textureLoad(current_ao, vec2<i32>(settings.origin) + neighbour, 0).r;
                low = min(low, ao);
                high = max(high, ao);
            }
        }
        // Both widened by the history's own rounding: its unorm16 AO drifts from the exact
        // mean by up to half a step per blend, 64 × 0.5 / 65535 ≈ 4.9e-4 at the longest
        // history, so a history that differs from a flat neighbourhood (a range of 0) by
        // rounding alone is neither clamped nor dropped.
        let clamped = clamp(history_ao, low - HISTORY_ROUNDING, high + HISTORY_ROUNDING);
        if abs(clamped - history_ao) <= high - low + HISTORY_ROUNDING {
            frames = min(u32(round(history_frames / weight)) + 1u, max(temporal.max_frames, 1u));
            accumulated = mix(clamped, current, 1.0 / f32(frames));
        }
    }
    let plane_offset = dot(normal, from_eye);
    // Planes beyond the encoding's range keep no history.
    if abs(plane_offset) >= MAX_PLANE_OFFSET {
        frames = 0u;
    }
    textureStore(next_history, pixel, texel_from_history(History(accumulated, frames, normal, plane_offset)));
}
#endif

#ifdef TEMPORAL_RESOLVE
@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn resolve(@builtin(global_invocation_id) global_id: vec3<u32>) {
    let pixel = vec2<i32>(global_id.xy);
    if any(pixel >= vec2<i32>(settings.size)) {
        return;
    }
    let ao = f32(textureLoad(history, pixel, 0).x) / 65535.0;
    textureStore(ao_output, vec2<i32>(settings.origin) + pixel, vec4<f32>(ao));
}
#endif
