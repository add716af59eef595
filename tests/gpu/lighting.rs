//! How the AO reaches the lit image: through Bevy's ambient term only.

use bevy_multilayer_ssao::{AoCapture, AoDebugView, MultiLayerSsao};

use crate::{
    harness::{Frame, Harness, Shot, channel_diff},
    scenes,
};

fn render_pair(h: &mut Harness, ambient: f32, directional: f32) -> (Frame, Frame) {
    let with = h.render(Shot::new(scenes::showcase()).lights(ambient, directional));
    let without = h.render(
        Shot::new(scenes::showcase())
            .lights(ambient, directional)
            .ssao(None),
    );
    (with, without)
}

pub fn direct_light_is_untouched(h: &mut Harness) {
    let (with, without) = render_pair(h, 0.0, 4000.0);
    let min_ao = with.min_ao();
    assert!(
        min_ao < 0.7,
        "the scene should have occlusion (min AO {min_ao})"
    );
    let lit = without.color.iter().filter(|c| c[0] > 8).count();
    assert!(
        lit > without.color.len() / 2,
        "the directional light lights too little"
    );
    for (i, (a, b)) in with.color.iter().zip(&without.color).enumerate() {
        let diff = channel_diff(a, b);
        assert!(
            diff <= 1,
            "pixel {i} differs by {diff}/255 under direct light only: {a:?} vs {b:?}"
        );
    }
}

/// Under ambient light alone, AO scales the light and nothing else: a pixel with AO 1 is
/// unchanged, and one with AO below 0.8 loses at least a fifth of its linear light (both
/// its diffuse and its specular ambient terms scale by the AO or less). The harness
/// renders without tonemapping, so sRGB encoding alone maps it to the 8-bit image: a
/// fifth less light below a channel of 32 to 250 levels (away from black and from
/// clipping) takes at least 2 levels off it (at 32, linear 0.0144 becomes 0.0115, 28.7
/// levels). Every such pixel must darken by that much.
pub fn ambient_changes_only_where_occluded(h: &mut Harness) {
    let (with, without) = render_pair(h, 1500.0, 0.0);
    let mut darkened = 0;
    let mut measurable = 0;
    for (i, ((a, b), &ao)) in with
        .color
        .iter()
        .zip(&without.color)
        .zip(with.ao())
        .enumerate()
    {
        let diff = channel_diff(a, b);
        if ao >= 0.999 {
            assert!(
                diff <= 1,
                "pixel {i} with AO {ao} differs by {diff}/255: {a:?} vs {b:?}"
            );
        }
        if ao < 0.8 {
            assert!(
                a[..3].iter().zip(&b[..3]).all(|(x, y)| x <= y),
                "pixel {i} with AO {ao} is brighter with AO: {a:?} vs {b:?}"
            );
            let brightest = *b[..3].iter().max().unwrap();
            if (32..=250).contains(&brightest) {
                measurable += 1;
                darkened += usize::from(diff >= 2);
            }
        }
    }
    println!(
        "    {darkened} of {measurable} pixels with AO < 0.8 and a channel of 32 to 250 darkened by 2 levels or more"
    );
    assert!(
        measurable > with.color.len() / 100,
        "only {measurable} pixels have AO < 0.8 and a measurable channel"
    );
    assert_eq!(
        darkened, measurable,
        "AO < 0.8 darkened only {darkened} of {measurable} measurable pixels by 2 levels"
    );
}

pub fn debug_view_shows_ao(h: &mut Harness) {
    let frame = h.render(
        Shot::new(scenes::showcase())
            .ssao(Some(MultiLayerSsao::default()))
            .debug_view(AoDebugView::AmbientOcclusion),
    );
    for (i, (c, &ao)) in frame.color.iter().zip(frame.ao()).enumerate() {
        let shown = c[0] as f32 / 255.0;
        assert!(
            (shown - ao).abs() <= 0.02 && c[0] == c[1] && c[1] == c[2],
            "debug view pixel {i} shows {c:?}, AO is {ao}"
        );
    }
}

/// Removing the component takes the AO out of the lit image; adding it back restores it.
pub fn removing_the_component_restores_the_plain_image(h: &mut Harness) {
    let plain = h.render(Shot::new(scenes::showcase()).ssao(None));
    let camera = h.spawn(Shot::new(scenes::showcase()));
    h.step(3);
    let with_ao = h.read_back(camera);
    let max_diff = |a: &Frame, b: &Frame| {
        a.color
            .iter()
            .zip(&b.color)
            .map(|(x, y)| channel_diff(x, y))
            .max()
            .unwrap()
    };
    assert!(
        max_diff(&with_ao, &plain) > 2,
        "the AO had no visible effect"
    );

    h.world_mut()
        .entity_mut(camera)
        .remove::<(MultiLayerSsao, AoCapture)>();
    h.step(3);
    let removed = h.read_back(camera);
    let diff = max_diff(&removed, &plain);
    assert!(
        diff <= 1,
        "after removing MultiLayerSsao the image still differs by {diff}/255"
    );

    h.world_mut()
        .entity_mut(camera)
        .insert(MultiLayerSsao::default());
    h.step(3);
    let restored = h.read_back(camera);
    let diff = max_diff(&restored, &with_ao);
    assert!(
        diff <= 1,
        "after adding MultiLayerSsao back the image differs by {diff}/255"
    );
}
