//! Single-pass layer capture ([`LayerCapture::SinglePass`]): what the GPU must offer, which
//! cameras get it, and the per-texel list of surfaces it fills.
//!
//! The layer phase is drawn once; each fragment is inserted into its texel's list of the
//! `layers` nearest surfaces with an atomic-max cascade (a k-buffer, Bavoil et al. 2007),
//! and one full-screen pass per layer reads the lists into the same depth layers (and
//! facing) that peeling writes, so every later stage is the same for both. The shaders
//! are in `peel.wgsl`, under `SINGLE_PASS`.

use bevy::{
    prelude::*,
    render::{
        render_resource::{BufferDescriptor, BufferUsages, DownlevelFlags},
        renderer::{RenderAdapter, RenderDevice},
    },
};

use crate::{LayerCapture, MultiLayerSsao, view_contracts::LayerList};

/// Whether this GPU can capture the layers in one pass, and how large a list it can bind.
#[derive(Resource, Clone, Debug)]
pub(crate) struct SinglePassSupport {
    /// What the GPU lacks, when it lacks something.
    missing: Option<String>,
    /// The largest list, in bytes, one storage binding and one buffer can hold.
    max_list_bytes: u64,
}

impl SinglePassSupport {
    /// Whether the GPU has what the capture's shaders need.
    pub(super) fn is_supported(&self) -> bool {
        self.missing.is_none()
    }
}

/// Checks the GPU once, when the plugin finishes, so every camera's first frame knows.
pub(super) fn insert_single_pass_support(world: &mut World) {
    let limits = world.resource::<RenderDevice>().limits();
    let adapter = world.resource::<RenderAdapter>();
    let mut missing = Vec::new();
    if !adapter
        .get_downlevel_capabilities()
        .flags
        .contains(DownlevelFlags::FRAGMENT_WRITABLE_STORAGE)
    {
        missing.push(
            "fragment-shader storage writes (`DownlevelFlags::FRAGMENT_WRITABLE_STORAGE`)"
                .to_string(),
        );
    }
    if limits.max_storage_buffers_per_shader_stage < 1 {
        missing.push(format!(
            "a storage buffer per shader stage (`max_storage_buffers_per_shader_stage` is {})",
            limits.max_storage_buffers_per_shader_stage
        ));
    }
    let support = SinglePassSupport {
        missing: (!missing.is_empty()).then(|| missing.join(" and ")),
        max_list_bytes: max_list_bytes(&limits),
    };
    world.insert_resource(support);
}

/// The largest list, in bytes, that one storage binding and one buffer hold under `limits`.
fn max_list_bytes(limits: &bevy::render::settings::WgpuLimits) -> u64 {
    limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size)
}

/// Bytes of the list of `layers` surfaces per texel of `layer_size` layers.
pub(crate) fn list_bytes(layer_size: UVec2, layers: u32) -> u64 {
    layer_size.x as u64 * layer_size.y as u64 * layers as u64 * 4
}

/// Whether a camera with these (clamped) settings and `layer_size` layers captures them in
/// one pass: it asks for it, has more than one layer, and the GPU can. Otherwise its
/// layers are peeled, with one
/// warning saying why. A pure function of its arguments (but for the warning): the phase,
/// the textures and the pass each ask it for the same camera, and agree because of that.
pub(crate) fn captures_in_one_pass(
    settings: &MultiLayerSsao,
    layer_size: UVec2,
    support: &SinglePassSupport,
) -> bool {
    // One layer (a border alone) is one pass either way, and the peel's depth test keeps
    // its nearest surface for less than the list's atomics.
    if settings.layers.capture != LayerCapture::SinglePass || settings.layers.count == 1 {
        return false;
    }
    if let Some(missing) = &support.missing {
        warn_once!(
            "MultiLayerSsao layer_capture SinglePass needs {missing}, which this GPU lacks: the layers are peeled instead."
        );
        return false;
    }
    let bytes = list_bytes(layer_size, settings.layers.count);
    if bytes > support.max_list_bytes {
        warn_once!(
            "MultiLayerSsao layer_capture SinglePass needs a {bytes}-byte list for {} layers of {}×{} pixels, over this GPU's largest storage binding ({} bytes): the layers are peeled instead.",
            settings.layers.count,
            layer_size.x,
            layer_size.y,
            support.max_list_bytes
        );
        return false;
    }
    true
}

impl LayerList {
    /// `previous` if it has the right size, otherwise a new list.
    pub(super) fn reuse_or_create(
        previous: Option<&LayerList>,
        device: &RenderDevice,
        layer_size: UVec2,
        layers: u32,
    ) -> LayerList {
        let bytes = list_bytes(layer_size, layers);
        if let Some(previous) = previous.filter(|list| list.bytes == bytes) {
            return LayerList {
                buffer: previous.buffer.clone(),
                bytes,
            };
        }
        LayerList {
            buffer: device.create_buffer(&BufferDescriptor {
                label: Some(LAYER_LIST_LABEL),
                size: bytes,
                // Cleared every frame before the capture.
                usage: BufferUsages::STORAGE | BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            bytes,
        }
    }
}

/// The label of the single-pass capture's lists.
pub(crate) const LAYER_LIST_LABEL: &str = "multilayer_ssao_layer_list";

#[cfg(test)]
mod tests {
    use super::*;

    fn single_pass(layers: u32) -> MultiLayerSsao {
        MultiLayerSsao {
            layers: crate::DepthLayers {
                count: layers,
                capture: LayerCapture::SinglePass,
                ..default()
            },
            ..MultiLayerSsao::default()
        }
    }

    const SIZE: UVec2 = UVec2::new(400, 200);

    /// A GPU with what the capture needs, and a largest binding of `max_list_bytes`.
    fn capable(max_list_bytes: u64) -> SinglePassSupport {
        SinglePassSupport {
            missing: None,
            max_list_bytes,
        }
    }

    #[test]
    fn list_bytes_count_one_u32_per_layer_and_pixel() {
        assert_eq!(list_bytes(SIZE, 3), 400 * 200 * 3 * 4);
    }

    #[test]
    fn captures_in_one_pass_only_where_asked_and_possible() {
        let fits = capable(list_bytes(SIZE, 3));
        assert!(captures_in_one_pass(&single_pass(3), SIZE, &fits));
        // Asked for peeling.
        let mut peeled = single_pass(3);
        peeled.layers.capture = LayerCapture::DepthPeeling;
        assert!(!captures_in_one_pass(&peeled, SIZE, &fits));
        // One layer is peeled: one pass either way.
        assert!(!captures_in_one_pass(&single_pass(1), SIZE, &fits));
        // One byte over the largest binding.
        let short = capable(list_bytes(SIZE, 3) - 1);
        assert!(!captures_in_one_pass(&single_pass(3), SIZE, &short));
        // A GPU without fragment-shader storage writes.
        let lacking = SinglePassSupport {
            missing: Some("fragment-shader storage writes".into()),
            max_list_bytes: u64::MAX,
        };
        assert!(!captures_in_one_pass(&single_pass(3), SIZE, &lacking));
    }

    /// Under WebGPU's default limits (128 MiB a storage binding), 8 layers of 3840×2160
    /// need a 265 MB list, and are peeled; at 1280×720 (29 MB) they are captured in one
    /// pass.
    #[test]
    fn webgpu_limits_peel_eight_layers_at_4k() {
        let webgpu = capable(max_list_bytes(
            &bevy::render::settings::WgpuLimits::default(),
        ));
        assert!(!captures_in_one_pass(
            &single_pass(8),
            UVec2::new(3840, 2160),
            &webgpu
        ));
        assert!(captures_in_one_pass(
            &single_pass(8),
            UVec2::new(1280, 720),
            &webgpu
        ));
    }
}
