//! Every case-shaped function of this suite is registered: the custom harness runs only
//! what `CPU_CASES` and `GPU_CASES` list, so an unlisted case would be skipped silently.

use std::{collections::BTreeSet, path::Path};

/// What kind of case a signature makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// `pub fn name()`.
    Cpu,
    /// `pub fn name(h: &mut Harness)`.
    Gpu,
}

/// The parameter list and what follows it up to the body, of the `pub fn` at `rest` (just
/// after `pub fn NAME`); `None` for generic functions.
fn signature(rest: &str) -> Option<(&str, &str)> {
    let rest = rest.trim_start();
    let rest = rest.strip_prefix('(')?;
    let mut depth = 1;
    let close = rest.char_indices().find_map(|(i, c)| {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            _ => {}
        }
        (depth == 0).then_some(i)
    })?;
    let after = &rest[close + 1..];
    let end = after.find(['{', ';']).unwrap_or(after.len());
    Some((&rest[..close], &after[..end]))
}

/// The case kind of a parameter list and return part, if it is case-shaped: no return
/// type, and no parameter or a single `&mut Harness`.
fn case_kind(parameters: &str, returns: &str) -> Option<Kind> {
    if !returns.trim().is_empty() {
        return None;
    }
    let compact: String = parameters.chars().filter(|c| !c.is_whitespace()).collect();
    let compact = compact.trim_end_matches(',');
    if compact.is_empty() {
        return Some(Kind::Cpu);
    }
    let (pattern, ty) = compact.split_once(':')?;
    let single = !pattern.is_empty() && !ty.contains(',');
    let harness = [
        "&mutHarness",
        "&mutharness::Harness",
        "&mutcrate::harness::Harness",
    ];
    (single && harness.contains(&ty)).then_some(Kind::Gpu)
}

/// `module::function` and kind of every case-shaped `pub fn` in `source`.
fn cases_in(module: &str, source: &str) -> Vec<(String, Kind)> {
    // Line comments may mention `pub fn` (docs, tables); strings here do not.
    let code: String = source
        .lines()
        .map(|line| line.find("//").map_or(line, |i| &line[..i]))
        .collect::<Vec<_>>()
        .join("\n");
    let mut found = Vec::new();
    let mut rest = code.as_str();
    while let Some(at) = rest.find("pub fn ") {
        rest = &rest[at + "pub fn ".len()..];
        let name_len = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        let name = &rest[..name_len];
        if let Some((parameters, returns)) = signature(&rest[name_len..])
            && let Some(kind) = case_kind(parameters, returns)
        {
            found.push((format!("{module}::{name}"), kind));
        }
    }
    found
}

pub fn every_case_is_registered() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/gpu");
    let mut found = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap().flatten() {
        let path = entry.path();
        if path.extension().is_none_or(|e| e != "rs") {
            continue;
        }
        let module = path.file_stem().unwrap().to_string_lossy().to_string();
        let source = std::fs::read_to_string(&path).unwrap();
        found.extend(cases_in(&module, &source));
    }
    let cpu: BTreeSet<String> = crate::CPU_CASES.iter().map(|c| c.0.to_string()).collect();
    let gpu: BTreeSet<String> = crate::GPU_CASES.iter().map(|c| c.0.to_string()).collect();
    assert_eq!(
        cpu.len() + gpu.len(),
        crate::CPU_CASES.len() + crate::GPU_CASES.len(),
        "a case is registered twice"
    );
    let missing: Vec<String> = found
        .iter()
        .filter(|(name, kind)| match kind {
            Kind::Cpu => !cpu.contains(name),
            Kind::Gpu => !gpu.contains(name),
        })
        .map(|(name, kind)| format!("{name} ({kind:?})"))
        .collect();
    assert!(
        missing.is_empty(),
        "case-shaped functions missing from CPU_CASES/GPU_CASES: {missing:?}"
    );
    // The scan must see the cases that are registered, or it proves nothing.
    let seen: BTreeSet<&String> = found.iter().map(|(name, _)| name).collect();
    let unseen: Vec<&String> = cpu
        .iter()
        .chain(&gpu)
        .filter(|n| !seen.contains(n))
        .collect();
    assert!(
        unseen.is_empty(),
        "registered but not found by the scan: {unseen:?}"
    );
    println!("    {} cases found, all registered", found.len());
}
