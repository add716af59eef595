//! Counting the layers' coverage for the automatic layer count
//! ([`DepthLayers::auto_count`](crate::DepthLayers::auto_count)): how many viewport
//! pixels each captured layer holds, counted on the GPU after the capture (`coverage.wgsl`)
//! and read back a frame or two later like the refined fraction, into
//! [`LayerCoverage`], from which `layer_count.rs` decides.

use std::sync::{
    Arc,
    atomic::{AtomicU32, Ordering},
};

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::schedule::Core3d,
    diagnostic::{Diagnostic, Diagnostics, RegisterDiagnostic},
    prelude::*,
    render::{
        Render, RenderApp, RenderStartup, RenderSystems,
        diagnostic::RecordDiagnostics,
        render_resource::{
            binding_types::{storage_buffer_sized, texture_2d_array, uniform_buffer},
            *,
        },
        renderer::{RenderContext, ViewQuery},
        sync_world::MainEntity,
    },
};

use super::{Coverage, LayerCoverage, MAX_LAYERS};
use crate::{
    budget::StageTimer,
    compute::WORKGROUP_SIZE,
    diagnostics::{LAYER_COUNT_SPAN, LAYERS_IN_USE},
    readback::BufferReadback,
    uniform::{AoSettingsUniform, StageBindings},
    view_contracts::{
        AoView, AoViewResources, LayerTextures, LayersWritten, StageBindGroupSystems,
        ViewCleanupSystems, remove_without_ao_view,
    },
};

/// Bytes of the counts: one `u32` per layer.
const COUNT_BYTES: u64 = MAX_LAYERS as u64 * 4;

/// A camera's counts on the GPU and their mappable copy.
#[derive(Component)]
pub(crate) struct CoverageBuffers {
    counts: Buffer,
    readback: BufferReadback,
    /// The layers captured in the frame whose counts were last copied, and its pixels.
    copied: Arc<(AtomicU32, AtomicU32)>,
}

/// The counting pass of one camera this frame.
#[derive(Component)]
pub(crate) struct CoverageBindGroup {
    bind_group: BindGroup,
    uniform_offset: u32,
    workgroups: UVec2,
    captured: u32,
    pixels: u32,
}

#[derive(Resource)]
pub(crate) struct CoveragePipeline {
    layout: BindGroupLayoutDescriptor,
    pipeline: CachedComputePipelineId,
}

pub(super) fn build(app: &mut App) {
    embedded_asset!(app, "coverage.wgsl");
    app.register_diagnostic(Diagnostic::new(LAYERS_IN_USE).with_suffix(" layers"));
}

pub(super) fn finish(app: &mut App) {
    let coverage = LayerCoverage::default();
    app.insert_resource(coverage.clone())
        .add_systems(Update, publish_layers_in_use);
    app.sub_app_mut(RenderApp)
        .insert_resource(coverage)
        .add_systems(RenderStartup, init_coverage_pipeline)
        .add_systems(
            Render,
            (
                (
                    remove_without_ao_view::<CoverageBuffers>,
                    remove_without_ao_view::<CoverageBindGroup>,
                )
                    .in_set(ViewCleanupSystems),
                prepare_coverage_bind_groups.in_set(StageBindGroupSystems),
                read_coverage.in_set(RenderSystems::Cleanup),
            ),
        )
        .add_systems(
            Core3d,
            count_layer_coverage.in_set(crate::MultiLayerSsaoSystems::LayerCount),
        );
}

fn init_coverage_pipeline(
    mut commands: Commands,
    asset_server: Res<AssetServer>,
    pipeline_cache: Res<PipelineCache>,
    reads: Option<Res<crate::texel_reads::TexelReads>>,
) {
    let counting = crate::texel_reads::ReadCounting::new(reads.is_some());
    let layout = BindGroupLayoutDescriptor::new(
        "multilayer_ssao_coverage_bind_group_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::COMPUTE,
            (
                uniform_buffer::<AoSettingsUniform>(true),
                texture_2d_array(TextureSampleType::Depth),
                storage_buffer_sized(false, None),
            ),
        ),
    );
    let pipeline = pipeline_cache.queue_compute_pipeline(ComputePipelineDescriptor {
        label: Some("multilayer_ssao_coverage_pipeline".into()),
        layout: counting.layouts(&layout),
        shader: load_embedded_asset!(asset_server.into_inner(), "coverage.wgsl"),
        entry_point: Some("count_layers".into()),
        shader_defs: counting.defs(crate::compute::shared_shader_defs()),
        ..default()
    });
    commands.insert_resource(CoveragePipeline { layout, pipeline });
}

/// What [`prepare_coverage_bind_groups`] reads about each camera.
type CoverageViewQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static AoView,
        &'static AoViewResources,
        Option<&'static LayerTextures>,
        Option<&'static CoverageBuffers>,
    ),
>;

/// Gives every `auto_layers` camera with layers its counts and this frame's counting
/// bind group, and takes them from the others.
pub(super) fn prepare_coverage_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    pipeline: Res<CoveragePipeline>,
    views: CoverageViewQuery,
) {
    let settings_binding = bindings.uniforms().map(|(_, settings)| settings);
    for (entity, view, resources, layers, buffers) in &views {
        let (true, Some(layers), Some(settings_binding)) = (
            view.settings.layers.auto_count,
            layers,
            settings_binding.as_ref(),
        ) else {
            commands
                .entity(entity)
                .remove::<(CoverageBuffers, CoverageBindGroup)>();
            continue;
        };
        let device = &bindings.device;
        let new_buffers = buffers.is_none().then(|| CoverageBuffers {
            counts: device.create_buffer(&BufferDescriptor {
                label: Some("multilayer_ssao_layer_coverage"),
                size: COUNT_BYTES,
                usage: BufferUsages::STORAGE | BufferUsages::COPY_SRC | BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            readback: BufferReadback::new(
                device,
                "multilayer_ssao_layer_coverage_readback",
                COUNT_BYTES,
            ),
            copied: Arc::new((AtomicU32::new(0), AtomicU32::new(0))),
        });
        let counts = &buffers.or(new_buffers.as_ref()).unwrap().counts;
        let bind_group = device.create_bind_group(
            "multilayer_ssao_coverage_bind_group",
            &bindings
                .pipeline_cache
                .get_bind_group_layout(&pipeline.layout),
            &BindGroupEntries::sequential((
                settings_binding.clone(),
                &layers.array_view,
                counts.as_entire_binding(),
            )),
        );
        let bind_group = CoverageBindGroup {
            bind_group,
            uniform_offset: resources.uniform_offset,
            workgroups: (resources.size + UVec2::splat(WORKGROUP_SIZE - 1)) / WORKGROUP_SIZE,
            captured: layers.count,
            pixels: resources.size.x * resources.size.y,
        };
        let mut entity = commands.entity(entity);
        entity.insert(bind_group);
        if let Some(buffers) = new_buffers {
            entity.insert(buffers);
        }
    }
}

/// Records a camera's count of covered pixels per layer, after its layers are written,
/// and its copy for the CPU unless the last copy is still being read.
/// The `Core3d` system of the layer count, after the peel: how many viewport pixels each
/// layer holds, and the copy the readback maps, in [`LAYER_COUNT_SPAN`]. Layers some of
/// whose meshes were not drawn (their pipelines compiling) are not marked written and not
/// counted: counting them would undercount, and the automatic count would drop layers the
/// scene has.
pub(super) fn count_layer_coverage(
    view: ViewQuery<
        (&CoverageBindGroup, &CoverageBuffers, Option<&StageTimer>),
        With<LayersWritten>,
    >,
    pipeline: Res<CoveragePipeline>,
    pipeline_cache: Res<PipelineCache>,
    counter: Option<Res<crate::texel_reads::TexelReadCounter>>,
    mut ctx: RenderContext,
) {
    let (bind_group, buffers, timer) = view.into_inner();
    let Some(compute) = pipeline_cache.get_compute_pipeline(pipeline.pipeline) else {
        return;
    };
    let diagnostics = ctx.diagnostic_recorder();
    let diagnostics = diagnostics.as_deref();
    let time_span = diagnostics.time_span(ctx.command_encoder(), LAYER_COUNT_SPAN);
    let own_span = StageTimer::begin(timer, ctx.command_encoder(), false);
    let encoder = ctx.command_encoder();
    encoder.clear_buffer(&buffers.counts, 0, None);
    {
        let mut pass = encoder.begin_compute_pass(&ComputePassDescriptor {
            label: Some("multilayer_ssao_coverage"),
            timestamp_writes: None,
        });
        pass.set_pipeline(compute);
        pass.set_bind_group(0, &bind_group.bind_group, &[bind_group.uniform_offset]);
        crate::texel_reads::TexelReadCounter::bind(counter.as_deref(), &mut pass);
        pass.dispatch_workgroups(bind_group.workgroups.x, bind_group.workgroups.y, 1);
    }
    if buffers.readback.record_copy(encoder, &buffers.counts, 0) {
        buffers
            .copied
            .0
            .store(bind_group.captured, Ordering::Release);
        buffers.copied.1.store(bind_group.pixels, Ordering::Release);
    }
    own_span.end(ctx.command_encoder());
    time_span.end(ctx.command_encoder());
}

/// After the frame's submission: maps the counts copied into, and reads the mapped ones.
fn read_coverage(views: Query<(&MainEntity, &CoverageBuffers)>, coverage: Res<LayerCoverage>) {
    let mut coverage = coverage.lock();
    coverage.retain(|main, _| views.iter().any(|(m, _)| m == main));
    for (main, buffers) in &views {
        buffers.readback.poll(|bytes| {
            let mut covered = [0; MAX_LAYERS];
            for (k, count) in covered.iter_mut().enumerate() {
                *count = u32::from_le_bytes(bytes[4 * k..4 * k + 4].try_into().unwrap());
            }
            coverage.insert(
                *main,
                Coverage {
                    covered,
                    pixels: buffers.copied.1.load(Ordering::Acquire),
                    captured: buffers.copied.0.load(Ordering::Acquire),
                },
            );
        });
    }
}

/// Publishes the layers in use, averaged over the `auto_layers` cameras.
fn publish_layers_in_use(coverage: Res<LayerCoverage>, mut diagnostics: Diagnostics) {
    let coverage = coverage.lock();
    if coverage.is_empty() {
        return;
    }
    let sum: u32 = coverage.values().map(Coverage::layers_in_use).sum();
    diagnostics.add_measurement(&LAYERS_IN_USE, || sum as f64 / coverage.len() as f64);
}
