//! The measurements of AO over frames that are not one configuration's row: a short
//! camera path with a reference traced per frame (the error per frame, and in the pixels
//! each frame disoccludes), and the flicker of a still camera with TAA's jitter. The
//! still-camera rows after N accumulated frames are configurations (`temporal_nN`).

use bevy::{prelude::*, render::camera::TemporalJitter};
use bevy_multilayer_ssao::{
    MultiLayerSsao, ResetAoHistory,
    reference::{
        Estimator, Reference, ReferenceCache, ReferenceSettings, ReferenceView, Tracer, images,
    },
};

use crate::{
    args::Args,
    configs::{BALANCED, BEVY_HIGH, Method, TEMPORAL_PRESET},
    runner::{SceneSetup, apply_method, write_or_warn},
    support,
};

/// The flicker measure's name for `balanced` with accumulation.
pub(crate) const BALANCED_TEMPORAL: &str = "balanced_temporal";
/// The history length of the temporal rows, the path and the flicker measure: longer than
/// the 64 still frames measured, so those rows show the average of N frames.
pub(crate) const TEMPORAL_FRAMES: u32 = 64;
/// The built-in scenes a camera path goes through (or the one `--scene` names): the
/// nave, whose columns pass in front of the aisles and uncover them, and the still life,
/// whose objects pass in front of each other.
pub(crate) const PATH_SCENES: [&str; 2] = ["nave", "still_life"];
/// Frames on the camera path.
pub(crate) const PATH_FRAMES: usize = 12;
/// The path's sideways step per frame, as a fraction of the eye's distance to its target.
pub(crate) const PATH_STEP: f32 = 0.02;
/// The scene of the moving object: its pole slides over the floor.
pub(crate) const MOVING_SCENE: &str = "pole";
/// Where the moving object stands in [`MOVING_SCENE`] (the pole's centre).
const MOVING_OBJECT_AT: Vec3 = Vec3::new(0.0, 1.0, 0.0);
/// The pole's slide per frame along x: half its radius (0.1), so that every frame
/// uncovers a strip of the floor where its contact shadow was.
pub(crate) const MOVING_STEP: f32 = 0.05;
/// A pixel of the moving-object scene sees the object where its surface point lies above
/// the floor (y = 0) by more than this: far above the f32 error of a reconstructed point
/// a few units from the eye.
const ABOVE_FLOOR: f32 = 0.005;
/// Frames the camera rests at the path's start before it moves (the pipelines compile,
/// and the accumulated AO converges as it would for a camera that stood still).
const REST_FRAMES: usize = 16;
/// Frames whose frame-to-frame change the flicker measure averages.
pub(crate) const FLICKER_FRAMES: usize = 16;
/// A pixel is disoccluded where its surface, projected into the last frame, is not what
/// the last frame's reference saw there within this fraction of its view depth.
const DISOCCLUSION_TOLERANCE: f32 = 0.01;

/// One frame of the camera path: the RMSE of `balanced` without and with accumulation,
/// and of the temporal preset, over the pixels that see geometry, and over the pixels
/// this frame disoccluded.
pub(crate) struct PathFrame {
    pub(crate) single_rmse: f32,
    pub(crate) accumulated_rmse: f32,
    pub(crate) preset_rmse: f32,
    pub(crate) disoccluded: usize,
    pub(crate) single_disoccluded_rmse: Option<f32>,
    pub(crate) accumulated_disoccluded_rmse: Option<f32>,
    pub(crate) preset_disoccluded_rmse: Option<f32>,
    /// The pixels that see the moving object (0 on a camera path), and the three RMSEs
    /// over them.
    pub(crate) object: usize,
    pub(crate) single_object_rmse: Option<f32>,
    pub(crate) accumulated_object_rmse: Option<f32>,
    pub(crate) preset_object_rmse: Option<f32>,
}

/// The mean per-pixel change between consecutive frames of one configuration on one
/// scene, with TAA's jitter on a still camera.
pub(crate) struct Flicker {
    pub(crate) scene: String,
    pub(crate) config: &'static str,
    pub(crate) mean_change: f32,
}

/// What the temporal measurements found.
#[derive(Default)]
pub(crate) struct TemporalResults {
    /// Each path's scene and its frames.
    pub(crate) paths: Vec<(String, Vec<PathFrame>)>,
    /// The frames of the moving object, on a still camera.
    pub(crate) moving_object: Option<Vec<PathFrame>>,
    pub(crate) flicker: Vec<Flicker>,
}

/// Ours as the path and the flicker measure run it: `balanced` at the scene's radius,
/// with or without accumulation.
fn ours(radius: f32, accumulate: bool) -> MultiLayerSsao {
    MultiLayerSsao {
        radius,
        temporal_frames: if accumulate { TEMPORAL_FRAMES } else { 0 },
        ..MultiLayerSsao::BALANCED
    }
}

/// The temporal preset ([`MultiLayerSsao::TEMPORAL`]) at the scene's radius.
fn temporal_preset(radius: f32) -> MultiLayerSsao {
    MultiLayerSsao {
        radius,
        ..MultiLayerSsao::TEMPORAL
    }
}

/// Puts `method` on `camera` in place of whatever AO it had, with a fresh history.
fn put(app: &mut App, camera: Entity, method: &Method, radius: f32) {
    apply_method(app, camera, method, radius);
    app.world_mut().entity_mut(camera).insert(ResetAoHistory);
}

/// Renders one frame per entry of `before_frame` (which sets up that frame) and returns
/// the AO capture of each, every capture read back from its own frame.
fn stream_captures(
    app: &mut App,
    capture: &Handle<Image>,
    frames: usize,
    mut before_frame: impl FnMut(&mut App, usize),
) -> Vec<Vec<f32>> {
    let mut pending = Vec::new();
    for i in 0..frames {
        before_frame(app, i);
        pending.push(support::request_readback(app, capture, 4));
        support::pump(app);
    }
    support::collect_readbacks(app, pending)
        .iter()
        .map(|bytes| support::r32_floats(bytes))
        .collect()
}

/// The camera's pose on frame `i` of the path: the eye and its target moved sideways
/// together, so near objects pass in front of far ones and uncover what they hid.
fn path_pose(setup: &SceneSetup, i: usize) -> Transform {
    let forward = setup.target - setup.eye;
    let side = forward.cross(Vec3::Y).normalize_or(Vec3::X);
    let offset = side * forward.length() * PATH_STEP * (i as f32 - (PATH_FRAMES - 1) as f32 / 2.0);
    Transform::from_translation(setup.eye + offset).looking_at(setup.target + offset, Vec3::Y)
}

/// What moves from frame to frame of a path.
#[derive(Clone, Copy)]
pub(crate) enum Motion {
    /// The camera, along [`path_pose`].
    Camera,
    /// This mesh, [`MOVING_STEP`] along x per frame, before a still camera.
    Object(Entity),
}

/// The object's place on frame `i`: centred on [`MOVING_OBJECT_AT`] over the path.
fn object_at(i: usize) -> Vec3 {
    MOVING_OBJECT_AT + Vec3::X * MOVING_STEP * (i as f32 - (PATH_FRAMES - 1) as f32 / 2.0)
}

impl Motion {
    /// The moving object of [`MOVING_SCENE`], loaded in `app`: its pole.
    pub(crate) fn moving_object(app: &mut App) -> Self {
        let world = app.world_mut();
        let object = world
            .query::<(Entity, &Transform, &Mesh3d)>()
            .iter(world)
            .find(|(_, transform, _)| transform.translation == MOVING_OBJECT_AT)
            .map(|(entity, ..)| entity)
            .expect("the moving-object scene has its pole");
        Motion::Object(object)
    }

    /// Sets frame `i`'s pose, and returns the camera's.
    fn pose(self, app: &mut App, camera: Entity, setup: &SceneSetup, i: usize) -> Transform {
        let pose = match self {
            Motion::Camera => path_pose(setup, i),
            Motion::Object(object) => {
                let moved = Transform::from_translation(object_at(i));
                let world = app.world_mut();
                *world.get_mut::<Transform>(object).unwrap() = moved;
                // What the reference reads, before the next update propagates it.
                *world.get_mut::<GlobalTransform>(object).unwrap() = moved.into();
                Transform::from_translation(setup.eye).looking_at(setup.target, Vec3::Y)
            }
        };
        *app.world_mut().get_mut::<Transform>(camera).unwrap() = pose;
        pose
    }
}

/// The frames of a path (a camera path, or the moving object before a still camera):
/// `balanced` without and with accumulation and the temporal preset each rest at frame 0
/// and then render the path's frames; each frame's reference is traced (or read from
/// `cache`) from the geometry and view it was rendered with, and compared over the
/// geometry, the pixels each frame disoccludes and, for the object, the pixels that see it.
pub(crate) fn run_motion(
    app: &mut App,
    camera: Entity,
    capture: &Handle<Image>,
    setup: &SceneSetup,
    args: &Args,
    cache: &ReferenceCache,
    motion: Motion,
) -> Vec<PathFrame> {
    let mut runs = Vec::new();
    let methods = [
        ours(setup.radius, false),
        ours(setup.radius, true),
        temporal_preset(setup.radius),
    ];
    for settings in methods {
        put(app, camera, &Method::Ours(settings), setup.radius);
        motion.pose(app, camera, setup, 0);
        for _ in 0..REST_FRAMES {
            support::pump(app);
        }
        let aos = stream_captures(app, capture, PATH_FRAMES, |app, i| {
            motion.pose(app, camera, setup, i);
        });
        runs.push(aos);
    }
    let settings = ReferenceSettings {
        radius: setup.radius,
        samples: args.spp,
        estimator: Estimator::Cosine,
    };
    // One geometry (and tracer, built on the first cache miss) for a camera path; one
    // per frame for a moving object.
    let mut geometry = None;
    let mut tracer = None;
    let mut views = Vec::new();
    let mut references = Vec::new();
    for i in 0..PATH_FRAMES {
        let pose = motion.pose(app, camera, setup, i);
        let view = ReferenceView::from_camera(
            app.world().get::<Camera>(camera).unwrap(),
            &GlobalTransform::from(pose),
        )
        .expect("the camera has no size");
        if geometry.is_none() || matches!(motion, Motion::Object(_)) {
            geometry = Some(bevy_multilayer_ssao::reference::scene_geometry(
                app.world_mut(),
            ));
            tracer = None;
        }
        let geometry = geometry.as_ref().unwrap();
        references.push(cache.get_or_render(
            geometry,
            || {
                tracer
                    .take()
                    .unwrap_or_else(|| Tracer::from_geometry(geometry))
            },
            &view,
            &settings,
            true,
        ));
        views.push(view);
    }
    let dir = args.out.join(&setup.name);
    let prefix = match motion {
        Motion::Camera => "path",
        Motion::Object(_) => "moving",
    };
    for (i, reference) in references.iter().enumerate() {
        let write = |name: &str, ao: &[f32]| {
            let file = dir.join(format!("{prefix}_{i:02}_{name}.png"));
            write_or_warn(images::write_ao_png(&file, args.size, ao));
        };
        write("reference", &reference.ao);
        write("single", &runs[0][i]);
        write("accumulated", &runs[1][i]);
        write("preset_temporal", &runs[2][i]);
    }
    (0..PATH_FRAMES)
        .map(|i| {
            let (view, reference) = (&views[i], &references[i]);
            let geometry_pixels: Vec<usize> = (0..reference.ao.len())
                .filter(|&p| !reference.is_sky(p))
                .collect();
            let disoccluded: Vec<usize> = if i == 0 {
                Vec::new()
            } else {
                geometry_pixels
                    .iter()
                    .copied()
                    .filter(|&p| disoccluded(view, reference, &views[i - 1], &references[i - 1], p))
                    .collect()
            };
            let object: Vec<usize> = match motion {
                Motion::Camera => Vec::new(),
                Motion::Object(_) => geometry_pixels
                    .iter()
                    .copied()
                    .filter(|&p| {
                        let pixel = UVec2::new(p as u32 % view.size.x, p as u32 / view.size.x);
                        view.point_at(pixel, reference.view_depth[p]).y > ABOVE_FLOOR
                    })
                    .collect(),
            };
            let rmse = |ao: &[f32], pixels: &[usize]| {
                (!pixels.is_empty()).then(|| {
                    let sum: f32 = pixels
                        .iter()
                        .map(|&p| (ao[p] - reference.ao[p]).powi(2))
                        .sum();
                    (sum / pixels.len() as f32).sqrt()
                })
            };
            PathFrame {
                single_rmse: rmse(&runs[0][i], &geometry_pixels).unwrap_or(0.0),
                accumulated_rmse: rmse(&runs[1][i], &geometry_pixels).unwrap_or(0.0),
                preset_rmse: rmse(&runs[2][i], &geometry_pixels).unwrap_or(0.0),
                disoccluded: disoccluded.len(),
                single_disoccluded_rmse: rmse(&runs[0][i], &disoccluded),
                accumulated_disoccluded_rmse: rmse(&runs[1][i], &disoccluded),
                preset_disoccluded_rmse: rmse(&runs[2][i], &disoccluded),
                object: object.len(),
                single_object_rmse: rmse(&runs[0][i], &object),
                accumulated_object_rmse: rmse(&runs[1][i], &object),
                preset_object_rmse: rmse(&runs[2][i], &object),
            }
        })
        .collect()
}

/// Whether pixel `p` of a frame sees a surface the previous frame did not: its point,
/// projected into the previous view, lands off screen, or at a depth outside the range
/// of the previous frame's 2 × 2 pixel centres around it (widened by
/// [`DISOCCLUSION_TOLERANCE`]), which a continuous surface seen in both frames spans.
fn disoccluded(
    view: &ReferenceView,
    reference: &Reference,
    previous_view: &ReferenceView,
    previous: &Reference,
    p: usize,
) -> bool {
    let pixel = UVec2::new(p as u32 % view.size.x, p as u32 / view.size.x);
    let point = view.point_at(pixel, reference.view_depth[p]);
    let Some((position, depth)) = previous_view.project(point) else {
        return true;
    };
    let size = previous_view.size.as_ivec2();
    let corner = (position - 0.5).floor().as_ivec2();
    let depths: Vec<f32> = [IVec2::ZERO, IVec2::X, IVec2::Y, IVec2::ONE]
        .into_iter()
        .map(|offset| corner + offset)
        .filter(|q| q.cmpge(IVec2::ZERO).all() && q.cmplt(size).all())
        .map(|q| (q.y * size.x + q.x) as usize)
        .filter(|&q| !previous.is_sky(q))
        .map(|q| previous.view_depth[q])
        .collect();
    let (low, high) = depths
        .iter()
        .fold((f32::MAX, f32::MIN), |(lo, hi), &z| (lo.min(z), hi.max(z)));
    depths.is_empty()
        || depth < low * (1.0 - DISOCCLUSION_TOLERANCE)
        || depth > high * (1.0 + DISOCCLUSION_TOLERANCE)
}

/// The configurations the flicker measure compares: `balanced` without and with
/// accumulation, the temporal preset, and Bevy's SSAO High, all with TAA's jitter.
fn flicker_methods(radius: f32) -> [(&'static str, Method); 4] {
    [
        (BALANCED, Method::Ours(ours(radius, false))),
        (BALANCED_TEMPORAL, Method::Ours(ours(radius, true))),
        (TEMPORAL_PRESET, Method::Ours(temporal_preset(radius))),
        (
            BEVY_HIGH,
            Method::Bevy(bevy::pbr::ScreenSpaceAmbientOcclusionQualityLevel::High),
        ),
    ]
}

/// The first 8 points of the Halton sequence in bases 2 and 3, which Bevy's TAA cycles
/// through as its jitter (centred on the pixel).
const TAA_HALTON: [(f32, f32); 8] = [
    (1.0 / 2.0, 1.0 / 3.0),
    (1.0 / 4.0, 2.0 / 3.0),
    (3.0 / 4.0, 1.0 / 9.0),
    (1.0 / 8.0, 4.0 / 9.0),
    (5.0 / 8.0, 7.0 / 9.0),
    (3.0 / 8.0, 2.0 / 9.0),
    (7.0 / 8.0, 5.0 / 9.0),
    (1.0 / 16.0, 8.0 / 9.0),
];

/// The jitter of frame `i`, as Bevy's TAA sets it.
fn taa_jitter(i: usize) -> Vec2 {
    let (x, y) = TAA_HALTON[i % TAA_HALTON.len()];
    Vec2::new(x, y) - 0.5
}

/// The mean per-pixel change of the AO between consecutive frames of a still camera with
/// TAA's jitter, over the pixels that see geometry (`sky` marks the others), for each of
/// [`flicker_methods`].
pub(crate) fn measure_flicker(
    app: &mut App,
    camera: Entity,
    capture: &Handle<Image>,
    setup: &SceneSetup,
    sky: &[bool],
) -> Vec<Flicker> {
    let mut flicker = Vec::new();
    for (config, method) in flicker_methods(setup.radius) {
        put(app, camera, &method, setup.radius);
        app.world_mut()
            .entity_mut(camera)
            .insert(TemporalJitter::default());
        let mut frame = 0;
        let mut jitter = |app: &mut App| {
            app.world_mut()
                .get_mut::<TemporalJitter>(camera)
                .unwrap()
                .offset = taa_jitter(frame);
            frame += 1;
        };
        for _ in 0..REST_FRAMES {
            jitter(app);
            support::pump(app);
        }
        let aos = stream_captures(app, capture, FLICKER_FRAMES + 1, |app, _| jitter(app));
        let pixels: Vec<usize> = (0..sky.len()).filter(|&p| !sky[p]).collect();
        let total: f32 = aos
            .windows(2)
            .map(|pair| {
                pixels
                    .iter()
                    .map(|&p| (pair[1][p] - pair[0][p]).abs())
                    .sum::<f32>()
            })
            .sum();
        flicker.push(Flicker {
            scene: setup.name.clone(),
            config,
            mean_change: total / (pixels.len() * FLICKER_FRAMES).max(1) as f32,
        });
        app.world_mut()
            .entity_mut(camera)
            .remove::<TemporalJitter>();
    }
    flicker
}
