//! Depth layers and the border against the ray-traced reference: what they recover
//! (hidden occluders, halos, the screen's edges), and that they change nothing where the
//! scene has nothing behind its first surface.

use bevy_multilayer_ssao::{
    AoBlur, AoDebugView, AoResolution, AoTextureFormat, DepthLayers, LayerBorder, LayerCapture,
    MultiLayerSsao, OcclusionEstimator,
    reference::metrics::{self, Bands, Metrics},
};

use crate::{
    ao::assert_finite_unit,
    harness::{Frame, Harness, Shot},
    reference::{mse_difference, render_with_reference},
    scenes::{self, Panel},
};

/// The default preset with `layers` layers and `border`, and HBAO's horizons
/// ([`OcclusionEstimator::HORIZON`]), which read every layer without their facing (the
/// default estimator reads only the first).
fn layered(layers: u32, border: LayerBorder) -> MultiLayerSsao {
    MultiLayerSsao {
        layers: DepthLayers {
            count: layers,
            border,
            ..DepthLayers::default()
        },
        estimator: OcclusionEstimator::HORIZON,
        ..MultiLayerSsao::default()
    }
}

/// The bitmask, the estimator that counts what the layers occupy, with `layers` layers
/// and no border, otherwise the default preset.
fn bitmask_layers(layers: u32) -> MultiLayerSsao {
    MultiLayerSsao {
        estimator: OcclusionEstimator::VISIBILITY_BITMASK,
        ..layered(layers, LayerBorder::NONE)
    }
}

/// The metrics of 1 and 3 layers ([`bitmask_layers`]) with a pole before a crease.
fn pillar_metrics(h: &mut Harness) -> (Metrics, Metrics) {
    let (frames, reference) = render_with_reference(
        h,
        scenes::pole_before_crease(),
        &[bitmask_layers(1), bitmask_layers(3)],
    );
    let bands = Bands::new(&reference);
    let one = metrics::compare(&frames[0], &reference, &bands);
    let three = metrics::compare(&frames[1], &reference, &bands);
    println!(
        "    pole before crease RMSE, 1 layer / 3 layers: all {:.4} / {:.4}, hidden {:?} / {:?}, halo {:?} / {:?}",
        one.rmse, three.rmse, one.rmse_hidden, three.rmse_hidden, one.rmse_halo, three.rmse_halo
    );
    (one, three)
}

/// Behind the pole, three layers (its front, its back, the wall) see the wall above the
/// crease that a single layer cannot: at most half the single-layer error there.
pub fn three_layers_halve_the_hidden_occluder_error(h: &mut Harness) {
    let (one, three) = pillar_metrics(h);
    let (one, three) = (
        one.rmse_hidden.expect("the pole hides no occluder"),
        three.rmse_hidden.unwrap(),
    );
    assert!(
        three <= 0.5 * one,
        "hidden-occluder band RMSE: 3 layers {three:.4}, 1 layer {one:.4}"
    );
}

/// Around the pole's silhouette, far in front of the wall, three layers have measurably
/// less error than one: their MSE difference in the halo band exceeds four standard
/// errors of the reference's noise ([`mse_difference`]).
pub fn three_layers_reduce_the_halo(h: &mut Harness) {
    let (frames, reference) = render_with_reference(
        h,
        scenes::pole_before_crease(),
        &[bitmask_layers(1), bitmask_layers(3)],
    );
    let halo = Bands::new(&reference).halo;
    let (gain, standard_error) = mse_difference(&frames[0], &frames[1], &reference, &halo);
    println!(
        "    halo band: MSE of 1 layer − 3 layers {gain:.6}, standard error {standard_error:.6}"
    );
    assert!(
        gain > 4.0 * standard_error,
        "halo band: three layers do not measurably lower the MSE ({gain}, standard error {standard_error})"
    );
}

/// A box just past the left edge: with `layers.border = Auto` its occlusion reaches the
/// edge pixels; without a border it changes nothing (it is in no pixel).
pub fn border_sees_an_occluder_past_the_edge(h: &mut Harness) {
    let settings = |border| MultiLayerSsao {
        radius: 1.0,
        layers: DepthLayers {
            border,
            ..DepthLayers::default()
        },
        ..MultiLayerSsao::default()
    };
    let render =
        |h: &mut Harness, scene, border| h.render(Shot::new(scene).ssao(Some(settings(border))));
    let empty = render(h, scenes::plane(), LayerBorder::NONE);
    let no_border = render(h, scenes::box_past_the_left_edge(), LayerBorder::NONE);
    let auto = render(h, scenes::box_past_the_left_edge(), LayerBorder::Auto);
    let empty_auto = render(h, scenes::plane(), LayerBorder::Auto);
    assert_finite_unit(&auto, "border auto");
    let (_, max) = no_border.ao_difference(&empty);
    assert!(
        max < 1e-3,
        "without a border the off-screen box changed the AO by up to {max}"
    );
    // The darkening the box adds to the 4 leftmost columns.
    let width = auto.size.x as usize;
    let darkest = (0..auto.ao().len())
        .filter(|i| i % width < 4)
        .map(|i| empty_auto.ao()[i] - auto.ao()[i])
        .fold(0.0f32, f32::max);
    println!("    the box past the edge darkens the edge by up to {darkest:.3} with border = Auto");
    assert!(
        darkest > 0.05,
        "with border = Auto the box past the edge darkens the edge by only {darkest}"
    );
}

/// On the corridor, whose walls and pilasters run past every edge, `layers.border = Auto` keeps
/// the error near the edges within 1.15 × the error inside.
pub fn border_keeps_the_edges_as_accurate_as_the_interior(h: &mut Harness) {
    let (frames, reference) = render_with_reference(
        h,
        scenes::corridor(),
        &[layered(1, LayerBorder::NONE), layered(1, LayerBorder::Auto)],
    );
    let bands = Bands::new(&reference);
    let interior: Vec<bool> = bands
        .geometry
        .iter()
        .zip(&bands.border)
        .map(|(g, b)| *g && !*b)
        .collect();
    let rmse = |ao: &[f32], mask: &[bool]| metrics::masked_rmse(ao, &reference.ao, mask).unwrap();
    let (edge_none, inside_none) = (rmse(&frames[0], &bands.border), rmse(&frames[0], &interior));
    let (edge_auto, inside_auto) = (rmse(&frames[1], &bands.border), rmse(&frames[1], &interior));
    println!(
        "    corridor RMSE, border band / interior: no border {edge_none:.4} / {inside_none:.4}, auto {edge_auto:.4} / {inside_auto:.4}"
    );
    // The baseline must be measurably worse, or the border might do nothing: four
    // standard errors of the reference's noise ([`mse_difference`]).
    let (gain, standard_error) = mse_difference(&frames[0], &frames[1], &reference, &bands.border);
    println!(
        "    border band: MSE without border − with it {gain:.6}, standard error {standard_error:.6}"
    );
    assert!(
        gain > 4.0 * standard_error,
        "without a border the border band's RMSE ({edge_none:.4}) is not measurably above the one with it ({edge_auto:.4})"
    );
    assert!(
        edge_auto <= 1.15 * inside_auto,
        "border = Auto: border band RMSE {edge_auto:.4} > 1.15 × interior {inside_auto:.4}"
    );
}

/// Where nothing lies behind the first surface, more layers change nothing: on the plane
/// (8 layers) and in the corner (2), within 1e-3 of one layer, with every estimator. The
/// corner's floor runs on behind the wall, in the second layer, but in the floor's own
/// plane, where the floor pixels' hemispheres end, and behind the wall pixels' ones. The
/// layer-aware estimators take the wall, whose next layer is that floor and not a back
/// face, as deep as their thickness but no deeper than that floor: what this cuts off lies
/// below the floor's plane, where no hemisphere reaches either.
pub fn extra_layers_change_nothing_without_depth_complexity(h: &mut Harness) {
    for estimator in OcclusionEstimator::ALL {
        let settings = |layers| MultiLayerSsao {
            estimator,
            ..layered(layers, LayerBorder::NONE)
        };
        for (scene, layers) in [(scenes::plane(), 8), (scenes::corner(), 2)] {
            let name = format!("{}, {}", scene.name, estimator.name());
            let one = h.render(Shot::new(scene.clone()).ssao(Some(settings(1))));
            let more = h.render(Shot::new(scene).ssao(Some(settings(layers))));
            let (mean, max) = one.ao_difference(&more);
            assert!(
                max < 1e-3,
                "{name}: {layers} layers differ from one by up to {max} (mean {mean})"
            );
        }
    }
}

/// The layer debug views show what the layers hold: the plane's first layer, an empty
/// second one, and the border at half brightness around the viewport.
pub fn layer_debug_views_show_the_layers(h: &mut Harness) {
    use bevy::prelude::*;
    let view = |h: &mut Harness, debug_view| {
        // Full resolution: in Half and Dual the views show the half-resolution layers,
        // one pixel of each 2 × 2.
        let settings = MultiLayerSsao {
            resolution: AoResolution::Full,
            ..layered(2, LayerBorder::Pixels(16))
        };
        h.render(
            Shot::new(scenes::plane())
                .ssao(Some(settings))
                .debug_view(debug_view),
        )
    };
    let first = view(h, AoDebugView::DepthLayer(0));
    // Layer 0 is the plane at every pixel's centre, shown as 1 / (1 + z / 8R) of its view
    // depth z: the plane's point on the pixel's centre ray, in closed form. The shade
    // reaches the test through the AO format, within one step of the value (twice the
    // rounding), plus the depth buffer's f32 rounding (about 1e-7 relative).
    let step = format_step(h);
    let scene = scenes::plane();
    let forward = scene.camera_transform().forward().as_vec3();
    let radius = MultiLayerSsao::default().radius;
    let mut worst = 0.0f32;
    for y in 0..first.ao_size.y {
        for x in 0..first.ao_size.x {
            let ray = first.viewport_ray(Vec2::new(x as f32, y as f32) + 0.5);
            let t = ray
                .intersect_plane(Vec3::ZERO, InfinitePlane3d::new(Vec3::Y))
                .expect("a pixel of the plane view misses the plane");
            let z = (ray.get_point(t) - scene.eye).dot(forward);
            let expected = 1.0 / (1.0 + z / (8.0 * radius));
            let shown = first.ao_at(UVec2::new(x, y));
            worst = worst.max((shown - expected).abs() / expected);
        }
    }
    println!("    layer 0 of the plane: largest relative error of its shade {worst:.2e}");
    assert!(
        worst <= step + 1e-6,
        "layer 0 of the plane is {worst} (relative) from the plane's shade"
    );
    let second = view(h, AoDebugView::DepthLayer(1));
    assert!(
        second.ao().iter().all(|v| *v == 0.0),
        "layer 1 of the plane is not empty"
    );
    let border = view(h, AoDebugView::Border);
    let (w, rows) = (border.size.x as usize, border.size.y as usize);
    // The middle row sees the floor at one view depth across the frame: the leftmost
    // pixel is in the border (16 px of 192 scaled onto 160), at half the centre's level.
    let edge = border.ao()[rows / 2 * w];
    let centre = border.ao()[rows / 2 * w + w / 2];
    assert!(
        centre > 0.0 && (edge / centre - 0.5).abs() < 0.05,
        "border view: edge {edge}, centre {centre}"
    );
}

/// A skinned box moved by its joint and a morphed box moved by its morph target are
/// peeled where they are drawn: their second layer (the box's back faces) equals that of
/// a static box at the same place, also on a camera with a motion vector prepass (which
/// changes the mesh bind group Bevy binds for them), with either capture.
pub fn skinned_and_morphed_meshes_are_peeled(h: &mut Harness) {
    use bevy::{
        mesh::{
            VertexAttributeValues,
            morph::{MeshMorphWeights, MorphAttributes},
            skinning::{SkinnedMesh, SkinnedMeshInverseBindposes},
        },
        prelude::*,
    };

    let offset = Vec3::new(0.6, 1.2, 0.5);
    let box_mesh = || Mesh::from(Cuboid::new(0.6, 0.6, 0.6));
    let mut render = |what: &str, motion_vectors: bool, layer_capture| {
        let base = layered(2, LayerBorder::NONE);
        let settings = MultiLayerSsao {
            resolution: bevy_multilayer_ssao::AoResolution::Full,
            layers: DepthLayers {
                capture: layer_capture,
                ..base.layers
            },
            ..base
        };
        let camera = h.spawn(
            Shot::new(scenes::plane())
                .ssao(Some(settings.clone()))
                .debug_view(AoDebugView::DepthLayer(1)),
        );
        let world = h.world_mut();
        if motion_vectors {
            world
                .entity_mut(camera)
                .insert(bevy::core_pipeline::prepass::MotionVectorPrepass);
        }
        let material = world
            .resource_mut::<Assets<StandardMaterial>>()
            .add(StandardMaterial::default());
        let mut mesh = box_mesh();
        let vertices = mesh.count_vertices();
        let mut extra = vec![];
        let object = match what {
            "static" => world
                .spawn((Transform::from_translation(offset), Visibility::default()))
                .id(),
            "skinned" => {
                mesh.insert_attribute(
                    Mesh::ATTRIBUTE_JOINT_INDEX,
                    VertexAttributeValues::Uint16x4(vec![[0; 4]; vertices]),
                );
                mesh.insert_attribute(
                    Mesh::ATTRIBUTE_JOINT_WEIGHT,
                    vec![[1.0f32, 0.0, 0.0, 0.0]; vertices],
                );
                let joint = world.spawn(Transform::from_translation(offset)).id();
                extra.push(joint);
                let inverse_bindposes = world
                    .resource_mut::<Assets<SkinnedMeshInverseBindposes>>()
                    .add(SkinnedMeshInverseBindposes::from(vec![Mat4::IDENTITY]));
                world
                    .spawn((
                        Transform::IDENTITY,
                        Visibility::default(),
                        SkinnedMesh {
                            inverse_bindposes,
                            joints: vec![joint],
                        },
                    ))
                    .id()
            }
            _ => {
                mesh.set_morph_targets(vec![
                    MorphAttributes::new(offset, Vec3::ZERO, Vec3::ZERO);
                    vertices
                ]);
                world
                    .spawn((
                        Transform::IDENTITY,
                        Visibility::default(),
                        MeshMorphWeights::Value { weights: vec![1.0] },
                    ))
                    .id()
            }
        };
        let mesh = world.resource_mut::<Assets<Mesh>>().add(mesh);
        world
            .entity_mut(object)
            .insert((Mesh3d(mesh), MeshMaterial3d(material)));
        h.step(3);
        let frame = h.read_back(camera);
        h.assert_no_render_errors(what);
        if layer_capture == LayerCapture::SinglePass {
            assert_single_pass_list(h, what);
        }
        for entity in extra.into_iter().chain([object]) {
            h.world_mut().despawn(entity);
        }
        frame
    };
    let fixed = render("static", false, LayerCapture::DepthPeeling);
    let back_faces = fixed.ao().iter().filter(|v| **v > 0.0).count();
    assert!(
        back_faces > 100,
        "the static box has only {back_faces} pixels in layer 1"
    );
    for capture in [LayerCapture::DepthPeeling, LayerCapture::SinglePass] {
        for (what, motion_vectors) in [
            ("static", false),
            ("skinned", false),
            ("morphed", false),
            ("skinned", true),
            ("morphed", true),
        ] {
            if capture == LayerCapture::DepthPeeling && what == "static" {
                continue;
            }
            let frame = render(what, motion_vectors, capture);
            let (max, mean) = frame.ao_difference(&fixed);
            assert!(
                max < 2e-3,
                "{what} box ({capture:?}, motion vectors {motion_vectors}): layer 1 differs from the peeled static box's by up to {max} (mean {mean})"
            );
        }
    }
}

/// Mean absolute AO difference of two frames.
fn mean_difference(a: &Frame, b: &Frame) -> f32 {
    a.ao_difference(b).1
}

/// A masked surface and the same surface cut to its mask differ only where a pixel centre
/// falls exactly on the mask's edge (a texel boundary, where the filtered alpha crosses
/// the cutoff at the cut's height): a few pixels of one row, against the hundreds the
/// missing part adds when drawn solid. A tenth of the solid part's effect is far above
/// the first and far below the second.
const MASK_EDGE_SHARE: f32 = 0.1;

/// Behind the pole lies the wall's lower 0.6, removed by an alpha mask: the layers behind
/// the first must see through it as through a wall cut there, not as a solid wall.
pub fn masked_holes_occlude_nothing_in_deeper_layers(h: &mut Harness) {
    let settings = layered(3, LayerBorder::NONE);
    let mut render = |kind| {
        let frame =
            h.render(Shot::new(scenes::pole_before_masked_wall(kind)).ssao(Some(settings.clone())));
        assert_finite_unit(&frame, &format!("{kind:?} wall"));
        frame
    };
    let (masked, cut, solid) = (
        render(Panel::MaskedHole),
        render(Panel::Cut),
        render(Panel::Solid),
    );
    let masked_vs_cut = mean_difference(&masked, &cut);
    let solid_vs_cut = mean_difference(&solid, &cut);
    println!(
        "    wall behind the pole, mean AO difference to the cut wall: masked {masked_vs_cut:.5}, solid {solid_vs_cut:.5}"
    );
    // The solid lower wall must matter, or the comparison shows nothing.
    assert!(
        solid_vs_cut > 1e-3,
        "the solid lower wall changes the AO by only {solid_vs_cut} on average"
    );
    assert!(
        masked_vs_cut <= MASK_EDGE_SHARE * solid_vs_cut,
        "the masked wall differs from the cut one by {masked_vs_cut} on average, the solid one by {solid_vs_cut}: the layers peel the hole as solid"
    );
}

/// The border, for a panel past the left edge: the AO it gives each kind of panel.
fn border_render(h: &mut Harness, kind: Panel) -> Frame {
    let settings = MultiLayerSsao {
        radius: 1.0,
        layers: DepthLayers {
            border: LayerBorder::Auto,
            ..DepthLayers::default()
        },
        ..MultiLayerSsao::default()
    };
    let frame = h.render(Shot::new(scenes::panel_past_the_left_edge(kind)).ssao(Some(settings)));
    assert_finite_unit(&frame, &format!("{kind:?} panel past the edge"));
    frame
}

/// How much `frame` darkens the 4 leftmost columns against `base`, at most.
fn edge_darkening(frame: &Frame, base: &Frame) -> f32 {
    let width = frame.size.x as usize;
    (0..frame.ao().len())
        .filter(|i| i % width < 4)
        .map(|i| base.ao()[i] - frame.ao()[i])
        .fold(0.0f32, f32::max)
}

/// A panel past the left edge whose lower half an alpha mask removes: the border sees it
/// as the panel cut to its upper half (which lies beyond the radius of the floor at the
/// edge), not as the solid panel, which darkens the edge.
pub fn masked_holes_occlude_nothing_in_the_border(h: &mut Harness) {
    let none = border_render(h, Panel::None);
    let (masked, cut, solid) = (
        border_render(h, Panel::MaskedHole),
        border_render(h, Panel::Cut),
        border_render(h, Panel::Solid),
    );
    let (masked, cut, solid) = (
        edge_darkening(&masked, &none),
        edge_darkening(&cut, &none),
        edge_darkening(&solid, &none),
    );
    println!("    edge darkening by the panel: masked {masked:.4}, cut {cut:.4}, solid {solid:.4}");
    assert!(
        solid > 0.05,
        "the solid panel darkens the edge by only {solid}"
    );
    assert!(
        (masked - cut).abs() <= MASK_EDGE_SHARE * solid,
        "the masked panel darkens the edge by {masked}, the cut one by {cut}, the solid one by {solid}: the border peels the hole as solid"
    );
}

/// Layer 0 in the border draws what the prepass would: a single-sided panel turned away
/// from the camera is culled there, and changes the AO no more than no panel (within
/// 1e-3, the R16Float AO's rounding near 1 being 2⁻¹¹); turned toward it, it darkens the
/// edge.
pub fn border_culls_the_faces_the_prepass_culls(h: &mut Harness) {
    let none = border_render(h, Panel::None);
    let back = border_render(h, Panel::BackFacing);
    let front = border_render(h, Panel::Solid);
    let (max, _) = back.ao_difference(&none);
    let front = edge_darkening(&front, &none);
    println!(
        "    panel past the edge: back-facing changes AO by {max:.4}, front-facing darkens by {front:.4}"
    );
    assert!(
        front > 0.05,
        "the front-facing panel darkens the edge by only {front}"
    );
    assert!(
        max <= 1e-3,
        "the back-facing panel, which the prepass culls, changes the AO by up to {max}"
    );
}

/// Set in the child processes that [`in_child_with_async_pipelines`] starts, whose app
/// compiles pipelines asynchronously.
pub const ASYNC_PIPELINES_ENV: &str = "MLSSAO_TEST_ASYNC_PIPELINES";

/// Whether the case `name` is to run here ([`in_child`]): in a child whose app compiles
/// pipelines asynchronously, as a game's does.
pub fn in_child_with_async_pipelines(name: &str) -> bool {
    in_child(ASYNC_PIPELINES_ENV, "asynchronous pipelines", name)
}

/// Whether the case `name` is to run here: true in a child process of this test binary
/// started with the environment variable `env` set (which [`Harness::new`] reads), for
/// what `what` names. In the suite's own process it starts that child for `name` and
/// returns false once the child has passed, having run exactly that one case (a renamed
/// case would otherwise run nothing there and pass).
pub fn in_child(env: &str, what: &str, name: &str) -> bool {
    if std::env::var_os(env).is_some() {
        return true;
    }
    let output = std::process::Command::new(std::env::current_exe().unwrap())
        .env(env, "1")
        .arg(name)
        .output()
        .expect("the test binary did not start again");
    let stdout = String::from_utf8_lossy(&output.stdout);
    for line in stdout.lines().filter(|line| line.starts_with("    ")) {
        println!("{line}");
    }
    assert!(
        output.status.success(),
        "the child with {what} failed ({}):\n{stdout}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        stdout.contains(&format!("test {name} ... ok")) && stdout.contains(" 1 passed; 0 failed"),
        "the child with {what} did not run exactly {name}:\n{stdout}"
    );
    false
}

/// While some of the peel's pipelines compile (asynchronously, as in a game), the layers
/// miss the meshes they draw: each frame after layers are switched on must show either
/// the single-layer AO or the complete layered one, and at least one frame the former
/// (else the compilation was not seen and the case shows nothing). Three layers reach the
/// wall hidden behind the pole (their pipelines compiled earlier); a box just past the
/// left edge, seen only by the border, has a vertex layout (no UVs) the peel has not drawn
/// yet, so its pipeline compiles after the switch. Runs in a child process
/// ([`in_child_with_async_pipelines`]).
pub fn first_frames_after_enabling_layers_are_never_stale(h: &mut Harness) {
    if !in_child_with_async_pipelines("layers::first_frames_after_enabling_layers_are_never_stale")
    {
        return;
    }
    let layers = layered(3, LayerBorder::Auto);
    let camera = h.spawn(Shot::new(scenes::pole_before_crease()).ssao(Some(layers.clone())));
    h.step_until_pipelines_are_ready(2000);
    h.world_mut()
        .entity_mut(camera)
        .insert(layered(1, LayerBorder::NONE));
    spawn_box_of_a_new_layout_past_the_edge(h);
    h.step_until_pipelines_are_ready(2000);
    let single = h.read_ao(camera);
    h.world_mut().entity_mut(camera).insert(layers);
    let mut frames = Vec::new();
    for _ in 0..20 {
        frames.push(h.read_ao(camera));
    }
    h.step_until_pipelines_are_ready(2000);
    let layered_ao = h.read_ao(camera);
    h.assert_no_render_errors("layers switched on");
    let difference = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max)
    };
    assert!(
        difference(&single, &layered_ao) > 0.05,
        "three layers and a border do not change this scene's AO"
    );
    let mut fallbacks = 0;
    for (i, frame) in frames.iter().enumerate() {
        let (to_single, to_layered) = (difference(frame, &single), difference(frame, &layered_ao));
        assert!(
            to_single <= 1e-3 || to_layered <= 1e-3,
            "frame {i} after switching layers on is neither the single-layer AO (off by {to_single}) nor the layered one (off by {to_layered})"
        );
        fallbacks += usize::from(to_single <= 1e-3);
    }
    println!(
        "    {fallbacks} of {} frames fell back to one layer while the peel compiled",
        frames.len()
    );
    assert!(
        fallbacks >= 1,
        "no frame fell back to one layer: the peel's new pipeline was ready at once, and the case shows nothing"
    );
}

/// Settings whose layers are the same whichever way they are captured, and whose every
/// layer can be looked at exactly: full resolution (no half-resolution copy in between).
fn exact_layers(layers: u32, border: LayerBorder, estimator: OcclusionEstimator) -> MultiLayerSsao {
    MultiLayerSsao {
        resolution: AoResolution::Full,
        estimator,
        ..layered(layers, border)
    }
}

/// `view` of `settings` on `scene`, with the layers peeled and captured in one pass.
fn both_captures(
    h: &mut Harness,
    scene: scenes::Scene,
    settings: &MultiLayerSsao,
    view: AoDebugView,
) -> (Frame, Frame) {
    let mut render = |layer_capture| {
        h.render(
            Shot::new(scene.clone())
                .ssao(Some(MultiLayerSsao {
                    layers: DepthLayers {
                        capture: layer_capture,
                        ..settings.layers
                    },
                    ..settings.clone()
                }))
                .debug_view(view),
        )
    };
    let peeled = render(LayerCapture::DepthPeeling);
    let single = render(LayerCapture::SinglePass);
    assert_single_pass_list(h, scene.name);
    (peeled, single)
}

/// The label of the single pass's list of surfaces (`src/peel/single_pass.rs`).
const LAYER_LIST_LABEL: &str = "multilayer_ssao_layer_list";

/// Fails unless the camera just rendered captured its layers in one pass: its list of
/// surfaces is allocated. Where the GPU lacks fragment storage writes, or the list would
/// pass its largest binding, the capture falls back to peeling, and a case comparing the
/// two captures would compare peeling with peeling.
fn assert_single_pass_list(h: &Harness, what: &str) {
    let (bytes, count) = h.allocated(&[LAYER_LIST_LABEL]);
    assert!(
        count > 0 && bytes > 0,
        "{what}: no single-pass list is allocated: the capture fell back to peeling"
    );
}

/// The spacing of the AO texture format's values, relative to the value: an `R16Float`
/// ulp is at most 2⁻¹⁰ of the value it follows (10 mantissa bits), an `R32Float` one 2⁻²³.
/// The debug views reach the test through that format.
pub fn format_step(h: &mut Harness) -> f32 {
    match *h.world_mut().resource::<AoTextureFormat>() {
        AoTextureFormat::R16Float => 2f32.powi(-10),
        AoTextureFormat::R32Float => 2f32.powi(-23),
    }
}

/// Whether two captures of the same layer show the same surfaces. Both rasterize the same
/// triangles with the same vertex shader and projection, so their fragments' depths are
/// the same, and the list keeps 21 of a depth's 23 mantissa bits: a relative error below
/// 2⁻²¹ ≈ 4.8e-7. Device depth is near / z for Bevy's infinite reverse-Z projection, so the
/// view depth z has the same relative error, and the depth view's shade 1 / (1 + z / 8R)
/// moves relatively by less than z does. The shade then reaches the test converted to the
/// AO format, so two shades of one surface may land one `step` apart; a different surface is
/// at least the separation (0.05) deeper, over 1 % of the shade here, far above one
/// `R16Float` step (0.1 %).
fn assert_same_depths(peeled: &Frame, single: &Frame, step: f32, what: &str) {
    let tolerance = step + 4.8e-7;
    for (i, (a, b)) in peeled.ao().iter().zip(single.ao()).enumerate() {
        assert!(
            (a - b).abs() <= tolerance * a.abs().max(b.abs()),
            "{what}: pixel {i} shows {a} peeled and {b} captured in one pass"
        );
    }
}

/// Pixels whose layer holds a surface (the depth view is 0 where it holds none).
fn covered(frame: &Frame) -> usize {
    frame.ao().iter().filter(|v| **v > 0.0).count()
}

/// Behind the pole of `pole_before_crease` (a closed cylinder in front of a wall, 3
/// layers, a 16-pixel border) no texel holds more than three surfaces: the pole's front
/// and back, then the floor or the wall. There the single-pass capture must give the
/// peeled layers texel for texel: every layer's depth (within the list's precision), the
/// border's first layer, and every layer's facing exactly.
pub fn single_pass_layers_equal_peeled_layers(h: &mut Harness) {
    let settings = exact_layers(
        3,
        LayerBorder::Pixels(16),
        OcclusionEstimator::VISIBILITY_BITMASK,
    );
    let step = format_step(h);
    for k in 0..3 {
        let (peeled, single) = both_captures(
            h,
            scenes::pole_before_crease(),
            &settings,
            AoDebugView::DepthLayer(k),
        );
        assert_same_depths(&peeled, &single, step, &format!("layer {k}"));
        // Layer 1 and 2 exist only behind the pole: a test of empty layers would prove
        // nothing.
        assert!(
            covered(&single) > 500,
            "layer {k} covers only {} pixels",
            covered(&single)
        );
        let (peeled, single) = both_captures(
            h,
            scenes::pole_before_crease(),
            &settings,
            AoDebugView::LayerFacing(k),
        );
        let differing = peeled
            .ao()
            .iter()
            .zip(single.ao())
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(
            differing, 0,
            "layer {k}: {differing} pixels face another way"
        );
        if k == 1 {
            let back = single.ao().iter().filter(|v| **v == 0.5).count();
            assert!(
                back > 500,
                "layer 1 holds only {back} back faces (the pole's back)"
            );
        }
    }
    let (peeled, single) = both_captures(
        h,
        scenes::pole_before_crease(),
        &settings,
        AoDebugView::Border,
    );
    assert_same_depths(&peeled, &single, step, "the border's first layer");
}

/// Six panels, one 0.02 behind the first (within the separation, 0.05), then four 0.3
/// apart; 3 layers. The single-pass list has three entries per texel for six surfaces: it
/// must keep the nearest after the separation, the panels 3, 3.3 and 3.6 from the eye, as
/// peeling does. The panels face the view axis, so each layer's view depth is the same
/// over the whole view and its shade has a closed form. Without facing and with it (whose
/// list also holds the first surface, for its facing).
pub fn single_pass_keeps_the_nearest_surfaces(h: &mut Harness) {
    let radius = MultiLayerSsao::default().radius;
    let eye_distance = scenes::stacked_panels().eye.z;
    let kept = [0, 2, 3].map(|panel| eye_distance + scenes::STACKED_PANEL_DEPTHS[panel]);
    for estimator in [
        OcclusionEstimator::HORIZON,
        OcclusionEstimator::VISIBILITY_BITMASK,
    ] {
        // Every surface is a candidate here: the panel 0.6 behind the first is out of the
        // reach of every visible point (see `skipping_unreachable_surfaces_drops_the_far_panels`).
        let base = exact_layers(3, LayerBorder::NONE, estimator);
        let settings = MultiLayerSsao {
            layers: DepthLayers {
                skip_unreachable: false,
                ..base.layers
            },
            ..base
        };
        for (k, depth) in kept.iter().enumerate() {
            let what = format!("{estimator:?}, layer {k}");
            assert_panel_layer(h, &settings, k as u32, Some(*depth), radius, &what);
        }
    }
}

/// Layer `k` of `stacked_panels` with `settings`, both captures: the same depths, and on
/// every pixel the panel at view depth `depth` (`None`: nothing).
fn assert_panel_layer(
    h: &mut Harness,
    settings: &MultiLayerSsao,
    k: u32,
    depth: Option<f32>,
    radius: f32,
    what: &str,
) {
    let step = format_step(h);
    let (peeled, single) = both_captures(
        h,
        scenes::stacked_panels(),
        settings,
        AoDebugView::DepthLayer(k),
    );
    assert_same_depths(&peeled, &single, step, what);
    // The shade of a view depth z (AoDebugView::DepthLayer; 0 for nothing), converted to
    // the AO format, which may truncate (lavapipe's R16Float stores do): at most a step;
    // reconstructing z from a device depth costs a few f32 roundings, 1e-5 is far above
    // them. Both are far below the 0.3 between panels (a 4 % change of the shade).
    let expected = depth.map_or(0.0, |z| 1.0 / (1.0 + z / (8.0 * radius)));
    for (i, v) in single.ao().iter().enumerate() {
        assert!(
            (v - expected).abs() <= (step + 1e-5) * expected,
            "{what}: pixel {i} shows {v}, the panel at {depth:?} shows {expected}"
        );
    }
}

/// Every visible point of `stacked_panels` is on the first panel, 3 from the eye, so no
/// surface deeper than 3 + R + separation = 3.55 (defaults) can occlude one. With the rule
/// the layers keep the panels at 3 and 3.3 (3.02 is within the separation), and nothing
/// behind: without facing, nothing past the bound; with facing (the bitmask), the
/// nearest surface past it, the panel at 3.6, as the possible back of what lies in front,
/// and nothing after that. Closed forms as in `single_pass_keeps_the_nearest_surfaces`;
/// both captures give the same.
pub fn skipping_unreachable_surfaces_drops_the_far_panels(h: &mut Harness) {
    let defaults = MultiLayerSsao::default();
    let eye_distance = scenes::stacked_panels().eye.z;
    let bound = eye_distance + defaults.radius + defaults.layers.separation;
    let depth = |panel: usize| eye_distance + scenes::STACKED_PANEL_DEPTHS[panel];
    assert!(
        depth(2) < bound && depth(3) > bound,
        "the panels no longer straddle the bound"
    );
    for (estimator, expected) in [
        (
            OcclusionEstimator::HORIZON,
            [Some(depth(0)), Some(depth(2)), None, None],
        ),
        (
            OcclusionEstimator::VISIBILITY_BITMASK,
            [Some(depth(0)), Some(depth(2)), Some(depth(3)), None],
        ),
    ] {
        let settings = exact_layers(4, LayerBorder::NONE, estimator);
        for (k, depth) in expected.iter().enumerate() {
            let what = format!("{estimator:?}, layer {k}");
            assert_panel_layer(h, &settings, k as u32, *depth, defaults.radius, &what);
        }
    }
}

/// The rule leaves out only what no estimator weighs: on the hidden-occluder scene
/// (`pole_before_crease`, the quality preset's 3 layers and border, at full resolution so
/// that every AO texel is computed alike) the AO with it equals the AO without it, for an
/// estimator without facing and one with, and both captures. Both runs sample the same
/// layers wherever no texel held more than three surfaces within reach, so the AO agrees
/// to the AO format's step; 1e-3 is the bound and above that. Not vacuous: without
/// facing, the rule must empty part of layer 1 (the floor behind the wall, past every
/// visible point's reach high up the wall).
pub fn skipping_unreachable_surfaces_keeps_the_ao(h: &mut Harness) {
    for estimator in [
        OcclusionEstimator::HORIZON,
        OcclusionEstimator::VISIBILITY_BITMASK,
    ] {
        for layer_capture in [LayerCapture::DepthPeeling, LayerCapture::SinglePass] {
            let mut render = |skip_unreachable, debug_view| {
                let frame = h.render(
                    Shot::new(scenes::pole_before_crease())
                        .ssao(Some(MultiLayerSsao {
                            layers: DepthLayers {
                                skip_unreachable,
                                capture: layer_capture,
                                ..MultiLayerSsao::QUALITY.layers
                            },
                            estimator,
                            resolution: AoResolution::Full,
                            ..MultiLayerSsao::QUALITY
                        }))
                        .debug_view(debug_view),
                );
                if layer_capture == LayerCapture::SinglePass {
                    assert_single_pass_list(h, "pole before crease, skipping");
                }
                frame
            };
            let what = format!("{estimator:?}, {layer_capture:?}");
            let with = render(true, AoDebugView::AmbientOcclusion);
            let without = render(false, AoDebugView::AmbientOcclusion);
            let worst = with
                .ao()
                .iter()
                .zip(without.ao())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            println!("    {what}: largest AO change from skipping {worst:.2e}");
            assert!(
                worst <= 1e-3,
                "{what}: skipping unreachable surfaces changed the AO by {worst}"
            );
            if matches!(estimator, OcclusionEstimator::VisibilityBitmask { .. }) {
                // The floor behind the wall is the nearest surface past the bound there,
                // kept as the possible back of what lies in front, and nothing lies
                // behind it: `skipping_unreachable_surfaces_drops_the_far_panels` shows
                // what facing drops.
                continue;
            }
            let kept = covered(&render(true, AoDebugView::DepthLayer(1)));
            let all = covered(&render(false, AoDebugView::DepthLayer(1)));
            println!("    {what}: layer 1 covers {kept} pixels with the rule, {all} without");
            assert!(
                kept < all,
                "{what}: the rule dropped nothing from layer 1 ({kept} of {all})"
            );
        }
    }
}

/// The ray marcher projects its points where they are, so a point moving toward the
/// camera lands farther out on screen than the slices' radius at its pixel's depth: the
/// skip rule must reach as far (`ray_marcher_reach` in `src/peel/reach.rs`).
///
/// The case is built from the bound's arithmetic. A 90° (vertical) view at 320 × 180 has
/// f = 90 pixels per unit at depth 1; a wall faces it at depth 4, and R = 1. The slices'
/// radius there is 90 / 4 = 22.5 pixels, plus 4 for snapping: 2 tiles of 16, so a texel
/// 3 tiles (at least 33 pixels) from every visible pixel is out of the old bound's reach.
/// From a wall point at the left edge (slope s = 16/9 from the axis), a ray 35° from the
/// normal, pointing left, is at depth 4 − 0.7 · cos 35° ≈ 3.43 and x = −7.11 − 0.7 · sin 35°
/// ≈ −7.51 after 0.7: it projects 90 · 7.51 / 3.43 − 160 ≈ 37 pixels past the edge (the
/// bound allows up to 90 · √(1 + s²) / (4 − 1) ≈ 61). A box there (x −7.7 to −7.35, depth
/// 3.1 to 3.6, within R of the edge's wall) lies in the 64-pixel border, behind a pillar
/// at depth 1.9 to 2.1 that covers 33 to 91 pixels past the edge, so no visible pixel is
/// near the box's texels. Under the old bound their tiles got no bound at all, the capture
/// kept only the pillar's front face there, and the rays that the box blocks passed. With
/// the rule off every surface is kept: the AO must agree to the format's step, within
/// 1e-3, as in `skipping_unreachable_surfaces_keeps_the_ao`.
pub fn skipping_unreachable_surfaces_reaches_as_far_as_the_rays(h: &mut Harness) {
    use bevy::prelude::*;
    let object = scenes::grey_box;
    let scene = scenes::Scene {
        name: "box_behind_pillar_past_the_edge",
        objects: vec![
            object(Vec3::new(30.0, 20.0, 0.1), Vec3::new(0.0, 0.0, -4.05)),
            object(Vec3::new(0.35, 0.6, 0.5), Vec3::new(-7.525, 0.0, -3.35)),
            object(Vec3::new(0.8, 6.0, 0.2), Vec3::new(-4.9, 0.0, -2.0)),
        ],
        eye: Vec3::ZERO,
        target: Vec3::NEG_Z,
    };
    let mut render = |objects: usize, skip_unreachable| {
        let mut scene = scene.clone();
        scene.objects.truncate(objects);
        h.render(
            Shot::new(scene)
                .size(320, 180)
                .projection(Projection::Perspective(PerspectiveProjection {
                    fov: core::f32::consts::FRAC_PI_2,
                    ..default()
                }))
                .ssao(Some(MultiLayerSsao {
                    radius: 1.0,
                    directions: 16,
                    steps: 16,
                    blur: AoBlur {
                        radius: 0,
                        ..AoBlur::default()
                    },
                    resolution: AoResolution::Full,
                    layers: DepthLayers {
                        count: 4,
                        border: LayerBorder::Pixels(64),
                        skip_unreachable,
                        ..DepthLayers::default()
                    },
                    estimator: OcclusionEstimator::RAY_MARCHED,
                    ..MultiLayerSsao::default()
                })),
        )
    };
    let with = render(3, true);
    let without = render(3, false);
    let (worst, _) = with.ao_difference(&without);
    println!("    largest AO change from skipping {worst:.2e}");
    // Not vacuous: the box darkens the wall at the edge (the rays it blocks exist). The
    // mean over the 8 × 16 pixels at the edge beside the box; one ray of 16 is 0.0625.
    let edge = |frame: &Frame| {
        let pixels: Vec<f32> = (82..98)
            .flat_map(|y| (0..8).map(move |x| UVec2::new(x, y)))
            .map(|pixel| frame.ao_at(pixel))
            .collect();
        pixels.iter().sum::<f32>() / pixels.len() as f32
    };
    let (boxed, bare) = (edge(&without), edge(&render(1, false)));
    println!("    wall at the left edge: mean AO {boxed:.3} with the box, {bare:.3} without");
    assert!(
        boxed < bare - 0.01,
        "the box in the border does not darken the wall at the edge ({boxed} against {bare})"
    );
    assert!(
        worst <= 1e-3,
        "skipping unreachable surfaces changed the ray-marched AO by {worst}"
    );
}

/// Spawns a box whose vertex layout (no UVs) the peel has not drawn yet, so its peel
/// pipeline compiles after it appears. It stands 0.2 past the left edge of
/// `pole_before_crease`'s view, within the radius of the floor there (from that camera,
/// the edge crosses z = 0.3 at x ≈ −2.43): only a border sees it.
fn spawn_box_of_a_new_layout_past_the_edge(h: &mut Harness) {
    use bevy::prelude::*;
    let world = h.world_mut();
    let mut mesh = Mesh::from(Cuboid::new(0.4, 0.8, 0.4));
    mesh.remove_attribute(Mesh::ATTRIBUTE_UV_0);
    let mesh = world.resource_mut::<Assets<Mesh>>().add(mesh);
    let material = world
        .resource_mut::<Assets<StandardMaterial>>()
        .add(StandardMaterial::default());
    world.spawn((
        Mesh3d(mesh),
        MeshMaterial3d(material),
        Transform::from_xyz(-2.83, 0.4, 0.3),
    ));
}

/// The automatic count counts only layers written in full. `pole_before_crease` settles
/// on three or four layers; then the pole's mesh is swapped, five times, for the same
/// cylinder with a vertex layout no pipeline has drawn yet (UVs removed, vertex colours,
/// a second UV set, tangents, and combinations), so that while its pipelines compile
/// (asynchronously, as in a game) neither the prepass nor the peel draws the pole. Those
/// frames' layers are not written in full, and a count of them finds only the floor and
/// the wall (two layers), which would drop the count until the pole came back. The count
/// must never fall below where it settled. A count is taken every other frame (while one
/// is read back, the next frame's is not copied), so a count of a frame without the pole
/// is certain only where two such frames follow each other: at least one swap must show
/// that, else the compilation was not seen and the case shows nothing. Runs in a child
/// process ([`in_child_with_async_pipelines`]).
pub fn auto_layers_never_count_partly_drawn_layers(h: &mut Harness) {
    use bevy::prelude::*;
    if !in_child_with_async_pipelines("layers::auto_layers_never_count_partly_drawn_layers") {
        return;
    }
    let camera = h.spawn(
        Shot::new(scenes::pole_before_crease()).ssao(Some(auto_count(LayerCapture::DepthPeeling))),
    );
    h.step_until_pipelines_are_ready(2000);
    let settled = layers_in_use_after(h, AUTO_SETTLE_FRAMES + 2);
    assert!(settled >= 3.0, "{settled} layers in use before the swaps");
    let with_pole = h.read_ao(camera);
    let pole_position = Vec3::new(0.0, 0.67, 1.0);
    let world = h.world_mut();
    let pole = world
        .query::<(Entity, &Transform, &Mesh3d)>()
        .iter(world)
        .find(|(_, transform, _)| transform.translation.distance(pole_position) < 1e-4)
        .map(|(entity, _, _)| entity)
        .expect("no pole in the scene");
    // Each a vertex layout none of the earlier ones has.
    let layouts: [fn(&mut Mesh); 5] = [
        |mesh| {
            mesh.remove_attribute(Mesh::ATTRIBUTE_UV_0);
        },
        |mesh| {
            let count = mesh.count_vertices();
            mesh.insert_attribute(Mesh::ATTRIBUTE_COLOR, vec![[1.0f32; 4]; count]);
        },
        |mesh| {
            let count = mesh.count_vertices();
            mesh.insert_attribute(Mesh::ATTRIBUTE_UV_1, vec![[0.0f32; 2]; count]);
        },
        |mesh| {
            mesh.generate_tangents()
                .expect("the cylinder has UVs and normals");
        },
        |mesh| {
            let count = mesh.count_vertices();
            mesh.remove_attribute(Mesh::ATTRIBUTE_UV_0);
            mesh.insert_attribute(Mesh::ATTRIBUTE_COLOR, vec![[1.0f32; 4]; count]);
        },
    ];
    let mut lowest = f64::INFINITY;
    let mut longest_gap = 0;
    for layout in layouts {
        let mut mesh = Cylinder::new(0.15, 4.0).mesh().resolution(32).build();
        layout(&mut mesh);
        let world = h.world_mut();
        let mesh = world.resource_mut::<Assets<Mesh>>().add(mesh);
        world.entity_mut(pole).insert(Mesh3d(mesh));
        let mut gap = 0;
        for _ in 0..20 {
            let frame = h.read_ao(camera);
            let pole_missing = frame
                .iter()
                .zip(&with_pole)
                .any(|(a, b)| (a - b).abs() > 0.05);
            gap = if pole_missing { gap + 1 } else { 0 };
            longest_gap = longest_gap.max(gap);
            let in_use = h
                .diagnostic(&bevy_multilayer_ssao::diagnostics::LAYERS_IN_USE)
                .expect("no layer count reported");
            lowest = lowest.min(in_use);
        }
        h.step_until_pipelines_are_ready(2000);
        lowest = lowest.min(layers_in_use_after(h, AUTO_SETTLE_FRAMES));
    }
    h.assert_no_render_errors("pole's mesh swapped");
    println!(
        "    at most {longest_gap} frames in a row without the pole while its pipelines \
         compiled; {settled} layers in use before, at least {lowest} while and after"
    );
    assert!(
        longest_gap >= 2,
        "no two frames in a row lacked the pole: its new pipelines were ready at once, and the case shows nothing"
    );
    assert!(
        lowest >= settled,
        "the count fell from {settled} to {lowest} layers while the pole's pipelines compiled"
    );
}

/// At most 8 layers, counted automatically.
fn auto_count(layer_capture: LayerCapture) -> MultiLayerSsao {
    MultiLayerSsao {
        layers: DepthLayers {
            count: 8,
            auto_count: true,
            capture: layer_capture,
            ..DepthLayers::default()
        },
        // Reads every layer, without facing.
        estimator: OcclusionEstimator::HORIZON,
        ..MultiLayerSsao::default()
    }
}

/// Frames after which an automatic count has settled from any start. A count is recorded
/// in one frame, mapped after its submission, read at the end of the next frame and used
/// from the frame after: two frames per count. Growing takes two counts (the watching
/// layer's, then every layer's), shrinking one; the diagnostic is published at the start
/// of the following frame. 2 · 2 + 1 = 5, and one more for the first frame's pipelines.
const AUTO_SETTLE_FRAMES: u32 = 6;

/// The layers the automatic count reports in use, after `frames` frames.
fn layers_in_use_after(h: &mut Harness, frames: u32) -> f64 {
    h.step(frames);
    h.diagnostic(&bevy_multilayer_ssao::diagnostics::LAYERS_IN_USE)
        .expect("no layer count reported")
}

/// Bytes of live depth layer textures, and how many layers of `size` pixels they hold.
fn depth_layers_held(h: &Harness, size: bevy::math::UVec2) -> u64 {
    let (bytes, _) = h.allocated(&["multilayer_ssao_depth_layers"]);
    bytes / (size.x as u64 * size.y as u64 * 4)
}

/// A plane has nothing behind its first surface: the automatic count uses one layer there,
/// and holds textures for one more (the layer it watches), not for its maximum of 8. On
/// `corner` the floor goes on behind the wall, where the rays through the wall's lower
/// part meet it: two layers. A closed object in front of a wall (`pole_before_crease`:
/// the pole's front, its back, the wall) needs three, and four where the rays through
/// the pole's lower part go on through the wall to the floor behind it: three or four.
/// Both captures.
pub fn auto_layers_follow_the_depth_complexity(h: &mut Harness) {
    for capture in [LayerCapture::DepthPeeling, LayerCapture::SinglePass] {
        for (scene, least, most) in [
            (scenes::plane(), 1.0, 1.0),
            (scenes::corner(), 2.0, 2.0),
            (scenes::pole_before_crease(), 3.0, 4.0),
        ] {
            let name = scene.name;
            let shot = Shot::new(scene).ssao(Some(auto_count(capture)));
            let size = shot.size;
            h.spawn(shot);
            let in_use = layers_in_use_after(h, AUTO_SETTLE_FRAMES + 2);
            if capture == LayerCapture::SinglePass && in_use > 1.0 {
                assert_single_pass_list(h, name);
            }
            assert!(
                (least..=most).contains(&in_use),
                "{name} ({capture:?}): {in_use} layers in use"
            );
            h.step(crate::stress::CACHE_FRAMES);
            let held = depth_layers_held(h, size);
            assert_eq!(
                held as f64,
                (in_use + 1.0).min(8.0),
                "{name} ({capture:?}): textures for {held} layers with {in_use} in use"
            );
            h.assert_no_render_errors(name);
        }
    }
}

/// A box put on the plane, in view of a camera that had settled on one layer: within
/// [`AUTO_SETTLE_FRAMES`] the count reaches the three layers the box needs (its front, its
/// back, the floor behind it), and it goes back to one when the box goes.
pub fn auto_layers_settle_after_the_scene_changes(h: &mut Harness) {
    use bevy::prelude::*;
    h.spawn(Shot::new(scenes::plane()).ssao(Some(auto_count(LayerCapture::DepthPeeling))));
    assert_eq!(layers_in_use_after(h, AUTO_SETTLE_FRAMES + 2), 1.0);
    let world = h.world_mut();
    let mesh = world
        .resource_mut::<Assets<Mesh>>()
        .add(Cuboid::new(1.0, 1.0, 1.0));
    let material = world
        .resource_mut::<Assets<StandardMaterial>>()
        .add(StandardMaterial::default());
    let object = world
        .spawn((
            Mesh3d(mesh),
            MeshMaterial3d(material),
            Transform::from_xyz(0.0, 0.5, 0.0),
        ))
        .id();
    let mut grown = None;
    for frame in 1..=AUTO_SETTLE_FRAMES {
        if layers_in_use_after(h, 1) >= 3.0 {
            grown = Some(frame);
            break;
        }
    }
    println!("    three layers in use {grown:?} frames after the box appeared");
    assert!(
        grown.is_some(),
        "{AUTO_SETTLE_FRAMES} frames after the box appeared, {} layers in use",
        layers_in_use_after(h, 0)
    );
    h.world_mut().despawn(object);
    let in_use = layers_in_use_after(h, AUTO_SETTLE_FRAMES);
    assert_eq!(in_use, 1.0, "{in_use} layers in use after the box went");
    h.assert_no_render_errors("auto layers, box added and removed");
}

/// Layers never make the AO worse: on `pole_before_crease` and `nave` (objects in front
/// of objects, where the layers hold surfaces the first cannot), each estimator with 3
/// layers against 1 (default preset otherwise, no border), against the reference of the
/// integral it estimates. Three layers may not be measurably worse: the MSE of 3 layers
/// minus that of 1, over the pixels that see geometry, stays at most four standard errors
/// of the reference's noise ([`mse_difference`]). The cosine horizon reads only the first
/// layer, so for it the two are the same AO; the bitmask and the ray marcher must earn
/// their layers. HBAO's horizons take every layer's surface (Bavoil & Sainz 2009), and a
/// horizon counts everything below it as solid, so a surface seen behind the first closes
/// the gap beneath it: its figures are printed, and asserted on `pole_before_crease` only,
/// where the hidden wall reaches the floor (`OcclusionEstimator::Horizon` documents
/// `nave`'s).
pub fn layers_never_make_the_ao_worse(h: &mut Harness) {
    let mut worse = Vec::new();
    for scene in [scenes::pole_before_crease(), scenes::nave()] {
        for estimator in OcclusionEstimator::ALL {
            let with = |layers| MultiLayerSsao {
                estimator,
                ..layered(layers, LayerBorder::NONE)
            };
            let (frames, reference) = render_with_reference(h, scene.clone(), &[with(1), with(3)]);
            let geometry = Bands::new(&reference).geometry;
            // MSE(1 layer) − MSE(3 layers): negative where the layers hurt.
            let (gain, standard_error) =
                mse_difference(&frames[0], &frames[1], &reference, &geometry);
            let what = format!("{}, {}", scene.name, estimator.name());
            println!(
                "    {what}: MSE of 1 layer − 3 layers {gain:+.6}, standard error {standard_error:.6}"
            );
            let horizon_on_nave = matches!(estimator, OcclusionEstimator::Horizon { .. })
                && scene.name == scenes::nave().name;
            if -gain > 4.0 * standard_error && !horizon_on_nave {
                worse.push(format!(
                    "{what}: +{} (standard error {standard_error})",
                    -gain
                ));
            }
        }
    }
    assert!(
        worse.is_empty(),
        "three layers raise the MSE: {}",
        worse.join("; ")
    );
}
