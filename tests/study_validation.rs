//! Study files: the example studies validate and expand; each kind of bad file gives a message
//! that names the file, line and column and what would be valid.

use std::path::Path;

use whirl::workflow::study::{self, At, RunTask, Task};

const GOOD: &str = r#"
version = 1
name = "t"

[scene]
grid = 32

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "warmup"
kind = "run"
from = "filament"
duration_s = 0.001

[[stage]]
id = "bent"
kind = "perturb"
from = { stage = "warmup", step = 100 }
sweep = { bend_per_nm = [1e-3, 2e-3, 3e-3] }

[[stage]]
id = "after"
kind = "run"
from = "bent"
duration_s = 0.002
sweep = { "scene.motor_force_dyne" = [1e-12, 2e-12] }

[[stage]]
id = "outcome"
kind = "analyze"
from = "after"
window_s = [0.0, 0.002]
"#;

/// A growth-rate bisection whose probes run until decided, though its window ends before the
/// first decision point (line 47: `window_s`), to append to [`GOOD`].
const GROWTH_UNTIL_DECIDED: &str = r#"
[[stage]]
id = "onset"
kind = "bisect"
from = "filament"
parameter = "scene.motor_force_dyne"
decide = "growth_rate"
bracket = [1e-12, 2e-12]
iterations = 2
duration_s = 0.002
checkpoint_every_s = 0.001
window_s = [0.0, 0.001]
until_decided = true
longest_duration_s = 0.01
"#;

fn parse(text: &str) -> Result<study::Study, study::StudyError> {
    study::parse(Path::new("studies/t.toml"), text)
}

#[test]
fn a_good_study_expands_into_a_dag_with_sweeps() {
    let s = parse(GOOD).unwrap();
    let count = |stage: &str| s.nodes_of(stage).len();
    assert_eq!(
        (
            count("filament"),
            count("warmup"),
            count("bent"),
            count("after"),
            count("outcome")
        ),
        (1, 1, 3, 6, 6)
    );
    for (i, n) in s.nodes.iter().enumerate() {
        if let Some(from) = n.input() {
            assert!(from.node < i, "inputs come first");
        }
        assert_eq!(n.input().is_none(), n.kind() == study::StageKind::Lattice);
    }
    let bent = &s.nodes[s.nodes_of("bent")[1]];
    assert_eq!(bent.id, "bent[bend_per_nm=0.002]");
    assert!(matches!(bent.task, Task::Perturb { from, bend_per_nm }
        if from.at == At::Step(100) && s.nodes[from.node].stage == "warmup" && bend_per_nm == 2e-3));
    let after = &s.nodes[s.nodes_of("after")[3]];
    assert_eq!(after.id, "after[bend_per_nm=0.002,motor_force_dyne=2e-12]");
    assert_eq!(after.scene.motor_force_dyne, 2e-12);
    assert_eq!(after.scene.grid, 32, "inherits the study's scene");
    assert!(matches!(
        after.task,
        Task::Run(RunTask {
            end: study::RunEnd { steps: 400, .. },
            ..
        })
    ));
    // The order of computing: inputs first, each analysis right after the run it reads.
    let order = s.closure(&[]);
    let all = s.closure(&(0..s.nodes.len()).collect::<Vec<_>>());
    assert!(order.is_empty());
    let mut seen = vec![false; s.nodes.len()];
    for (k, &i) in all.iter().enumerate() {
        if let Some(from) = s.nodes[i].input() {
            assert!(seen[from.node], "{} before its input", s.nodes[i].id);
        }
        if let Task::Analyze { from, .. } = s.nodes[i].task {
            assert_eq!(
                all[k - 1],
                from.node,
                "{} right after its run",
                s.nodes[i].id
            );
        }
        seen[i] = true;
    }
    assert!(seen.iter().all(|&s| s), "every node once");
    assert_eq!(all.len(), s.nodes.len());
    // One analysis asked for: its run and what that needs, nothing else.
    let one = s.nodes_of("outcome")[2];
    let needs: Vec<&str> = s
        .closure(&[one])
        .iter()
        .map(|&i| s.nodes[i].stage.as_str())
        .collect();
    assert_eq!(needs, ["filament", "warmup", "bent", "after", "outcome"]);
}

#[test]
fn every_study_in_studies_validates() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut seen = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            study::load(&path).unwrap_or_else(|e| panic!("{e}"));
            seen += 1;
        }
    }
    assert!(seen >= 1);
}

/// Each bad file, its expected location (line, column) and a fragment of its message, side by
/// side.
#[test]
fn bad_studies_name_the_line_column_and_fix() {
    let cases: Vec<(&str, String, (usize, usize), &str)> = vec![
        (
            "unknown key",
            GOOD.replace("duration_s = 0.001", "duraton_s = 0.001"),
            (16, 1),
            "unknown field `duraton_s`",
        ),
        (
            "wrong type",
            GOOD.replace("duration_s = 0.001", "duration_s = \"long\""),
            (16, 14),
            "invalid type",
        ),
        (
            "unknown kind",
            GOOD.replace("kind = \"perturb\"", "kind = \"perturbb\""),
            (20, 8),
            "unknown variant `perturbb`",
        ),
        (
            "missing parent",
            GOOD.replace("from = \"bent\"", "from = \"bnet\""),
            (27, 8),
            "unknown stage `bnet`",
        ),
        (
            "cycle",
            GOOD.replace("from = \"filament\"", "from = \"after\""),
            (13, 6),
            "cycle",
        ),
        (
            "bad version",
            GOOD.replace("version = 1", "version = 7"),
            (2, 11),
            "version 7 is not supported",
        ),
        (
            "duplicate id",
            GOOD.replace("id = \"bent\"", "id = \"warmup\""),
            (19, 6),
            "used twice",
        ),
        (
            "negative dt",
            GOOD.replace("grid = 32", "grid = 32\ndt_s = -1e-6"),
            (7, 1),
            "dt_s",
        ),
        (
            "field of another kind",
            GOOD.replace(
                "window_s = [0.0, 0.002]",
                "window_s = [0.0, 0.002]\nbend_per_nm = 1.0",
            ),
            (36, 1),
            "belongs to perturb stages",
        ),
        (
            "run field on an analyze stage",
            GOOD.replace(
                "window_s = [0.0, 0.002]",
                "window_s = [0.0, 0.002]\nend_at_overwhirling = true",
            ),
            (36, 1),
            "belongs to run and bisect stages",
        ),
        (
            "bisect field on an analyze stage",
            GOOD.replace(
                "window_s = [0.0, 0.002]",
                "window_s = [0.0, 0.002]\ndecide = \"growth_rate\"",
            ),
            (36, 1),
            "belongs to bisect stages",
        ),
        (
            "unknown decider",
            GOOD.replace(
                "window_s = [0.0, 0.002]",
                "window_s = [0.0, 0.002]\ndecide = \"growth\"",
            ),
            (36, 10),
            "unknown variant `growth`, expected `outcome` or `growth_rate`",
        ),
        (
            "wrong parent kind",
            GOOD.replace("from = \"after\"", "from = \"filament\""),
            (34, 8),
            "cannot start from `filament`",
        ),
        (
            "past the end",
            GOOD.replace("step = 100", "step = 5000"),
            (21, 8),
            "runs only to step 200",
        ),
        (
            "bad window",
            GOOD.replace("window_s = [0.0, 0.002]", "window_s = [0.002, 0.0]"),
            (35, 1),
            "window_s",
        ),
        (
            "bad sweep",
            GOOD.replace("sweep = { bend_per_nm", "sweep = { bend_pre_nm"),
            (22, 9),
            "cannot sweep `bend_pre_nm`",
        ),
        (
            "sample interval not a whole number of steps",
            GOOD.replace("grid = 32", "grid = 32\ndiagnostics_every_s = 1.2345e-4"),
            (7, 1),
            "must be a whole number (at least 1) of steps of dt_s",
        ),
        (
            "no from",
            GOOD.replace("from = \"bent\"\n", ""),
            (25, 6),
            "needs `from`",
        ),
    ];
    let geometry = GOOD.replace(
        "kind = \"lattice\"\n",
        "kind = \"lattice\"\nscene = { lattice = { inner_radius_nm = 4.5 } }\n",
    );
    let cases = cases.into_iter().chain([(
        "other lattice geometry",
        geometry,
        (11, 11),
        "changes the scene's `lattice`",
    )]);
    let after = |extra: &str| {
        GOOD.replace(
            "duration_s = 0.002\n",
            &format!("duration_s = 0.002\n{extra}"),
        )
    };
    let cases = cases.chain([
        (
            "until_decided without its longest duration",
            after("until_decided = true\n"),
            (29, 1),
            "needs `longest_duration_s`",
        ),
        (
            "a longest duration without until_decided",
            after("longest_duration_s = 0.01\n"),
            (29, 1),
            "add `until_decided = true` or remove it",
        ),
        (
            "a longest duration not past the duration",
            after("until_decided = true\nlongest_duration_s = 0.002\n"),
            (30, 1),
            "must exceed `duration_s` = 0.002 s",
        ),
        (
            "a growth-rate probe until decided with a window ending before its duration",
            format!("{GOOD}{GROWTH_UNTIL_DECIDED}"),
            (47, 1),
            "make `window_s`'s end 0.002 (it is 0.001)",
        ),
        (
            "until_decided deciding between samples",
            after("until_decided = true\nlongest_duration_s = 0.01\ncheckpoint_every_s = 0.0003\n"),
            (31, 1),
            "not a multiple of the",
        ),
    ]);
    for (name, text, (line, column), fragment) in cases {
        let e = parse(&text).expect_err(name);
        let msg = e.to_string();
        assert!(msg.starts_with("studies/t.toml:"), "{name}: {msg}");
        assert!(msg.contains(fragment), "{name}: {msg}");
        assert_eq!((e.line, e.column), (line, column), "{name}: {msg}");
        assert!(
            msg.starts_with(&format!("studies/t.toml:{line}:{column}: ")),
            "{name}: {msg}"
        );
    }
}

#[test]
fn the_committed_schema_is_the_generated_one() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/study.schema.json");
    let committed = std::fs::read_to_string(&path).expect("schemas/study.schema.json exists");
    assert!(
        committed == study::schema_text(),
        "schemas/study.schema.json is out of date: run `whirl schema --out schemas` (make schemas)"
    );
    let v: serde_json::Value = serde_json::from_str(&committed).unwrap();
    for field in ["version", "name", "scene", "stage"] {
        assert!(
            v["properties"].get(field).is_some(),
            "the schema describes `{field}`"
        );
    }
}

/// The ladders of the precision studies, full and quick: every stage the report's precision
/// section reads is there; within a ladder every rung runs the same simulated time, which every
/// rung's dt divides, and samples at the same times; the dt ladder halves dt; the quick variant
/// runs fewer steps in all. The stability studies: every probe stage sweeps dt only, with
/// `allow_unstable_dt`.
#[test]
fn the_precision_and_stability_studies_are_well_formed_ladders() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let total_steps = |s: &study::Study| -> u64 {
        s.nodes
            .iter()
            .map(|n| match n.task {
                Task::Run(RunTask { end, .. }) => end.steps,
                _ => 0,
            })
            .sum()
    };
    let mut steps = Vec::new();
    for name in ["precision.toml", "precision-quick.toml"] {
        let s = study::load(&dir.join(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.report, Some(study::ReportKind::Precision), "{name}");
        for stage in [
            "motor_dt",
            "outcome_dt",
            "relax_dt",
            "motor_grid",
            "outcome_grid",
            "relax_grid",
            "motor_full",
            "outcome_full",
            "motor_implicit",
            "outcome_implicit",
            "relax_implicit",
            "motor_ros2",
            "outcome_ros2",
            "relax_ros2",
        ] {
            assert!(!s.nodes_of(stage).is_empty(), "{name}: `{stage}`");
        }
        for (stage, grid) in [
            ("motor_dt", false),
            ("relax_dt", false),
            ("motor_grid", true),
            ("relax_grid", true),
            ("motor_implicit", false),
            ("relax_implicit", false),
            ("motor_ros2", false),
            ("relax_ros2", false),
        ] {
            let nodes: Vec<&study::Node> = s.nodes_of(stage).iter().map(|&i| &s.nodes[i]).collect();
            assert!(nodes.len() >= 3, "{name}: `{stage}` has at least 3 rungs");
            let durations: Vec<f64> = nodes
                .iter()
                .map(|n| match n.task {
                    Task::Run(RunTask { end, .. }) => end.steps as f64 * n.scene.dt_s,
                    _ => unreachable!(),
                })
                .collect();
            for (n, d) in nodes.iter().zip(&durations) {
                assert!(
                    (d / durations[0] - 1.0).abs() < 1e-12,
                    "{name}: `{}` runs {d} s, not {} s",
                    n.id,
                    durations[0]
                );
                let every = n.scene.diagnostics_every_s.expect("sampled by time");
                assert!((n.scene.sample_every() as f64 * n.scene.dt_s / every - 1.0).abs() < 1e-9);
                assert!(!n.scene.inertia, "{name}: the ladders run in steady Stokes");
            }
            if !grid {
                for w in nodes.windows(2) {
                    assert_eq!(w[1].scene.dt_s * 2.0, w[0].scene.dt_s, "{name}: halves");
                }
            } else {
                assert!(nodes
                    .iter()
                    .all(|n| n.scene.box_nm == nodes[0].scene.box_nm));
            }
        }
        steps.push(total_steps(&s));
    }
    assert!(steps[1] * 4 < steps[0], "quick is cheaper: {steps:?}");
    for name in ["stability.toml", "stability-quick.toml"] {
        let s = study::load(&dir.join(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.report, Some(study::ReportKind::Stability), "{name}");
        let mut stiffness = Vec::new();
        for n in s.nodes.iter().filter(|n| matches!(n.task, Task::Run(_))) {
            assert!(n.scene.allow_unstable_dt, "{name}: `{}` is a probe", n.id);
            let first = &s.nodes[s.nodes_of(&n.stage)[0]].scene;
            assert_eq!(
                whirl::physics::scene::Scene {
                    dt_s: first.dt_s,
                    ..n.scene.clone()
                },
                *first,
                "{name}: `{}` differs from its stage's first probe in dt only",
                n.id
            );
            stiffness.push((
                n.scene.integrator.name(),
                n.scene.lattice.axis_stiffness_per_s0,
            ));
        }
        stiffness.dedup();
        let expect: Vec<(&str, f64)> = [1.0, 10.0, 25.0, 100.0]
            .map(|k| ("explicit", k))
            .into_iter()
            .chain([10.0, 25.0, 100.0].map(|k| ("implicit-tethers", k)))
            .chain([10.0, 25.0, 100.0].map(|k| ("ros2", k)))
            .collect();
        assert_eq!(stiffness, expect, "{name}");
    }
}
