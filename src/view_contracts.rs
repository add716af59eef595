//! What one stage hands another for a camera this frame: per-view components in the render
//! world, each written by one stage and read by the others, and the system sets that order
//! the writing before the reading. No stage names another stage's systems; they meet here.
//!
//! | component | written by | read by |
//! |---|---|---|
//! | [`LayersWritten`] | `peel`, when every mesh of the layers was drawn | `downsample`, the AO stage, the coverage count |
//! | [`HalfLayersWritten`] | `downsample`, when it writes the layers' half-resolution copy | the AO stage (`Half`, `Dual`) |
//! | [`RefineList`] | `upsample` (the buffer, and the pixels it lists) | the AO stage's refinement, `refined_fraction` |
//! | [`AoViewResources::fresh`](crate::view_resources::AoViewResources::fresh) | the AO stage and `upsample`, when they compute this frame's AO | `temporal`, which accumulates only fresh AO |
//!
//! The per-camera settings ([`AoView`](crate::extract::AoView)), the shared resources
//! ([`AoViewResources`](crate::view_resources::AoViewResources)) and the depth layers
//! (`LayerTextures`, the peel's) live with their writers.

use bevy::{
    prelude::*,
    render::{Render, RenderSystems, render_resource::Buffer},
};

use crate::{readback::BufferReadback, view_resources::StageBindGroupSystems};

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
            .in_set(RenderSystems::PrepareBindGroups)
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
