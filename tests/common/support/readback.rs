//! Reading textures back to the CPU: one image, several from one frame, streamed ones.

use bevy::prelude::*;

use super::pump;

/// Reads a texture back to the CPU (pumping frames until it arrives), without the row
/// padding of the copy.
pub fn read_texture(app: &mut App, image: Handle<Image>, bytes_per_pixel: u32) -> Vec<u8> {
    read_textures(app, &[image], bytes_per_pixel).remove(0)
}

/// Reads textures back to the CPU, all copied in the same frame (pumping frames until
/// every copy arrives), without the row padding of the copies.
pub fn read_textures(
    app: &mut App,
    images: &[Handle<Image>],
    bytes_per_pixel: u32,
) -> Vec<Vec<u8>> {
    let pending = images
        .iter()
        .map(|image| request_readback(app, image, bytes_per_pixel))
        .collect();
    collect_readbacks(app, pending)
}

/// A texture readback requested for the next frame rendered (see [`request_readback`]).
pub struct PendingReadback {
    size: UVec2,
    bytes_per_pixel: u32,
    data: std::sync::Arc<std::sync::Mutex<Option<Vec<u8>>>>,
    reader: Entity,
}

/// Asks for `image` to be read back from the next frame rendered; [`collect_readbacks`]
/// waits for it.
pub fn request_readback(
    app: &mut App,
    image: &Handle<Image>,
    bytes_per_pixel: u32,
) -> PendingReadback {
    use bevy::render::gpu_readback::{Readback, ReadbackComplete};

    let size = {
        let images = app.world().resource::<Assets<Image>>();
        let image = images.get(image).expect("no such image");
        UVec2::new(image.width(), image.height())
    };
    let data: std::sync::Arc<std::sync::Mutex<Option<Vec<u8>>>> = default();
    let sink = data.clone();
    let reader = app
        .world_mut()
        .spawn(Readback::texture(image.clone()))
        // A `Readback` reads every frame while it lives: keep the first, which is the
        // frame it was requested for.
        .observe(move |event: On<ReadbackComplete>| {
            sink.lock()
                .unwrap()
                .get_or_insert_with(|| event.data.clone());
        })
        .id();
    PendingReadback {
        size,
        bytes_per_pixel,
        data,
        reader,
    }
}

/// Pumps frames until every readback of `pending` has arrived (at most 10), and returns
/// their bytes without the row padding of the copies.
pub fn collect_readbacks(app: &mut App, pending: Vec<PendingReadback>) -> Vec<Vec<u8>> {
    for _ in 0..10 {
        if pending.iter().all(|p| p.data.lock().unwrap().is_some()) {
            break;
        }
        pump(app);
    }
    pending
        .into_iter()
        .map(|p| {
            app.world_mut().despawn(p.reader);
            let data = p
                .data
                .lock()
                .unwrap()
                .take()
                .expect("texture readback did not complete within 10 frames");
            without_row_padding(data, p.size, p.bytes_per_pixel)
        })
        .collect()
}

/// A texture readback's bytes without the padding that rounds each row of the copy up to
/// 256 bytes.
pub fn without_row_padding(data: Vec<u8>, size: UVec2, bytes_per_pixel: u32) -> Vec<u8> {
    let row = (size.x * bytes_per_pixel) as usize;
    if data.len() == row * size.y as usize {
        return data;
    }
    let padded_row = row.next_multiple_of(256);
    assert_eq!(
        data.len(),
        padded_row * size.y as usize,
        "unexpected readback size"
    );
    data.chunks_exact(padded_row)
        .flat_map(|r| r[..row].iter().copied())
        .collect()
}

/// Reads an sRGB colour image back as RGBA pixels.
pub fn read_color(app: &mut App, image: Handle<Image>) -> Vec<[u8; 4]> {
    read_texture(app, image, 4)
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect()
}

/// Reads an `R32Float` image (such as an `AoCapture` target) back as floats.
pub fn read_r32(app: &mut App, image: Handle<Image>) -> Vec<f32> {
    r32_floats(&read_texture(app, image, 4))
}

/// The floats of an `R32Float` texture's bytes.
pub fn r32_floats(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}
