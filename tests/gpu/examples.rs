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
