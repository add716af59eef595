//! Our AO against the ray-traced reference, and the trade-off tool end to end.

use std::process::Command;

use bevy::prelude::*;
use bevy_multilayer_ssao::{
    AoBlur, MultiLayerSsao,
    reference::{
        Estimator, Reference, ReferenceSettings, ReferenceView, Tracer, metrics, scene_geometry,
    },
};

use crate::{
    harness::{Frame, Harness, Shot},
    scenes,
};

/// The frame of each of `settings`, rendered as `shot` makes it, and the reference traced
/// with `reference` for the first camera: every shot must show the same scene from the
/// same camera.
pub fn render_frames_with_reference(
    h: &mut Harness,
    shot: impl Fn(&MultiLayerSsao) -> Shot,
    settings: &[MultiLayerSsao],
    reference: ReferenceSettings,
) -> (Vec<Frame>, Reference) {
    let mut frames = Vec::new();
    let mut traced = None;
    for settings in settings {
        let shot = shot(settings);
        let name = shot.scene.name;
        let camera = h.spawn(shot);
        h.step(3);
        frames.push(h.read_back(camera));
        h.assert_no_render_errors(name);
        if traced.is_none() {
            traced = Some(trace_camera(h, camera, &reference));
        }
    }
    (frames, traced.expect("no settings to compare"))
}

/// The reference AO of what `camera` sees, traced with `reference`.
pub fn trace_camera(h: &mut Harness, camera: Entity, reference: &ReferenceSettings) -> Reference {
    let world = h.world_mut();
    let view = ReferenceView::from_camera(
        world.get::<Camera>(camera).unwrap(),
        world.get::<GlobalTransform>(camera).unwrap(),
    )
    .unwrap();
    let geometry = scene_geometry(world);
    Tracer::from_geometry(&geometry).render(&view, reference, false)
}

/// The cosine-weighted reference AO of what `camera` sees with `radius`, at 128 rays per
/// pixel (σ ≤ 0.044 per pixel), what the cases comparing one camera's images use.
pub fn cosine_reference(h: &mut Harness, camera: Entity, radius: f32) -> Reference {
    trace_camera(
        h,
        camera,
        &ReferenceSettings {
            radius,
            samples: 128,
            estimator: Estimator::Cosine,
        },
    )
}

/// The AO of each of `settings` on `scene`, and the reference of the integral their
/// estimator discretises (the HBAO definition for `Horizon`, else cosine-weighted AO; 128
/// rays per pixel) with the default radius.
pub fn render_with_reference(
    h: &mut Harness,
    scene: scenes::Scene,
    settings: &[MultiLayerSsao],
) -> (Vec<Vec<f32>>, Reference) {
    let estimator = reference_estimator(&settings[0]);
    assert!(
        settings.iter().all(|s| reference_estimator(s) == estimator),
        "settings compared with one reference must estimate the same integral"
    );
    let (frames, reference) = render_frames_with_reference(
        h,
        |settings| Shot::new(scene.clone()).ssao(Some(settings.clone())),
        settings,
        ReferenceSettings {
            radius: MultiLayerSsao::default().radius,
            samples: 128,
            estimator,
        },
    );
    (frames.iter().map(|f| f.ao().to_vec()).collect(), reference)
}

/// The reference integral an occlusion estimator discretises.
fn reference_estimator(settings: &MultiLayerSsao) -> Estimator {
    match settings.estimator {
        bevy_multilayer_ssao::OcclusionEstimator::Horizon { .. } => Estimator::Hbao,
        _ => Estimator::Cosine,
    }
}

/// Largest per-pixel standard error of a reference AO: each pixel averages `samples`
/// values in [0, 1], whose standard deviation is at most 1/2 (the R2 sequence only lowers
/// it).
fn reference_noise(reference: &Reference) -> f32 {
    0.5 / (reference.settings.samples as f32).sqrt()
}

/// Each preset's RMSE against the reference (one trace for all three), that of no AO,
/// and the reference's noise bound.
fn preset_rmses(h: &mut Harness, scene: scenes::Scene) -> (Vec<(&'static str, f32)>, f32, f32) {
    let presets = [
        ("fast", MultiLayerSsao::FAST),
        ("balanced", MultiLayerSsao::BALANCED),
        ("quality", MultiLayerSsao::QUALITY),
    ];
    let settings: Vec<MultiLayerSsao> = presets.iter().map(|(_, s)| s.clone()).collect();
    let (frames, reference) = render_with_reference(h, scene, &settings);
    let bands = metrics::Bands::new(&reference);
    let no_ao = vec![1.0; reference.ao.len()];
    let rmses = presets
        .iter()
        .zip(&frames)
        .map(|((name, _), frame)| (*name, metrics::compare(frame, &reference, &bands).rmse))
        .collect();
    (
        rmses,
        metrics::compare(&no_ao, &reference, &bands).rmse,
        reference_noise(&reference),
    )
}

/// How much lower `b`'s mean squared error against `reference` is than `a`'s over the
/// pixels of `mask`, and the standard error of that difference from the reference's own
/// noise. The reference's per-pixel noise (σ ≤ 0.5 / √samples, a Bernoulli mean) enters
/// MSE(a) − MSE(b) only through −2 (a − b) · noise, so over the band's N pixels its
/// standard error is 2σ · rms(a − b) / √N: two images compared with one reference differ
/// measurably where the difference exceeds four of it.
pub fn mse_difference(a: &[f32], b: &[f32], reference: &Reference, mask: &[bool]) -> (f32, f32) {
    let band: Vec<usize> = (0..mask.len()).filter(|&i| mask[i]).collect();
    assert!(!band.is_empty(), "an empty band");
    let n = band.len() as f32;
    let mse = |x: &[f32]| {
        band.iter()
            .map(|&i| (x[i] - reference.ao[i]).powi(2))
            .sum::<f32>()
            / n
    };
    let rms_ab = (band.iter().map(|&i| (a[i] - b[i]).powi(2)).sum::<f32>() / n).sqrt();
    let sigma = 0.5 / (reference.settings.samples as f32).sqrt();
    (mse(a) - mse(b), 2.0 * sigma * rms_ab / n.sqrt())
}

/// More directions and steps bring the AO measurably closer to the reference: on
/// `still_life`, without the blur and at full resolution (so each pixel's noise stays),
/// 8 directions of 16 steps have an MSE more than four standard errors
/// ([`mse_difference`]) below 2 directions of 4 steps', for every estimator: the noise of
/// a pixel's estimate falls with its sample count, and the estimators' sampling bias
/// (missed thin occluders between steps) with the step count.
pub fn more_samples_converge_toward_the_reference(h: &mut Harness) {
    for estimator in bevy_multilayer_ssao::OcclusionEstimator::ALL {
        let with = |directions, steps| MultiLayerSsao {
            directions,
            steps,
            estimator,
            blur: AoBlur {
                radius: 0,
                ..default()
            },
            resolution: bevy_multilayer_ssao::AoResolution::Full,
            ..MultiLayerSsao::default()
        };
        let (frames, reference) =
            render_with_reference(h, scenes::still_life(), &[with(2, 4), with(8, 16)]);
        let geometry = metrics::Bands::new(&reference).geometry;
        let (gain, standard_error) = mse_difference(&frames[0], &frames[1], &reference, &geometry);
        println!(
            "    {}: MSE of 2 × 4 minus 8 × 16 samples {gain:.6} (standard error {standard_error:.6})",
            estimator.name()
        );
        assert!(
            gain > 4.0 * standard_error,
            "{}: 8 × 16 samples are not measurably closer to the reference than 2 × 4 ({gain}, standard error {standard_error})",
            estimator.name()
        );
    }
}

/// On thin, high-frequency geometry, dual resolution keeps full resolution's accuracy and
/// half resolution loses it, each judged by [`mse_difference`] against one reference:
/// Half's MSE is measurably above Full's (by more than four standard errors), and Dual's
/// excess over Full, with four standard errors added, is under a tenth of Half's: the
/// refinement measurably recovers at least 90 % of what half resolution loses (pixels
/// whose AO varies by less than the threshold keep Half's value, so it recovers not all).
pub fn dual_keeps_full_accuracy_on_grass(h: &mut Harness) {
    use bevy_multilayer_ssao::AoResolution;
    // HBAO with the SDK's bias and falloff, against its own reference: there the grass's
    // thin blades show in Full and are lost in Half. (The default cosine horizon's error
    // on grass is dominated by what no resolution fixes, so Half costs it nothing there,
    // and the comparison would not show whether Dual keeps Full's detail.)
    let with = |resolution| MultiLayerSsao {
        resolution,
        estimator: bevy_multilayer_ssao::OcclusionEstimator::Horizon {
            angle_bias: std::f32::consts::PI / 18.0,
            falloff: 1.0,
        },
        ..MultiLayerSsao::default()
    };
    let (frames, reference) = render_with_reference(
        h,
        scenes::grass(),
        &[
            with(AoResolution::Full),
            with(AoResolution::Half),
            with(AoResolution::DUAL),
        ],
    );
    let geometry = metrics::Bands::new(&reference).geometry;
    let (full, half, dual) = (&frames[0], &frames[1], &frames[2]);
    let (half_loses, half_error) = mse_difference(half, full, &reference, &geometry);
    let (dual_loses, dual_error) = mse_difference(dual, full, &reference, &geometry);
    println!(
        "    grass MSE above Full's: half {half_loses:.6} (standard error {half_error:.6}), dual 0.1 {dual_loses:.6} ({dual_error:.6})"
    );
    assert!(
        half_loses > 4.0 * half_error,
        "grass: Half's MSE is not measurably above Full's ({half_loses} against a standard error of {half_error}): the case shows nothing"
    );
    assert!(
        dual_loses + 4.0 * dual_error <= 0.1 * half_loses,
        "grass: Dual's MSE exceeds Full's by {dual_loses} (standard error {dual_error}), not measurably under a tenth of Half's excess {half_loses}"
    );
}

/// Checks an RMSE against a reference whose per-pixel noise is at most `noise`.
///
/// An RMSE against a noisy reference is about sqrt(e² + noise²), e being the error
/// against the exact integral. We ask our AO to be at least as accurate as the reference
/// itself, e ≤ noise, so the measured RMSE stays within √2 · noise (0.0625 at 128 rays).
/// The bound depends on the sample count alone, not on the scene or the GPU.
fn check_rmse(name: &str, rmse: f32, no_ao: f32, noise: f32) {
    let bound = core::f32::consts::SQRT_2 * noise;
    println!("    {name}: RMSE {rmse:.4}, bound {bound:.4} (no AO: {no_ao:.4})");
    assert!(rmse <= bound, "{name}: RMSE {rmse} above {bound}");
    assert!(
        rmse < 0.5 * no_ao,
        "{name}: RMSE {rmse} is not well below no AO's {no_ao}"
    );
}

/// Every preset on the corner is within [`check_rmse`]'s bound of the reference.
pub fn presets_close_to_reference_on_corner(h: &mut Harness) {
    let (rmses, no_ao, noise) = preset_rmses(h, scenes::corner());
    for (name, rmse) in rmses {
        check_rmse(&format!("corner, {name}"), rmse, no_ao, noise);
    }
}

/// W(r) = 1 − r²/R² with r in units of R, 0 beyond R.
fn falloff(r: f64) -> f64 {
    (1.0 - r * r).max(0.0)
}

/// The HBAO definition's AO (uniform solid angle, falloff W) of a floor point a·R from an
/// infinite wall: the component x of a uniform direction toward the wall is uniform on
/// [−1, 1] and the ray hits at a·R / x, so AO = 1 − ½ ∫ₐ¹ W(a / x) dx = 1 − (1 − a)² / 2
/// (`corner_closed_form` in `src/reference`). `loss(r)` replaces W(r) to bound how much
/// occlusion the shader's discretisation drops.
fn corner_occlusion(a: f64, loss: impl Fn(f64) -> f64) -> f64 {
    const N: usize = 2000;
    let dx = (1.0 - a) / N as f64;
    (0..N)
        .map(|i| loss(a / (a + (i as f64 + 0.5) * dx)) * dx / 2.0)
        .sum()
}

/// HBAO on the 90° corner, against the closed form of the integral it
/// discretises, on the floor rows nearest a = 0.25, 0.5 and 0.9 (distance from the wall
/// in R), each compared at its own a.
///
/// The continuous HBAO integral equals the closed form here: every surface within R is
/// visible, and in each slice the wall rises from the crease, so the occluded elevations
/// are one interval from the tangent up to the horizon. The shader departs from it in
/// ways that can only brighten, bounded below; two-sided terms are the blur's curvature
/// and the sampling noise.
pub fn horizon_matches_the_corner_closed_form(h: &mut Harness) {
    // The seed's HBAO: the default preset's samples with the HBAO SDK's angle bias and
    // falloff.
    let settings = MultiLayerSsao {
        estimator: bevy_multilayer_ssao::OcclusionEstimator::Horizon {
            angle_bias: std::f32::consts::PI / 18.0,
            falloff: 1.0,
        },
        ..MultiLayerSsao::default()
    };
    let bevy_multilayer_ssao::OcclusionEstimator::Horizon { angle_bias, .. } = settings.estimator
    else {
        unreachable!("the settings above use the horizon estimator")
    };
    let (radius, bias) = (settings.radius, angle_bias as f64);
    // 640×360: R covers about 60 pixels across and 30 rows of floor.
    let (width, height) = (640, 360);
    let scene = scenes::corner();
    let (eye, look_at) = (scene.eye, scene.target);
    let frame = h.render(
        Shot::new(scene)
            .size(width, height)
            .ssao(Some(settings.clone())),
    );
    let floor_at_row = |x: f32, y: u32| {
        let ray = frame.viewport_ray(Vec2::new(x, y as f32 + 0.5));
        let t = -ray.origin.y / ray.direction.y;
        ray.origin + *ray.direction * t
    };
    for a in [0.25f32, 0.5, 0.9] {
        let target = Vec3::new(0.0, 0.0, a * radius);
        let row = frame.pixel_of(target).expect("floor point off screen").y;
        let centre = floor_at_row(width as f32 / 2.0, row);
        let a_row = (centre.z / radius) as f64;
        // The kernel of a pixel spans R_px on screen; keep it on screen and the pixels
        // within the middle half of the width.
        let p0 = frame.project(centre).unwrap();
        let r_px = (frame.project(centre + Vec3::X * radius).unwrap() - p0).length();
        let columns = (width / 4)..(3 * width / 4);
        assert!(r_px < (width / 4) as f32, "the kernel reaches off screen");
        // A camera without roll sees a row of constant floor z.
        let edge = floor_at_row(columns.start as f32 + 0.5, row);
        assert!(
            (edge.z - centre.z).abs() < 1e-4 * radius,
            "row is not at one a"
        );

        // The angle bias: a sample counts only where it rises above the tangent plane by
        // the bias b (and each slice's horizon starts b above its tangent, a subset of the
        // same directions), so the occlusion lost is at most that of the band of
        // elevations [0, b] above the floor. Directions at azimuth φ from the wall's
        // normal reach it within R for |φ| < acos a, at a·R / cos φ (farther within the
        // band), and the band holds sin b of each azimuth's solid angle:
        //     lost ≤ sin b / 2π ∫ (1 − a² / cos² φ) dφ = sin b · (acos a − a√(1 − a²)) / π.
        let bias_loss = bias.sin() * (a_row.acos() - a_row * (1.0 - a_row * a_row).sqrt())
            / std::f64::consts::PI;

        // Discretisation. Along a slice the wall's samples rise in elevation and distance
        // together, so each rise of the horizon is weighted by W at its upper end: W(r)
        // of every occluded direction is replaced by W of the next sample beyond it. With
        // 8 steps of R_px / 9 (the SDK rule) and the per-pixel jitter, averaged over the
        // row, the next sample lies u · step farther on screen, u uniform in [0, 1), plus
        // up to 1.5 √2 px of snapping (to the top-left pixel of a half-resolution texel).
        // A screen length s at a wall point at distance D from the eye, seen at ψ from
        // its normal, is at most s · D / (f cos ψ) on the wall; with R_px = R · f / z (z
        // the row's view depth), in units of R that is s / R_px · (D / z) / cos ψ. The
        // farthest sample lies 8/9 R_px − 1.5 √2 px or more away on screen, so at least
        // that times cos θ (θ: the pixel's angle off the optical axis) in the world.
        // Beyond it, everything may be lost.
        let z = (centre - eye).dot((look_at - eye).normalize()) as f64;
        let wall_corner = Vec3::new(edge.x.abs() + radius, 0.0, 0.0);
        let distance = ((edge - eye).length() + radius) as f64;
        let cos_psi = ((eye.z - wall_corner.z) / (wall_corner - eye).length()) as f64;
        let cos_theta = z / (edge - eye).length() as f64;
        let per_px = (distance / z) / cos_psi / r_px as f64;
        let step = r_px as f64 / 9.0 * per_px;
        let snap_px = 1.5 * std::f64::consts::SQRT_2;
        let snap = snap_px * per_px;
        let reach = (8.0 / 9.0 - snap_px / r_px as f64) * cos_theta;
        let discretisation_loss = corner_occlusion(a_row, |r| {
            if r >= reach {
                return falloff(r);
            }
            const U: usize = 64;
            (0..U)
                .map(|i| falloff(r) - falloff(r + (i as f64 + 0.5) / U as f64 * step + snap))
                .sum::<f64>()
                / U as f64
        });

        // The vertical blur and the 2×2 upsampling mix rows at other a: a symmetric mix of
        // variance v rows² moves a profile of curvature |f''| ≤ 1 (per a²) by at most
        // ½ v da², da being a's change per row. v is at most that of the blur's spatial
        // weights exp2(−r² / 2σ²), σ = (radius + 1) / 2 (its depth weights fall with
        // distance), plus 1 for linear interpolation between texels 2 rows apart.
        let sigma = (settings.blur.radius as f64 + 1.0) / 2.0;
        let taps = -(settings.blur.radius as i32)..=settings.blur.radius as i32;
        let weights: Vec<(f64, f64)> = taps
            .map(|r| (r as f64, (-(r * r) as f64 / (2.0 * sigma * sigma)).exp2()))
            .collect();
        let blur_variance = weights.iter().map(|(r, w)| w * r * r).sum::<f64>()
            / weights.iter().map(|(_, w)| w).sum::<f64>();
        let next = floor_at_row(width as f32 / 2.0, row + 1);
        let da = ((centre.z - next.z) / radius).abs() as f64;
        let mixing = 0.5 * (blur_variance + 1.0) * da * da;

        // Noise: rotation and jitter differ per pixel (and snapping moves samples off
        // their slice to either side, which the rotation averages out); the blur and
        // upsampling correlate neighbours over less than 16 columns, so 16-column blocks
        // are independent samples of the row's mean. Four standard errors.
        let (mean, noise) = crate::estimators::row_mean_and_noise(&frame, row, &columns);

        let exact = 1.0 - (1.0 - a_row).powi(2) / 2.0;
        let low = exact - mixing - noise;
        let high = exact + bias_loss + discretisation_loss + mixing + noise;
        println!(
            "    a = {a_row:.3}: GPU {mean:.4}, closed form {exact:.4}, band [{low:.4}, {high:.4}] \
             (bias {bias_loss:.4}, steps {discretisation_loss:.4}, mixing {mixing:.4}, noise {noise:.4})"
        );
        assert!(
            (low..=high).contains(&mean),
            "corner floor at a = {a_row:.3}: GPU AO {mean:.4} outside [{low:.4}, {high:.4}] \
             around the closed form {exact:.4}"
        );
    }
}

/// Every preset on the still life is within [`check_rmse`]'s bound of the reference.
pub fn presets_close_to_reference_on_still_life(h: &mut Harness) {
    let (rmses, no_ao, noise) = preset_rmses(h, scenes::still_life());
    for (name, rmse) in rmses {
        check_rmse(&format!("still_life, {name}"), rmse, no_ao, noise);
    }
}

/// Splits one CSV line, honouring double quotes.
fn csv_fields(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut quoted = false;
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => fields.push(String::new()),
            c => fields.last_mut().unwrap().push(c),
        }
    }
    fields
}

/// Runs the trade-off example on one small scene and two configurations and checks the CSV.
pub fn tradeoff_tool_writes_the_csv(_h: &mut Harness) {
    // `cargo test` builds the examples next to the test binaries' `deps` directory.
    let exe = std::env::current_exe().unwrap();
    let examples = exe.parent().unwrap().parent().unwrap().join("examples");
    let tool = examples.join(format!("tradeoff{}", std::env::consts::EXE_SUFFIX));
    assert!(
        tool.exists(),
        "{} is missing: build the examples first",
        tool.display()
    );
    let out = std::env::temp_dir().join(format!("mlssao-tradeoff-{}", std::process::id()));
    let status = Command::new(&tool)
        .args([
            "--scene",
            "corner",
            "--size",
            "64x36",
            "--spp",
            "16",
            "--configs",
            "fast,l1_auto,bevy_low",
        ])
        .arg("--out")
        .arg(&out)
        .status()
        .expect("the trade-off tool did not start");
    assert!(status.success(), "the trade-off tool failed: {status}");
    let csv = std::fs::read_to_string(out.join("tradeoff.csv")).expect("no tradeoff.csv");
    let mut lines = csv.lines();
    let header = csv_fields(lines.next().unwrap());
    let expected = "scene,config,method,layers,resolution,threshold,footprint,border,directions,steps,radius,width,height,gpu_ms,rmse,bias,ssim,p95,rmse_halo,rmse_border,rmse_hidden,refined_fraction,estimator,device,ao_estimator,capture_ms,prepass_ms,fetches_per_pixel,budget_ms,budget_rung,budget_own_ms";
    assert_eq!(header, csv_fields(expected));
    let rows: Vec<Vec<String>> = lines.map(csv_fields).collect();
    // Three configurations, each against both estimators.
    assert_eq!(rows.len(), 6, "{csv}");
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for row in &rows {
        assert_eq!(row.len(), header.len(), "{row:?}");
        assert_eq!(row[column("scene")], "corner");
        assert!(["mlssao", "bevy_ssao"].contains(&row[column("method")].as_str()));
        assert!(["cosine", "hbao"].contains(&row[column("estimator")].as_str()));
        assert!(!row[column("device")].is_empty());
        let rmse: f32 = row[column("rmse")].parse().unwrap();
        assert!(rmse.is_finite() && (0.0..=1.0).contains(&rmse), "{row:?}");
        assert_eq!(row[column("width")], "64");
        // The layers' capture is timed where it ran (a border captures one layer), and
        // Bevy's depth prepass in the same frames wherever the GPU has timestamps.
        let capture = &row[column("capture_ms")];
        if row[column("config")] == "l1_auto" {
            let ms: f64 = capture.parse().expect("l1_auto has no capture time");
            assert!(ms > 0.0, "{row:?}");
        } else {
            assert!(capture.is_empty(), "{row:?}");
        }
        if !row[column("gpu_ms")].is_empty() {
            let ms: f64 = row[column("prepass_ms")].parse().expect("no prepass time");
            assert!(ms > 0.0, "{row:?}");
        }
        // Our stages read each pixel's own depth at least once (the occlusion at full
        // resolution, the upsample at half), so a count comes back above 1 per pixel;
        // Bevy's SSAO is not counted.
        let fetches = &row[column("fetches_per_pixel")];
        if row[column("method")] == "mlssao" {
            let n: f64 = fetches.parse().expect("no texel read count");
            assert!(n.is_finite() && n > 1.0, "{row:?}");
        } else {
            assert!(fetches.is_empty(), "{row:?}");
        }
    }
    for file in [
        "report.md",
        "pareto.png",
        "corner/strip.png",
        "corner/ao_fast.png",
        "corner/reference_cosine.png",
        "corner/sky.png",
    ] {
        assert!(out.join(file).exists(), "{file} was not written");
    }
    let _ = std::fs::remove_dir_all(out);
}

/// Khronos' Flight Helmet (CC0), committed in `assets/` (see `assets/README.md`).
const FLIGHT_HELMET: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/FlightHelmet/FlightHelmet.gltf"
);

/// The first test on content we did not build: the Flight Helmet, loaded from its glTF
/// file with its PNG textures and framed as the trade-off tool frames it (the radius 5 %
/// of its bounds' diagonal), at 160×90. Against the reference of the cosine-weighted
/// integral (128 rays a pixel), judged by [`mse_difference`] (a difference is measurable
/// beyond four standard errors of the reference's own noise): the default preset's MSE
/// is measurably below that of no AO, and below that of Bevy's SSAO at its High preset,
/// the comparison README.md's figures make.
pub fn flight_helmet_against_the_reference(h: &mut Harness) {
    use bevy::pbr::{ScreenSpaceAmbientOcclusion, ScreenSpaceAmbientOcclusionQualityLevel};

    let (scene, diagonal) = h.spawn_gltf(FLIGHT_HELMET, "flight_helmet");
    let settings = MultiLayerSsao {
        radius: 0.05 * diagonal,
        ..MultiLayerSsao::default()
    };
    let shot = Shot::new(scene).ssao(Some(settings.clone()));
    let target = h.new_target(shot.size);
    let camera = h.spawn_camera(&shot, target);
    h.step(3);
    h.settle();
    let ours = h.read_back(camera);
    h.assert_no_render_errors("flight_helmet");
    h.world_mut()
        .entity_mut(camera)
        .remove::<MultiLayerSsao>()
        .insert(ScreenSpaceAmbientOcclusion {
            quality_level: ScreenSpaceAmbientOcclusionQualityLevel::High,
            ..default()
        });
    h.step(8);
    let bevy = h.read_back(camera);
    h.assert_no_render_errors("flight_helmet, Bevy's SSAO");
    let reference = cosine_reference(h, camera, settings.radius);
    let geometry: Vec<bool> = (0..reference.ao.len())
        .map(|i| !reference.is_sky(i))
        .collect();
    assert!(
        geometry.iter().filter(|&&g| g).count() > reference.ao.len() / 10,
        "the framed helmet covers under a tenth of the image"
    );
    let no_ao = vec![1.0; reference.ao.len()];
    let (over_none, none_error) = mse_difference(&no_ao, ours.ao(), &reference, &geometry);
    let (over_bevy, bevy_error) = mse_difference(bevy.ao(), ours.ao(), &reference, &geometry);
    let bands = metrics::Bands::new(&reference);
    let rmse = |ao: &[f32]| metrics::compare(ao, &reference, &bands).rmse;
    println!(
        "    flight_helmet: RMSE ours {:.4}, Bevy's SSAO High {:.4}, no AO {:.4}; MSE below no AO by {over_none:.5} (SE {none_error:.5}), below Bevy's by {over_bevy:.5} (SE {bevy_error:.5})",
        rmse(ours.ao()),
        rmse(bevy.ao()),
        rmse(&no_ao)
    );
    assert!(
        over_none > 4.0 * none_error,
        "flight_helmet: our AO is not measurably closer to the reference than no AO"
    );
    assert!(
        over_bevy > 4.0 * bevy_error,
        "flight_helmet: our AO is not measurably closer to the reference than Bevy's SSAO High"
    );
}
