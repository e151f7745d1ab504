//! The floors of the library (docs/architecture.md), read from its sources: the physics, ground
//! floor, touches neither the file system, the terminal nor the processes, and names nothing of
//! the floors above it (the store, the workflow, the report, the CLI); the store names nothing
//! of the crate but itself; within the physics no import runs in a circle, nor between the
//! files of any module folder. A `use` or path
//! in code counts, a doc comment does not.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The physics' modules, from the ground up (`crate::<name>`): each names only those before it.
const PHYSICS: [&str; 15] = [
    "units",
    "param",
    "pool",
    "ib",
    "fluid",
    "lattice",
    "elastic",
    "integrator",
    "scene",
    "model",
    "stability",
    "diagnostics",
    "flow",
    "analysis",
    "simulation",
];

/// The floors above the physics.
const ABOVE_PHYSICS: [&str; 11] = [
    "store",
    "study",
    "stages",
    "runner",
    "report",
    "export",
    "slurm",
    "plot",
    "cli",
    "error",
    "interrupt",
];

/// What the physics may not touch: the file system, the terminal, processes, the environment.
const EFFECTS: [&str; 8] = [
    "std::fs",
    "std::io",
    "std::process",
    "std::env",
    "std::net",
    "println!",
    "eprintln!",
    "File::",
];

/// The sources of module `name`: `src/<name>.rs` or every file under `src/<name>/`.
fn sources(name: &str) -> Vec<(String, String)> {
    let file = format!("src/{name}.rs");
    if Path::new(&file).exists() {
        return vec![(file.clone(), std::fs::read_to_string(&file).unwrap())];
    }
    let mut out = Vec::new();
    let mut dirs = vec![format!("src/{name}")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{d}: {e}")) {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p.display().to_string());
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push((
                    p.display().to_string(),
                    std::fs::read_to_string(&p).unwrap(),
                ));
            }
        }
    }
    assert!(!out.is_empty(), "module `{name}` has no sources");
    out
}

/// The code of a source file: its lines without comments (`//`, `///`, `//!` to the line's end).
fn code(text: &str) -> String {
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The crate modules a source names in its code (`crate::x`, `crate::{x, ...}` counted once
/// per `x`).
fn named_modules(code: &str) -> BTreeSet<String> {
    named_after(code, "crate::")
}

/// The names that follow `prefix` in `code` (`prefix x`, `prefix{x, ...}` counted once per `x`).
fn named_after(code: &str, prefix: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices(prefix) {
        let rest = &code[i + prefix.len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let group = &group[..group.find('}').unwrap_or(group.len())];
            for part in group.split(',') {
                let name: String = part
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                out.insert(name);
            }
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            out.insert(name);
        }
    }
    out
}

#[test]
fn the_physics_touches_no_file_terminal_or_floor_above_it() {
    let mut found = Vec::new();
    for m in PHYSICS {
        for (file, text) in sources(m) {
            let code = code(&text);
            for effect in EFFECTS {
                if code.contains(effect) {
                    found.push(format!("{file}: {effect}"));
                }
            }
            for named in named_modules(&code) {
                if ABOVE_PHYSICS.contains(&named.as_str()) {
                    found.push(format!("{file}: crate::{named}"));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "the physics reaches out of its floor (docs/architecture.md):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_store_names_nothing_of_the_crate_but_itself() {
    let mut found = Vec::new();
    for (file, text) in sources("store") {
        for named in named_modules(&code(&text)) {
            if named != "store" {
                found.push(format!("{file}: crate::{named}"));
            }
        }
    }
    assert!(
        found.is_empty(),
        "the store is a ground floor of its own:\n{}",
        found.join("\n")
    );
}

/// Every physics module names only modules below it in [`PHYSICS`]: no arrow up, so no circle.
#[test]
fn within_the_physics_every_import_points_down() {
    let order: BTreeMap<&str, usize> = PHYSICS
        .into_iter()
        .enumerate()
        .map(|(i, m)| (m, i))
        .collect();
    let mut found = Vec::new();
    for (m, &level) in &order {
        for (file, text) in sources(m) {
            for named in named_modules(&code(&text)) {
                if let Some(&other) = order.get(named.as_str()) {
                    if other > level {
                        found.push(format!("{file} (`{m}`) names `{named}`, a floor above it"));
                    }
                }
            }
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n"));
}

/// The files of a module folder import each other without a circle: `super::x` or
/// `crate::<folder>::x` from file `y` is an arrow y -> x. Aside: `mod.rs`, the folder's root, and
/// `error.rs`, the folder's error type, which every file returns and whose variants carry the
/// types of the files that fail (a lock's holder, a key).
#[test]
fn no_circle_between_the_files_of_a_folder() {
    let mut found = Vec::new();
    for folder in [
        "cli", "store", "runner", "report", "study", "lattice", "elastic", "ib", "fluid",
    ] {
        let files: BTreeMap<String, String> = sources(folder)
            .into_iter()
            .filter_map(|(path, text)| {
                let p = Path::new(&path);
                let stem = p.file_stem()?.to_str()?.to_string();
                (p.parent()? == Path::new("src").join(folder)
                    && !["mod", "error"].contains(&stem.as_str()))
                .then(|| (stem, code(&text)))
            })
            .collect();
        let arrows: BTreeMap<&str, BTreeSet<String>> = files
            .iter()
            .map(|(stem, code)| {
                let mut to = named_after(code, "super::");
                to.extend(named_after(code, &format!("crate::{folder}::")));
                to.retain(|t| t != stem && files.contains_key(t));
                (stem.as_str(), to)
            })
            .collect();
        // A circle: a file that reaches itself along the arrows.
        for start in arrows.keys() {
            let mut seen = BTreeSet::new();
            let mut todo: Vec<&str> = arrows[start].iter().map(String::as_str).collect();
            while let Some(f) = todo.pop() {
                if f == *start {
                    found.push(format!(
                        "src/{folder}/{start}.rs reaches itself through {seen:?}"
                    ));
                    break;
                }
                if seen.insert(f) {
                    todo.extend(arrows[f].iter().map(String::as_str));
                }
            }
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n"));
}

/// The checks above are checks: the parser finds what they look for.
#[test]
fn the_source_reader_finds_imports_and_skips_comments() {
    let text = "use crate::{fluid::Grid, ib};\n/// crate::store\nlet x = crate::units::nm(1.0); // crate::cli\n";
    let named = named_modules(&code(text));
    assert_eq!(named, ["fluid", "ib", "units"].map(String::from).into());
    let siblings = named_after(
        &code("use super::{lock, fsio::X};\nsuper::key::Key"),
        "super::",
    );
    assert_eq!(siblings, ["fsio", "key", "lock"].map(String::from).into());
}
