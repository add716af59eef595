//! Names of the GPU time spans the render stages record.
//!
//! With Bevy's `RenderDiagnosticsPlugin` added, each stage's GPU time in milliseconds is in
//! the `DiagnosticsStore` under `render/<span>/elapsed_gpu` (and its CPU recording time
//! under `render/<span>/elapsed_cpu`), a few frames after it was rendered.
//! [`elapsed_gpu_path`] builds that path.

use bevy::diagnostic::DiagnosticPath;

/// Span of the `hbao` stage.
pub const HBAO_SPAN: &str = "multilayer_ssao_hbao";
/// Span of the `blur` stage (both axes).
pub const BLUR_SPAN: &str = "multilayer_ssao_blur";
/// Span of the `capture` stage.
pub const CAPTURE_SPAN: &str = "multilayer_ssao_capture";
/// Span of the `debug_view` stage.
pub const DEBUG_VIEW_SPAN: &str = "multilayer_ssao_debug_view";

/// The stages that produce ambient occlusion, in the order they run.
pub const AO_SPANS: [&str; 2] = [HBAO_SPAN, BLUR_SPAN];

/// The diagnostic path of a span's GPU time, e.g. `render/multilayer_ssao_hbao/elapsed_gpu`.
pub fn elapsed_gpu_path(span: &str) -> DiagnosticPath {
    DiagnosticPath::new(format!("render/{span}/elapsed_gpu"))
}
