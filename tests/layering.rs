//! The floors of the library (docs/architecture.md), read from the source tree, whose folders
//! are the floors: `src/physics/` (the ground floor: touches neither the file system, the
//! terminal nor the processes, and within it every module names only those below it),
//! `src/store/` (a ground floor of its own, naming nothing of the crate but itself),
//! `src/workflow/`, `src/output/` and `src/cli/`, each naming only the floors below it; and no
//! import runs in a circle between the files of any module folder. A `use` or a path in code
//! counts (`crate::x`, `super::x`, `self::x`, resolved against the file's module), a comment or a
//! doc comment does not.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The floors, from the ground up (`src/<floor>/`, `crate::<floor>`), each with the floors its
/// code may name: its own and those below it, except the store, a ground floor of its own.
const FLOORS: [(&str, &[&str]); 5] = [
    ("physics", &["physics"]),
    ("store", &["store"]),
    ("workflow", &["physics", "store", "workflow"]),
    ("output", &["physics", "store", "workflow", "output"]),
    ("cli", &["physics", "store", "workflow", "output", "cli"]),
];

/// What `src/lib.rs` re-exports at the crate root, and the module it comes from: naming
/// `crate::Error` is naming `crate::workflow::error`, in the workflow.
const ROOT_REEXPORTS: [(&str, &[&str]); 2] = [
    ("Error", &["workflow", "error"]),
    ("ParamError", &["physics", "param"]),
];

/// What `src/` holds besides the floor folders.
const ROOT_FILES: [&str; 2] = ["lib.rs", "main.rs"];

/// The physics' modules, from the ground up (`crate::physics::<name>`, a file
/// `src/physics/<name>.rs` or a folder `src/physics/<name>/`): each names only those before it.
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

/// A source file: its path, its module path in the crate (`src/physics/fluid/solver.rs`:
/// `physics::fluid::solver`; a `mod.rs` is its folder's module) and its code.
struct Source {
    path: PathBuf,
    module: Vec<String>,
    code: String,
}

impl Source {
    /// The crate paths the file names in its code, resolved to absolute ones (without the
    /// leading `crate`); `super` and `self` count from the module they are written in, an
    /// inline one (`mod tests { use super::*; }`) included.
    fn named(&self) -> Vec<Vec<String>> {
        let inline = inline_modules(&self.code);
        named_paths(&self.code)
            .into_iter()
            .map(|(at, path)| {
                let mut module = self.module.clone();
                module.extend(
                    inline
                        .iter()
                        .filter(|(span, _)| span.contains(&at))
                        .map(|(_, name)| name.clone()),
                );
                let path = resolve(&module, &path)
                    .unwrap_or_else(|e| panic!("{}: {e}", self.path.display()));
                unalias(path)
            })
            .collect()
    }
}

/// The module path of a file under `src/`.
fn module_of(path: &Path) -> Vec<String> {
    let rel = path.strip_prefix("src").unwrap();
    let mut module: Vec<String> = rel
        .iter()
        .map(|c| c.to_str().unwrap().to_string())
        .collect();
    let last = module.pop().unwrap();
    let stem = last.strip_suffix(".rs").unwrap();
    if !["mod", "lib", "main"].contains(&stem) {
        module.push(stem.to_string());
    }
    module
}

/// Every `.rs` file under `dir` (at any depth), sorted.
fn sources(dir: &str) -> Vec<Source> {
    let mut out = Vec::new();
    let mut dirs = vec![PathBuf::from(dir)];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let text = std::fs::read_to_string(&p).unwrap();
                out.push(Source {
                    module: module_of(&p),
                    code: code(&text),
                    path: p,
                });
            }
        }
    }
    out.sort_by(|a, b| a.path.cmp(&b.path));
    out
}

/// The sources of floor `floor` (`src/<floor>/`), failing loudly if the folder is missing, has
/// no `mod.rs` or holds nothing else, so that a move cannot make a check vacuous.
fn floor(floor: &str) -> Vec<Source> {
    let dir = format!("src/{floor}");
    assert!(
        Path::new(&dir).is_dir(),
        "the floor folder {dir}/ is missing (docs/architecture.md)"
    );
    assert!(
        Path::new(&dir).join("mod.rs").is_file(),
        "the floor folder {dir}/ has no mod.rs"
    );
    let out = sources(&dir);
    assert!(
        out.len() > 1,
        "the floor folder {dir}/ holds nothing but its mod.rs"
    );
    out
}

/// The code of a source file: its text without comments (`//`, `///`, `//!` to the line's end,
/// `/* ... */`) and with every string and character literal emptied (`"..."` becomes `""`), so
/// that neither a comment nor a message counts as code. Lines stay where they were.
fn code(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < c.len() {
        let next = c.get(i + 1).copied();
        if c[i] == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if c[i] == '\n' {
                        out.push('\n');
                    }
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (next == Some('"') || next == Some('#'))
            && !(i > 0 && is_ident(c[i - 1]) && c[i - 1] != 'b')
        {
            // A raw string: r"...", r#"..."#, br"...".
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            j += 1;
            while j < c.len() && !(c[j] == '"' && (1..=hashes).all(|k| c.get(j + k) == Some(&'#')))
            {
                if c[j] == '\n' {
                    out.push('\n');
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j + 1 + hashes;
        } else if c[i] == '"' {
            let mut j = i + 1;
            while j < c.len() && c[j] != '"' {
                if c[j] == '\\' {
                    j += 1;
                }
                if c.get(j) == Some(&'\n') {
                    out.push('\n');
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j + 1;
        } else if c[i] == '\'' && next == Some('\\') {
            // An escaped character literal: '\n', '\'', '\u{7f}'.
            let mut j = i + 2;
            while j < c.len() && c[j] != '\'' {
                j += 1;
            }
            out.push_str("' '");
            i = j + 1;
        } else if c[i] == '\'' && c.get(i + 2) == Some(&'\'') {
            // A character literal ('{'); a lifetime ('a) has no closing quote.
            out.push_str("' '");
            i += 3;
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// The inline modules of a file's code (`mod tests { ... }`), each as the byte span of its body
/// and its name, outermost first.
fn inline_modules(code: &str) -> Vec<(std::ops::Range<usize>, String)> {
    let mut out = Vec::new();
    for (i, _) in code.match_indices("mod") {
        if code[..i].chars().next_back().is_some_and(is_ident) {
            continue;
        }
        let rest = &code[i + 3..];
        let trimmed = rest.trim_start();
        if trimmed.len() == rest.len() {
            continue;
        }
        let name: String = trimmed.chars().take_while(|&c| is_ident(c)).collect();
        let after = trimmed[name.len()..].trim_start();
        if name.is_empty() || !after.starts_with('{') {
            continue;
        }
        let open = code.len() - after.len();
        let mut depth = 0;
        let mut close = code.len();
        for (j, ch) in code[open..].char_indices() {
            match ch {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        close = open + j;
                        break;
                    }
                }
                _ => {}
            }
        }
        out.push((open..close, name));
    }
    out
}

/// The paths in `code` that start at `crate`, `super` or `self`, each with the byte offset of
/// its start and its segments, the root first; a group (`crate::a::{b, c::{d, e}}`) gives one
/// path per leaf, a `self` in a group names the group's prefix (`crate::a::{self, b}`:
/// `crate::a` and `crate::a::b`).
fn named_paths(code: &str) -> Vec<(usize, Vec<String>)> {
    let mut out = Vec::new();
    for root in ["crate", "super", "self"] {
        for (i, _) in code.match_indices(root) {
            // The root starts a path: not inside a name (`mycrate`), nor after `::` (the second
            // `super` of `super::super::x` belongs to the path that starts at the first).
            if code[..i].chars().next_back().is_some_and(is_ident)
                || code[..i].trim_end().ends_with("::")
            {
                continue;
            }
            let rest = &code[i + root.len()..];
            if rest.chars().next().is_some_and(is_ident) {
                continue;
            }
            let Some(rest) = rest.trim_start().strip_prefix("::") else {
                continue;
            };
            let mut paths = Vec::new();
            tree(rest, &mut 0, vec![root.to_string()], &mut paths);
            out.extend(paths.into_iter().map(|p| (i, p)));
        }
    }
    out.sort();
    out
}

fn skip_whitespace(text: &str, at: &mut usize) {
    *at = text.len() - text[*at..].trim_start().len();
}

/// Reads the tail of a path after `prefix::` from `text[*at..]` (segments, `::`, groups in
/// braces, `as` renames) and adds its leaves to `out`, moving `at` past what it read.
fn tree(text: &str, at: &mut usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    skip_whitespace(text, at);
    if text[*at..].starts_with('{') {
        *at += 1;
        loop {
            skip_whitespace(text, at);
            if text[*at..].starts_with('}') || *at == text.len() {
                *at = (*at + 1).min(text.len());
                return;
            }
            let before = *at;
            tree(text, at, prefix.clone(), out);
            skip_whitespace(text, at);
            if let Some(rest) = text[*at..].strip_prefix("as") {
                if rest.starts_with(char::is_whitespace) {
                    *at += 2;
                    skip_whitespace(text, at);
                    *at += text[*at..]
                        .chars()
                        .take_while(|&c| is_ident(c))
                        .map(char::len_utf8)
                        .sum::<usize>();
                    skip_whitespace(text, at);
                }
            }
            if text[*at..].starts_with(',') {
                *at += 1;
            } else if *at == before || !text[*at..].starts_with('}') {
                // Not a group of paths: stop reading.
                return;
            }
        }
    }
    let name: String = text[*at..]
        .chars()
        .take_while(|&c| is_ident(c) || c == '*')
        .collect();
    if name.is_empty() {
        return;
    }
    *at += name.len();
    let mut path = prefix;
    if name != "self" {
        path.push(name);
    }
    let mut look = *at;
    skip_whitespace(text, &mut look);
    if text[look..].starts_with("::") {
        *at = look + 2;
        tree(text, at, path, out);
    } else {
        out.push(path);
    }
}

/// A path named from module `module` (its root `crate`, `super` or `self` first), as an
/// absolute path in the crate.
fn resolve(module: &[String], path: &[String]) -> Result<Vec<String>, String> {
    let mut at: Vec<String> = match path[0].as_str() {
        "crate" => Vec::new(),
        _ => module.to_vec(),
    };
    let mut rest = &path[1..];
    if path[0] == "super" {
        at.pop()
            .ok_or_else(|| format!("`{}` reaches above the crate", path.join("::")))?;
    }
    while rest.first().is_some_and(|s| s == "super") {
        at.pop()
            .ok_or_else(|| format!("`{}` reaches above the crate", path.join("::")))?;
        rest = &rest[1..];
    }
    at.extend(rest.iter().cloned());
    Ok(at)
}

/// An absolute crate path with a root re-export ([`ROOT_REEXPORTS`]) replaced by the path it
/// re-exports (`Error`: `workflow::error::Error`).
fn unalias(path: Vec<String>) -> Vec<String> {
    match ROOT_REEXPORTS
        .iter()
        .find(|(name, _)| path.first().is_some_and(|f| f == name))
    {
        Some((_, module)) => module.iter().map(|m| m.to_string()).chain(path).collect(),
        None => path,
    }
}

/// The floor an absolute crate path lies in (`physics::model::Model`: `physics`), if any.
fn floor_of(path: &[String]) -> Option<&'static str> {
    let first = path.first()?;
    FLOORS.iter().map(|(f, _)| *f).find(|f| f == first)
}

/// `src/` holds the floor folders and [`ROOT_FILES`], nothing else: every source is in a floor.
#[test]
fn every_source_is_in_a_floor() {
    let mut found = Vec::new();
    for e in std::fs::read_dir("src").unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_str().unwrap().to_string();
        let is_floor = p.is_dir() && FLOORS.iter().any(|(f, _)| *f == name);
        if !is_floor && !ROOT_FILES.contains(&name.as_str()) {
            found.push(p.display().to_string());
        }
    }
    for (f, _) in FLOORS {
        floor(f);
    }
    assert!(
        found.is_empty(),
        "src/ holds only the floor folders ({:?}) and {ROOT_FILES:?}:\n{}",
        FLOORS.map(|(f, _)| f),
        found.join("\n")
    );
}

/// Every floor names only the floors it stands on (and itself): the physics only the physics,
/// the store only the store, the workflow nothing of the output or the CLI, the output nothing
/// of the CLI.
#[test]
fn every_floor_names_only_the_floors_below_it() {
    let mut found = Vec::new();
    for (name, may_name) in FLOORS {
        for source in floor(name) {
            for path in source.named() {
                match floor_of(&path) {
                    Some(f) if may_name.contains(&f) => {}
                    Some(f) => found.push(format!(
                        "{}: crate::{} (the {f} floor, above or beside the {name} floor)",
                        source.path.display(),
                        path.join("::")
                    )),
                    None => found.push(format!(
                        "{}: crate::{} (in no floor)",
                        source.path.display(),
                        path.join("::")
                    )),
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "an arrow up a floor (docs/architecture.md):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_physics_touches_no_file_terminal_or_process() {
    let mut found = Vec::new();
    for source in floor("physics") {
        for effect in EFFECTS {
            if source.code.contains(effect) {
                found.push(format!("{}: {effect}", source.path.display()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "the physics reaches out of its floor (docs/architecture.md):\n{}",
        found.join("\n")
    );
}

/// The modules in `src/physics/` are those of [`PHYSICS`], and each names only modules below it
/// there (`crate::physics::<m>`, or `super::<m>` from a file of `src/physics/`): no arrow up, so
/// no circle.
#[test]
fn within_the_physics_every_import_points_down() {
    let order: BTreeMap<&str, usize> = PHYSICS
        .into_iter()
        .enumerate()
        .map(|(i, m)| (m, i))
        .collect();
    let sources = floor("physics");
    let in_folder: BTreeSet<String> = sources
        .iter()
        .filter_map(|s| s.module.get(1).cloned())
        .collect();
    let listed: BTreeSet<String> = PHYSICS.map(String::from).into();
    assert_eq!(
        in_folder, listed,
        "src/physics/ holds the modules of PHYSICS, each placed in its order"
    );
    let mut found = Vec::new();
    for source in &sources {
        // `src/physics/mod.rs` declares the modules and names none.
        let Some(own) = source.module.get(1) else {
            continue;
        };
        let level = order[own.as_str()];
        for path in source.named() {
            if path.first().is_some_and(|f| f == "physics") {
                if let Some(&other) = path.get(1).and_then(|m| order.get(m.as_str())) {
                    if other > level {
                        found.push(format!(
                            "{} (`{own}`) names `physics::{}`, a module above it",
                            source.path.display(),
                            path[1]
                        ));
                    }
                }
            }
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n"));
}

/// The module folders under `src/`, at any depth: the folders that hold a `mod.rs`.
fn module_folders() -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut dirs = vec![PathBuf::from("src")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                if p.join("mod.rs").is_file() {
                    out.push(p.clone());
                }
                dirs.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The modules of a module folder import each other without a circle: a path to `<folder>::x`
/// from a file of module `y` (the file `y.rs` or any file under the folder `y/`) is an arrow
/// y -> x. Aside: `mod.rs`, the folder's root, and `error.rs`, the folder's error type, which
/// every file returns and whose variants carry the types of the files that fail (a lock's
/// holder, a key).
#[test]
fn no_circle_between_the_files_of_a_folder() {
    let folders = module_folders();
    for must in [
        "src/physics",
        "src/physics/fluid",
        "src/store",
        "src/workflow",
        "src/workflow/runner",
        "src/output",
        "src/output/report",
        "src/cli",
    ] {
        assert!(
            folders.contains(&PathBuf::from(must)),
            "{must}/ is not a module folder: {folders:?}"
        );
    }
    let mut found = Vec::new();
    for folder in &folders {
        let module = module_of(&folder.join("mod.rs"));
        let depth = module.len();
        let sources = sources(folder.to_str().unwrap());
        // The folder's modules (but `mod` and `error`), each with the paths its files name.
        let mut named: BTreeMap<String, Vec<Vec<String>>> = BTreeMap::new();
        for source in &sources {
            let Some(child) = source.module.get(depth) else {
                continue;
            };
            if child == "error" {
                continue;
            }
            named
                .entry(child.clone())
                .or_default()
                .extend(source.named());
        }
        let arrows: BTreeMap<&str, BTreeSet<&str>> = named
            .iter()
            .map(|(child, paths)| {
                let to = paths
                    .iter()
                    .filter(|p| p.len() > depth && p[..depth] == module[..])
                    .map(|p| p[depth].as_str())
                    .filter(|t| t != child && named.contains_key(*t))
                    .collect();
                (child.as_str(), to)
            })
            .collect();
        // A circle: a module that reaches itself along the arrows.
        for start in arrows.keys() {
            let mut seen = BTreeSet::new();
            let mut todo: Vec<&str> = arrows[start].iter().copied().collect();
            while let Some(f) = todo.pop() {
                if f == *start {
                    found.push(format!(
                        "{}: `{start}` reaches itself through {seen:?}",
                        folder.display()
                    ));
                    break;
                }
                if seen.insert(f) {
                    todo.extend(arrows[f].iter().copied());
                }
            }
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n"));
}

/// The checks above are checks: the parser finds what they look for, in every form.
#[test]
fn the_source_reader_finds_imports_and_skips_comments() {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let text = "use crate::{physics::fluid::Grid, store};\n/// crate::cli\n\
                let x = crate::physics::units::nm(1.0); // crate::output\n\
                /* crate::cli */ let m = \"crate::cli \\\" crate::cli\"; let c = '{';\n\
                use super::{lock, fsio::{X, Y as Z}, self, key as k};\n\
                super::super::ib::Grid;\nuse self::key::Key;\n\
                let mycrate::z = supersuper::w;\nuse crate::Error;\npub(crate) fn f() {}\n";
    let named: Vec<Vec<String>> = named_paths(&code(text))
        .into_iter()
        .map(|(_, p)| p)
        .collect();
    let mut want = vec![
        s(&["crate", "physics", "fluid", "Grid"]),
        s(&["crate", "store"]),
        s(&["crate", "physics", "units", "nm"]),
        s(&["super", "lock"]),
        s(&["super", "fsio", "X"]),
        s(&["super", "fsio", "Y"]),
        s(&["super"]),
        s(&["super", "key"]),
        s(&["super", "super", "ib", "Grid"]),
        s(&["self", "key", "Key"]),
        s(&["crate", "Error"]),
    ];
    want.sort();
    let mut named_sorted = named.clone();
    named_sorted.sort();
    assert_eq!(named_sorted, want);

    // `super` and `self` from `src/physics/fluid/solver.rs`, `src/physics/model.rs` and
    // `src/physics/fluid/mod.rs`.
    let solver = module_of(Path::new("src/physics/fluid/solver.rs"));
    let model = module_of(Path::new("src/physics/model.rs"));
    let fluid = module_of(Path::new("src/physics/fluid/mod.rs"));
    assert_eq!(solver, s(&["physics", "fluid", "solver"]));
    assert_eq!(fluid, s(&["physics", "fluid"]));
    let up = |m: &[String], p: &[&str]| resolve(m, &s(p)).unwrap();
    assert_eq!(
        up(&solver, &["super", "fft"]),
        s(&["physics", "fluid", "fft"])
    );
    assert_eq!(
        up(&solver, &["super", "super", "ib"]),
        s(&["physics", "ib"])
    );
    assert_eq!(up(&model, &["super", "fluid"]), s(&["physics", "fluid"]));
    assert_eq!(up(&fluid, &["super", "ib"]), s(&["physics", "ib"]));
    assert_eq!(
        up(&fluid, &["self", "fft"]),
        s(&["physics", "fluid", "fft"])
    );
    assert!(resolve(&s(&[]), &s(&["super", "x"])).is_err());

    // A root re-export names its floor; an inline module shifts `super`.
    let error = unalias(up(&model, &["crate", "Error"]));
    assert_eq!(error, s(&["workflow", "error", "Error"]));
    assert_eq!(floor_of(&error), Some("workflow"));
    let file = Source {
        path: PathBuf::from("src/store/mod.rs"),
        module: s(&["store"]),
        code: code(
            "use crate::cli;\nmod tests {\n    use super::*;\n    let c = '}';\n}\nuse super::x;\n",
        ),
    };
    assert_eq!(
        file.named(),
        vec![s(&["cli"]), s(&["store", "*"]), s(&["x"])]
    );
}
