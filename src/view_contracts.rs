//! What one stage hands another for a camera this frame: the per-view components of the
//! render world, each written by one stage and read by others, and the system sets that
//! order the writing before the reading. No stage names another stage's systems; they
//! meet here. The stages' systems and the `impl` blocks that make these components live
//! with the stages; the components' definitions live here.
//!
//! | component | written by | read by |
//! |---|---|---|
//! | [`AoView`] | `extract`, every frame (the clamped settings, the debug view, the layers sampled) | every stage |
//! | [`AoViewResources`] | `view_resources` (viewport, uniform offset, shared textures) | every stage |
//! | [`AoInputs`] | `resolve` (the prepass's own views, or their one-sample resolve under MSAA) | every stage that reads depth, normals or motion vectors |
//! | [`AoViewResources::fresh`] | the occlusion stage and `upsample`, when they compute this frame's AO | `temporal`, which accumulates only fresh AO |
//! | [`LayerTextures`] (with [`LayerFacing`], [`LayerList`], [`ReachBuffers`]) | `peel` (the textures and buffers); the reach bounds fill [`ReachBuffers`] | the reach bounds, `peel`, the layer count, `downsample`, the occlusion stage |
//! | [`LayersWritten`] | `peel`, when every mesh of the layers was drawn | `downsample`, the occlusion stage, the layer count |
//! | [`HalfLayersWritten`] | `downsample`, when it writes the layers' half-resolution copy | the occlusion stage (`Half`, `Dual`) |
//! | [`RefineList`] | `upsample` (the buffer, and the pixels it lists) | the occlusion stage's refinement, `refined_fraction` |
//! | [`AccumulatedHistory`] | `temporal` (the history texture it writes this frame) | `blur`, which narrows where the history is long |
//! | `StageTimer` (in `budget/timing.rs`, with the budget's other render-world parts) | `budget` (for a camera under an `SsaoBudget`) | every stage that records a span in `AO_SPANS`, which writes its timestamps into it |

use bevy::{
    prelude::*,
    render::{
        Render, RenderSystems,
        render_resource::{Buffer, TextureView},
        texture::CachedTexture,
    },
};

use core::sync::atomic::{AtomicBool, Ordering};

use crate::{AoDebugView, MultiLayerSsao, readback::BufferReadback};

/// Orders the readiness markers between the bind groups of the stages that write what
/// the markers speak of and those of the stages that read them.
pub(crate) fn finish(render_app: &mut SubApp) {
    render_app.configure_sets(
        Render,
        (
            ReadinessSystems::Layers,
            ReadinessSystems::HalfLayers,
            ReadingBindGroupSystems,
        )
            .chain()
            .in_set(RenderSystems::Prepare)
            .after(StageBindGroupSystems),
    );
}

/// Where the stages mark what they write this frame, in this order, after every stage's
/// own bind groups ([`StageBindGroupSystems`]) and before the bind groups of the stages
/// that read the marks ([`ReadingBindGroupSystems`]).
#[derive(bevy::ecs::schedule::SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum ReadinessSystems {
    /// [`LayersWritten`].
    Layers,
    /// [`HalfLayersWritten`], which needs [`LayersWritten`].
    HalfLayers,
}

/// Where the stages that read the readiness markers prepare their bind groups.
#[derive(bevy::ecs::schedule::SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) struct ReadingBindGroupSystems;

/// A camera whose depth layers (and their facing) are written in full this frame: every
/// mesh the layers draw had its pipeline and material ready, and the capture's passes
/// will be recorded. Without it the layers may be stale or partial, and the AO stage
/// computes single-layer AO from the prepass instead. Written by the peel stage.
#[derive(Component)]
pub(crate) struct LayersWritten;

/// A camera whose layers' half-resolution copy is written this frame (its layers are
/// [`LayersWritten`], and the downsample's pipelines are ready). In `Half` and `Dual` the
/// AO stage uses the layers only with it. Written by the downsample stage.
#[derive(Component)]
pub(crate) struct HalfLayersWritten;

/// The dual-resolution refine list of a camera: a 16-byte header (the indirect dispatch's
/// workgroup counts, then the pixel count) and one packed pixel per viewport pixel.
/// Kept across frames and rebuilt when the viewport's pixel count changes. Made and
/// filled by the upsample stage; the AO stage's refinement dispatches over it, and
/// `refined_fraction` reads its count back.
#[derive(Component)]
pub(crate) struct RefineList {
    pub pixels: u32,
    pub buffer: Buffer,
    /// Where the refined pixel count (4 bytes at [`REFINE_COUNT_OFFSET`]) comes back to
    /// the CPU.
    pub readback: BufferReadback,
}

/// Where a [`RefineList`]'s header holds the count of pixels listed, in bytes.
pub(crate) const REFINE_COUNT_OFFSET: u64 = 12;
/// The label of a [`RefineList`]'s readback buffer.
pub(crate) const REFINED_COUNT_READBACK_LABEL: &str = "multilayer_ssao_refined_count_readback";

/// Where every stage prepares its bind groups: after the AO texture is in place
/// ([`hand_off_ao_texture`](crate::view_resources::hand_off_ao_texture)), so all of them
/// bind the one Bevy's PBR reads; and after Bevy's `PrepareBindGroups`, during which
/// Bevy's SSAO texture of a multisampled camera is set aside
/// ([`set_builtin_ssao_aside`](crate::extract::set_builtin_ssao_aside)).
#[derive(bevy::ecs::schedule::SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) struct StageBindGroupSystems;

/// Render-world settings of a camera that gets our ambient occlusion, clamped to their
/// ranges, with `layers` the layers it captures this frame (see
/// [`DepthLayers::auto_count`](crate::DepthLayers::auto_count)).
#[derive(Component, Clone, Debug)]
pub(crate) struct AoView {
    pub settings: MultiLayerSsao,
    /// What the camera shows ([`AoDebugView::None`] without the component), its layer
    /// clamped into the layers there are.
    pub debug_view: AoDebugView,
    /// The layers its AO samples: `settings.layers.count`, or fewer with
    /// [`auto_count`](crate::DepthLayers::auto_count).
    pub sampled_layers: u32,
    /// Whether its AO is accumulated over frames this frame: the settings ask for it and
    /// the camera has the motion vectors it reprojects with.
    pub accumulates: bool,
    /// Whether the camera's AO history is dropped this frame
    /// ([`ResetAoHistory`](crate::ResetAoHistory)).
    pub reset_history: bool,
}

/// The single-sample depth, normals and motion vectors a camera's AO is computed from:
/// the prepass's own textures without MSAA, and under MSAA the `resolve` stage's copy of
/// one sample per pixel (see [`crate::MultiLayerSsaoSystems::Resolve`]). Every texture is
/// the size of the prepass's (the render target), addressed in target pixels. A camera
/// without it this frame (its resolve pipeline still compiling) gets no AO stage.
#[derive(Component, Clone)]
pub(crate) struct AoInputs {
    /// `Depth32Float`, reverse Z, as Bevy's depth prepass.
    pub depth: TextureView,
    /// Bevy's normal prepass format (`Rgb10a2Unorm`, world normal · 0.5 + 0.5).
    pub normal: TextureView,
    /// Bevy's motion vectors (`Rg16Float`), where the camera has the motion vector
    /// prepass.
    pub motion_vectors: Option<TextureView>,
}

/// Per-camera resources: where its uniform is, and the textures its settings need.
#[derive(Component)]
pub(crate) struct AoViewResources {
    /// The physical viewport's size in pixels.
    pub size: UVec2,
    /// The physical viewport's top-left corner in render target pixels.
    pub origin: UVec2,
    pub uniform_offset: u32,
    /// Intermediate of the separable blur, viewport-sized and addressed from the
    /// viewport's corner; only while the blur runs.
    pub blur_intermediate: Option<CachedTexture>,
    /// The AO texture handed to Bevy's PBR when the viewport does not start at the
    /// target's origin (see
    /// [`hand_off_ao_texture`](crate::view_resources::hand_off_ao_texture)); sized
    /// `origin + size`.
    pub offset_ao_texture: Option<CachedTexture>,
    /// The half-resolution grid's textures, in `Half` and `Dual` resolution.
    pub half: Option<HalfResolutionTextures>,
    /// Which of the camera's AO textures hold AO computed this frame (the component is
    /// inserted anew every frame, so it starts with none).
    pub fresh: FreshAo,
}

/// Which AO textures a camera's stages wrote this frame, from this frame's depth: the
/// `Core3d` systems that write them mark them after recording their passes, and those
/// that read them check before recording theirs. A pipeline still compiling records
/// nothing, and the texture then holds an older frame's AO.
#[derive(Default)]
pub(crate) struct FreshAo {
    /// The half-resolution AO, written by the AO stage in `Half` and `Dual`.
    half: AtomicBool,
    /// The full-resolution AO, before the blur: written by the AO stage in `Full`, by the
    /// upsample from fresh half-resolution AO in `Half` and `Dual`.
    full: AtomicBool,
}

impl FreshAo {
    /// The AO stage recorded its pass, on the half-resolution grid or the full one.
    pub fn mark_computed(&self, half: bool) {
        let texture = if half { &self.half } else { &self.full };
        texture.store(true, Ordering::Relaxed);
    }

    /// The upsample recorded its pass: the full-resolution AO is fresh if its input was.
    pub fn mark_upsampled(&self) {
        if self.half.load(Ordering::Relaxed) {
            self.full.store(true, Ordering::Relaxed);
        }
    }

    /// Whether the full-resolution AO is this frame's.
    pub fn full(&self) -> bool {
        self.full.load(Ordering::Relaxed)
    }
}

/// The half-resolution grid of a camera: the depth and normal-prepass values of one
/// pixel in each 2×2, and the AO computed there.
pub(crate) struct HalfResolutionTextures {
    pub depth: CachedTexture,
    pub normal: CachedTexture,
    pub ao: CachedTexture,
}

/// A camera's depth layers, when its settings ask for more than one layer or a border:
/// `count` layers of `(size + 2 · border)` pixels, viewport pixel `i` at layer pixel
/// `i + border`.
#[derive(Component)]
pub(crate) struct LayerTextures {
    /// Pixels past each side of the viewport (even).
    pub border: u32,
    /// Number of layers.
    pub count: u32,
    /// One 2D view per layer of the `Depth32Float` layer texture: the peel's depth
    /// attachments and previous-layer reads.
    pub layer_views: Vec<TextureView>,
    /// All layers as one 2D array view, for the AO stage.
    pub array_view: TextureView,
    /// The layers on the half-resolution grid (`Half` and `Dual`) as one 2D array view:
    /// `R32Float`, `ceil(size / 2) + border` texels per layer, negative for back faces
    /// when there is [`facing`](Self::facing).
    pub half_array_view: Option<TextureView>,
    /// Which way each layer texel's surface faces, for the estimators that need it
    /// (more than one layer only).
    pub facing: Option<LayerFacing>,
    /// The single-pass capture's list of surfaces per texel, when the camera captures its
    /// layers in one pass.
    pub list: Option<LayerList>,
    /// The bounds behind which the capture skips surfaces, with
    /// [`skip_unreachable`](crate::DepthLayers::skip_unreachable).
    pub reach: Option<ReachBuffers>,
}

/// The facing of every layer texel: `R8Uint`, 1 for a front face, 0 for a back face (or
/// nothing), the same size and layer count as the depth layers.
pub(crate) struct LayerFacing {
    /// One 2D view per layer: the peel's colour attachments.
    pub layer_views: Vec<TextureView>,
    /// All layers as one 2D array view, for the downsample and AO stages.
    pub array_view: TextureView,
}

/// A camera's list of surfaces per layer texel: `slots` entries of `u32` per texel, slot
/// `s` of texel `(x, y)` at `(s · height + y) · width + x`. Each entry is a device depth
/// whose two lowest bits hold whether the surface faces the camera (bit 0) and whether
/// layer 0 would keep it under the material's face culling (bit 1); 0 is an empty slot.
pub(crate) struct LayerList {
    pub buffer: Buffer,
    pub bytes: u64,
}

/// A camera's buffers of bounds, kept while the tile grid keeps its size.
pub(crate) struct ReachBuffers {
    pub grid: UVec2,
    pub tiles: Buffer,
    /// Per tile, the farthest view depth an occluder can have there: the peel reads it.
    pub bounds: Buffer,
    pub far_reaching: Buffer,
}

/// Where each stage removes its per-camera components from the render entities of cameras
/// that no longer get ambient occlusion (see [`remove_without_ao_view`]): right after the
/// extracted commands take their [`AoView`] away, before any system of ours prepares or
/// reads those components, so no stage ever runs with stale bind groups.
#[derive(bevy::ecs::schedule::SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) struct ViewCleanupSystems;

/// Removes the per-camera component `C` of a stage from every render entity that no longer
/// has an [`AoView`], as Bevy's `SyncComponentPlugin` removes an extracted component's
/// target. Each stage adds it, in [`ViewCleanupSystems`], for each of its own components.
pub(crate) fn remove_without_ao_view<C: Component>(
    mut commands: Commands,
    stale: Query<Entity, (With<C>, Without<AoView>)>,
) {
    for entity in &stale {
        commands.entity(entity).remove::<C>();
    }
}

/// The history texture the temporal stage writes this frame (`Rgba16Uint`, one texel per
/// viewport pixel; the frames a pixel's AO averages are `history_frames` in
/// `common.wgsl`), while the camera accumulates: the blur narrows its kernel where the
/// history is long.
#[derive(Component, Clone)]
pub(crate) struct AccumulatedHistory(pub TextureView);
