//! The AO values themselves, read back from the capture.

use bevy::{camera::ScalingMode, core_pipeline::prepass::NormalPrepass, prelude::*};
use bevy_multilayer_ssao::{AoBlur, MultiLayerSsao, OcclusionEstimator, diagnostics};

use crate::{
    harness::{Frame, Harness, Shot},
    scenes,
};

pub fn assert_finite_unit(frame: &Frame, what: &str) {
    for (i, &ao) in frame.ao().iter().enumerate() {
        assert!(
            ao.is_finite() && (0.0..=1.0).contains(&ao),
            "{what}: AO {ao} at pixel {i} is not finite in [0, 1]"
        );
    }
}

/// AO of the floor points `(0, 0, z)` for each `z`, with the pixel each lands on.
fn floor_profile(frame: &Frame, zs: &[f32], x: f32) -> Vec<(f32, UVec2, f32)> {
    zs.iter()
        .map(|&z| {
            let pixel = frame
                .pixel_of(Vec3::new(x, 0.0, z))
                .unwrap_or_else(|| panic!("floor point z = {z} is off screen"));
            (z, pixel, frame.ao_at(pixel))
        })
        .collect()
}

/// A plane occludes nothing, with every estimator (default preset otherwise; `Horizon`
/// with the HBAO SDK's angle bias and falloff, which its documentation pairs it with:
/// without a bias, texel snapping on a grazing plane lifts samples above the tangent).
pub fn flat_plane_is_unoccluded(h: &mut Harness) {
    for estimator in OcclusionEstimator::ALL {
        let estimator = match estimator {
            OcclusionEstimator::Horizon { .. } => OcclusionEstimator::Horizon {
                angle_bias: std::f32::consts::PI / 18.0,
                falloff: 1.0,
            },
            other => other,
        };
        let name = estimator.name();
        let settings = MultiLayerSsao {
            estimator,
            ..MultiLayerSsao::default()
        };
        let frame = h.render(Shot::new(scenes::plane()).ssao(Some(settings)));
        assert_finite_unit(&frame, &format!("plane, {name}"));
        let (worst, &min) = frame
            .ao()
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .unwrap();
        let at = UVec2::new(worst as u32 % frame.size.x, worst as u32 / frame.size.x);
        assert!(min >= 0.98, "plane, {name}: AO {min} < 0.98 at pixel {at}");
    }
}

/// Floor next to the crease is darker than one radius away, and AO rises with distance.
fn check_corner(frame: &Frame, label: &str) {
    assert_finite_unit(frame, label);
    let radius = MultiLayerSsao::default().radius;
    let zs: Vec<f32> = (0..=12).map(|i| 0.03 + i as f32 * 0.05).collect();
    let profile = floor_profile(frame, &zs, 0.0);
    let crease = profile[0].2;
    let one_radius = frame.ao_at(frame.pixel_of(Vec3::new(0.0, 0.0, radius + 0.03)).unwrap());
    assert!(
        crease < one_radius - 0.15,
        "{label}: crease AO {crease} is not clearly below AO {one_radius} one radius away; profile {profile:?}"
    );
    for pair in profile.windows(2) {
        let ((z0, _, a0), (z1, _, a1)) = (pair[0], pair[1]);
        // Blur and per-pixel noise may wiggle the value by a little; a real dip would not.
        assert!(
            a1 >= a0 - 0.02,
            "{label}: AO falls from {a0} at z = {z0} to {a1} at z = {z1}; profile {profile:?}"
        );
    }
}

pub fn corner_perspective(h: &mut Harness) {
    let frame = h.render(Shot::new(scenes::corner()));
    check_corner(&frame, "perspective corner");
}

/// The corner under an orthographic projection matches the cosine-weighted closed form,
/// which does not depend on the projection: the band of the perspective closed-form tests
/// (`estimators::check_corner_closed_form`), its terms taken along parallel view rays and
/// a pixel footprint that is the same at every depth. A 3-unit view height puts R = 0.5
/// at 60 of the 360 rows, within the band's conditions (at least the 32 steps, under a
/// quarter of the width).
pub fn corner_orthographic(h: &mut Harness) {
    let projection = Projection::Orthographic(OrthographicProjection {
        scaling_mode: ScalingMode::FixedVertical {
            viewport_height: 3.0,
        },
        ..OrthographicProjection::default_3d()
    });
    crate::estimators::check_corner_closed_form_with(
        h,
        bevy_multilayer_ssao::OcclusionEstimator::COSINE_HORIZON,
        projection,
    );
}

pub fn pole_darkens_floor_at_its_foot(h: &mut Harness) {
    let frame = h.render(Shot::new(scenes::pole()));
    assert_finite_unit(&frame, "pole");
    // In front of the pole (toward the camera), 2 cm from its surface, and 1.1 m away.
    let near = frame.ao_at(frame.pixel_of(Vec3::new(0.0, 0.0, 0.12)).unwrap());
    let far = frame.ao_at(frame.pixel_of(Vec3::new(0.0, 0.0, 1.2)).unwrap());
    assert!(
        near < far - 0.1,
        "floor at the pole's foot (AO {near}) is not darker than 1.1 m away (AO {far})"
    );
}

pub fn presets_give_finite_ao_in_unit_range(h: &mut Harness) {
    for (name, preset) in [
        ("default", MultiLayerSsao::default()),
        ("fast", MultiLayerSsao::FAST),
        ("balanced", MultiLayerSsao::BALANCED),
        ("quality", MultiLayerSsao::QUALITY),
    ] {
        let frame = h.render(Shot::new(scenes::showcase()).ssao(Some(preset)));
        assert_finite_unit(&frame, name);
        let min = frame.min_ao();
        assert!(min < 0.9, "{name}: no pixel is occluded (min AO {min})");
    }
}

pub fn builtin_ssao_skipped_and_spans_recorded(h: &mut Harness) {
    h.spawn(Shot::new(scenes::corner()));
    // Diagnostics arrive a few frames after the work they measure.
    h.step(8);
    for span in [diagnostics::OCCLUSION_SPAN, diagnostics::BLUR_SPAN] {
        assert!(h.span_recorded(span), "no diagnostics recorded for {span}");
    }
    assert!(
        !h.span_recorded("ssao"),
        "Bevy's built-in SSAO compute ran for a MultiLayerSsao camera"
    );
}

/// A camera that loses its normal prepass renders without AO and logs one error naming
/// the prepasses, however many frames it renders; with the prepass back and removed once
/// more, one more.
pub fn missing_prepass_logs_one_error(h: &mut Harness) {
    let before = h.logged().len();
    let camera = h.spawn(Shot::new(scenes::corner()));
    h.world_mut().entity_mut(camera).remove::<NormalPrepass>();
    h.step(10);
    let errors = |h: &Harness, since: usize| {
        h.logged()[since..]
            .iter()
            .filter(|(level, message)| {
                *level == bevy::log::Level::ERROR && message.contains("`NormalPrepass`")
            })
            .count()
    };
    let first = errors(h, before);
    assert_eq!(
        first, 1,
        "a camera without the normal prepass logged {first} errors over 10 frames"
    );
    h.world_mut().entity_mut(camera).insert(NormalPrepass);
    h.step(3);
    h.world_mut().entity_mut(camera).remove::<NormalPrepass>();
    h.step(10);
    let again = errors(h, before);
    assert_eq!(
        again, 2,
        "after the prepass was back and removed again the camera logged {again} errors in all, not 2"
    );
}

/// Out-of-range settings warn once per camera and field: a bad radius logs one warning
/// naming it over 10 frames; a second bad field then logs one more, naming only that
/// field.
pub fn out_of_range_fields_warn_once_each(h: &mut Harness) {
    let bad_radius = MultiLayerSsao {
        radius: -1.0,
        ..MultiLayerSsao::default()
    };
    let before = h.logged().len();
    let camera = h.spawn(Shot::new(scenes::corner()).ssao(Some(bad_radius.clone())));
    h.step(10);
    let warnings = |h: &Harness| -> Vec<String> {
        h.logged()[before..]
            .iter()
            .filter(|(level, message)| {
                *level == bevy::log::Level::WARN && message.contains("clamped into range")
            })
            .map(|(_, message)| message.clone())
            .collect()
    };
    let first = warnings(h);
    assert!(
        first.len() == 1 && first[0].contains("`radius`"),
        "a bad radius over 10 frames warned {first:?}"
    );
    h.world_mut().entity_mut(camera).insert(MultiLayerSsao {
        steps: 0,
        ..bad_radius
    });
    h.step(10);
    let both = warnings(h);
    assert!(
        both.len() == 2 && both[1].contains("`steps`") && !both[1].contains("`radius`"),
        "a second bad field warned {:?}",
        &both[1..]
    );
}

/// A camera that stops getting AO (its normal prepass removed) stops writing its `AoCapture`:
/// the capture image, overwritten with NaN after the switch, stays NaN, where a capture
/// still bound to the camera's last AO texture would copy it there every frame.
pub fn capture_stops_when_the_camera_loses_its_ao(h: &mut Harness) {
    let camera = h.spawn(Shot::new(scenes::corner()));
    h.step(3);
    h.settle();
    let before = h.read_ao(camera);
    assert!(
        before.iter().all(|ao| ao.is_finite()),
        "the camera got no AO to begin with"
    );
    h.world_mut().entity_mut(camera).remove::<NormalPrepass>();
    h.step(2);
    h.fill_capture(camera, f32::NAN);
    h.step(1);
    let after = h.read_ao(camera);
    let written = after.iter().filter(|ao| !ao.is_nan()).count();
    assert!(
        written == 0,
        "{written} of {} capture pixels were written after the camera lost its AO",
        after.len()
    );
}

/// `intensity` and `power` act exactly as documented, `AO = (1 − intensity · occlusion)^power`
/// clamped to [0, 1], on the same samples: from the AO at intensity 1 and power 1 (so
/// occlusion = 1 − AO) the others follow in closed form. Blur off, so each pixel goes
/// through one store; the AO format rounds a value v to within half a step (`format_step`
/// · v / 2 ≤ step / 2), and the base AO's rounding reaches the prediction scaled by the
/// formula's slope (the intensity, or 2 · AO for the square): (1 + slope) · step / 2.
pub fn intensity_and_power_follow_their_formula(h: &mut Harness) {
    let step = crate::layers::format_step(h);
    let render = |h: &mut Harness, intensity, power| {
        h.render(Shot::new(scenes::showcase()).ssao(Some(MultiLayerSsao {
            intensity,
            power,
            blur: AoBlur {
                radius: 0,
                ..default()
            },
            resolution: bevy_multilayer_ssao::AoResolution::Full,
            ..MultiLayerSsao::default()
        })))
    };
    let base = render(h, 1.0, 1.0);
    let occluded = base.ao().iter().filter(|ao| **ao < 0.9).count();
    assert!(
        occluded > base.ao().len() / 20,
        "only {occluded} pixels are occluded: the case shows little"
    );
    for (intensity, power, slope) in [(0.5f32, 1.0f32, 0.5f32), (2.0, 1.0, 2.0), (1.0, 2.0, 2.0)] {
        let frame = render(h, intensity, power);
        let worst = frame
            .ao()
            .iter()
            .zip(base.ao())
            .map(|(ao, base)| {
                let expected = (1.0 - intensity * (1.0 - base)).clamp(0.0, 1.0).powf(power);
                (ao - expected).abs()
            })
            .fold(0.0f32, f32::max);
        let bound = (1.0 + slope) * step / 2.0;
        println!(
            "    intensity {intensity}, power {power}: largest error {worst:.2e} (bound {bound:.2e})"
        );
        assert!(
            worst <= bound,
            "intensity {intensity}, power {power}: the AO is {worst} from its formula (bound {bound})"
        );
    }
}

/// Sum of absolute differences between horizontal neighbours: how noisy the AO is.
fn roughness(frame: &Frame) -> f32 {
    let ao = frame.ao();
    let w = frame.size.x as usize;
    ao.chunks_exact(w)
        .flat_map(|row| row.windows(2).map(|p| (p[0] - p[1]).abs()))
        .sum()
}

pub fn blur_smooths_and_can_be_switched_off(h: &mut Harness) {
    let with_blur = |radius| MultiLayerSsao {
        blur: AoBlur {
            radius,
            ..default()
        },
        ..MultiLayerSsao::default()
    };
    let raw = h.render(Shot::new(scenes::showcase()).ssao(Some(with_blur(0))));
    let blurred = h.render(Shot::new(scenes::showcase()).ssao(Some(with_blur(8))));
    assert_finite_unit(&raw, "blur 0");
    assert_finite_unit(&blurred, "blur 8");
    let (raw_r, blurred_r) = (roughness(&raw), roughness(&blurred));
    assert!(
        blurred_r < raw_r * 0.7,
        "the blur did not smooth the AO: neighbour differences {blurred_r} (blur 8) vs {raw_r} (blur 0)"
    );
}

/// `blur.sharpness` stops the blur at depth edges: a tap whose view depth differs from the
/// centre's by the fraction Δz / z weighs exp2(−(Δz / z · sharpness)²). At 1000, a tap 5 %
/// deeper or nearer weighs exp2(−2500), which is 0 in f32, and the separable passes chain
/// at most two such steps, so every blurred pixel is a weighted mean of the raw AO of
/// pixels in its window within about 1 % of its depth: it lies within their range (up to
/// the AO format's step, for the raw values', the intermediate's and the output's
/// rounding: three steps). Without sharpness (0) the blur mixes the pole into the wall
/// behind it and leaves that range (checked: by more than 0.02 somewhere), so the check
/// can tell. Depths come from the layer-0 debug view, whose shade s = 1 / (1 + z / 8R)
/// gives z = 8R (1 / s − 1).
pub fn blur_sharpness_stops_at_depth_edges(h: &mut Harness) {
    let radius = MultiLayerSsao::default().radius;
    let blur = 6i32;
    let render = |h: &mut Harness, blur_radius: u32, blur_sharpness, debug_view| {
        h.render(
            Shot::new(scenes::pole_before_crease())
                .ssao(Some(MultiLayerSsao {
                    blur: AoBlur {
                        radius: blur_radius,
                        sharpness: blur_sharpness,
                    },
                    resolution: bevy_multilayer_ssao::AoResolution::Full,
                    ..MultiLayerSsao::default()
                }))
                .debug_view(debug_view),
        )
    };
    let ao = bevy_multilayer_ssao::AoDebugView::AmbientOcclusion;
    let raw = render(h, 0, 0.0, ao);
    let sharp = render(h, blur as u32, 1000.0, ao);
    let soft = render(h, blur as u32, 0.0, ao);
    let shade = render(h, 0, 0.0, bevy_multilayer_ssao::AoDebugView::DepthLayer(0));
    let step = crate::layers::format_step(h);
    let size = raw.ao_size.as_ivec2();
    let depth: Vec<f32> = shade
        .ao()
        .iter()
        .map(|&s| {
            if s > 0.0 {
                8.0 * radius * (1.0 / s - 1.0)
            } else {
                f32::INFINITY
            }
        })
        .collect();
    let index = |x: i32, y: i32| (y * size.x + x) as usize;
    let (mut sharp_out, mut soft_out) = (0.0f32, 0.0f32);
    for y in 0..size.y {
        for x in 0..size.x {
            let z = depth[index(x, y)];
            if !z.is_finite() {
                continue;
            }
            let (mut low, mut high) = (f32::MAX, f32::MIN);
            for dy in -blur..=blur {
                for dx in -blur..=blur {
                    let (tx, ty) = (x + dx, y + dy);
                    if tx < 0 || ty < 0 || tx >= size.x || ty >= size.y {
                        continue;
                    }
                    let tz = depth[index(tx, ty)];
                    if (tz - z).abs() < 0.05 * z {
                        low = low.min(raw.ao()[index(tx, ty)]);
                        high = high.max(raw.ao()[index(tx, ty)]);
                    }
                }
            }
            let outside = |v: f32| (low - v).max(v - high).max(0.0);
            sharp_out = sharp_out.max(outside(sharp.ao()[index(x, y)]));
            soft_out = soft_out.max(outside(soft.ao()[index(x, y)]));
        }
    }
    println!(
        "    blurred AO outside the range of its own surface's raw AO: sharpness 1000 by {sharp_out:.2e}, sharpness 0 by {soft_out:.3}"
    );
    assert!(
        soft_out > 0.02,
        "without sharpness the blur stays within each surface's range ({soft_out}): the case shows nothing"
    );
    assert!(
        sharp_out <= 3.0 * step,
        "with sharpness 1000 the blur crossed a depth edge: {sharp_out} outside its surface's range"
    );
}

/// Swapping our component for Bevy's SSAO on the same camera hands the AO texture back to
/// Bevy: its compute runs again and its AO reaches the capture.
pub fn switching_to_builtin_ssao_on_the_same_camera(h: &mut Harness) {
    use bevy::pbr::ScreenSpaceAmbientOcclusion;

    let camera = h.spawn(Shot::new(scenes::showcase()));
    h.step(3);
    let ours = h.read_back(camera);
    h.world_mut()
        .entity_mut(camera)
        .remove::<MultiLayerSsao>()
        .insert(ScreenSpaceAmbientOcclusion::default());
    h.step(8);
    let builtin = h.read_back(camera);
    assert_finite_unit(&builtin, "Bevy's SSAO");
    let min = builtin.min_ao();
    assert!(
        min < 0.9,
        "Bevy's SSAO produced no occlusion after the switch (min {min})"
    );
    let mean_diff = ours
        .ao()
        .iter()
        .zip(builtin.ao())
        .map(|(a, b)| (a - b).abs())
        .sum::<f32>()
        / ours.ao().len() as f32;
    assert!(
        mean_diff > 0.005,
        "the capture still shows our AO after the switch"
    );
    assert!(
        h.span_recorded("ssao"),
        "Bevy's SSAO compute did not run after the switch"
    );
}

/// With `max_footprint`, no sample is taken farther than the clamp: the sample reach
/// debug view writes each pixel's farthest sample distance (/ width) into the capture.
pub fn footprint_clamp_bounds_the_sample_reach(h: &mut Harness) {
    use bevy_multilayer_ssao::AoDebugView;
    // A kernel of 2 world units spans most of the 160-pixel-wide view of the corner.
    let reach = |h: &mut Harness, max_footprint| {
        let settings = MultiLayerSsao {
            radius: 2.0,
            max_footprint,
            resolution: bevy_multilayer_ssao::AoResolution::Full,
            ..MultiLayerSsao::default()
        };
        let frame = h.render(
            Shot::new(scenes::corner())
                .ssao(Some(settings))
                .debug_view(AoDebugView::SampleReach),
        );
        assert_finite_unit(&frame, "sample reach");
        frame.ao().iter().copied().fold(0.0, f32::max)
    };
    let width = 160.0;
    let unclamped = reach(h, None);
    assert!(
        unclamped > 0.3,
        "unclamped, the farthest sample is only {unclamped} of the width away"
    );
    for clamp in [0.1, 0.05] {
        let farthest = reach(h, Some(clamp));
        // Samples snap to texel centres, up to 0.71 px from the unsnapped offset; the
        // R16Float value carries another 0.05 %.
        assert!(
            farthest <= clamp + 0.75 / width + 1e-3,
            "max_footprint {clamp}: a sample was taken {farthest} of the width away"
        );
        assert!(
            farthest > clamp - 2.0 / width,
            "max_footprint {clamp}: the farthest sample is only {farthest} of the width away"
        );
    }
    assert_eq!(reach(h, Some(0.0)), 0.0, "max_footprint 0 took a sample");
}

/// A kernel just wider than the clamp (17 px against 16 px, 8 steps): the SDK's step
/// rule leaves 8 steps of 17/9 px, whose jittered offsets reach 17 · (8 + jitter) / 9 px,
/// past the clamp for jitter > 0.47. No sample may land there.
pub fn footprint_clamp_holds_for_a_kernel_just_wider_than_it(h: &mut Harness) {
    use bevy_multilayer_ssao::{AoDebugView, AoResolution};
    let (width, height) = (160u32, 90u32);
    // Orthographic, 9 units tall: 10 px per world unit at every depth, so R = 1.7 spans
    // 17 px on every pixel.
    let viewport_height = 9.0;
    let radius = 17.0 * viewport_height / height as f32;
    let clamp_px = 16.0;
    let settings = MultiLayerSsao {
        radius,
        steps: 8,
        max_footprint: Some(clamp_px / width as f32),
        resolution: AoResolution::Full,
        ..MultiLayerSsao::default()
    };
    let projection = Projection::Orthographic(OrthographicProjection {
        scaling_mode: ScalingMode::FixedVertical { viewport_height },
        ..OrthographicProjection::default_3d()
    });
    let frame = h.render(
        Shot::new(scenes::plane())
            .size(width, height)
            .projection(projection)
            .ssao(Some(settings))
            .debug_view(AoDebugView::SampleReach),
    );
    assert_finite_unit(&frame, "sample reach");
    let farthest_px = frame.ao().iter().copied().fold(0.0, f32::max) * width as f32;
    // The reach is stored as R16Float: at 0.1 of the width its rounding is at most half
    // an ulp, 2⁻¹⁵ ≈ 3.1e-5 of the width, 0.005 px here.
    let rounding_px = 0.005;
    assert!(
        farthest_px <= clamp_px + rounding_px,
        "a sample was taken {farthest_px} px away, past the {clamp_px} px clamp"
    );
    // Samples spread over the clamped radius: the farthest of 8 steps of 16/9 px, snapped
    // to a texel centre, lies within 16/9 + 0.71 px of the clamp.
    assert!(
        farthest_px > clamp_px - 16.0 / 9.0 - 0.71,
        "the farthest sample is only {farthest_px} px away: the kernel did not reach the clamp"
    );
}
