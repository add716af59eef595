// The occlusion stage: the AO of every texel of its grid (or of every pixel on the refine
// list), with the camera's estimator, from the prepass depth and, with MULTI_LAYER, the
// depth layers. The estimators live in modules of their own (`horizon.wgsl`,
// `cosine_horizon.wgsl`, `bitmask.wgsl`, `ray_marched.wgsl`), on what they share
// (`bindings.wgsl`, `kernel.wgsl`, `slices.wgsl`, `intervals.wgsl`); the pipeline's
// `ESTIMATOR_*` shader def imports the one it runs (none: `Horizon`).
//
// With MULTI_LAYER (Bavoil & Sainz 2009), each sample texel offers the depth of every
// layer as a candidate, nearest first. Layer 0 inside the viewport is the prepass depth
// (the peel copies it there), so one layer gives the AO of the prepass alone.
//
// The structure follows NVIDIA's SDK shader (HBAO_PS.hlsl): samples snapped to texel
// centres so xy and z agree, the radius projected to pixels from the view depth, and its
// step computation `numSteps = min(Ns, radius_px)`, `step = radius_px / (numSteps + 1)` so
// the farthest sample is not fully attenuated.

#import bevy_multilayer_ssao::common::{
    SKY_DEPTH, DEBUG_SAMPLE_REACH, DEBUG_REFINEMENT_MASK, DEBUG_DEPTH_LAYER, DEBUG_BORDER,
    DEBUG_LAYER_FACING, view_position, view_ray, clip_w, view_depth,
}
#import bevy_multilayer_ssao::occlusion::bindings::{
    view, settings, ao_output, refine_list, GRID_SCALE, grid_size, load_depth, output_texel,
    border_texels, layer_count, layer_depth, layer_is_back_face,
}
#import bevy_multilayer_ssao::occlusion::kernel::{
    Kernel, interleaved_gradient_noise, unit_stride, view_normal,
}
#ifdef ESTIMATOR_RAY_MARCHED
#import bevy_multilayer_ssao::occlusion::ray_marched::ray_marched_visibility
#else ifdef ESTIMATOR_COSINE_HORIZON
#import bevy_multilayer_ssao::occlusion::cosine_horizon::cosine_horizon_visibility
#else ifdef ESTIMATOR_BITMASK
#import bevy_multilayer_ssao::occlusion::bitmask::bitmask_visibility
#else
#import bevy_multilayer_ssao::occlusion::horizon::horizon_occlusion
#endif

// "Nothing occludes": AO 1, or a reach of 0 in the sample reach debug view.
fn unoccluded() -> f32 {
    return select(1.0, 0.0, (settings.debug_flags & DEBUG_SAMPLE_REACH) != 0u);
}

// Grey level of a depth in the layer debug views: 1 / (1 + z / 8R), 0 for nothing. The 8
// is a display tuning choice: mid grey at eight kernel radii from the eye.
fn depth_shade(t: vec2<i32>, depth: f32) -> f32 {
    if depth <= SKY_DEPTH {
        return 0.0;
    }
    let uv = (vec2<f32>(t * GRID_SCALE) + 0.5) / vec2<f32>(settings.size);
    let z = view_depth(view.view_from_clip, uv, depth);
    return 1.0 / (1.0 + z / (8.0 * settings.radius));
}

// The depth layer and border debug views at grid texel `t`.
fn layer_debug_view(t: vec2<i32>) -> f32 {
    if (settings.debug_flags & DEBUG_BORDER) != 0u {
        // The whole enlarged grid, scaled onto the viewport's.
        let grid = vec2<i32>(grid_size());
        let b = border_texels();
        let enlarged = vec2<f32>(grid + 2 * b);
        let e = vec2<i32>(floor((vec2<f32>(t) + 0.5) * enlarged / vec2<f32>(grid))) - b;
        let shade = depth_shade(e, layer_depth(e, 0u));
        let inside = all(e >= vec2<i32>(0)) && all(e < grid);
        // The border at half brightness (0.5), to tell it from the viewport.
        return select(0.5 * shade, shade, inside);
    }
    let k = min(settings.debug_layer, layer_count() - 1u);
    if (settings.debug_flags & DEBUG_LAYER_FACING) != 0u {
        if layer_depth(t, k) <= SKY_DEPTH {
            return 0.0;
        }
        return select(1.0, 0.5, layer_is_back_face(t, k));
    }
    return depth_shade(t, layer_depth(t, k));
}


// White noise per texel, independent of the interleaved gradient noise: the "lowbias32"
// integer hash (Chris Wellons, 2018) of the packed coordinates.
fn texel_hash(t: vec2<u32>) -> u32 {
    var v = t.x | (t.y << 16u);
    v ^= v >> 16u;
    v *= 0x7feb352du;
    v ^= v >> 15u;
    v *= 0x846ca68bu;
    v ^= v >> 16u;
    return v;
}

// The AO of grid texel `t` (or, in the sample reach debug view, its farthest sample's
// distance as a fraction of the viewport's width).
fn ambient_occlusion(t: vec2<i32>) -> f32 {
    if (settings.debug_flags & (DEBUG_DEPTH_LAYER | DEBUG_BORDER | DEBUG_LAYER_FACING)) != 0u {
        return layer_debug_view(t);
    }
    let depth = load_depth(t);
    if depth <= SKY_DEPTH {
        return unoccluded();
    }
    let size = settings.size;
    let scale = f32(GRID_SCALE);
    let inv_size = 1.0 / vec2<f32>(size);
    // Offsets and radii are in full-resolution pixels; samples snap to grid texels.
    let pixel_center = vec2<f32>(t * GRID_SCALE) + 0.5;
    let p = view_position(view.view_from_clip, pixel_center * inv_size, depth);
    let toward_eye = -normalize(view_ray(view.view_from_clip, pixel_center * inv_size).direction);
    let n = view_normal(t, toward_eye);

    // Project the world radius to pixels at this depth. The 1e-30 floor (near f32's
    // smallest normal, 1.2e-38, so no real w is touched) keeps the divisor positive: a
    // point at or behind the eye gets a huge radius, capped below, never a negative one.
    let w = max(clip_w(view.clip_from_view, p), 1e-30);
    // A kernel wider than the viewport's diagonal would put its samples off screen (and,
    // for huge radii, overflow the integer texel coordinates): spread them over the
    // viewport instead. W(r) still uses the world-space distance.
    let diagonal_px = length(vec2<f32>(size));
    let unclamped_radius_px = settings.radius * settings.pixels_per_unit / w;
    let radius_px = min(unclamped_radius_px, diagonal_px);
    if !(min(radius_px, settings.max_footprint_px) >= scale) {
        // The kernel (or its clamp) covers less than a grid texel, or the projection
        // degenerated: no neighbour can be sampled, so nothing occludes.
        return unoccluded();
    }

    let grid_center = vec2<f32>(t) + 0.5;
    // Offsets into the noise decorrelate its three uses. (47, 17) and (23, 71) are
    // arbitrary, a tuning choice: any shift that does not map the pattern onto itself does.
    // With `noise_offset` the pattern moves every frame (TemporalJitter), so that an
    // accumulation over frames sees other samples, not the same error again.
    let rotation = fract(interleaved_gradient_noise(grid_center) + settings.noise_offset.x);
    let jitter = fract(
        interleaved_gradient_noise(grid_center + vec2<f32>(47.0, 17.0)) + settings.noise_offset.y,
    );
    let dither = interleaved_gradient_noise(grid_center + vec2<f32>(23.0, 71.0));
    // With a `SampleSpread` cycle, the units a pixel evaluates this frame: the cycle's
    // frame, shifted per pixel, so that neighbours evaluate other units in the same frame
    // (the accumulation's neighbourhood clamp then sees the range of the whole set, not
    // one unit's) and each pixel still evaluates every unit once a cycle. The shift must
    // not depend on the rotation, or a frame's units would favour some directions (a crease
    // would come out too dark one frame and too bright the next): interleaved gradient
    // noise shifted by an offset is nearly the rotation plus a constant, so the shift is
    // an integer hash of the texel instead.
    let cycle = unit_stride();
    let unit_shift = texel_hash(vec2<u32>(t)) % cycle;
    let first_unit = (settings.spread_phase + unit_shift) % cycle;

    // The HBAO SDK's step computation, in grid texels. Avoid oversampling when the kernel
    // spans fewer texels than `steps`; divide by steps + 1 so the farthest sample keeps
    // some weight.
    var num_steps = u32(min(f32(settings.steps), radius_px / scale));
    var step_px = radius_px / f32(num_steps + 1u);
    // Footprint clamping (Bavoil & Sainz 2009, as in the SDK's ComputeSteps): where the
    // kernel reaches past the clamp, take only as many steps as fit, dithered per pixel so
    // the count changes without bands, spread over the clamped radius. The jittered
    // offsets reach step · (num_steps + jitter) < step · (num_steps + 1) = radius, so
    // the test is on the radius, not on num_steps · step, which a kernel just wider than
    // the clamp would pass while its last samples land beyond it.
    let max_footprint_px = settings.max_footprint_px;
    if radius_px > max_footprint_px {
        let steps_within_clamp = max_footprint_px / step_px;
        // At least one step, as `max_footprint`'s documentation promises; at most the
        // unclamped count.
        num_steps = clamp(u32(floor(steps_within_clamp + dither)), 1u, num_steps);
        step_px = max_footprint_px / f32(num_steps + 1u);
    }
    let ray_reach = settings.radius * min(radius_px / unclamped_radius_px, 1.0);
    let kernel = Kernel(
        t,
        pixel_center,
        p,
        n,
        toward_eye,
        rotation,
        jitter,
        num_steps,
        step_px,
        ray_reach,
        first_unit,
    );

    // The farthest sample taken, in full-resolution pixels (sample reach debug view).
    var reach_px = 0.0;
#ifdef ESTIMATOR_RAY_MARCHED
    let occlusion = 1.0 - ray_marched_visibility(kernel, &reach_px);
#else ifdef ESTIMATOR_COSINE_HORIZON
    let occlusion = 1.0 - cosine_horizon_visibility(kernel, &reach_px);
#else ifdef ESTIMATOR_BITMASK
    let occlusion = 1.0 - bitmask_visibility(kernel, &reach_px);
#else
    let occlusion = horizon_occlusion(kernel, &reach_px);
#endif

    if (settings.debug_flags & DEBUG_SAMPLE_REACH) != 0u {
        return reach_px / f32(size.x);
    }
    return pow(saturate(1.0 - settings.intensity * occlusion), settings.power);
}

// Every texel of the grid, in workgroups of WORKGROUP_SIZE² (the shader def from
// `src/compute.rs`, which sizes the dispatches).
@compute @workgroup_size(#{WORKGROUP_SIZE}, #{WORKGROUP_SIZE}, 1)
fn occlusion(@builtin(global_invocation_id) global_id: vec3<u32>) {
    if any(global_id.xy >= grid_size()) {
        return;
    }
    let t = vec2<i32>(global_id.xy);
#ifndef HALF_RESOLUTION
    // At full resolution no pixel is refined: the refinement mask is white.
    if (settings.debug_flags & DEBUG_REFINEMENT_MASK) != 0u {
        textureStore(ao_output, output_texel(t), vec4<f32>(1.0));
        return;
    }
#endif
    textureStore(ao_output, output_texel(t), vec4<f32>(ambient_occlusion(t)));
}

// The full-resolution pixels in the refine list (dual resolution), 64 per workgroup.
// The upsample stage caps the dispatch at REFINE_MAX_WORKGROUPS (`common.wgsl`), the
// smallest workgroup count per dimension every GPU allows, so a list longer than
// 64 × 65 535 pixels (a 4K frame refined in full) is walked with a grid stride.
// REFINE_WORKGROUP_SIZE (64) is the shader def from `src/compute.rs`, which the upsample
// counts the workgroups in.
@compute @workgroup_size(#{REFINE_WORKGROUP_SIZE}, 1, 1)
fn refine(
    @builtin(global_invocation_id) global_id: vec3<u32>,
    @builtin(num_workgroups) workgroups: vec3<u32>,
) {
    if (settings.debug_flags & DEBUG_REFINEMENT_MASK) != 0u {
        return;
    }
    // 64: this entry point's workgroup size.
    let stride = workgroups.x * 64u;
    for (var i = global_id.x; i < refine_list.count; i += stride) {
        let packed = refine_list.pixels[i];
        // Unpacks x | y << 16 (the upsample stage's packing).
        let t = vec2<i32>(vec2<u32>(packed & 0xffffu, packed >> 16u));
        textureStore(ao_output, output_texel(t), vec4<f32>(ambient_occlusion(t)));
    }
}
