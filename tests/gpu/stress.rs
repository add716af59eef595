//! The plugin at the extremes: every case renders headless at a small size, and every
//! render checks that wgpu raised no error (the harness records them) and, with
//! [`assert_finite_unit`], that each AO value is finite and in [0, 1]. The capture starts
//! as NaN, so a pixel the stages never write fails that check too.
//!
//! The rows marked "every estimator" run each [`OcclusionEstimator`] (default preset
//! otherwise); they are the cheap ones, at 160×90. The target sizes run the other
//! estimators on a subset (see the table), since the full set would take four times the
//! slowest row.
//!
//! | Case | Extremes | Also checks |
//! |---|---|---|
//! | `scene_scale_does_not_change_ao` | `corner` ×1e-4 and ×1e4, radius, thickness and near plane alike; every estimator | AO matches the unscaled one |
//! | `radius_extremes` | radius 1e-6 and 1e6 (thickness alike), scene unscaled; every estimator | 1e-6: AO exactly 1; 1e6: occluded (but for the ray marcher) |
//! | `near_plane_extremes` | near plane 1e-5 and 10; every estimator | 1e-5: AO matches near 0.1; 10: all clipped, AO 1 |
//! | `geometry_at_the_depth_extremes` | a wall at view depth 1e6, a quad just past the near plane; every estimator | |
//! | `camera_inside_a_mesh` | eye inside a double-sided box, 1 and 3 layers; every estimator | |
//! | `field_of_view_extremes` | vertical field of view 1° and 170°; every estimator | |
//! | `orthographic_extremes` | orthographic views 1e-3 and 1e4 units tall; every estimator | |
//! | `tiny_odd_and_thin_targets` | 1×1, 2×2, 3×3, 15×15; 16×1, 641×359, 2048×8, 3840×2160 in Full, Half and Dual, and with 3 layers and an auto border; the other estimators on 16×1, 641×359 and 2048×8 in Dual, with 1 layer and with 3 and an auto border | under 16 px: no AO, not black; else every pixel written |
//! | `settings_at_their_limits` | every setting at its minimum and maximum (footprint 0 and 1, layers 1 and 8, border 0 and 1024 px, layer separation 1e-6 and 1e6 included), the last of 8 layers' debug view, Half, Dual at thresholds 0 and 1 with both windows; for the other estimators, directions and steps at both ends, 8 layers with an auto border, thickness 1e-6 and 1e6 | intensity 0: AO 1; power p: AO₁ᵖ |
//! | `out_of_range_settings_are_clamped` | NaN, ±inf, negative radius, 0 directions, …; NaN and negative thickness with the bitmask | `validate` names each field |
//! | `hdr_does_not_change_ao` | `Hdr` on and off | same AO |
//! | `split_screen_matches_single_cameras` | two viewports on one target: `fast`, and `quality` in Dual resolution | each half's AO and colour equal a lone camera's |
//! | `several_cameras_at_once` | three cameras, three image targets, three presets | each equals a lone camera's AO |
//! | `component_churn_for_a_hundred_frames` | added, changed (blur, resolution Full/Half/Dual), removed every frame | live textures bounded, none left after removal |
//! | `layers_and_border_toggled_for_a_hundred_frames` | layers 1/2/8 × border none/6 px/auto × Full/Dual × peeled/single pass × fixed/automatic count, changed every 3 frames | no layer texture with one layer and no border; live textures bounded; none left after going back |
//! | `despawned_camera_releases_its_textures` | camera despawned | no texture left |
//! | `target_resized_every_frame` | the image target resized each frame | |
//! | `gpu_memory_matches_allocations` | Dual and Full, each with blur on and off; an offset viewport; Half; Dual on an odd offset viewport; 3 layers with a 7 px border; Dual with 2 layers and an auto border on an odd viewport; the layers' facing: 3 layers with the bitmask, 2 layers and a 7 px border with the ray marcher, and none for one layer with a border | the allocations that come with the AO are exactly the expected ones, each at least its bytes; `gpu_memory` is their sum to the byte; none left after removal |
//! | `missing_prepass_renders_without_ao` | `NormalPrepass` removed | image equals the no-AO one |

use bevy::{camera::ScalingMode, core_pipeline::prepass::NormalPrepass, math::URect, prelude::*};
use bevy_multilayer_ssao::{
    AoBlur, AoDebugView, AoResolution, AoTextureFormat, DepthLayers, LayerBorder, LayerCapture,
    MultiLayerSsao, OcclusionEstimator, RefinementWindow,
};

use crate::{
    ao::assert_finite_unit,
    harness::{Frame, Harness, Shot, channel_diff},
    scenes::{self, SceneObject},
};

/// Labels of every per-camera texture that exists because of a camera's ambient
/// occlusion: ours, and Bevy's SSAO textures that carry it to the PBR shader.
const AO_TEXTURES: &[&str] = &[
    "multilayer_ssao_blur_intermediate",
    "multilayer_ssao_offset_ao",
    "multilayer_ssao_half_depth",
    "multilayer_ssao_half_normal",
    "multilayer_ssao_half_ao",
    "multilayer_ssao_refine_list",
    "multilayer_ssao_refined_count_readback",
    "ssao_preprocessed_depth_texture",
    "ssao_noisy_texture",
    "ssao_texture",
    "ssao_depth_differences_texture",
    "multilayer_ssao_depth_layers",
    "multilayer_ssao_half_depth_layers",
    "multilayer_ssao_layer_facing",
    "multilayer_ssao_layer_list",
];

/// Labels of the depth layers' textures, of the single-pass capture's list buffer, of
/// the automatic layer count's buffers and of the bounds of the surfaces that can occlude.
const LAYER_TEXTURES: &[&str] = &[
    "multilayer_ssao_depth_layers",
    "multilayer_ssao_half_depth_layers",
    "multilayer_ssao_layer_facing",
    "multilayer_ssao_layer_list",
    "multilayer_ssao_layer_coverage",
    "multilayer_ssao_layer_coverage_readback",
    "multilayer_ssao_reach_tiles",
    "multilayer_ssao_reach_bounds",
    "multilayer_ssao_reach_far",
];

/// Frames after which Bevy's texture cache has dropped textures nobody asks for (it keeps
/// them for 3 frames).
pub const CACHE_FRAMES: u32 = 5;

fn perspective(fov_degrees: f32, near: f32) -> Projection {
    Projection::Perspective(PerspectiveProjection {
        fov: fov_degrees.to_radians(),
        near,
        ..default()
    })
}

fn no_blur() -> MultiLayerSsao {
    MultiLayerSsao {
        blur: AoBlur {
            radius: 0,
            ..default()
        },
        ..default()
    }
}

/// The default preset with `estimator`.
fn with_estimator(estimator: OcclusionEstimator) -> MultiLayerSsao {
    MultiLayerSsao {
        estimator,
        ..default()
    }
}

/// `estimator` at full resolution with 3 layers and a 7-pixel border.
fn full_three_layers_bordered(estimator: OcclusionEstimator) -> MultiLayerSsao {
    MultiLayerSsao {
        layers: DepthLayers {
            count: 3,
            border: LayerBorder::Pixels(7),
            ..default()
        },
        resolution: AoResolution::Full,
        ..with_estimator(estimator)
    }
}

/// `estimator` with its thickness, for the estimators that have one (the bitmask and the
/// ray marcher), mapped by `map`; the slice estimators, which have none, unchanged.
fn map_thickness(
    estimator: OcclusionEstimator,
    map: impl FnOnce(f32) -> f32,
) -> OcclusionEstimator {
    match estimator {
        OcclusionEstimator::VisibilityBitmask { thickness } => {
            OcclusionEstimator::VisibilityBitmask {
                thickness: map(thickness),
            }
        }
        OcclusionEstimator::RayMarched { thickness } => OcclusionEstimator::RayMarched {
            thickness: map(thickness),
        },
        slice => slice,
    }
}

/// The estimators other than the default one.
fn other_estimators() -> impl Iterator<Item = OcclusionEstimator> {
    OcclusionEstimator::ALL
        .into_iter()
        .filter(|e| *e != OcclusionEstimator::default())
}

fn assert_unoccluded(frame: &Frame, what: &str) {
    assert_finite_unit(frame, what);
    assert!(
        frame.ao().iter().all(|&ao| ao == 1.0),
        "{what}: expected AO 1 everywhere, min {}",
        frame.min_ao()
    );
}

pub fn scene_scale_does_not_change_ao(h: &mut Harness) {
    for estimator in OcclusionEstimator::ALL {
        let name = estimator.name();
        let render = |h: &mut Harness, scale: f32| {
            let base = with_estimator(estimator);
            let settings = MultiLayerSsao {
                radius: base.radius * scale,
                estimator: map_thickness(base.estimator, |t| t * scale),
                ..base
            };
            let frame = h.render(
                Shot::new(scenes::corner().scaled(scale))
                    .projection(perspective(45.0, 0.1 * scale))
                    .ssao(Some(settings)),
            );
            assert_finite_unit(&frame, &format!("corner ×{scale}, {name}"));
            frame
        };
        let unscaled = render(h, 1.0);
        assert!(
            unscaled.min_ao() < 0.8,
            "{name}: the corner shows no occlusion"
        );
        for scale in [1e-4, 1e4] {
            let scaled = render(h, scale);
            let (max, mean) = unscaled.ao_difference(&scaled);
            // Every quantity the AO depends on scales with the scene, so only rounding of
            // vertex positions and depths (relative 1e-7) differs: it can move a triangle
            // edge by a pixel somewhere, which the mean absorbs, but nothing more.
            assert!(
                mean < 2e-3 && max < 0.25,
                "corner ×{scale}, {name}: AO differs from the unscaled one by {mean} on average, {max} at most"
            );
        }
    }
}

pub fn radius_extremes(h: &mut Harness) {
    for estimator in OcclusionEstimator::ALL {
        let name = estimator.name();
        // As thick as the kernel is wide, so that the wall is solid for the estimators that
        // use the thickness, as it is for the others.
        let with_radius = |radius| MultiLayerSsao {
            radius,
            estimator: map_thickness(estimator, |_| radius),
            ..default()
        };
        let tiny = h.render(Shot::new(scenes::corner()).ssao(Some(with_radius(1e-6))));
        assert_unoccluded(&tiny, &format!("radius 1e-6, {name}"));
        let huge = h.render(Shot::new(scenes::corner()).ssao(Some(with_radius(1e6))));
        assert_finite_unit(&huge, &format!("radius 1e6, {name}"));
        // Every estimator spreads its steps over the viewport's diagonal at most (the ray
        // marcher shortens its rays to what that reaches), so it still samples the crease.
        assert!(
            huge.min_ao() < 0.8,
            "radius 1e6, {name}: nothing is occluded (min AO {})",
            huge.min_ao()
        );
    }
}

pub fn near_plane_extremes(h: &mut Harness) {
    for estimator in OcclusionEstimator::ALL {
        let name = estimator.name();
        let shot = |near| {
            Shot::new(scenes::corner())
                .projection(perspective(45.0, near))
                .ssao(Some(with_estimator(estimator)))
        };
        let usual = h.render(shot(0.1));
        let tiny = h.render(shot(1e-5));
        assert_finite_unit(&tiny, &format!("near 1e-5, {name}"));
        let (max, mean) = usual.ao_difference(&tiny);
        assert!(
            mean < 2e-3,
            "near 1e-5, {name}: AO differs from near 0.1 by {mean} on average ({max} at most)"
        );
        // The corner's floor (±20) and wall (±20, 10 high) reach at most
        // √(20² + 1.6² + 23.2²) ≈ 30.7 units from the eye at (0, 1.6, 3.2): a near plane
        // at 100 clips all of it. (At 10, the far floor and the wall's top stay.)
        let far = h.render(shot(100.0));
        assert_unoccluded(&far, &format!("near 100, {name}"));
    }
}

pub fn geometry_at_the_depth_extremes(h: &mut Harness) {
    let mut scene = scenes::corner();
    let eye_to_target = (scene.target - scene.eye).normalize();
    let facing = |distance: f32, half_size: f32, offset: Vec3| {
        let center = scene.eye + eye_to_target * distance + offset;
        SceneObject::new(
            Rectangle::new(2.0 * half_size, 2.0 * half_size),
            Transform::from_translation(center).looking_to(-eye_to_target, Vec3::Y),
            Color::WHITE,
        )
    };
    let right = eye_to_target.cross(Vec3::Y).normalize();
    // A wall 1e6 units away behind everything, and a small quad just past the near plane
    // (0.1) over the left of the view.
    let far_wall = facing(1e6, 2e6, Vec3::ZERO);
    let near_quad = facing(0.1 * 1.001, 0.02, -right * 0.03);
    scene.objects.extend([far_wall, near_quad]);
    for estimator in OcclusionEstimator::ALL {
        let name = estimator.name();
        let frame = h.render(
            Shot::new(scene.clone())
                .projection(perspective(45.0, 0.1))
                .ssao(Some(with_estimator(estimator))),
        );
        assert_finite_unit(
            &frame,
            &format!("geometry at depth 1e6 and at the near plane, {name}"),
        );
        assert!(
            frame.min_ao() < 0.8,
            "{name}: the corner lost its occlusion"
        );
    }
}

pub fn camera_inside_a_mesh(h: &mut Harness) {
    let mut scene = scenes::corner();
    let mut inside = SceneObject::new(
        Cuboid::new(0.3, 0.3, 0.3),
        Transform::from_translation(scene.eye),
        Color::WHITE,
    );
    inside.double_sided = true;
    scene.objects.push(inside);
    // With layers, the box's far side is a back face with no front before it.
    for (estimator, layers) in OcclusionEstimator::ALL
        .into_iter()
        .flat_map(|e| [(e, 1), (e, 3)])
    {
        let what = format!("camera inside a box, {}, {layers} layers", estimator.name());
        let settings = MultiLayerSsao {
            layers: DepthLayers {
                count: layers,
                ..default()
            },
            ..with_estimator(estimator)
        };
        let frame = h.render(Shot::new(scene.clone()).ssao(Some(settings)));
        assert_finite_unit(&frame, &what);
        assert!(frame.color.iter().any(|c| c[0] > 0), "{what}: black image");
    }
}

pub fn field_of_view_extremes(h: &mut Harness) {
    for estimator in OcclusionEstimator::ALL {
        for fov in [1.0, 170.0] {
            let frame = h.render(
                Shot::new(scenes::showcase())
                    .projection(perspective(fov, 0.1))
                    .ssao(Some(with_estimator(estimator))),
            );
            assert_finite_unit(
                &frame,
                &format!("field of view {fov}°, {}", estimator.name()),
            );
        }
    }
}

pub fn orthographic_extremes(h: &mut Harness) {
    for height in [1e-3, 1e4] {
        let projection = Projection::Orthographic(OrthographicProjection {
            scaling_mode: ScalingMode::FixedVertical {
                viewport_height: height,
            },
            ..OrthographicProjection::default_3d()
        });
        for estimator in OcclusionEstimator::ALL {
            let frame = h.render(
                Shot::new(scenes::showcase())
                    .projection(projection.clone())
                    .ssao(Some(with_estimator(estimator))),
            );
            assert_finite_unit(
                &frame,
                &format!("orthographic, {height} units tall, {}", estimator.name()),
            );
        }
    }
}

pub fn tiny_odd_and_thin_targets(h: &mut Harness) {
    // Below 16 pixels on the longer side Bevy cannot allocate the SSAO textures that carry
    // the AO: the camera renders without it (the capture stays untouched, NaN).
    for (width, height) in [(1, 1), (2, 2), (3, 3), (15, 15)] {
        let frame = h.render(Shot::new(scenes::showcase()).size(width, height));
        let what = format!("{width}×{height}");
        assert!(frame.ao().iter().all(|ao| ao.is_nan()), "{what}: AO ran");
        assert!(frame.color.iter().any(|c| c[0] > 0), "{what}: black image");
    }
    // 3840×2160 passes the indirect dispatch's workgroup limit where Dual refines much.
    for (width, height) in [(16, 1), (641, 359), (2048, 8), (3840, 2160)] {
        for resolution in [AoResolution::Full, AoResolution::Half, AoResolution::DUAL] {
            let settings = MultiLayerSsao {
                resolution,
                ..default()
            };
            let frame = h.render(
                Shot::new(scenes::showcase())
                    .size(width, height)
                    .ssao(Some(settings)),
            );
            assert_finite_unit(&frame, &format!("{width}×{height}, {resolution:?}"));
        }
        let layered = MultiLayerSsao {
            layers: DepthLayers {
                count: 3,
                border: LayerBorder::Auto,
                ..default()
            },
            ..default()
        };
        let frame = h.render(
            Shot::new(scenes::showcase())
                .size(width, height)
                .ssao(Some(layered)),
        );
        assert_finite_unit(&frame, &format!("{width}×{height}, 3 layers, border auto"));
    }
    // The other estimators where their code differs from the default one's: the AO pass at
    // half and full resolution (Dual runs both), with and without layers and their facing.
    // The 4K frame is left out: what it tests, the refine dispatch, does not depend on the
    // estimator, and it is the slowest row.
    for estimator in other_estimators() {
        for (width, height) in [(16, 1), (641, 359), (2048, 8)] {
            for layers in [1, 3] {
                let settings = MultiLayerSsao {
                    resolution: AoResolution::DUAL,
                    layers: DepthLayers {
                        count: layers,
                        border: if layers > 1 {
                            LayerBorder::Auto
                        } else {
                            LayerBorder::NONE
                        },
                        ..default()
                    },
                    ..with_estimator(estimator)
                };
                let frame = h.render(
                    Shot::new(scenes::showcase())
                        .size(width, height)
                        .ssao(Some(settings)),
                );
                assert_finite_unit(
                    &frame,
                    &format!("{width}×{height}, {}, {layers} layers", estimator.name()),
                );
            }
        }
    }
}

/// Every field at the ends of its range, one at a time, on the default preset, each with
/// the debug view the camera shows.
fn limit_settings() -> Vec<(String, MultiLayerSsao, AoDebugView)> {
    let base = MultiLayerSsao::default();
    let mut all = Vec::new();
    let mut push = |name: &str, value: String, settings: MultiLayerSsao, view: AoDebugView| {
        all.push((format!("{name} = {value}"), settings, view));
    };
    for v in [
        *MultiLayerSsao::DIRECTIONS_RANGE.start(),
        *MultiLayerSsao::DIRECTIONS_RANGE.end(),
    ] {
        push(
            "directions",
            v.to_string(),
            MultiLayerSsao {
                directions: v,
                ..base.clone()
            },
            AoDebugView::None,
        );
    }
    for v in [
        *MultiLayerSsao::STEPS_RANGE.start(),
        *MultiLayerSsao::STEPS_RANGE.end(),
    ] {
        push(
            "steps",
            v.to_string(),
            MultiLayerSsao {
                steps: v,
                ..base.clone()
            },
            AoDebugView::None,
        );
    }
    for v in [
        *DepthLayers::COUNT_RANGE.start(),
        *DepthLayers::COUNT_RANGE.end(),
    ] {
        push(
            "layers.count",
            v.to_string(),
            MultiLayerSsao {
                layers: DepthLayers {
                    count: v,
                    ..base.layers
                },
                ..base.clone()
            },
            AoDebugView::None,
        );
    }
    for v in [
        *DepthLayers::BORDER_RANGE.start(),
        *DepthLayers::BORDER_RANGE.end(),
    ] {
        push(
            "layers.border",
            v.to_string(),
            MultiLayerSsao {
                layers: DepthLayers {
                    count: 2,
                    border: LayerBorder::Pixels(v),
                    ..base.layers
                },
                ..base.clone()
            },
            AoDebugView::None,
        );
    }
    push(
        "debug_view",
        "DepthLayer(7), border auto".into(),
        MultiLayerSsao {
            layers: DepthLayers {
                count: 8,
                border: LayerBorder::Auto,
                ..base.layers
            },
            ..base.clone()
        },
        AoDebugView::DepthLayer(7),
    );
    for v in [*AoBlur::RADIUS_RANGE.start(), *AoBlur::RADIUS_RANGE.end()] {
        push(
            "blur.radius",
            v.to_string(),
            MultiLayerSsao {
                blur: AoBlur {
                    radius: v,
                    ..base.blur
                },
                ..base.clone()
            },
            AoDebugView::None,
        );
    }
    type Setter = fn(&mut MultiLayerSsao, f32);
    let f32_fields: [(&str, std::ops::RangeInclusive<f32>, Setter); 7] = [
        (
            "layers.separation",
            DepthLayers::SEPARATION_RANGE,
            |s, v| {
                s.layers.count = 3;
                s.layers.separation = v;
            },
        ),
        // The default estimator, the cosine horizon, with the one parameter set and the
        // other at the default's 0.
        (
            "estimator.angle_bias",
            OcclusionEstimator::ANGLE_BIAS_RANGE,
            |s, v| {
                s.estimator = OcclusionEstimator::CosineHorizon {
                    angle_bias: v,
                    falloff: 0.0,
                }
            },
        ),
        (
            "estimator.falloff",
            OcclusionEstimator::FALLOFF_RANGE,
            |s, v| {
                s.estimator = OcclusionEstimator::CosineHorizon {
                    angle_bias: 0.0,
                    falloff: v,
                }
            },
        ),
        ("intensity", MultiLayerSsao::INTENSITY_RANGE, |s, v| {
            s.intensity = v
        }),
        ("power", MultiLayerSsao::POWER_RANGE, |s, v| s.power = v),
        ("blur.sharpness", AoBlur::SHARPNESS_RANGE, |s, v| {
            s.blur.sharpness = v
        }),
        (
            "max_footprint",
            MultiLayerSsao::MAX_FOOTPRINT_RANGE,
            |s, v| s.max_footprint = Some(v),
        ),
    ];
    for (name, range, set) in f32_fields {
        for v in [*range.start(), *range.end()] {
            let mut settings = base.clone();
            set(&mut settings, v);
            push(name, v.to_string(), settings, AoDebugView::None);
        }
    }
    all
}

/// What changes the other estimators' work, at the ends of its range, one estimator at a
/// time: the sample counts (one direction is a single slice for the slice estimators), 8
/// layers with their facing and a border, and the thickness where it is used.
fn estimator_limit_settings() -> Vec<(String, MultiLayerSsao)> {
    let (directions, steps) = (
        MultiLayerSsao::DIRECTIONS_RANGE,
        MultiLayerSsao::STEPS_RANGE,
    );
    let mut all = Vec::new();
    for estimator in other_estimators() {
        let name = estimator.name();
        let base = with_estimator(estimator);
        for (d, s) in [
            (*directions.start(), *steps.start()),
            (*directions.end(), *steps.end()),
        ] {
            all.push((
                format!("{name}, directions = {d}, steps = {s}"),
                MultiLayerSsao {
                    directions: d,
                    steps: s,
                    ..base.clone()
                },
            ));
        }
        all.push((
            format!("{name}, 8 layers, border auto"),
            MultiLayerSsao {
                layers: DepthLayers {
                    count: 8,
                    border: LayerBorder::Auto,
                    ..base.layers
                },
                ..base.clone()
            },
        ));
        if !matches!(estimator, OcclusionEstimator::CosineHorizon { .. }) {
            let thickness_range = OcclusionEstimator::THICKNESS_RANGE;
            for thickness in [*thickness_range.start(), *thickness_range.end()] {
                all.push((
                    format!("{name}, thickness = {thickness}, 3 layers"),
                    MultiLayerSsao {
                        // The horizon estimator has no thickness: it renders with 3
                        // layers alone.
                        estimator: map_thickness(estimator, |_| thickness),
                        layers: DepthLayers {
                            count: 3,
                            ..base.layers
                        },
                        ..base.clone()
                    },
                ));
            }
        }
    }
    all
}

pub fn settings_at_their_limits(h: &mut Harness) {
    let mut cases = limit_settings();
    for (name, resolution) in [
        ("resolution = Half", AoResolution::Half),
        (
            "Dual threshold 0",
            AoResolution::Dual {
                threshold: 0.0,
                window: RefinementWindow::Texels3x3,
            },
        ),
        (
            "Dual threshold 1, 5×5",
            AoResolution::Dual {
                threshold: 1.0,
                window: RefinementWindow::Texels5x5,
            },
        ),
    ] {
        cases.push((
            name.to_string(),
            MultiLayerSsao {
                resolution,
                ..default()
            },
            AoDebugView::None,
        ));
    }
    cases.extend(
        estimator_limit_settings()
            .into_iter()
            .map(|(name, settings)| (name, settings, AoDebugView::None)),
    );
    for (name, settings, view) in cases {
        let frame = h.render(
            Shot::new(scenes::showcase())
                .ssao(Some(settings))
                .debug_view(view),
        );
        assert_finite_unit(&frame, &name);
    }
    let zero = h.render(Shot::new(scenes::showcase()).ssao(Some(MultiLayerSsao {
        intensity: 0.0,
        ..default()
    })));
    assert_unoccluded(&zero, "intensity 0");

    // At full resolution without the blur, power p maps each AO value a to a^p.
    let power = |p| MultiLayerSsao {
        power: p,
        resolution: AoResolution::Full,
        ..no_blur()
    };
    let linear = h.render(Shot::new(scenes::showcase()).ssao(Some(power(1.0))));
    let max_power = *MultiLayerSsao::POWER_RANGE.end();
    let steep = h.render(Shot::new(scenes::showcase()).ssao(Some(power(max_power))));
    for (i, (a, b)) in linear.ao().iter().zip(steep.ao()).enumerate() {
        // R16Float keeps 11 significant bits: a and a^8 each carry up to 5e-4 of rounding,
        // which the 8th power amplifies to 8 · 5e-4 at most.
        let expected = a.powf(max_power);
        assert!(
            (expected - b).abs() < 5e-3,
            "power {max_power}: pixel {i} is {b}, expected {a}^{max_power} = {expected}"
        );
    }
}

pub fn out_of_range_settings_are_clamped(h: &mut Harness) {
    // The default estimator, the cosine horizon, has no thickness: that is checked below
    // with an estimator that has one.
    let bad = MultiLayerSsao {
        radius: f32::NAN,
        directions: 0,
        steps: 1000,
        estimator: OcclusionEstimator::CosineHorizon {
            angle_bias: f32::INFINITY,
            falloff: -1.0,
        },
        intensity: f32::NEG_INFINITY,
        power: 0.0,
        blur: AoBlur {
            radius: 999,
            sharpness: f32::NAN,
        },
        layers: DepthLayers {
            count: 99,
            separation: f32::NAN,
            border: LayerBorder::Pixels(5000),
            ..default()
        },
        ..default()
    };
    let error = bad.validate().expect_err("these settings are out of range");
    let named: Vec<&str> = error.fields.iter().map(|f| f.name).collect();
    for field in [
        "radius",
        "directions",
        "steps",
        "estimator.angle_bias",
        "estimator.falloff",
        "intensity",
        "power",
        "blur.radius",
        "blur.sharpness",
        "layers.count",
        "layers.separation",
        "layers.border",
    ] {
        assert!(
            named.contains(&field),
            "validate() does not name {field}: {error}"
        );
    }
    let frame = h.render(Shot::new(scenes::showcase()).ssao(Some(bad.clone())));
    assert_finite_unit(&frame, "out-of-range settings");
    // Clamping gives exactly what the clamped settings give.
    let clamped = h.render(Shot::new(scenes::showcase()).ssao(Some(bad.clamped())));
    let (max, _) = frame.ao_difference(&clamped);
    assert!(
        max == 0.0,
        "out-of-range settings differ from their clamped values by {max}"
    );
    let negative = MultiLayerSsao {
        radius: -1.0,
        ..default()
    };
    let frame = h.render(Shot::new(scenes::showcase()).ssao(Some(negative)));
    assert_finite_unit(&frame, "negative radius");
    // The thickness, with an estimator that uses it.
    for thickness in [f32::NAN, -1.0] {
        let bad = with_estimator(OcclusionEstimator::VisibilityBitmask { thickness });
        let error = bad.validate().expect_err("this thickness is out of range");
        assert!(
            error.fields.iter().any(|f| f.name == "estimator.thickness"),
            "validate() does not name the thickness {thickness}: {error}"
        );
        let frame = h.render(Shot::new(scenes::showcase()).ssao(Some(bad.clone())));
        assert_finite_unit(&frame, &format!("thickness {thickness}"));
        let clamped = h.render(Shot::new(scenes::showcase()).ssao(Some(bad.clamped())));
        let (max, _) = frame.ao_difference(&clamped);
        assert!(
            max == 0.0,
            "thickness {thickness} differs from its clamped value by {max}"
        );
    }
}

pub fn hdr_does_not_change_ao(h: &mut Harness) {
    let ldr = h.render(Shot::new(scenes::showcase()));
    let hdr = h.render(Shot::new(scenes::showcase()).hdr(true));
    assert_finite_unit(&hdr, "HDR");
    // The AO reads the depth and normal prepasses, which HDR does not touch, with the
    // same noise: the same inputs and arithmetic give the same AO, bit for bit.
    let (max, _) = ldr.ao_difference(&hdr);
    assert!(max == 0.0, "HDR changes the AO by up to {max}");
    assert!(hdr.color.iter().any(|c| c[0] > 0), "HDR: black image");
}

pub fn split_screen_matches_single_cameras(h: &mut Harness) {
    let size = UVec2::new(160, 90);
    let half = UVec2::new(80, 90);
    let left = MultiLayerSsao::FAST;
    // Dual resolution on the right checks that each of its stages keeps to the viewport.
    // The rasterizer interpolates depth a last bit differently for a viewport at x = 80
    // than at 0; the bitmask's sector rounding would turn that into whole sectors (up to
    // π/32 of a slice), so the right camera takes the quality preset's layers and border
    // with the cosine horizon, which is continuous in its inputs.
    let right = MultiLayerSsao {
        resolution: AoResolution::DUAL,
        estimator: OcclusionEstimator::COSINE_HORIZON,
        ..MultiLayerSsao::QUALITY
    };

    let alone = |h: &mut Harness, settings: &MultiLayerSsao| {
        h.render(
            Shot::new(scenes::showcase())
                .size(half.x, half.y)
                .ssao(Some(settings.clone())),
        )
    };
    let left_alone = alone(h, &left);
    let right_alone = alone(h, &right);

    let target = h.spawn_scene(scenes::showcase(), size, 0.0);
    let shot = |settings: &MultiLayerSsao, x| {
        Shot::new(scenes::showcase())
            .size(size.x, size.y)
            .viewport(UVec2::new(x, 0), half)
            .ssao(Some(settings.clone()))
    };
    let left_camera = h.spawn_camera(&shot(&left, 0), target.clone());
    let right_camera = h.spawn_camera(&shot(&right, half.x), target);
    h.step(3);
    h.settle();
    let left_split = h.read_back(left_camera);
    let right_split = h.read_back(right_camera);
    h.assert_no_render_errors("split screen");

    for (name, split, alone, x0) in [
        ("left", &left_split, &left_alone, 0),
        ("right", &right_split, &right_alone, half.x),
    ] {
        assert_finite_unit(split, name);
        let (max, _) = split.ao_difference(alone);
        assert!(
            max < 2e-3,
            "{name} viewport: AO differs from a lone camera's by {max}"
        );
        // The PBR shader read the AO at the right pixels: the lit colour matches too.
        let mut worst = 0;
        for y in 0..half.y {
            for x in 0..half.x {
                let s = &split.color[(y * size.x + x0 + x) as usize];
                let a = &alone.color[(y * half.x + x) as usize];
                worst = worst.max(channel_diff(s, a));
            }
        }
        assert!(
            worst <= 2,
            "{name} viewport: colour differs from a lone camera's by {worst}/255"
        );
    }
}

pub fn several_cameras_at_once(h: &mut Harness) {
    // The quality preset's layers and border, with the cosine horizon: where two faces
    // coincide (a box standing on the floor), which of them a layer keeps depends on the
    // order the cameras' batches draw them in; their depths are equal, but their facing
    // is not, and the bitmask reads the facing.
    let presets = [
        MultiLayerSsao::FAST,
        MultiLayerSsao::BALANCED,
        MultiLayerSsao {
            estimator: OcclusionEstimator::COSINE_HORIZON,
            ..MultiLayerSsao::QUALITY
        },
    ];
    let alone: Vec<Frame> = presets
        .iter()
        .map(|p| {
            h.render(
                Shot::new(scenes::showcase())
                    .size(96, 54)
                    .ssao(Some(p.clone())),
            )
        })
        .collect();
    let size = UVec2::new(96, 54);
    let first_target = h.spawn_scene(scenes::showcase(), size, 0.0);
    let mut cameras = Vec::new();
    for (i, preset) in presets.iter().enumerate() {
        let target = if i == 0 {
            first_target.clone()
        } else {
            h.new_target(size)
        };
        let shot = Shot::new(scenes::showcase())
            .size(size.x, size.y)
            .ssao(Some(preset.clone()));
        cameras.push(h.spawn_camera(&shot, target));
    }
    h.step(3);
    for (i, camera) in cameras.into_iter().enumerate() {
        let frame = h.read_back(camera);
        assert_finite_unit(&frame, &format!("camera {i}"));
        // Each camera's AO comes from its own prepasses, of the same view, with the same
        // noise: equal to a lone camera's bit for bit.
        let (max, _) = frame.ao_difference(&alone[i]);
        assert!(
            max == 0.0,
            "camera {i} of 3: AO differs from a lone camera's by {max}"
        );
    }
    h.assert_no_render_errors("three cameras");
}

pub fn component_churn_for_a_hundred_frames(h: &mut Harness) {
    let camera = h.spawn(Shot::new(scenes::showcase()).size(64, 36));
    // Let the cache drop the textures of earlier cases' cameras.
    h.step(CACHE_FRAMES);
    let mut most = 0;
    for frame in 0..100 {
        let mut entity = h.world_mut().entity_mut(camera);
        match frame % 6 {
            0 => {
                entity.remove::<MultiLayerSsao>();
            }
            1 => {
                entity.insert(MultiLayerSsao::FAST);
            }
            2 => {
                entity.get_mut::<MultiLayerSsao>().unwrap().blur.radius = 0;
            }
            3 => {
                entity.get_mut::<MultiLayerSsao>().unwrap().resolution = AoResolution::DUAL;
            }
            4 => {
                entity.get_mut::<MultiLayerSsao>().unwrap().resolution = AoResolution::Half;
            }
            _ => {
                entity.insert(MultiLayerSsao::QUALITY);
            }
        }
        h.step(1);
        most = most.max(h.allocated(AO_TEXTURES).1);
    }
    h.assert_no_render_errors("component churn");
    // `quality`, the largest of these settings, takes 13 AO allocations: 4 of Bevy's, the
    // blur's, 3 half-resolution textures, the refine list and its readback, 3 layer
    // textures (the depth layers, their half-resolution copy, and the facing its bitmask
    // estimator reads). Textures the cache has handed back are reused when the settings return,
    // so more than one such set at once means something accumulates.
    assert!(
        most <= 13,
        "up to {most} AO textures lived at once for one camera"
    );
    let frame = h.read_back(camera);
    assert_finite_unit(&frame, "after the churn");

    h.world_mut().entity_mut(camera).remove::<MultiLayerSsao>();
    h.step(CACHE_FRAMES);
    let (bytes, count) = h.allocated(AO_TEXTURES);
    assert!(
        count == 0,
        "{count} AO textures ({bytes} bytes) left after removal"
    );
}

/// `layers.count` and `layers.border` changed every 3 frames for 100 frames, through every
/// combination of 1, 2 and 8 layers with no border, 6 pixels and auto, in Full and Dual,
/// peeled and captured in one pass.
pub fn layers_and_border_toggled_for_a_hundred_frames(h: &mut Harness) {
    let camera = h.spawn(
        Shot::new(scenes::showcase())
            .size(64, 36)
            .ssao(Some(MultiLayerSsao::default())),
    );
    h.step(CACHE_FRAMES);
    assert_eq!(
        h.allocated(LAYER_TEXTURES).1,
        0,
        "one layer without a border allocated layer textures"
    );
    let borders = [LayerBorder::NONE, LayerBorder::Pixels(6), LayerBorder::Auto];
    let mut most = 0;
    let mut peeled = false;
    for frame in 0..100u32 {
        if frame % 3 == 0 {
            let step = frame / 3;
            let mut entity = h.world_mut().entity_mut(camera);
            let mut settings = entity.get_mut::<MultiLayerSsao>().unwrap();
            settings.layers.count = [1, 2, 8][(step % 3) as usize];
            settings.layers.border = borders[(step / 3 % 3) as usize];
            settings.resolution = if step % 2 == 0 {
                AoResolution::Full
            } else {
                AoResolution::DUAL
            };
            // Switching to or from an estimator that records facing rebuilds the peel's
            // phase and its attachments.
            settings.estimator = OcclusionEstimator::ALL[(step % 4) as usize];
            // Switching the capture rebuilds the phase, its group 0 and the list.
            settings.layers.capture = if step / 2 % 2 == 0 {
                LayerCapture::DepthPeeling
            } else {
                LayerCapture::SinglePass
            };
            // The automatic count changes the layers captured on its own.
            settings.layers.auto_count = step / 5 % 2 == 1;
            // Skipping unreachable surfaces adds the bounds' buffers and passes.
            settings.layers.skip_unreachable = step / 7 % 2 == 0;
        }
        h.step(1);
        let (_, layers) = h.allocated(LAYER_TEXTURES);
        peeled |= layers > 0;
        most = most.max(h.allocated(AO_TEXTURES).1);
    }
    h.assert_no_render_errors("layers and border toggled");
    assert!(peeled, "no layer texture was ever allocated");
    // Dual with layers has 11 AO textures (and, captured in one pass, the list, which is
    // not cached); allow a second set of textures kept for the cache's 3 frames.
    assert!(
        most <= 23,
        "up to {most} AO textures lived at once for one camera"
    );
    assert_finite_unit(
        &h.read_back(camera),
        "after toggling layers, border and estimator",
    );
    let mut entity = h.world_mut().entity_mut(camera);
    let mut settings = entity.get_mut::<MultiLayerSsao>().unwrap();
    settings.layers.count = 1;
    settings.layers.border = LayerBorder::NONE;
    h.step(CACHE_FRAMES);
    assert_eq!(
        h.allocated(LAYER_TEXTURES).1,
        0,
        "layer textures left after going back to one layer"
    );
    h.assert_no_render_errors("back to one layer");
}

pub fn despawned_camera_releases_its_textures(h: &mut Harness) {
    let camera = h.spawn(Shot::new(scenes::showcase()).size(64, 36));
    h.step(3);
    assert!(
        h.allocated(AO_TEXTURES).1 > 0,
        "no AO texture while rendering"
    );
    h.world_mut().despawn(camera);
    h.step(CACHE_FRAMES);
    h.assert_no_render_errors("despawned camera");
    let (bytes, count) = h.allocated(AO_TEXTURES);
    assert!(
        count == 0,
        "{count} AO textures ({bytes} bytes) left after despawn"
    );
}

pub fn target_resized_every_frame(h: &mut Harness) {
    let camera = h.spawn(Shot::new(scenes::showcase()).size(64, 36));
    for frame in 0..30u32 {
        h.resize_target(camera, churn_size(frame));
        h.step(1);
    }
    h.step(2);
    h.assert_no_render_errors("target resized every frame");
    let frame = h.read_back(camera);
    // The capture keeps its first size; the AO in it comes from the last frame's target.
    assert_finite_unit(&frame, "after resizing");
}

/// The target size of frame `frame` of the resize churn: widths 40 to 100 and heights 20
/// to 56 in an order that changes both every time.
pub fn churn_size(frame: u32) -> UVec2 {
    UVec2::new(40 + (frame * 7) % 61, 20 + (frame * 5) % 37)
}

/// A per-camera GPU allocation as the design describes it: its label and the bytes of its
/// texels (or of a buffer's contents).
#[derive(Debug)]
struct ExpectedAllocation {
    label: &'static str,
    bytes: u64,
}

/// A texture of `size` with `mips` mip levels and `texel` bytes per texel.
fn texture(label: &'static str, size: UVec2, mips: u32, texel: u64) -> ExpectedAllocation {
    let texels: u64 = (0..mips)
        .map(|level| {
            let mip = (size >> level).max(UVec2::ONE);
            mip.x as u64 * mip.y as u64
        })
        .sum();
    ExpectedAllocation {
        label,
        bytes: texels * texel,
    }
}

/// Every allocation a camera with `settings` (no debug view) and `viewport` needs, with
/// AO textures of `texel` bytes: what the plugin's stages and Bevy's SSAO plugin create,
/// written down from their texture descriptors, independently of `gpu_memory`.
fn expected_allocations(
    settings: &MultiLayerSsao,
    viewport: URect,
    texel: u64,
) -> Vec<ExpectedAllocation> {
    // The layers the estimator does not read are not captured.
    let settings = &MultiLayerSsao {
        layers: DepthLayers {
            count: settings.layers.count.min(settings.estimator.layers_read()),
            ..settings.layers
        },
        ..settings.clone()
    };
    let size = viewport.size();
    let half = (size + UVec2::ONE) / 2;
    // Bevy's `prepare_ssao_textures`: the AO reaches its PBR through these.
    let mut all = vec![
        texture("ssao_preprocessed_depth_texture", size, 5, texel),
        texture("ssao_noisy_texture", size, 1, texel),
        texture("ssao_texture", size, 1, texel),
        texture("ssao_depth_differences_texture", size, 1, 4),
    ];
    if settings.blur.radius > 0 {
        all.push(texture("multilayer_ssao_blur_intermediate", size, 1, texel));
    }
    if viewport.min != UVec2::ZERO {
        all.push(texture("multilayer_ssao_offset_ao", viewport.max, 1, texel));
    }
    if settings.resolution != AoResolution::Full {
        all.push(texture("multilayer_ssao_half_depth", half, 1, 4));
        all.push(texture("multilayer_ssao_half_normal", half, 1, 8));
        all.push(texture("multilayer_ssao_half_ao", half, 1, texel));
    }
    if matches!(settings.resolution, AoResolution::Dual { .. }) {
        // Dispatch arguments and count, then one packed pixel each; the count's copy.
        let list = 16 + 4 * size.x as u64 * size.y as u64;
        all.push(ExpectedAllocation {
            label: "multilayer_ssao_refine_list",
            bytes: list,
        });
        all.push(ExpectedAllocation {
            label: "multilayer_ssao_refined_count_readback",
            bytes: 4,
        });
    }
    let border = match settings.layers.border {
        LayerBorder::Pixels(pixels) => pixels,
        LayerBorder::Auto => (LayerBorder::AUTO_FRACTION * size.x as f32).ceil() as u32,
    }
    .next_multiple_of(2);
    if settings.layers.count > 1 || border > 0 {
        // Depth32Float layers; R32Float copies on the half-resolution grid.
        let layers = settings.layers.count as u64;
        let full = size + UVec2::splat(2 * border);
        all.push(texture("multilayer_ssao_depth_layers", full, 1, 4 * layers));
        if settings.resolution != AoResolution::Full {
            let grid = half + UVec2::splat(border);
            let label = "multilayer_ssao_half_depth_layers";
            all.push(texture(label, grid, 1, 4 * layers));
        }
        // R8Uint: whether each layer texel's surface faces the camera, for the estimators
        // that tell an object's front from its back, when there is more than one layer (at
        // half resolution it is the sign of the R32Float copies).
        let facing = matches!(
            settings.estimator,
            OcclusionEstimator::VisibilityBitmask { .. } | OcclusionEstimator::RayMarched { .. }
        );
        if facing && settings.layers.count > 1 {
            all.push(texture("multilayer_ssao_layer_facing", full, 1, layers));
        }
        // The single-pass capture's lists: one u32 per layer per layer pixel (lavapipe
        // can capture in one pass, so a camera with more than one layer does).
        if settings.layers.capture == LayerCapture::SinglePass && settings.layers.count > 1 {
            all.push(texture("multilayer_ssao_layer_list", full, 1, 4 * layers));
        }
        // The bounds of the surfaces that can occlude: per tile of 16 × 16 layer pixels, a
        // tile's own bound and reach (two f32) and the bound it gets (one f32), and one u32
        // for the kernels that reach farthest.
        if settings.layers.skip_unreachable {
            let tiles = (full + UVec2::splat(15)) / 16;
            all.push(texture("multilayer_ssao_reach_tiles", tiles, 1, 8));
            all.push(texture("multilayer_ssao_reach_bounds", tiles, 1, 4));
            all.push(texture("multilayer_ssao_reach_far", UVec2::ONE, 1, 4));
        }
    }
    // Temporal accumulation: two Rgba16Uint histories, viewport-sized (read one frame,
    // written the next).
    if settings.temporal_frames > 1 {
        for _ in 0..2 {
            all.push(texture("multilayer_ssao_temporal_history", size, 1, 8));
        }
    }
    all
}

/// Label and size of each live allocation that belongs to ambient occlusion (ours, or
/// Bevy's SSAO textures), sorted.
fn ao_allocations(h: &Harness) -> Vec<(String, u64)> {
    let mut ours: Vec<_> = h
        .allocations()
        .into_iter()
        .filter(|(label, _)| label.starts_with("multilayer_ssao_") || label.starts_with("ssao_"))
        .collect();
    ours.sort();
    ours
}

/// `after` without one allocation of each label in `before` (plugin-wide resources).
fn added_since(before: &[(String, u64)], after: &[(String, u64)]) -> Vec<(String, u64)> {
    let mut left: Vec<&String> = before.iter().map(|(label, _)| label).collect();
    after
        .iter()
        .filter(|(label, _)| {
            let found = left.iter().position(|l| *l == label);
            found.map(|i| left.remove(i)).is_none()
        })
        .cloned()
        .collect()
}

/// Fails unless `added` are the `expected` allocations (both sorted by label), label for
/// label, each reserving at least its expected bytes and less than twice them plus a
/// 64 KiB page (no driver pads more).
fn assert_allocations(added: &[(String, u64)], expected: &[ExpectedAllocation], what: &str) {
    let labels = |all: Vec<&str>| all.join(", ");
    assert_eq!(
        labels(added.iter().map(|(l, _)| l.as_str()).collect()),
        labels(expected.iter().map(|e| e.label).collect()),
        "{what}: the allocations that came with the AO are not the expected ones"
    );
    for ((label, reserved), e) in added.iter().zip(expected) {
        assert!(
            *reserved >= e.bytes && *reserved < 2 * e.bytes + 65536,
            "{what}: {label} reserves {reserved} bytes for {} expected",
            e.bytes
        );
    }
}

/// `gpu_memory` counts exactly the bytes of the allocations a camera's AO makes.
///
/// Drivers pad each texture (lavapipe: rows to 64 bytes, heights to 4, per mip level:
/// up to 6.5 KB on a 100×70 depth pyramid), more than the smallest texture the crate
/// allocates (a 50×35 `R16Float` half-resolution AO, 3.5 KB; the refine count's copy
/// is a 4-byte buffer), so no tolerance on the total could tell a forgotten texture from
/// padding. Instead: the allocations that appear with the component are exactly the
/// expected ones, label for label; each takes at least its expected bytes, and less than
/// twice them plus a 64 KiB page (no driver pads more); and `gpu_memory` equals their sum
/// to the byte, so leaving out any allocation fails by its whole size.
pub fn gpu_memory_matches_allocations(h: &mut Harness) {
    let format = *h.world_mut().resource::<AoTextureFormat>();
    let size = UVec2::new(160, 90);
    let full = MultiLayerSsao {
        resolution: AoResolution::Full,
        ..default()
    };
    let cases = [
        ("default (dual resolution)", MultiLayerSsao::default(), None),
        ("dual, blur off", no_blur(), None),
        ("full resolution", full.clone(), None),
        (
            "full resolution, blur off",
            MultiLayerSsao {
                blur: AoBlur {
                    radius: 0,
                    ..full.blur
                },
                ..full
            },
            None,
        ),
        (
            "viewport at (40, 10)",
            MultiLayerSsao::default(),
            Some((UVec2::new(40, 10), UVec2::new(100, 70))),
        ),
        (
            "half resolution",
            MultiLayerSsao {
                resolution: AoResolution::Half,
                ..default()
            },
            None,
        ),
        (
            "dual resolution, odd viewport",
            MultiLayerSsao {
                resolution: AoResolution::DUAL,
                ..default()
            },
            Some((UVec2::new(3, 0), UVec2::new(151, 89))),
        ),
        (
            "full resolution, 3 layers, 7 px border, HBAO",
            full_three_layers_bordered(OcclusionEstimator::HORIZON),
            None,
        ),
        (
            // The cosine horizon reads one layer: one is captured, with the border.
            "full resolution, 3 layers asked of the cosine horizon, 7 px border",
            full_three_layers_bordered(OcclusionEstimator::COSINE_HORIZON),
            None,
        ),
        (
            "dual resolution, 2 layers, auto border, HBAO",
            MultiLayerSsao {
                layers: DepthLayers {
                    count: 2,
                    border: LayerBorder::Auto,
                    ..default()
                },
                ..with_estimator(OcclusionEstimator::HORIZON)
            },
            Some((UVec2::new(3, 0), UVec2::new(151, 89))),
        ),
        (
            "dual resolution, 3 layers, bitmask",
            MultiLayerSsao {
                layers: DepthLayers {
                    count: 3,
                    ..default()
                },
                ..with_estimator(OcclusionEstimator::VISIBILITY_BITMASK)
            },
            None,
        ),
        (
            "full resolution, 2 layers, 7 px border, ray marched",
            MultiLayerSsao {
                layers: DepthLayers {
                    count: 2,
                    border: LayerBorder::Pixels(7),
                    ..default()
                },
                resolution: AoResolution::Full,
                ..with_estimator(OcclusionEstimator::RAY_MARCHED)
            },
            None,
        ),
        (
            "dual resolution, 3 layers, 7 px border, bitmask, single pass",
            MultiLayerSsao {
                layers: DepthLayers {
                    count: 3,
                    border: LayerBorder::Pixels(7),
                    capture: LayerCapture::SinglePass,
                    ..default()
                },
                ..with_estimator(OcclusionEstimator::VISIBILITY_BITMASK)
            },
            None,
        ),
        (
            "dual resolution, temporal accumulation, odd viewport",
            MultiLayerSsao {
                temporal_frames: 16,
                ..default()
            },
            Some((UVec2::new(3, 0), UVec2::new(151, 89))),
        ),
        (
            "dual resolution, 1 layer, auto border, bitmask",
            MultiLayerSsao {
                layers: DepthLayers {
                    border: LayerBorder::Auto,
                    ..default()
                },
                ..with_estimator(OcclusionEstimator::VISIBILITY_BITMASK)
            },
            None,
        ),
    ];
    for (name, settings, viewport) in cases {
        h.spawn_scene(scenes::corner(), size, 0.0);
        h.step(CACHE_FRAMES);
        let target = h.new_target(size);
        let mut shot = Shot::new(scenes::corner()).size(size.x, size.y).ssao(None);
        if let Some((position, extent)) = viewport {
            shot = shot.viewport(position, extent);
        }
        let camera = h.spawn_camera(&shot, target);
        h.step(CACHE_FRAMES);
        let before = ao_allocations(h);
        h.world_mut().entity_mut(camera).insert(settings.clone());
        h.step(CACHE_FRAMES);
        let rect = h
            .world_mut()
            .get::<Camera>(camera)
            .and_then(Camera::physical_viewport_rect)
            .unwrap_or(URect::from_corners(UVec2::ZERO, size));
        let added = added_since(&before, &ao_allocations(h));
        let mut expected = expected_allocations(&settings, rect, format.bytes_per_texel());
        expected.sort_by_key(|e| e.label);
        assert_allocations(&added, &expected, name);
        let bytes: u64 = expected.iter().map(|e| e.bytes).sum();
        let reserved: u64 = added.iter().map(|(_, size)| size).sum();
        let counted = settings.gpu_memory(rect, format).total();
        println!(
            "    {name}: gpu_memory {counted} bytes, {} allocations of {bytes} bytes \
             (the driver reserved {reserved})",
            added.len()
        );
        assert_eq!(
            counted, bytes,
            "{name}: gpu_memory counts {counted} bytes, the allocations take {bytes}"
        );
        h.world_mut().entity_mut(camera).remove::<MultiLayerSsao>();
        h.step(CACHE_FRAMES);
        let left = added_since(&before, &ao_allocations(h));
        assert!(
            left.is_empty(),
            "{name}: {left:?} left after removing the component"
        );
    }
    h.assert_no_render_errors("gpu memory");
}

/// With `layers.auto_count`, `gpu_memory` is an upper bound (the layers counted at their
/// maximum), and what a camera allocates once its count settles is exactly what the same
/// settings with the layers it captures take, plus the count's two 32-byte buffers (its
/// counts and their mappable copy, one `u32` per possible layer each). `corner` settles at
/// 2 layers in use, so 3 are captured of at most 8.
pub fn gpu_memory_with_automatic_layers(h: &mut Harness) {
    let format = *h.world_mut().resource::<AoTextureFormat>();
    let size = UVec2::new(160, 90);
    let settings = MultiLayerSsao {
        layers: DepthLayers {
            count: 8,
            auto_count: true,
            ..default()
        },
        resolution: AoResolution::Full,
        ..with_estimator(OcclusionEstimator::HORIZON)
    };
    h.spawn_scene(scenes::corner(), size, 0.0);
    h.step(CACHE_FRAMES);
    let target = h.new_target(size);
    let camera = h.spawn_camera(
        &Shot::new(scenes::corner()).size(size.x, size.y).ssao(None),
        target,
    );
    h.step(CACHE_FRAMES);
    let before = ao_allocations(h);
    h.world_mut().entity_mut(camera).insert(settings.clone());
    h.step(8 + CACHE_FRAMES);
    let in_use = h
        .diagnostic(&bevy_multilayer_ssao::diagnostics::LAYERS_IN_USE)
        .expect("no layer count reported") as u32;
    assert_eq!(in_use, 2, "corner settled at {in_use} layers in use");
    let captured = MultiLayerSsao {
        layers: DepthLayers {
            count: in_use + 1,
            auto_count: false,
            ..settings.layers
        },
        ..settings.clone()
    };
    let rect = URect::from_corners(UVec2::ZERO, size);
    let mut expected = expected_allocations(&captured, rect, format.bytes_per_texel());
    for label in [
        "multilayer_ssao_layer_coverage",
        "multilayer_ssao_layer_coverage_readback",
    ] {
        expected.push(ExpectedAllocation { label, bytes: 32 });
    }
    expected.sort_by_key(|e| e.label);
    let added = added_since(&before, &ao_allocations(h));
    assert_allocations(&added, &expected, "auto layers, settled");
    let bytes: u64 = expected.iter().map(|e| e.bytes).sum();
    let counted = captured.gpu_memory(rect, format).total();
    let bound = settings.gpu_memory(rect, format).total();
    println!(
        "    auto layers: {bytes} bytes allocated, gpu_memory {counted} for the 3 captured layers, {bound} for 8"
    );
    assert_eq!(
        counted + 64,
        bytes,
        "gpu_memory of the captured layers ({counted}) and the count's 64 bytes are not the {bytes} allocated"
    );
    assert!(
        bound >= bytes,
        "gpu_memory with layers.auto_count ({bound}) is below what is allocated ({bytes})"
    );
    h.assert_no_render_errors("gpu memory with automatic layers");
}

pub fn missing_prepass_renders_without_ao(h: &mut Harness) {
    let plain = h.render(Shot::new(scenes::showcase()).ssao(None));
    let camera = h.spawn(Shot::new(scenes::showcase()));
    h.world_mut().entity_mut(camera).remove::<NormalPrepass>();
    h.step(3);
    let frame = h.read_back(camera);
    h.assert_no_render_errors("missing prepass");
    assert!(
        frame.ao().iter().all(|ao| ao.is_nan()),
        "a camera without the normal prepass got ambient occlusion"
    );
    let worst = frame
        .color
        .iter()
        .zip(&plain.color)
        .map(|(a, b)| channel_diff(a, b))
        .max()
        .unwrap();
    assert!(
        worst <= 1,
        "without the prepass the image differs from the plain one by {worst}/255"
    );
}
