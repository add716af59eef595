//! Our AO against the ray-traced reference, and the trade-off tool end to end.

use std::process::Command;

use bevy::prelude::*;
use bevy_multilayer_ssao::{
    MultiLayerSsao,
    reference::{
        Estimator, Reference, ReferenceSettings, ReferenceView, Tracer, metrics, scene_triangles,
    },
};

use crate::{
    harness::{Harness, Shot},
    scenes,
};

/// The AO of each of `settings` on `scene`, and the HBAO-definition reference (the
/// integral our estimator discretises, 128 rays per pixel) with the default radius.
pub fn render_with_reference(
    h: &mut Harness,
    scene: scenes::Scene,
    settings: &[MultiLayerSsao],
) -> (Vec<Vec<f32>>, Reference) {
    let mut frames = Vec::new();
    let mut reference = None;
    for settings in settings {
        let camera = h.spawn(Shot::new(scene.clone()).ssao(Some(settings.clone())));
        h.step(3);
        frames.push(h.read_back(camera).ao().to_vec());
        h.assert_no_render_errors(scene.name);
        if reference.is_none() {
            let world = h.world_mut();
            let view = ReferenceView::from_camera(
                world.get::<Camera>(camera).unwrap(),
                world.get::<GlobalTransform>(camera).unwrap(),
            )
            .unwrap();
            let triangles = scene_triangles(world);
            reference = Some(Tracer::new(&triangles).render(
                &view,
                &ReferenceSettings {
                    radius: MultiLayerSsao::default().radius,
                    samples: 128,
                    estimator: Estimator::Hbao,
                },
                false,
            ));
        }
    }
    (frames, reference.expect("no settings to compare"))
}

/// RMSE of each of `settings` on `scene` against the reference of
/// [`render_with_reference`], and the RMSE of no AO.
fn rmse_against_reference(
    h: &mut Harness,
    scene: scenes::Scene,
    settings: &[MultiLayerSsao],
) -> (Vec<f32>, f32) {
    let (frames, reference) = render_with_reference(h, scene, settings);
    let bands = metrics::Bands::new(&reference);
    let no_ao = vec![1.0; reference.ao.len()];
    (
        frames
            .iter()
            .map(|ao| metrics::compare(ao, &reference, &bands).rmse)
            .collect(),
        metrics::compare(&no_ao, &reference, &bands).rmse,
    )
}

/// RMSE of the default preset against the reference, and that of no AO.
fn default_preset_rmse(h: &mut Harness, scene: scenes::Scene) -> (f32, f32) {
    let (rmse, no_ao) = rmse_against_reference(h, scene, &[MultiLayerSsao::default()]);
    (rmse[0], no_ao)
}

/// On thin, high-frequency geometry, dual resolution keeps full resolution's accuracy
/// (within 10 %) and half resolution loses it.
pub fn dual_keeps_full_accuracy_on_grass(h: &mut Harness) {
    use bevy_multilayer_ssao::SsaoResolution;
    let with = |resolution| MultiLayerSsao {
        resolution,
        ..MultiLayerSsao::default()
    };
    let (rmse, no_ao) = rmse_against_reference(
        h,
        scenes::grass(),
        &[
            with(SsaoResolution::Full),
            with(SsaoResolution::Half),
            with(SsaoResolution::DUAL),
        ],
    );
    let (full, half, dual) = (rmse[0], rmse[1], rmse[2]);
    println!(
        "    grass RMSE: full {full:.4}, half {half:.4}, dual 0.1 {dual:.4} (no AO {no_ao:.4})"
    );
    assert!(
        dual <= full * 1.1,
        "grass: Dual RMSE {dual} is not within 10 % of Full's {full}"
    );
    // Measured on lavapipe: full 0.122, half 0.146, dual 0.122.
    assert!(
        half > full + 0.005,
        "grass: Half RMSE {half} is not worse than Full's {full}"
    );
    assert!(
        half - dual >= 0.5 * (half - full),
        "grass: Dual RMSE {dual} recovers less than half of what Half ({half}) loses against Full ({full})"
    );
}

fn check_rmse(name: &str, rmse: f32, no_ao: f32, bound: f32) {
    println!("    {name}: RMSE {rmse:.4} (no AO: {no_ao:.4})");
    assert!(rmse <= bound, "{name}: RMSE {rmse} above {bound}");
    assert!(
        rmse < 0.5 * no_ao,
        "{name}: RMSE {rmse} is not well below no AO's {no_ao}"
    );
}

// Bounds from measurement on lavapipe at 160×90 with a 128-ray reference: corner 0.039,
// still_life 0.058. The bounds leave 30 % headroom or more; each measured RMSE includes the
// reference's own noise (at most 0.5/√128 ≈ 0.044 per pixel, less with the R2 sequence).
const CORNER_BOUND: f32 = 0.055;
const STILL_LIFE_BOUND: f32 = 0.08;

pub fn default_preset_close_to_reference_on_corner(h: &mut Harness) {
    let (rmse, no_ao) = default_preset_rmse(h, scenes::corner());
    check_rmse("corner", rmse, no_ao, CORNER_BOUND);
}

pub fn default_preset_close_to_reference_on_still_life(h: &mut Harness) {
    let (rmse, no_ao) = default_preset_rmse(h, scenes::still_life());
    check_rmse("still_life", rmse, no_ao, STILL_LIFE_BOUND);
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
            "fast,bevy_low",
        ])
        .arg("--out")
        .arg(&out)
        .status()
        .expect("the trade-off tool did not start");
    assert!(status.success(), "the trade-off tool failed: {status}");
    let csv = std::fs::read_to_string(out.join("tradeoff.csv")).expect("no tradeoff.csv");
    let mut lines = csv.lines();
    let header = csv_fields(lines.next().unwrap());
    let expected = "scene,config,method,layers,resolution,threshold,footprint,border,directions,steps,radius,width,height,gpu_ms,rmse,bias,ssim,p95,rmse_halo,rmse_border,rmse_hidden,refined_fraction,estimator,device";
    assert_eq!(header, csv_fields(expected));
    let rows: Vec<Vec<String>> = lines.map(csv_fields).collect();
    // Two configurations, each against both estimators.
    assert_eq!(rows.len(), 4, "{csv}");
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
