//! The [`MultiLayerSsao`] camera component, its groups of settings, its presets, the
//! [`AoDebugView`] component, and the one table of ranged fields that clamping,
//! validation and the plugin's warnings all read.

use core::{fmt, ops::RangeInclusive};

use bevy::{
    core_pipeline::prepass::{DepthPrepass, NormalPrepass},
    prelude::*,
};

/// Horizon-based ambient occlusion for a [`Camera3d`].
///
/// Add [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin) to the app and put this
/// component on a 3D camera. The camera then gets ambient occlusion that darkens only
/// Bevy's ambient and indirect light (environment maps, [`AmbientLight`], light probes,
/// lightmaps), never direct light from point, spot or directional lights.
///
/// The component requires [`DepthPrepass`] and [`NormalPrepass`], and adds them. It works
/// with the camera's [`Msaa`](bevy::render::view::Msaa) as it is (Bevy's cameras default
/// to 4×): under MSAA the AO is computed from one sample per pixel of the multisampled
/// prepasses, the one nearest to the camera (see
/// [`MultiLayerSsaoSystems::Resolve`](crate::MultiLayerSsaoSystems::Resolve)), which
/// costs one full-screen pass that reads every sample.
///
/// The settings come in groups, each where it applies: the estimator's own parameters in
/// its [`OcclusionEstimator`] variant, the depth layers' in [`DepthLayers`], the blur's in
/// [`AoBlur`]; what the camera shows is the separate [`AoDebugView`] component. Build
/// it from a preset ([`FAST`](Self::FAST), [`BALANCED`](Self::BALANCED) = the default,
/// [`QUALITY`](Self::QUALITY)) and change single fields or groups with struct update
/// syntax:
///
/// ```
/// # use bevy_multilayer_ssao::{DepthLayers, MultiLayerSsao};
/// let ao = MultiLayerSsao {
///     radius: 0.5,
///     layers: DepthLayers { count: 2, ..MultiLayerSsao::QUALITY.layers },
///     ..MultiLayerSsao::QUALITY
/// };
/// assert!(ao.validate().is_ok());
/// ```
///
/// The samples are rotated and jittered per pixel by a fixed noise pattern, which the blur
/// removes. On a camera with [`TemporalJitter`](bevy::render::camera::TemporalJitter)
/// (which TAA adds), or with [`temporal_frames`](Self::temporal_frames) above 1, the
/// pattern moves every frame, along a low-discrepancy sequence, so that TAA or the
/// accumulation averages different samples rather than the same error; without either
/// the pattern stays, and a still image does not shimmer.
///
/// Every ranged field has a documented range. Out-of-range or non-finite values are
/// clamped into it before rendering, with one warning per camera and field; call
/// [`validate`](Self::validate) to reject them instead.
///
/// # Cost
///
/// The AO pass costs about `directions × steps` depth fetches per pixel (divided by the
/// [`sample_spread`](Self::sample_spread) cycle while accumulating; times the
/// number of [`layers`](DepthLayers::count)), with more arithmetic per fetch for the
/// bitmask and ray-marched [`estimator`](Self::estimator)s; the blur
/// `2 × (2 × radius + 1)` fetches per pixel (see [`AoBlur`]). The pass reads the depth
/// and normal prepasses, which the camera would not otherwise need to render. More than
/// one layer, or a [`border`](DepthLayers::border), adds the peel pass: the camera's
/// opaque meshes drawn once more per layer.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
#[require(DepthPrepass, NormalPrepass)]
pub struct MultiLayerSsao {
    /// World-space radius of the occlusion kernel, in world units.
    ///
    /// Surfaces farther than this from a pixel do not occlude it. Range: `1e-6..=1e6`.
    /// Default: `0.5`. Larger radii cost no more samples, but spread the same samples
    /// over more pixels (noisier, more texture cache misses). On screen the kernel spans
    /// at most the viewport's diagonal, so a huge radius still samples what is visible.
    pub radius: f32,
    /// Number of directions around each pixel along which horizons are searched.
    ///
    /// Range: `1..=32`. Default: `4`. Cost grows linearly.
    pub directions: u32,
    /// Number of depth samples per direction.
    ///
    /// Range: `1..=32`. Default: `8`. Cost grows linearly. Fewer are taken where the
    /// radius covers fewer pixels than this (the HBAO step computation).
    pub steps: u32,
    /// Multiplier on the occlusion: `AO = 1 − intensity · occlusion`, before `power`.
    ///
    /// Range: `0.0..=4.0`. Default: `1.0` (the unscaled estimate). Free.
    pub intensity: f32,
    /// Exponent applied to the final AO: `AO^power`.
    ///
    /// Above 1 darkens and adds contrast. Range: `0.1..=8.0`. Default: `1.0`. Free.
    pub power: f32,
    /// Largest on-screen radius of the kernel, as a fraction of the viewport's width;
    /// `None` for no clamp.
    ///
    /// Near the camera the world-space radius covers many pixels, and samples spread that
    /// far thrash the texture cache. Where the steps (laid out over the projected radius
    /// by the HBAO step computation) would reach past the clamp, only as many as fit
    /// within it are taken, at least one, spread over the clamped radius; the count is
    /// dithered per pixel so it changes without bands. Close-ups then cost fewer, nearer
    /// fetches. This is the footprint clamping of Bavoil & Sainz (2009), who measured 2×
    /// at 10 % and 3.25× at 5 % on close-ups; it loses occlusion from the far part of the
    /// kernel on close surfaces.
    /// Range: `0.0..=1.0` (`0` takes no sample at all). Default: `None`. Saves time only
    /// where the projected radius exceeds the clamp. Without a clamp the kernel still
    /// spans at most the viewport's diagonal.
    pub max_footprint: Option<f32>,
    /// Where the AO is computed: every pixel, one pixel in four, or one in four refined at
    /// full resolution where the AO varies.
    ///
    /// Default: [`AoResolution::DUAL`] ([`FAST`](Self::FAST): [`AoResolution::Half`]).
    /// See [`AoResolution`] for the cost of each.
    pub resolution: AoResolution,
    /// How the samples are turned into occlusion, with the estimator's own parameters:
    /// HBAO's horizons, horizons weighted by the cosine to the normal, a visibility
    /// bitmask, or marched rays.
    ///
    /// Default: [`OcclusionEstimator::COSINE_HORIZON`] (`quality`:
    /// [`OcclusionEstimator::VISIBILITY_BITMASK`]). See [`OcclusionEstimator`] for what
    /// each estimates and costs.
    pub estimator: OcclusionEstimator,
    /// The depth layers the AO sees: how many, how far apart, how they are captured, and
    /// the border around the viewport.
    ///
    /// Default: [`DepthLayers::DEFAULT`] (one layer, no border: no layer is rendered).
    pub layers: DepthLayers,
    /// The depth-aware blur after the AO.
    ///
    /// Default: [`AoBlur::DEFAULT`] (4 pixels).
    pub blur: AoBlur,
    /// The longest history, in frames, that temporal accumulation averages; 0 or 1
    /// switches accumulation off.
    ///
    /// With 2 or more, a compute pass after the AO (before the blur) blends each frame's
    /// AO into a per-camera history, reprojected with the camera's motion vectors: a
    /// pixel's first `n` frames are averaged with equal weights, and from then on the new
    /// frame's weight stays `1 / temporal_frames`. The samples' noise pattern moves every
    /// frame (as with [`TemporalJitter`](bevy::render::camera::TemporalJitter)), so a still
    /// image converges to the mean of `temporal_frames` patterns. The history is dropped
    /// where the surface it reprojects from is not the pixel's (its plane lies more than
    /// two pixels' world size from the pixel's point, or the normals differ by more than
    /// about 25°: a disocclusion), clamped to the range of the current AO in the pixel's
    /// 3 × 3 neighbourhood and dropped where it lies farther outside that range than the
    /// range is wide (AO that changed under a moving object; both widened by the
    /// history's own rounding, under 5e-4), and reset entirely on a
    /// resize, a change of a setting that changes the AO (not the blur's, nor
    /// `temporal_frames`, nor the layers the [automatic count](DepthLayers::auto_count)
    /// picks), or a [`ResetAoHistory`](crate::ResetAoHistory) (a camera cut). The
    /// plane test follows the camera's motion only: a surface that moves along its normal
    /// by more than about two pixels' world size per frame keeps no history and shows each
    /// frame's own AO. The blur runs after it, on the accumulated AO, so a pixel whose
    /// history was just dropped is still smoothed.
    ///
    /// Needs Bevy's [`MotionVectorPrepass`](bevy::core_pipeline::prepass::MotionVectorPrepass),
    /// which the plugin adds to the camera while accumulation is on (it stays when
    /// accumulation is switched off). Range: `0..=64`. Default: `0` (off). Costs one
    /// compute pass of 13 texture reads per pixel and a copy, and 16 bytes per viewport
    /// pixel (two `Rgba16Uint` history textures), which are released when it is switched
    /// off. A [`AoDebugView`] other than the AO is not accumulated.
    pub temporal_frames: u32,
    /// How accumulation spreads the sample set over frames: while
    /// [`temporal_frames`](Self::temporal_frames) is above 1, each frame evaluates a part
    /// of the `directions`, so a pixel's history integrates the whole set at a fraction of
    /// its per-frame cost.
    ///
    /// Default: [`SampleSpread::Auto`] (one slice a frame). Without accumulation every
    /// frame takes the whole set whatever this says. See [`SampleSpread`].
    pub sample_spread: SampleSpread,
}

/// How temporal accumulation spreads [`MultiLayerSsao`]'s sample set over frames.
///
/// The set's units are its slices for `CosineHorizon` and `VisibilityBitmask` (pairs of
/// opposite directions), its directions for `Horizon` and its rays for `RayMarched`. A
/// spread over `n` frames is a cycle: in frame `f` a pixel evaluates the units `i` with
/// `i ≡ f + s (mod n)`, `s` a per-pixel shift (so that neighbours evaluate other units,
/// and the accumulation's neighbourhood clamp sees the range of the whole set), at the
/// rotation and step jitter of the cycle's first frame; the next cycle moves the noise
/// pattern, as accumulation without spreading does every frame. Each frame's occlusion
/// is its units' share scaled by `n` (for the slice estimators, `1 − n · occluded /
/// hemisphere`, the hemisphere summed over all the pixel's slices), so the mean of a
/// cycle is exactly one frame of the whole set, and a surface nothing occludes stays at 1
/// every frame. A frame whose scaled occlusion exceeds 1 (a slice hiding most of the
/// hemisphere while the others hide little) is clipped to black, which biases that
/// pixel's cycle toward bright.
///
/// Costs `1 / n` of the AO pass's samples per frame; the per-frame noise grows, which the
/// [blur](AoBlur) absorbs: it is as wide as configured where a pixel's history is short,
/// and narrows as `σ √(n / frames)` as it grows.
#[derive(Reflect, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[reflect(Default, Debug, PartialEq, Clone)]
pub enum SampleSpread {
    /// Every frame evaluates the whole set.
    Off,
    /// One unit a frame: a cycle as long as the set has units (2 frames for
    /// [`BALANCED`](MultiLayerSsao::BALANCED)'s 2 slices). The default.
    #[default]
    Auto,
    /// A cycle of this many frames, each evaluating every `n`-th unit; at most one frame
    /// per unit is used. Range: [`FRAMES_RANGE`](Self::FRAMES_RANGE), `1..=32`.
    Frames(u32),
}

impl SampleSpread {
    /// Valid range of [`Frames`](Self::Frames), in frames.
    pub const FRAMES_RANGE: RangeInclusive<u32> = 1..=32;
}

/// How [`MultiLayerSsao`] turns its depth samples into occlusion, each variant with the
/// parameters it uses.
///
/// Every estimator takes its samples along `directions` screen-space directions of
/// `steps` samples each, within the world-space radius, from every depth layer; they
/// differ in what they count as blocked and how they weight it. The
/// ray-traced reference of the trade-off report (BENCHMARKS.md) measures the
/// cosine-weighted AO within the radius (the share of cosine-distributed rays that hit
/// something within R), which the last three estimate. BENCHMARKS.md ("Occlusion
/// estimators") gives each one's error and GPU time per scene, at one layer and at three.
///
/// The slice estimators take two parameters, both free:
///
/// - `angle_bias`, in radians: the angle added to the tangent plane before a sample
///   counts as occluding. It hides the false occlusion that tessellation and depth
///   precision cause on flat and curved surfaces. Range:
///   [`ANGLE_BIAS_RANGE`](Self::ANGLE_BIAS_RANGE), `0.0..=π/3` (0° to 60°). The presets
///   use `0.0`, which the trade-off report found best for `CosineHorizon`; the HBAO SDK
///   uses `π/18` (10°) with `Horizon`.
/// - `falloff`: how strongly occlusion fades with distance, the weight of a sample at
///   distance `r` being `W(r) = 1 − falloff · r² / R²`. `1.0` is the HBAO falloff
///   (Bavoil et al. 2008), `0.0` gives full weight up to the radius, as the
///   cosine-weighted reference does. With `CosineHorizon` it pulls each sample's horizon
///   toward the tangent plane by `1 − W(r)`, as XeGTAO does. Range:
///   [`FALLOFF_RANGE`](Self::FALLOFF_RANGE), `0.0..=1.0`. The presets use `0.0`; the HBAO
///   SDK uses `1.0` with `Horizon`.
///
/// The bitmask and the ray marcher take `thickness`, in world units (view depth): how
/// far behind a surface the occupied space is assumed to reach where no back face tells
/// where the object ends (with one layer for every surface, and with layers for a front
/// face whose next layer is not a back face). Light passes behind anything thinner than
/// it. Range: [`THICKNESS_RANGE`](Self::THICKNESS_RANGE), `1e-6..=1e6`. The presets use
/// `0.25` (half the default radius). Free.
#[derive(Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Default, Debug, PartialEq, Clone)]
pub enum OcclusionEstimator {
    /// HBAO (Bavoil, Sainz & Dimitrov 2008): per direction the highest horizon,
    /// everything below it solid, weighted uniformly in the sine of the elevation with
    /// `falloff` and above the tangent plane by `angle_bias`. Estimates the HBAO
    /// definition, which is brighter than cosine-weighted AO. The estimator of version
    /// 0.1; pair it with the HBAO SDK's `angle_bias = π/18` and `falloff = 1.0`
    /// ([`HBAO_SDK`](Self::HBAO_SDK)).
    ///
    /// Every [depth layer](DepthLayers)'s surface is a candidate horizon (Bavoil & Sainz
    /// 2009). Where a hidden occluder reaches down to the surface (a wall behind a pole)
    /// that recovers its occlusion; where a surface seen behind the first floats (an arch,
    /// the far side of a pillar) its horizon closes the gap beneath it, and the layers
    /// make the AO darker than the HBAO definition: on the `nave` test scene 3 layers
    /// raise its mean squared error against the HBAO reference by about 7e-4, where on
    /// `pole_before_crease` they lower it by 1.2e-3 (`layers_never_make_the_ao_worse` in
    /// the GPU tests prints both).
    Horizon {
        /// Angle above the tangent plane below which samples do not occlude, in radians.
        angle_bias: f32,
        /// How strongly occlusion fades with distance, `0.0..=1.0`.
        falloff: f32,
    },
    /// The same horizon search, each slice's occluded arc weighted by the cosine to the
    /// normal projected onto the slice, as in GTAO (Jimenez et al. 2016): estimates the
    /// cosine-weighted AO. Pairs of opposite directions form a slice, so an odd
    /// `directions` is rounded up to even. About the cost of `Horizon`, plus a few
    /// transcendental functions per slice. The default.
    ///
    /// Of the [depth layers](DepthLayers) it reads only the first, with the
    /// [border](DepthLayers::border): a horizon counts everything below it as solid, so
    /// a surface seen behind the first (an object's back, the floor behind it, an arch)
    /// closes the gaps beneath it, and in the trade-off report (BENCHMARKS.md) more layers
    /// made this estimator less accurate on every scene with depth complexity. The layers
    /// behind the first are for `VisibilityBitmask` and `RayMarched`, which model gaps;
    /// with this estimator they are not captured, and a [count](DepthLayers::count) above
    /// 1 gets one warning (see [`layers_read`](Self::layers_read)).
    CosineHorizon {
        /// Angle above the tangent plane below which samples do not occlude, in radians.
        angle_bias: f32,
        /// How strongly occlusion fades with distance, `0.0..=1.0`.
        falloff: f32,
    },
    /// A bitmask of 32 angular sectors per slice (Therrien, Levesque & Gilet 2023),
    /// cosine-weighted: each sample marks the sectors between a surface's front and its
    /// back, the back being the next layer's back face where the layers captured one,
    /// else the front plus `thickness`. Light passes behind thin objects and under gaps.
    /// Slices as in `CosineHorizon`; a little more arithmetic per sample, and with more
    /// than one layer one byte per layer texel for the facing of each surface.
    VisibilityBitmask {
        /// Assumed depth of a surface with no back face behind it, in world units.
        thickness: f32,
    },
    /// Rays in cosine-distributed directions around the normal, `directions` rays of
    /// `steps` points each, marched in view space out to the radius; a ray is blocked at
    /// the first point inside an occupied depth interval of any layer (from a front face
    /// to the next back face, or to the front plus `thickness`). Estimates the
    /// cosine-weighted AO the way the reference does, but from the layers' samples;
    /// noisier than the slice estimators for the same sample count. Facing costs as for
    /// `VisibilityBitmask`.
    RayMarched {
        /// Assumed depth of a surface with no back face behind it, in world units.
        thickness: f32,
    },
}

/// The thickness of the constants [`OcclusionEstimator::VISIBILITY_BITMASK`] and
/// [`OcclusionEstimator::RAY_MARCHED`], in world units: half the default radius.
const PRESET_THICKNESS: f32 = 0.25;

/// An estimator without its parameters: what the shaders are specialized on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum EstimatorKind {
    Horizon,
    CosineHorizon,
    VisibilityBitmask,
    RayMarched,
}

impl EstimatorKind {
    /// The name [`OcclusionEstimator::name`] gives.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::Horizon => "horizon",
            Self::CosineHorizon => "cosine_horizon",
            Self::VisibilityBitmask => "bitmask",
            Self::RayMarched => "ray_marched",
        }
    }
}

impl Default for OcclusionEstimator {
    fn default() -> Self {
        Self::COSINE_HORIZON
    }
}

impl OcclusionEstimator {
    /// [`Horizon`](Self::Horizon) without angle bias or falloff, as the presets set the
    /// slice estimators.
    pub const HORIZON: Self = Self::Horizon {
        angle_bias: 0.0,
        falloff: 0.0,
    };
    /// [`Horizon`](Self::Horizon) with the HBAO SDK's parameters: `angle_bias = π/18`
    /// (10°), `falloff = 1.0`.
    pub const HBAO_SDK: Self = Self::Horizon {
        angle_bias: core::f32::consts::PI / 18.0,
        falloff: 1.0,
    };
    /// [`CosineHorizon`](Self::CosineHorizon) without angle bias or falloff: the
    /// default, and `balanced`'s.
    pub const COSINE_HORIZON: Self = Self::CosineHorizon {
        angle_bias: 0.0,
        falloff: 0.0,
    };
    /// [`VisibilityBitmask`](Self::VisibilityBitmask) with a thickness of 0.25 (half the
    /// default radius): `quality`'s.
    pub const VISIBILITY_BITMASK: Self = Self::VisibilityBitmask {
        thickness: PRESET_THICKNESS,
    };
    /// [`RayMarched`](Self::RayMarched) with a thickness of 0.25.
    pub const RAY_MARCHED: Self = Self::RayMarched {
        thickness: PRESET_THICKNESS,
    };

    /// Every estimator, with the parameters of the constants above.
    pub const ALL: [Self; 4] = [
        Self::HORIZON,
        Self::COSINE_HORIZON,
        Self::VISIBILITY_BITMASK,
        Self::RAY_MARCHED,
    ];

    /// Valid range of the slice estimators' `angle_bias`, in radians.
    pub const ANGLE_BIAS_RANGE: RangeInclusive<f32> = 0.0..=core::f32::consts::FRAC_PI_3;
    /// Valid range of the slice estimators' `falloff`.
    pub const FALLOFF_RANGE: RangeInclusive<f32> = 0.0..=1.0;
    /// Valid range of the bitmask's and the ray marcher's `thickness`, in world units.
    pub const THICKNESS_RANGE: RangeInclusive<f32> = 1e-6..=1e6;

    /// Lower-case name, as used in reports (`horizon`, `cosine_horizon`, `bitmask`,
    /// `ray_marched`).
    pub fn name(self) -> &'static str {
        self.kind().name()
    }

    /// The variant, without its parameters.
    pub(crate) fn kind(self) -> EstimatorKind {
        match self {
            Self::Horizon { .. } => EstimatorKind::Horizon,
            Self::CosineHorizon { .. } => EstimatorKind::CosineHorizon,
            Self::VisibilityBitmask { .. } => EstimatorKind::VisibilityBitmask,
            Self::RayMarched { .. } => EstimatorKind::RayMarched,
        }
    }

    /// Whether the estimator needs to know which way each layer's surface faces.
    pub(crate) fn uses_facing(self) -> bool {
        matches!(
            self,
            Self::VisibilityBitmask { .. } | Self::RayMarched { .. }
        )
    }

    /// The most depth layers the estimator reads: `CosineHorizon` the first (with the
    /// [border](DepthLayers::border)), the others every layer.
    pub fn layers_read(self) -> u32 {
        match self {
            Self::CosineHorizon { .. } => 1,
            _ => *DepthLayers::COUNT_RANGE.end(),
        }
    }

    /// The angle bias the shader receives: the slice estimators' own, 0 for the others,
    /// which do not read it.
    pub(crate) fn angle_bias(self) -> f32 {
        match self {
            Self::Horizon { angle_bias, .. } | Self::CosineHorizon { angle_bias, .. } => angle_bias,
            _ => 0.0,
        }
    }

    /// The falloff the shader receives: the slice estimators' own, 0 for the others.
    pub(crate) fn falloff(self) -> f32 {
        match self {
            Self::Horizon { falloff, .. } | Self::CosineHorizon { falloff, .. } => falloff,
            _ => 0.0,
        }
    }

    /// The thickness the shader receives: the bitmask's and the ray marcher's own, the
    /// presets' 0.25 for the slice estimators, which do not read it.
    pub(crate) fn thickness(self) -> f32 {
        match self {
            Self::VisibilityBitmask { thickness } | Self::RayMarched { thickness } => thickness,
            _ => PRESET_THICKNESS,
        }
    }
}

/// The depth layers [`MultiLayerSsao`] samples, and how they are captured.
///
/// A single depth buffer holds nothing behind the first surface, so surfaces hidden
/// behind a foreground object cannot occlude (missing occlusion behind poles, halos
/// around objects in front of walls). With more than one layer, a depth-peeling pass
/// renders the camera's opaque meshes once per layer (or once for all of them, see
/// [`capture`](Self::capture)), each layer keeping the nearest surface at least
/// [`separation`](Self::separation) behind the previous one, and every sample offers the
/// estimator each layer's surface (Bavoil & Sainz 2009): `Horizon` takes the highest
/// horizon over all of them, `VisibilityBitmask` and `RayMarched` the space they occupy,
/// and `CosineHorizon` only the first (see its docs). Front and back faces are both
/// peeled behind the first layer, so a closed object takes two layers (its front and its
/// back): three layers reach the surface behind it. `StandardMaterial` alpha masks hold in
/// every layer.
///
/// The layers are rendered when there is more than one, or a [`border`](Self::border);
/// every field but `count` and `border` is used only then.
#[derive(Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Default, Debug, PartialEq, Clone)]
pub struct DepthLayers {
    /// Number of depth layers the AO sees, the first surface included; the most it may
    /// reach with [`auto_count`](Self::auto_count).
    ///
    /// Range: `1..=8`. Default: `1` (no peeling pass, no layer texture). Each layer costs
    /// about one more depth prepass (all of the camera's opaque meshes drawn again; the
    /// measured cost per layer is in BENCHMARKS.md, "Depth layers and border"), 4 bytes per
    /// pixel of the layers' size (see [`border`](Self::border)), another 4 per texel of
    /// their half-resolution copy in `Half` and `Dual`, and a depth fetch per sample in
    /// the AO pass. Lightmapped meshes are left out of the layers behind the first and of
    /// the border.
    pub count: u32,
    /// Smallest distance behind the previous layer at which a surface enters the next
    /// one, in world units (view depth).
    ///
    /// Keeps a layer from repeating the previous surface, and skips surfaces too close
    /// behind it to matter, as the deep G-buffer's minimum separation does (Mara et al.
    /// 2016). Range: `1e-6..=1e6`. Default: `0.05`. Free.
    pub separation: f32,
    /// How the layers are captured: one pass per layer (depth peeling), or every layer
    /// in one pass.
    ///
    /// Default: [`LayerCapture::DepthPeeling`]. See [`LayerCapture`] for what each costs;
    /// both give the same layers wherever a texel holds no more surfaces than there are
    /// layers.
    pub capture: LayerCapture,
    /// Whether the number of layers follows the scene, [`count`](Self::count) being the
    /// most it may reach.
    ///
    /// The plugin counts on the GPU how many viewport pixels each layer holds (read back
    /// a frame or two later, like the refined fraction), and from then on samples the
    /// leading layers that each hold more than
    /// [`AUTO_MIN_COVERAGE`](Self::AUTO_MIN_COVERAGE) of the pixels, and captures one
    /// layer more, whose count says when the scene needs more. Where even that one is
    /// covered, it captures and samples every layer up to `count` until the next count.
    /// Layer textures follow the layers captured. The count is the
    /// [`LAYERS_IN_USE`](crate::diagnostics::LAYERS_IN_USE) diagnostic. Default: `false`.
    /// Costs one small compute pass reading every layer once; saves the layers a scene
    /// does not need (a closed object in front of a wall needs three, a room seen from
    /// inside one).
    pub auto_count: bool,
    /// Whether the layers leave out surfaces too far behind every visible point to
    /// occlude one.
    ///
    /// Before the capture, a compute pass reads the prepass depth in tiles of
    /// 16 × 16 pixels and finds, for every layer texel, the farthest view depth that any
    /// visible point whose kernel can reach the texel lies at, plus the
    /// [`radius`](MultiLayerSsao::radius) and the [`separation`](Self::separation). A
    /// kernel's reach is its radius in pixels at the nearest depth of its tile (within
    /// the [`max_footprint`](MultiLayerSsao::max_footprint) clamp and the viewport's
    /// diagonal), and for the ray marcher, whose points nearer the eye than the pixel
    /// project farther out, the projection of such a point, so the bound is
    /// conservative: a surface behind it is farther than the radius from every point
    /// whose samples can land on it, and the estimators give it no weight. The capture
    /// then drops such surfaces, so the layers (and a single pass's lists) hold only
    /// surfaces that can occlude, and the [automatic count](Self::auto_count) counts only
    /// those. Where the estimator tells front faces from back faces
    /// ([`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask),
    /// [`RayMarched`](OcclusionEstimator::RayMarched)), the nearest surface behind the
    /// bound is kept too: it may be the back face that ends a reachable front face.
    ///
    /// Default: `true`. Costs two small compute dispatches over the tiles, 12 bytes per
    /// tile, and one storage read per layer fragment; the AO is the same as without it
    /// wherever the layers held every surface.
    pub skip_unreachable: bool,
    /// Extra pixels rendered around the viewport on every side, so samples near the
    /// screen's edges find the occluders just outside it.
    ///
    /// The layers are rendered with the camera's projection widened to
    /// `(width + 2B) × (height + 2B)` pixels, viewport pixel `i` landing on layer pixel
    /// `i + B`, and the camera's culling frustum is widened alike, so meshes only in the
    /// border are drawn (by every pass of the camera, its main pass included, which
    /// discards them after culling). Any border renders the layers, even with one layer.
    ///
    /// Default: [`LayerBorder::NONE`]. Costs `(1 + 2B / width) · (1 + 2B / height)` times
    /// the layers' pixels.
    pub border: LayerBorder,
}

impl DepthLayers {
    /// One layer, the default separation, depth peeling, no automatic count, the skip
    /// rule on, no border: nothing is rendered beyond Bevy's prepass. The
    /// [`Default`].
    pub const DEFAULT: Self = Self {
        count: 1,
        separation: 0.05,
        capture: LayerCapture::DepthPeeling,
        auto_count: false,
        skip_unreachable: true,
        border: LayerBorder::NONE,
    };

    /// Valid range of [`count`](Self::count).
    pub const COUNT_RANGE: RangeInclusive<u32> = 1..=8;
    /// Valid range of [`separation`](Self::separation), in world units.
    pub const SEPARATION_RANGE: RangeInclusive<f32> = 1e-6..=1e6;
    /// Valid range of [`LayerBorder::Pixels`], in pixels.
    pub const BORDER_RANGE: RangeInclusive<u32> = 0..=1024;
    /// The share of the viewport's pixels a layer must hold for
    /// [`auto_count`](Self::auto_count) to keep sampling it: 1 %, so a layer that
    /// matters to a visible part of the image stays while stray texels (a silhouette's
    /// edge, a sliver behind a seam) do not cost a layer.
    pub const AUTO_MIN_COVERAGE: f32 = 0.01;
}

impl Default for DepthLayers {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The depth-aware separable blur that smooths [`MultiLayerSsao`]'s noise.
#[derive(Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Default, Debug, PartialEq, Clone)]
pub struct AoBlur {
    /// Half-width of the blur, in pixels; `0` switches the blur off.
    ///
    /// Range: `0..=16`. Default: `4`. Costs `2 × (2 × radius + 1)` fetches per pixel and
    /// one extra full-resolution texture when non-zero. While accumulating, a pixel whose
    /// history holds n frames of a [`SampleSpread`] cycle of c frames is blurred with σ
    /// and the radius scaled by `√(c / n)` (at least one tap a side), so converged pixels
    /// keep their creases and read fewer texels.
    pub radius: u32,
    /// How strongly the blur stops at depth edges: a tap whose view depth differs from
    /// the centre's by the fraction `Δz / z` gets the weight `exp2(−(Δz / z · sharpness)²)`.
    ///
    /// Range: `0.0..=1000.0`. Default: `40.0`. `0` blurs across edges. Free.
    pub sharpness: f32,
}

impl AoBlur {
    /// A 4-pixel blur of sharpness 40: the [`Default`], and `balanced`'s.
    pub const DEFAULT: Self = Self {
        radius: 4,
        sharpness: 40.0,
    };
    /// No blur.
    pub const OFF: Self = Self {
        radius: 0,
        ..Self::DEFAULT
    };
    /// Valid range of [`radius`](Self::radius), in pixels.
    pub const RADIUS_RANGE: RangeInclusive<u32> = 0..=16;
    /// Valid range of [`sharpness`](Self::sharpness).
    pub const SHARPNESS_RANGE: RangeInclusive<f32> = 0.0..=1000.0;
}

impl Default for AoBlur {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Where [`MultiLayerSsao`] computes the AO (the dual-resolution half of Bavoil & Sainz
/// 2009).
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq)]
#[reflect(Default, Debug, PartialEq, Clone)]
pub enum AoResolution {
    /// At every pixel. The reference for the other modes.
    #[default]
    Full,
    /// At one pixel of each 2×2 (its depth and normal, never an average), then
    /// joint-bilateral upsampling (Kopf et al. 2007) guided by the full-resolution depth
    /// and normals. About a quarter of the AO pass's cost plus a cheap upsample; loses
    /// thin, high-frequency detail such as grass. Allocates three half-resolution
    /// textures.
    Half,
    /// [`Half`](Self::Half), then AO recomputed at full resolution where the
    /// half-resolution AO varies: at each pixel whose window of half-resolution AO spans
    /// more than `threshold` (max − min). The recomputed pixels are listed on the GPU and
    /// dispatched indirectly, so their cost follows how many there are. Allocates what
    /// `Half` does plus a list of 4 bytes per pixel.
    Dual {
        /// Range above which a pixel is recomputed: `0.0` recomputes every pixel (the
        /// `Full` result), `1.0` none (the `Half` result). Range: `0.0..=1.0`; typical
        /// `0.1`.
        threshold: f32,
        /// The window, in half-resolution texels, around each pixel.
        window: RefinementWindow,
    },
}

impl AoResolution {
    /// `Dual` with the typical threshold 0.1 and a 3×3 window.
    pub const DUAL: Self = Self::Dual {
        threshold: 0.1,
        window: RefinementWindow::Texels3x3,
    };
}

/// The window of half-resolution AO texels that [`AoResolution::Dual`] looks at around
/// each pixel.
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[reflect(Default, Debug, PartialEq, Hash, Clone)]
pub enum RefinementWindow {
    /// 3×3 texels: 9 fetches per pixel.
    #[default]
    Texels3x3,
    /// 5×5 texels: 25 fetches per pixel; refines a wider band around AO edges.
    Texels5x5,
}

impl RefinementWindow {
    /// Half-width of the window in texels (1 or 2).
    pub fn radius(self) -> i32 {
        match self {
            Self::Texels3x3 => 1,
            Self::Texels5x5 => 2,
        }
    }
}

/// How [`MultiLayerSsao`]'s depth layers are captured.
///
/// Both draw the camera's opaque meshes over the widened frustum of the
/// [`border`](DepthLayers::border), with the same vertex shader, culling and alpha masks,
/// and layer 0 inside the viewport is the prepass depth itself. They keep, per texel, the
/// nearest surface at least [`separation`](DepthLayers::separation) behind the
/// previous layer's.
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[reflect(Default, Debug, PartialEq, Hash, Clone)]
pub enum LayerCapture {
    /// Depth peeling (Everitt 2001): the meshes are drawn once per layer, each pass
    /// keeping the nearest surface behind the previous layer with the depth test. Costs
    /// one geometry pass per layer (about one depth prepass each), and needs nothing of
    /// the GPU beyond rendering.
    #[default]
    DepthPeeling,
    /// A k-buffer (Bavoil et al. 2007): the meshes are drawn once, and every fragment is
    /// inserted with storage-buffer atomics into a per-texel list of the `count` nearest
    /// surfaces, which one full-screen pass per layer then turns into the layers. Inside
    /// the viewport, where layer 0 is the prepass, the separation is applied on
    /// insertion: a fragment less than the separation behind the prepass depth is not
    /// inserted (but for the prepass's own surface, whose facing some estimators need).
    /// Between deeper layers it is applied on reading the list, so where a texel holds
    /// more surfaces than list entries, a surface within the separation of a deeper layer
    /// can take the place of one behind it; with fewer, the layers are the peeled ones.
    /// Depths keep 21 of their 23 mantissa bits (relative error below 5 · 10⁻⁷), the
    /// other two hold the facing.
    ///
    /// Costs one geometry pass with an atomic insertion per fragment (a fragment behind a
    /// full list is left out after one load), and `4 × count` bytes per layer pixel for
    /// the list. With one layer (a border alone) the layers are peeled: one pass either
    /// way, and the depth test is cheaper than the list. Needs fragment-shader storage
    /// writes (wgpu's `FRAGMENT_WRITABLE_STORAGE`) and a storage binding that holds the
    /// list; on a GPU without them, or where the list would exceed the largest storage
    /// binding, the layers are peeled instead, with one warning.
    SinglePass,
}

/// How many pixels [`MultiLayerSsao`]'s depth layers extend past each side of the
/// viewport (the guard band of Bavoil & Sainz 2009).
///
/// The pixel count is rounded up to an even number, so the half-resolution grid keeps
/// its alignment, and reduced where the layers would exceed the GPU's largest texture.
#[derive(Reflect, Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[reflect(Default, Debug, PartialEq, Hash, Clone)]
pub enum LayerBorder {
    /// This many pixels on each side. Range: `0..=1024`; `0` is no border.
    Pixels(u32),
    /// As wide as the kernel can reach on screen: with a
    /// [`max_footprint`](MultiLayerSsao::max_footprint), that clamp × width (the step
    /// computation can put the last sample up to one step past the clamp, where it is
    /// skipped). Without one the kernel's reach is unbounded near the
    /// camera, and the border is [`AUTO_FRACTION`](Self::AUTO_FRACTION) × width: samples
    /// beyond it are skipped, as off-screen samples are without a border. (Clamping the
    /// kernel to the border instead would drop the far samples of every close surface,
    /// which in the trade-off report costs more accuracy than the edges gain.)
    Auto,
}

impl LayerBorder {
    /// No border.
    pub const NONE: Self = Self::Pixels(0);
    /// The border [`Auto`](Self::Auto) gives when
    /// [`max_footprint`](MultiLayerSsao::max_footprint) is `None`, as a fraction of the
    /// viewport's width.
    pub const AUTO_FRACTION: f32 = 0.1;
}

impl Default for LayerBorder {
    fn default() -> Self {
        Self::NONE
    }
}

/// What a camera with [`MultiLayerSsao`] shows instead of, or on top of, its lit image.
///
/// A component of its own, beside [`MultiLayerSsao`], so that switching it changes none
/// of the AO's settings (and keeps the [temporal](MultiLayerSsao::temporal_frames)
/// history): a camera without it shows the lit image. A debug view other than
/// [`None`](Self::None) costs one extra full-screen pass; the layer views' index is
/// clamped into the layers there are, with one warning, as
/// [`validate_for`](Self::validate_for) says.
#[derive(Component, Reflect, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[reflect(Component, Default, Debug, PartialEq, Hash, Clone)]
pub enum AoDebugView {
    /// The lit image, with ambient occlusion applied to ambient and indirect light.
    #[default]
    None,
    /// The final ambient occlusion as grey levels: white = unoccluded, black = fully
    /// occluded. Replaces the lit image after tonemapping.
    AmbientOcclusion,
    /// How far from each pixel the farthest sample was taken, as a fraction of the
    /// viewport's width, as grey levels (black = no sample, white = the whole width).
    /// Shows where [`max_footprint`](MultiLayerSsao::max_footprint) cuts the kernel.
    /// Replaces the lit image; the blur is skipped, and an [`AoCapture`](crate::AoCapture)
    /// receives these values instead of the AO.
    SampleReach,
    /// With [`AoResolution::Dual`], the pixels whose AO is recomputed at full
    /// resolution in black, the others in white (white everywhere in the other modes).
    /// Replaces the lit image; the blur is skipped, and an
    /// [`AoCapture`](crate::AoCapture) receives the mask.
    RefinementMask,
    /// Depth layer `k` (0 = the first surface) as grey levels, `1 / (1 + z / 8R)` of the
    /// view depth `z` and the radius `R`: white near the eye, black where the layer holds
    /// no surface. `k` is clamped to the layers there are. Replaces the lit image; the
    /// blur is skipped, and an [`AoCapture`](crate::AoCapture) receives these values.
    DepthLayer(u32),
    /// Which way depth layer `k`'s surface faces: white for a front face, mid grey
    /// (0.5) for a back face, black where the layer holds no surface. Facing is recorded
    /// only with more than one layer and an estimator that tells front from back
    /// ([`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask),
    /// [`RayMarched`](OcclusionEstimator::RayMarched)); otherwise every surface shows as
    /// a front face. `k` is clamped to the layers there are. Replaces the lit image; the
    /// blur is skipped, and an [`AoCapture`](crate::AoCapture) receives these values.
    LayerFacing(u32),
    /// The first layer of the whole enlarged frustum, viewport and border, scaled to fit
    /// the viewport, grey levels as in [`DepthLayer`](Self::DepthLayer), the border at
    /// half brightness. Without a border it is the viewport's first layer. Replaces the
    /// lit image; the blur is skipped.
    Border,
}

impl AoDebugView {
    /// Whether the view shows the ambient occlusion itself (the lit image, or the AO as
    /// grey levels), which the blur and the temporal accumulation then work on.
    pub(crate) fn shows_ao(self) -> bool {
        matches!(self, Self::None | Self::AmbientOcclusion)
    }

    /// Checks the layer index of [`DepthLayer`](Self::DepthLayer) and
    /// [`LayerFacing`](Self::LayerFacing) against the layers `settings` has
    /// (`0..=count − 1`, after the count is clamped into its range); the field is named
    /// `debug_view.layer`. Rendering never needs this: the index is clamped.
    pub fn validate_for(&self, settings: &MultiLayerSsao) -> Result<(), MultiLayerSsaoError> {
        let mut fields = Vec::new();
        self.clamp_reporting(settings, |field| fields.push(field));
        MultiLayerSsaoError::from_fields(fields)
    }

    /// A copy with the layer index clamped into the layers `settings` has.
    pub fn clamped_for(&self, settings: &MultiLayerSsao) -> Self {
        self.clamp_reporting(settings, |_| {})
    }

    pub(crate) fn clamp_reporting(
        &self,
        settings: &MultiLayerSsao,
        mut report: impl FnMut(OutOfRangeField),
    ) -> Self {
        let layers = settings.layers.count.clamp_into(&DepthLayers::COUNT_RANGE);
        let range = 0..=layers - 1;
        let mut layer = |k: u32| {
            if !range.contains(&k) {
                report(OutOfRangeField::new("debug_view.layer", k, &range));
            }
            k.clamp_into(&range)
        };
        match *self {
            Self::DepthLayer(k) => Self::DepthLayer(layer(k)),
            Self::LayerFacing(k) => Self::LayerFacing(layer(k)),
            other => other,
        }
    }
}

impl Default for MultiLayerSsao {
    fn default() -> Self {
        Self::BALANCED
    }
}

impl MultiLayerSsao {
    /// Valid range of [`radius`](Self::radius), in world units.
    pub const RADIUS_RANGE: RangeInclusive<f32> = 1e-6..=1e6;
    /// Valid range of [`directions`](Self::directions).
    pub const DIRECTIONS_RANGE: RangeInclusive<u32> = 1..=32;
    /// Valid range of [`steps`](Self::steps).
    pub const STEPS_RANGE: RangeInclusive<u32> = 1..=32;
    /// Valid range of [`intensity`](Self::intensity).
    pub const INTENSITY_RANGE: RangeInclusive<f32> = 0.0..=4.0;
    /// Valid range of [`power`](Self::power).
    pub const POWER_RANGE: RangeInclusive<f32> = 0.1..=8.0;
    /// Valid range of [`max_footprint`](Self::max_footprint), as a fraction of the
    /// viewport's width.
    pub const MAX_FOOTPRINT_RANGE: RangeInclusive<f32> = 0.0..=1.0;
    /// Valid range of the [`AoResolution::Dual`] threshold.
    pub const THRESHOLD_RANGE: RangeInclusive<f32> = 0.0..=1.0;
    /// Valid range of [`temporal_frames`](Self::temporal_frames), in frames.
    pub const TEMPORAL_FRAMES_RANGE: RangeInclusive<u32> = 0..=64;

    /// [`BALANCED`](Self::BALANCED)'s samples at [`Half`](AoResolution::Half)
    /// resolution: about a quarter of the AO pass, for less detail on thin geometry (see
    /// BENCHMARKS.md).
    pub const FAST: Self = Self {
        resolution: AoResolution::Half,
        ..Self::BALANCED
    };

    /// 4 directions (2 slices) × 8 steps of the
    /// [`CosineHorizon`](OcclusionEstimator::CosineHorizon) estimator, without angle bias
    /// or falloff, at [`Dual`](AoResolution::Dual) resolution (threshold 0.1, 3×3
    /// window), a 4-pixel blur, one layer. The default. The trade-off report
    /// (BENCHMARKS.md) chose the estimator and its parameters: at about HBAO's cost it
    /// estimates the cosine-weighted AO the reference measures, and removes most of
    /// HBAO's brightness bias.
    pub const BALANCED: Self = Self {
        radius: 0.5,
        directions: 4,
        steps: 8,
        intensity: 1.0,
        power: 1.0,
        max_footprint: None,
        resolution: AoResolution::DUAL,
        estimator: OcclusionEstimator::COSINE_HORIZON,
        layers: DepthLayers::DEFAULT,
        blur: AoBlur::DEFAULT,
        temporal_frames: 0,
        sample_spread: SampleSpread::Auto,
    };

    /// 8 directions (4 slices) × 16 steps of the
    /// [`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask) estimator (thickness
    /// 0.25) at [`Dual`](AoResolution::Dual) resolution with a tighter threshold (0.05)
    /// and a 5×5 window, a 6-pixel blur, 3 depth [`layers`](DepthLayers::count) and
    /// [`LayerBorder::Auto`]: the most accurate preset, for stills and fast GPUs. The
    /// bitmask lets the layers count what they occupy (light passes behind thin objects,
    /// hidden occluders count); in the trade-off report (BENCHMARKS.md) it is the most
    /// accurate configuration on the scenes with depth complexity, at several times
    /// `balanced`'s GPU time. See [`gpu_memory`](Self::gpu_memory) for its texture memory.
    pub const QUALITY: Self = Self {
        directions: 8,
        steps: 16,
        resolution: AoResolution::Dual {
            threshold: 0.05,
            window: RefinementWindow::Texels5x5,
        },
        estimator: OcclusionEstimator::VISIBILITY_BITMASK,
        layers: DepthLayers {
            count: 3,
            border: LayerBorder::Auto,
            ..DepthLayers::DEFAULT
        },
        blur: AoBlur {
            radius: 6,
            ..AoBlur::DEFAULT
        },
        ..Self::BALANCED
    };

    /// [`QUALITY`](Self::QUALITY)'s estimator, layers and border, its sample set spread
    /// over frames and accumulated: 8 directions (4 slices) × 8 steps of the
    /// [`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask) estimator, one slice
    /// a frame ([`SampleSpread::Auto`], a 4-frame cycle), accumulated over up to 32 frames
    /// ([`temporal_frames`](Self::temporal_frames)), at `balanced`'s Dual resolution and
    /// blur, which narrows as a pixel's history grows.
    ///
    /// For a camera that rests now and then: on a still camera it converges over a few
    /// cycles; where the camera or an object moves, the pixels whose history is dropped (a
    /// disocclusion, a changed AO) show one frame's slice, blurred. Needs Bevy's motion
    /// vectors, which the plugin adds. Costs a quarter of its sample set per frame (16
    /// samples a pixel, on each of up to 3 layers), the layers' capture, and the
    /// accumulation's pass and 16 bytes per pixel (see
    /// [`temporal_frames`](Self::temporal_frames)). BENCHMARKS.md measures it.
    pub const TEMPORAL: Self = Self {
        directions: 8,
        steps: 8,
        estimator: OcclusionEstimator::VISIBILITY_BITMASK,
        layers: Self::QUALITY.layers,
        temporal_frames: 32,
        sample_spread: SampleSpread::Auto,
        ..Self::BALANCED
    };

    /// The [`FAST`](Self::FAST) preset.
    #[deprecated(since = "0.2.0", note = "use the constant `MultiLayerSsao::FAST`")]
    pub fn fast() -> Self {
        Self::FAST
    }

    /// The [`BALANCED`](Self::BALANCED) preset, which [`Default`] also returns.
    #[deprecated(
        since = "0.2.0",
        note = "use the constant `MultiLayerSsao::BALANCED` or `MultiLayerSsao::default()`"
    )]
    pub fn balanced() -> Self {
        Self::BALANCED
    }

    /// The [`QUALITY`](Self::QUALITY) preset.
    #[deprecated(since = "0.2.0", note = "use the constant `MultiLayerSsao::QUALITY`")]
    pub fn quality() -> Self {
        Self::QUALITY
    }

    /// Whether the blur stage runs: a non-zero radius, and a debug view that shows AO.
    pub(crate) fn blurs(&self, debug_view: AoDebugView) -> bool {
        self.blur.radius > 0 && debug_view.shows_ao()
    }

    /// Whether the settings ask for temporal accumulation (see
    /// [`temporal_frames`](Self::temporal_frames)) under `debug_view`.
    pub(crate) fn accumulates(&self, debug_view: AoDebugView) -> bool {
        self.temporal_frames > 1 && debug_view.shows_ao()
    }

    /// The units of the sample set [`SampleSpread`] spreads: slices for the slice
    /// estimators, directions (rays) for the others.
    pub(crate) fn sample_units(&self) -> u32 {
        match self.estimator {
            OcclusionEstimator::CosineHorizon { .. }
            | OcclusionEstimator::VisibilityBitmask { .. } => self.directions.div_ceil(2),
            _ => self.directions,
        }
    }

    /// The frames of one [`SampleSpread`] cycle while accumulating (1: every frame takes
    /// the whole set), for clamped settings.
    pub(crate) fn spread_cycle(&self) -> u32 {
        let units = self.sample_units().max(1);
        match self.sample_spread {
            SampleSpread::Off => 1,
            SampleSpread::Auto => units,
            SampleSpread::Frames(n) => n.clamp(1, units),
        }
    }

    /// The border in pixels for a viewport `width` pixels wide, rounded up to even,
    /// before any limit of the GPU.
    pub(crate) fn border_pixels(&self, width: u32) -> u32 {
        let pixels = match self.layers.border {
            LayerBorder::Pixels(pixels) => pixels,
            LayerBorder::Auto => {
                let fraction = self.max_footprint.unwrap_or(LayerBorder::AUTO_FRACTION);
                (fraction * width as f32).ceil() as u32
            }
        };
        pixels.next_multiple_of(2)
    }

    /// Whether the depth layers are rendered: more than one layer, or a border.
    pub(crate) fn peels(&self, width: u32) -> bool {
        self.layers.count > 1 || self.border_pixels(width) > 0
    }

    /// Checks every ranged field against its documented range.
    ///
    /// Returns all offending fields at once (see [`MultiLayerSsaoError::fields`]), named
    /// by their path (`radius`, `layers.count`, `estimator.thickness`, …). Rendering never
    /// needs this: out-of-range values are clamped (see [`clamped`](Self::clamped)). A
    /// field is reported exactly when `clamped` changes it.
    pub fn validate(&self) -> Result<(), MultiLayerSsaoError> {
        let mut fields = Vec::new();
        self.clamp_reporting(|field| fields.push(field));
        MultiLayerSsaoError::from_fields(fields)
    }

    /// A copy with every ranged field clamped into its range.
    ///
    /// A non-finite value becomes the default for its field, since it has no nearest
    /// bound that would mean anything (a non-finite footprint clamp becomes `None`).
    pub fn clamped(&self) -> Self {
        self.clamp_reporting(|_| {})
    }

    /// The settings a camera renders with: [`clamped`](Self::clamped), and without the
    /// layers its estimator does not read ([`OcclusionEstimator::layers_read`]), which
    /// are not captured. The layer count of the [automatic count](DepthLayers::auto_count)
    /// is applied on top of this, per frame.
    pub(crate) fn rendered(&self) -> Self {
        let mut settings = self.clamped();
        settings.layers.count = settings.layers.count.min(settings.estimator.layers_read());
        settings
    }

    /// The settings clamped into range by the one table of fields ([`F32_FIELDS`],
    /// [`U32_FIELDS`]), every field outside its range reported on the way.
    /// [`validate`](Self::validate) and [`clamped`](Self::clamped) (and through it the
    /// plugin's warnings) both come from here, so they cannot disagree.
    pub(crate) fn clamp_reporting(&self, mut report: impl FnMut(OutOfRangeField)) -> Self {
        let mut settings = self.clone();
        for field in &F32_FIELDS {
            field.clamp(&mut settings, &mut report);
        }
        for field in &U32_FIELDS {
            field.clamp(&mut settings, &mut report);
        }
        settings
    }
}

/// One ranged field of [`MultiLayerSsao`]: the name it is reported by, its range, the
/// value a non-finite float becomes, and how it is read and written.
struct RangedField<T: 'static> {
    name: &'static str,
    range: RangeInclusive<T>,
    fallback: T,
    /// The field's value, where the settings have it: a variant's field exists only in
    /// its variant, the clamp only when it is `Some`, the border's pixels only for
    /// `Pixels`.
    get: fn(&MultiLayerSsao) -> Option<T>,
    /// Makes the field hold the value, switching to its variant where it has none.
    set: fn(&mut MultiLayerSsao, T),
}

impl<T: RangedValue> RangedField<T> {
    fn clamp(&self, settings: &mut MultiLayerSsao, report: &mut impl FnMut(OutOfRangeField)) {
        let Some(value) = (self.get)(settings) else {
            return;
        };
        // NaN is in no range.
        if self.range.contains(&value) {
            return;
        }
        report(OutOfRangeField::new(self.name, value, &self.range));
        let clamped = if value.is_finite_value() {
            value.clamp_into(&self.range)
        } else {
            self.fallback
        };
        (self.set)(settings, clamped);
    }
}

type S = MultiLayerSsao;
type E = OcclusionEstimator;

/// The float fields, in declaration order.
const F32_FIELDS: [RangedField<f32>; 10] = [
    RangedField {
        name: "radius",
        range: S::RADIUS_RANGE,
        fallback: S::BALANCED.radius,
        get: |s| Some(s.radius),
        set: |s, v| s.radius = v,
    },
    RangedField {
        name: "intensity",
        range: S::INTENSITY_RANGE,
        fallback: S::BALANCED.intensity,
        get: |s| Some(s.intensity),
        set: |s, v| s.intensity = v,
    },
    RangedField {
        name: "power",
        range: S::POWER_RANGE,
        fallback: S::BALANCED.power,
        get: |s| Some(s.power),
        set: |s, v| s.power = v,
    },
    RangedField {
        name: "max_footprint",
        range: S::MAX_FOOTPRINT_RANGE,
        // A non-finite clamp means none.
        fallback: f32::NAN,
        get: |s| s.max_footprint,
        set: |s, v| s.max_footprint = v.is_finite().then_some(v),
    },
    RangedField {
        name: "resolution.threshold",
        range: S::THRESHOLD_RANGE,
        fallback: 0.1,
        get: |s| match s.resolution {
            AoResolution::Dual { threshold, .. } => Some(threshold),
            _ => None,
        },
        set: |s, v| match &mut s.resolution {
            AoResolution::Dual { threshold, .. } => *threshold = v,
            other => {
                *other = AoResolution::Dual {
                    threshold: v,
                    window: RefinementWindow::Texels3x3,
                }
            }
        },
    },
    RangedField {
        name: "estimator.angle_bias",
        range: E::ANGLE_BIAS_RANGE,
        fallback: 0.0,
        get: |s| match s.estimator {
            E::Horizon { angle_bias, .. } | E::CosineHorizon { angle_bias, .. } => Some(angle_bias),
            _ => None,
        },
        set: |s, v| match &mut s.estimator {
            E::Horizon { angle_bias, .. } | E::CosineHorizon { angle_bias, .. } => *angle_bias = v,
            other => {
                *other = E::CosineHorizon {
                    angle_bias: v,
                    falloff: 0.0,
                }
            }
        },
    },
    RangedField {
        name: "estimator.falloff",
        range: E::FALLOFF_RANGE,
        fallback: 0.0,
        get: |s| match s.estimator {
            E::Horizon { falloff, .. } | E::CosineHorizon { falloff, .. } => Some(falloff),
            _ => None,
        },
        set: |s, v| match &mut s.estimator {
            E::Horizon { falloff, .. } | E::CosineHorizon { falloff, .. } => *falloff = v,
            other => {
                *other = E::CosineHorizon {
                    angle_bias: 0.0,
                    falloff: v,
                }
            }
        },
    },
    RangedField {
        name: "estimator.thickness",
        range: E::THICKNESS_RANGE,
        fallback: PRESET_THICKNESS,
        get: |s| match s.estimator {
            E::VisibilityBitmask { thickness } | E::RayMarched { thickness } => Some(thickness),
            _ => None,
        },
        set: |s, v| match &mut s.estimator {
            E::VisibilityBitmask { thickness } | E::RayMarched { thickness } => *thickness = v,
            other => *other = E::VisibilityBitmask { thickness: v },
        },
    },
    RangedField {
        name: "layers.separation",
        range: DepthLayers::SEPARATION_RANGE,
        fallback: DepthLayers::DEFAULT.separation,
        get: |s| Some(s.layers.separation),
        set: |s, v| s.layers.separation = v,
    },
    RangedField {
        name: "blur.sharpness",
        range: AoBlur::SHARPNESS_RANGE,
        fallback: AoBlur::DEFAULT.sharpness,
        get: |s| Some(s.blur.sharpness),
        set: |s, v| s.blur.sharpness = v,
    },
];

/// The integer fields, in declaration order.
const U32_FIELDS: [RangedField<u32>; 7] = [
    RangedField {
        name: "directions",
        range: S::DIRECTIONS_RANGE,
        fallback: S::BALANCED.directions,
        get: |s| Some(s.directions),
        set: |s, v| s.directions = v,
    },
    RangedField {
        name: "steps",
        range: S::STEPS_RANGE,
        fallback: S::BALANCED.steps,
        get: |s| Some(s.steps),
        set: |s, v| s.steps = v,
    },
    RangedField {
        name: "layers.count",
        range: DepthLayers::COUNT_RANGE,
        fallback: DepthLayers::DEFAULT.count,
        get: |s| Some(s.layers.count),
        set: |s, v| s.layers.count = v,
    },
    RangedField {
        name: "layers.border",
        range: DepthLayers::BORDER_RANGE,
        fallback: 0,
        get: |s| match s.layers.border {
            LayerBorder::Pixels(pixels) => Some(pixels),
            LayerBorder::Auto => None,
        },
        set: |s, v| s.layers.border = LayerBorder::Pixels(v),
    },
    RangedField {
        name: "blur.radius",
        range: AoBlur::RADIUS_RANGE,
        fallback: AoBlur::DEFAULT.radius,
        get: |s| Some(s.blur.radius),
        set: |s, v| s.blur.radius = v,
    },
    RangedField {
        name: "temporal_frames",
        range: S::TEMPORAL_FRAMES_RANGE,
        fallback: 0,
        get: |s| Some(s.temporal_frames),
        set: |s, v| s.temporal_frames = v,
    },
    RangedField {
        name: "sample_spread.frames",
        range: SampleSpread::FRAMES_RANGE,
        fallback: 1,
        get: |s| match s.sample_spread {
            SampleSpread::Frames(n) => Some(n),
            _ => None,
        },
        set: |s, v| s.sample_spread = SampleSpread::Frames(v),
    },
];

/// A value a ranged field holds: ordered, printable, and finite or not.
trait RangedValue: PartialOrd + Copy + fmt::Display + 'static {
    fn is_finite_value(self) -> bool;

    /// The value clamped into an inclusive range.
    fn clamp_into(self, range: &RangeInclusive<Self>) -> Self {
        if self < *range.start() {
            *range.start()
        } else if self > *range.end() {
            *range.end()
        } else {
            self
        }
    }
}

impl RangedValue for u32 {
    fn is_finite_value(self) -> bool {
        true
    }
}

impl RangedValue for f32 {
    fn is_finite_value(self) -> bool {
        self.is_finite()
    }
}

/// One field of [`MultiLayerSsao`] (or [`AoDebugView`]) outside its documented range.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OutOfRangeField {
    /// The field's path from the component, as in `layers.count` or `blur.radius`.
    pub name: &'static str,
    /// The offending value, formatted.
    pub value: String,
    /// The accepted range, formatted as `min..=max`.
    pub range: String,
}

impl OutOfRangeField {
    fn new<T: fmt::Display>(name: &'static str, value: T, range: &RangeInclusive<T>) -> Self {
        Self {
            name,
            value: value.to_string(),
            range: format!("{}..={}", range.start(), range.end()),
        }
    }
}

impl fmt::Display for OutOfRangeField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "`{}` = {} is outside {}",
            self.name, self.value, self.range
        )
    }
}

/// The error [`MultiLayerSsao::validate`] returns: every field outside its range.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MultiLayerSsaoError {
    /// The offending fields, floats first, then integers, each in declaration order.
    pub fields: Vec<OutOfRangeField>,
}

impl MultiLayerSsaoError {
    fn from_fields(fields: Vec<OutOfRangeField>) -> Result<(), Self> {
        if fields.is_empty() {
            Ok(())
        } else {
            Err(Self { fields })
        }
    }
}

impl fmt::Display for MultiLayerSsaoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid MultiLayerSsao settings: ")?;
        for (i, field) in self.fields.iter().enumerate() {
            if i > 0 {
                write!(f, "; ")?;
            }
            write!(f, "{field}")?;
        }
        Ok(())
    }
}

impl core::error::Error for MultiLayerSsaoError {}

/// The former name of [`MultiLayerSsaoError`].
#[deprecated(since = "0.2.0", note = "renamed to `MultiLayerSsaoError`")]
pub type SsaoSettingsError = MultiLayerSsaoError;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid() {
        for preset in [
            MultiLayerSsao::FAST,
            MultiLayerSsao::BALANCED,
            MultiLayerSsao::QUALITY,
        ] {
            assert_eq!(preset.validate(), Ok(()));
            assert_eq!(preset.clamped(), preset);
        }
    }

    /// The functions of 0.1 stay for one release and give exactly the constants.
    #[test]
    #[allow(deprecated)]
    fn deprecated_preset_functions_are_the_constants() {
        assert_eq!(MultiLayerSsao::fast(), MultiLayerSsao::FAST);
        assert_eq!(MultiLayerSsao::balanced(), MultiLayerSsao::BALANCED);
        assert_eq!(MultiLayerSsao::quality(), MultiLayerSsao::QUALITY);
        assert_eq!(MultiLayerSsao::default(), MultiLayerSsao::BALANCED);
        assert_eq!(DepthLayers::default(), DepthLayers::DEFAULT);
        assert_eq!(AoBlur::default(), AoBlur::DEFAULT);
        assert_eq!(
            OcclusionEstimator::default(),
            OcclusionEstimator::COSINE_HORIZON
        );
        // The names of 0.1 are aliases of the new ones.
        let _: crate::SsaoResolution = AoResolution::Half;
        let _: crate::SsaoBorder = LayerBorder::Auto;
        let _: crate::SsaoDebugView = AoDebugView::None;
    }

    #[test]
    fn validate_lists_every_bad_field() {
        let bad = MultiLayerSsao {
            radius: -1.0,
            directions: 0,
            power: f32::NAN,
            blur: AoBlur {
                radius: 99,
                ..default()
            },
            ..default()
        };
        let err = bad.validate().unwrap_err();
        let names: Vec<_> = err.fields.iter().map(|f| f.name).collect();
        assert_eq!(names, ["radius", "power", "directions", "blur.radius"]);
        assert!(
            err.to_string()
                .contains("`radius` = -1 is outside 0.000001..=1000000")
        );
    }

    /// A cycle has one frame per unit (`Auto`), at most one per unit (`Frames`), or one
    /// (`Off`): slices for the slice estimators (odd direction counts rounded up),
    /// directions otherwise.
    #[test]
    fn spread_cycles_count_the_units() {
        let with = |estimator, directions, sample_spread| {
            MultiLayerSsao {
                estimator,
                directions,
                sample_spread,
                ..MultiLayerSsao::BALANCED
            }
            .spread_cycle()
        };
        let (cosine, horizon) = (
            OcclusionEstimator::COSINE_HORIZON,
            OcclusionEstimator::HORIZON,
        );
        assert_eq!(with(cosine, 4, SampleSpread::Auto), 2);
        assert_eq!(with(cosine, 5, SampleSpread::Auto), 3);
        assert_eq!(with(horizon, 4, SampleSpread::Auto), 4);
        assert_eq!(
            with(OcclusionEstimator::RAY_MARCHED, 7, SampleSpread::Auto),
            7
        );
        assert_eq!(with(cosine, 8, SampleSpread::Frames(3)), 3);
        assert_eq!(with(cosine, 4, SampleSpread::Frames(32)), 2);
        assert_eq!(with(horizon, 4, SampleSpread::Off), 1);
        assert_eq!(MultiLayerSsao::TEMPORAL.spread_cycle(), 4);
    }

    #[test]
    fn clamped_is_always_valid() {
        let bad = MultiLayerSsao {
            radius: f32::INFINITY,
            directions: u32::MAX,
            steps: 0,
            intensity: f32::NEG_INFINITY,
            power: 0.0,
            max_footprint: Some(-2.0),
            resolution: AoResolution::Dual {
                threshold: f32::NAN,
                window: RefinementWindow::Texels5x5,
            },
            estimator: OcclusionEstimator::RayMarched {
                thickness: f32::NAN,
            },
            layers: DepthLayers {
                count: 0,
                separation: -1.0,
                capture: LayerCapture::SinglePass,
                auto_count: true,
                skip_unreachable: false,
                border: LayerBorder::Pixels(5000),
            },
            blur: AoBlur {
                radius: u32::MAX,
                sharpness: f32::NAN,
            },
            temporal_frames: 1000,
            sample_spread: SampleSpread::Frames(0),
        };
        let fixed = bad.clamped();
        assert_eq!(fixed.temporal_frames, 64);
        assert_eq!(fixed.sample_spread, SampleSpread::Frames(1));
        assert_eq!(fixed.estimator, OcclusionEstimator::RAY_MARCHED);
        assert_eq!(fixed.layers.count, 1);
        assert_eq!(fixed.layers.separation, 1e-6);
        assert_eq!(fixed.layers.border, LayerBorder::Pixels(1024));
        assert_eq!(fixed.max_footprint, Some(0.0));
        assert_eq!(fixed.validate(), Ok(()));
        assert_eq!(fixed.radius, MultiLayerSsao::default().radius);
        assert_eq!(fixed.directions, 32);
        assert_eq!(fixed.steps, 1);
        assert_eq!(fixed.power, 0.1);
        assert_eq!(
            fixed.blur,
            AoBlur {
                radius: 16,
                sharpness: AoBlur::DEFAULT.sharpness
            }
        );
        let horizon = MultiLayerSsao {
            estimator: OcclusionEstimator::Horizon {
                angle_bias: -3.0,
                falloff: 7.0,
            },
            ..default()
        };
        assert_eq!(
            horizon.clamped().estimator,
            OcclusionEstimator::Horizon {
                angle_bias: 0.0,
                falloff: 1.0
            }
        );
        let view = AoDebugView::DepthLayer(3);
        assert_eq!(view.clamped_for(&bad), AoDebugView::DepthLayer(0));
        assert_eq!(view.clamped_for(&bad).validate_for(&bad), Ok(()));
    }

    /// One setting of one field, named as `validate` names it.
    type Edit = (&'static str, Box<dyn Fn(&mut MultiLayerSsao)>);

    /// Every field of the table at both ends of its range, just past them, and (floats)
    /// non-finite.
    fn edits_at_the_range_ends() -> Vec<Edit> {
        let mut edits: Vec<Edit> = Vec::new();
        for field in &F32_FIELDS {
            let (start, end) = (*field.range.start(), *field.range.end());
            for value in [
                start,
                end,
                start.next_down(),
                end.next_up(),
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
            ] {
                let set = field.set;
                edits.push((field.name, Box::new(move |s| set(s, value))));
            }
        }
        for field in &U32_FIELDS {
            let (start, end) = (*field.range.start(), *field.range.end());
            let mut values = vec![start, end, end + 1, u32::MAX];
            if start > 0 {
                values.push(start - 1);
            }
            for value in values {
                let set = field.set;
                edits.push((field.name, Box::new(move |s| set(s, value))));
            }
        }
        edits
    }

    /// `validate` accepts exactly what `clamped` leaves alone, and names the one field
    /// that was changed; this holds for every field of the table at and past both of its
    /// ends, from each preset, and the field reads back as set where it is in range.
    #[test]
    fn validate_accepts_exactly_what_clamped_leaves_alone() {
        let names: Vec<_> = F32_FIELDS
            .iter()
            .map(|f| f.name)
            .chain(U32_FIELDS.iter().map(|f| f.name))
            .collect();
        let edits = edits_at_the_range_ends();
        // Every field of the table is edited.
        for name in &names {
            assert!(edits.iter().any(|(edited, _)| edited == name), "{name}");
        }
        for preset in [MultiLayerSsao::BALANCED, MultiLayerSsao::QUALITY] {
            for (name, edit) in &edits {
                let mut settings = preset.clone();
                edit(&mut settings);
                let clamped = settings.clamped();
                let unchanged = clamped == settings;
                match settings.validate() {
                    Ok(()) => assert!(unchanged, "{name}: valid, yet clamped to {clamped:?}"),
                    Err(error) => {
                        assert!(!unchanged, "{name}: unchanged by clamping, yet {error}");
                        let names: Vec<_> = error.fields.iter().map(|f| f.name).collect();
                        assert_eq!(names, [*name], "{settings:?}");
                    }
                }
                assert_eq!(clamped.validate(), Ok(()), "{name}: {settings:?}");
            }
        }
    }

    /// The layer debug views name one of the layers there are: 0..=2 of 3, and of 1 when
    /// the count itself is out of range (it clamps to 1).
    #[test]
    fn debug_view_layer_follows_the_layer_count() {
        let three = MultiLayerSsao {
            layers: DepthLayers {
                count: 3,
                ..default()
            },
            ..default()
        };
        let none = MultiLayerSsao {
            layers: DepthLayers {
                count: 0,
                ..default()
            },
            ..default()
        };
        let views: [fn(u32) -> AoDebugView; 2] =
            [AoDebugView::DepthLayer, AoDebugView::LayerFacing];
        for view in views {
            for (settings, k, valid) in [
                (&three, 0, true),
                (&three, 2, true),
                (&three, 3, false),
                (&three, u32::MAX, false),
                (&none, 0, true),
                (&none, 1, false),
            ] {
                let debug = view(k);
                let clamped = debug.clamped_for(settings);
                match debug.validate_for(settings) {
                    Ok(()) => assert!(valid && clamped == debug, "{debug:?}"),
                    Err(error) => {
                        assert!(!valid && clamped != debug, "{debug:?}: {error}");
                        assert_eq!(error.fields[0].name, "debug_view.layer");
                    }
                }
                assert_eq!(clamped.validate_for(settings), Ok(()));
            }
        }
        assert_eq!(
            AoDebugView::SampleReach.validate_for(&none),
            Ok(()),
            "only the layer views have a range"
        );
    }

    #[test]
    fn border_pixels_round_up_to_even_and_auto_follows_the_footprint_clamp() {
        let pixels = |border, max_footprint| MultiLayerSsao {
            layers: DepthLayers {
                border,
                ..default()
            },
            max_footprint,
            ..default()
        };
        assert_eq!(pixels(LayerBorder::NONE, None).border_pixels(640), 0);
        assert!(!pixels(LayerBorder::NONE, None).peels(640));
        assert_eq!(pixels(LayerBorder::Pixels(7), None).border_pixels(640), 8);
        assert!(pixels(LayerBorder::Pixels(7), None).peels(640));
        // 10 % of 641 is 64.1: 65, rounded up to 66.
        assert_eq!(pixels(LayerBorder::Auto, None).border_pixels(641), 66);
        assert_eq!(pixels(LayerBorder::Auto, Some(0.05)).border_pixels(640), 32);
        assert_eq!(pixels(LayerBorder::Auto, Some(0.0)).border_pixels(640), 0);
    }
}
