//! The peel's pipelines: [`PeelPipeline`], the depth-only mesh pipeline every layer draws
//! with, specialized per mesh layout and [`PeelPipelineKey`], the full-screen pipelines
//! that copy the prepass depth into layer 0 (`prepass_copy.wgsl`), and, for the
//! single-pass capture, the mesh pipeline that fills the lists of surfaces and the
//! full-screen pipelines that read them into the layers.

use bevy::{
    asset::load_embedded_asset,
    core_pipeline::FullscreenShader,
    mesh::MeshVertexBufferLayoutRef,
    pbr::{
        MeshPipeline, MeshPipelineKey, MeshPipelineViewLayoutKey, setup_morph_and_skinning_defs,
    },
    prelude::*,
    render::{
        render_resource::{
            binding_types::{
                storage_buffer_read_only_sized, storage_buffer_sized, texture_depth_2d,
                uniform_buffer,
            },
            *,
        },
        renderer::RenderDevice,
    },
};

use super::{PeelUniform, material, single_pass::SinglePassSupport};
use crate::uniform::AoSettingsUniform;

/// The peel's mesh pipelines, specialized per mesh layout.
#[derive(Resource)]
pub(crate) struct PeelPipeline {
    mesh_pipeline: MeshPipeline,
    pub(super) layout: BindGroupLayoutDescriptor,
    empty_layout: BindGroupLayoutDescriptor,
    /// Group 3 of alpha-masked items' pipelines.
    pub(super) mask_layout: BindGroupLayoutDescriptor,
    shader: Handle<Shader>,
    /// Stands in for the previous layer in layer 0's bind group, which reads none.
    pub(super) no_previous_layer: TextureView,
    /// Stands in for the bounds of [`reach`](super::reach) where the layers keep every
    /// surface.
    pub(super) no_reach_bounds: Buffer,
    /// Writes the prepass depth into layer 0's inner rectangle: without, and with, the
    /// facing attachment (which it leaves as the peel wrote it).
    prepass_copy: CachedRenderPipelineId,
    prepass_copy_with_facing: CachedRenderPipelineId,
    pub(super) prepass_copy_layout: BindGroupLayoutDescriptor,
    /// Group 0 of the single-pass capture and of its resolve: the layer's uniform, the
    /// prepass depth and the lists of surfaces.
    pub(super) single_pass_layout: BindGroupLayoutDescriptor,
    /// Reads the lists into a layer, without and with the facing attachment; `None` on a
    /// GPU that cannot capture in one pass.
    resolve: Option<[CachedRenderPipelineId; 2]>,
}

/// The format of the layers' facing attachment (1 = front face).
pub(super) const FACING_FORMAT: TextureFormat = TextureFormat::R8Uint;

impl PeelPipeline {
    /// The prepass copy that fits a pass with (`facing`) or without the facing attachment.
    pub(super) fn prepass_copy(&self, facing: bool) -> CachedRenderPipelineId {
        if facing {
            self.prepass_copy_with_facing
        } else {
            self.prepass_copy
        }
    }

    /// The pass that reads the lists of surfaces into a layer, with (`facing`) or without
    /// the facing attachment.
    pub(super) fn resolve(&self, facing: bool) -> Option<CachedRenderPipelineId> {
        self.resolve.map(|ids| ids[usize::from(facing)])
    }
}

pub(super) fn init_peel_pipeline(world: &mut World) {
    let mesh_pipeline = world.resource::<MeshPipeline>().clone();
    let single_pass_supported = world.resource::<SinglePassSupport>().is_supported();
    let layout = BindGroupLayoutDescriptor::new(
        "multilayer_ssao_peel_bind_group_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::VERTEX_FRAGMENT,
            (
                uniform_buffer::<PeelUniform>(true),
                texture_depth_2d(),
                reach_bounds_entry(),
            ),
        ),
    );
    let empty_layout = mesh_pipeline
        .get_view_layout(MeshPipelineViewLayoutKey::empty())
        .empty_layout;
    let no_previous_layer = world
        .resource::<RenderDevice>()
        .create_texture(&TextureDescriptor {
            label: Some("multilayer_ssao_no_previous_layer"),
            size: Extent3d {
                width: 1,
                height: 1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: TextureDimension::D2,
            format: super::textures::LAYER_FORMAT,
            usage: TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        })
        .create_view(&TextureViewDescriptor::default());
    // Bound where the layers keep every surface, which the shader then never reads (a
    // storage binding cannot be empty).
    let no_reach_bounds = world
        .resource::<RenderDevice>()
        .create_buffer(&BufferDescriptor {
            label: Some("multilayer_ssao_no_reach_bounds"),
            size: 4,
            usage: BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
    let shader = load_embedded_asset!(world, "peel.wgsl");
    let prepass_copy_layout = BindGroupLayoutDescriptor::new(
        "multilayer_ssao_prepass_copy_bind_group_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::FRAGMENT,
            (
                uniform_buffer::<AoSettingsUniform>(true),
                texture_depth_2d(),
            ),
        ),
    );
    let copy_shader = load_embedded_asset!(world, "prepass_copy.wgsl");
    let fullscreen = world.resource::<FullscreenShader>().to_vertex_state();
    let queue_prepass_copy = |label: &'static str, targets: Vec<Option<ColorTargetState>>| {
        world
            .resource::<PipelineCache>()
            .queue_render_pipeline(depth_writing_pass(
                label,
                prepass_copy_layout.clone(),
                fullscreen.clone(),
                FragmentState {
                    shader: copy_shader.clone(),
                    entry_point: Some("copy_prepass_depth".into()),
                    targets,
                    shader_defs: crate::compute::shared_shader_defs(),
                },
            ))
    };
    let prepass_copy = queue_prepass_copy("multilayer_ssao_prepass_copy_pipeline", vec![]);
    let single_pass_layout = BindGroupLayoutDescriptor::new(
        "multilayer_ssao_single_pass_bind_group_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::VERTEX_FRAGMENT,
            (
                uniform_buffer::<PeelUniform>(true),
                texture_depth_2d(),
                // Read and written by fragment shaders only: a writable binding visible to
                // vertex shaders would need a feature of its own.
                storage_buffer_sized(false, None).visibility(ShaderStages::FRAGMENT),
                reach_bounds_entry(),
            ),
        ),
    );
    // Compiled only where the GPU can run them: they write storage from fragment shaders.
    let resolve = single_pass_supported.then(|| {
        [false, true].map(|facing| {
            let mut shader_defs = vec!["SINGLE_PASS".into()];
            let mut targets = Vec::new();
            if facing {
                shader_defs.push("LAYER_FACING".into());
                targets.push(Some(ColorTargetState {
                    format: FACING_FORMAT,
                    blend: None,
                    write_mask: ColorWrites::ALL,
                }));
            }
            world
                .resource::<PipelineCache>()
                .queue_render_pipeline(depth_writing_pass(
                    "multilayer_ssao_layer_list_resolve_pipeline",
                    single_pass_layout.clone(),
                    fullscreen.clone(),
                    FragmentState {
                        shader: shader.clone(),
                        shader_defs,
                        entry_point: Some("resolve_layer".into()),
                        targets,
                    },
                ))
        })
    });
    // Layer 0's facing inside the viewport stays the peel's: its first surface is the
    // prepass's wherever the peel draws what the prepass draws.
    let prepass_copy_with_facing = queue_prepass_copy(
        "multilayer_ssao_prepass_copy_with_facing_pipeline",
        vec![Some(ColorTargetState {
            format: FACING_FORMAT,
            blend: None,
            write_mask: ColorWrites::empty(),
        })],
    );
    world.insert_resource(PeelPipeline {
        mesh_pipeline,
        layout,
        empty_layout,
        mask_layout: material::mask_layout(),
        shader,
        no_previous_layer,
        no_reach_bounds,
        prepass_copy,
        prepass_copy_with_facing,
        prepass_copy_layout,
        single_pass_layout,
        resolve,
    });
}

/// The layer fragments' read-only bounds of [`reach`](super::reach).
fn reach_bounds_entry() -> BindGroupLayoutEntryBuilder {
    storage_buffer_read_only_sized(false, None).visibility(ShaderStages::FRAGMENT)
}

/// A full-screen pass that writes every texel of a layer's depth (`fragment` gives the
/// depth): the prepass copy and the resolve of the lists.
fn depth_writing_pass(
    label: &'static str,
    layout: BindGroupLayoutDescriptor,
    vertex: VertexState,
    fragment: FragmentState,
) -> RenderPipelineDescriptor {
    RenderPipelineDescriptor {
        label: Some(label.into()),
        layout: vec![layout],
        vertex,
        fragment: Some(fragment),
        depth_stencil: Some(DepthStencilState {
            format: super::textures::LAYER_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(CompareFunction::Always),
            stencil: StencilState::default(),
            bias: DepthBiasState::default(),
        }),
        ..default()
    }
}

/// What a peel pipeline depends on besides the mesh's vertex layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) struct PeelPipelineKey {
    pub(super) mesh_key: MeshPipelineKey,
    /// The faces layer 0 culls, as the prepass would (already flipped for views that
    /// invert culling).
    pub(super) layer_0_cull: Option<Face>,
    /// The material has an alpha mask (group 3), read with which UV set.
    pub(super) alpha_mask: Option<MaskUv>,
    /// The layers record which way each surface faces (a colour attachment when peeling;
    /// in one pass, layer 0's facing candidates are inserted into the lists).
    pub(super) facing: bool,
    /// The fragments are inserted into the lists of surfaces instead of depth-tested.
    pub(super) single_pass: bool,
}

/// The UV set an alpha mask's texture is read with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum MaskUv {
    Uv0,
    Uv1,
}

impl SpecializedMeshPipeline for PeelPipeline {
    type Key = PeelPipelineKey;

    fn specialize(
        &self,
        peel_key: Self::Key,
        layout: &MeshVertexBufferLayoutRef,
    ) -> Result<RenderPipelineDescriptor, SpecializedMeshPipelineError> {
        let key = peel_key.mesh_key;
        let mut shader_defs = Vec::new();
        let mut vertex_attributes = vec![Mesh::ATTRIBUTE_POSITION.at_shader_location(0)];
        // Skinned and morphed meshes get the mesh bind group layout (group 2) that
        // `SetMeshBindGroup` binds for them, and their joint attributes.
        let mesh_layout = setup_morph_and_skinning_defs(
            &self.mesh_pipeline.mesh_layouts,
            layout,
            1,
            &key,
            &mut shader_defs,
            &mut vertex_attributes,
            self.mesh_pipeline.skins_use_uniform_buffers,
        );
        if let Some(batch_size) = self.mesh_pipeline.per_object_buffer_batch_size {
            shader_defs.push(bevy::shader::ShaderDefVal::UInt(
                "PER_OBJECT_BUFFER_BATCH_SIZE".into(),
                batch_size,
            ));
        }
        // Culling applies to triangles only; lines and points are always front-facing.
        let triangles = matches!(
            key.primitive_topology(),
            PrimitiveTopology::TriangleList | PrimitiveTopology::TriangleStrip
        );
        match peel_key.layer_0_cull.filter(|_| triangles) {
            Some(Face::Back) => shader_defs.push("CULL_BACK_IN_LAYER_0".into()),
            Some(Face::Front) => shader_defs.push("CULL_FRONT_IN_LAYER_0".into()),
            None => {}
        }
        let group_0 = if peel_key.single_pass {
            shader_defs.push("SINGLE_PASS".into());
            self.single_pass_layout.clone()
        } else {
            self.layout.clone()
        };
        let mut bind_group_layouts = vec![group_0, self.empty_layout.clone(), mesh_layout];
        if let Some(uv) = peel_key.alpha_mask {
            shader_defs.push("ALPHA_MASK".into());
            let uv = match uv {
                MaskUv::Uv0 => Mesh::ATTRIBUTE_UV_0,
                MaskUv::Uv1 => Mesh::ATTRIBUTE_UV_1,
            };
            // Without UVs the base colour's alpha alone decides.
            if layout.0.contains(uv) {
                shader_defs.push("VERTEX_UVS".into());
                vertex_attributes.push(uv.at_shader_location(3));
            }
            bind_group_layouts.push(self.mask_layout.clone());
        }
        let mut targets = Vec::new();
        if peel_key.facing {
            shader_defs.push("LAYER_FACING".into());
        }
        if peel_key.facing && !peel_key.single_pass {
            targets.push(Some(ColorTargetState {
                format: FACING_FORMAT,
                blend: None,
                write_mask: ColorWrites::ALL,
            }));
        }
        let vertex_buffer_layout = layout.0.get_layout(&vertex_attributes)?;
        Ok(RenderPipelineDescriptor {
            label: Some("multilayer_ssao_peel_pipeline".into()),
            layout: bind_group_layouts,
            vertex: VertexState {
                shader: self.shader.clone(),
                shader_defs: shader_defs.clone(),
                entry_point: Some("vertex".into()),
                buffers: vec![vertex_buffer_layout],
            },
            fragment: Some(FragmentState {
                shader: self.shader.clone(),
                shader_defs,
                entry_point: Some("fragment".into()),
                targets,
            }),
            primitive: PrimitiveState {
                topology: key.primitive_topology(),
                strip_index_format: key.strip_index_format(),
                // Back faces too: behind a closed object's front lies its back. Layer 0
                // culls in the fragment shader instead, as the material says.
                cull_mode: None,
                ..default()
            },
            // The single-pass capture keeps its own order in the lists; its depth
            // attachment (layer 0, which the resolve overwrites) only gives the pass a size.
            depth_stencil: Some(DepthStencilState {
                format: super::textures::LAYER_FORMAT,
                depth_write_enabled: Some(!peel_key.single_pass),
                depth_compare: Some(if peel_key.single_pass {
                    CompareFunction::Always
                } else {
                    CompareFunction::GreaterEqual
                }),
                stencil: StencilState::default(),
                bias: DepthBiasState::default(),
            }),
            ..default()
        })
    }
}
