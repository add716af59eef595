//! Depth layers and the border against the ray-traced reference: what they recover
//! (hidden occluders, halos, the screen's edges), and that they change nothing where the
//! scene has nothing behind its first surface.

use bevy_multilayer_ssao::{
    MultiLayerSsao, SsaoBorder, SsaoDebugView,
    reference::metrics::{self, Bands, Metrics},
};

use crate::{
    ao::assert_finite_unit,
    harness::{Harness, Shot},
    reference::render_with_reference,
    scenes,
};

fn layered(layers: u32, border: SsaoBorder) -> MultiLayerSsao {
    MultiLayerSsao {
        layers,
        border,
        ..MultiLayerSsao::default()
    }
}

/// The metrics of 1 and 3 layers (default preset, no border) with a pole before a crease.
fn pillar_metrics(h: &mut Harness) -> (Metrics, Metrics) {
    let (frames, reference) = render_with_reference(
        h,
        scenes::pole_before_crease(),
        &[layered(1, SsaoBorder::NONE), layered(3, SsaoBorder::NONE)],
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

/// Around the pole's silhouette, far in front of the wall, three layers have less error
/// than one.
pub fn three_layers_reduce_the_halo(h: &mut Harness) {
    let (one, three) = pillar_metrics(h);
    let (one, three) = (
        one.rmse_halo.expect("no halo band"),
        three.rmse_halo.unwrap(),
    );
    assert!(
        three < one,
        "halo band RMSE: 3 layers {three:.4}, 1 layer {one:.4}"
    );
}

/// A box just past the left edge: with `border = Auto` its occlusion reaches the edge
/// pixels; without a border it changes nothing (it is in no pixel).
pub fn border_sees_an_occluder_past_the_edge(h: &mut Harness) {
    let settings = |border| MultiLayerSsao {
        radius: 1.0,
        border,
        ..MultiLayerSsao::default()
    };
    let render =
        |h: &mut Harness, scene, border| h.render(Shot::new(scene).ssao(Some(settings(border))));
    let empty = render(h, scenes::plane(), SsaoBorder::NONE);
    let no_border = render(h, scenes::box_past_the_left_edge(), SsaoBorder::NONE);
    let auto = render(h, scenes::box_past_the_left_edge(), SsaoBorder::Auto);
    let empty_auto = render(h, scenes::plane(), SsaoBorder::Auto);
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

/// On the corridor, whose walls and pilasters run past every edge, `border = Auto` keeps
/// the error near the edges within 1.15 × the error inside.
pub fn border_keeps_the_edges_as_accurate_as_the_interior(h: &mut Harness) {
    let (frames, reference) = render_with_reference(
        h,
        scenes::corridor(),
        &[layered(1, SsaoBorder::NONE), layered(1, SsaoBorder::Auto)],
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
    assert!(
        edge_auto <= 1.15 * inside_auto,
        "border = Auto: border band RMSE {edge_auto:.4} > 1.15 × interior {inside_auto:.4}"
    );
}

/// Where nothing lies behind the first surface, more layers change nothing: on the plane
/// (8 layers) and in the corner (2), within 1e-3 of one layer.
pub fn extra_layers_change_nothing_without_depth_complexity(h: &mut Harness) {
    for (scene, layers) in [(scenes::plane(), 8), (scenes::corner(), 2)] {
        let name = scene.name;
        let one = h.render(Shot::new(scene.clone()).ssao(Some(layered(1, SsaoBorder::NONE))));
        let more = h.render(Shot::new(scene).ssao(Some(layered(layers, SsaoBorder::NONE))));
        let (mean, max) = one.ao_difference(&more);
        assert!(
            max < 1e-3,
            "{name}: {layers} layers differ from one by up to {max} (mean {mean})"
        );
    }
}

/// The layer debug views show what the layers hold: the plane's first layer, an empty
/// second one, and the border at half brightness around the viewport.
pub fn layer_debug_views_show_the_layers(h: &mut Harness) {
    let view = |h: &mut Harness, debug_view| {
        let settings = MultiLayerSsao {
            debug_view,
            ..layered(2, SsaoBorder::Pixels(16))
        };
        h.render(Shot::new(scenes::plane()).ssao(Some(settings)))
    };
    let first = view(h, SsaoDebugView::DepthLayer(0));
    assert!(
        first.ao().iter().all(|v| *v > 0.05 && *v <= 1.0),
        "layer 0 of the plane is not a surface everywhere"
    );
    let second = view(h, SsaoDebugView::DepthLayer(1));
    assert!(
        second.ao().iter().all(|v| *v == 0.0),
        "layer 1 of the plane is not empty"
    );
    let border = view(h, SsaoDebugView::Border);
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
/// changes the mesh bind group Bevy binds for them).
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
    let settings = MultiLayerSsao {
        debug_view: SsaoDebugView::DepthLayer(1),
        resolution: bevy_multilayer_ssao::SsaoResolution::Full,
        ..layered(2, SsaoBorder::NONE)
    };
    let box_mesh = || Mesh::from(Cuboid::new(0.6, 0.6, 0.6));
    let mut render = |what: &str, motion_vectors: bool| {
        let camera = h.spawn(Shot::new(scenes::plane()).ssao(Some(settings.clone())));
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
        for entity in extra.into_iter().chain([object]) {
            h.world_mut().despawn(entity);
        }
        frame
    };
    let fixed = render("static", false);
    let skinned = render("skinned", false);
    let morphed = render("morphed", false);
    let skinned_motion = render("skinned", true);
    let morphed_motion = render("morphed", true);
    let back_faces = fixed.ao().iter().filter(|v| **v > 0.0).count();
    assert!(
        back_faces > 100,
        "the static box has only {back_faces} pixels in layer 1"
    );
    for (what, frame) in [
        ("skinned", &skinned),
        ("morphed", &morphed),
        ("skinned, motion vectors", &skinned_motion),
        ("morphed, motion vectors", &morphed_motion),
    ] {
        let (mean, max) = frame.ao_difference(&fixed);
        assert!(
            max < 2e-3,
            "{what} box: layer 1 differs from the static box's by up to {max} (mean {mean})"
        );
    }
}
