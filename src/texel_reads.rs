//! A measuring aid: the depth texels every stage reads, counted on the GPU.
//!
//! With [`TexelReadCountPlugin`] every compute stage that reads depth (the prepass, its
//! half-resolution copy, the depth layers) is built with the `COUNT_TEXEL_READS` shader
//! def, which binds one atomic counter at `@group(1)` and adds each read to it
//! (`count_texel_reads` in `texel_reads.wgsl`). The count is cleared before the first stage
//! and copied out after the last, every frame, and read a frame or two later
//! ([`BufferReadback`]), as [`TexelReads`] in the main world.
//!
//! The atomic per read makes those stages slower: an app that measures GPU time leaves
//! the plugin out. The GPU tests check the count against each stage's closed form.

use std::sync::{
    Arc,
    atomic::{AtomicU64, Ordering},
};

use bevy::{
    core_pipeline::schedule::Core3d,
    prelude::*,
    render::{
        Render, RenderApp, RenderSystems,
        render_resource::{
            BindGroup, BindGroupEntries, BindGroupLayoutDescriptor, BindGroupLayoutEntries, Buffer,
            BufferDescriptor, BufferUsages, ComputePass, PipelineCache, ShaderStages,
            binding_types::storage_buffer_sized,
        },
        renderer::{RenderContext, RenderDevice},
    },
    shader::ShaderDefVal,
};

use crate::{MultiLayerSsaoSystems, readback::BufferReadback};

/// Counts the depth texels the plugin's stages read for a camera's frame, on the GPU: a
/// measuring build for tests and cost studies, not for a game (each read adds an
/// atomic increment). Add it beside [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin);
/// the count appears in the [`TexelReads`] resource.
///
/// What counts: every load of a depth texel by the compute stages (reach bounds, layer
/// count, downsample, occlusion and its refinement, upsample, temporal accumulation,
/// blur). Not counted: normals, AO, motion vectors and history texels, and the peel's
/// rasterization, whose cost is the capture's GPU time. The counter is cleared before each
/// camera's first stage, so with several cameras the count is one camera's (whichever was
/// copied out last); measure with one.
pub struct TexelReadCountPlugin;

impl Plugin for TexelReadCountPlugin {
    fn build(&self, app: &mut App) {
        let reads = TexelReads::default();
        app.insert_resource(reads.clone());
        if let Some(render_app) = app.get_sub_app_mut(RenderApp) {
            render_app.insert_resource(reads);
        }
    }

    fn finish(&self, app: &mut App) {
        let Some(render_app) = crate::supported_render_app(app) else {
            return;
        };
        let device = render_app.world().resource::<RenderDevice>().clone();
        let buffer = device.create_buffer(&BufferDescriptor {
            label: Some("multilayer_ssao_texel_reads"),
            size: COUNTER_BYTES,
            usage: BufferUsages::STORAGE | BufferUsages::COPY_SRC | BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        render_app
            .insert_resource(TexelReadCounter {
                readback: BufferReadback::new(
                    &device,
                    "multilayer_ssao_texel_reads_readback",
                    COUNTER_BYTES,
                ),
                buffer,
                bind_group: None,
            })
            .add_systems(
                Render,
                (
                    prepare_counter_bind_group.in_set(RenderSystems::PrepareBindGroups),
                    read_counter.in_set(RenderSystems::Cleanup),
                ),
            )
            .add_systems(
                Core3d,
                (
                    clear_counter.before(MultiLayerSsaoSystems::ReachBounds),
                    copy_counter.after(MultiLayerSsaoSystems::Blur),
                ),
            );
    }
}

/// The depth texels the plugin's stages read in the last camera frame whose count came
/// back. Present with [`TexelReadCountPlugin`].
#[derive(Resource, Clone, Default)]
pub struct TexelReads(Arc<AtomicU64>);

impl TexelReads {
    /// The last count read back: `None` before the first one (a frame or two after the
    /// first frame that ran the stages).
    pub fn last(&self) -> Option<u64> {
        // Stored plus one, so that 0 means none yet.
        self.0.load(Ordering::Acquire).checked_sub(1)
    }

    /// Forgets the last count, so that [`last`](Self::last) waits for a new one.
    pub fn forget(&self) {
        self.0.store(0, Ordering::Release);
    }
}

/// One `u32`: at most 4.3 · 10⁹ reads a frame, 100 times what the costliest settings
/// read at 4K.
const COUNTER_BYTES: u64 = 4;

/// The counter on the GPU and its readback.
#[derive(Resource)]
pub(crate) struct TexelReadCounter {
    buffer: Buffer,
    bind_group: Option<BindGroup>,
    readback: BufferReadback,
}

impl TexelReadCounter {
    /// Binds the counter at group 1 of `pass`, where the app counts (`counter`) and its
    /// bind group is made.
    pub fn bind(counter: Option<&Self>, pass: &mut ComputePass) {
        if let Some(bind_group) = counter.and_then(|c| c.bind_group.as_ref()) {
            pass.set_bind_group(1, bind_group, &[]);
        }
    }
}

/// The counter's bind group layout.
fn layout() -> BindGroupLayoutDescriptor {
    BindGroupLayoutDescriptor::new(
        "multilayer_ssao_texel_reads_layout",
        &BindGroupLayoutEntries::single(ShaderStages::COMPUTE, storage_buffer_sized(false, None)),
    )
}

/// How a stage's pipelines count reads: with [`TexelReadCountPlugin`], a second bind
/// group and the `COUNT_TEXEL_READS` shader def; otherwise nothing.
#[derive(Clone, Default)]
pub(crate) struct ReadCounting(Option<BindGroupLayoutDescriptor>);

impl ReadCounting {
    /// Whether the app counts, as [`TexelReadCountPlugin`] says (it builds before any
    /// stage's pipelines are made).
    pub fn of(world: &World) -> Self {
        Self::new(world.contains_resource::<TexelReads>())
    }

    /// Counting or not.
    pub fn new(counting: bool) -> Self {
        Self(counting.then(layout))
    }

    /// The pipeline's bind group layouts: `main` at group 0, then the counter's.
    pub fn layouts(&self, main: &BindGroupLayoutDescriptor) -> Vec<BindGroupLayoutDescriptor> {
        std::iter::once(main.clone())
            .chain(self.0.clone())
            .collect()
    }

    /// `defs` with `COUNT_TEXEL_READS` when counting.
    pub fn defs(&self, mut defs: Vec<ShaderDefVal>) -> Vec<ShaderDefVal> {
        if self.0.is_some() {
            defs.push("COUNT_TEXEL_READS".into());
        }
        defs
    }
}

fn prepare_counter_bind_group(
    mut counter: ResMut<TexelReadCounter>,
    device: Res<RenderDevice>,
    pipeline_cache: Res<PipelineCache>,
) {
    if counter.bind_group.is_none() {
        let bind_group = device.create_bind_group(
            "multilayer_ssao_texel_reads_bind_group",
            &pipeline_cache.get_bind_group_layout(&layout()),
            &BindGroupEntries::single(counter.buffer.as_entire_binding()),
        );
        counter.bind_group = Some(bind_group);
    }
}

fn clear_counter(counter: Res<TexelReadCounter>, mut ctx: RenderContext) {
    ctx.command_encoder().clear_buffer(&counter.buffer, 0, None);
}

fn copy_counter(counter: Res<TexelReadCounter>, mut ctx: RenderContext) {
    counter
        .readback
        .record_copy(ctx.command_encoder(), &counter.buffer, 0);
}

/// After the frame's submission: maps the copy, and reads a mapped one.
fn read_counter(counter: Res<TexelReadCounter>, reads: Res<TexelReads>) {
    counter.readback.poll(|bytes| {
        let count = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
        reads.0.store(u64::from(count) + 1, Ordering::Release);
    });
}
