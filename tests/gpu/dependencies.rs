//! What a game pays for: with default features, the crate brings Bevy and nothing that
//! Bevy does not already compile.

use std::process::Command;

/// Crates only the `reference` feature may bring (the CPU ray tracer and its image output).
const REFERENCE_ONLY: &[&str] = &["obvhs", "rayon", "png"];

/// A throwaway game depending on this crate with default features, resolved offline
/// against this checkout's lock file: the crate's normal dependencies there are Bevy and
/// crates of Bevy's own tree at the version Bevy uses (`wgpu`, for the budget's
/// timestamp queries, which Bevy does not re-export), none of the reference's crates.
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
    // `name vX.Y.Z` of `package` and of the crates below it, `depth` levels down.
    let tree = |package: &str, depth: &str| {
        let output = Command::new(&cargo)
            .args([
                "tree",
                "--offline",
                "-e",
                "normal",
                "-p",
                package,
                "--depth",
                depth,
                "--prefix",
                "none",
                "-f",
                "{p}",
            ])
            .current_dir(&game)
            .output()
            .expect("cargo did not start");
        assert!(
            output.status.success(),
            "cargo tree failed: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        String::from_utf8_lossy(&output.stdout).into_owned()
    };
    let stdout = tree("bevy_multilayer_ssao", "1");
    let bevy_tree = tree("bevy", "999");
    let _ = std::fs::remove_dir_all(&game);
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
    assert_eq!(direct.first(), Some(&"bevy"), "unexpected tree:\n{stdout}");
    // Every other direct dependency at a name and version Bevy's own tree has.
    let in_bevy: std::collections::HashSet<&str> = bevy_tree
        .lines()
        .map(|line| line.trim_end_matches(" (*)"))
        .collect();
    let beyond_bevy: Vec<&str> = stdout
        .lines()
        .skip(1)
        .map(|line| line.trim_end_matches(" (*)"))
        .filter(|package| !package.starts_with("bevy ") && !in_bevy.contains(package))
        .collect();
    assert!(
        beyond_bevy.is_empty(),
        "with default features the crate brings {beyond_bevy:?}, which Bevy does not:\n{stdout}"
    );
}
