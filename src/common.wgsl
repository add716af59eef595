// Types and view-space helpers shared by the ambient occlusion stages.
//
// Depth is Bevy's Depth32Float: reverse-Z, infinite far plane, 0 = sky. Every function takes
// the view's `view_from_clip` (or `clip_from_view`) so one code path serves perspective and
// orthographic projections; nothing assumes a finite far plane or a linear depth buffer.
#define_import_path bevy_multilayer_ssao::common

// Depth values at or below this are sky: nothing was drawn there. Reverse-Z puts the far
// plane (infinity for perspective) at exactly 0, the value the prepass and layers clear to.
const SKY_DEPTH: f32 = 0.0;

// Texture coordinates (0..1, y down) to normalized device coordinates (-1..1, y up).
fn uv_to_ndc(uv: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0);
}

// View-space position of the point at texture coordinate `uv` with device depth `depth`.
//
// For a perspective projection the divisor is w = depth / near, so the result keeps f32's
// relative precision at any view depth: there is no `far − near` term to cancel.
fn view_position(view_from_clip: mat4x4<f32>, uv: vec2<f32>, depth: f32) -> vec3<f32> {
    let clip = view_from_clip * vec4<f32>(uv_to_ndc(uv), depth, 1.0);
    return clip.xyz / clip.w;
}

// The w a view-space point gets in clip space: −z for perspective, 1 for orthographic.
// Screen-space lengths scale with 1 / w.
fn clip_w(clip_from_view: mat4x4<f32>, p: vec3<f32>) -> f32 {
    return clip_from_view[0].w * p.x + clip_from_view[1].w * p.y + clip_from_view[2].w * p.z
        + clip_from_view[3].w;
}

// Linear view depth (distance along −z, positive in front of the camera) of a device depth.
fn view_depth(view_from_clip: mat4x4<f32>, uv: vec2<f32>, depth: f32) -> f32 {
    return -view_position(view_from_clip, uv, depth).z;
}

// A view ray through `uv`: origin on the near plane and a direction toward the scene.
// Perspective rays fan out from the eye, orthographic ones are parallel.
struct ViewRay {
    origin: vec3<f32>,
    direction: vec3<f32>,
}

fn view_ray(view_from_clip: mat4x4<f32>, uv: vec2<f32>) -> ViewRay {
    // Device depth 1 is the near plane; 0.5 lies twice as far for perspective and halfway
    // along the (finite) orthographic depth range. Both are finite, unlike depth 0.
    let near_point = view_position(view_from_clip, uv, 1.0);
    let far_point = view_position(view_from_clip, uv, 0.5);
    return ViewRay(near_point, far_point - near_point);
}

// The frames a temporal history texel's AO averages (0: no history): the low 4 bits of
// its z and w (the texel's layout is in `temporal/temporal.wgsl`).
fn history_frames(t: vec4<u32>) -> u32 {
    return (t.z & 15u) | ((t.w & 15u) << 4u);
}

// Converts an sRGB-encoded value to linear, so that a value written to an sRGB target
// displays as itself.
// The constants are the sRGB transfer function's (IEC 61966-2-1): linear segment below
// 0.04045 with slope 1 / 12.92, above it the offset 0.055 and exponent 2.4.
fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        return c / 12.92;
    }
    return pow((c + 0.055) / 1.055, 2.4);
}

// Per-camera settings. Rust twin: `AoSettingsUniform` (a `ShaderType`, one per camera in a
// dynamic uniform buffer); encase lays it out by WGSL's rules, so field order and types
// must match it exactly. Units: "world" = world units, "px" = full-resolution pixels.
struct AoSettings {
    // Kernel radius R (world), the `radius` setting.
    radius: f32,
    // 1 / R² (world⁻²), precomputed for W(r).
    inv_radius_squared: f32,
    // Falloff strength (unitless, 0..1): W(r) = 1 − falloff · r² / R².
    falloff: f32,
    // sin and cos of the angle bias (the `angle_bias` setting, radians, 0..π/3).
    sin_angle_bias: f32,
    cos_angle_bias: f32,
    // Occlusion multiplier (unitless): AO = 1 − intensity · occlusion.
    intensity: f32,
    // Exponent on the final AO (unitless): AO^power.
    power: f32,
    // Directions per pixel (rays for RayMarched; slices are half as many, rounded up).
    directions: u32,
    // Samples per direction (at most; fewer where the kernel spans fewer texels).
    steps: u32,
    // Half-width of the separable blur (px); 0 switches the blur off.
    blur_radius: i32,
    // Depth-edge sharpness (unitless): a tap's depth weight is exp2(−(Δz / z · sharpness)²),
    // in the blur and in the upsample's depth weight.
    blur_sharpness: f32,
    // 1 / (2σ²) of the blur's spatial Gaussian (px⁻²), σ = (blur_radius + 1) / 2.
    blur_inv_two_sigma_squared: f32,
    // The camera's physical viewport: its size (px), and its top-left corner in
    // render target pixels. The prepass textures and the AO texture Bevy's PBR reads are
    // addressed in target pixels (origin + local pixel); uv and NDC span the viewport.
    size: vec2<u32>,
    origin: vec2<u32>,
    // Pixels per world unit at clip w = 1 (px / world): 0.5 · height · clip_from_view[1][1].
    pixels_per_unit: f32,
    // Footprint clamp (px): `max_footprint` × viewport width; samples farther from the
    // centre are not taken. f32::MAX when the footprint is not clamped.
    max_footprint_px: f32,
    // Bit set of the DEBUG_* flags below (0: the AO itself).
    // DEBUG_SAMPLE_REACH: store the farthest sample's distance / viewport width, not AO.
    // DEBUG_REFINEMENT_MASK: store 0 where dual resolution recomputes AO, 1 elsewhere.
    debug_flags: u32,
    // Half-resolution grid size (texels): ceil(size / 2).
    half_size: vec2<u32>,
    // Dual resolution: a pixel is recomputed where the half-resolution AO's range in its
    // window exceeds `refine_threshold` (AO units, 0..1; always at 0, never at 1, and 1
    // outside Dual); the window spans ±refine_window_radius half-resolution texels (1: 3×3,
    // 2: 5×5).
    refine_threshold: f32,
    refine_window_radius: i32,
    // Depth layers the AO sees (count, 1..8; 1: the prepass depth only).
    layer_count: u32,
    // Pixels the layers extend past each side of the viewport (px, even; 0 without
    // layers): viewport pixel i is layer pixel i + border.
    border: u32,
    // DEBUG_DEPTH_LAYER, DEBUG_LAYER_FACING: the index of the layer shown (0 = first surface; 0 in other views).
    debug_layer: u32,
    // The peel's minimum view-depth gap between layers (world).
    layer_separation: f32,
    // View depth assumed occupied behind a surface whose back was not captured (world;
    // the bitmask and ray-marched estimators).
    thickness: f32,
    // Added (mod 1) to the per-pixel noise's rotation and jitter: 0 for a pattern that
    // stays; a point of a low-discrepancy sequence over the frames where samples may vary
    // in time (`temporal_noise_offset` in uniform.rs).
    noise_offset: vec2<f32>,
    // The sample units (slices, directions, rays) a frame evaluates: every
    // `spread_cycle`-th from `spread_phase` (`SampleSpread`; 0 and 1 evaluate them all).
    spread_phase: u32,
    spread_cycle: u32,
}

// Bits of `debug_flags`, one per debug view (distinct powers of two so they can be tested
// with &): shader defs from the Rust side's DEBUG_* constants (`uniform.rs`).
const DEBUG_SAMPLE_REACH: u32 = #{DEBUG_SAMPLE_REACH}u;
const DEBUG_REFINEMENT_MASK: u32 = #{DEBUG_REFINEMENT_MASK}u;
// Store depth layer `debug_layer` as grey levels, 1 / (1 + z / 8R) (occlusion.wgsl's
// `depth_shade`).
const DEBUG_DEPTH_LAYER: u32 = #{DEBUG_DEPTH_LAYER}u;
// Store the first layer of the whole enlarged frustum, scaled to the viewport, the
// border at half brightness.
const DEBUG_BORDER: u32 = #{DEBUG_BORDER}u;
// Store which way depth layer `debug_layer` faces: 1 front, 0.5 back, 0 nothing.
const DEBUG_LAYER_FACING: u32 = #{DEBUG_LAYER_FACING}u;

// The most workgroups the dual-resolution refine dispatch counts in x: WebGPU's minimum
// of `max_compute_workgroups_per_dimension`, so every adapter accepts the dispatch.
const REFINE_MAX_WORKGROUPS: u32 = 65535u;
