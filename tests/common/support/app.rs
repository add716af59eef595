//! A headless app pumped frame by frame: the plugins, finishing the app, one frame, an image render target.

use bevy::{
    asset::RenderAssetUsages,
    prelude::*,
    render::{
        RenderPlugin,
        pipelined_rendering::PipelinedRenderingPlugin,
        render_resource::{Extent3d, PollType, TextureDimension, TextureFormat, TextureUsages},
        renderer::RenderDevice,
    },
    window::ExitCondition,
    winit::WinitPlugin,
};

/// What to tell someone whose machine has no GPU adapter wgpu can use.
pub const NO_ADAPTER: &str = "No GPU adapter found. Rendering needs a GPU with a Vulkan driver, or Mesa's \
    software Vulkan driver: install it with `apt-get install -y mesa-vulkan-drivers` (Debian/Ubuntu), \
    then run again.";

/// `DefaultPlugins` without a window or an event loop; frames are rendered by [`pump`].
pub fn headless_plugins() -> bevy::app::PluginGroupBuilder {
    headless_plugins_compiling(true)
}

/// [`headless_plugins`], compiling pipelines before the frame that needs them
/// (`synchronous`) or in the background, as a game does.
pub fn headless_plugins_compiling(synchronous: bool) -> bevy::app::PluginGroupBuilder {
    DefaultPlugins
        .set(WindowPlugin {
            primary_window: None,
            exit_condition: ExitCondition::DontExit,
            ..default()
        })
        .set(RenderPlugin {
            synchronous_pipeline_compilation: synchronous,
            ..default()
        })
        .disable::<WinitPlugin>()
        .disable::<PipelinedRenderingPlugin>()
}

/// Finishes building a headless app (waiting for the renderer) so it can be pumped.
pub fn finish_headless(app: &mut App) {
    while app.plugins_state() == bevy::app::PluginsState::Adding {
        bevy::tasks::tick_global_task_pools_on_main_thread();
    }
    app.finish();
    app.cleanup();
    assert!(
        app.world().get_resource::<RenderDevice>().is_some(),
        "{NO_ADAPTER}"
    );
}

/// Renders one frame and waits for the GPU to finish it.
pub fn pump(app: &mut App) {
    app.update();
    app.world()
        .resource::<RenderDevice>()
        .wgpu_device()
        .poll(PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .expect("device poll failed");
}

/// An sRGB colour image a camera can render into and a screenshot can read.
pub fn render_target(images: &mut Assets<Image>, width: u32, height: u32) -> Handle<Image> {
    let mut image = Image::new_uninit(
        Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::RENDER_WORLD,
    );
    image.texture_descriptor.usage |=
        TextureUsages::RENDER_ATTACHMENT | TextureUsages::COPY_SRC | TextureUsages::TEXTURE_BINDING;
    images.add(image)
}

/// Whether the device can render a camera with `samples` per pixel (its `Msaa`): WebGPU
/// guarantees 1 and 4 for every format a camera with our AO renders to; other counts need
/// `TEXTURE_ADAPTER_SPECIFIC_FORMAT_FEATURES` and the adapter's support in each of those
/// formats (lavapipe supports only 1 and 4). Without it Bevy's own textures fail.
pub fn msaa_supported(world: &World, samples: u32) -> bool {
    use bevy::render::{render_resource::WgpuFeatures, renderer::RenderAdapter};
    if samples == 1 || samples == 4 {
        return true;
    }
    if !world
        .resource::<RenderDevice>()
        .features()
        .contains(WgpuFeatures::TEXTURE_ADAPTER_SPECIFIC_FORMAT_FEATURES)
    {
        return false;
    }
    let adapter = world.resource::<RenderAdapter>();
    [
        TextureFormat::Rgba8UnormSrgb,
        TextureFormat::Rgba16Float,
        TextureFormat::Depth32Float,
        TextureFormat::Rgb10a2Unorm,
        TextureFormat::Rg16Float,
    ]
    .into_iter()
    .all(|format| {
        adapter
            .get_texture_format_features(format)
            .flags
            .sample_count_supported(samples)
    })
}
