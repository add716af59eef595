//! The peel's render phase: [`AoPeel3d`], the binned phase item every layer draws, how an
//! item is drawn ([`DrawPeel`]), and the extraction that gives each camera that peels its
//! phase ([`extract_peel_phases`]).

use core::ops::Range;

use bevy::{
    core_pipeline::prepass::{OpaqueNoLightmap3dBatchSetKey, OpaqueNoLightmap3dBinKey},
    pbr::{DrawMesh, SetMeshBindGroup, SetMeshViewEmptyBindGroup},
    platform::collections::{HashMap, HashSet},
    prelude::*,
    render::{
        Extract,
        batching::gpu_preprocessing::{GpuPreprocessingMode, GpuPreprocessingSupport},
        render_phase::{
            BinnedPhaseItem, CachedRenderPipelinePhaseItem, DrawFunctionId, PhaseItem,
            PhaseItemExtraIndex, SetItemPipeline, ViewBinnedRenderPhases,
        },
        render_resource::CachedRenderPipelineId,
        renderer::RenderDevice,
        sync_world::MainEntity,
        view::{NoIndirectDrawing, RetainedViewEntity},
    },
};

use super::{
    material::SetPeelMaskBindGroup,
    records_facing,
    single_pass::{SinglePassSupport, captures_in_one_pass},
};
use crate::{
    MultiLayerSsao,
    extract::{UsableCamera, gets_ambient_occlusion},
    layer_count::LayerCoverage,
    view_resources::layer_border,
};

/// The depth-peeling phase: a camera's opaque and alpha-masked meshes, rendered once per
/// layer. Alpha-masked items carry their mask's slot in the batch set key's
/// `material_bind_group_index`, so items with different masks never share a draw.
pub(crate) struct AoPeel3d {
    batch_set_key: OpaqueNoLightmap3dBatchSetKey,
    representative_entity: (Entity, MainEntity),
    batch_range: Range<u32>,
    extra_index: PhaseItemExtraIndex,
}

impl PhaseItem for AoPeel3d {
    fn entity(&self) -> Entity {
        self.representative_entity.0
    }

    fn main_entity(&self) -> MainEntity {
        self.representative_entity.1
    }

    fn draw_function(&self) -> DrawFunctionId {
        self.batch_set_key.draw_function
    }

    fn batch_range(&self) -> &Range<u32> {
        &self.batch_range
    }

    fn batch_range_mut(&mut self) -> &mut Range<u32> {
        &mut self.batch_range
    }

    fn extra_index(&self) -> PhaseItemExtraIndex {
        self.extra_index.clone()
    }

    fn batch_range_and_extra_index_mut(&mut self) -> (&mut Range<u32>, &mut PhaseItemExtraIndex) {
        (&mut self.batch_range, &mut self.extra_index)
    }
}

impl AoPeel3d {
    /// The slot of the item's alpha mask ([`material`](super::material)), if it has one.
    pub(super) fn mask_slot(&self) -> Option<u32> {
        self.batch_set_key.material_bind_group_index
    }
}

impl BinnedPhaseItem for AoPeel3d {
    type BatchSetKey = OpaqueNoLightmap3dBatchSetKey;
    type BinKey = OpaqueNoLightmap3dBinKey;

    fn new(
        batch_set_key: Self::BatchSetKey,
        _bin_key: Self::BinKey,
        representative_entity: (Entity, MainEntity),
        batch_range: Range<u32>,
        extra_index: PhaseItemExtraIndex,
    ) -> Self {
        Self {
            batch_set_key,
            representative_entity,
            batch_range,
            extra_index,
        }
    }
}

impl CachedRenderPipelinePhaseItem for AoPeel3d {
    fn cached_pipeline(&self) -> CachedRenderPipelineId {
        self.batch_set_key.pipeline
    }
}

/// How a peel item is drawn. Group 0 (the layer's bind group) is set by
/// [`peel`](super::peel) before the phase renders, once per layer; pipelines of the phase
/// share its layout, so it stays bound. Group 3 is the alpha mask, for masked items only.
pub(super) type DrawPeel = (
    SetItemPipeline,
    SetMeshViewEmptyBindGroup<1>,
    SetMeshBindGroup<2>,
    SetPeelMaskBindGroup<3>,
    DrawMesh,
);

/// Peel phases created this frame: their views' meshes are all queued, not only the
/// newly visible ones.
#[derive(Resource, Default)]
pub(super) struct NewPeelPhases(pub(super) HashSet<RetainedViewEntity>);

/// What every item of a camera's peel phase is specialized for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct PeelPhaseKind {
    /// The layers record which way each surface faces.
    pub facing: bool,
    /// The layers are captured in one pass ([`LayerCapture::SinglePass`](crate::LayerCapture)
    /// on a GPU that can).
    pub single_pass: bool,
}

/// Each peel phase's [`PeelPhaseKind`]. Every item of a phase draws into the same
/// attachments with the same group 0, so a view whose kind changes gets a new phase,
/// queued in full. The layer textures and the pass follow the kind recorded here, so all
/// agree within a frame.
#[derive(Resource, Default)]
pub(crate) struct PeelPhaseKinds(pub(crate) HashMap<RetainedViewEntity, PeelPhaseKind>);

type PeelCameraQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static Camera,
        &'static MultiLayerSsao,
        Has<NoIndirectDrawing>,
        UsableCamera,
    ),
>;

/// Creates a peel phase for every camera that gets AO and whose settings need layers,
/// and drops the others.
pub(super) fn extract_peel_phases(
    cameras: Extract<PeelCameraQuery>,
    mut phases: ResMut<ViewBinnedRenderPhases<AoPeel3d>>,
    (mut new_phases, mut kinds): (ResMut<NewPeelPhases>, ResMut<PeelPhaseKinds>),
    gpu_preprocessing_support: Res<GpuPreprocessingSupport>,
    (single_pass_support, device, coverage): (
        Res<SinglePassSupport>,
        Res<RenderDevice>,
        Res<LayerCoverage>,
    ),
    mut live: Local<HashSet<RetainedViewEntity>>,
) {
    live.clear();
    for (entity, camera, settings, no_indirect_drawing, (depth, normal)) in &cameras {
        let size = camera.physical_viewport_size().unwrap_or_default();
        // As the camera's `AoView` has them: the layers captured this frame.
        let (settings, _) = coverage.settings_for(entity.into(), settings);
        if !gets_ambient_occlusion(camera, depth, normal) || !settings.peels(size.x) {
            continue;
        }
        let view = RetainedViewEntity::new(entity.into(), None, 0);
        let border = layer_border(&settings, size, device.limits().max_texture_dimension_2d)
            .unwrap_or_default();
        let kind = PeelPhaseKind {
            facing: records_facing(&settings),
            single_pass: captures_in_one_pass(
                &settings,
                size + UVec2::splat(2 * border),
                &single_pass_support,
            ),
        };
        if kinds.0.insert(view, kind) != Some(kind) {
            phases.remove(&view);
        }
        if !phases.contains_key(&view) {
            new_phases.0.insert(view);
        }
        let mode = gpu_preprocessing_support.min(if no_indirect_drawing {
            GpuPreprocessingMode::PreprocessingOnly
        } else {
            GpuPreprocessingMode::Culling
        });
        phases.prepare_for_new_frame(view, mode);
        live.insert(view);
    }
    phases.retain(|view, _| live.contains(view));
    new_phases.0.retain(|view| live.contains(view));
    kinds.0.retain(|view, _| live.contains(view));
}
