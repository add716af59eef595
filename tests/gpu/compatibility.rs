//! The configurations of a Bevy game: MSAA, the deferred renderer, Bevy's TAA, and the
//! limits of WebGPU and WebGL2 (each in a child process whose device is constrained to
//! them, see [`constrained_limits`]).

use bevy::{
    anti_alias::taa::TemporalAntiAliasing,
    core_pipeline::prepass::DeferredPrepass,
    prelude::*,
    render::{settings::WgpuLimits, view::Msaa},
};
use bevy_multilayer_ssao::{AoBlur, MultiLayerSsao, reference::{Estimator, ReferenceSettings}};

use crate::{
    harness::{Frame, Harness, Shot},
    layers::in_child,
    reference::{mse_difference, trace_camera},
    scenes,
};

/// Set in the child whose device has WebGPU's default limits (`Limits::default()`).
const WEBGPU_ENV: &str = "MLSSAO_TEST_WEBGPU_LIMITS";
/// Set in the child whose device has WebGPU's default limits but 5 storage textures per
/// shader stage, the one limit above WebGPU's defaults that the plugin needs.
const WEBGPU_WITH_5_ENV: &str = "MLSSAO_TEST_WEBGPU_5_STORAGE_TEXTURES";
/// Set in the child whose device has WebGL2's limits (`Limits::downlevel_webgl2_defaults()`).
const WEBGL2_ENV: &str = "MLSSAO_TEST_WEBGL2_LIMITS";

/// The limits of the device [`Harness::new`] creates: a platform's, in the children these
/// cases start, else none (the adapter's own).
pub fn constrained_limits() -> Option<WgpuLimits> {
    let set = |env| std::env::var_os(env).is_some();
    if set(WEBGPU_ENV) {
        Some(WgpuLimits::default())
    } else if set(WEBGPU_WITH_5_ENV) {
        Some(WgpuLimits {
            max_storage_textures_per_shader_stage: 5,
            ..WgpuLimits::default()
        })
    } else if set(WEBGL2_ENV) {
        Some(WgpuLimits::downlevel_webgl2_defaults())
    } else {
        None
    }
}

/// Half-precision rounding of two AO values in [0, 1] (the AO texture is `R16Float`, whose
/// spacing below 1 is at most 2⁻¹¹), with a factor 2 for the two images compared.
const ROUNDING: f32 = 2.0 / 2048.0;

/// The smallest and largest AO of the 3×3 neighbourhood of each pixel.
fn neighbourhood_range(ao: &[f32], size: UVec2) -> Vec<(f32, f32)> {
    let (w, h) = (size.x as i32, size.y as i32);
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let mut range = (f32::MAX, f32::MIN);
            for (dx, dy) in (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| (dx, dy))) {
                let (nx, ny) = (x + dx, y + dy);
                if (0..w).contains(&nx) && (0..h).contains(&ny) {
                    let a = ao[(ny * w + nx) as usize];
                    range = (range.0.min(a), range.1.max(a));
                }
            }
            range
        })
        .collect()
}

/// Pixels next to a silhouette: a pixel of the 3×3 neighbourhood (itself included) whose
/// reference view depth differs from this one's by more than 5 %, or that sees the sky.
/// The reference's depth comes from the ray tracer, not from the code under test.
fn silhouettes(view_depth: &[f32], size: UVec2) -> Vec<bool> {
    let (w, h) = (size.x as i32, size.y as i32);
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let d = view_depth[(y * w + x) as usize];
            (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| (dx, dy))).any(|(dx, dy)| {
                let (nx, ny) = (x + dx, y + dy);
                if !(0..w).contains(&nx) || !(0..h).contains(&ny) {
                    return false;
                }
                let n = view_depth[(ny * w + nx) as usize];
                d <= 0.0 || n <= 0.0 || (n - d).abs() > 0.05 * d.min(n)
            })
        })
        .collect()
}

/// Checks `msaa`'s AO against `off`'s, the same shot without MSAA, and returns the number
/// of silhouette pixels. Under MSAA the AO is computed from each pixel's nearest sample.
/// Inside a surface that sample lies on the pixel's own surface, within 0.4 px of its
/// centre (the standard 4× pattern's farthest sample; 2× and 8× are closer), and on a
/// plane it is the same sample at every pixel: the depth image is the plane's, shifted by
/// under a pixel. A shift by less than a pixel changes a smooth image by less than the
/// step to a neighbour, so each pixel's AO lies within its 3×3 neighbourhood's range of
/// the AO without MSAA, up to [`ROUNDING`]. At a silhouette the nearest sample is the
/// foreground's: the pixel takes the foreground's AO, which no neighbour exceeds by more
/// than that range allows either; it would exceed every neighbour only if its depth were
/// a mix of foreground and background, a point in the air that nothing occludes.
fn check_against_msaa_off(msaa: &Frame, off: &Frame, silhouette: &[bool], what: &str) -> usize {
    let (a, b) = (msaa.ao(), off.ao());
    let range = neighbourhood_range(b, off.ao_size);
    let mut outside = Vec::new();
    let mut brighter = Vec::new();
    for i in 0..a.len() {
        assert!(a[i].is_finite(), "{what}: pixel {i} has AO {}", a[i]);
        let (lo, hi) = range[i];
        if a[i] > hi + ROUNDING {
            brighter.push((i, a[i], hi));
        } else if !silhouette[i] && a[i] < lo - ROUNDING {
            outside.push((i, a[i], lo));
        }
    }
    let edges = silhouette.iter().filter(|&&s| s).count();
    println!(
        "    {what}: {} of {} pixels at silhouettes; max |Δ| {:.4}",
        edges,
        a.len(),
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max)
    );
    assert!(
        brighter.is_empty(),
        "{what}: {} pixels brighter than every neighbour without MSAA, e.g. {:?}",
        brighter.len(),
        &brighter[..brighter.len().min(5)]
    );
    assert!(
        outside.is_empty(),
        "{what}: {} pixels away from silhouettes darker than every neighbour without MSAA, e.g. {:?}",
        outside.len(),
        &outside[..outside.len().min(5)]
    );
    edges
}

/// The reference's view depth of what `camera` sees (one ray per pixel is enough for the
/// depth).
fn reference_depth(h: &mut Harness, camera: Entity) -> Vec<f32> {
    let settings = ReferenceSettings {
        radius: MultiLayerSsao::default().radius,
        samples: 1,
        estimator: Estimator::Cosine,
    };
    trace_camera(h, camera, &settings).view_depth
}

/// At 4× MSAA the AO equals the AO without MSAA within [`check_against_msaa_off`]'s bound,
/// on a pole before a crease (silhouettes against the wall and the floor) with the
/// default settings, and with 3 layers, a border and accumulation (`QUALITY` and
/// `TEMPORAL`), which read the resolved depth too.
pub fn msaa_ao_matches_msaa_off(h: &mut Harness) {
    for (name, settings) in [
        ("default", MultiLayerSsao::default()),
        ("quality", MultiLayerSsao::QUALITY),
        ("half", MultiLayerSsao::FAST),
        ("temporal", MultiLayerSsao::TEMPORAL),
    ] {
        let shot = |msaa| {
            Shot::new(scenes::pole_before_crease())
                .ssao(Some(settings.clone()))
                .msaa(msaa)
        };
        let off_camera = h.spawn(shot(Msaa::Off));
        h.step(3);
        h.settle();
        if settings.temporal_frames > 1 {
            h.step(settings.temporal_frames);
        }
        let off = h.read_back(off_camera);
        let silhouette = silhouettes(&reference_depth(h, off_camera), off.ao_size);
        let camera = h.spawn(shot(Msaa::Sample4));
        h.step(3);
        h.settle();
        if settings.temporal_frames > 1 {
            h.step(settings.temporal_frames);
        }
        let msaa = h.read_back(camera);
        h.assert_no_render_errors(name);
        let edges = check_against_msaa_off(&msaa, &off, &silhouette, name);
        assert!(edges > 0, "{name}: the scene shows no silhouette to test");
    }
}

/// Every MSAA sample count renders without a wgpu error, and the lit image is darker than
/// the same camera's without AO where the AO says so (ambient light only, so the colour
/// scales with the AO), and nowhere lighter.
pub fn every_msaa_sample_count_darkens_where_the_ao_says(h: &mut Harness) {
    for msaa in [Msaa::Sample2, Msaa::Sample4, Msaa::Sample8] {
        let what = format!("{msaa:?}");
        let lit = h.render(Shot::new(scenes::corner()).msaa(msaa));
        let plain = h.render(Shot::new(scenes::corner()).msaa(msaa).ssao(None));
        h.assert_no_render_errors(&what);
        let ao = lit.ao();
        let occluded: Vec<usize> = (0..ao.len()).filter(|&i| ao[i] < 0.8).collect();
        assert!(
            occluded.len() > ao.len() / 50,
            "{what}: only {} pixels with AO under 0.8",
            occluded.len()
        );
        let darker = occluded
            .iter()
            .filter(|&&i| lit.color[i][0] + 8 < plain.color[i][0])
            .count();
        assert!(
            darker * 10 >= occluded.len() * 9,
            "{what}: {darker} of {} occluded pixels darker than without AO",
            occluded.len()
        );
        let lighter = (0..ao.len())
            .filter(|&i| lit.color[i][0] > plain.color[i][0] + 1)
            .count();
        assert_eq!(lighter, 0, "{what}: {lighter} pixels lighter with AO");
    }
}

/// A camera with Bevy's deferred renderer (`DeferredPrepass`) gets the AO of the same
/// camera rendering forward, within the AO texture's rounding: the AO reads the same
/// depth and normal prepasses either way, and Bevy's deferred lighting samples the same
/// AO texture.
pub fn deferred_camera_gets_the_forward_ao(h: &mut Harness) {
    let forward = h.render(Shot::new(scenes::pole_before_crease()));
    let camera = h.spawn(Shot::new(scenes::pole_before_crease()));
    h.world_mut().entity_mut(camera).insert(DeferredPrepass);
    h.step(3);
    h.settle();
    let deferred = h.read_back(camera);
    h.assert_no_render_errors("deferred");
    let (max, _) = deferred.ao_difference(&forward);
    println!("    deferred against forward: max |Δ AO| {max:.5}");
    assert!(
        max <= ROUNDING,
        "the deferred camera's AO differs from the forward one's by {max}"
    );
    let plain = h.render(Shot::new(scenes::pole_before_crease()).ssao(None));
    let darker = (0..deferred.color.len())
        .filter(|&i| deferred.ao()[i] < 0.8 && deferred.color[i][0] + 8 < plain.color[i][0])
        .count();
    assert!(
        darker > 0,
        "the deferred camera's lit image is not darkened by the AO"
    );
}

/// A camera with Bevy's TAA and our component renders 100 frames without a wgpu error,
/// with our accumulation switched on and off every 10 frames; and with our accumulation
/// off, TAA's jitter moves our noise pattern every frame, so the mean of the jittered
/// frames' AO is measurably closer to the reference than one frame's.
///
/// The blur is off so that each pixel's noise stays. The mean of 16 frames whose noise is
/// independent has a sixteenth of one frame's variance; [`mse_difference`] must then find
/// the mean's MSE against the reference below the single frame's by more than four
/// standard errors of the reference's own noise. With a pattern that did not move, the
/// mean would be the frame and the difference zero.
pub fn taa_converges_the_per_frame_noise(h: &mut Harness) {
    let settings = MultiLayerSsao {
        blur: AoBlur {
            radius: 0,
            ..default()
        },
        ..MultiLayerSsao::default()
    };
    let camera = h.spawn(Shot::new(scenes::corner()).ssao(Some(settings.clone())));
    h.world_mut()
        .entity_mut(camera)
        .insert(TemporalAntiAliasing::default());
    h.step(3);
    h.settle();
    for round in 0..10 {
        let frames = if round % 2 == 0 { 1 } else { 16 };
        h.world_mut().entity_mut(camera).insert(MultiLayerSsao {
            temporal_frames: frames,
            ..settings.clone()
        });
        h.step(10);
        h.assert_no_render_errors(&format!("TAA, accumulation over {frames} frames"));
    }
    h.world_mut().entity_mut(camera).insert(settings.clone());
    h.step(2);
    let frames: Vec<Vec<f32>> = h
        .read_ao_frames(&[camera], 16)
        .into_iter()
        .map(|mut cameras| cameras.remove(0))
        .collect();
    h.assert_no_render_errors("TAA");
    let n = frames[0].len();
    let mean: Vec<f32> = (0..n)
        .map(|i| frames.iter().map(|f| f[i]).sum::<f32>() / frames.len() as f32)
        .collect();
    let reference = trace_camera(
        h,
        camera,
        &ReferenceSettings {
            radius: settings.radius,
            samples: 128,
            estimator: Estimator::Cosine,
        },
    );
    let geometry: Vec<bool> = (0..n).map(|i| !reference.is_sky(i)).collect();
    let (gain, error) = mse_difference(&frames[0], &mean, &reference, &geometry);
    println!("    TAA: the mean of 16 frames lowers the MSE by {gain:.5} (standard error {error:.5})");
    assert!(
        gain > 4.0 * error,
        "the mean of 16 TAA-jittered frames is not measurably closer to the reference than one frame: {gain} (standard error {error})"
    );
}

/// The errors the plugin logged since `before` that contain `text`.
fn errors_containing(h: &Harness, before: usize, text: &str) -> usize {
    h.logged()[before..]
        .iter()
        .filter(|(level, message)| *level == bevy::log::Level::ERROR && message.contains(text))
        .count()
}

/// The camera of a device the plugin cannot run on: 10 frames render without a panic,
/// the AO capture is never written (it stays the NaN the harness filled it with), and the
/// plugin logged exactly one error containing `text`.
fn check_disabled(h: &mut Harness, text: &str, what: &str) {
    let camera = h.spawn(Shot::new(scenes::corner()));
    h.step(10);
    let frame = h.read_back(camera);
    assert!(
        frame.ao().iter().all(|ao| ao.is_nan()),
        "{what}: the camera got AO from a plugin that should be disabled"
    );
    let errors = errors_containing(h, 0, text);
    assert_eq!(
        errors, 1,
        "{what}: the plugin logged {errors} errors containing {text:?}, not 1"
    );
}

/// On a device with WebGPU's default limits (4 storage textures per shader stage), the
/// plugin disables itself with one error naming the limit, and the camera renders
/// without AO. Bevy's SSAO, whose texture carries our AO to PBR, needs 5 (see the
/// plugin's docs).
pub fn webgpu_default_limits_disable_the_plugin_with_one_error(h: &mut Harness) {
    if !in_child(
        WEBGPU_ENV,
        "WebGPU's default limits",
        "compatibility::webgpu_default_limits_disable_the_plugin_with_one_error",
    ) {
        return;
    }
    check_disabled(
        h,
        "`max_storage_textures_per_shader_stage`",
        "WebGPU's limits",
    );
}

/// With WebGPU's default limits but 5 storage textures per shader stage, every preset
/// renders the corner within the reference bound of
/// `reference::presets_close_to_reference_on_corner`, without a wgpu error.
pub fn webgpu_limits_with_5_storage_textures_run_every_preset(h: &mut Harness) {
    if !in_child(
        WEBGPU_WITH_5_ENV,
        "WebGPU's default limits and 5 storage textures",
        "compatibility::webgpu_limits_with_5_storage_textures_run_every_preset",
    ) {
        return;
    }
    crate::reference::presets_close_to_reference_on_corner(h);
    let temporal = h.render(Shot::new(scenes::corner()).ssao(Some(MultiLayerSsao::TEMPORAL)));
    assert!(
        temporal.ao().iter().all(|ao| ao.is_finite()) && temporal.min_ao() < 0.9,
        "TEMPORAL renders no AO under WebGPU's limits"
    );
}

/// On a device with WebGL2's limits (no compute shaders, no storage textures), the plugin
/// disables itself with one error instead of panicking, and the camera renders without
/// AO.
pub fn webgl2_limits_disable_the_plugin_with_one_error(h: &mut Harness) {
    if !in_child(
        WEBGL2_ENV,
        "WebGL2's limits",
        "compatibility::webgl2_limits_disable_the_plugin_with_one_error",
    ) {
        return;
    }
    check_disabled(h, "no compute shaders", "WebGL2's limits");
}
