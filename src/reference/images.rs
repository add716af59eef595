//! PNG output for AO images, masks and error maps, so results can be inspected and
//! metrics recomputed elsewhere.

use std::{fs::File, io::BufWriter, path::Path};

use bevy::prelude::*;

fn write_png(
    path: &Path,
    size: UVec2,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> std::io::Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)?;
    }
    let mut encoder = png::Encoder::new(BufWriter::new(File::create(path)?), size.x, size.y);
    encoder.set_color(color);
    encoder.set_depth(depth);
    let mut writer = encoder.write_header().map_err(std::io::Error::other)?;
    writer.write_image_data(data).map_err(std::io::Error::other)
}

/// Writes AO values (clamped to [0, 1]) as a 16-bit grayscale PNG: 65535 = unoccluded.
pub fn write_ao_png(path: &Path, size: UVec2, ao: &[f32]) -> std::io::Result<()> {
    let data: Vec<u8> = ao
        .iter()
        .flat_map(|a| ((a.clamp(0.0, 1.0) * 65535.0).round() as u16).to_be_bytes())
        .collect();
    write_png(
        path,
        size,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &data,
    )
}

/// Writes a mask as an 8-bit grayscale PNG: 255 where set.
pub fn write_mask_png(path: &Path, size: UVec2, mask: &[bool]) -> std::io::Result<()> {
    let data: Vec<u8> = mask.iter().map(|&m| if m { 255 } else { 0 }).collect();
    write_png(
        path,
        size,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &data,
    )
}

/// Writes 8-bit sRGB pixels (RGBA, alpha ignored) as an RGB PNG.
pub fn write_rgb_png(path: &Path, size: UVec2, rgba: &[[u8; 4]]) -> std::io::Result<()> {
    let data: Vec<u8> = rgba.iter().flat_map(|c| [c[0], c[1], c[2]]).collect();
    write_png(path, size, png::ColorType::Rgb, png::BitDepth::Eight, &data)
}

/// Colours a signed error `reference − ao` per pixel: red where the AO is too dark, blue
/// where it is too bright, full saturation at `scale`; grey where `valid` is false (sky).
pub fn error_heat_map(ao: &[f32], reference: &[f32], valid: &[bool], scale: f32) -> Vec<[u8; 4]> {
    ao.iter()
        .zip(reference)
        .zip(valid)
        .map(|((a, r), v)| {
            if !v {
                return [96, 96, 96, 255];
            }
            let e = ((r - a) / scale).clamp(-1.0, 1.0);
            let k = (255.0 * (1.0 - e.abs())) as u8;
            if e >= 0.0 {
                [255, k, k, 255]
            } else {
                [k, k, 255, 255]
            }
        })
        .collect()
}

/// Grey levels of AO values, as RGBA.
pub fn ao_to_rgba(ao: &[f32]) -> Vec<[u8; 4]> {
    ao.iter()
        .map(|a| {
            let v = (a.clamp(0.0, 1.0) * 255.0).round() as u8;
            [v, v, v, 255]
        })
        .collect()
}

/// Places images of equal `size` side by side.
pub fn strip(size: UVec2, images: &[&[[u8; 4]]]) -> (UVec2, Vec<[u8; 4]>) {
    let (w, h) = (size.x as usize, size.y as usize);
    let mut out = vec![[0, 0, 0, 255]; w * h * images.len()];
    for (k, image) in images.iter().enumerate() {
        for y in 0..h {
            let row = &image[y * w..(y + 1) * w];
            let start = y * w * images.len() + k * w;
            out[start..start + w].copy_from_slice(row);
        }
    }
    (UVec2::new(size.x * images.len() as u32, size.y), out)
}
