//! What the peel needs of each mesh's material: which faces layer 0 culls, and the alpha
//! mask every layer honours.
//!
//! The prepass draws a mesh with its material's own pipeline; the peel draws every mesh
//! with one depth-only pipeline, so it carries over the two material properties that
//! change which fragments exist:
//!
//! - **Face culling**, in layer 0 only, so the border shows what the prepass would have
//!   drawn there (inside the viewport layer 0 is the prepass itself). A
//!   `StandardMaterial` culls as its `cull_mode` says (flipped for views that invert
//!   culling, as Bevy does); other materials are drawn from both sides, as Bevy's prepass
//!   draws them unless their own `specialize` changes it. Deeper layers are always
//!   two-sided: behind a closed object's front face lies its back face, which is where
//!   the object ends and what a layer behind the front must find.
//! - **Alpha masks** of `StandardMaterial`s with `AlphaMode::Mask(cutoff)` (and
//!   `AlphaToCoverage`, which Bevy's prepass masks at 0.05 without MSAA), in every
//!   layer: a fragment whose `base_color.alpha × base_color_texture.a` (at `uv_transform ·
//!   uv`, on the material's `base_color_channel`) is below the cutoff is discarded, as
//!   Bevy's `prepass_alpha_discard` does.
//!   Other alpha-masked materials are peeled solid.

use bevy::{
    ecs::system::{SystemParamItem, lifetimeless::SRes},
    math::Affine2,
    platform::collections::HashMap,
    prelude::*,
    render::{
        Extract,
        render_asset::RenderAssets,
        render_phase::{
            RenderCommand, RenderCommandResult, TrackedRenderPass, ViewBinnedRenderPhases,
        },
        render_resource::{
            binding_types::{sampler, texture_2d, uniform_buffer},
            *,
        },
        renderer::{RenderDevice, RenderQueue},
        sync_world::MainEntity,
        texture::{FallbackImage, GpuImage},
    },
};

use super::{phase::AoPeel3d, pipeline::PeelPipeline};

/// The faces layer 0 culls, and the alpha mask, of one material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PeelMaterial {
    /// The faces the prepass culls (before a view's culling inversion).
    pub cull_mode: Option<Face>,
    pub mask: Option<PeelMask>,
}

impl PeelMaterial {
    /// What the peel assumes of a material it cannot read: drawn from both sides, solid.
    const SOLID_TWO_SIDED: Self = Self {
        cull_mode: None,
        mask: None,
    };
}

/// An alpha mask: `base_alpha × texture.a` at `uv_transform · uv` must reach `cutoff`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PeelMask {
    pub cutoff: f32,
    pub base_alpha: f32,
    pub texture: Option<AssetId<Image>>,
    pub uv_transform: Affine2,
    /// The texture is read with the mesh's second UV set (`UV_1`), not its first.
    pub uv_b: bool,
}

/// The materials of the meshes the peel may draw, extracted each frame while any camera
/// peels; each alpha mask has a stable slot, its bind group's index.
#[derive(Resource, Default)]
pub(crate) struct PeelMaterials {
    by_entity: HashMap<MainEntity, AssetId<StandardMaterial>>,
    materials: HashMap<AssetId<StandardMaterial>, PeelMaterial>,
    mask_slots: HashMap<AssetId<StandardMaterial>, u32>,
    next_slot: u32,
}

impl PeelMaterials {
    /// The material of a mesh entity, and its mask's slot if it has one.
    pub fn get(&self, entity: MainEntity) -> (PeelMaterial, Option<u32>) {
        let Some(id) = self.by_entity.get(&entity) else {
            return (PeelMaterial::SOLID_TWO_SIDED, None);
        };
        let material = self
            .materials
            .get(id)
            .copied()
            .unwrap_or(PeelMaterial::SOLID_TWO_SIDED);
        let slot = material.mask.and_then(|_| self.mask_slots.get(id).copied());
        (material, slot)
    }
}

fn peel_material(material: &StandardMaterial) -> PeelMaterial {
    PeelMaterial {
        cull_mode: material.cull_mode,
        mask: match material.alpha_mode {
            AlphaMode::Mask(cutoff) => Some(cutoff),
            // The layers are single-sampled: as Bevy's prepass does without MSAA, they
            // discard alpha-to-coverage fragments below its premultiplied-alpha cutoff,
            // 0.05. (Under MSAA the resolve's nearest sample keeps such a surface where any
            // sample is covered, which is near that cutoff too.)
            AlphaMode::AlphaToCoverage => Some(0.05),
            _ => None,
        }
        .map(|cutoff| PeelMask {
            cutoff,
            base_alpha: material.base_color.alpha(),
            texture: material.base_color_texture.as_ref().map(Handle::id),
            uv_transform: material.uv_transform,
            uv_b: material.base_color_channel == bevy::mesh::UvChannel::Uv1,
        }),
    }
}

/// Reads the `StandardMaterial` of every mesh, while any camera peels.
pub(crate) fn extract_peel_materials(
    meshes: Extract<Query<(Entity, &MeshMaterial3d<StandardMaterial>)>>,
    materials: Extract<Res<Assets<StandardMaterial>>>,
    phases: Res<ViewBinnedRenderPhases<AoPeel3d>>,
    mut peel_materials: ResMut<PeelMaterials>,
) {
    let peel_materials = &mut *peel_materials;
    peel_materials.by_entity.clear();
    peel_materials.materials.clear();
    if phases.is_empty() {
        peel_materials.mask_slots.clear();
        return;
    }
    for (entity, material) in &meshes {
        let id = material.id();
        peel_materials.by_entity.insert(entity.into(), id);
        if peel_materials.materials.contains_key(&id) {
            continue;
        }
        let Some(material) = materials.get(id) else {
            continue;
        };
        let material = peel_material(material);
        if material.mask.is_some() && !peel_materials.mask_slots.contains_key(&id) {
            // Slots are never reused, so a phase item queued with a slot never draws
            // with another material's mask.
            peel_materials
                .mask_slots
                .insert(id, peel_materials.next_slot);
            peel_materials.next_slot += 1;
        }
        peel_materials.materials.insert(id, material);
    }
    let PeelMaterials {
        materials,
        mask_slots,
        ..
    } = peel_materials;
    mask_slots.retain(|id, _| materials.get(id).is_some_and(|m| m.mask.is_some()));
}

/// What a mask's fragment test reads (`PeelMask` in `peel.wgsl`).
#[derive(ShaderType, Clone, Copy)]
struct PeelMaskUniform {
    uv_transform: Mat3,
    base_alpha: f32,
    cutoff: f32,
}

/// The bind group layout of the masks (group 3 of masked peel pipelines).
pub(crate) fn mask_layout() -> BindGroupLayoutDescriptor {
    BindGroupLayoutDescriptor::new(
        "multilayer_ssao_peel_mask_bind_group_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::FRAGMENT,
            (
                uniform_buffer::<PeelMaskUniform>(true),
                texture_2d(TextureSampleType::Float { filterable: true }),
                sampler(SamplerBindingType::Filtering),
            ),
        ),
    )
}

/// Each mask slot's bind group and uniform offset, rebuilt every frame so that a texture
/// that finishes loading, or a changed cutoff, takes effect at once.
#[derive(Resource, Default)]
pub(crate) struct PeelMaskBindGroups {
    uniforms: DynamicUniformBuffer<PeelMaskUniform>,
    bind_groups: HashMap<u32, (BindGroup, u32)>,
}

pub(crate) fn prepare_peel_mask_bind_groups(
    device: Res<RenderDevice>,
    queue: Res<RenderQueue>,
    pipeline_cache: Res<PipelineCache>,
    pipeline: Res<PeelPipeline>,
    materials: Res<PeelMaterials>,
    (images, fallback): (Res<RenderAssets<GpuImage>>, Res<FallbackImage>),
    mut bind_groups: ResMut<PeelMaskBindGroups>,
) {
    let bind_groups = &mut *bind_groups;
    bind_groups.uniforms.clear();
    bind_groups.bind_groups.clear();
    let mut masks = Vec::new();
    for (id, &slot) in &materials.mask_slots {
        let Some(mask) = materials.materials.get(id).and_then(|m| m.mask) else {
            continue;
        };
        let offset = bind_groups.uniforms.push(&PeelMaskUniform {
            uv_transform: Mat3::from(mask.uv_transform),
            base_alpha: mask.base_alpha,
            cutoff: mask.cutoff,
        });
        // No texture, or one still loading: the fallback is white, so the base alpha
        // alone decides.
        let image = mask
            .texture
            .and_then(|texture| images.get(texture))
            .unwrap_or(&fallback.d2);
        masks.push((slot, offset, image));
    }
    bind_groups.uniforms.write_buffer(&device, &queue);
    let Some(binding) = bind_groups.uniforms.binding() else {
        return;
    };
    let layout = pipeline_cache.get_bind_group_layout(&pipeline.mask_layout);
    for (slot, offset, image) in masks {
        let bind_group = device.create_bind_group(
            "multilayer_ssao_peel_mask_bind_group",
            &layout,
            &BindGroupEntries::sequential((binding.clone(), &image.texture_view, &image.sampler)),
        );
        bind_groups.bind_groups.insert(slot, (bind_group, offset));
    }
}

/// Binds an alpha-masked item's mask at group `I`; items without a mask bind nothing.
pub(crate) struct SetPeelMaskBindGroup<const I: usize>;

impl<const I: usize> RenderCommand<AoPeel3d> for SetPeelMaskBindGroup<I> {
    type Param = SRes<PeelMaskBindGroups>;
    type ViewQuery = ();
    type ItemQuery = ();

    fn render<'w>(
        item: &AoPeel3d,
        _view: (),
        _entity: Option<()>,
        bind_groups: SystemParamItem<'w, '_, Self::Param>,
        pass: &mut TrackedRenderPass<'w>,
    ) -> RenderCommandResult {
        let Some(slot) = item.mask_slot() else {
            return RenderCommandResult::Success;
        };
        match bind_groups.into_inner().bind_groups.get(&slot) {
            Some((bind_group, offset)) => {
                pass.set_bind_group(I, bind_group, &[*offset]);
                RenderCommandResult::Success
            }
            None => RenderCommandResult::Skip,
        }
    }
}

impl PeelMaskBindGroups {
    /// Whether the mask of `slot` can be bound this frame.
    pub fn contains(&self, slot: u32) -> bool {
        self.bind_groups.contains_key(&slot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_materials_carry_their_culling_and_mask() {
        let opaque = peel_material(&StandardMaterial::default());
        assert_eq!(opaque.cull_mode, Some(Face::Back));
        assert_eq!(opaque.mask, None);
        let masked = peel_material(&StandardMaterial {
            base_color: Color::srgba(1.0, 1.0, 1.0, 0.25),
            alpha_mode: AlphaMode::Mask(0.4),
            double_sided: true,
            cull_mode: None,
            ..default()
        });
        assert_eq!(masked.cull_mode, None);
        let mask = masked.mask.unwrap();
        assert_eq!((mask.cutoff, mask.base_alpha), (0.4, 0.25));
        assert_eq!(mask.texture, None);
    }
}
