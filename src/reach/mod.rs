//! Which surfaces the layers can leave out
//! ([`DepthLayers::skip_unreachable`](crate::DepthLayers::skip_unreachable)): before
//! the capture, `reach.wgsl` bounds, per tile of the layers, how far behind the visible
//! surfaces an occluder can lie, and the layer fragments behind that bound are discarded
//! (`peel.wgsl`, `unreachable`).

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::schedule::Core3d,
    prelude::*,
    render::{
        Render, RenderStartup,
        diagnostic::RecordDiagnostics,
        render_resource::{
            binding_types::{storage_buffer_sized, texture_depth_2d, uniform_buffer},
            *,
        },
        renderer::{RenderContext, RenderDevice, RenderQueue, ViewQuery},
        view::ExtractedView,
    },
};

use crate::{
    budget::StageTimer,
    diagnostics::REACH_SPAN,
    uniform::{StageBindings, max_footprint_px, pixels_per_unit},
    view_contracts::{
        AoView, AoViewResources, LayerTextures, ReachBuffers, StageBindGroupSystems,
        ViewCleanupSystems, remove_without_ao_view,
    },
};

/// Layer texels per tile side (`TILE` in `reach.wgsl`).
pub(crate) const TILE_SIZE: u32 = 16;
/// Bytes per tile: the tile's own bound and reach (8), and the bound it gets (4).
pub(crate) const BYTES_PER_TILE: u64 = 12;
/// Bytes of the largest bound of the tiles whose kernels reach farthest.
pub(crate) const FAR_REACHING_BYTES: u64 = 4;
/// The compute shaders' workgroup size per axis.
const WORKGROUP_SIZE: u32 = 8;

/// The tile grid of `layer_size` layer texels.
pub(crate) fn tile_grid(layer_size: UVec2) -> UVec2 {
    (layer_size + UVec2::splat(TILE_SIZE - 1)) / TILE_SIZE
}

impl ReachBuffers {
    /// `previous` if it fits `layer_size` layers, new buffers otherwise.
    pub(crate) fn reuse_or_create(
        previous: Option<&ReachBuffers>,
        device: &RenderDevice,
        layer_size: UVec2,
    ) -> ReachBuffers {
        let grid = tile_grid(layer_size);
        if let Some(previous) = previous.filter(|previous| previous.grid == grid) {
            return ReachBuffers {
                grid,
                tiles: previous.tiles.clone(),
                bounds: previous.bounds.clone(),
                far_reaching: previous.far_reaching.clone(),
            };
        }
        let tiles = grid.x as u64 * grid.y as u64;
        let buffer = |label: &'static str, size: u64, usage: BufferUsages| {
            device.create_buffer(&BufferDescriptor {
                label: Some(label),
                size,
                usage: BufferUsages::STORAGE | usage,
                mapped_at_creation: false,
            })
        };
        ReachBuffers {
            grid,
            tiles: buffer(
                "multilayer_ssao_reach_tiles",
                tiles * 8,
                BufferUsages::empty(),
            ),
            bounds: buffer(
                "multilayer_ssao_reach_bounds",
                tiles * 4,
                BufferUsages::empty(),
            ),
            far_reaching: buffer(
                "multilayer_ssao_reach_far",
                FAR_REACHING_BYTES,
                BufferUsages::COPY_DST,
            ),
        }
    }
}

/// What the bounds' passes read (`ReachUniform` in `reach.wgsl`, which documents each
/// field).
#[derive(ShaderType, Clone, Copy)]
pub(crate) struct ReachUniform {
    view_from_clip: Mat4,
    w_from_depth: Vec2,
    radius_px_at_unit_w: f32,
    ray_w_reach: f32,
    ray_stretch: f32,
    max_reach_px: f32,
    snap_px: f32,
    reach_depth: f32,
    border: u32,
    origin: UVec2,
    viewport: UVec2,
    tiles: UVec2,
}

/// Every camera's [`ReachUniform`].
#[derive(Resource, Default)]
pub(crate) struct ReachUniforms(DynamicUniformBuffer<ReachUniform>);

#[derive(Resource)]
pub(crate) struct ReachPipeline {
    layout: BindGroupLayoutDescriptor,
    tile_bounds: CachedComputePipelineId,
    dilate_bounds: CachedComputePipelineId,
}

impl ReachPipeline {
    /// Whether both passes have compiled: until then no camera's layers are written, as
    /// the capture would read bounds never computed.
    pub(crate) fn is_ready(&self, pipeline_cache: &PipelineCache) -> bool {
        [self.tile_bounds, self.dilate_bounds]
            .iter()
            .all(|id| pipeline_cache.get_compute_pipeline(*id).is_some())
    }
}

/// A camera's bounds passes this frame.
#[derive(Component)]
pub(crate) struct ReachBindGroup {
    bind_group: BindGroup,
    uniform_offset: u32,
    workgroups: UVec2,
    far_reaching: Buffer,
}

crate::stage_plugin! {
    /// The reach bounds before the peel, added by
    /// [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
    ReachPlugin
}

fn build(app: &mut App) {
    embedded_asset!(app, "reach.wgsl");
}

fn finish(render_app: &mut SubApp) {
    render_app
        .init_resource::<ReachUniforms>()
        .add_systems(RenderStartup, init_reach_pipeline)
        .add_systems(
            Render,
            (
                remove_without_ao_view::<ReachBindGroup>.in_set(ViewCleanupSystems),
                prepare_reach_bind_groups.in_set(StageBindGroupSystems),
            ),
        )
        .add_systems(
            Core3d,
            reach_bounds.in_set(crate::MultiLayerSsaoSystems::ReachBounds),
        );
}

fn init_reach_pipeline(
    mut commands: Commands,
    asset_server: Res<AssetServer>,
    pipeline_cache: Res<PipelineCache>,
    reads: Option<Res<crate::texel_reads::TexelReads>>,
) {
    let counting = crate::texel_reads::ReadCounting::new(reads.is_some());
    let layout = BindGroupLayoutDescriptor::new(
        "multilayer_ssao_reach_bind_group_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::COMPUTE,
            (
                uniform_buffer::<ReachUniform>(true),
                texture_depth_2d(),
                storage_buffer_sized(false, None),
                storage_buffer_sized(false, None),
                storage_buffer_sized(false, None),
            ),
        ),
    );
    let shader = load_embedded_asset!(asset_server.into_inner(), "reach.wgsl");
    let queue = |entry_point: &'static str| {
        pipeline_cache.queue_compute_pipeline(ComputePipelineDescriptor {
            label: Some(format!("multilayer_ssao_reach_{entry_point}_pipeline").into()),
            layout: counting.layouts(&layout),
            shader: shader.clone(),
            entry_point: Some(entry_point.into()),
            shader_defs: counting.defs(crate::compute::shared_shader_defs()),
            ..default()
        })
    };
    commands.insert_resource(ReachPipeline {
        tile_bounds: queue("tile_bounds"),
        dilate_bounds: queue("dilate_bounds"),
        layout,
    });
}

/// How much farther than the slices' radius the ray marcher's points land on screen:
/// `(w_reach, stretch)` in `reach.wgsl`'s terms, `(0, 1)` for the slice estimators.
///
/// The slice estimators step along the screen within the radius projected at the
/// point's own depth, `R · f / w` pixels (f: pixels per unit at w = 1). A marched point
/// `q = p + d`, `|d| ≤ R`, is projected where it is: with `s = p_xy / w_p` (the point's
/// view-space slope from the axis), `q_xy / w_q − s = (d_xy − s · d_w) / (w_p + d_w)`, and
/// by Cauchy–Schwarz `|d_xy| + |s| · |d_w| ≤ √(1 + s²) · R`, while `d_w ≥ −a · R` with
/// `a = |∂w / ∂z|` (1 for perspective, 0 for orthographic). So it lands at most
/// `R · f · √(1 + a² s²) / (w_p − a R)` pixels from p (unbounded where `w_p ≤ a R`). The
/// slope is largest at a corner of the layers (viewport and border), which bounds every
/// tile's.
pub(crate) fn ray_marcher_reach(
    settings: &crate::MultiLayerSsao,
    clip_from_view: &Mat4,
    size: UVec2,
    border: u32,
) -> (f32, f32) {
    if !matches!(
        settings.estimator,
        crate::OcclusionEstimator::RayMarched { .. }
    ) {
        return (0.0, 1.0);
    }
    let a = clip_from_view.z_axis.w.abs();
    let view_from_clip = clip_from_view.inverse();
    let corner = Vec2::ONE + 2.0 * border as f32 / size.as_vec2();
    let slope = [-1.0f32, 1.0]
        .into_iter()
        .flat_map(|x| [-1.0f32, 1.0].map(|y| Vec2::new(x, y) * corner))
        .map(|ndc| {
            let v = view_from_clip * ndc.extend(1.0).extend(1.0);
            let v = v.truncate() / v.w;
            v.truncate().length() / v.z.abs().max(f32::MIN_POSITIVE)
        })
        .fold(0.0f32, f32::max);
    (a * settings.radius, (1.0 + (a * slope).powi(2)).sqrt())
}

/// Gives every camera whose layers skip unreachable surfaces this frame's bounds bind
/// group, and takes it from the others.
#[allow(clippy::type_complexity)]
pub(crate) fn prepare_reach_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    queue: Res<RenderQueue>,
    pipeline: Res<ReachPipeline>,
    mut uniforms: ResMut<ReachUniforms>,
    views: Query<(
        Entity,
        &AoView,
        &AoViewResources,
        &ExtractedView,
        Option<&LayerTextures>,
        &crate::view_contracts::AoInputs,
    )>,
) {
    uniforms.0.clear();
    let mut offsets = Vec::new();
    for (entity, view, resources, extracted_view, layers, _) in &views {
        let Some((layers, reach)) =
            layers.and_then(|layers| Some((layers, layers.reach.as_ref()?)))
        else {
            commands.entity(entity).remove::<ReachBindGroup>();
            continue;
        };
        let settings = &view.settings;
        let clip_from_view = extracted_view.clip_from_view;
        let (ray_w_reach, ray_stretch) =
            ray_marcher_reach(settings, &clip_from_view, resources.size, layers.border);
        let offset = uniforms.0.push(&ReachUniform {
            view_from_clip: clip_from_view.inverse(),
            // w = row 3 · (x, y, −z, 1) for a point at view depth z on the axis.
            w_from_depth: Vec2::new(-clip_from_view.z_axis.w, clip_from_view.w_axis.w),
            radius_px_at_unit_w: settings.radius * pixels_per_unit(resources.size, &clip_from_view),
            ray_w_reach,
            ray_stretch,
            max_reach_px: max_footprint_px(settings, resources.size)
                .min(resources.size.as_vec2().length()),
            // A sample snaps to its grid texel (up to 2 pixels on the half grid) and a
            // half-resolution layer texel holds one of its 2 × 2 pixels: 4 pixels cover both.
            snap_px: 4.0,
            reach_depth: settings.radius + settings.layers.separation,
            border: layers.border,
            origin: resources.origin,
            viewport: resources.size,
            tiles: reach.grid,
        });
        offsets.push((entity, offset));
    }
    uniforms.0.write_buffer(&bindings.device, &queue);
    let Some(binding) = uniforms.0.binding() else {
        return;
    };
    let layout = bindings
        .pipeline_cache
        .get_bind_group_layout(&pipeline.layout);
    for (entity, uniform_offset) in offsets {
        let Ok((_, _, _, _, Some(layers), inputs)) = views.get(entity) else {
            continue;
        };
        let prepass_depth = &inputs.depth;
        let Some(reach) = &layers.reach else {
            commands.entity(entity).remove::<ReachBindGroup>();
            continue;
        };
        let bind_group = bindings.device.create_bind_group(
            "multilayer_ssao_reach_bind_group",
            &layout,
            &BindGroupEntries::sequential((
                binding.clone(),
                prepass_depth,
                reach.tiles.as_entire_binding(),
                reach.bounds.as_entire_binding(),
                reach.far_reaching.as_entire_binding(),
            )),
        );
        commands.entity(entity).insert(ReachBindGroup {
            bind_group,
            uniform_offset,
            workgroups: (reach.grid + UVec2::splat(WORKGROUP_SIZE - 1)) / WORKGROUP_SIZE,
            far_reaching: reach.far_reaching.clone(),
        });
    }
}

/// Records a camera's bounds, before its layers are captured (once
/// [`is_ready`](ReachPipeline::is_ready)).
/// The `Core3d` system of the reach bounds, before the peel: each tile's bound, then the
/// bounds dilated over the tiles whose kernels reach them, in [`REACH_SPAN`]. The peel
/// waits for them: it does not run where they are not computed.
pub(crate) fn reach_bounds(
    view: ViewQuery<(&ReachBindGroup, Option<&StageTimer>)>,
    pipeline: Res<ReachPipeline>,
    pipeline_cache: Res<PipelineCache>,
    counter: Option<Res<crate::texel_reads::TexelReadCounter>>,
    mut ctx: RenderContext,
) {
    let (bind_group, timer) = view.into_inner();
    let (Some(tile_bounds), Some(dilate_bounds)) = (
        pipeline_cache.get_compute_pipeline(pipeline.tile_bounds),
        pipeline_cache.get_compute_pipeline(pipeline.dilate_bounds),
    ) else {
        return;
    };
    let diagnostics = ctx.diagnostic_recorder();
    let diagnostics = diagnostics.as_deref();
    let time_span = diagnostics.time_span(ctx.command_encoder(), REACH_SPAN);
    let own_span = StageTimer::begin(timer, ctx.command_encoder(), false);
    let encoder = ctx.command_encoder();
    encoder.clear_buffer(&bind_group.far_reaching, 0, None);
    let mut pass = encoder.begin_compute_pass(&ComputePassDescriptor {
        label: Some("multilayer_ssao_reach"),
        timestamp_writes: None,
    });
    pass.set_bind_group(0, &bind_group.bind_group, &[bind_group.uniform_offset]);
    crate::texel_reads::TexelReadCounter::bind(counter.as_deref(), &mut pass);
    for compute in [tile_bounds, dilate_bounds] {
        pass.set_pipeline(compute);
        pass.dispatch_workgroups(bind_group.workgroups.x, bind_group.workgroups.y, 1);
    }
    drop(pass);
    own_span.end(ctx.command_encoder());
    time_span.end(ctx.command_encoder());
}

/// Bytes of the reach buffers of `layer_size` layers: [`BYTES_PER_TILE`] per tile, and
/// [`FAR_REACHING_BYTES`].
pub(crate) fn bounds_bytes(layer_size: UVec2) -> u64 {
    let tiles = tile_grid(layer_size);
    tiles.x as u64 * tiles.y as u64 * BYTES_PER_TILE + FAR_REACHING_BYTES
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MultiLayerSsao, OcclusionEstimator};

    /// The case, by brute force: 1080p, a 90° vertical field of view, R = 0.5, a
    /// wall facing the camera at depth 4. Points `p + ω t` (ω over the hemisphere around
    /// the wall's normal, t up to R) from wall points across the screen, projected with
    /// the camera's own matrix, land up to about 2.3 times the slices' radius from their
    /// pixel near the edges, and never farther than the ray marcher's bound.
    #[test]
    fn ray_marcher_reach_bounds_every_marched_point() {
        let size = UVec2::new(1920, 1080);
        let clip_from_view = Mat4::perspective_infinite_reverse_rh(
            core::f32::consts::FRAC_PI_2,
            size.x as f32 / size.y as f32,
            0.1,
        );
        let settings = MultiLayerSsao {
            radius: 0.5,
            estimator: OcclusionEstimator::RAY_MARCHED,
            ..MultiLayerSsao::default()
        };
        let (w_reach, stretch) = ray_marcher_reach(&settings, &clip_from_view, size, 0);
        let f = pixels_per_unit(size, &clip_from_view);
        let depth = 4.0;
        let slice_px = settings.radius * f / depth;
        let bound_px = settings.radius * f * stretch / (depth - w_reach);
        let pixel = |q: Vec3| {
            let clip = clip_from_view * q.extend(1.0);
            (clip.truncate().truncate() / clip.w) * size.as_vec2() / 2.0
        };
        let mut farthest = 0.0f32;
        for (x, y) in [
            (0.0, 0.0),
            (-1.0, 0.0),
            (-1.0, -1.0),
            (0.5, 0.7),
            (1.0, 1.0),
        ] {
            // A wall point on the screen at NDC (x, y).
            let p = Vec3::new(x * depth * 16.0 / 9.0, y * depth, -depth);
            for i in 0..64 {
                let phi = core::f32::consts::TAU * i as f32 / 64.0;
                for j in 0..=32 {
                    let theta = core::f32::consts::FRAC_PI_2 * j as f32 / 32.0;
                    let omega = Vec3::new(
                        theta.sin() * phi.cos(),
                        theta.sin() * phi.sin(),
                        theta.cos(),
                    );
                    for k in 1..=16 {
                        let q = p + omega * settings.radius * k as f32 / 16.0;
                        farthest = farthest.max((pixel(q) - pixel(p)).length());
                    }
                }
            }
        }
        assert!(
            farthest > 2.0 * slice_px,
            "marched points land {farthest} px out, the slices' radius is {slice_px} px"
        );
        assert!(
            farthest <= bound_px,
            "marched points land {farthest} px out, past the bound of {bound_px} px"
        );
        // The slice estimators keep the slices' radius.
        let horizon = MultiLayerSsao {
            estimator: OcclusionEstimator::COSINE_HORIZON,
            ..settings
        };
        assert_eq!(
            ray_marcher_reach(&horizon, &clip_from_view, size, 0),
            (0.0, 1.0)
        );
    }
}
