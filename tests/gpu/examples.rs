//! The examples' headless modes, run as a user would run them.

use std::{path::PathBuf, process::Command};

/// Path of a built example (`cargo test` builds the examples next to the test binaries).
pub fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let path = exe
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .join("examples")
        .join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.exists(),
        "{} is missing: build the examples first",
        path.display()
    );
    path
}

fn run(name: &str, args: &[&str], out: &PathBuf) -> Vec<u8> {
    let _ = std::fs::remove_file(out);
    let status = Command::new(example(name))
        .args(args)
        .arg("--out")
        .arg(out)
        .status()
        .unwrap_or_else(|e| panic!("{name} did not start: {e}"));
    assert!(status.success(), "{name} {args:?} failed: {status}");
    let bytes = std::fs::read(out).unwrap_or_else(|e| panic!("{name} wrote no image: {e}"));
    assert!(bytes.len() > 100, "{name} wrote an empty image");
    let _ = std::fs::remove_file(out);
    bytes
}

pub fn showcase_headless_differs_from_no_ao(_h: &mut crate::harness::Harness) {
    let dir = std::env::temp_dir();
    let pid = std::process::id();
    let with_ao = run(
        "showcase",
        &["--headless", "--size", "160x90"],
        &dir.join(format!("mlssao-showcase-{pid}.png")),
    );
    let without = run(
        "showcase",
        &["--headless", "--size", "160x90", "--no-ao"],
        &dir.join(format!("mlssao-showcase-noao-{pid}.png")),
    );
    assert_ne!(
        with_ao, without,
        "the showcase looks the same with and without AO"
    );
}

pub fn compare_builtin_headless_writes_both_halves(_h: &mut crate::harness::Harness) {
    let out = std::env::temp_dir().join(format!("mlssao-compare-{}.png", std::process::id()));
    let bytes = run("compare_builtin", &["--headless", "--size", "96x54"], &out);
    // A PNG's IHDR holds the width at bytes 16..20: the two halves side by side.
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    assert_eq!(width, 2 * 96);
}

/// Writes a glTF file with one mesh: a 2 × 2 floor meeting a 2 × 2 wall, so AO darkens
/// the crease. Positions, normals and indices sit in a base64 buffer inside the JSON.
fn write_corner_gltf(path: &std::path::Path) {
    type Quad = ([f32; 3], [f32; 3], [f32; 3], [f32; 3]);
    let quads: [Quad; 2] = [
        // (corner, edge u, edge v, normal): floor y = 0, wall z = −1.
        (
            [-1.0, 0.0, -1.0],
            [0.0, 0.0, 2.0],
            [2.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        ),
        (
            [-1.0, 0.0, -1.0],
            [2.0, 0.0, 0.0],
            [0.0, 2.0, 0.0],
            [0.0, 0.0, 1.0],
        ),
    ];
    let (mut positions, mut normals, mut indices) = (Vec::new(), Vec::new(), Vec::new());
    for (i, (corner, u, v, normal)) in quads.iter().enumerate() {
        for (a, b) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            positions.extend((0..3).map(|k| corner[k] + a * u[k] + b * v[k]));
            normals.extend_from_slice(normal);
        }
        let base = 4 * i as u16;
        indices.extend([0, 1, 2, 0, 2, 3].map(|k| base + k));
    }
    let mut bytes: Vec<u8> = positions
        .iter()
        .flat_map(|f: &f32| f.to_le_bytes())
        .collect();
    bytes.extend(normals.iter().flat_map(|f: &f32| f.to_le_bytes()));
    bytes.extend(indices.iter().flat_map(|i: &u16| i.to_le_bytes()));
    let (p_len, i_len) = (positions.len() * 4, indices.len() * 2);
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1}},"indices":2}}]}}],
"buffers":[{{"byteLength":{total},"uri":"data:application/octet-stream;base64,{data}"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":{p_len}}},{{"buffer":0,"byteOffset":{p_len},"byteLength":{p_len}}},{{"buffer":0,"byteOffset":{n_end},"byteLength":{i_len}}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":8,"type":"VEC3","min":[-1,0,-1],"max":[1,2,1]}},{{"bufferView":1,"componentType":5126,"count":8,"type":"VEC3"}},{{"bufferView":2,"componentType":5123,"count":12,"type":"SCALAR"}}]}}"#,
        total = bytes.len(),
        data = base64(&bytes),
        n_end = 2 * p_len,
    );
    std::fs::write(path, json).unwrap();
}

fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, &b)| n | (b as u32) << (16 - 8 * i));
        for i in 0..4 {
            out.push(if i <= chunk.len() {
                ALPHABET[(n >> (18 - 6 * i) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    out
}

/// `--scene PATH.gltf` loads a user's file; our AO and Bevy's both change its image.
pub fn showcase_loads_a_gltf_scene(_h: &mut crate::harness::Harness) {
    let dir = std::env::temp_dir();
    let pid = std::process::id();
    let gltf = dir.join(format!("mlssao-corner-{pid}.gltf"));
    write_corner_gltf(&gltf);
    let gltf_arg = gltf.to_str().unwrap();
    let render = |extra: &[&str], name: &str| {
        let mut args = vec!["--headless", "--size", "160x90", "--scene", gltf_arg];
        args.extend_from_slice(extra);
        run(
            "showcase",
            &args,
            &dir.join(format!("mlssao-gltf-{name}-{pid}.png")),
        )
    };
    let ours = render(&[], "ours");
    let bevy = render(&["--bevy-ssao"], "bevy");
    let without = render(&["--no-ao"], "none");
    let _ = std::fs::remove_file(&gltf);
    assert_ne!(ours, without, "our AO does not change the glTF scene");
    assert_ne!(bevy, without, "Bevy's SSAO does not change the glTF scene");
    assert_ne!(ours, bevy, "our AO and Bevy's give the same image");
}
