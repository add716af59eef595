//! Bevy's SSAO texture, which carries our ambient occlusion to its PBR shader: whether the
//! GPU can have it at all, the format every AO texture of ours shares with it
//! ([`AoFormat`]), and the check a stage makes before it writes into it
//! ([`output_view_if_compatible`]).

use bevy::{
    pbr::ScreenSpaceAmbientOcclusionResources,
    prelude::*,
    render::{
        render_resource::{TextureFormat, TextureUsages, TextureView},
        renderer::{RenderAdapter, RenderDevice},
    },
};

/// The format of the AO textures: that of Bevy's SSAO texture, which our last stage
/// writes. Bevy picks `R16Float` where the adapter can store to it, else `R32Float`
/// (`bevy_pbr/src/ssao/mod.rs`); we make the same choice and check it at bind time.
#[derive(Resource, Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct AoFormat(pub TextureFormat);

impl AoFormat {
    /// The shader defs of a shader that stores AO: the crate's shared ones
    /// ([`shared_shader_defs`](crate::compute::shared_shader_defs)) and the one that
    /// selects the storage format.
    pub fn shader_defs(self) -> Vec<bevy::shader::ShaderDefVal> {
        let mut defs = crate::compute::shared_shader_defs();
        if self.0 == TextureFormat::R16Float {
            defs.push("AO_FORMAT_R16FLOAT".into());
        }
        defs
    }
}

/// Bevy's SSAO needs 5 storage textures per stage and its plugin does not load otherwise;
/// without it there is no texture to hand our AO over in.
pub(crate) fn gpu_is_supported(world: &World) -> bool {
    let limit = world
        .resource::<RenderDevice>()
        .limits()
        .max_storage_textures_per_shader_stage;
    if limit < 5 {
        warn!(
            "MultiLayerSsaoPlugin not loaded: the GPU allows {limit} storage textures per shader stage, Bevy's SSAO hand-off needs 5."
        );
        return false;
    }
    true
}

/// Picks the AO format for the adapter and puts it in the render world; returns it for the
/// main world.
pub(crate) fn finish(render_app: &mut SubApp) -> crate::SsaoTextureFormat {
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
    render_app.insert_resource(AoFormat(format));
    if format == TextureFormat::R16Float {
        crate::SsaoTextureFormat::R16Float
    } else {
        crate::SsaoTextureFormat::R32Float
    }
}

/// Logs once if Bevy's AO texture is not in the format our pipelines were built for.
pub(crate) fn output_view_if_compatible(
    resources: &ScreenSpaceAmbientOcclusionResources,
    format: AoFormat,
) -> Option<&TextureView> {
    let texture = &resources.screen_space_ambient_occlusion_texture;
    if texture.texture.format() == format.0 {
        Some(&texture.default_view)
    } else {
        bevy::log::error_once!(
            "Bevy's SSAO texture is {:?}, MultiLayerSsao expected {:?}: ambient occlusion is skipped.",
            texture.texture.format(),
            format.0
        );
        None
    }
}
