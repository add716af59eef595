//! Names of the GPU time spans the render stages record.
//!
//! With Bevy's `RenderDiagnosticsPlugin` added, each stage's GPU time in milliseconds is in
//! the `DiagnosticsStore` under `render/<span>/elapsed_gpu` (and its CPU recording time
//! under `render/<span>/elapsed_cpu`), a few frames after it was rendered.
//! [`elapsed_gpu_path`] builds that path.

use bevy::diagnostic::DiagnosticPath;

/// Span of the `resolve` stage: one sample per pixel of the multisampled prepasses, for
/// cameras with MSAA (`Msaa::Sample2` and up).
pub const RESOLVE_SPAN: &str = "multilayer_ssao_resolve";
/// Span of the reach bounds before the peel
/// ([`DepthLayers::skip_unreachable`](crate::DepthLayers::skip_unreachable)).
pub const REACH_SPAN: &str = "multilayer_ssao_reach";
/// Span of the `peel` stage: every depth layer, when there is more than one layer or a
/// border.
pub const PEEL_SPAN: &str = "multilayer_ssao_peel";
/// Span of the layers' coverage count after the peel
/// ([`DepthLayers::auto_count`](crate::DepthLayers::auto_count)).
pub const LAYER_COUNT_SPAN: &str = "multilayer_ssao_layer_count";
/// Span of the `downsample` stage (`Half` and `Dual` resolution).
pub const DOWNSAMPLE_SPAN: &str = "multilayer_ssao_downsample";
/// Span of the `occlusion` stage, the AO with the camera's estimator (at half resolution
/// in `Half` and `Dual`).
pub const OCCLUSION_SPAN: &str = "multilayer_ssao_occlusion";
/// The former name of [`OCCLUSION_SPAN`] (the stage was `hbao`; the span's name changed
/// with it).
#[deprecated(since = "0.2.0", note = "renamed to `OCCLUSION_SPAN`")]
pub const HBAO_SPAN: &str = OCCLUSION_SPAN;
/// Span of the `upsample` stage (`Half` and `Dual`; in `Dual` it also lists the pixels
/// to recompute).
pub const UPSAMPLE_SPAN: &str = "multilayer_ssao_upsample";
/// Span of the full-resolution recomputation of the listed pixels (`Dual`).
pub const REFINE_SPAN: &str = "multilayer_ssao_refine";
/// Span of the `temporal` stage (accumulation over frames, where it is on).
pub const TEMPORAL_SPAN: &str = "multilayer_ssao_temporal";
/// Span of the `blur` stage (both axes).
pub const BLUR_SPAN: &str = "multilayer_ssao_blur";
/// Span of the `capture` stage.
pub const CAPTURE_SPAN: &str = "multilayer_ssao_capture";
/// Span of the `debug_view` stage.
pub const DEBUG_VIEW_SPAN: &str = "multilayer_ssao_debug_view";

/// The stages that produce ambient occlusion, in the order they run (the resolution
/// mode decides which of them do).
pub const AO_SPANS: [&str; 10] = [
    RESOLVE_SPAN,
    REACH_SPAN,
    PEEL_SPAN,
    LAYER_COUNT_SPAN,
    DOWNSAMPLE_SPAN,
    OCCLUSION_SPAN,
    UPSAMPLE_SPAN,
    REFINE_SPAN,
    TEMPORAL_SPAN,
    BLUR_SPAN,
];

/// The diagnostic of the fraction (0 to 1) of viewport pixels whose AO `Dual` resolution
/// recomputed at full resolution, summed over the cameras that use it, a few frames late.
/// Registered by the plugin; measured only while some camera uses `Dual`.
pub const REFINED_FRACTION: DiagnosticPath =
    DiagnosticPath::const_new("multilayer_ssao/refined_fraction");

/// The diagnostic of the layers the automatic layer count
/// ([`DepthLayers::auto_count`](crate::DepthLayers::auto_count)) found in use, averaged
/// over the cameras that use it, a few frames late. Registered by the plugin; measured only
/// while some camera uses it.
pub const LAYERS_IN_USE: DiagnosticPath =
    DiagnosticPath::const_new("multilayer_ssao/layers_in_use");

/// The diagnostic path of a span's GPU time, e.g. `render/multilayer_ssao_occlusion/elapsed_gpu`.
pub fn elapsed_gpu_path(span: &str) -> DiagnosticPath {
    DiagnosticPath::new(format!("render/{span}/elapsed_gpu"))
}
