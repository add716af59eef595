//! The settings uniform: a camera's clamped settings as the shaders read them
//! ([`AoSettingsUniform`], whose WGSL twin is `AoSettings` in `src/common.wgsl`), all
//! cameras' in one dynamic uniform buffer, and the bindings every stage's bind groups take
//! from it ([`StageBindings`]).

use bevy::{
    ecs::system::SystemParam,
    prelude::*,
    render::{
        render_resource::{BindingResource, DynamicUniformBuffer, PipelineCache, ShaderType},
        renderer::RenderDevice,
        view::ViewUniforms,
    },
};

use crate::AoTextureFormat;

/// The settings as the shaders see them. Its WGSL twin is `AoSettings` in
/// `src/common.wgsl`: the fields must stay in the same order, with the same types.
///
/// "World units" are the scene's; "pixels" are full-resolution pixels of the camera's
/// physical viewport.
#[derive(ShaderType, Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct AoSettingsUniform {
    /// The kernel radius R, in world units (the `radius` setting).
    pub radius: f32,
    /// 1 / R², in world units⁻², for the falloff weight W(r).
    pub inv_radius_squared: f32,
    /// The falloff strength, unitless (0 to 1): W(r) = 1 − falloff · r² / R².
    pub falloff: f32,
    /// The sine of the angle bias (the `angle_bias` setting, in radians, 0 to π/3).
    pub sin_angle_bias: f32,
    /// The cosine of the angle bias.
    pub cos_angle_bias: f32,
    /// The occlusion multiplier, unitless: AO = 1 − intensity · occlusion.
    pub intensity: f32,
    /// The exponent on the final AO, unitless: AO^power.
    pub power: f32,
    /// Screen-space directions per pixel, a count (rays for the ray-marched estimator;
    /// slices are half as many).
    pub directions: u32,
    /// Samples per direction, a count (at most: fewer where the kernel spans fewer
    /// texels).
    pub steps: u32,
    /// The half-width of the separable blur, in pixels; 0 switches the blur off.
    pub blur_radius: i32,
    /// The depth-edge sharpness, unitless: a tap's depth weight is
    /// exp2(−(Δz / z · sharpness)²), in the blur and in the upsample's depth weight.
    pub blur_sharpness: f32,
    /// 1 / (2σ²) of the blur's spatial Gaussian, in pixels⁻², with
    /// σ = (blur_radius + 1) / 2.
    pub blur_inv_two_sigma_squared: f32,
    /// The physical viewport's size, in pixels.
    pub size: UVec2,
    /// The physical viewport's top-left corner, in render target pixels: the prepass
    /// textures and the AO texture Bevy's PBR reads are addressed at `origin` plus the
    /// viewport pixel.
    pub origin: UVec2,
    /// Pixels per world unit at clip w = 1 (see [`pixels_per_unit`]).
    pub pixels_per_unit: f32,
    /// The footprint clamp, in pixels: `max_footprint` × the viewport width; samples
    /// farther from the centre are not taken. `f32::MAX` when the footprint is not clamped.
    pub max_footprint_px: f32,
    /// A bit set of the `DEBUG_*` flags ([`DEBUG_SAMPLE_REACH`] and the others below); 0
    /// writes the AO itself.
    pub debug_flags: u32,
    /// The half-resolution grid's size, in texels: `ceil(size / 2)` (see [`half_size`]).
    pub half_size: UVec2,
    /// Dual resolution: a pixel is recomputed where the half-resolution AO's range in its
    /// window exceeds this, in AO units (0 to 1: every pixel at 0, none at 1); 1 outside
    /// `Dual`.
    pub refine_threshold: f32,
    /// Dual resolution: the window's radius, in half-resolution texels (1: 3×3, 2: 5×5); 1
    /// outside `Dual`.
    pub refine_window_radius: i32,
    /// The depth layers the AO sees, a count (1 to 8; 1: the prepass depth only).
    pub layer_count: u32,
    /// The pixels the layers extend past each side of the viewport (even; 0 without
    /// layers): viewport pixel `i` is layer pixel `i + border`.
    pub border: u32,
    /// The index of the layer [`DEBUG_DEPTH_LAYER`] shows (0 = the first surface; 0 for
    /// the other views).
    pub debug_layer: u32,
    /// The peel's minimum view-depth gap between layers, in world units.
    pub layer_separation: f32,
    /// The view depth taken to be occupied behind a surface whose back the layers did not
    /// capture, in world units (the bitmask and ray-marched estimators).
    pub thickness: f32,
    /// Added (mod 1) to the noise's rotation and jitter: zero for a static pattern, see
    /// [`temporal_noise_offset`].
    pub noise_offset: Vec2,
    /// The [`SampleSpread`](crate::SampleSpread) cycle's frame: the first sample unit
    /// (slice, direction or ray) this frame evaluates (0 without spreading).
    pub spread_phase: u32,
    /// The frames of a spread cycle: the stride between the units a frame evaluates (1:
    /// every unit, every frame).
    pub spread_cycle: u32,
}

/// The noise offset of frame `frame` for a camera whose samples may vary in time: point
/// `frame mod 1024 + 1` of the Halton sequence in bases 2 and 3, a low-discrepancy sequence
/// whose first N points cover the unit square about as evenly as an N-point grid, and
/// whose first coordinate (the directions' rotation) takes each of the first 2^k frames'
/// 2^k strata of [0, 1) once.
pub(crate) fn temporal_noise_offset(frame: u32) -> Vec2 {
    fn radical_inverse(mut n: u32, base: u32) -> f32 {
        let (mut scale, mut value) = (1.0, 0.0);
        while n > 0 {
            scale /= base as f32;
            value += scale * (n % base) as f32;
            n /= base;
        }
        value
    }
    let n = frame % 1024 + 1;
    Vec2::new(radical_inverse(n, 2), radical_inverse(n, 3))
}

/// [`AoSettingsUniform::debug_flags`]: write the farthest sample's distance instead of the AO.
pub(crate) const DEBUG_SAMPLE_REACH: u32 = 1;
/// [`AoSettingsUniform::debug_flags`]: write the refinement mask instead of the AO.
pub(crate) const DEBUG_REFINEMENT_MASK: u32 = 2;
/// [`AoSettingsUniform::debug_flags`]: write depth layer `debug_layer` instead of the AO.
pub(crate) const DEBUG_DEPTH_LAYER: u32 = 4;
/// [`AoSettingsUniform::debug_flags`]: write the enlarged frustum's first layer instead of the AO.
pub(crate) const DEBUG_BORDER: u32 = 8;
/// [`AoSettingsUniform::debug_flags`]: write which way layer `debug_layer` faces instead of the AO.
pub(crate) const DEBUG_LAYER_FACING: u32 = 16;

/// The half-resolution grid of a `size` viewport: one texel per 2×2 pixels, rounded up.
pub(crate) fn half_size(size: UVec2) -> UVec2 {
    (size + UVec2::ONE) / 2
}

impl AoSettingsUniform {
    /// Builds the uniform for a camera whose physical viewport covers `size` pixels from
    /// `origin` (in render target pixels) and whose projection is `clip_from_view`, from
    /// already clamped settings and debug view; `border` is the layers' border in pixels
    /// (0 without layers).
    pub fn new(
        settings: &crate::MultiLayerSsao,
        debug_view: crate::AoDebugView,
        size: UVec2,
        origin: UVec2,
        clip_from_view: &Mat4,
        border: u32,
    ) -> Self {
        let radius = settings.radius;
        let sigma = (settings.blur.radius as f32 + 1.0) * 0.5;
        let (sin_bias, cos_bias) = settings.estimator.angle_bias().sin_cos();
        Self {
            radius,
            inv_radius_squared: 1.0 / (radius * radius),
            falloff: settings.estimator.falloff(),
            sin_angle_bias: sin_bias,
            cos_angle_bias: cos_bias,
            intensity: settings.intensity,
            power: settings.power,
            directions: settings.directions,
            steps: settings.steps,
            blur_radius: settings.blur.radius as i32,
            blur_sharpness: settings.blur.sharpness,
            blur_inv_two_sigma_squared: 1.0 / (2.0 * sigma * sigma),
            size,
            origin,
            pixels_per_unit: pixels_per_unit(size, clip_from_view),
            max_footprint_px: max_footprint_px(settings, size),
            debug_flags: match debug_view {
                crate::AoDebugView::SampleReach => DEBUG_SAMPLE_REACH,
                crate::AoDebugView::RefinementMask => DEBUG_REFINEMENT_MASK,
                crate::AoDebugView::DepthLayer(_) => DEBUG_DEPTH_LAYER,
                crate::AoDebugView::Border => DEBUG_BORDER,
                crate::AoDebugView::LayerFacing(_) => DEBUG_LAYER_FACING,
                _ => 0,
            },
            half_size: half_size(size),
            refine_threshold: match settings.resolution {
                crate::AoResolution::Dual { threshold, .. } => threshold,
                _ => 1.0,
            },
            refine_window_radius: match settings.resolution {
                crate::AoResolution::Dual { window, .. } => window.radius(),
                _ => 1,
            },
            layer_count: settings.layers.count,
            border,
            debug_layer: match debug_view {
                crate::AoDebugView::DepthLayer(k) | crate::AoDebugView::LayerFacing(k) => k,
                _ => 0,
            },
            layer_separation: settings.layers.separation,
            thickness: settings.estimator.thickness(),
            noise_offset: Vec2::ZERO,
            spread_phase: 0,
            spread_cycle: 1,
        }
    }
}

/// Pixels covered by one world unit at clip `w = 1`: `0.5 · height · clip_from_view[1][1]`.
///
/// Divided by a point's clip `w` (its view depth for perspective, 1 for orthographic) it
/// projects the world-space radius to pixels.
pub(crate) fn pixels_per_unit(size: UVec2, clip_from_view: &Mat4) -> f32 {
    0.5 * size.y as f32 * clip_from_view.y_axis.y.abs()
}

/// The footprint clamp of a `size` viewport in pixels ([`f32::MAX`] without one).
pub(crate) fn max_footprint_px(settings: &crate::MultiLayerSsao, size: UVec2) -> f32 {
    settings
        .max_footprint
        .map_or(f32::MAX, |fraction| fraction * size.x as f32)
}

/// All cameras' [`AoSettingsUniform`]s, in one dynamic uniform buffer.
#[derive(Resource, Default)]
pub(crate) struct AoSettingsUniforms(pub DynamicUniformBuffer<AoSettingsUniform>);

/// What every stage's bind group preparation needs: the device, the pipeline cache, the
/// AO format and the two per-view uniform buffers.
#[derive(SystemParam)]
pub(crate) struct StageBindings<'w> {
    pub device: Res<'w, RenderDevice>,
    pub pipeline_cache: Res<'w, PipelineCache>,
    pub format: Res<'w, AoTextureFormat>,
    view_uniforms: Res<'w, ViewUniforms>,
    settings_uniforms: Res<'w, AoSettingsUniforms>,
}

impl StageBindings<'_> {
    /// The view and settings uniform bindings, once both buffers exist.
    pub fn uniforms(&self) -> Option<(BindingResource<'_>, BindingResource<'_>)> {
        Some((
            self.view_uniforms.uniforms.binding()?,
            self.settings_uniforms.0.binding()?,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_projects_to_pixels_for_perspective_and_orthographic() {
        let size = UVec2::new(320, 180);
        // 90° vertical field of view: the view spans ±1 at depth 1, i.e. 90 px per unit.
        let perspective =
            Mat4::perspective_infinite_reverse_rh(core::f32::consts::FRAC_PI_2, 16.0 / 9.0, 0.1);
        assert!((pixels_per_unit(size, &perspective) - 90.0).abs() < 1e-3);
        // An orthographic view 10 units tall: 18 px per unit.
        let orthographic = Mat4::orthographic_rh(-8.0, 8.0, -5.0, 5.0, 0.0, 100.0);
        assert!((pixels_per_unit(size, &orthographic) - 18.0).abs() < 1e-3);
    }

    /// The first 16 offsets spread over the unit square like a 4 × 4 grid: each quadrant
    /// holds 4 ± 1 of them,
    /// and their rotations take each sixteenth of [0, 1) once.
    #[test]
    fn temporal_noise_offsets_spread_evenly() {
        let points: Vec<Vec2> = (0..16).map(temporal_noise_offset).collect();
        assert!(
            points
                .iter()
                .all(|p| p.cmpge(Vec2::ZERO).all() && p.cmplt(Vec2::ONE).all())
        );
        for quadrant in 0..4 {
            let corner = Vec2::new((quadrant % 2) as f32, (quadrant / 2) as f32) * 0.5;
            let inside = points
                .iter()
                .filter(|p| {
                    let q = **p - corner;
                    q.cmpge(Vec2::ZERO).all() && q.cmplt(Vec2::splat(0.5)).all()
                })
                .count();
            assert!(
                (3..=5).contains(&inside),
                "quadrant {quadrant} holds {inside} of 16"
            );
        }
        let mut sixteenths: Vec<usize> = points.iter().map(|p| (p.x * 16.0) as usize).collect();
        sixteenths.sort();
        assert_eq!(sixteenths, (0..16).collect::<Vec<_>>());
        assert_eq!(temporal_noise_offset(3), temporal_noise_offset(1027));
    }

    /// The uniform's terms are finite, and the angle bias comes back from its sine and
    /// cosine as the shader recovers it (`atan2`), at both ends of its range.
    #[test]
    fn uniform_of_a_preset_is_finite() {
        for angle_bias in [
            0.0,
            core::f32::consts::PI / 18.0,
            core::f32::consts::FRAC_PI_3,
        ] {
            let settings = crate::MultiLayerSsao {
                estimator: crate::OcclusionEstimator::CosineHorizon {
                    angle_bias,
                    falloff: 0.0,
                },
                ..default()
            };
            let u = AoSettingsUniform::new(
                &settings,
                crate::AoDebugView::None,
                UVec2::new(8, 8),
                UVec2::ZERO,
                &Mat4::perspective_infinite_reverse_rh(1.0, 1.0, 0.1),
                0,
            );
            assert!(u.inv_radius_squared.is_finite() && u.blur_inv_two_sigma_squared.is_finite());
            // One f32 rounding of each of sine and cosine: a few 1e-8 of angle.
            let recovered = u.sin_angle_bias.atan2(u.cos_angle_bias);
            assert!(
                (recovered - angle_bias).abs() < 1e-6,
                "angle bias {angle_bias} comes back as {recovered}"
            );
        }
    }
}
