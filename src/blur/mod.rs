//! The blur stage: a depth-aware separable blur of the AO, in place.
//!
//! The horizontal pass reads the AO texture Bevy's PBR samples and writes an intermediate
//! texture; the vertical pass writes the result back. With `blur_radius = 0` the stage
//! does not run and the intermediate texture is not allocated.

use bevy::{
    asset::{embedded_asset, load_embedded_asset},
    core_pipeline::schedule::Core3d,
    pbr::ScreenSpaceAmbientOcclusionResources,
    prelude::*,
    render::{
        GpuResourceAppExt, Render,
        render_resource::{
            binding_types::{texture_2d, texture_depth_2d, texture_storage_2d, uniform_buffer},
            *,
        },
        renderer::{RenderContext, ViewQuery},
        view::{ViewUniform, ViewUniformOffset},
    },
};

use crate::{
    AoTextureFormat,
    ao_texture::output_view_if_compatible,
    budget::StageTimer,
    compute::{ComputeDispatch, Workgroups, record_timed},
    diagnostics::BLUR_SPAN,
    texel_reads::{ReadCounting, TexelReadCounter},
    uniform::{AoSettingsUniform, StageBindings},
    view_contracts::{
        AccumulatedHistory, AoViewResources, StageBindGroupSystems, ViewCleanupSystems,
        remove_without_ao_view,
    },
};

crate::stage_plugin! {
    /// The blur stage, added by [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
    BlurPlugin
}

fn build(app: &mut App) {
    embedded_asset!(app, "blur.wgsl");
}

fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<BlurPipelines>()
        .add_systems(
            Render,
            (
                remove_without_ao_view::<BlurBindGroups>.in_set(ViewCleanupSystems),
                prepare_blur_bind_groups.in_set(StageBindGroupSystems),
            ),
        )
        .add_systems(Core3d, blur.in_set(crate::MultiLayerSsaoSystems::Blur));
}

/// The blur pipelines, one per axis, each plain and following the history (for cameras
/// that accumulate, [`AccumulatedHistory`]), and their layouts.
#[derive(Resource)]
pub(crate) struct BlurPipelines {
    layout: BindGroupLayoutDescriptor,
    history_layout: BindGroupLayoutDescriptor,
    /// Horizontal and vertical, without and with the history.
    passes: [[CachedComputePipelineId; 2]; 2],
}

impl FromWorld for BlurPipelines {
    fn from_world(world: &mut World) -> Self {
        let format = *world.resource::<AoTextureFormat>();
        let entries = |history: bool| {
            let mut entries = BindGroupLayoutEntries::sequential(
                ShaderStages::COMPUTE,
                (
                    uniform_buffer::<ViewUniform>(true),
                    uniform_buffer::<AoSettingsUniform>(true),
                    texture_depth_2d(),
                    texture_2d(TextureSampleType::Float { filterable: false }),
                    texture_storage_2d(format.texture_format(), StorageTextureAccess::WriteOnly),
                ),
            )
            .to_vec();
            if history {
                entries.push(texture_2d(TextureSampleType::Uint).build(5, ShaderStages::COMPUTE));
            }
            entries
        };
        let layout = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_blur_bind_group_layout",
            &entries(false),
        );
        let history_layout = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_blur_history_bind_group_layout",
            &entries(true),
        );
        let shader = load_embedded_asset!(world, "blur.wgsl");
        let counting = ReadCounting::of(world);
        let pipeline_cache = world.resource::<PipelineCache>();
        let queue = |horizontal: bool, history: bool| {
            let mut shader_defs = format.shader_defs();
            if horizontal {
                shader_defs.push("BLUR_HORIZONTAL".into());
            }
            if history {
                shader_defs.push("BLUR_FOLLOWS_HISTORY".into());
            }
            let label = format!(
                "multilayer_ssao_blur_{}{}_pipeline",
                if horizontal { "horizontal" } else { "vertical" },
                if history { "_history" } else { "" }
            );
            pipeline_cache.queue_compute_pipeline(ComputePipelineDescriptor {
                label: Some(label.into()),
                layout: counting.layouts(if history { &history_layout } else { &layout }),
                shader: shader.clone(),
                shader_defs: counting.defs(shader_defs),
                entry_point: Some("blur".into()),
                ..default()
            })
        };
        let passes = [true, false].map(|horizontal| [false, true].map(|h| queue(horizontal, h)));
        Self {
            layout,
            history_layout,
            passes,
        }
    }
}

/// The bind groups of a camera's blur stage, one per axis.
#[derive(Component)]
pub(crate) struct BlurBindGroups {
    horizontal: BindGroup,
    vertical: BindGroup,
    /// Whether they bind the history (the pipelines that follow it).
    follows_history: bool,
}

fn prepare_blur_bind_groups(
    mut commands: Commands,
    bindings: StageBindings,
    pipelines: Res<BlurPipelines>,
    views: Query<(
        Entity,
        &AoViewResources,
        &crate::view_contracts::AoInputs,
        &ScreenSpaceAmbientOcclusionResources,
        Option<&AccumulatedHistory>,
    )>,
) {
    let Some((view_binding, settings_binding)) = bindings.uniforms() else {
        return;
    };
    let cache = &bindings.pipeline_cache;
    let layout = cache.get_bind_group_layout(&pipelines.layout);
    let history_layout = cache.get_bind_group_layout(&pipelines.history_layout);
    for (entity, resources, inputs, ssao_resources, history) in &views {
        let depth = &inputs.depth;
        let (Some(intermediate), Some(ao)) = (
            resources.blur_intermediate.as_ref(),
            output_view_if_compatible(ssao_resources, *bindings.format),
        ) else {
            commands.entity(entity).remove::<BlurBindGroups>();
            continue;
        };
        let bind_group = |input: &TextureView, output: &TextureView| {
            let entries = (
                view_binding.clone(),
                settings_binding.clone(),
                depth,
                input,
                output,
            );
            match history {
                Some(AccumulatedHistory(history)) => bindings.device.create_bind_group(
                    "multilayer_ssao_blur_history_bind_group",
                    &history_layout,
                    &BindGroupEntries::sequential((
                        entries.0, entries.1, entries.2, entries.3, entries.4, history,
                    )),
                ),
                None => bindings.device.create_bind_group(
                    "multilayer_ssao_blur_bind_group",
                    &layout,
                    &BindGroupEntries::sequential(entries),
                ),
            }
        };
        let horizontal = bind_group(ao, &intermediate.default_view);
        let vertical = bind_group(&intermediate.default_view, ao);
        commands.entity(entity).insert(BlurBindGroups {
            horizontal,
            vertical,
            follows_history: history.is_some(),
        });
    }
}

/// The `Core3d` system of the blur stage. Runs after the occlusion stage, only for
/// cameras with a non-zero `blur_radius`.
pub(crate) fn blur(
    view: ViewQuery<(
        &ViewUniformOffset,
        &AoViewResources,
        &BlurBindGroups,
        Option<&StageTimer>,
    )>,
    pipelines: Res<BlurPipelines>,
    pipeline_cache: Res<PipelineCache>,
    counter: Option<Res<TexelReadCounter>>,
    mut ctx: RenderContext,
) {
    let (view_offset, resources, bind_groups, timer) = view.into_inner();
    let variant = bind_groups.follows_history as usize;
    let (Some(horizontal), Some(vertical)) = (
        pipeline_cache.get_compute_pipeline(pipelines.passes[0][variant]),
        pipeline_cache.get_compute_pipeline(pipelines.passes[1][variant]),
    ) else {
        return;
    };
    let offsets = [view_offset.offset, resources.uniform_offset];
    let pass = |label, pipeline, bind_group| ComputeDispatch {
        label,
        pipeline,
        bind_group,
        offsets: &offsets,
        workgroups: Workgroups::Covering(resources.size),
    };
    record_timed(
        &mut ctx,
        BLUR_SPAN,
        timer,
        counter.as_deref(),
        &[
            pass(
                "multilayer_ssao_blur_horizontal",
                horizontal,
                &bind_groups.horizontal,
            ),
            pass(
                "multilayer_ssao_blur_vertical",
                vertical,
                &bind_groups.vertical,
            ),
        ],
    );
}
