//! The dual-resolution refine list ([`RefineList`], a contract of `view_contracts.rs`):
//! for each camera in `Dual` resolution,
//! the buffer the upsample stage lists the pixels to recompute in, which the occlusion stage's
//! refinement then dispatches over indirectly.

use bevy::{
    prelude::*,
    render::{
        camera::ExtractedCamera,
        render_resource::{BufferDescriptor, BufferUsages},
        renderer::{RenderDevice, RenderQueue},
        view::ExtractedView,
    },
};

use crate::{
    AoResolution,
    readback::BufferReadback,
    view_contracts::{AoView, REFINED_COUNT_READBACK_LABEL, RefineList},
    view_resources::viewport_size,
};

/// The label of the refine list's buffer.
pub(crate) const REFINE_LIST_LABEL: &str = "multilayer_ssao_refine_list";

/// Gives every camera in `Dual` resolution its [`RefineList`], its header reset for the
/// frame, and takes it from the others. It serves the cameras
/// [`AoViewResources`](crate::view_resources::AoViewResources) are made for, on the same
/// condition ([`viewport_size`]), so a camera has a list only while it has those.
pub(super) fn prepare_refine_list(
    mut commands: Commands,
    device: Res<RenderDevice>,
    queue: Res<RenderQueue>,
    views: Query<(Entity, &AoView, &ExtractedCamera, Option<&RefineList>), With<ExtractedView>>,
) {
    for (entity, view, camera, refine_list) in &views {
        let mut entity_commands = commands.entity(entity);
        let Some(size) = viewport_size(camera) else {
            entity_commands.remove::<RefineList>();
            continue;
        };
        if matches!(view.settings.resolution, AoResolution::Dual { .. }) {
            let pixels = size.x * size.y;
            let buffer = match refine_list {
                Some(list) if list.pixels == pixels => list.buffer.clone(),
                _ => {
                    let buffer = device.create_buffer(&BufferDescriptor {
                        label: Some(REFINE_LIST_LABEL),
                        size: 16 + 4 * pixels as u64,
                        usage: BufferUsages::STORAGE
                            | BufferUsages::INDIRECT
                            | BufferUsages::COPY_DST
                            | BufferUsages::COPY_SRC,
                        mapped_at_creation: false,
                    });
                    entity_commands.insert(RefineList {
                        pixels,
                        buffer: buffer.clone(),
                        readback: BufferReadback::new(&device, REFINED_COUNT_READBACK_LABEL, 4),
                    });
                    buffer
                }
            };
            // No workgroups and no pixels yet; the upsample stage appends.
            let header: [u32; 4] = [0, 1, 1, 0];
            queue.write_buffer(&buffer, 0, &header.map(u32::to_le_bytes).concat());
        } else if refine_list.is_some() {
            entity_commands.remove::<RefineList>();
        }
    }
}

/// Bytes of a `size` viewport's refine list in `Dual` (0 otherwise): the 16-byte header,
/// one packed pixel per viewport pixel, and the 4-byte readback of the count.
pub(crate) fn refine_list_bytes(settings: &crate::MultiLayerSsao, size: UVec2) -> u64 {
    match settings.resolution {
        crate::AoResolution::Dual { .. } => 16 + 4 * size.x as u64 * size.y as u64 + 4,
        _ => 0,
    }
}
