//! The [`MultiLayerSsao`] camera component, its presets and its validation.

use core::{fmt, ops::RangeInclusive};

use bevy::{
    core_pipeline::prepass::{DepthPrepass, NormalPrepass},
    ecs::{lifecycle::HookContext, world::DeferredWorld},
    prelude::*,
    render::view::Msaa,
};

/// Horizon-based ambient occlusion for a [`Camera3d`].
///
/// Add [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin) to the app and put this
/// component on a 3D camera. The camera then gets ambient occlusion that darkens only
/// Bevy's ambient and indirect light (environment maps, [`AmbientLight`], light probes,
/// lightmaps), never direct light from point, spot or directional lights.
///
/// The component requires [`DepthPrepass`], [`NormalPrepass`] and [`Msaa::Off`]: it adds
/// the prepasses, and adding it switches the camera's MSAA off (Bevy's cameras default to
/// 4× MSAA, which this AO does not support yet). A camera whose MSAA is switched back on
/// afterwards renders without ambient occlusion and logs one error.
///
/// Build it from a preset ([`FAST`](Self::FAST), [`BALANCED`](Self::BALANCED) = the
/// default, [`QUALITY`](Self::QUALITY)) and change single fields with struct update syntax:
///
/// ```
/// # use bevy_multilayer_ssao::MultiLayerSsao;
/// let ao = MultiLayerSsao { radius: 0.5, ..MultiLayerSsao::QUALITY };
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
/// Every field has a documented range. Out-of-range or non-finite values are clamped
/// into it before rendering, with one warning per camera and field; call
/// [`validate`](Self::validate) to reject them instead.
///
/// # Cost
///
/// The AO pass costs about `directions × steps` depth fetches per pixel (times the
/// number of [`layers`](Self::layers)), with more arithmetic per fetch for the bitmask and
/// ray-marched [`estimator`](Self::estimator)s; the blur `2 × (2 × blur_radius + 1)` fetches per
/// pixel. The pass reads the depth and normal prepasses, which the camera would not
/// otherwise need to render. More than one layer, or a [`border`](Self::border), adds
/// the peel pass: the camera's opaque meshes drawn once more per layer.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
#[require(DepthPrepass, NormalPrepass, Msaa = Msaa::Off)]
#[component(on_add = switch_msaa_off)]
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
    /// Angle added to the tangent plane before a sample counts as occluding, in radians.
    ///
    /// Hides the false occlusion that tessellation and depth precision cause on flat and
    /// curved surfaces. Range: `0.0..=π/3` (0° to 60°). Default: `0.0`, which the
    /// trade-off report found best for the presets'
    /// [`CosineHorizon`](OcclusionEstimator::CosineHorizon); the HBAO SDK uses `π/18`
    /// (10°) with [`Horizon`](OcclusionEstimator::Horizon). Not used by the bitmask and
    /// ray-marched estimators. Free.
    pub angle_bias: f32,
    /// How strongly occlusion fades with distance: the weight of a sample at distance `r`
    /// is `W(r) = 1 − falloff · r² / R²`.
    ///
    /// `1.0` is the HBAO falloff (Bavoil et al. 2008), `0.0` gives full weight up to the
    /// radius, as the cosine-weighted reference does. With
    /// [`CosineHorizon`](OcclusionEstimator::CosineHorizon) it pulls each sample's horizon
    /// toward the tangent plane by `1 − W(r)`, as XeGTAO does. Range: `0.0..=1.0`.
    /// Default: `0.0` (the HBAO SDK uses `1.0` with
    /// [`Horizon`](OcclusionEstimator::Horizon)). Not used by the bitmask and ray-marched
    /// estimators. Free.
    pub falloff: f32,
    /// Multiplier on the occlusion: `AO = 1 − intensity · occlusion`, before `power`.
    ///
    /// Range: `0.0..=4.0`. Default: `1.0` (the unscaled estimate). Free.
    pub intensity: f32,
    /// Exponent applied to the final AO: `AO^power`.
    ///
    /// Above 1 darkens and adds contrast. Range: `0.1..=8.0`. Default: `1.0`. Free.
    pub power: f32,
    /// Half-width of the depth-aware separable blur, in pixels; `0` switches the blur off.
    ///
    /// Range: `0..=16`. Default: `4`. Costs `2 × (2 × blur_radius + 1)` fetches per pixel
    /// and one extra full-resolution texture when non-zero.
    pub blur_radius: u32,
    /// How strongly the blur stops at depth edges: a tap whose view depth differs from
    /// the centre's by the fraction `Δz / z` gets the weight `exp2(−(Δz / z · sharpness)²)`.
    ///
    /// Range: `0.0..=1000.0`. Default: `40.0`. `0` blurs across edges. Free.
    pub blur_sharpness: f32,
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
    /// Default: [`SsaoResolution::DUAL`] ([`FAST`](Self::FAST): [`SsaoResolution::Half`]).
    /// See [`SsaoResolution`] for the cost of each.
    pub resolution: SsaoResolution,
    /// Number of depth layers the AO sees, the first surface included.
    ///
    /// A single depth buffer holds nothing behind the first surface, so surfaces hidden
    /// behind a foreground object cannot occlude (missing occlusion behind poles, halos
    /// around objects in front of walls). With more than one layer, a depth-peeling pass
    /// renders the camera's opaque meshes once per layer (or once for all of them, see
    /// [`layer_capture`](Self::layer_capture)), each layer keeping the nearest
    /// surface at least [`layer_separation`](Self::layer_separation) behind the previous
    /// one, and every sample takes the highest horizon over all layers (Bavoil & Sainz
    /// 2009). Front and back faces are both peeled behind the first layer, so a closed
    /// object takes two layers (its front and its back): three layers reach the surface
    /// behind it. `StandardMaterial` alpha masks hold in every layer.
    ///
    /// Range: `1..=8`. Default: `1` (no peeling pass, no layer texture). Each layer costs
    /// about one more depth prepass (all of the camera's opaque meshes drawn again; the
    /// measured cost per layer is in BENCHMARKS.md, "Depth layers and border"), 4 bytes per
    /// pixel of the layers' size (see
    /// [`border`](Self::border)), another 4 per texel of their half-resolution copy in
    /// `Half` and `Dual`, and a depth fetch per sample in the AO pass. Lightmapped meshes
    /// are left out of the layers behind the first and of the border.
    pub layers: u32,
    /// Smallest distance behind the previous layer at which a surface enters the next
    /// one, in world units (view depth).
    ///
    /// Keeps a layer from repeating the previous surface, and skips surfaces too close
    /// behind it to matter, as the deep G-buffer's minimum separation does (Mara et al.
    /// 2016). Range: `1e-6..=1e6`. Default: `0.05`. Free.
    pub layer_separation: f32,
    /// How the depth layers are captured: one pass per layer (depth peeling), or every
    /// layer in one pass.
    ///
    /// Only used when the layers are rendered (more than one layer, or a
    /// [`border`](Self::border)). Default: [`LayerCapture::DepthPeeling`]. See
    /// [`LayerCapture`] for what each costs; both give the same layers wherever a texel
    /// holds no more surfaces than there are layers.
    pub layer_capture: LayerCapture,
    /// Whether the number of layers follows the scene, [`layers`](Self::layers) being the
    /// most it may reach.
    ///
    /// The plugin counts on the GPU how many viewport pixels each layer holds (read back
    /// a frame or two later, like the refined fraction), and from then on samples the
    /// leading layers that each hold more than
    /// [`AUTO_LAYER_MIN_COVERAGE`](Self::AUTO_LAYER_MIN_COVERAGE) of the pixels, and
    /// captures one layer more, whose count says when the scene needs more. Where even
    /// that one is covered, it captures and samples every layer up to `layers` until the
    /// next count. Layer textures follow the layers captured. The count is the
    /// [`LAYERS_IN_USE`](crate::diagnostics::LAYERS_IN_USE) diagnostic. Default: `false`.
    /// Costs one small compute pass reading every layer once; saves the layers a scene
    /// does not need (a closed object in front of a wall needs three, a room seen from
    /// inside one).
    pub auto_layers: bool,
    /// Whether the layers leave out surfaces too far behind every visible point to
    /// occlude one.
    ///
    /// Before the capture, a compute pass reads the prepass depth in tiles of
    /// 16 × 16 pixels and finds, for every layer texel, the farthest view depth that any
    /// visible point whose kernel can reach the texel lies at, plus
    /// [`radius`](Self::radius) and [`layer_separation`](Self::layer_separation). A
    /// kernel's reach is its radius in pixels at the nearest depth of its tile (within
    /// the [`max_footprint`](Self::max_footprint) clamp and the viewport's diagonal), so
    /// the bound is conservative: a surface behind it is farther than `radius` from every
    /// point whose samples can land on it, and the estimators give it no weight. The
    /// capture then drops such surfaces, so the layers (and a single pass's lists) hold
    /// only surfaces that can occlude, and the [automatic count](Self::auto_layers) counts
    /// only those. Where the estimator tells front faces from back faces
    /// ([`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask),
    /// [`RayMarched`](OcclusionEstimator::RayMarched)), the nearest surface behind the
    /// bound is kept too: it may be the back face that ends a reachable front face.
    ///
    /// Only used when the layers are rendered. Default: `true`. Costs two small compute
    /// dispatches over the tiles, 12 bytes per tile, and one storage read per layer
    /// fragment; the AO is the same as without it wherever the layers held every surface.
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
    /// Default: [`SsaoBorder::NONE`]. Costs `(1 + 2B / width) · (1 + 2B / height)` times
    /// the layers' pixels.
    pub border: SsaoBorder,
    /// How the samples are turned into occlusion: HBAO's horizons, horizons weighted by
    /// the cosine to the normal, a visibility bitmask, or marched rays.
    ///
    /// Default: [`OcclusionEstimator::CosineHorizon`] (`quality`:
    /// [`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask)). See
    /// [`OcclusionEstimator`] for what each estimates and costs.
    pub estimator: OcclusionEstimator,
    /// How far behind a surface the occupied space is assumed to reach, in world units
    /// (view depth), where no back face tells where the object ends.
    ///
    /// Only [`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask) and
    /// [`RayMarched`](OcclusionEstimator::RayMarched) use it: with one layer for every
    /// surface, and with layers for a front face whose next layer is not a back face.
    /// Light passes behind anything thinner than it. Range: `1e-6..=1e6`. Default:
    /// `0.25` (half the default radius). Free.
    pub thickness: f32,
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
    /// range is wide (AO that changed under a moving object), and reset entirely on a
    /// resize, a change of a setting that changes the AO (not the blur's, nor
    /// `temporal_frames`, nor the layers the [automatic count](Self::auto_layers)
    /// picks), or a [`ResetSsaoHistory`](crate::ResetSsaoHistory) (a camera cut). The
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
    /// off. A [`debug_view`](Self::debug_view) other than the AO is not accumulated.
    pub temporal_frames: u32,
    /// What the camera shows: the lit image, or a debug view.
    ///
    /// Default: [`SsaoDebugView::None`]. A debug view costs one extra full-screen pass.
    pub debug_view: SsaoDebugView,
}

/// How [`MultiLayerSsao`] turns its depth samples into occlusion.
///
/// Every estimator takes its samples along `directions` screen-space directions of
/// `steps` samples each, within the world-space radius, from every depth layer; they
/// differ in what they count as blocked and how they weight it. The
/// ray-traced reference of the trade-off report (BENCHMARKS.md) measures the
/// cosine-weighted AO within the radius (the share of cosine-distributed rays that hit
/// something within R), which the last three estimate. BENCHMARKS.md ("Occlusion
/// estimators") gives each one's error and GPU time per scene, at one layer and at three.
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[reflect(Default, Debug, PartialEq, Hash, Clone)]
pub enum OcclusionEstimator {
    /// HBAO (Bavoil, Sainz & Dimitrov 2008): per direction the highest horizon,
    /// everything below it solid, weighted uniformly in the sine of the elevation with
    /// [`falloff`](MultiLayerSsao::falloff) and above the tangent plane by
    /// [`angle_bias`](MultiLayerSsao::angle_bias). Estimates the HBAO definition, which
    /// is brighter than cosine-weighted AO. The estimator of version 0.1; pair it with the HBAO
    /// SDK's `angle_bias = π/18` and `falloff = 1.0`.
    Horizon,
    /// The same horizon search, each slice's occluded arc weighted by the cosine to the
    /// normal projected onto the slice, as in GTAO (Jimenez et al. 2016): estimates the
    /// cosine-weighted AO. Pairs of opposite directions form a slice, so an odd
    /// `directions` is rounded up to even. About the cost of `Horizon`, plus a few
    /// transcendental functions per slice. The default.
    #[default]
    CosineHorizon,
    /// A bitmask of 32 angular sectors per slice (Therrien, Levesque & Gilet 2023),
    /// cosine-weighted: each sample marks the sectors between a surface's front and its
    /// back, the back being the next layer's back face where the layers captured one,
    /// else the front plus [`thickness`](MultiLayerSsao::thickness). Light passes behind
    /// thin objects and under gaps. Slices as in `CosineHorizon`; a little more
    /// arithmetic per sample, and with more than one layer one byte per layer texel for
    /// the facing of each surface.
    VisibilityBitmask,
    /// Rays in cosine-distributed directions around the normal, `directions` rays of
    /// `steps` points each, marched in view space out to the radius; a ray is blocked at
    /// the first point inside an occupied depth interval of any layer (from a front face
    /// to the next back face, or to the front plus
    /// [`thickness`](MultiLayerSsao::thickness)). Estimates the cosine-weighted AO the
    /// way the reference does, but from the layers' samples; noisier than the slice
    /// estimators for the same sample count. Facing costs as for `VisibilityBitmask`.
    RayMarched,
}

impl OcclusionEstimator {
    /// Every estimator.
    pub const ALL: [Self; 4] = [
        Self::Horizon,
        Self::CosineHorizon,
        Self::VisibilityBitmask,
        Self::RayMarched,
    ];

    /// Lower-case name, as used in reports (`horizon`, `cosine_horizon`, `bitmask`,
    /// `ray_marched`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Horizon => "horizon",
            Self::CosineHorizon => "cosine_horizon",
            Self::VisibilityBitmask => "bitmask",
            Self::RayMarched => "ray_marched",
        }
    }

    /// Whether the estimator needs to know which way each layer's surface faces.
    pub(crate) fn uses_facing(self) -> bool {
        matches!(self, Self::VisibilityBitmask | Self::RayMarched)
    }
}

/// Where [`MultiLayerSsao`] computes the AO (the dual-resolution half of Bavoil & Sainz
/// 2009).
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq)]
#[reflect(Default, Debug, PartialEq, Clone)]
pub enum SsaoResolution {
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

impl SsaoResolution {
    /// `Dual` with the typical threshold 0.1 and a 3×3 window.
    pub const DUAL: Self = Self::Dual {
        threshold: 0.1,
        window: RefinementWindow::Texels3x3,
    };
}

/// The window of half-resolution AO texels that [`SsaoResolution::Dual`] looks at around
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
/// [`border`](MultiLayerSsao::border), with the same vertex shader, culling and alpha masks,
/// and layer 0 inside the viewport is the prepass depth itself. They keep, per texel, the
/// nearest surface at least [`layer_separation`](MultiLayerSsao::layer_separation) behind the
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
    /// inserted with storage-buffer atomics into a per-texel list of the `layers` nearest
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
    /// full list is left out after one load), and `4 × layers` bytes per layer pixel for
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
pub enum SsaoBorder {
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

impl SsaoBorder {
    /// No border.
    pub const NONE: Self = Self::Pixels(0);
    /// The border [`Auto`](Self::Auto) gives when
    /// [`max_footprint`](MultiLayerSsao::max_footprint) is `None`, as a fraction of the
    /// viewport's width.
    pub const AUTO_FRACTION: f32 = 0.1;
}

impl Default for SsaoBorder {
    fn default() -> Self {
        Self::NONE
    }
}

/// What a camera with [`MultiLayerSsao`] shows instead of, or on top of, its lit image.
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[reflect(Default, Debug, PartialEq, Hash, Clone)]
pub enum SsaoDebugView {
    /// The lit image, with ambient occlusion applied to ambient and indirect light.
    #[default]
    None,
    /// The final ambient occlusion as grey levels: white = unoccluded, black = fully
    /// occluded. Replaces the lit image after tonemapping.
    AmbientOcclusion,
    /// How far from each pixel the farthest sample was taken, as a fraction of the
    /// viewport's width, as grey levels (black = no sample, white = the whole width).
    /// Shows where [`max_footprint`](MultiLayerSsao::max_footprint) cuts the kernel.
    /// Replaces the lit image; the blur is skipped, and an [`SsaoCapture`](crate::SsaoCapture)
    /// receives these values instead of the AO.
    SampleReach,
    /// With [`SsaoResolution::Dual`], the pixels whose AO is recomputed at full
    /// resolution in black, the others in white (white everywhere in the other modes).
    /// Replaces the lit image; the blur is skipped, and an
    /// [`SsaoCapture`](crate::SsaoCapture) receives the mask.
    RefinementMask,
    /// Depth layer `k` (0 = the first surface) as grey levels, `1 / (1 + z / 8R)` of the
    /// view depth `z` and the radius `R`: white near the eye, black where the layer holds
    /// no surface. `k` is clamped to the layers there are. Replaces the lit image; the
    /// blur is skipped, and an [`SsaoCapture`](crate::SsaoCapture) receives these values.
    DepthLayer(u32),
    /// Which way depth layer `k`'s surface faces: white for a front face, mid grey
    /// (0.5) for a back face, black where the layer holds no surface. Facing is recorded
    /// only with more than one layer and an estimator that tells front from back
    /// ([`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask),
    /// [`RayMarched`](OcclusionEstimator::RayMarched)); otherwise every surface shows as
    /// a front face. `k` is clamped to the layers there are. Replaces the lit image; the
    /// blur is skipped, and an [`SsaoCapture`](crate::SsaoCapture) receives these values.
    LayerFacing(u32),
    /// The first layer of the whole enlarged frustum, viewport and border, scaled to fit
    /// the viewport, grey levels as in [`DepthLayer`](Self::DepthLayer), the border at
    /// half brightness. Without a border it is the viewport's first layer. Replaces the
    /// lit image; the blur is skipped.
    Border,
}

/// MSAA is not supported yet, and `Camera3d` brings 4× MSAA as a required component, which
/// our own requirement cannot override: switch it off when the component is added.
fn switch_msaa_off(mut world: DeferredWorld, context: HookContext) {
    world.commands().entity(context.entity).insert(Msaa::Off);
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
    /// Valid range of [`angle_bias`](Self::angle_bias), in radians.
    pub const ANGLE_BIAS_RANGE: RangeInclusive<f32> = 0.0..=core::f32::consts::FRAC_PI_3;
    /// Valid range of [`falloff`](Self::falloff).
    pub const FALLOFF_RANGE: RangeInclusive<f32> = 0.0..=1.0;
    /// Valid range of [`intensity`](Self::intensity).
    pub const INTENSITY_RANGE: RangeInclusive<f32> = 0.0..=4.0;
    /// Valid range of [`power`](Self::power).
    pub const POWER_RANGE: RangeInclusive<f32> = 0.1..=8.0;
    /// Valid range of [`blur_radius`](Self::blur_radius), in pixels.
    pub const BLUR_RADIUS_RANGE: RangeInclusive<u32> = 0..=16;
    /// Valid range of [`blur_sharpness`](Self::blur_sharpness).
    pub const BLUR_SHARPNESS_RANGE: RangeInclusive<f32> = 0.0..=1000.0;
    /// Valid range of [`max_footprint`](Self::max_footprint), as a fraction of the
    /// viewport's width.
    pub const MAX_FOOTPRINT_RANGE: RangeInclusive<f32> = 0.0..=1.0;
    /// Valid range of the [`SsaoResolution::Dual`] threshold.
    pub const THRESHOLD_RANGE: RangeInclusive<f32> = 0.0..=1.0;
    /// Valid range of [`layers`](Self::layers).
    pub const LAYERS_RANGE: RangeInclusive<u32> = 1..=8;
    /// Valid range of [`layer_separation`](Self::layer_separation), in world units.
    pub const LAYER_SEPARATION_RANGE: RangeInclusive<f32> = 1e-6..=1e6;
    /// The share of the viewport's pixels a layer must hold for
    /// [`auto_layers`](Self::auto_layers) to keep sampling it: 1 %, so a layer that
    /// matters to a visible part of the image stays while stray texels (a silhouette's
    /// edge, a sliver behind a seam) do not cost a layer.
    pub const AUTO_LAYER_MIN_COVERAGE: f32 = 0.01;
    /// Valid range of [`thickness`](Self::thickness), in world units.
    pub const THICKNESS_RANGE: RangeInclusive<f32> = 1e-6..=1e6;
    /// Valid range of [`temporal_frames`](Self::temporal_frames), in frames.
    pub const TEMPORAL_FRAMES_RANGE: RangeInclusive<u32> = 0..=64;
    /// Valid range of [`SsaoBorder::Pixels`], in pixels.
    pub const BORDER_RANGE: RangeInclusive<u32> = 0..=1024;

    /// [`BALANCED`](Self::BALANCED)'s samples at [`Half`](SsaoResolution::Half)
    /// resolution: about a quarter of the AO pass, for less detail on thin geometry (see
    /// BENCHMARKS.md).
    pub const FAST: Self = Self {
        resolution: SsaoResolution::Half,
        ..Self::BALANCED
    };

    /// 4 directions (2 slices) × 8 steps of the
    /// [`CosineHorizon`](OcclusionEstimator::CosineHorizon) estimator, without angle bias
    /// or falloff, at [`Dual`](SsaoResolution::Dual) resolution (threshold 0.1, 3×3
    /// window), a 4-pixel blur. The default. The trade-off report (BENCHMARKS.md) chose the
    /// estimator and its parameters: at about HBAO's cost it estimates the cosine-weighted
    /// AO the reference measures, and removes most of HBAO's brightness bias.
    pub const BALANCED: Self = Self {
        radius: 0.5,
        directions: 4,
        steps: 8,
        angle_bias: 0.0,
        falloff: 0.0,
        intensity: 1.0,
        power: 1.0,
        blur_radius: 4,
        blur_sharpness: 40.0,
        max_footprint: None,
        resolution: SsaoResolution::DUAL,
        layers: 1,
        layer_separation: 0.05,
        layer_capture: LayerCapture::DepthPeeling,
        auto_layers: false,
        skip_unreachable: true,
        border: SsaoBorder::NONE,
        estimator: OcclusionEstimator::CosineHorizon,
        thickness: 0.25,
        temporal_frames: 0,
        debug_view: SsaoDebugView::None,
    };

    /// 8 directions (4 slices) × 16 steps of the
    /// [`VisibilityBitmask`](OcclusionEstimator::VisibilityBitmask) estimator at
    /// [`Dual`](SsaoResolution::Dual) resolution with a tighter threshold (0.05) and a 5×5
    /// window, a 6-pixel blur, 3 depth [`layers`](Self::layers) and [`SsaoBorder::Auto`]:
    /// the most accurate preset, for stills and fast GPUs. The bitmask lets the layers
    /// count what they occupy (light passes behind thin objects, hidden occluders count);
    /// in the trade-off report (BENCHMARKS.md) it is the most accurate configuration on the
    /// scenes with depth complexity, at several times `balanced`'s GPU time. See
    /// [`gpu_memory`](Self::gpu_memory) for its texture memory.
    pub const QUALITY: Self = Self {
        directions: 8,
        steps: 16,
        blur_radius: 6,
        resolution: SsaoResolution::Dual {
            threshold: 0.05,
            window: RefinementWindow::Texels5x5,
        },
        layers: 3,
        border: SsaoBorder::Auto,
        estimator: OcclusionEstimator::VisibilityBitmask,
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
    pub(crate) fn blurs(&self) -> bool {
        self.blur_radius > 0
            && matches!(
                self.debug_view,
                SsaoDebugView::None | SsaoDebugView::AmbientOcclusion
            )
    }

    /// Whether the settings ask for temporal accumulation (see
    /// [`temporal_frames`](Self::temporal_frames)).
    pub(crate) fn accumulates(&self) -> bool {
        self.temporal_frames > 1
            && matches!(
                self.debug_view,
                SsaoDebugView::None | SsaoDebugView::AmbientOcclusion
            )
    }

    /// The border in pixels for a viewport `width` pixels wide, rounded up to even,
    /// before any limit of the GPU.
    pub(crate) fn border_pixels(&self, width: u32) -> u32 {
        let pixels = match self.border {
            SsaoBorder::Pixels(pixels) => pixels,
            SsaoBorder::Auto => {
                let fraction = self.max_footprint.unwrap_or(SsaoBorder::AUTO_FRACTION);
                (fraction * width as f32).ceil() as u32
            }
        };
        pixels.next_multiple_of(2)
    }

    /// Whether the depth layers are rendered: more than one layer, or a border.
    pub(crate) fn peels(&self, width: u32) -> bool {
        self.layers > 1 || self.border_pixels(width) > 0
    }

    /// Checks every field against its documented range.
    ///
    /// Returns all offending fields at once (see [`MultiLayerSsaoError::fields`]).
    /// Rendering never needs this: out-of-range values are clamped (see
    /// [`clamped`](Self::clamped)). A field is reported exactly when `clamped` changes it.
    pub fn validate(&self) -> Result<(), MultiLayerSsaoError> {
        let mut fields = Vec::new();
        self.clamp_reporting(|field| fields.push(field));
        if fields.is_empty() {
            Ok(())
        } else {
            Err(MultiLayerSsaoError { fields })
        }
    }

    /// A copy with every field clamped into its range.
    ///
    /// A non-finite value becomes the default for its field, since it has no nearest
    /// bound that would mean anything.
    pub fn clamped(&self) -> Self {
        self.clamp_reporting(|_| {})
    }

    /// The one table of fields and ranges: the settings clamped into range, every field
    /// outside its range reported on the way. [`validate`](Self::validate) and
    /// [`clamped`](Self::clamped) (and through it the plugin's warnings) both come from
    /// here, so they cannot disagree.
    fn clamp_reporting(&self, mut report: impl FnMut(OutOfRangeField)) -> Self {
        let default = Self::default();
        let mut f32_field =
            |name: &'static str, value: f32, range: RangeInclusive<f32>, fallback| {
                // NaN is in no range.
                if !range.contains(&value) {
                    report(OutOfRangeField::new(name, value, &range));
                }
                clamp_f32(value, range, fallback)
            };
        let radius = f32_field("radius", self.radius, Self::RADIUS_RANGE, default.radius);
        let angle_bias = f32_field(
            "angle_bias",
            self.angle_bias,
            Self::ANGLE_BIAS_RANGE,
            default.angle_bias,
        );
        let falloff = f32_field(
            "falloff",
            self.falloff,
            Self::FALLOFF_RANGE,
            default.falloff,
        );
        let intensity = f32_field(
            "intensity",
            self.intensity,
            Self::INTENSITY_RANGE,
            default.intensity,
        );
        let power = f32_field("power", self.power, Self::POWER_RANGE, default.power);
        let blur_sharpness = f32_field(
            "blur_sharpness",
            self.blur_sharpness,
            Self::BLUR_SHARPNESS_RANGE,
            default.blur_sharpness,
        );
        // A non-finite clamp means none.
        let max_footprint = self.max_footprint.and_then(|value| {
            let clamped = f32_field("max_footprint", value, Self::MAX_FOOTPRINT_RANGE, f32::NAN);
            clamped.is_finite().then_some(clamped)
        });
        let resolution = match self.resolution {
            SsaoResolution::Dual { threshold, window } => SsaoResolution::Dual {
                threshold: f32_field(
                    "resolution.threshold",
                    threshold,
                    Self::THRESHOLD_RANGE,
                    0.1,
                ),
                window,
            },
            other => other,
        };
        let layer_separation = f32_field(
            "layer_separation",
            self.layer_separation,
            Self::LAYER_SEPARATION_RANGE,
            default.layer_separation,
        );
        let thickness = f32_field(
            "thickness",
            self.thickness,
            Self::THICKNESS_RANGE,
            default.thickness,
        );
        let mut u32_field = |name: &'static str, value: u32, range: RangeInclusive<u32>| {
            if !range.contains(&value) {
                report(OutOfRangeField::new(name, value, &range));
            }
            value.clamp_into(&range)
        };
        let directions = u32_field("directions", self.directions, Self::DIRECTIONS_RANGE);
        let steps = u32_field("steps", self.steps, Self::STEPS_RANGE);
        let blur_radius = u32_field("blur_radius", self.blur_radius, Self::BLUR_RADIUS_RANGE);
        let layers = u32_field("layers", self.layers, Self::LAYERS_RANGE);
        let border = match self.border {
            SsaoBorder::Pixels(pixels) => {
                SsaoBorder::Pixels(u32_field("border", pixels, Self::BORDER_RANGE))
            }
            SsaoBorder::Auto => SsaoBorder::Auto,
        };
        let temporal_frames = u32_field(
            "temporal_frames",
            self.temporal_frames,
            Self::TEMPORAL_FRAMES_RANGE,
        );
        // A layer's debug view names one of the layers there are.
        let layer_range = 0..=layers - 1;
        let debug_view = match self.debug_view {
            SsaoDebugView::DepthLayer(k) => {
                SsaoDebugView::DepthLayer(u32_field("debug_view.layer", k, layer_range))
            }
            SsaoDebugView::LayerFacing(k) => {
                SsaoDebugView::LayerFacing(u32_field("debug_view.layer", k, layer_range))
            }
            other => other,
        };
        Self {
            radius,
            directions,
            steps,
            angle_bias,
            falloff,
            intensity,
            power,
            blur_radius,
            blur_sharpness,
            max_footprint,
            resolution,
            layers,
            layer_separation,
            layer_capture: self.layer_capture,
            auto_layers: self.auto_layers,
            skip_unreachable: self.skip_unreachable,
            border,
            estimator: self.estimator,
            thickness,
            temporal_frames,
            debug_view,
        }
    }
}

/// `value.clamp_into(&range)`: the value clamped into an inclusive range.
trait ClampInto: PartialOrd + Copy {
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

impl ClampInto for u32 {}
impl ClampInto for f32 {}

fn clamp_f32(value: f32, range: RangeInclusive<f32>, fallback: f32) -> f32 {
    if value.is_finite() {
        value.clamp_into(&range)
    } else {
        fallback
    }
}

/// One field of [`MultiLayerSsao`] outside its documented range.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OutOfRangeField {
    /// The field's name, as in the struct.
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
    }

    #[test]
    fn validate_lists_every_bad_field() {
        let bad = MultiLayerSsao {
            radius: -1.0,
            directions: 0,
            power: f32::NAN,
            blur_radius: 99,
            ..default()
        };
        let err = bad.validate().unwrap_err();
        let names: Vec<_> = err.fields.iter().map(|f| f.name).collect();
        assert_eq!(names, ["radius", "power", "directions", "blur_radius"]);
        assert!(
            err.to_string()
                .contains("`radius` = -1 is outside 0.000001..=1000000")
        );
    }

    #[test]
    fn clamped_is_always_valid() {
        let bad = MultiLayerSsao {
            radius: f32::INFINITY,
            directions: u32::MAX,
            steps: 0,
            angle_bias: -3.0,
            falloff: 7.0,
            intensity: f32::NEG_INFINITY,
            power: 0.0,
            blur_radius: u32::MAX,
            blur_sharpness: f32::NAN,
            max_footprint: Some(-2.0),
            resolution: SsaoResolution::Dual {
                threshold: f32::NAN,
                window: RefinementWindow::Texels5x5,
            },
            layers: 0,
            layer_separation: -1.0,
            layer_capture: LayerCapture::SinglePass,
            auto_layers: true,
            skip_unreachable: false,
            border: SsaoBorder::Pixels(5000),
            estimator: OcclusionEstimator::RayMarched,
            thickness: f32::NAN,
            temporal_frames: 1000,
            debug_view: SsaoDebugView::DepthLayer(3),
        };
        let fixed = bad.clamped();
        assert_eq!(fixed.temporal_frames, 64);
        assert_eq!(fixed.thickness, MultiLayerSsao::default().thickness);
        assert_eq!(fixed.estimator, OcclusionEstimator::RayMarched);
        assert_eq!(fixed.layers, 1);
        assert_eq!(fixed.layer_separation, 1e-6);
        assert_eq!(fixed.border, SsaoBorder::Pixels(1024));
        assert_eq!(fixed.debug_view, SsaoDebugView::DepthLayer(0));
        assert_eq!(fixed.max_footprint, Some(0.0));
        assert_eq!(fixed.validate(), Ok(()));
        assert_eq!(fixed.radius, MultiLayerSsao::default().radius);
        assert_eq!(fixed.directions, 32);
        assert_eq!(fixed.steps, 1);
        assert_eq!(fixed.angle_bias, 0.0);
        assert_eq!(fixed.falloff, 1.0);
        assert_eq!(fixed.power, 0.1);
    }

    /// One setting of one field, named as `validate` names it.
    type Edit = (&'static str, Box<dyn Fn(&mut MultiLayerSsao)>);
    /// A ranged field: its name, its range, and how to set it.
    type Field<T> = (&'static str, RangeInclusive<T>, fn(&mut MultiLayerSsao, T));

    /// Every ranged field at both ends of its range, just past them, and non-finite.
    fn edits_at_the_range_ends() -> Vec<Edit> {
        type S = MultiLayerSsao;
        let mut edits: Vec<Edit> = Vec::new();
        let floats: [Field<f32>; 10] = [
            ("radius", S::RADIUS_RANGE, |s, v| s.radius = v),
            ("angle_bias", S::ANGLE_BIAS_RANGE, |s, v| s.angle_bias = v),
            ("falloff", S::FALLOFF_RANGE, |s, v| s.falloff = v),
            ("intensity", S::INTENSITY_RANGE, |s, v| s.intensity = v),
            ("power", S::POWER_RANGE, |s, v| s.power = v),
            ("blur_sharpness", S::BLUR_SHARPNESS_RANGE, |s, v| {
                s.blur_sharpness = v
            }),
            ("max_footprint", S::MAX_FOOTPRINT_RANGE, |s, v| {
                s.max_footprint = Some(v)
            }),
            ("resolution.threshold", S::THRESHOLD_RANGE, |s, v| {
                s.resolution = SsaoResolution::Dual {
                    threshold: v,
                    window: RefinementWindow::Texels3x3,
                }
            }),
            ("layer_separation", S::LAYER_SEPARATION_RANGE, |s, v| {
                s.layer_separation = v
            }),
            ("thickness", S::THICKNESS_RANGE, |s, v| s.thickness = v),
        ];
        for (name, range, set) in floats {
            let (start, end) = (*range.start(), *range.end());
            for value in [
                start,
                end,
                start.next_down(),
                end.next_up(),
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
            ] {
                edits.push((name, Box::new(move |s| set(s, value))));
            }
        }
        let integers: [Field<u32>; 6] = [
            ("directions", S::DIRECTIONS_RANGE, |s, v| s.directions = v),
            ("steps", S::STEPS_RANGE, |s, v| s.steps = v),
            ("blur_radius", S::BLUR_RADIUS_RANGE, |s, v| {
                s.blur_radius = v
            }),
            ("layers", S::LAYERS_RANGE, |s, v| s.layers = v),
            ("border", S::BORDER_RANGE, |s, v| {
                s.border = SsaoBorder::Pixels(v)
            }),
            ("temporal_frames", S::TEMPORAL_FRAMES_RANGE, |s, v| {
                s.temporal_frames = v
            }),
        ];
        for (name, range, set) in integers {
            let (start, end) = (*range.start(), *range.end());
            let mut values = vec![start, end, end + 1, u32::MAX];
            if start > 0 {
                values.push(start - 1);
            }
            for value in values {
                edits.push((name, Box::new(move |s| set(s, value))));
            }
        }
        // The layer debug views name one of the layers there are: 0..=2 of 3.
        let views: [fn(u32) -> SsaoDebugView; 2] =
            [SsaoDebugView::DepthLayer, SsaoDebugView::LayerFacing];
        for view in views {
            for k in [0, 2, 3, u32::MAX] {
                edits.push((
                    "debug_view.layer",
                    Box::new(move |s| {
                        s.layers = 3;
                        s.debug_view = view(k);
                    }),
                ));
            }
        }
        edits
    }

    /// `validate` accepts exactly what `clamped` leaves alone, and names the one field
    /// that was changed; this holds for every ranged field at and past both of its ends,
    /// from each preset.
    #[test]
    fn validate_accepts_exactly_what_clamped_leaves_alone() {
        for preset in [MultiLayerSsao::BALANCED, MultiLayerSsao::QUALITY] {
            for (name, edit) in edits_at_the_range_ends() {
                let mut settings = preset.clone();
                edit(&mut settings);
                let clamped = settings.clamped();
                let unchanged = clamped == settings;
                match settings.validate() {
                    Ok(()) => assert!(unchanged, "{name}: valid, yet clamped to {clamped:?}"),
                    Err(error) => {
                        assert!(!unchanged, "{name}: unchanged by clamping, yet {error}");
                        let names: Vec<_> = error.fields.iter().map(|f| f.name).collect();
                        assert_eq!(names, [name], "{settings:?}");
                    }
                }
                assert_eq!(clamped.validate(), Ok(()), "{name}: {settings:?}");
            }
        }
    }

    #[test]
    fn border_pixels_round_up_to_even_and_auto_follows_the_footprint_clamp() {
        let pixels = |border, max_footprint| MultiLayerSsao {
            border,
            max_footprint,
            ..default()
        };
        assert_eq!(pixels(SsaoBorder::NONE, None).border_pixels(640), 0);
        assert!(!pixels(SsaoBorder::NONE, None).peels(640));
        assert_eq!(pixels(SsaoBorder::Pixels(7), None).border_pixels(640), 8);
        assert!(pixels(SsaoBorder::Pixels(7), None).peels(640));
        // 10 % of 641 is 64.1: 65, rounded up to 66.
        assert_eq!(pixels(SsaoBorder::Auto, None).border_pixels(641), 66);
        assert_eq!(pixels(SsaoBorder::Auto, Some(0.05)).border_pixels(640), 32);
        assert_eq!(pixels(SsaoBorder::Auto, Some(0.0)).border_pixels(640), 0);
    }
}
