//! Recording the stages' compute passes, each stage inside its GPU time span, and the
//! render passes of the stages that rasterize (the peel, the resolve).

use bevy::{
    math::UVec2,
    render::{
        diagnostic::RecordDiagnostics,
        render_phase::TrackedRenderPass,
        render_resource::{
            BindGroup, BindGroupEntry, BindGroupLayoutDescriptor, BindGroupLayoutEntryBuilder,
            BindingResource, Buffer, ComputePassDescriptor, ComputePipeline, LoadOp, Operations,
            RenderPassColorAttachment, RenderPassDepthStencilAttachment, RenderPassDescriptor,
            ShaderStages, StoreOp, TextureFormat, TextureView,
        },
        renderer::RenderContext,
    },
    shader::ShaderDefVal,
};

use crate::{budget::StageTimer, diagnostics::OCCLUSION_SPAN, texel_reads::TexelReadCounter};

/// Bytes per texel of `format`, one of the single-aspect formats the stages allocate (what
/// their memory counts multiply by texel counts).
pub(crate) fn texel_bytes(format: TextureFormat) -> u64 {
    u64::from(
        format
            .block_copy_size(None)
            .expect("a single-aspect format with a fixed texel size"),
    )
}

/// A compute bind group layout with `entries` at bindings 0, 1, 2, …: for stages whose
/// variants share leading bindings and differ in a trailing one.
pub(crate) fn compute_layout(
    label: &'static str,
    entries: &[BindGroupLayoutEntryBuilder],
) -> BindGroupLayoutDescriptor {
    compute_layout_with(label, entries, &[])
}

/// [`compute_layout`], plus `extra` entries at the bindings they name.
pub(crate) fn compute_layout_with(
    label: &'static str,
    entries: &[BindGroupLayoutEntryBuilder],
    extra: &[(u32, BindGroupLayoutEntryBuilder)],
) -> BindGroupLayoutDescriptor {
    let entries: Vec<_> = (0u32..)
        .zip(entries.iter().copied())
        .chain(extra.iter().copied())
        .map(|(binding, entry)| entry.build(binding, ShaderStages::COMPUTE))
        .collect();
    BindGroupLayoutDescriptor::new(label, &entries)
}

/// Bind group entries for `resources` at bindings 0, 1, 2, …, matching [`compute_layout`].
pub(crate) fn sequential_entries<'a>(
    resources: impl IntoIterator<Item = BindingResource<'a>>,
) -> Vec<BindGroupEntry<'a>> {
    (0u32..)
        .zip(resources)
        .map(|(binding, resource)| BindGroupEntry { binding, resource })
        .collect()
}

/// Workgroup edge of the 2D compute shaders (8 × 8 threads): 64 invocations, a common
/// size (a multiple of 32- and 64-wide GPU SIMD). The shaders get it as `#{WORKGROUP_SIZE}`.
pub(crate) const WORKGROUP_SIZE: u32 = 8;
/// Invocations per workgroup of the dual-resolution refinement, which walks a list: the
/// AO shader's `refine` runs this many, and the upsample counts the refine dispatch's
/// workgroups in them (`#{REFINE_WORKGROUP_SIZE}`).
const REFINE_WORKGROUP_SIZE: u32 = 64;

/// The shader defs every shader of the crate gets, so that the constants the Rust side
/// and the shaders share are written once, here and in `uniform.rs`: the workgroup sizes,
/// and the bits of the settings' debug flags.
pub(crate) fn shared_shader_defs() -> Vec<ShaderDefVal> {
    use crate::uniform::{
        DEBUG_BORDER, DEBUG_DEPTH_LAYER, DEBUG_LAYER_FACING, DEBUG_REFINEMENT_MASK,
        DEBUG_SAMPLE_REACH,
    };
    [
        ("WORKGROUP_SIZE", WORKGROUP_SIZE),
        ("REFINE_WORKGROUP_SIZE", REFINE_WORKGROUP_SIZE),
        ("DEBUG_SAMPLE_REACH", DEBUG_SAMPLE_REACH),
        ("DEBUG_REFINEMENT_MASK", DEBUG_REFINEMENT_MASK),
        ("DEBUG_DEPTH_LAYER", DEBUG_DEPTH_LAYER),
        ("DEBUG_BORDER", DEBUG_BORDER),
        ("DEBUG_LAYER_FACING", DEBUG_LAYER_FACING),
    ]
    .into_iter()
    .map(|(name, value)| ShaderDefVal::UInt(name.into(), value))
    .collect()
}

/// Number of 8 × 8 workgroups that cover `size` texels.
fn workgroups(size: UVec2) -> UVec2 {
    (size + UVec2::splat(WORKGROUP_SIZE - 1)) / WORKGROUP_SIZE
}

/// How many workgroups a dispatch runs.
pub(crate) enum Workgroups<'a> {
    /// Enough 8 × 8 workgroups to cover this many texels.
    Covering(UVec2),
    /// As many as the buffer's first three `u32`s say (an indirect dispatch).
    Indirect(&'a Buffer),
}

/// One compute pass: one pipeline, one bind group (with its dynamic offsets), one dispatch.
pub(crate) struct ComputeDispatch<'a> {
    pub label: &'static str,
    pub pipeline: &'a ComputePipeline,
    pub bind_group: &'a BindGroup,
    pub offsets: &'a [u32],
    pub workgroups: Workgroups<'a>,
}

/// Records `passes` in order, all inside the GPU time span `span` (and, for a camera under
/// a budget, inside its `timer`'s span); with `counter` (the app counts texel reads), its
/// bind group at group 1 of every pass.
pub(crate) fn record_timed(
    ctx: &mut RenderContext,
    span: &'static str,
    timer: Option<&StageTimer>,
    counter: Option<&TexelReadCounter>,
    passes: &[ComputeDispatch],
) {
    let diagnostics = ctx.diagnostic_recorder();
    let diagnostics = diagnostics.as_deref();
    let time_span = diagnostics.time_span(ctx.command_encoder(), span);
    let own_span = StageTimer::begin(timer, ctx.command_encoder(), span == OCCLUSION_SPAN);
    for dispatch in passes {
        let mut pass = ctx
            .command_encoder()
            .begin_compute_pass(&ComputePassDescriptor {
                label: Some(dispatch.label),
                timestamp_writes: None,
            });
        pass.set_pipeline(dispatch.pipeline);
        pass.set_bind_group(0, dispatch.bind_group, dispatch.offsets);
        TexelReadCounter::bind(counter, &mut pass);
        match dispatch.workgroups {
            Workgroups::Covering(size) => {
                let groups = workgroups(size);
                pass.dispatch_workgroups(groups.x, groups.y, 1);
            }
            Workgroups::Indirect(buffer) => pass.dispatch_workgroups_indirect(buffer, 0),
        }
    }
    own_span.end(ctx.command_encoder());
    time_span.end(ctx.command_encoder());
}

/// A render pass into `colors`, cleared to zero, and `depth`, cleared to reverse-Z's
/// "nothing" (0); both are stored.
pub(crate) fn begin_cleared_pass<'a>(
    ctx: &'a mut RenderContext,
    label: &'static str,
    colors: &[&'a TextureView],
    depth: &'a TextureView,
) -> TrackedRenderPass<'a> {
    let colors: Vec<_> = colors
        .iter()
        .map(|view| {
            Some(RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: Operations {
                    load: LoadOp::Clear(Default::default()),
                    store: StoreOp::Store,
                },
            })
        })
        .collect();
    ctx.begin_tracked_render_pass(RenderPassDescriptor {
        label: Some(label),
        color_attachments: &colors,
        depth_stencil_attachment: Some(RenderPassDepthStencilAttachment {
            view: depth,
            depth_ops: Some(Operations {
                load: LoadOp::Clear(0.0),
                store: StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}
