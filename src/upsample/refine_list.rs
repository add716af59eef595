//! The dual-resolution refine list ([`RefineList`]): for each camera in `Dual` resolution,
//! the buffer the upsample stage lists the pixels to recompute in, which the HBAO stage's
//! refinement then dispatches over indirectly.

use bevy::{
    prelude::*,
    render::{
        camera::ExtractedCamera,
        render_resource::{Buffer, BufferDescriptor, BufferUsages},
        renderer::{RenderDevice, RenderQueue},
        view::ExtractedView,
    },
};

use crate::{SsaoResolution, extract::AoView, view_resources::viewport_size};

/// The dual-resolution refine list of a camera: a 16-byte header (the indirect dispatch's
/// workgroup counts, then the pixel count) and one packed pixel per viewport pixel.
/// Kept across frames and rebuilt when the viewport's pixel count changes.
#[derive(Component)]
pub(crate) struct RefineList {
    pub pixels: u32,
    pub buffer: Buffer,
    /// Where the refined pixel count comes back to the CPU.
    pub readback: crate::refined_fraction::CountReadback,
}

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
        if matches!(view.settings.resolution, SsaoResolution::Dual { .. }) {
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
                        readback: crate::refined_fraction::CountReadback::new(&device),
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
