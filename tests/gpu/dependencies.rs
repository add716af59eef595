//! What a game pays for: with default features, the crate brings Bevy and nothing else.

use std::process::Command;

/// Crates only the `reference` feature may bring (the CPU ray tracer and its image output).
const REFERENCE_ONLY: &[&str] = &["obvhs", "rayon", "png"];

/// A throwaway game depending on this crate with default features, resolved offline
/// against this checkout's lock file: the crate's normal dependencies there are Bevy
/// alone, none of the reference's crates.
pub fn a_game_compiles_bevy_and_nothing_else_of_ours() {
    let manifest_dir = env!("CARGO_MANIFEST_DIR");
    let game = std::env::temp_dir().join(format!("mlssao-game-{}", std::process::id()));
    std::fs::create_dir_all(game.join("src")).unwrap();
    std::fs::write(
        game.join("Cargo.toml"),
        format!(
            "[package]\nname = \"game\"\nversion = \"0.0.0\"\nedition = \"2024\"\n\n\
             [dependencies]\nbevy_multilayer_ssao = {{ path = {manifest_dir:?} }}\n\n\
             [workspace]\n"
        ),
    )
    .unwrap();
    std::fs::write(game.join("src/main.rs"), "fn main() {}\n").unwrap();
    // The crate's own lock file pins the versions it was tested with and lets the
    // resolution run without the network.
    std::fs::copy(
        std::path::Path::new(manifest_dir).join("Cargo.lock"),
        game.join("Cargo.lock"),
    )
    .unwrap();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let output = Command::new(cargo)
        .args([
            "tree",
            "--offline",
            "-e",
            "normal",
            "-p",
            "bevy_multilayer_ssao",
            "--depth",
            "1",
            "--prefix",
            "none",
            "-f",
            "{p}",
        ])
        .current_dir(&game)
        .output()
        .expect("cargo did not start");
    let _ = std::fs::remove_dir_all(&game);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    // The crate itself, then its direct dependencies.
    let crates: Vec<&str> = stdout
        .lines()
        .filter_map(|line| line.split_whitespace().next())
        .collect();
    assert_eq!(
        crates.first(),
        Some(&"bevy_multilayer_ssao"),
        "unexpected tree:\n{stdout}"
    );
    let direct: Vec<&str> = crates[1..].to_vec();
    let reference_only: Vec<&&str> = direct
        .iter()
        .filter(|c| REFERENCE_ONLY.contains(c))
        .collect();
    assert!(
        reference_only.is_empty(),
        "with default features a game also compiles {reference_only:?}"
    );
    assert_eq!(
        direct,
        ["bevy"],
        "with default features the crate depends on more than Bevy:\n{stdout}"
    );
}
