//! The resolution modes: `Half` (half-resolution AO, joint-bilateral upsampling) and
//! `Dual` (Half, refined at full resolution where the AO varies).

use bevy::prelude::*;
use bevy_multilayer_ssao::{
    AoDebugView, AoResolution, MultiLayerSsao, RefinementWindow, diagnostics,
};

use crate::{
    ao::assert_finite_unit,
    harness::{Frame, Harness, Shot},
    scenes,
};

fn dual(threshold: f32) -> AoResolution {
    AoResolution::Dual {
        threshold,
        window: RefinementWindow::Texels3x3,
    }
}

fn render(h: &mut Harness, scene: scenes::Scene, resolution: AoResolution) -> Frame {
    let frame = h.render(Shot::new(scene).ssao(Some(MultiLayerSsao {
        resolution,
        ..default()
    })));
    assert_finite_unit(&frame, &format!("{resolution:?}"));
    frame
}

/// Dual at threshold 0 recomputes every pixel (the Full result); at 1, none (the Half one).
/// Both run the same estimator code on the same inputs with the same noise as the mode
/// they match, so they must match it bit for bit.
pub fn dual_at_its_thresholds_matches_full_and_half(h: &mut Harness) {
    let full = render(h, scenes::showcase(), AoResolution::Full);
    let half = render(h, scenes::showcase(), AoResolution::Half);
    let all = render(h, scenes::showcase(), dual(0.0));
    let none = render(h, scenes::showcase(), dual(1.0));
    let full_vs_half = full.ao_difference(&half).0;
    assert!(
        full_vs_half > 0.05,
        "Half equals Full (max difference {full_vs_half})"
    );
    let d = all.ao_difference(&full).0;
    assert!(
        d == 0.0,
        "Dual at threshold 0 differs from Full by up to {d}"
    );
    let d = none.ao_difference(&half).0;
    assert!(
        d == 0.0,
        "Dual at threshold 1 differs from Half by up to {d}"
    );
}

/// At 3840×2160, Dual at threshold 0 refines all 8.3 M pixels, more than one indirect
/// dispatch of 64-pixel workgroups reaches (65 535 in x): it still equals Full.
pub fn dual_refines_every_pixel_at_4k(h: &mut Harness) {
    let shot = |resolution| {
        Shot::new(scenes::showcase())
            .size(3840, 2160)
            .ssao(Some(MultiLayerSsao {
                resolution,
                ..default()
            }))
    };
    let full = h.render(shot(AoResolution::Full));
    let all = h.render(shot(dual(0.0)));
    assert_finite_unit(&all, "Dual at 4K");
    let (max, mean) = all.ao_difference(&full);
    assert!(
        max <= 1e-3,
        "Dual at threshold 0 differs from Full at 4K by up to {max} (mean {mean})"
    );
}

/// The fraction of pixels the refinement mask marks.
fn refined_fraction(h: &mut Harness, scene: scenes::Scene, threshold: f32) -> (f32, Frame) {
    let mask = h.render(
        Shot::new(scene)
            .ssao(Some(MultiLayerSsao {
                resolution: dual(threshold),
                ..default()
            }))
            .debug_view(AoDebugView::RefinementMask),
    );
    assert_finite_unit(&mask, "refinement mask");
    let refined = mask.ao().iter().filter(|&&m| m < 0.5).count();
    (refined as f32 / mask.ao().len() as f32, mask)
}

/// The 5 × 5 window refines every pixel the 3 × 3 one does, and more on grass: the AO's
/// range over a window contains its range over any window inside it, so a pixel whose
/// 3 × 3 range passes the threshold has a 5 × 5 range that does too.
pub fn wider_refinement_window_refines_a_superset(h: &mut Harness) {
    let mask = |h: &mut Harness, window| {
        let frame = h.render(
            Shot::new(scenes::grass())
                .ssao(Some(MultiLayerSsao {
                    resolution: AoResolution::Dual {
                        threshold: 0.1,
                        window,
                    },
                    ..default()
                }))
                .debug_view(AoDebugView::RefinementMask),
        );
        frame.ao().iter().map(|&m| m < 0.5).collect::<Vec<bool>>()
    };
    let narrow = mask(h, RefinementWindow::Texels3x3);
    let wide = mask(h, RefinementWindow::Texels5x5);
    let missing = narrow
        .iter()
        .zip(&wide)
        .filter(|(n, w)| **n && !**w)
        .count();
    let (narrow_count, wide_count) = (
        narrow.iter().filter(|r| **r).count(),
        wide.iter().filter(|r| **r).count(),
    );
    println!("    grass: 3 × 3 refines {narrow_count} pixels, 5 × 5 {wide_count}");
    assert_eq!(
        missing, 0,
        "{missing} pixels refined with the 3 × 3 window are not with the 5 × 5"
    );
    assert!(
        wide_count > narrow_count,
        "the 5 × 5 window refines no more than the 3 × 3 ({wide_count} against {narrow_count})"
    );
}

/// The refined fraction diagnostic after a few more frames of the current shot.
fn refined_fraction_diagnostic(h: &mut Harness) -> f64 {
    h.step(4);
    h.diagnostic(&diagnostics::REFINED_FRACTION)
        .expect("no refined fraction diagnostic")
}

pub fn refinement_is_empty_on_a_plane_and_grows_on_grass(h: &mut Harness) {
    // Outside Dual the mask is white: nothing is refined.
    for resolution in [AoResolution::Full, AoResolution::Half] {
        let mask = h.render(
            Shot::new(scenes::grass())
                .ssao(Some(MultiLayerSsao {
                    resolution,
                    ..default()
                }))
                .debug_view(AoDebugView::RefinementMask),
        );
        assert!(
            mask.ao().iter().all(|&m| m == 1.0),
            "{resolution:?}: the refinement mask is not white"
        );
    }
    let (plane, _) = refined_fraction(h, scenes::plane(), 0.1);
    assert_eq!(plane, 0.0, "a flat plane had {plane} of its pixels refined");
    let reported = refined_fraction_diagnostic(h);
    assert_eq!(
        reported, 0.0,
        "the diagnostic reports {reported} refined on a plane"
    );
    let (grass, mask) = refined_fraction(h, scenes::grass(), 0.1);
    assert!(grass > 0.05, "grass had only {grass} of its pixels refined");
    let reported = refined_fraction_diagnostic(h);
    assert!(
        (reported - grass as f64).abs() < 1e-3,
        "the diagnostic reports {reported} refined, the mask shows {grass}"
    );

    // The mask covers the pixels where Half and Full differ most.
    let full = render(h, scenes::grass(), AoResolution::Full);
    let half = render(h, scenes::grass(), AoResolution::Half);
    let mut diffs: Vec<(f32, bool)> = full
        .ao()
        .iter()
        .zip(half.ao())
        .zip(mask.ao())
        .map(|((f, hf), m)| ((f - hf).abs(), *m < 0.5))
        .collect();
    diffs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let worst = &diffs[..diffs.len() / 100];
    let covered = worst.iter().filter(|(_, refined)| *refined).count() as f32 / worst.len() as f32;
    assert!(
        covered > 0.8,
        "the mask covers only {covered} of the 1 % of pixels where Half and Full differ most"
    );
}

/// Odd sizes: the last row and column are written and not darker than their neighbours.
pub fn odd_sizes_keep_their_edges(h: &mut Harness) {
    for resolution in [AoResolution::Half, dual(0.1)] {
        let frame = h.render(Shot::new(scenes::plane()).size(321, 181).ssao(Some(
            MultiLayerSsao {
                resolution,
                ..default()
            },
        )));
        assert_finite_unit(&frame, &format!("{resolution:?} at 321×181"));
        let (w, hgt) = (frame.ao_size.x, frame.ao_size.y);
        for y in 0..hgt {
            let edge = frame.ao_at(UVec2::new(w - 1, y));
            assert!(
                edge > 0.97,
                "{resolution:?}: last column is dark ({edge}) at row {y}"
            );
        }
        for x in 0..w {
            let edge = frame.ao_at(UVec2::new(x, hgt - 1));
            assert!(
                edge > 0.97,
                "{resolution:?}: last row is dark ({edge}) at column {x}"
            );
        }
    }
}
