//! Every WGSL shader of the crate, in every shader-def permutation, composed with naga_oil
//! against Bevy's own shader modules and validated by naga, on the CPU.
//!
//! The files are found by walking `src/`, so a new shader cannot be left out: each must
//! have an entry in [`PERMUTATIONS`], and every shader def its source (or one of our
//! libraries it imports) tests must be one of that entry's defs.

use std::{
    collections::{BTreeMap, BTreeSet, HashMap},
    path::{Path, PathBuf},
    process::Command,
};

use naga::valid::{Capabilities, ValidationFlags, Validator};
use naga_oil::compose::{
    ComposableModuleDescriptor, Composer, NagaModuleDescriptor, ShaderDefValue,
    get_preprocessor_data,
};

/// A shader def a pipeline may set.
#[derive(Clone, Copy, Debug)]
enum Def {
    Flag(&'static str),
    /// A def with a value (only the value's presence is permuted).
    UInt(&'static str, u32),
}

impl Def {
    fn name(self) -> &'static str {
        match self {
            Def::Flag(name) | Def::UInt(name, _) => name,
        }
    }

    fn value(self) -> ShaderDefValue {
        match self {
            Def::Flag(_) => ShaderDefValue::Bool(true),
            Def::UInt(_, value) => ShaderDefValue::UInt(value),
        }
    }
}

use Def::{Flag, UInt};

/// One choice a pipeline makes: it sets exactly one of the alternatives.
type Axis = &'static [&'static [Def]];

/// A def a pipeline sets or not.
macro_rules! optional {
    ($def:expr) => {
        &[&[], &[$def]]
    };
}

/// The AO storage format: `R16Float` where the adapter can store to it (see
/// `AoFormat::shader_defs`).
const AO_FORMAT: Axis = optional!(Flag("AO_FORMAT_R16FLOAT"));

/// The measuring build (`TexelReadCountPlugin`): the stages that read depth count their
/// reads.
const COUNTING: Axis = optional!(Flag("COUNT_TEXEL_READS"));

/// The AO pass's estimator (none: `Horizon`) with the layers it reads: at most one
/// estimator; the layers (`MULTI_LAYER`: more than one, or a border) with any of them; each
/// layer's facing (`LAYER_FACING`) only with the layers, for the estimators that tell an
/// object's front from its back (`occlusion/mod.rs`, `estimator_shader_def` and
/// `LayerBindings`). One axis, so that no combination sets two estimators.
const ESTIMATOR_AND_LAYERS: Axis = &[
    &[],
    &[Flag("MULTI_LAYER")],
    &[Flag("ESTIMATOR_COSINE_HORIZON")],
    &[Flag("ESTIMATOR_COSINE_HORIZON"), Flag("MULTI_LAYER")],
    &[Flag("ESTIMATOR_BITMASK")],
    &[Flag("ESTIMATOR_BITMASK"), Flag("MULTI_LAYER")],
    &[
        Flag("ESTIMATOR_BITMASK"),
        Flag("MULTI_LAYER"),
        Flag("LAYER_FACING"),
    ],
    &[Flag("ESTIMATOR_RAY_MARCHED")],
    &[Flag("ESTIMATOR_RAY_MARCHED"), Flag("MULTI_LAYER")],
    &[
        Flag("ESTIMATOR_RAY_MARCHED"),
        Flag("MULTI_LAYER"),
        Flag("LAYER_FACING"),
    ],
];

/// The defs every pipeline of the crate sets (`compute::shared_shader_defs` in `src/`),
/// here with the values the crate uses: the shaders substitute them (`#{NAME}`) rather
/// than test them, so they are set in every permutation and not permuted.
const SHARED: &[Def] = &[
    UInt("WORKGROUP_SIZE", 8),
    UInt("REFINE_WORKGROUP_SIZE", 64),
    UInt("DEBUG_SAMPLE_REACH", 1),
    UInt("DEBUG_REFINEMENT_MASK", 2),
    UInt("DEBUG_DEPTH_LAYER", 4),
    UInt("DEBUG_BORDER", 8),
    UInt("DEBUG_LAYER_FACING", 16),
];

/// Each entry shader under `src/` with the choices its pipelines make. Every combination
/// (one alternative of each axis) is composed and validated; add a def here as soon as a
/// pipeline can set it.
const PERMUTATIONS: &[(&str, &[Axis])] = &[
    (
        "occlusion/occlusion.wgsl",
        &[
            AO_FORMAT,
            optional!(Flag("HALF_RESOLUTION")),
            ESTIMATOR_AND_LAYERS,
            COUNTING,
        ],
    ),
    (
        "peel/peel.wgsl",
        &[
            optional!(Flag("SKINNED")),
            optional!(Flag("MORPH_TARGETS")),
            // Set by Bevy's `setup_morph_and_skinning_defs` and `MeshPipeline` where
            // storage buffers are unavailable (WebGL 2); read by its mesh, skinning and
            // morph modules. 64 is an example batch size.
            optional!(Flag("SKINS_USE_UNIFORM_BUFFERS")),
            optional!(UInt("PER_OBJECT_BUFFER_BATCH_SIZE", 64)),
            // Alpha-masked materials; their texture's UVs where the mesh has them.
            &[
                &[],
                &[Flag("ALPHA_MASK")],
                &[Flag("ALPHA_MASK"), Flag("VERTEX_UVS")],
            ],
            // Layer 0 in the border culls as the material does.
            &[
                &[],
                &[Flag("CULL_BACK_IN_LAYER_0")],
                &[Flag("CULL_FRONT_IN_LAYER_0")],
            ],
            // Each layer's facing, for the estimators that use it.
            optional!(Flag("LAYER_FACING")),
            // The single-pass capture into lists of surfaces, and their resolve.
            optional!(Flag("SINGLE_PASS")),
        ],
    ),
    ("peel/prepass_copy.wgsl", &[]),
    ("layer_count/coverage.wgsl", &[COUNTING]),
    ("reach/reach.wgsl", &[COUNTING]),
    (
        "downsample/downsample.wgsl",
        &[optional!(Flag("LAYER_FACING")), COUNTING],
    ),
    (
        "upsample/upsample.wgsl",
        &[AO_FORMAT, optional!(Flag("DUAL")), COUNTING],
    ),
    (
        "blur/blur.wgsl",
        &[
            AO_FORMAT,
            optional!(Flag("BLUR_HORIZONTAL")),
            optional!(Flag("BLUR_FOLLOWS_HISTORY")),
            COUNTING,
        ],
    ),
    (
        "temporal/temporal.wgsl",
        &[
            AO_FORMAT,
            &[&[Flag("TEMPORAL_ACCUMULATE")], &[Flag("TEMPORAL_RESOLVE")]],
            COUNTING,
        ],
    ),
    ("capture/capture.wgsl", &[]),
    ("debug_view/debug_view.wgsl", &[]),
    (
        "resolve/resolve.wgsl",
        // The sample count is always set (4 as an example); the motion vectors where the
        // camera accumulates.
        &[
            &[&[UInt("SAMPLE_COUNT", 4)]],
            optional!(Flag("MOTION_VECTORS")),
        ],
    ),
];

/// Panics on a combination no pipeline sets, so that a change to [`PERMUTATIONS`] cannot
/// validate one by mistake: two estimators at once, or the AO pass reading the layers'
/// facing without the layers or for an estimator that does not use it.
fn check_combination(file_path: &str, chosen: &[Def]) {
    let has = |name: &str| chosen.iter().any(|d| d.name() == name);
    let estimators = chosen
        .iter()
        .filter(|d| d.name().starts_with("ESTIMATOR_"))
        .count();
    assert!(
        estimators <= 1,
        "{file_path} {chosen:?}: more than one estimator"
    );
    if file_path == "occlusion/occlusion.wgsl" && has("LAYER_FACING") {
        assert!(
            has("MULTI_LAYER") && (has("ESTIMATOR_BITMASK") || has("ESTIMATOR_RAY_MARCHED")),
            "{file_path} {chosen:?}: facing without the layers, or for an estimator that does not use it"
        );
    }
}

/// Every combination of one alternative per axis.
fn combinations(axes: &[Axis]) -> Vec<Vec<Def>> {
    axes.iter().fold(vec![Vec::new()], |done, axis| {
        done.iter()
            .flat_map(|defs| {
                axis.iter().map(move |alternative| {
                    let mut defs = defs.clone();
                    defs.extend_from_slice(alternative);
                    defs
                })
            })
            .collect()
    })
}

/// The naga capabilities the crate can count on: none. It requests no wgpu feature;
/// Bevy's `WgpuSettings` requires only `TEXTURE_ADAPTER_SPECIFIC_FORMAT_FEATURES` (which
/// lets the AO be stored as `r16float` and maps to no naga capability) and otherwise takes
/// whatever the adapter offers, which may be nothing more
/// (`wgpu_naga_bridge::features_to_naga_capabilities`). The Bevy modules the shaders
/// import need none either.
const CAPABILITIES: Capabilities = Capabilities::empty();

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

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every `*.wgsl` file under `dir`, with its path relative to `dir` (`/`-separated).
fn wgsl_files(dir: &Path) -> BTreeMap<String, PathBuf> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, PathBuf>) {
        let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(root, &path, out);
            } else if path.extension().is_some_and(|e| e == "wgsl") {
                let relative = path.strip_prefix(root).unwrap();
                let name: Vec<_> = relative.iter().map(|c| c.to_string_lossy()).collect();
                out.insert(name.join("/"), path);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// The import path a WGSL library declares, if it is one.
fn import_path(source: &str) -> Option<String> {
    source.lines().find_map(|line| {
        let rest = line.trim().strip_prefix("#define_import_path")?;
        Some(rest.trim().to_string())
    })
}

/// The shader defs a WGSL source tests (`#ifdef`, `#ifndef`, `#else ifdef`, `#if`).
fn tested_defs(source: &str) -> BTreeSet<String> {
    let mut defs = BTreeSet::new();
    for line in source.lines() {
        let line = line.trim();
        let Some(directive) = line.strip_prefix('#') else {
            continue;
        };
        let directive = directive.strip_prefix("else").map_or(directive, str::trim);
        let rest = ["ifdef", "ifndef", "if"]
            .iter()
            .find_map(|d| directive.strip_prefix(d).filter(|r| r.starts_with(' ')));
        if let Some(rest) = rest
            && let Some(name) = rest.split_whitespace().next()
        {
            defs.insert(name.to_string());
        }
    }
    defs
}

/// WGSL libraries by import path: ours (under `src/`) and those of the Bevy crates our
/// shaders import from, added to the composer on demand, dependencies first.
struct Libraries {
    sources: HashMap<String, (String, String)>,
    added: BTreeSet<String>,
    /// Bevy crates already indexed.
    indexed: BTreeSet<String>,
}

impl Libraries {
    fn index(&mut self, files: &BTreeMap<String, PathBuf>) {
        for (name, path) in files {
            let source = read(path);
            if let Some(import) = import_path(&source) {
                // A few Bevy paths are defined twice (meshlet variants); keep the first and
                // fail only if one of those is ever imported.
                self.sources
                    .entry(import)
                    .and_modify(|entry| entry.0 = format!("(defined twice: {name}, {})", entry.0))
                    .or_insert_with(|| (name.clone(), source));
            }
        }
    }

    /// Adds the modules `source` imports, recursively; returns the import paths of our
    /// own libraries among them.
    fn add_imports(&mut self, composer: &mut Composer, source: &str) -> BTreeSet<String> {
        let (_, imports, _) = get_preprocessor_data(source);
        let mut ours = BTreeSet::new();
        for import in imports {
            let module = import.import;
            let krate = module.split("::").next().unwrap().to_string();
            if krate == "bevy_multilayer_ssao" {
                ours.insert(module.clone());
            } else if self.indexed.insert(krate.clone()) {
                let dir = crate_dir(&format!("{krate}-0.19.1"));
                self.index(&wgsl_files(&dir.join("src")));
            }
            if self.added.contains(&module) {
                continue;
            }
            let (file_path, source) = self
                .sources
                .get(&module)
                .unwrap_or_else(|| panic!("no WGSL file defines `{module}`"))
                .clone();
            assert!(!file_path.starts_with('('), "`{module}` {file_path}");
            ours.extend(self.add_imports(composer, &source));
            let added = composer.add_composable_module(ComposableModuleDescriptor {
                source: &source,
                file_path: &file_path,
                ..Default::default()
            });
            if let Err(e) = added {
                panic!("{file_path}: {}", e.emit_to_string(composer));
            }
            self.added.insert(module);
        }
        ours
    }
}

pub fn every_permutation_composes_and_validates() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let files = wgsl_files(&src);
    let mut libraries = Libraries {
        sources: HashMap::new(),
        added: BTreeSet::new(),
        indexed: BTreeSet::new(),
    };
    libraries.index(&files);
    let our_libraries: BTreeMap<String, String> = files
        .iter()
        .filter_map(|(name, path)| Some((import_path(&read(path))?, name.clone())))
        .collect();
    let entries: BTreeSet<&str> = files
        .keys()
        .map(String::as_str)
        .filter(|name| !our_libraries.values().any(|l| l == name))
        .collect();
    let listed: BTreeSet<&str> = PERMUTATIONS.iter().map(|(name, _)| *name).collect();
    assert_eq!(
        listed, entries,
        "PERMUTATIONS must list exactly the entry shaders under src/"
    );

    let mut composer = Composer::default().with_capabilities(CAPABILITIES);
    let mut validated = BTreeSet::new();
    let mut count = 0;
    for (file_path, axes) in PERMUTATIONS {
        let source = read(&files[*file_path]);
        let imported = libraries.add_imports(&mut composer, &source);
        // Defs tested by the shader or by one of our libraries it imports.
        let mut tested = tested_defs(&source);
        for library in &imported {
            validated.insert(our_libraries[library].clone());
            tested.extend(tested_defs(&read(&files[&our_libraries[library]])));
        }
        let names: BTreeSet<String> = axes
            .iter()
            .flat_map(|axis| axis.iter().flat_map(|a| a.iter()))
            .map(|d| d.name().to_string())
            .collect();
        let missing: Vec<_> = tested.difference(&names).collect();
        assert!(
            missing.is_empty(),
            "{file_path} tests {missing:?}: add them to its PERMUTATIONS entry"
        );

        for chosen in combinations(axes) {
            check_combination(file_path, &chosen);
            let shader_defs: HashMap<String, ShaderDefValue> = SHARED
                .iter()
                .chain(&chosen)
                .map(|d| (d.name().to_string(), d.value()))
                .collect();
            let module = composer
                .make_naga_module(NagaModuleDescriptor {
                    source: &source,
                    file_path,
                    shader_defs,
                    ..Default::default()
                })
                .unwrap_or_else(|e| {
                    panic!("{file_path} {chosen:?}: {}", e.emit_to_string(&composer))
                });
            Validator::new(ValidationFlags::all(), CAPABILITIES)
                .validate(&module)
                .unwrap_or_else(|e| panic!("{file_path} {chosen:?}: {e:?}"));
            count += 1;
        }
        validated.insert(file_path.to_string());
    }
    let found: BTreeSet<String> = files.keys().cloned().collect();
    assert_eq!(
        validated, found,
        "the files validated (entry shaders and the libraries they import) are not every \
         WGSL file under src/"
    );
    println!(
        "    {count} permutations of {} shaders validated",
        PERMUTATIONS.len()
    );
}
