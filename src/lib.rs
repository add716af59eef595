#![warn(missing_docs)]
//! Multi-layer, dual-resolution screen-space ambient occlusion for Bevy, on horizon-based
//! ambient occlusion (HBAO).
//!
//! This crate implements the ambient occlusion of Bavoil & Sainz, *Multi-Layer
//! Dual-Resolution Screen-Space Ambient Occlusion* (SIGGRAPH 2009), on the horizon-based
//! estimator of Bavoil, Sainz & Dimitrov, *Image-Space Horizon-Based Ambient Occlusion*
//! (SIGGRAPH 2008), or on one of three cosine-weighted estimators that use what the
//! layers know (see [`OcclusionEstimator`]): AO from up to 8 depth-peeled layers
//! ([`DepthLayers::count`]) rendered with an enlarged frustum
//! ([`DepthLayers::border`]), at full, half or dual resolution (see
//! [`AoResolution`]), with the footprint clamping of the paper
//! ([`MultiLayerSsao::max_footprint`]).
//!
//! Add [`MultiLayerSsaoPlugin`] and put a [`MultiLayerSsao`] component on a [`Camera3d`]:
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_multilayer_ssao::{MultiLayerSsao, MultiLayerSsaoPlugin};
//!
//! App::new()
//!     .add_plugins((DefaultPlugins, MultiLayerSsaoPlugin))
//!     .add_systems(Startup, |mut commands: Commands| {
//!         commands.spawn((Camera3d::default(), MultiLayerSsao::default()));
//!     })
//!     .run();
//! ```
//!
//! The ambient occlusion is handed to Bevy's own PBR shader through the texture it samples
//! for screen-space ambient occlusion, so it darkens ambient and indirect light only, and
//! works with forward and deferred rendering alike. Bevy's built-in SSAO compute does not
//! run for such a camera.
//!
//! # Render stages
//!
//! Each stage is a system in the camera's `Core3d` schedule, in a module named after it
//! (`src/<stage>/`, its shader beside it, and a plugin of its own that
//! [`MultiLayerSsaoPlugin`] adds), and records a GPU time span (see [`diagnostics`]).
//! Stages a camera's settings do not need do not run, and their textures are not
//! allocated. What one stage hands another is a per-camera component in
//! `src/view_contracts.rs`, which says who writes and who reads each. Each stage is one
//! [`MultiLayerSsaoSystems`] set, ordered once in the plugin; all but `capture` and
//! `debug_view` run after `Core3dSystems::Prepass` and before `Core3dSystems::MainPass`.
//! The dual-resolution refinement is part of `src/occlusion/`:
//!
//! 0. `resolve`: under MSAA, one sample per pixel of the multisampled prepasses (the
//!    nearest to the camera, with its normal and motion vector), which every later
//!    stage reads; without MSAA the prepasses themselves.
//! 1. `reach` ([`DepthLayers::skip_unreachable`], the default, with the layers
//!    rendered): two compute dispatches bound, per tile, how far behind the visible
//!    surfaces an occluder can lie, so the capture drops what lies behind.
//! 2. `peel` (more than one layer, or a border): the camera's opaque meshes rendered once
//!    per depth layer into a `Depth32Float` array (and, for the estimators that need it,
//!    each surface's facing into an `R8Uint` array), with the projection and the culling
//!    frustum widened by the border. It is a binned render phase on the camera's own view,
//!    so Bevy's GPU preprocessing, culling and batching serve it as they serve the prepass.
//!    With [`LayerCapture::SinglePass`] the phase is drawn once into per-texel lists of the
//!    nearest surfaces, which one full-screen pass per layer reads into the same arrays.
//! 3. `layer_count` ([`DepthLayers::auto_count`]): a compute pass counts each layer's
//!    pixels, read back a frame or two later.
//! 4. `downsample` (`Half`, `Dual`): the half-resolution grid's depth and normals, one pixel
//!    of each 2×2; and the layers on the same grid.
//! 5. `occlusion`: AO from the depth and normal prepasses (and the layers) with the camera's
//!    [`OcclusionEstimator`], its pipeline compiled when a camera first needs it, on
//!    every pixel or on the half-resolution grid; in `Dual`, also the refinement of the
//!    listed pixels at full resolution (an indirect dispatch, after the upsample).
//! 6. `upsample` (`Half`, `Dual`): joint-bilateral upsampling guided by full-resolution
//!    depth and normals; in `Dual`, also the list of pixels to refine.
//! 7. `temporal` ([`MultiLayerSsao::temporal_frames`] above 1): the AO blended into a
//!    per-camera history reprojected with the motion vectors, where the history comes
//!    from the pixel's own surface (see [`ResetAoHistory`] for camera cuts). The
//!    occlusion stage then evaluates a part of the sample set each frame
//!    ([`MultiLayerSsao::sample_spread`]).
//! 8. `blur`: a depth-aware separable blur (skipped when [`AoBlur::radius`] is 0), on the
//!    accumulated AO where accumulation is on, narrowed where a pixel's history is long.
//! 9. `capture`: copies the final AO into an image, for cameras with [`AoCapture`]
//!    (after the main pass).
//! 10. `debug_view`: after tonemapping, shows the AO, the sample reach, the refinement
//!     mask, a depth layer, its facing or the border, for a camera with an
//!     [`AoDebugView`] component.
//!
//! # A GPU-time budget
//!
//! [`SsaoBudget`] beside the component gives the camera the most accurate rung of a
//! ladder of settings ([`SsaoBudget::LADDER`], or one of your own) whose AO fits a number
//! of milliseconds on the GPU it runs on. Every stage that records a span in
//! [`diagnostics::AO_SPANS`] also writes GPU timestamps into the camera's own query set
//! (`src/budget/timing.rs`), read back a frame or two later; the controller in the main
//! world (`src/budget/mod.rs`) calibrates the ladder once, then steps down and up it
//! from medians of windows of frames, and [`SsaoBudgetStatus`] says where it stands.
//!
//! # Requirements and limits
//!
//! - The camera needs the depth and normal prepasses, which the component adds. Without
//!   them (removed afterwards) it renders without AO and logs one error.
//! - MSAA: any sample count. Under MSAA the AO is computed from each pixel's sample
//!   nearest to the camera (the `resolve` stage), so an edge pixel gets the foreground's
//!   AO; the pass reads every sample of the prepasses once.
//! - Bevy's deferred renderer (`DeferredPrepass`) gets the same AO as forward rendering:
//!   its lighting pass samples the same texture. Bevy's TAA works beside the AO: its
//!   jitter moves the AO's noise every frame, so that TAA averages it (see
//!   [`MultiLayerSsao::sample_spread`] for our own accumulation beside it).
//! - Temporal accumulation ([`MultiLayerSsao::temporal_frames`]) reprojects with Bevy's
//!   motion vectors: the plugin adds `MotionVectorPrepass` to a camera that accumulates
//!   (the first frame renders without accumulation). A mesh that moves across the screen
//!   (skinned, morphed, or moved by its `Transform`) has motion vectors from Bevy's
//!   previous-frame data, but the plane test follows the camera's motion only: a surface
//!   that moves along its normal keeps its history only within the tolerance that
//!   [`temporal_frames`](MultiLayerSsao::temporal_frames) states (an object approaching
//!   the camera shows each frame's own, blurred AO). A surface whose AO changes under it
//!   (an occluder moved away) is caught by the clamp to the frame's neighbourhood.
//! - The GPU must run compute shaders (WebGL2 does not) and allow 5 storage textures per
//!   shader stage: the AO reaches Bevy's PBR through the texture of Bevy's own SSAO,
//!   which only Bevy's SSAO plugin can create, and which does not load with fewer.
//!   WebGPU's default limits allow 4; a browser must grant
//!   `maxStorageTexturesPerShaderStage` ≥ 5, which Bevy requests where the adapter has it.
//!   Otherwise the plugin logs one error and does nothing. Within WebGPU's other default
//!   limits every preset runs.
//! - Split screen works: a camera [`Viewport`](bevy::camera::Viewport) anywhere on its
//!   target gets its AO, computed from its own viewport only.
//! - A viewport under 16 pixels on its longer side renders without AO and logs one
//!   warning: Bevy's SSAO textures, which carry the AO, need 5 mip levels.
//! - Bevy allocates the textures of its own SSAO for such a camera (they back the AO
//!   hand-off), about four full-resolution textures; its AO compute is skipped.
//!   [`MultiLayerSsao::gpu_memory`] says how much a camera takes in all.
//! - Depth layers: the peel draws the meshes the prepass draws (opaque and alpha-masked
//!   materials; transmissive and transparent ones are left out), static, skinned and
//!   morphed alike, with the camera's temporal jitter if it has one. Lightmapped meshes
//!   are left out of the layers behind the first and of the border (the mesh bind group
//!   Bevy binds for them needs a layout it does not expose). A `StandardMaterial`'s
//!   alpha mask (`AlphaMode::Mask`, and `AlphaToCoverage`, masked at 0.05 as the
//!   prepass does without MSAA: base colour alpha × base colour texture alpha at
//!   `uv_transform · uv`) holds in every layer and in the border; other materials'
//!   masks hold only in the first layer inside the viewport, which is the prepass. In
//!   the border the first layer culls the faces a `StandardMaterial` culls, as the
//!   prepass does (other materials: both faces); the layers behind it keep both faces,
//!   since behind a closed object's front lies its back. A frame whose layers are not
//!   all written (the peel's pipelines still compiling) gets single-layer AO. Do not add
//!   `OcclusionCulling` to a
//!   camera with layers: it culls the hidden meshes the layers exist for (the plugin
//!   warns once when it finds both).
//! - Facing: with more than one layer and an estimator that tells an object's front from
//!   its back ([`OcclusionEstimator::VisibilityBitmask`], [`OcclusionEstimator::RayMarched`]),
//!   the peel also records, per layer texel, whether the surface is a front or a back face
//!   (the rasterizer's winding, so a mesh's triangles must wind outward, as glTF requires).
//!   Space is occupied from a front face to the next layer when that is a back face (the
//!   object's own back). Any other surface (an open, single-sided mesh such as a plane or
//!   a leaf card, seen from either side; an object thinner than the layer separation,
//!   whose back face the peel skipped; the last layer) is taken to be
//!   the estimator's `thickness` deep, but no deeper than the next surface.
//!   Intersecting meshes give two front faces in a row: the first object is then cut off
//!   at the second's front, so the part of it inside the second is lost. Layer 0
//!   inside the viewport takes the facing of the
//!   peel's first surface, which is the prepass's wherever the peel draws what the prepass
//!   draws (see above).
//! - With a border, the camera's culling [`Frustum`](bevy::camera::primitives::Frustum) is
//!   widened every frame (after Bevy computes it), so its other passes also process the
//!   meshes in the border, which the rasterizer then discards.
//!
//! # Precision
//!
//! Positions are reconstructed from Bevy's reverse-Z `Depth32Float` depth as
//! `view_from_clip · (ndc, depth, 1)` divided by its w. For a perspective camera the view
//! depth is `near / depth`, with the depth buffer's relative precision at every distance
//! (about 6·10⁻⁸ · z, so 6 mm at 100 km): no `far − near` term cancels. Sample offsets
//! are differences of two such positions, so their error is about 10⁻⁷ · z; the kernel
//! covers a pixel only while `z < radius · pixels_per_unit`, where that error stays below
//! 10⁻⁷ · pixels_per_unit of the radius (10⁻² at a 1° field of view on 1080 rows,
//! 10⁻⁴ at 90°). An orthographic camera has a linear depth buffer, with an absolute error of
//! about 6·10⁻⁸ · (far − near). Sky (depth 0) is never treated as geometry, and AO is 1
//! wherever the kernel covers less than a pixel.

/// A stage's plugin, from the `build` and `finish` functions of the module it is invoked
/// in: `build` always, `finish` where the GPU supports the crate
/// ([`supported_render_app`]).
macro_rules! stage_plugin {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        pub(crate) struct $name;

        impl bevy::app::Plugin for $name {
            fn build(&self, app: &mut bevy::app::App) {
                build(app);
            }

            fn finish(&self, app: &mut bevy::app::App) {
                if let Some(render_app) = crate::supported_render_app(app) {
                    finish(render_app);
                }
            }
        }
    };
}
pub(crate) use stage_plugin;

mod ao_texture;
mod blur;
mod budget;
mod capture;
mod compute;
mod debug_view;
pub mod diagnostics;
mod downsample;
mod extract;
mod layer_count;
mod memory;
mod occlusion;
mod peel;
mod reach;
mod readback;
#[cfg(feature = "reference")]
pub mod reference;
mod refined_fraction;
mod resolve;
mod settings;
mod temporal;
mod texel_reads;
mod uniform;
mod upsample;
mod view_contracts;
mod view_resources;

use bevy::{
    core_pipeline::{Core3dSystems, schedule::Core3d, tonemapping::tonemapping},
    ecs::schedule::SystemSet,
    prelude::*,
    render::RenderApp,
};

pub use ao_texture::AoTextureFormat;
pub use budget::{BudgetPhase, BudgetRung, SsaoBudget, SsaoBudgetStatus};
pub use capture::AoCapture;
pub use memory::AoGpuMemory;
#[allow(deprecated)]
pub use settings::SsaoSettingsError;
pub use settings::{
    AoBlur, AoDebugView, AoResolution, DepthLayers, LayerBorder, LayerCapture, MultiLayerSsao,
    MultiLayerSsaoError, OcclusionEstimator, OutOfRangeField, RefinementWindow, SampleSpread,
};
pub use temporal::ResetAoHistory;
pub use texel_reads::{TexelReadCountPlugin, TexelReads};

/// The former name of [`AoResolution`].
#[deprecated(since = "0.2.0", note = "renamed to `AoResolution`")]
pub type SsaoResolution = AoResolution;
/// The former name of [`LayerBorder`], now [`DepthLayers::border`].
#[deprecated(since = "0.2.0", note = "renamed to `LayerBorder`")]
pub type SsaoBorder = LayerBorder;
/// The former name of [`AoDebugView`], now a component of its own.
#[deprecated(since = "0.2.0", note = "renamed to `AoDebugView`")]
pub type SsaoDebugView = AoDebugView;
/// The former name of [`AoCapture`].
#[deprecated(since = "0.2.0", note = "renamed to `AoCapture`")]
pub type SsaoCapture = AoCapture;
/// The former name of [`AoGpuMemory`].
#[deprecated(since = "0.2.0", note = "renamed to `AoGpuMemory`")]
pub type SsaoGpuMemory = AoGpuMemory;
/// The former name of [`AoTextureFormat`].
#[deprecated(since = "0.2.0", note = "renamed to `AoTextureFormat`")]
pub type SsaoTextureFormat = AoTextureFormat;
/// The former name of [`ResetAoHistory`].
#[deprecated(since = "0.2.0", note = "renamed to `ResetAoHistory`")]
pub type ResetSsaoHistory = ResetAoHistory;

/// The plugin's stages in each camera's `Core3d` schedule, in the order they run: all but
/// `Debug` after Bevy's prepass and before its main pass, `Debug` after tonemapping.
/// Order your own passes against them (for example, a pass that reads the final AO goes
/// `.after(MultiLayerSsaoSystems::Blur)`). A stage the settings do not need does no work.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MultiLayerSsaoSystems {
    /// One sample per pixel of the multisampled depth, normal and motion vector prepasses,
    /// which every later stage reads (cameras with MSAA only).
    Resolve,
    /// The bounds of the surfaces that can occlude, before the layers are captured
    /// ([`DepthLayers::skip_unreachable`]).
    ReachBounds,
    /// The depth layers and the border (more than one layer, or a border), peeled or
    /// captured in one pass.
    Peel,
    /// The automatic layer count's counting pass over the captured layers
    /// ([`DepthLayers::auto_count`]).
    LayerCount,
    /// Half-resolution copies of depth, normals and layers (`Half` and `Dual`).
    Downsample,
    /// The AO with the camera's [`OcclusionEstimator`], on every pixel or on the
    /// half-resolution grid.
    Occlusion,
    /// Joint-bilateral upsampling, and dual resolution's refine list (`Half` and `Dual`).
    Upsample,
    /// Dual resolution's full-resolution recomputation of the listed pixels.
    Refine,
    /// Temporal accumulation of the AO
    /// ([`temporal_frames`](MultiLayerSsao::temporal_frames) above 1).
    Temporal,
    /// The depth-aware separable blur ([`AoBlur::radius`] above 0).
    Blur,
    /// The debug views, drawn over the tonemapped image.
    Debug,
}

/// The render app, where the GPU supports the plugin: [`MultiLayerSsaoPlugin`]'s `finish`
/// found it able to (and put the AO texture format there). The stages' plugins finish
/// only then.
pub(crate) fn supported_render_app(app: &mut App) -> Option<&mut SubApp> {
    let render_app = app.get_sub_app_mut(RenderApp)?;
    render_app
        .world()
        .contains_resource::<AoTextureFormat>()
        .then_some(render_app)
}

/// Adds multi-layer screen-space ambient occlusion to every camera with a
/// [`MultiLayerSsao`] component.
///
/// Needs Bevy's `RenderPlugin`, `CorePipelinePlugin` and `PbrPlugin` (all in
/// `DefaultPlugins`). Without a GPU (no `RenderApp`), it does nothing.
#[derive(Default)]
pub struct MultiLayerSsaoPlugin;

impl Plugin for MultiLayerSsaoPlugin {
    fn build(&self, app: &mut App) {
        bevy::shader::load_shader_library!(app, "common.wgsl");
        bevy::shader::load_shader_library!(app, "texel_reads.wgsl");
        app.register_type::<MultiLayerSsao>()
            .register_type::<AoDebugView>()
            .register_type::<AoTextureFormat>();
        // One plugin a stage; their `finish` runs after this plugin's, which orders them.
        app.add_plugins((
            resolve::ResolvePlugin,
            reach::ReachPlugin,
            peel::PeelPlugin,
            layer_count::LayerCountPlugin,
            downsample::DownsamplePlugin,
            occlusion::OcclusionPlugin,
            upsample::UpsamplePlugin,
            temporal::TemporalPlugin,
            blur::BlurPlugin,
            capture::CapturePlugin,
            debug_view::DebugViewPlugin,
            refined_fraction::RefinedFractionPlugin,
            budget::BudgetPlugin,
        ));
    }

    fn finish(&self, app: &mut App) {
        let Some(render_app) = app.get_sub_app_mut(RenderApp) else {
            return;
        };
        if !ao_texture::gpu_is_supported(render_app.world()) {
            return;
        }
        extract::finish(render_app);
        let format = ao_texture::finish(render_app);
        view_resources::finish(render_app);
        view_contracts::finish(render_app);
        app.insert_resource(format);
        let render_app = app.sub_app_mut(RenderApp);
        // The one place the stages are ordered. Each stage's plugin then adds its systems,
        // among them the removal of its per-camera components from cameras that no longer
        // get AO (`view_contracts::ViewCleanupSystems`).
        render_app
            .configure_sets(
                Core3d,
                (
                    MultiLayerSsaoSystems::Resolve,
                    MultiLayerSsaoSystems::ReachBounds,
                    MultiLayerSsaoSystems::Peel,
                    MultiLayerSsaoSystems::LayerCount,
                    MultiLayerSsaoSystems::Downsample,
                    MultiLayerSsaoSystems::Occlusion,
                    MultiLayerSsaoSystems::Upsample,
                    MultiLayerSsaoSystems::Refine,
                    MultiLayerSsaoSystems::Temporal,
                    MultiLayerSsaoSystems::Blur,
                )
                    .chain()
                    .after(Core3dSystems::Prepass)
                    .before(Core3dSystems::MainPass),
            )
            .configure_sets(
                Core3d,
                MultiLayerSsaoSystems::Debug
                    .in_set(Core3dSystems::PostProcess)
                    .after(tonemapping),
            );
    }
}
