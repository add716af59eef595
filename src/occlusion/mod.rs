//! The AO stage: ambient occlusion from the depth and normal prepasses (and the depth
//! layers), with the camera's occlusion estimator.
//!
//! Normals come from Bevy's normal prepass (world space, turned to view space in the
//! shader), not from depth derivatives: they are exact at depth edges and cost one fetch.
//! At `Full` resolution the stage writes raw AO into the texture Bevy's PBR samples. In
//! `Half` and `Dual` it writes the half-resolution grid's AO, which the `upsample` stage
//! brings to full resolution; in `Dual` its refinement then recomputes the pixels the
//! upsample listed, in the same texture. The `temporal` and `blur` stages then filter
//! that texture in place.

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::schedule::Core3d,
    pbr::ScreenSpaceAmbientOcclusionResources,
    prelude::*,
    render::{
        GpuResourceAppExt, Render,
        render_resource::{
            binding_types::{
                storage_buffer_read_only_sized, texture_2d, texture_2d_array, texture_depth_2d,
                texture_storage_2d, uniform_buffer,
            },
            *,
        },
        renderer::{RenderContext, ViewQuery},
        view::{ViewUniform, ViewUniformOffset},
    },
    shader::load_shader_library,
};

use crate::{
    AoTextureFormat,
    ao_texture::output_view_if_compatible,
    budget::StageTimer,
    compute::{ComputeDispatch, Workgroups, compute_layout_with, record_timed, sequential_entries},
    diagnostics::{OCCLUSION_SPAN, REFINE_SPAN},
    settings::EstimatorKind,
    texel_reads::{ReadCounting, TexelReadCounter},
    uniform::{AoSettingsUniform, StageBindings, half_size},
    view_contracts::{
        AoView, AoViewResources, HalfLayersWritten, LayerTextures, LayersWritten,
        REFINE_COUNT_OFFSET, ReadingBindGroupSystems, RefineList,
    },
    view_contracts::{ViewCleanupSystems, remove_without_ao_view},
};

crate::stage_plugin! {
    /// The AO stage, added by [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
    OcclusionPlugin
}

fn build(app: &mut App) {
    // The modules `occlusion.wgsl` imports: what the estimators share, and one module per
    // estimator.
    load_shader_library!(app, "bindings.wgsl");
    load_shader_library!(app, "kernel.wgsl");
    load_shader_library!(app, "slices.wgsl");
    load_shader_library!(app, "intervals.wgsl");
    load_shader_library!(app, "horizon.wgsl");
    load_shader_library!(app, "cosine_horizon.wgsl");
    load_shader_library!(app, "bitmask.wgsl");
    load_shader_library!(app, "ray_marched.wgsl");
    embedded_asset!(app, "occlusion.wgsl");
}

fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<OcclusionPipeline>()
        .init_resource::<SpecializedComputePipelines<OcclusionPipeline>>()
        .add_systems(
            Render,
            (
                (
                    remove_without_ao_view::<OcclusionPipelines>,
                    remove_without_ao_view::<OcclusionBindGroup>,
                    remove_without_ao_view::<RefineBindGroup>,
                )
                    .in_set(ViewCleanupSystems),
                // Both read the readiness markers; the bind groups are made for the
                // pipelines picked.
                (prepare_occlusion_pipelines, prepare_occlusion_bind_groups)
                    .chain()
                    .in_set(ReadingBindGroupSystems),
            ),
        )
        .add_systems(
            Core3d,
            (
                occlusion.in_set(crate::MultiLayerSsaoSystems::Occlusion),
                refine.in_set(crate::MultiLayerSsaoSystems::Refine),
            ),
        );
}

/// The AO compute pipelines, specialized per [`OcclusionPipelineKey`] when a camera first
/// needs one: a camera that never asks for an estimator or a grid does not compile it.
#[derive(Resource)]
pub(crate) struct OcclusionPipeline {
    shader: Handle<Shader>,
    format: AoTextureFormat,
    /// Bind group layouts by grid and [`LayerBindings`].
    layouts: [[BindGroupLayoutDescriptor; 3]; 3],
    counting: ReadCounting,
}

/// Where the AO is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum OcclusionGrid {
    /// Every pixel.
    Full = 0,
    /// The half-resolution grid.
    Half = 1,
    /// The pixels of the dual-resolution refine list.
    Refine = 2,
}

/// Which depth layers the pass reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum LayerBindings {
    /// The prepass depth alone.
    None = 0,
    /// The depth layers (shader def `MULTI_LAYER`).
    Depth = 1,
    /// The depth layers and which way each surface faces (`LAYER_FACING` too): an R8Uint
    /// array at full resolution, the sign of the half-resolution layers' depth.
    DepthAndFacing = 2,
}

/// One AO pipeline variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) struct OcclusionPipelineKey {
    pub grid: OcclusionGrid,
    pub layers: LayerBindings,
    pub estimator: EstimatorKind,
}

/// The binding of the refine list.
const REFINE_LIST_BINDING: u32 = 5;
/// The binding of the depth layers (`MULTI_LAYER`).
const LAYERS_BINDING: u32 = 6;
/// The binding of the full-resolution layers' facing (`LAYER_FACING`).
const FACING_BINDING: u32 = 7;

impl OcclusionPipeline {
    fn layout(&self, grid: OcclusionGrid, layers: LayerBindings) -> &BindGroupLayoutDescriptor {
        &self.layouts[grid as usize][layers as usize]
    }
}

impl FromWorld for OcclusionPipeline {
    fn from_world(world: &mut World) -> Self {
        let format = *world.resource::<AoTextureFormat>();
        let float = || texture_2d(TextureSampleType::Float { filterable: false });
        let output = texture_storage_2d(format.texture_format(), StorageTextureAccess::WriteOnly);
        let view = uniform_buffer::<ViewUniform>(true);
        let settings = uniform_buffer::<AoSettingsUniform>(true);
        let full_entries = [view, settings, texture_depth_2d(), float(), output];
        let half_entries = [view, settings, float(), float(), output];
        let list = (
            REFINE_LIST_BINDING,
            storage_buffer_read_only_sized(false, None),
        );
        let depth_layers = (LAYERS_BINDING, texture_2d_array(TextureSampleType::Depth));
        let facing = (FACING_BINDING, texture_2d_array(TextureSampleType::Uint));
        let half_layers = (
            LAYERS_BINDING,
            texture_2d_array(TextureSampleType::Float { filterable: false }),
        );
        let full_layouts = |label: &'static str, list: &[(u32, BindGroupLayoutEntryBuilder)]| {
            let with = |extra: &[(u32, BindGroupLayoutEntryBuilder)]| {
                compute_layout_with(label, &full_entries, &[list, extra].concat())
            };
            [
                with(&[]),
                with(&[depth_layers]),
                with(&[depth_layers, facing]),
            ]
        };
        let half = |extra: &[(u32, BindGroupLayoutEntryBuilder)]| {
            compute_layout_with("multilayer_ssao_occlusion_half", &half_entries, extra)
        };
        Self {
            shader: load_embedded_asset!(world, "occlusion.wgsl"),
            format,
            counting: ReadCounting::of(world),
            layouts: [
                full_layouts("multilayer_ssao_occlusion", &[]),
                // At half resolution the facing is the sign of the layers' depth.
                [half(&[]), half(&[half_layers]), half(&[half_layers])],
                full_layouts("multilayer_ssao_refine", &[list]),
            ],
        }
    }
}

impl SpecializedComputePipeline for OcclusionPipeline {
    type Key = OcclusionPipelineKey;

    fn specialize(&self, key: Self::Key) -> ComputePipelineDescriptor {
        let mut shader_defs = self.format.shader_defs();
        if key.grid == OcclusionGrid::Half {
            shader_defs.push("HALF_RESOLUTION".into());
        }
        if key.layers != LayerBindings::None {
            shader_defs.push("MULTI_LAYER".into());
        }
        if key.layers == LayerBindings::DepthAndFacing {
            shader_defs.push("LAYER_FACING".into());
        }
        if let Some(def) = estimator_shader_def(key.estimator) {
            shader_defs.push(def.into());
        }
        ComputePipelineDescriptor {
            label: Some(
                format!(
                    "multilayer_ssao_occlusion_{:?}_{:?}_{}",
                    key.grid,
                    key.layers,
                    key.estimator.name()
                )
                .into(),
            ),
            layout: self.counting.layouts(self.layout(key.grid, key.layers)),
            shader: self.shader.clone(),
            shader_defs: self.counting.defs(shader_defs),
            entry_point: Some(
                if key.grid == OcclusionGrid::Refine {
                    "refine"
                } else {
                    "occlusion"
                }
                .into(),
            ),
            ..default()
        }
    }
}

/// The shader def that selects `estimator` in `occlusion.wgsl`, which imports the
/// estimator's module with it (none: `horizon.wgsl`).
pub(crate) fn estimator_shader_def(estimator: EstimatorKind) -> Option<&'static str> {
    match estimator {
        EstimatorKind::Horizon => None,
        EstimatorKind::CosineHorizon => Some("ESTIMATOR_COSINE_HORIZON"),
        EstimatorKind::VisibilityBitmask => Some("ESTIMATOR_BITMASK"),
        EstimatorKind::RayMarched => Some("ESTIMATOR_RAY_MARCHED"),
    }
}

/// The bind group of a camera's occlusion stage, and the pipeline it is for.
#[derive(Component)]
pub(crate) struct OcclusionBindGroup {
    bind_group: BindGroup,
    half: bool,
    pipeline: CachedComputePipelineId,
}

/// The bind group of a camera's dual-resolution refinement, and the pipeline it is for.
#[derive(Component)]
pub(crate) struct RefineBindGroup {
    bind_group: BindGroup,
    pipeline: CachedComputePipelineId,
}

/// The pipelines a camera's occlusion stage runs this frame, and the layers they bind
/// ([`LayerBindings::None`] where the layers are not written, or their variant still
/// compiles).
#[derive(Component)]
pub(crate) struct OcclusionPipelines {
    main: CachedComputePipelineId,
    refine: Option<CachedComputePipelineId>,
    layers: LayerBindings,
}

/// What a view's occlusion pipelines are picked from.
type PipelineViewQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static AoViewResources,
        &'static AoView,
        Option<&'static LayerTextures>,
        Has<RefineList>,
        Has<LayersWritten>,
        Has<HalfLayersWritten>,
    ),
>;

/// What a view's occlusion bind groups are made of.
type OcclusionViewQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static AoViewResources,
        &'static OcclusionPipelines,
        &'static crate::view_contracts::AoInputs,
        &'static ScreenSpaceAmbientOcclusionResources,
        Option<&'static LayerTextures>,
        Option<&'static RefineList>,
    ),
>;

/// Which depth layers the AO pass binds for `layers`.
fn layer_bindings(layers: Option<&LayerTextures>) -> LayerBindings {
    match layers {
        None => LayerBindings::None,
        Some(layers) if layers.facing.is_some() => LayerBindings::DepthAndFacing,
        Some(_) => LayerBindings::Depth,
    }
}

/// The AO variant a camera needs this frame, up to the layers it binds.
struct Variant {
    grid: OcclusionGrid,
    refine: bool,
    estimator: EstimatorKind,
}

/// The pipelines of one [`Variant`]: its main pass, and its refinement in Dual.
struct VariantPipelines {
    main: CachedComputePipelineId,
    refine: Option<CachedComputePipelineId>,
}

impl Variant {
    fn specialize(
        &self,
        pipelines: &mut SpecializedComputePipelines<OcclusionPipeline>,
        cache: &PipelineCache,
        pipeline: &OcclusionPipeline,
        layers: LayerBindings,
    ) -> VariantPipelines {
        let mut id = |grid| {
            pipelines.specialize(
                cache,
                pipeline,
                OcclusionPipelineKey {
                    grid,
                    layers,
                    estimator: self.estimator,
                },
            )
        };
        VariantPipelines {
            main: id(self.grid),
            refine: self.refine.then(|| id(OcclusionGrid::Refine)),
        }
    }
}

impl VariantPipelines {
    fn ready(&self, cache: &PipelineCache) -> bool {
        cache.get_compute_pipeline(self.main).is_some()
            && self
                .refine
                .is_none_or(|id| cache.get_compute_pipeline(id).is_some())
    }
}

/// `entries`, and the depth layers (and their facing) that `layers` binds.
fn with_layers<'a>(
    mut entries: Vec<BindGroupEntry<'a>>,
    layers: Option<&'a TextureView>,
    facing: Option<&'a TextureView>,
) -> Vec<BindGroupEntry<'a>> {
    for (binding, view) in [(LAYERS_BINDING, layers), (FACING_BINDING, facing)] {
        if let Some(view) = view {
            entries.push(BindGroupEntry {
                binding,
                resource: view.into_binding(),
            });
        }
    }
    entries
}

/// Specializes the pipelines each camera's AO needs this frame, for its grid, estimator
/// and the depth layers written this frame (see [`OcclusionPipelines`]).
pub(crate) fn prepare_occlusion_pipelines(
    mut commands: Commands,
    pipeline_cache: Res<PipelineCache>,
    pipeline: Res<OcclusionPipeline>,
    mut pipelines: ResMut<SpecializedComputePipelines<OcclusionPipeline>>,
    views: PipelineViewQuery,
) {
    for (entity, resources, view, layer_textures, refines, layers_written, half_layers_written) in
        &views
    {
        // Layers not written in full this frame would be stale: use the prepass alone. On
        // the half-resolution grid the AO reads their half-resolution copy (and Dual's
        // refinement the layers themselves, which that copy needs written).
        let written = layer_textures.filter(|_| {
            if resources.half.is_some() {
                half_layers_written
            } else {
                layers_written
            }
        });
        let grid = if resources.half.is_some() {
            OcclusionGrid::Half
        } else {
            OcclusionGrid::Full
        };
        let variant = Variant {
            grid,
            refine: refines,
            estimator: view.settings.estimator.kind(),
        };
        let mut layers = layer_bindings(written);
        let mut ids = variant.specialize(&mut pipelines, &pipeline_cache, &pipeline, layers);
        // All of a frame's AO dispatches come from one variant. While a layered
        // variant compiles (as when layers are switched on), Dual would otherwise mix
        // layered half-resolution AO with single-layer refinement, or the reverse.
        if written.is_some() && !ids.ready(&pipeline_cache) {
            layers = LayerBindings::None;
            ids = variant.specialize(&mut pipelines, &pipeline_cache, &pipeline, layers);
        }
        commands.entity(entity).insert(OcclusionPipelines {
            main: ids.main,
            refine: ids.refine,
            layers,
        });
    }
}

/// Makes each camera's bind groups for the pipelines [`prepare_occlusion_pipelines`]
/// picked.
pub(crate) fn prepare_occlusion_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    pipeline: Res<OcclusionPipeline>,
    views: OcclusionViewQuery,
) {
    let Some((view_binding, settings_binding)) = bindings.uniforms() else {
        return;
    };
    let create = |label, grid, layers, entries: &[BindGroupEntry]| {
        let layout = pipeline.layout(grid, layers);
        bindings.device.create_bind_group(
            label,
            &bindings.pipeline_cache.get_bind_group_layout(layout),
            entries,
        )
    };
    for (entity, resources, ids, inputs, ssao_resources, layer_textures, refine_list) in &views {
        let mut entity_commands = commands.entity(entity);
        let (depth, normal) = (&inputs.depth, &inputs.normal);
        let Some(output) = output_view_if_compatible(ssao_resources, *bindings.format) else {
            entity_commands.remove::<(OcclusionBindGroup, RefineBindGroup)>();
            continue;
        };
        let layer_bindings = ids.layers;
        let layers = layer_textures.filter(|_| layer_bindings != LayerBindings::None);
        let facing = layers.and_then(|layers| layers.facing.as_ref());
        let full = sequential_entries([
            view_binding.clone(),
            settings_binding.clone(),
            depth.into_binding(),
            normal.into_binding(),
            output.into_binding(),
        ]);
        let bind_group = match &resources.half {
            Some(half) => create(
                "multilayer_ssao_occlusion_half_bind_group",
                OcclusionGrid::Half,
                layer_bindings,
                &with_layers(
                    sequential_entries([
                        view_binding.clone(),
                        settings_binding.clone(),
                        half.depth.default_view.into_binding(),
                        half.normal.default_view.into_binding(),
                        half.ao.default_view.into_binding(),
                    ]),
                    layers.and_then(|layers| layers.half_array_view.as_ref()),
                    None,
                ),
            ),
            None => create(
                "multilayer_ssao_occlusion_bind_group",
                OcclusionGrid::Full,
                layer_bindings,
                &with_layers(
                    full.clone(),
                    layers.map(|layers| &layers.array_view),
                    facing.map(|facing| &facing.array_view),
                ),
            ),
        };
        entity_commands.insert(OcclusionBindGroup {
            bind_group,
            half: resources.half.is_some(),
            pipeline: ids.main,
        });
        match refine_list.zip(ids.refine) {
            Some((list, refine_pipeline)) => {
                // The full-resolution bindings, the list, and the layers.
                let mut entries = full;
                entries.push(BindGroupEntry {
                    binding: REFINE_LIST_BINDING,
                    resource: list.buffer.as_entire_binding(),
                });
                let bind_group = create(
                    "multilayer_ssao_refine_bind_group",
                    OcclusionGrid::Refine,
                    layer_bindings,
                    &with_layers(
                        entries,
                        layers.map(|layers| &layers.array_view),
                        facing.map(|facing| &facing.array_view),
                    ),
                );
                entity_commands.insert(RefineBindGroup {
                    bind_group,
                    pipeline: refine_pipeline,
                });
            }
            None => {
                entity_commands.remove::<RefineBindGroup>();
            }
        }
    }
}

/// The `Core3d` system of the occlusion stage. Runs after the prepass and before the main pass,
/// on every pixel or on the half-resolution grid.
pub(crate) fn occlusion(
    view: ViewQuery<(
        &ViewUniformOffset,
        &AoViewResources,
        &OcclusionBindGroup,
        Option<&StageTimer>,
    )>,
    pipeline_cache: Res<PipelineCache>,
    counter: Option<Res<TexelReadCounter>>,
    mut ctx: RenderContext,
) {
    let (view_offset, resources, bind_group, timer) = view.into_inner();
    let size = if bind_group.half {
        half_size(resources.size)
    } else {
        resources.size
    };
    let Some(compute_pipeline) = pipeline_cache.get_compute_pipeline(bind_group.pipeline) else {
        return;
    };
    record_timed(
        &mut ctx,
        OCCLUSION_SPAN,
        timer,
        counter.as_deref(),
        &[ComputeDispatch {
            label: "multilayer_ssao_occlusion",
            pipeline: compute_pipeline,
            bind_group: &bind_group.bind_group,
            offsets: &[view_offset.offset, resources.uniform_offset],
            workgroups: Workgroups::Covering(size),
        }],
    );
    resources.fresh.mark_computed(bind_group.half);
}

/// The `Core3d` system of the dual-resolution refinement: full-resolution AO on the
/// pixels the upsample stage listed, dispatched indirectly so its cost follows their
/// number. Runs after the upsample stage and before the blur.
pub(crate) fn refine(
    view: ViewQuery<(
        &ViewUniformOffset,
        &AoViewResources,
        &RefineBindGroup,
        &RefineList,
        Option<&StageTimer>,
    )>,
    pipeline_cache: Res<PipelineCache>,
    counter: Option<Res<TexelReadCounter>>,
    mut ctx: RenderContext,
) {
    let (view_offset, resources, bind_group, list, timer) = view.into_inner();
    let Some(compute_pipeline) = pipeline_cache.get_compute_pipeline(bind_group.pipeline) else {
        return;
    };
    record_timed(
        &mut ctx,
        REFINE_SPAN,
        timer,
        counter.as_deref(),
        &[ComputeDispatch {
            label: "multilayer_ssao_refine",
            pipeline: compute_pipeline,
            bind_group: &bind_group.bind_group,
            offsets: &[view_offset.offset, resources.uniform_offset],
            workgroups: Workgroups::Indirect(&list.buffer),
        }],
    );
    list.readback
        .record_copy(ctx.command_encoder(), &list.buffer, REFINE_COUNT_OFFSET);
}
