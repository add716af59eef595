//! The depth texels the stages read, counted on the GPU by `TexelReadCountPlugin`,
//! against closed forms.

use bevy::prelude::*;
use bevy_multilayer_ssao::{AoBlur, AoResolution, MultiLayerSsao, SampleSpread, TexelReads};

use crate::{
    harness::{Harness, Shot},
    layers::in_child,
    scenes,
};

/// Set in the child process whose app counts texel reads ([`Harness::new`]).
pub const COUNT_TEXEL_READS_ENV: &str = "MLSSAO_TEST_COUNT_TEXEL_READS";

/// The count of the frames after `camera`'s settings changed: the first that comes back
/// after a few frames have rendered with them.
fn counted_reads(h: &mut Harness, camera: Entity, settings: &MultiLayerSsao) -> u64 {
    *h.world_mut().get_mut::<MultiLayerSsao>(camera).unwrap() = settings.clone();
    h.step(3);
    let reads = h.world_mut().resource::<TexelReads>().clone();
    reads.forget();
    for _ in 0..10 {
        h.step(1);
        if let Some(count) = reads.last() {
            return count;
        }
    }
    panic!("no texel read count came back in 10 frames");
}

/// Depth reads of one blur pass along an axis `length` pixels long, over `rows` rows, of
/// radius `radius`, where every pixel sees geometry: each pixel reads its own depth and
/// that of each tap inside the viewport, 2 · radius taps less those past either end: over
/// a row, `length + 2 Σ_{r=1..R} (length − r)`.
fn blur_pass_reads(length: u64, rows: u64, radius: u64) -> u64 {
    rows * (length + 2 * (radius * length - radius * (radius + 1) / 2))
}

/// The count matches what each stage reads, on a floor seen from straight above (every
/// pixel sees it, so no stage skips a pixel as sky), with a radius far below a pixel
/// (0.001 at 5 units: the occlusion reads each pixel's centre and stops, as no neighbour
/// lies within the kernel). Per stage, over the viewport's P pixels:
/// - occlusion: one depth per grid texel (P at full resolution, ⌈W/2⌉ · ⌈H/2⌉ at half);
/// - downsample (half): one per half-resolution texel;
/// - upsample (half): the pixel's depth and its 2 × 2 half-resolution texels: 5 P;
/// - accumulation: one per pixel;
/// - blur: [`blur_pass_reads`] for each axis, with fewer taps over a history.
///
/// The sums are exact: any read counted twice or missed changes them. A radius that
/// reaches neighbours then adds the kernel's reads, at most the slices' 2 · steps per
/// slice per pixel (the upper bound), and more than none.
pub fn texel_reads_match_each_stage(h: &mut Harness) {
    if !in_child(
        COUNT_TEXEL_READS_ENV,
        "texel reads counted",
        "texel_reads::texel_reads_match_each_stage",
    ) {
        return;
    }
    let mut scene = scenes::plane();
    scene.eye = Vec3::new(0.0, 5.0, 0.001);
    let (w, h_px) = (64u64, 36u64);
    let base = MultiLayerSsao {
        radius: 0.001,
        blur: AoBlur::OFF,
        resolution: AoResolution::Full,
        temporal_frames: 0,
        ..MultiLayerSsao::BALANCED
    };
    let camera = h.spawn(
        Shot::new(scene)
            .size(w as u32, h_px as u32)
            .ssao(Some(base.clone())),
    );
    h.step(3);
    let pixels = w * h_px;
    let half = w.div_ceil(2) * h_px.div_ceil(2);
    let radius = u64::from(AoBlur::DEFAULT.radius);
    let blur = blur_pass_reads(w, h_px, radius) + blur_pass_reads(h_px, w, radius);
    // A history of 2 frames of the whole set narrows σ by √(1 / 2) and the taps with it,
    // to ⌈4 / √2⌉ = 3 a side.
    let narrowed_blur = blur_pass_reads(w, h_px, 3) + blur_pass_reads(h_px, w, 3);
    let cases = [
        ("full, no blur", base.clone(), pixels),
        (
            "full, blur",
            MultiLayerSsao {
                blur: AoBlur::DEFAULT,
                ..base.clone()
            },
            pixels + blur,
        ),
        (
            "half, no blur",
            MultiLayerSsao {
                resolution: AoResolution::Half,
                ..base.clone()
            },
            half + half + 5 * pixels,
        ),
        (
            "full, accumulated over 2 frames, blur",
            MultiLayerSsao {
                blur: AoBlur::DEFAULT,
                temporal_frames: 2,
                sample_spread: SampleSpread::Off,
                ..base.clone()
            },
            pixels + pixels + narrowed_blur,
        ),
    ];
    for (what, settings, expected) in cases {
        let counted = counted_reads(h, camera, &settings);
        println!("    {what}: {counted} depth texels read, closed form {expected}");
        assert_eq!(
            counted, expected,
            "{what}: the stages read {counted} depth texels, the closed form says {expected}"
        );
    }
    // A kernel that reaches its neighbours: the centre and, per slice, up to 2 · steps.
    let reaching = MultiLayerSsao {
        radius: 0.5,
        ..base.clone()
    };
    let counted = counted_reads(h, camera, &reaching);
    let slices = u64::from(reaching.directions.div_ceil(2));
    let most = pixels * (1 + slices * 2 * u64::from(reaching.steps));
    println!("    full, radius 0.5: {counted} depth texels read, at most {most}");
    assert!(
        counted > pixels && counted <= most,
        "with a reaching kernel the occlusion read {counted} depth texels, outside ({pixels}, {most}]"
    );
    h.assert_no_render_errors("texel read counting");
}
