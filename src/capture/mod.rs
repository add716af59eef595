//! The capture stage: copies a camera's final ambient occlusion into an [`Image`].
//!
//! Put [`AoCapture`] next to [`MultiLayerSsao`](crate::MultiLayerSsao) (or Bevy's own
//! `ScreenSpaceAmbientOcclusion`, to compare the two) to get the AO values (1 =
//! unoccluded) in an image the app can sample in its own materials or read back to the CPU
//! with Bevy's `Readback`. Cameras without it pay nothing.

use bevy::{
    asset::{RenderAssetUsages, embedded_asset, load_embedded_asset},
    camera::Camera3d,
    core_pipeline::{Core3dSystems, schedule::Core3d},
    pbr::{ScreenSpaceAmbientOcclusion, ScreenSpaceAmbientOcclusionResources},
    platform::collections::HashSet,
    prelude::*,
    render::{
        Extract, ExtractSchedule, GpuResourceAppExt, Render,
        camera::ExtractedCamera,
        render_asset::RenderAssets,
        render_resource::{
            binding_types::{texture_2d, texture_storage_2d, uniform_buffer_sized},
            *,
        },
        renderer::{RenderContext, RenderDevice, ViewQuery},
        sync_world::RenderEntity,
        texture::GpuImage,
    },
};

use crate::{
    MultiLayerSsao,
    compute::{ComputeDispatch, Workgroups, record_timed},
    diagnostics::CAPTURE_SPAN,
    view_contracts::{AoViewResources, StageBindGroupSystems},
};

/// Copies the camera's final ambient occlusion into `image` every frame, after the main
/// pass: ours with [`MultiLayerSsao`](crate::MultiLayerSsao), Bevy's with its
/// `ScreenSpaceAmbientOcclusion`.
///
/// The image must be `R32Float` with `STORAGE_BINDING` usage (make it with
/// [`AoCapture::new_image`]); pixels beyond the smaller of the two sizes are left as
/// they are. In a frame the camera renders without AO (see the requirements in the crate
/// docs), nothing is written, and the image keeps what it held. Costs one full-screen
/// copy per frame.
#[derive(Component, Clone, Debug, Reflect)]
#[reflect(Component, Clone, Debug)]
pub struct AoCapture {
    /// The `R32Float` storage image that receives the AO.
    pub image: Handle<Image>,
}

impl AoCapture {
    /// An `R32Float` image of `width × height` pixels that can receive the AO and be read
    /// back (`STORAGE_BINDING | TEXTURE_BINDING | COPY_SRC`), initialised to 1.
    pub fn new_image(width: u32, height: u32) -> Image {
        let mut image = Image::new_fill(
            Extent3d {
                width: width.max(1),
                height: height.max(1),
                depth_or_array_layers: 1,
            },
            TextureDimension::D2,
            &1.0f32.to_le_bytes(),
            TextureFormat::R32Float,
            RenderAssetUsages::RENDER_WORLD,
        );
        image.texture_descriptor.usage = TextureUsages::STORAGE_BINDING
            | TextureUsages::TEXTURE_BINDING
            | TextureUsages::COPY_SRC
            | TextureUsages::COPY_DST;
        image
    }
}

crate::stage_plugin! {
    /// The capture stage ([`AoCapture`]), added by
    /// [`MultiLayerSsaoPlugin`](crate::MultiLayerSsaoPlugin).
    CapturePlugin
}

fn build(app: &mut App) {
    embedded_asset!(app, "capture.wgsl");
    app.register_type::<AoCapture>();
}

fn finish(render_app: &mut SubApp) {
    render_app
        .init_gpu_resource::<CapturePipeline>()
        .add_systems(ExtractSchedule, extract_captures)
        .add_systems(
            Render,
            prepare_capture_bind_groups.in_set(StageBindGroupSystems),
        )
        .add_systems(
            Core3d,
            // After the main pass, so both our stages and Bevy's SSAO have run.
            capture
                .after(Core3dSystems::MainPass)
                .before(Core3dSystems::EarlyPostProcess),
        );
}

/// Render-world copy of a camera's [`AoCapture`] target.
#[derive(Component)]
pub(crate) struct CaptureTarget(Handle<Image>);

type CaptureCameras<'w, 's> = Query<
    'w,
    's,
    (
        RenderEntity,
        &'static AoCapture,
        Has<MultiLayerSsao>,
        Has<ScreenSpaceAmbientOcclusion>,
    ),
    With<Camera3d>,
>;

fn extract_captures(
    mut commands: Commands,
    cameras: Extract<CaptureCameras>,
    extracted: Query<Entity, With<CaptureTarget>>,
) {
    let mut live = HashSet::new();
    for (render, capture, ours, builtin) in &cameras {
        if ours || builtin {
            live.insert(render);
            commands
                .entity(render)
                .insert(CaptureTarget(capture.image.clone()));
        }
    }
    for entity in &extracted {
        if !live.contains(&entity) {
            commands
                .entity(entity)
                .remove::<(CaptureTarget, CaptureBindGroup, CaptureOrigin)>();
        }
    }
}

/// The copy pipeline and its layout.
#[derive(Resource)]
pub(crate) struct CapturePipeline {
    layout: BindGroupLayoutDescriptor,
    pipeline: CachedComputePipelineId,
}

impl FromWorld for CapturePipeline {
    fn from_world(world: &mut World) -> Self {
        let layout = BindGroupLayoutDescriptor::new(
            "multilayer_ssao_capture_bind_group_layout",
            &BindGroupLayoutEntries::sequential(
                ShaderStages::COMPUTE,
                (
                    texture_2d(TextureSampleType::Float { filterable: false }),
                    texture_storage_2d(TextureFormat::R32Float, StorageTextureAccess::WriteOnly),
                    uniform_buffer_sized(false, core::num::NonZero::new(16)),
                ),
            ),
        );
        let pipeline =
            world
                .resource::<PipelineCache>()
                .queue_compute_pipeline(ComputePipelineDescriptor {
                    label: Some("multilayer_ssao_capture_pipeline".into()),
                    layout: vec![layout.clone()],
                    shader: load_embedded_asset!(world, "capture.wgsl"),
                    entry_point: Some("capture_ao".into()),
                    shader_defs: crate::compute::shared_shader_defs(),
                    ..default()
                });
        Self { layout, pipeline }
    }
}

/// The bind group of a camera's capture stage.
#[derive(Component)]
pub(crate) struct CaptureBindGroup(BindGroup);

/// Where a camera's AO starts in the texture the capture reads, and the uniform buffer
/// that tells the shader: made when the camera first captures, and again only when its
/// viewport moves.
#[derive(Component)]
pub(crate) struct CaptureOrigin {
    origin: UVec2,
    buffer: Buffer,
}

/// What the capture's bind groups are made of, per camera that captures.
type CaptureViews<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static CaptureTarget,
        Option<&'static ScreenSpaceAmbientOcclusionResources>,
        Option<&'static AoViewResources>,
        Option<&'static CaptureOrigin>,
    ),
>;

fn prepare_capture_bind_groups(
    mut commands: Commands,
    device: Res<RenderDevice>,
    pipeline: Res<CapturePipeline>,
    pipeline_cache: Res<PipelineCache>,
    images: Res<RenderAssets<GpuImage>>,
    views: CaptureViews,
) {
    for (entity, target, ssao_resources, ours, origin_buffer) in &views {
        // A camera that renders without AO this frame (a prepass removed, a viewport too
        // small) has no AO texture: the capture stops rather than copy an old one.
        let (Some(image), Some(ssao_resources)) = (images.get(&target.0), ssao_resources) else {
            commands.entity(entity).remove::<CaptureBindGroup>();
            continue;
        };
        if image.texture_descriptor.format != TextureFormat::R32Float
            || !image
                .texture_descriptor
                .usage
                .contains(TextureUsages::STORAGE_BINDING)
        {
            bevy::log::error_once!(
                "AoCapture image must be R32Float with STORAGE_BINDING usage (see AoCapture::new_image); nothing is captured."
            );
            commands.entity(entity).remove::<CaptureBindGroup>();
            continue;
        }
        // Our AO texture is addressed in render target pixels, Bevy's from the viewport's
        // corner; the shader reads from `origin + pixel`.
        let origin = ours.map_or(UVec2::ZERO, |resources| resources.origin);
        let buffer = match origin_buffer {
            Some(kept) if kept.origin == origin => kept.buffer.clone(),
            _ => {
                let buffer = device.create_buffer_with_data(&BufferInitDescriptor {
                    label: Some("multilayer_ssao_capture_origin"),
                    contents: &[origin.x, origin.y, 0, 0].map(u32::to_le_bytes).concat(),
                    usage: BufferUsages::UNIFORM,
                });
                commands.entity(entity).insert(CaptureOrigin {
                    origin,
                    buffer: buffer.clone(),
                });
                buffer
            }
        };
        let bind_group = device.create_bind_group(
            "multilayer_ssao_capture_bind_group",
            &pipeline_cache.get_bind_group_layout(&pipeline.layout),
            &BindGroupEntries::sequential((
                &ssao_resources
                    .screen_space_ambient_occlusion_texture
                    .default_view,
                &image.texture_view,
                buffer.as_entire_binding(),
            )),
        );
        commands.entity(entity).insert(CaptureBindGroup(bind_group));
    }
}

/// The `Core3d` system of the capture stage. Runs after the main pass.
pub(crate) fn capture(
    view: ViewQuery<(&ExtractedCamera, &CaptureBindGroup)>,
    pipeline: Res<CapturePipeline>,
    pipeline_cache: Res<PipelineCache>,
    mut ctx: RenderContext,
) {
    let (camera, bind_group) = view.into_inner();
    let (Some(compute_pipeline), Some(size)) = (
        pipeline_cache.get_compute_pipeline(pipeline.pipeline),
        camera.physical_viewport_size,
    ) else {
        return;
    };
    record_timed(
        &mut ctx,
        CAPTURE_SPAN,
        None,
        None,
        &[ComputeDispatch {
            label: "multilayer_ssao_capture",
            pipeline: compute_pipeline,
            bind_group: &bind_group.0,
            offsets: &[],
            workgroups: Workgroups::Covering(size),
        }],
    );
}
