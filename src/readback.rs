//! Small GPU-to-CPU readbacks that never stall a frame: the refined fraction's count and
//! the automatic layer count's coverage.
//!
//! A frame records a copy of the GPU data into a small mappable buffer; once the frame is
//! submitted the buffer is mapped, and when the mapping completes (a frame or two later)
//! the bytes are read and the buffer freed for the next copy. A buffer that is still
//! being mapped is not copied into again, so nothing waits on the GPU, and a frame's
//! result may be skipped.

use std::sync::{
    Arc,
    atomic::{AtomicU32, Ordering},
};

use bevy::render::{
    render_resource::{Buffer, BufferDescriptor, BufferUsages, CommandEncoder, MapMode},
    renderer::RenderDevice,
};

/// The buffer is free for a copy.
const IDLE: u32 = 0;
/// A copy was recorded; the buffer is mapped after the frame's submission.
const COPIED: u32 = 1;
/// The mapping was asked for and has not completed.
const MAPPING: u32 = 2;
/// The mapping completed: the bytes can be read.
const MAPPED: u32 = 3;

/// One mappable buffer and where its copy stands.
pub(crate) struct BufferReadback {
    buffer: Buffer,
    size: u64,
    state: Arc<AtomicU32>,
}

impl BufferReadback {
    /// A readback of `size` bytes.
    pub fn new(device: &RenderDevice, label: &'static str, size: u64) -> Self {
        Self {
            buffer: device.create_buffer(&BufferDescriptor {
                label: Some(label),
                size,
                usage: BufferUsages::MAP_READ | BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            size,
            state: Arc::new(AtomicU32::new(IDLE)),
        }
    }

    /// Records the copy of the readback's size from `source` at `offset`, unless the last
    /// copy is still being read. Returns whether it was recorded.
    pub fn record_copy(&self, encoder: &mut CommandEncoder, source: &Buffer, offset: u64) -> bool {
        let free = self
            .state
            .compare_exchange(IDLE, COPIED, Ordering::AcqRel, Ordering::Acquire)
            .is_ok();
        if free {
            encoder.copy_buffer_to_buffer(source, offset, &self.buffer, 0, self.size);
        }
        free
    }

    /// After the frame's submission: maps a buffer copied into, or hands the bytes of a
    /// mapped one to `read` and frees it for the next copy.
    pub fn poll(&self, read: impl FnOnce(&[u8])) {
        match self.state.load(Ordering::Acquire) {
            COPIED => {
                self.state.store(MAPPING, Ordering::Release);
                let state = self.state.clone();
                self.buffer.map_async(MapMode::Read, .., move |result| {
                    state.store(
                        if result.is_ok() { MAPPED } else { IDLE },
                        Ordering::Release,
                    );
                });
            }
            MAPPED => {
                read(&self.buffer.get_mapped_range(..));
                self.buffer.unmap();
                self.state.store(IDLE, Ordering::Release);
            }
            _ => {}
        }
    }
}
