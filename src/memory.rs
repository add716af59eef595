//! How much GPU memory ambient occlusion takes for one camera, computed from its settings.

use bevy::{math::URect, prelude::*};

use crate::{AoDebugView, AoTextureFormat, MultiLayerSsao};

/// GPU memory, in bytes, that ambient occlusion takes for one camera (see
/// [`MultiLayerSsao::gpu_memory`]).
///
/// These are the textures' texel bytes and the buffers' sizes. A driver rounds each
/// allocation up to its own alignment, so the memory it reserves can be somewhat larger;
/// uniform buffers (under 1 KiB per camera) and the automatic layer count's two 32-byte
/// buffers are not counted. The depth and normal prepasses the component
/// requires are Bevy's own textures and not counted either.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AoGpuMemory {
    /// Textures and buffers this plugin creates: the blur's intermediate (when
    /// [`AoBlur::radius`](crate::AoBlur::radius) above 0 and the debug view shows AO;
    /// viewport-sized); for a viewport
    /// that does not start at the target's origin, an AO texture reaching from the origin
    /// to the viewport's far corner; the half-resolution grid and the refine list (`Half`
    /// and `Dual`); and the depth layers, 4 bytes per layer pixel (with `Half` and `Dual`,
    /// another 4 per layer texel of their half-resolution copy; with more than one layer
    /// and an estimator that tells front from back faces, another byte per layer pixel
    /// for the facing; with [`LayerCapture::SinglePass`](crate::LayerCapture), the lists of
    /// surfaces, another 4 bytes per layer pixel; with
    /// [`skip_unreachable`](crate::DepthLayers::skip_unreachable), 12 bytes per tile of
    /// 16 × 16 layer pixels); and with
    /// [`temporal_frames`](crate::MultiLayerSsao::temporal_frames) above 1, the two
    /// history textures, 16 bytes per viewport pixel.
    pub plugin: u64,
    /// Textures Bevy's built-in SSAO allocates for the camera, because the AO reaches
    /// Bevy's PBR through one of them: a 5-level depth pyramid, two AO textures and an
    /// `R32Uint` edge texture, all viewport-sized. Bevy's AO compute itself does not run.
    pub bevy_ssao: u64,
}

impl AoGpuMemory {
    /// Both parts together.
    pub fn total(&self) -> u64 {
        self.plugin + self.bevy_ssao
    }
}

/// Texel count of a `size` texture with `mips` mip levels.
fn texels(size: UVec2, mips: u32) -> u64 {
    (0..mips)
        .map(|level| {
            let mip = (size >> level).max(UVec2::ONE);
            mip.x as u64 * mip.y as u64
        })
        .sum()
}

impl MultiLayerSsao {
    /// The GPU texture memory these settings take for a camera whose physical viewport is
    /// `viewport` (as [`Camera::physical_viewport_rect`] gives it, in physical pixels), with
    /// AO textures in `format` (the [`AoTextureFormat`] resource).
    ///
    /// Out-of-range settings are first clamped, as for rendering; a border the GPU's
    /// largest texture cannot hold is counted in full. With
    /// [`auto_count`](crate::DepthLayers::auto_count) the layers are counted at their
    /// maximum, [`count`](crate::DepthLayers::count): an upper bound. The camera is
    /// counted without a [`AoDebugView`], which would release the blur's and the
    /// history's textures. An empty viewport takes nothing.
    /// Bevy's own SSAO textures, which carry the AO to PBR, are counted apart from the
    /// plugin's (the blur's intermediate, the half-resolution grid, the dual-resolution
    /// refine list, the depth layers and their facing, the temporal history);
    /// BENCHMARKS.md ("Texture memory per
    /// camera") lists both for each preset at 1920×1080. A camera with MSAA also holds
    /// the resolve's single-sample depth and normals, 8 bytes per render target pixel (12
    /// while it accumulates), which this does not count.
    ///
    /// ```
    /// # use bevy::math::{URect, UVec2};
    /// # use bevy_multilayer_ssao::{MultiLayerSsao, AoTextureFormat};
    /// # use bevy_multilayer_ssao::AoResolution;
    /// let settings = MultiLayerSsao {
    ///     resolution: AoResolution::Full,
    ///     ..MultiLayerSsao::default()
    /// };
    /// let memory = settings.gpu_memory(
    ///     URect::from_corners(UVec2::ZERO, UVec2::new(1920, 1080)),
    ///     AoTextureFormat::R16Float,
    /// );
    /// // The blur's intermediate texture, 2 bytes per pixel.
    /// assert_eq!(memory.plugin, 1920 * 1080 * 2);
    /// ```
    pub fn gpu_memory(&self, viewport: URect, format: AoTextureFormat) -> AoGpuMemory {
        self.gpu_memory_showing(viewport, format, AoDebugView::None)
    }

    /// [`gpu_memory`](Self::gpu_memory) of a camera that shows `debug_view`.
    pub(crate) fn gpu_memory_showing(
        &self,
        viewport: URect,
        format: AoTextureFormat,
        debug_view: AoDebugView,
    ) -> AoGpuMemory {
        let size = viewport.size();
        if size.x == 0 || size.y == 0 {
            return AoGpuMemory::default();
        }
        let settings = self.rendered();
        let texel = format.bytes_per_texel();
        // Each stage counts what it allocates, beside its texture descriptors.
        let plugin = crate::view_resources::texture_bytes(&settings, debug_view, viewport, texel)
            + crate::upsample::refine_list_bytes(&settings, size)
            + crate::peel::layer_bytes(&settings, size)
            + crate::temporal::history_bytes(&settings, debug_view, size);
        // Bevy's `prepare_ssao_textures`: preprocessed depth (5 mips), noisy and final AO in
        // the AO format, depth differences in R32Uint.
        let viewport_texels = texels(size, 1);
        let bevy = (texels(size, 5) + 2 * viewport_texels) * texel + viewport_texels * 4;
        AoGpuMemory {
            plugin,
            bevy_ssao: bevy,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AoResolution;

    fn full_hd(origin: UVec2) -> URect {
        URect::from_corners(origin, origin + UVec2::new(1920, 1080))
    }

    #[test]
    fn presets_at_full_hd() {
        let pixels = 1920 * 1080;
        let blur = pixels * 2;
        let half_grid = 960 * 540 * (4 + 8 + 2);
        let refine_list = 16 + pixels * 4 + 4;
        // quality: 3 layers with a 192 px border (10 % of 1920), their half-resolution
        // copy (960 + 192) × (540 + 192), and (for its bitmask estimator) one byte of
        // facing per layer pixel; the bounds of the surfaces that can occlude, 12 bytes per
        // tile of 16 × 16 layer pixels (144 × 92 tiles), and 4 more.
        let layers = 3 * (2304 * 1464 + 1152 * 732) * 4 + 3 * 2304 * 1464 + 144 * 92 * 12 + 4;
        for (preset, plugin) in [
            (MultiLayerSsao::FAST, blur + half_grid),
            (MultiLayerSsao::BALANCED, blur + half_grid + refine_list),
            (
                MultiLayerSsao::QUALITY,
                blur + half_grid + refine_list + layers,
            ),
        ] {
            let memory = preset.gpu_memory(full_hd(UVec2::ZERO), AoTextureFormat::R16Float);
            assert_eq!(memory.plugin, plugin);
            // Mips 1920×1080, 960×540, 480×270, 240×135, 120×67.
            let pyramid = pixels + 960 * 540 + 480 * 270 + 240 * 135 + 120 * 67;
            assert_eq!(memory.bevy_ssao, (pyramid + 2 * pixels) * 2 + pixels * 4);
        }
    }

    /// Accumulation adds its two `Rgba16Uint` history textures (8 bytes per viewport pixel
    /// each), and nothing where a debug view shows something other than the AO.
    #[test]
    fn temporal_history() {
        let single = MultiLayerSsao::default();
        let accumulated = MultiLayerSsao {
            temporal_frames: 16,
            ..single.clone()
        };
        let memory_showing = |settings: &MultiLayerSsao, debug_view| {
            settings
                .gpu_memory_showing(full_hd(UVec2::ZERO), AoTextureFormat::R16Float, debug_view)
                .plugin
        };
        let memory = |settings: &MultiLayerSsao| memory_showing(settings, AoDebugView::None);
        assert_eq!(memory(&accumulated), memory(&single) + 2 * 8 * 1920 * 1080);
        let one_frame = MultiLayerSsao {
            temporal_frames: 1,
            ..single.clone()
        };
        assert_eq!(memory(&one_frame), memory(&single));
        assert_eq!(
            memory_showing(&accumulated, AoDebugView::SampleReach),
            memory_showing(&single, AoDebugView::SampleReach)
        );
    }

    #[test]
    fn blur_off_and_offset_viewport() {
        let no_blur = MultiLayerSsao {
            blur: crate::AoBlur::OFF,
            resolution: AoResolution::Full,
            ..default()
        };
        let at_origin = no_blur.gpu_memory(full_hd(UVec2::ZERO), AoTextureFormat::R32Float);
        assert_eq!(at_origin.plugin, 0);
        let offset = no_blur.gpu_memory(full_hd(UVec2::new(100, 0)), AoTextureFormat::R32Float);
        assert_eq!(offset.plugin, 2020 * 1080 * 4);
        assert_eq!(offset.bevy_ssao, at_origin.bevy_ssao);
        let dual = MultiLayerSsao {
            resolution: AoResolution::DUAL,
            ..no_blur.clone()
        };
        let memory = dual.gpu_memory(full_hd(UVec2::ZERO), AoTextureFormat::R16Float);
        assert_eq!(memory.plugin, 960 * 540 * 14 + 1920 * 1080 * 4 + 20);
        // HBAO's horizons read every layer (the default estimator reads the first).
        let layered = MultiLayerSsao {
            layers: crate::DepthLayers {
                count: 3,
                border: crate::LayerBorder::Pixels(7),
                ..default()
            },
            estimator: crate::OcclusionEstimator::HORIZON,
            ..dual.clone()
        };
        // The border rounds up to 8: 3 layers of 1936 × 1096, and 3 of 968 × 548; the
        // bounds of 121 × 69 tiles (12 bytes each, and 4 more).
        let layers = 3 * (1936 * 1096 + 968 * 548) * 4;
        let bounds = 121 * 69 * 12 + 4;
        assert_eq!(
            layered
                .gpu_memory(full_hd(UVec2::ZERO), AoTextureFormat::R16Float)
                .plugin,
            memory.plugin + layers + bounds
        );
        let keeping = MultiLayerSsao {
            layers: crate::DepthLayers {
                skip_unreachable: false,
                ..layered.layers
            },
            ..layered.clone()
        };
        assert_eq!(
            keeping
                .gpu_memory(full_hd(UVec2::ZERO), AoTextureFormat::R16Float)
                .plugin,
            memory.plugin + layers
        );
        // The cosine horizon reads the first layer: its 3 layers take one's memory.
        let cosine = MultiLayerSsao {
            estimator: crate::OcclusionEstimator::COSINE_HORIZON,
            ..layered.clone()
        };
        let one_layer = MultiLayerSsao {
            layers: crate::DepthLayers {
                count: 1,
                ..cosine.layers
            },
            ..cosine.clone()
        };
        assert_eq!(
            cosine.gpu_memory(full_hd(UVec2::ZERO), AoTextureFormat::R16Float),
            one_layer.gpu_memory(full_hd(UVec2::ZERO), AoTextureFormat::R16Float)
        );
        let empty = URect::from_corners(UVec2::new(5, 5), UVec2::new(5, 9));
        assert_eq!(
            no_blur.gpu_memory(empty, AoTextureFormat::R16Float).total(),
            0
        );
    }
}
