//! The configurations of a Bevy game: MSAA, the deferred renderer, Bevy's TAA, and the
//! limits of WebGPU and WebGL2 (each in a child process whose device is constrained to
//! them, see [`constrained_limits`]).

use bevy::{
    anti_alias::taa::TemporalAntiAliasing,
    core_pipeline::prepass::DeferredPrepass,
    prelude::*,
    render::{settings::WgpuLimits, view::Msaa},
};
use bevy_multilayer_ssao::{AoBlur, AoResolution, MultiLayerSsao, reference::Reference};

use crate::{
    harness::{Frame, Harness, Shot, channel_diff},
    layers::in_child,
    reference::{cosine_reference, mse_difference},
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
            (-1..=1)
                .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy)))
                .any(|(dx, dy)| {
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
///
/// At a silhouette that sample is the foreground's: the pixel takes the foreground's AO,
/// which lies within the range of the AO of its 3×3 neighbourhood without MSAA (some of
/// whose pixels are foreground), up to [`ROUNDING`]. It would be brighter than every
/// neighbour only if its depth mixed foreground and background, a point in the air that
/// nothing occludes.
///
/// Away from silhouettes the sample lies on the pixel's own surface within 0.4 px of its
/// centre (the standard 4× pattern's farthest sample), so the AO is that of a camera
/// moved by under a pixel: not the same image pixel for pixel (the noise pattern stays
/// with the pixels, and half-resolution texels and refinement choices move), but as close
/// to the ray-traced reference. That is tested as a paired comparison: the per-pixel
/// difference of squared errors, t = (msaa − ref)² − (off − ref)², must have a mean no
/// more than four standard errors above zero. Its standard error is sd(t) / √N_eff,
/// where N_eff counts the pixels over the blur's footprint (neighbouring pixels share
/// their blurred noise, so only one pixel per footprint is independent): `footprint` is
/// that footprint's area in pixels.
fn check_against_msaa_off(
    msaa: &Frame,
    off: &Frame,
    reference: &Reference,
    silhouette: &[bool],
    footprint: f32,
    what: &str,
) -> usize {
    let (a, b) = (msaa.ao(), off.ao());
    let range = neighbourhood_range(b, off.ao_size);
    let mut brighter = Vec::new();
    for i in 0..a.len() {
        assert!(a[i].is_finite(), "{what}: pixel {i} has AO {}", a[i]);
        if silhouette[i] && a[i] > range[i].1 + ROUNDING {
            brighter.push((i, a[i], range[i].1));
        }
    }
    let interior: Vec<usize> = (0..a.len())
        .filter(|&i| !silhouette[i] && !reference.is_sky(i))
        .collect();
    let t: Vec<f32> = interior
        .iter()
        .map(|&i| (a[i] - reference.ao[i]).powi(2) - (b[i] - reference.ao[i]).powi(2))
        .collect();
    let n = t.len() as f32;
    let mean = t.iter().sum::<f32>() / n;
    let sd = (t.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / (n - 1.0)).sqrt();
    let standard_error = sd / (n / footprint).sqrt();
    let edges = silhouette.iter().filter(|&&s| s).count();
    println!(
        "    {what}: {edges} of {} pixels at silhouettes; away from them MSE with MSAA minus without {mean:.6} (standard error {standard_error:.6})",
        a.len(),
    );
    assert!(
        brighter.is_empty(),
        "{what}: {} silhouette pixels brighter than every neighbour without MSAA, e.g. {:?}",
        brighter.len(),
        &brighter[..brighter.len().min(5)]
    );
    assert!(
        mean <= 4.0 * standard_error,
        "{what}: away from silhouettes the AO with MSAA is measurably farther from the reference than without: MSE difference {mean} (standard error {standard_error})"
    );
    edges
}

/// At 4× MSAA the AO matches the AO without MSAA within [`check_against_msaa_off`]'s
/// bounds, on a pole before a crease (silhouettes against the wall and the floor) with
/// the default settings, and with 3 layers, a border, Half resolution and accumulation
/// (`QUALITY`, `FAST`, `TEMPORAL`), which read the resolved depth too. The reference
/// (128 rays per pixel) and its depth, which marks the silhouettes, come from the ray
/// tracer, not from the code under test.
pub fn msaa_ao_matches_msaa_off(h: &mut Harness) {
    let mut reference = None;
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
        let settle = |h: &mut Harness| {
            h.step(3);
            h.settle();
            if settings.temporal_frames > 1 {
                h.step(settings.temporal_frames);
            }
        };
        let off_camera = h.spawn(shot(Msaa::Off));
        settle(h);
        let off = h.read_back(off_camera);
        let reference: &Reference =
            reference.get_or_insert_with(|| cosine_reference(h, off_camera, settings.radius));
        let silhouette = silhouettes(&reference.view_depth, off.ao_size);
        let camera = h.spawn(shot(Msaa::Sample4));
        settle(h);
        let msaa = h.read_back(camera);
        h.assert_no_render_errors(name);
        // The blur's footprint, in full-resolution pixels (twice as wide where the AO is
        // computed at half resolution).
        let scale = if settings.resolution == AoResolution::Full {
            1
        } else {
            2
        };
        let footprint = ((2 * settings.blur.radius + 1) * scale).pow(2) as f32;
        let edges = check_against_msaa_off(&msaa, &off, reference, &silhouette, footprint, name);
        assert!(edges > 0, "{name}: the scene shows no silhouette to test");
    }
}

/// Every MSAA sample count the device supports (`support::msaa_supported`; 4 always)
/// renders without a wgpu error, and the lit image is darker than the same camera's
/// without AO where the AO says so (ambient light only, so the colour scales with the
/// AO; the bound of `lighting::ambient_changes_only_where_occluded`), and nowhere
/// lighter beyond a level of rounding. The counts the device cannot render are named in the output.
pub fn every_msaa_sample_count_darkens_where_the_ao_says(h: &mut Harness) {
    for msaa in [Msaa::Sample2, Msaa::Sample4, Msaa::Sample8] {
        if !crate::support::msaa_supported(h.world_mut(), msaa.samples()) {
            println!(
                "    {msaa:?}: this device cannot render {} samples per pixel (Bevy's own textures fail); not tested here",
                msaa.samples()
            );
            continue;
        }
        let what = format!("{msaa:?}");
        let lit = h.render(Shot::new(scenes::corner()).msaa(msaa));
        let plain = h.render(Shot::new(scenes::corner()).msaa(msaa).ssao(None));
        h.assert_no_render_errors(&what);
        // As in `lighting::ambient_changes_only_where_occluded`: AO below 0.8 takes at
        // least a fifth off the linear light, 2 levels or more of a channel of 32 to 250.
        let ao = lit.ao();
        let measurable: Vec<usize> = (0..ao.len())
            .filter(|&i| {
                ao[i] < 0.8 && (32..=250).contains(plain.color[i][..3].iter().max().unwrap())
            })
            .collect();
        assert!(
            measurable.len() > ao.len() / 50,
            "{what}: only {} pixels with AO under 0.8 and a measurable channel",
            measurable.len()
        );
        let darkened = measurable
            .iter()
            .filter(|&&i| channel_diff(&lit.color[i], &plain.color[i]) >= 2)
            .count();
        assert_eq!(
            darkened,
            measurable.len(),
            "{what}: AO < 0.8 darkened only {darkened} of {} measurable pixels by 2 levels",
            measurable.len()
        );
        let lighter = (0..ao.len())
            .filter(|&i| (0..3).any(|c| lit.color[i][c] > plain.color[i][c] + 1))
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
    let reference = cosine_reference(h, camera, settings.radius);
    let geometry: Vec<bool> = (0..n).map(|i| !reference.is_sky(i)).collect();
    let (gain, error) = mse_difference(&frames[0], &mean, &reference, &geometry);
    println!(
        "    TAA: the mean of 16 frames lowers the MSE by {gain:.5} (standard error {error:.5})"
    );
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
