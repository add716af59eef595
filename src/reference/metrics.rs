//! Error metrics between an AO image and a [`Reference`].
//!
//! All metrics skip pixels that see the sky. Signs: the bias is `mean(reference − ao)`, so
//! a positive bias means the AO is too dark.

use bevy::prelude::*;

use super::Reference;

/// Width of the halo and border bands, in pixels and as a fraction of the screen.
pub const HALO_BAND_PIXELS: i32 = 8;
/// Each side's share of the screen in the border band.
pub const BORDER_BAND_FRACTION: f32 = 0.08;
/// How much hidden occluders must change the reference AO for a pixel to be in the
/// hidden-occluder band.
pub const HIDDEN_BAND_THRESHOLD: f32 = 0.1;

/// The metrics of one AO image against its reference.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Metrics {
    /// Root-mean-square error.
    pub rmse: f32,
    /// Mean signed error, `mean(reference − ao)`: positive = too dark.
    pub bias: f32,
    /// Mean structural similarity (Wang et al. 2004; 11×11 Gaussian window, σ = 1.5).
    pub ssim: f32,
    /// 95th percentile of the absolute error.
    pub p95: f32,
    /// RMSE within 8 px of a depth discontinuity larger than the radius (halos).
    pub rmse_halo: Option<f32>,
    /// RMSE in the outer 8 % of the screen on each side.
    pub rmse_border: Option<f32>,
    /// RMSE where occluders the first depth layer cannot see change the reference AO by
    /// more than 0.1.
    pub rmse_hidden: Option<f32>,
}

/// Per-pixel masks of the bands, each `true` inside the band (sky excluded).
pub struct Bands {
    /// Pixels that see geometry.
    pub geometry: Vec<bool>,
    /// See [`Metrics::rmse_halo`].
    pub halo: Vec<bool>,
    /// See [`Metrics::rmse_border`].
    pub border: Vec<bool>,
    /// See [`Metrics::rmse_hidden`].
    pub hidden: Vec<bool>,
}

impl Bands {
    /// The bands of a reference image.
    pub fn new(reference: &Reference) -> Self {
        let (w, h) = (reference.size.x as i32, reference.size.y as i32);
        let n = (w * h) as usize;
        let radius = reference.settings.radius;
        let geometry: Vec<bool> = (0..n).map(|i| !reference.is_sky(i)).collect();

        // Pixels next to a discontinuity: a neighbour whose depth differs by more than R,
        // or that sees the sky.
        let depth = |x: i32, y: i32| reference.view_depth[(y * w + x) as usize];
        let mut edge = vec![false; n];
        for y in 0..h {
            for x in 0..w {
                let d = depth(x, y);
                for (nx, ny) in [(x + 1, y), (x, y + 1)] {
                    if nx < w && ny < h {
                        let e = depth(nx, ny);
                        let jump = (d <= 0.0) != (e <= 0.0) || (d - e).abs() > radius;
                        if jump {
                            edge[(y * w + x) as usize] = true;
                            edge[(ny * w + nx) as usize] = true;
                        }
                    }
                }
            }
        }
        let halo = dilate(&edge, w, h, HALO_BAND_PIXELS);

        let bx = (w as f32 * BORDER_BAND_FRACTION).ceil() as i32;
        let by = (h as f32 * BORDER_BAND_FRACTION).ceil() as i32;
        let border = (0..n as i32)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                x < bx || x >= w - bx || y < by || y >= h - by
            })
            .collect();

        let hidden = reference
            .ao
            .iter()
            .zip(&reference.first_layer_ao)
            .map(|(full, first)| (first - full).abs() > HIDDEN_BAND_THRESHOLD)
            .collect();

        let and_geometry = |band: Vec<bool>| -> Vec<bool> {
            band.iter().zip(&geometry).map(|(b, g)| *b && *g).collect()
        };
        Self {
            halo: and_geometry(halo),
            border: and_geometry(border),
            hidden: and_geometry(hidden),
            geometry,
        }
    }
}

/// Marks every pixel within `radius` (Chebyshev distance) of a marked one.
fn dilate(mask: &[bool], w: i32, h: i32, radius: i32) -> Vec<bool> {
    let pass = |src: &[bool], dx: i32, dy: i32| -> Vec<bool> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                (-radius..=radius).any(|k| {
                    let (sx, sy) = (x + k * dx, y + k * dy);
                    sx >= 0 && sy >= 0 && sx < w && sy < h && src[(sy * w + sx) as usize]
                })
            })
            .collect()
    };
    pass(&pass(mask, 1, 0), 0, 1)
}

/// RMSE of `ao` against `reference` over the pixels where `mask` is set; `None` if none is.
pub fn masked_rmse(ao: &[f32], reference: &[f32], mask: &[bool]) -> Option<f32> {
    let (sum, count) = ao
        .iter()
        .zip(reference)
        .zip(mask)
        .filter(|(_, m)| **m)
        .fold((0.0f64, 0usize), |(s, c), ((a, r), _)| {
            (s + ((a - r) as f64).powi(2), c + 1)
        });
    (count > 0).then(|| (sum / count as f64).sqrt() as f32)
}

/// All metrics of `ao` (row-major, the reference's size) against `reference`.
pub fn compare(ao: &[f32], reference: &Reference, bands: &Bands) -> Metrics {
    assert_eq!(ao.len(), reference.ao.len(), "image sizes differ");
    let r = &reference.ao;
    let geometry = &bands.geometry;
    let mut errors: Vec<f32> = ao
        .iter()
        .zip(r)
        .zip(geometry)
        .filter(|(_, g)| **g)
        .map(|((a, r), _)| r - a)
        .collect();
    let count = errors.len().max(1) as f64;
    let bias = (errors.iter().map(|&e| e as f64).sum::<f64>() / count) as f32;
    let rmse = masked_rmse(ao, r, geometry).unwrap_or(0.0);
    for e in &mut errors {
        *e = e.abs();
    }
    errors.sort_by(f32::total_cmp);
    let p95 = errors
        .get(((errors.len() as f32 * 0.95).ceil() as usize).saturating_sub(1))
        .copied()
        .unwrap_or(0.0);
    Metrics {
        rmse,
        bias,
        ssim: ssim(ao, r, reference.size, geometry),
        p95,
        rmse_halo: masked_rmse(ao, r, &bands.halo),
        rmse_border: masked_rmse(ao, r, &bands.border),
        rmse_hidden: masked_rmse(ao, r, &bands.hidden),
    }
}

/// Mean SSIM over the pixels where `mask` is set, for values in [0, 1].
pub fn ssim(a: &[f32], b: &[f32], size: UVec2, mask: &[bool]) -> f32 {
    const C1: f32 = 0.01 * 0.01;
    const C2: f32 = 0.03 * 0.03;
    let blur = |values: Vec<f32>| gaussian_blur(&values, size, 1.5, 5);
    let mu_a = blur(a.to_vec());
    let mu_b = blur(b.to_vec());
    let aa = blur(a.iter().map(|v| v * v).collect());
    let bb = blur(b.iter().map(|v| v * v).collect());
    let ab = blur(a.iter().zip(b).map(|(x, y)| x * y).collect());
    let (mut sum, mut count) = (0.0f64, 0usize);
    for i in 0..a.len() {
        if !mask[i] {
            continue;
        }
        let (ma, mb) = (mu_a[i], mu_b[i]);
        let va = (aa[i] - ma * ma).max(0.0);
        let vb = (bb[i] - mb * mb).max(0.0);
        let cov = ab[i] - ma * mb;
        let s =
            ((2.0 * ma * mb + C1) * (2.0 * cov + C2)) / ((ma * ma + mb * mb + C1) * (va + vb + C2));
        sum += s as f64;
        count += 1;
    }
    if count == 0 {
        1.0
    } else {
        (sum / count as f64) as f32
    }
}

/// Separable Gaussian blur with clamped edges.
fn gaussian_blur(values: &[f32], size: UVec2, sigma: f32, radius: i32) -> Vec<f32> {
    let (w, h) = (size.x as i32, size.y as i32);
    let weights: Vec<f32> = (-radius..=radius)
        .map(|k| (-(k * k) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f32 = weights.iter().sum();
    let pass = |src: &[f32], dx: i32, dy: i32| -> Vec<f32> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                (-radius..=radius)
                    .map(|k| {
                        let sx = (x + k * dx).clamp(0, w - 1);
                        let sy = (y + k * dy).clamp(0, h - 1);
                        weights[(k + radius) as usize] * src[(sy * w + sx) as usize]
                    })
                    .sum::<f32>()
                    / total
            })
            .collect()
    };
    pass(&pass(values, 1, 0), 0, 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::{Estimator, ReferenceSettings};

    fn reference(ao: Vec<f32>, size: UVec2) -> Reference {
        let n = ao.len();
        Reference {
            size,
            first_layer_ao: ao.clone(),
            ao,
            view_depth: vec![1.0; n],
            settings: ReferenceSettings {
                radius: 0.5,
                samples: 1,
                estimator: Estimator::Cosine,
            },
        }
    }

    fn pattern(size: UVec2) -> Vec<f32> {
        (0..size.x * size.y)
            .map(|i| {
                0.5 + 0.4 * ((i % size.x) as f32 * 0.7).sin() * ((i / size.x) as f32 * 0.3).cos()
            })
            .collect()
    }

    #[test]
    fn identical_images_have_no_error() {
        let size = UVec2::new(40, 24);
        let r = reference(pattern(size), size);
        let m = compare(&r.ao.clone(), &r, &Bands::new(&r));
        assert_eq!(m.rmse, 0.0);
        assert_eq!(m.bias, 0.0);
        assert_eq!(m.p95, 0.0);
        assert!((m.ssim - 1.0).abs() < 1e-5, "SSIM {}", m.ssim);
    }

    #[test]
    fn a_constant_offset_is_the_bias_and_the_rmse() {
        let size = UVec2::new(40, 24);
        let r = reference(pattern(size), size);
        let darker: Vec<f32> = r.ao.iter().map(|v| v - 0.1).collect();
        let m = compare(&darker, &r, &Bands::new(&r));
        assert!((m.bias - 0.1).abs() < 1e-5, "bias {}", m.bias);
        assert!((m.rmse - 0.1).abs() < 1e-5, "rmse {}", m.rmse);
        assert!((m.p95 - 0.1).abs() < 1e-5, "p95 {}", m.p95);
        assert!(m.ssim < 1.0 && m.ssim > 0.5, "SSIM {}", m.ssim);
    }

    #[test]
    fn sky_pixels_are_ignored_and_bands_follow_the_geometry() {
        let size = UVec2::new(64, 32);
        let mut r = reference(vec![1.0; 64 * 32], size);
        // The right half sees the sky: a discontinuity down the middle.
        for i in 0..r.ao.len() {
            if i % 64 >= 32 {
                r.view_depth[i] = 0.0;
            }
        }
        // Wrong, but only in the sky.
        let ao: Vec<f32> = (0..r.ao.len())
            .map(|i| if i % 64 >= 32 { 0.0 } else { 1.0 })
            .collect();
        let bands = Bands::new(&r);
        assert_eq!(compare(&ao, &r, &bands).rmse, 0.0);
        // The halo band holds the edge column and the 8 left of it, nothing in the sky.
        let halo_columns: Vec<u32> = (0..64).filter(|x| bands.halo[*x as usize]).collect();
        assert_eq!(halo_columns, (23..32).collect::<Vec<_>>());
        // The border band: the outer ceil(8 %) of each side, here 6 columns and 3 rows.
        assert!(bands.border[5 * 64 + 5] && !bands.border[5 * 64 + 6]);
        assert!(bands.border[2 * 64 + 10] && !bands.border[3 * 64 + 10]);
    }
}
