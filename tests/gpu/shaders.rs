//! Every WGSL shader of the crate, in every shader-def permutation, composed with naga_oil
//! against Bevy's own shader modules and validated by naga, on the CPU.

use std::{collections::HashMap, path::PathBuf, process::Command};

use naga::valid::{Capabilities, ValidationFlags, Validator};
use naga_oil::compose::{
    ComposableModuleDescriptor, Composer, NagaModuleDescriptor, ShaderDefValue,
};

const COMMON: &str = include_str!("../../src/common.wgsl");

/// Each shader with the shader-def sets the crate can compile it with.
fn shaders() -> Vec<(&'static str, &'static str, Vec<Vec<&'static str>>)> {
    let formats = [vec![], vec!["AO_FORMAT_R16FLOAT"]];
    // Each format with and without `def`.
    let with_and_without = |def: &'static str| -> Vec<Vec<&'static str>> {
        formats
            .iter()
            .flat_map(|f| {
                [f.clone(), {
                    let mut h = f.clone();
                    h.push(def);
                    h
                }]
            })
            .collect()
    };
    let blur_defs = with_and_without("BLUR_HORIZONTAL");
    // HBAO: full or half resolution, each from the prepass alone or with the layers.
    let hbao_defs = with_and_without("HALF_RESOLUTION")
        .into_iter()
        .flat_map(|defs| {
            let mut layered = defs.clone();
            layered.push("MULTI_LAYER");
            [defs, layered]
        })
        .collect();
    vec![
        (
            "hbao/hbao.wgsl",
            include_str!("../../src/hbao/hbao.wgsl"),
            hbao_defs,
        ),
        (
            "peel/peel.wgsl",
            include_str!("../../src/peel/peel.wgsl"),
            vec![
                vec![],
                vec!["SKINNED"],
                vec!["MORPH_TARGETS"],
                vec!["SKINNED", "MORPH_TARGETS"],
            ],
        ),
        (
            "downsample/downsample.wgsl",
            include_str!("../../src/downsample/downsample.wgsl"),
            vec![vec![]],
        ),
        (
            "upsample/upsample.wgsl",
            include_str!("../../src/upsample/upsample.wgsl"),
            with_and_without("DUAL"),
        ),
        (
            "blur/blur.wgsl",
            include_str!("../../src/blur/blur.wgsl"),
            blur_defs,
        ),
        (
            "capture/capture.wgsl",
            include_str!("../../src/capture/capture.wgsl"),
            vec![vec![]],
        ),
        (
            "debug_view/debug_view.wgsl",
            include_str!("../../src/debug_view/debug_view.wgsl"),
            vec![vec![]],
        ),
    ]
}

/// Source directory of a dependency: in cargo's registry, where the build unpacked it, or
/// else wherever `cargo metadata` says.
fn crate_dir(name_version: &str) -> PathBuf {
    let cargo_home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")));
    if let Some(registries) = cargo_home.map(|h| h.join("registry/src"))
        && let Ok(entries) = std::fs::read_dir(registries)
    {
        for entry in entries.flatten() {
            let dir = entry.path().join(name_version);
            if dir.join("Cargo.toml").exists() {
                return dir;
            }
        }
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let output = Command::new(cargo)
        .args(["metadata", "--format-version", "1"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata failed to start");
    assert!(output.status.success(), "cargo metadata failed");
    let json = String::from_utf8(output.stdout).unwrap();
    let needle = format!("{name_version}/Cargo.toml\"");
    let end = json
        .find(&needle)
        .unwrap_or_else(|| panic!("{name_version} not found in cargo metadata"));
    let start = json[..end].rfind('"').unwrap() + 1;
    PathBuf::from(&json[start..end + name_version.len()])
}

fn read(path: PathBuf) -> String {
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

pub fn every_permutation_composes_and_validates() {
    let render = crate_dir("bevy_render-0.19.1");
    let core_pipeline = crate_dir("bevy_core_pipeline-0.19.1");
    let pbr = crate_dir("bevy_pbr-0.19.1").join("src/render");
    let libraries = [
        ("view.wgsl", read(render.join("src/view/view.wgsl"))),
        ("maths.wgsl", read(render.join("src/maths.wgsl"))),
        ("mesh_types.wgsl", read(pbr.join("mesh_types.wgsl"))),
        ("mesh_bindings.wgsl", read(pbr.join("mesh_bindings.wgsl"))),
        ("skinning.wgsl", read(pbr.join("skinning.wgsl"))),
        ("morph.wgsl", read(pbr.join("morph.wgsl"))),
        (
            "fullscreen.wgsl",
            read(core_pipeline.join("src/fullscreen_vertex_shader/fullscreen.wgsl")),
        ),
        ("common.wgsl", COMMON.to_string()),
    ];

    let mut composer = Composer::default().with_capabilities(Capabilities::all());
    for (file_path, source) in &libraries {
        let added = composer.add_composable_module(ComposableModuleDescriptor {
            source,
            file_path,
            ..Default::default()
        });
        if let Err(e) = added {
            panic!("{file_path}: {}", e.emit_to_string(&composer));
        }
    }

    let mut count = 0;
    for (file_path, source, permutations) in shaders() {
        for defs in permutations {
            let shader_defs: HashMap<String, ShaderDefValue> = defs
                .iter()
                .map(|d| (d.to_string(), ShaderDefValue::Bool(true)))
                .collect();
            let module = composer
                .make_naga_module(NagaModuleDescriptor {
                    source,
                    file_path,
                    shader_defs,
                    ..Default::default()
                })
                .unwrap_or_else(|e| {
                    panic!("{file_path} {defs:?}: {}", e.emit_to_string(&composer))
                });
            Validator::new(ValidationFlags::all(), Capabilities::all())
                .validate(&module)
                .unwrap_or_else(|e| panic!("{file_path} {defs:?}: {e:?}"));
            count += 1;
        }
    }
    assert_eq!(count, 23, "every permutation was checked");
}
