//! How much GPU memory ambient occlusion takes for one camera, computed from its settings.

use bevy::{math::URect, prelude::*};

use crate::{MultiLayerSsao, SsaoDebugView, SsaoResolution};

/// The texel format of the AO textures on this GPU.
///
/// Bevy's SSAO texture, which carries our AO to the PBR shader, is `R16Float` where the
/// adapter can write that format from a compute shader and `R32Float` elsewhere; every AO
/// texture of this plugin uses the same format. The plugin inserts this resource into the
/// main world when it finds a usable GPU.
#[derive(Resource, Clone, Copy, Debug, PartialEq, Eq, Reflect)]
#[reflect(Resource, Debug, PartialEq, Clone)]
pub enum SsaoTextureFormat {
    /// 2 bytes per texel.
    R16Float,
    /// 4 bytes per texel.
    R32Float,
}

impl SsaoTextureFormat {
    /// Bytes per texel.
    pub fn bytes_per_texel(self) -> u64 {
        match self {
            Self::R16Float => 2,
            Self::R32Float => 4,
        }
    }
}

/// GPU memory, in bytes, that ambient occlusion takes for one camera (see
/// [`MultiLayerSsao::gpu_memory`]).
///
/// These are the textures' texel bytes and the buffers' sizes. A driver rounds each
/// allocation up to its own alignment, so the memory it reserves can be somewhat larger;
/// uniform buffers (under 1 KiB per camera) and the automatic layer count's two 32-byte
/// buffers are not counted. The depth and normal prepasses the component
/// requires are Bevy's own textures and not counted either.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SsaoGpuMemory {
    /// Textures and buffers this plugin creates: the blur's intermediate (when
    /// [`AoBlur::radius`](crate::AoBlur::radius) above 0 and the debug view shows AO; viewport-sized); for a viewport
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

impl SsaoGpuMemory {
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
    /// AO textures in `format` (the [`SsaoTextureFormat`] resource).
    ///
    /// Out-of-range settings are first clamped, as for rendering; a border the GPU's
    /// largest texture cannot hold is counted in full. With
    /// [`auto_count`](crate::DepthLayers::auto_count) the layers are counted at their
    /// maximum, [`count`](crate::DepthLayers::count): an upper bound. The camera is
    /// counted without a [`SsaoDebugView`], which would release the blur's and the
    /// history's textures. An empty viewport takes nothing.
    /// Bevy's own SSAO textures, which carry the AO to PBR, are counted apart from the
    /// plugin's (the blur's intermediate, the half-resolution grid, the dual-resolution
    /// refine list, the depth layers and their facing, the temporal history); BENCHMARKS.md ("Texture memory per
    /// camera") lists both for each preset at 1920×1080.
    ///
    /// ```
    /// # use bevy::math::{URect, UVec2};
    /// # use bevy_multilayer_ssao::{MultiLayerSsao, SsaoTextureFormat};
    /// # use bevy_multilayer_ssao::SsaoResolution;
    /// let settings = MultiLayerSsao {
    ///     resolution: SsaoResolution::Full,
    ///     ..MultiLayerSsao::default()
    /// };
    /// let memory = settings.gpu_memory(
    ///     URect::from_corners(UVec2::ZERO, UVec2::new(1920, 1080)),
    ///     SsaoTextureFormat::R16Float,
    /// );
    /// // The blur's intermediate texture, 2 bytes per pixel.
    /// assert_eq!(memory.plugin, 1920 * 1080 * 2);
    /// ```
    pub fn gpu_memory(&self, viewport: URect, format: SsaoTextureFormat) -> SsaoGpuMemory {
        self.gpu_memory_showing(viewport, format, SsaoDebugView::None)
    }

    /// [`gpu_memory`](Self::gpu_memory) of a camera that shows `debug_view`.
    pub(crate) fn gpu_memory_showing(
        &self,
        viewport: URect,
        format: SsaoTextureFormat,
        debug_view: SsaoDebugView,
    ) -> SsaoGpuMemory {
        let size = viewport.size();
        if size.x == 0 || size.y == 0 {
            return SsaoGpuMemory::default();
        }
        let settings = self.clamped();
        let texel = format.bytes_per_texel();
        let viewport_texels = texels(size, 1);
        let blur = if settings.blurs(debug_view) {
            viewport_texels * texel
        } else {
            0
        };
        let offset_ao = if viewport.min != UVec2::ZERO {
            texels(viewport.max, 1) * texel
        } else {
            0
        };
        // Bevy's `prepare_ssao_textures`: preprocessed depth (5 mips), noisy and final AO in
        // the AO format, depth differences in R32Uint.
        let bevy = (texels(size, 5) + 2 * viewport_texels) * texel + viewport_texels * 4;
        let half = match settings.resolution {
            SsaoResolution::Full => 0,
            SsaoResolution::Half | SsaoResolution::Dual { .. } => {
                texels(crate::uniform::half_size(size), 1) * (4 + 8 + texel)
            }
        };
        let refine = match settings.resolution {
            SsaoResolution::Dual { .. } => 16 + 4 * viewport_texels + 4,
            _ => 0,
        };
        // Depth32Float layers; R32Float on the half-resolution grid.
        let layers = if settings.peels(size.x) {
            let border = UVec2::splat(settings.border_pixels(size.x));
            let full = texels(size + 2 * border, 1);
            let half_grid = match settings.resolution {
                SsaoResolution::Full => 0,
                _ => texels(crate::uniform::half_size(size) + border, 1),
            };
            // R8Uint facing per layer pixel, for the estimators that need it.
            let facing = if crate::peel::records_facing(&settings) {
                full
            } else {
                0
            };
            // The single-pass capture's lists: `layers` u32 entries per layer pixel (where
            // the GPU cannot capture in one pass, the layers are peeled without them).
            let list = match settings.layers.capture {
                crate::LayerCapture::SinglePass if settings.layers.count > 1 => full * 4,
                _ => 0,
            };
            // The bounds of the surfaces that can occlude, per tile of the layers.
            let reach = if settings.layers.skip_unreachable {
                let tiles = crate::peel::reach_tile_grid(size + 2 * border);
                tiles.x as u64 * tiles.y as u64 * crate::peel::REACH_BYTES_PER_TILE
                    + crate::peel::REACH_FAR_REACHING_BYTES
            } else {
                0
            };
            settings.layers.count as u64 * ((full + half_grid) * 4 + facing + list) + reach
        } else {
            0
        };
        let temporal = if settings.accumulates(debug_view) {
            viewport_texels * crate::temporal::HISTORY_BYTES_PER_PIXEL
        } else {
            0
        };
        SsaoGpuMemory {
            plugin: blur + offset_ao + half + refine + layers + temporal,
            bevy_ssao: bevy,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
            let memory = preset.gpu_memory(full_hd(UVec2::ZERO), SsaoTextureFormat::R16Float);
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
                .gpu_memory_showing(
                    full_hd(UVec2::ZERO),
                    SsaoTextureFormat::R16Float,
                    debug_view,
                )
                .plugin
        };
        let memory = |settings: &MultiLayerSsao| memory_showing(settings, SsaoDebugView::None);
        assert_eq!(memory(&accumulated), memory(&single) + 2 * 8 * 1920 * 1080);
        let one_frame = MultiLayerSsao {
            temporal_frames: 1,
            ..single.clone()
        };
        assert_eq!(memory(&one_frame), memory(&single));
        assert_eq!(
            memory_showing(&accumulated, SsaoDebugView::SampleReach),
            memory_showing(&single, SsaoDebugView::SampleReach)
        );
    }

    #[test]
    fn blur_off_and_offset_viewport() {
        let no_blur = MultiLayerSsao {
            blur: crate::AoBlur::OFF,
            resolution: SsaoResolution::Full,
            ..default()
        };
        let at_origin = no_blur.gpu_memory(full_hd(UVec2::ZERO), SsaoTextureFormat::R32Float);
        assert_eq!(at_origin.plugin, 0);
        let offset = no_blur.gpu_memory(full_hd(UVec2::new(100, 0)), SsaoTextureFormat::R32Float);
        assert_eq!(offset.plugin, 2020 * 1080 * 4);
        assert_eq!(offset.bevy_ssao, at_origin.bevy_ssao);
        let dual = MultiLayerSsao {
            resolution: SsaoResolution::DUAL,
            ..no_blur.clone()
        };
        let memory = dual.gpu_memory(full_hd(UVec2::ZERO), SsaoTextureFormat::R16Float);
        assert_eq!(memory.plugin, 960 * 540 * 14 + 1920 * 1080 * 4 + 20);
        let layered = MultiLayerSsao {
            layers: crate::DepthLayers {
                count: 3,
                border: crate::SsaoBorder::Pixels(7),
                ..default()
            },
            ..dual.clone()
        };
        // The border rounds up to 8: 3 layers of 1936 × 1096, and 3 of 968 × 548; the
        // bounds of 121 × 69 tiles (12 bytes each, and 4 more).
        let layers = 3 * (1936 * 1096 + 968 * 548) * 4;
        let bounds = 121 * 69 * 12 + 4;
        assert_eq!(
            layered
                .gpu_memory(full_hd(UVec2::ZERO), SsaoTextureFormat::R16Float)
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
                .gpu_memory(full_hd(UVec2::ZERO), SsaoTextureFormat::R16Float)
                .plugin,
            memory.plugin + layers
        );
        let empty = URect::from_corners(UVec2::new(5, 5), UVec2::new(5, 9));
        assert_eq!(
            no_blur
                .gpu_memory(empty, SsaoTextureFormat::R16Float)
                .total(),
            0
        );
    }
}
