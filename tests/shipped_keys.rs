//! The keys of every shipped study, pinned: a refactor must leave every key of every study in
//! studies/ as it was, or the stores users have built stop being reused. The test builds each
//! study's lattice stages (milliseconds) and computes every key that needs no run's output:
//! the lattice and moduli stages, every run and bisection started from a lattice, every run
//! started from a perturbed lattice.
//!
//! When the keys change on purpose (a new `SOLVER_VERSION`, an integrator's revision, a new
//! key field), regenerate the pinned list in the same commit: `WHIRL_PIN_KEYS=1 cargo test
//! --test shipped_keys`, and say in the commit why the keys changed.

mod support;

use std::path::Path;

use whirl::store::Store;
use whirl::workflow::runner::Runner;
use whirl::workflow::study::StageKind;

/// The pinned list: one line per node with a computable key, `study node key`.
const PINNED: &str = "tests/keys/shipped.txt";

/// Every computable key of `study_file`, as lines of [`PINNED`].
fn keys_of(store: &Store, study_file: &Path) -> Vec<String> {
    let study = whirl::workflow::study::load(study_file).unwrap();
    let lattices: Vec<usize> = (0..study.nodes.len())
        .filter(|&i| study.nodes[i].kind() == StageKind::Lattice)
        .collect();
    let mut ignore = |_| {};
    Runner::new(store, &mut ignore)
        .run(&study, &lattices)
        .unwrap();
    Runner::new(store, &mut ignore)
        .plan(&study)
        .unwrap()
        .into_iter()
        .filter_map(|row| {
            row.key
                .map(|key| format!("{} {} {key}", study.name, row.node))
        })
        .collect()
}

#[test]
fn every_key_of_every_shipped_study_is_as_pinned() {
    let d = support::Dir::new("shipped-keys");
    let store = Store::open(d.store()).unwrap();
    let mut files: Vec<_> = std::fs::read_dir("studies")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    let mut lines = Vec::new();
    for f in &files {
        let keys = keys_of(&store, f);
        assert!(keys.len() >= 2, "{}: {keys:?}", f.display());
        lines.extend(keys);
    }
    let text = lines.join("\n") + "\n";
    if std::env::var_os("WHIRL_PIN_KEYS").is_some() {
        std::fs::create_dir_all("tests/keys").unwrap();
        std::fs::write(PINNED, &text).unwrap();
        return;
    }
    let pinned = std::fs::read_to_string(PINNED).unwrap_or_default();
    let old: std::collections::BTreeSet<&str> = pinned.lines().collect();
    let new: std::collections::BTreeSet<&str> = text.lines().collect();
    let gone: Vec<&&str> = old.difference(&new).collect();
    let added: Vec<&&str> = new.difference(&old).collect();
    assert!(
        gone.is_empty() && added.is_empty(),
        "the keys of the shipped studies changed ({} pinned lines gone, {} new):\ngone: \
         {gone:#?}\nnew: {added:#?}\nA refactor must keep every key (users' stores would stop \
         being reused). If the change is meant (a new SOLVER_VERSION, an integrator's revision, \
         a new key field), regenerate {PINNED} with `WHIRL_PIN_KEYS=1 cargo test --test \
         shipped_keys` in the same commit.",
        gone.len(),
        added.len()
    );
}
