//! Bevy's SSAO texture, which carries our ambient occlusion to its PBR shader: whether the
//! GPU can have it at all, the format every AO texture of ours shares with it
//! ([`AoTextureFormat`]), and the check a stage makes before it writes into it
//! ([`output_view_if_compatible`]).

use bevy::{
    pbr::ScreenSpaceAmbientOcclusionResources,
    prelude::*,
    render::{
        render_resource::{DownlevelFlags, TextureFormat, TextureUsages, TextureView},
        renderer::{RenderAdapter, RenderDevice},
    },
};

/// The texel format of the AO textures on this GPU.
///
/// Bevy's SSAO texture, which carries our AO to the PBR shader, is `R16Float` where the
/// adapter can write that format from a compute shader and `R32Float` elsewhere; every AO
/// texture of this plugin uses the same format. The plugin inserts this resource into the
/// main world (and the render world, where its stages read it) when it finds a usable GPU.
#[derive(Resource, Clone, Copy, Debug, PartialEq, Eq, Reflect)]
#[reflect(Resource, Debug, PartialEq, Clone)]
pub enum AoTextureFormat {
    /// 2 bytes per texel.
    R16Float,
    /// 4 bytes per texel.
    R32Float,
}

impl AoTextureFormat {
    /// Bytes per texel.
    pub fn bytes_per_texel(self) -> u64 {
        match self {
            Self::R16Float => 2,
            Self::R32Float => 4,
        }
    }

    /// The wgpu format.
    pub(crate) fn texture_format(self) -> TextureFormat {
        match self {
            Self::R16Float => TextureFormat::R16Float,
            Self::R32Float => TextureFormat::R32Float,
        }
    }

    /// The shader defs of a shader that stores AO: the crate's shared ones
    /// ([`shared_shader_defs`](crate::compute::shared_shader_defs)) and the one that
    /// selects the storage format.
    pub(crate) fn shader_defs(self) -> Vec<bevy::shader::ShaderDefVal> {
        let mut defs = crate::compute::shared_shader_defs();
        if self == Self::R16Float {
            defs.push("AO_FORMAT_R16FLOAT".into());
        }
        defs
    }
}

/// Whether the GPU can run the plugin, with one error saying why not.
///
/// Every stage is a compute shader, which WebGL2 and other downlevel devices lack. And
/// the AO reaches Bevy's PBR shader only through the texture of Bevy's own SSAO
/// (`ScreenSpaceAmbientOcclusionResources`, whose fields are private to `bevy_pbr`): only
/// Bevy's SSAO plugin can create it, and that plugin does not load where a shader stage
/// may bind fewer than 5 storage textures (its depth mip chain writes 5 at once). WebGPU's
/// default limits allow 4, so a browser must grant `maxStorageTexturesPerShaderStage` ≥ 5,
/// which Bevy requests when the adapter has it (its default `WgpuSettingsPriority` asks
/// for the adapter's limits). The stages themselves bind at most 3.
pub(crate) fn gpu_is_supported(world: &World) -> bool {
    let limits = world.resource::<RenderDevice>().limits();
    let compute = world
        .resource::<RenderAdapter>()
        .get_downlevel_capabilities()
        .flags
        .contains(DownlevelFlags::COMPUTE_SHADERS)
        && limits.max_compute_workgroups_per_dimension > 0
        && limits.max_compute_invocations_per_workgroup > 0;
    if !compute {
        error!(
            "MultiLayerSsaoPlugin disabled: the GPU runs no compute shaders (as on WebGL2), and every stage of this ambient occlusion is one. Cameras with MultiLayerSsao render without it."
        );
        return false;
    }
    let storage_textures = limits.max_storage_textures_per_shader_stage;
    if storage_textures < 5 {
        error!(
            "MultiLayerSsaoPlugin disabled: the GPU allows {storage_textures} storage textures per shader stage (`max_storage_textures_per_shader_stage`). The ambient occlusion reaches Bevy's PBR through the texture of Bevy's SSAO, whose plugin needs 5 and does not load with fewer. Cameras with MultiLayerSsao render without ambient occlusion."
        );
        return false;
    }
    true
}

/// Picks the AO format for the adapter and puts it in the render world; returns it for the
/// main world.
pub(crate) fn finish(render_app: &mut SubApp) -> AoTextureFormat {
    let adapter = render_app.world().resource::<RenderAdapter>();
    let format = if adapter
        .get_texture_format_features(TextureFormat::R16Float)
        .allowed_usages
        .contains(TextureUsages::STORAGE_BINDING)
    {
        TextureFormat::R16Float
    } else {
        TextureFormat::R32Float
    };
    let format = if format == TextureFormat::R16Float {
        AoTextureFormat::R16Float
    } else {
        AoTextureFormat::R32Float
    };
    render_app.insert_resource(format);
    format
}

/// Logs once if Bevy's AO texture is not in the format our pipelines were built for.
pub(crate) fn output_view_if_compatible(
    resources: &ScreenSpaceAmbientOcclusionResources,
    format: AoTextureFormat,
) -> Option<&TextureView> {
    let texture = &resources.screen_space_ambient_occlusion_texture;
    if texture.texture.format() == format.texture_format() {
        Some(&texture.default_view)
    } else {
        bevy::log::error_once!(
            "Bevy's SSAO texture is {:?}, MultiLayerSsao expected {:?}: ambient occlusion is skipped.",
            texture.texture.format(),
            format.texture_format()
        );
        None
    }
}
