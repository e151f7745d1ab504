//! The precision study on a small scene, end to end: `whirl run` of dt and grid ladders, then
//! the report's precision section read back through the library (errors against the finest
//! rung, observed orders) and written by `whirl report` (the table, the log-log figure, the
//! recommendation, the f32 transforms against f64; missing stages named with the command that
//! computes them).

mod support;

use std::path::Path;

use support::{whirl, Dir};

use whirl::output::report::precision::{ladders, LadderResult};
use whirl::output::report::StudyView;
use whirl::store::Store;

/// The small scene (32^3 in a 230 nm box, a 56 nm filament) in steady Stokes, 2 ms of simulated
/// time per run, sampled every 1e-4 s at every dt: a dt ladder of halves from 2e-5 s (0.58 of
/// the estimated limit, 3.47e-5 s) to 2.5e-6 s, and a grid ladder 24, 32, 40 at dt = 5e-6 s.
const LADDERS: &str = r#"
version = 1
name = "small-ladders"
report = "precision"

[scene]
grid = 32
box_nm = 230.0
inertia = false
advection = false
motor_force_dyne = 2.3e-12
diagnostics_every_s = 1e-4

[scene.lattice]
subunits_per_layer = 120
motor_subunits = 24

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "motor_dt"
kind = "run"
from = "filament"
scene = { initial_bend_per_nm = 2e-3 }
duration_s = 0.002
sweep = { "scene.dt_s" = [2e-5, 1e-5, 5e-6, 2.5e-6] }

[[stage]]
id = "outcome_dt"
kind = "analyze"
from = "motor_dt"
window_s = [0.00095, 0.00205]

[[stage]]
id = "relax_dt"
kind = "run"
from = "filament"
scene = { initial_bend_per_nm = 5e-3, motor_force_dyne = 0.0 }
duration_s = 0.002
sweep = { "scene.dt_s" = [2e-5, 1e-5, 5e-6, 2.5e-6] }

[[stage]]
id = "motor_grid"
kind = "run"
from = "filament"
scene = { initial_bend_per_nm = 2e-3 }
duration_s = 0.002
sweep = { "scene.grid" = [24, 32, 40] }

[[stage]]
id = "outcome_grid"
kind = "analyze"
from = "motor_grid"
window_s = [0.00095, 0.00205]

[[stage]]
id = "relax_grid"
kind = "run"
from = "filament"
scene = { initial_bend_per_nm = 5e-3, motor_force_dyne = 0.0 }
duration_s = 0.002
sweep = { "scene.grid" = [24, 32, 40] }

[[stage]]
id = "motor_f32"
kind = "run"
from = "filament"
scene = { initial_bend_per_nm = 2e-3, transform_precision = "f32" }
duration_s = 0.002

[[stage]]
id = "outcome_f32"
kind = "analyze"
from = "motor_f32"
window_s = [0.00095, 0.00205]

[[stage]]
id = "relax_f32"
kind = "run"
from = "filament"
scene = { initial_bend_per_nm = 5e-3, motor_force_dyne = 0.0, transform_precision = "f32" }
duration_s = 0.002

"#;

/// The dt ladder of an implicit integrator `integrator`, its stages `motor_ID`, `outcome_ID`
/// and `relax_ID`: the same rungs for each.
fn implicit_ladder(id: &str, integrator: &str) -> String {
    format!(
        r#"
[[stage]]
id = "motor_{id}"
kind = "run"
from = "filament"
scene = {{ initial_bend_per_nm = 8.6e-4, integrator = "{integrator}" }}
duration_s = 0.002
sweep = {{ "scene.dt_s" = [5e-5, 2.5e-5, 1.25e-5] }}

[[stage]]
id = "outcome_{id}"
kind = "analyze"
from = "motor_{id}"
window_s = [0.00095, 0.00205]

[[stage]]
id = "relax_{id}"
kind = "run"
from = "filament"
scene = {{ initial_bend_per_nm = 5e-3, motor_force_dyne = 0.0, integrator = "{integrator}" }}
duration_s = 0.002
sweep = {{ "scene.dt_s" = [5e-5, 2.5e-5, 1.25e-5] }}
"#
    )
}

fn text(out: &std::process::Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn measured(store: &Path, study: &Path) -> Vec<LadderResult> {
    let store = Store::open_existing(store).unwrap();
    let study = whirl::workflow::study::load(study).unwrap();
    let view = StudyView::new(&store, &study).unwrap();
    let (found, missing) = ladders(&view).unwrap();
    assert!(missing.is_empty(), "{missing:?}");
    found
}

/// Forward Euler in dt (the Stokes step is forward Euler on dX/dt = M F(X)): the errors of the
/// motor frequency and of the relaxed tip against the finest rung fall with dt, and the observed
/// order from successive differences is 1. The grid ladder is read as well, on the grid's mesh
/// widths, and the report shows the table, the figure and the recommendation.
#[test]
fn a_dt_ladder_in_stokes_converges_at_first_order_and_the_report_shows_it() {
    let d = Dir::new("precision-ladders");
    let ladders = [
        LADDERS.to_string(),
        implicit_ladder("implicit", "implicit-tethers"),
        implicit_ladder("ros2", "ros2"),
    ]
    .concat();
    let study = d.study(&ladders);
    let store = d.store();
    let study_arg = study.to_str().unwrap();

    // Before anything runs, the section names what is missing and how to compute it.
    let out_dir = d.0.join("report-empty");
    let out = whirl(
        &store,
        &["report", study_arg, "--out", out_dir.to_str().unwrap()],
    );
    assert!(out.status.success(), "{}", text(&out));
    let md = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    assert!(
        md.contains("Error against run time")
            && md.contains(
                "Missing: `outcome_dt[dt_s=2e-5]` is waiting for its input: run `whirl run"
            )
            && md.contains("--stage relax_dt`"),
        "{md}"
    );

    let out = whirl(&store, &["run", study_arg]);
    assert!(out.status.success(), "{}", text(&out));

    let found = measured(&store, &study);
    let dt = found.iter().find(|l| l.name == "dt").unwrap();
    for (quantity, m) in [("frequency", &dt.frequency), ("tip", &dt.tip)] {
        let sizes: Vec<f64> = m.rungs.iter().map(|r| r.step_size).collect();
        assert_eq!(sizes, vec![2e-5, 1e-5, 5e-6, 2.5e-6], "{quantity}");
        let e = &m.conv.error;
        eprintln!("{quantity}: errors {e:?}, orders {:?}", m.conv.order);
        assert!(
            e[0] > e[1] && e[1] > e[2] && e[2] > 0.0 && e[3] == 0.0,
            "{quantity}: errors fall toward the reference: {e:?}"
        );
        for p in &m.conv.order[1..3] {
            let p = p.unwrap_or_else(|| panic!("{quantity}: an order at every inner rung"));
            assert!((0.8..1.2).contains(&p), "{quantity}: order {p}");
        }
        assert!(m.relative.iter().all(|r| r.is_finite()));
        let (coarse, fine) = (&m.rungs[0], &m.rungs[3]);
        assert_eq!((coarse.steps, fine.steps), (100, 800));
        assert!(
            coarse.cpu_s > 0.0 && coarse.wall_s > 0.0,
            "{quantity}: the cost is recorded"
        );
    }
    assert!(dt.frequency.rungs.iter().all(|r| r.outcome.is_some()));

    // The rungs sample at the same times, so the analyses compare like with like.
    let s = Store::open_existing(&store).unwrap();
    let st = whirl::workflow::study::load(&study).unwrap();
    let view = StudyView::new(&s, &st).unwrap();
    let times: Vec<Vec<f64>> = view
        .nodes("relax_dt")
        .into_iter()
        .map(|i| view.series(i).unwrap().unwrap().times().to_vec())
        .collect();
    assert_eq!(times[0].len(), 21);
    for t in &times[1..] {
        assert_eq!(t.len(), times[0].len());
        for (a, b) in t.iter().zip(&times[0]) {
            assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        }
    }

    // The implicit integrator's ladder ends at the explicit ladder's reference, and its errors
    // against it fall with dt.
    let implicit = found
        .iter()
        .find(|l| l.name == "implicit-tethers dt")
        .unwrap();
    for (quantity, m) in [("frequency", &implicit.frequency), ("tip", &implicit.tip)] {
        let sizes: Vec<f64> = m.rungs.iter().map(|r| r.step_size).collect();
        assert_eq!(sizes, vec![5e-5, 2.5e-5, 1.25e-5, 2.5e-6], "{quantity}");
        let e = &m.conv.error;
        eprintln!(
            "implicit {quantity}: errors {e:?}, relative {:?}",
            m.relative
        );
        assert!(
            e[0] > e[1] && e[1] > e[2] && e[2] > 0.0 && e[3] == 0.0,
            "implicit {quantity}: errors fall toward the explicit reference: {e:?}"
        );
    }

    // The second-order ladder: the same rungs. Its frequency at the coarsest rung is about a
    // quarter of the first-order ladder's error (already at the level of the explicit
    // reference's own first-order error, about 1e-4); the tip of the relaxing filament (a
    // transient of the stiff lattice modes, which W leaves out) converges faster than first
    // order: its error falls by more than 4.5 over the two halvings (the first-order ladder's
    // by about 3.4).
    let ros2 = found.iter().find(|l| l.name == "ros2 dt").unwrap();
    for (quantity, m) in [("frequency", &ros2.frequency), ("tip", &ros2.tip)] {
        let sizes: Vec<f64> = m.rungs.iter().map(|r| r.step_size).collect();
        assert_eq!(sizes, vec![5e-5, 2.5e-5, 1.25e-5, 2.5e-6], "{quantity}");
        eprintln!(
            "ros2 {quantity}: errors {:?}, relative {:?}",
            m.conv.error, m.relative
        );
    }
    let (f, f1) = (&ros2.frequency.conv.error, &implicit.frequency.conv.error);
    assert!(
        f[0] < 0.3 * f1[0] && f[3] == 0.0,
        "ros2 frequency: errors {f:?} against implicit-tethers {f1:?}"
    );
    let tip = &ros2.tip.conv.error;
    assert!(
        tip[0] > tip[1] && tip[1] > tip[2] && tip[0] > 4.5 * tip[2] && tip[3] == 0.0,
        "ros2 tip: errors {tip:?}"
    );

    let grid = found.iter().find(|l| l.name == "grid").unwrap();
    let hs: Vec<f64> = grid.frequency.rungs.iter().map(|r| r.step_size).collect();
    assert_eq!(hs, vec![230.0 / 24.0, 230.0 / 32.0, 230.0 / 40.0]);
    assert!(grid.frequency.conv.error[0] > 0.0 && grid.tip.conv.error[0] > 0.0);

    let out_dir = d.0.join("report");
    let out = whirl(
        &store,
        &["report", study_arg, "--out", out_dir.to_str().unwrap()],
    );
    assert!(out.status.success(), "{}", text(&out));
    let md = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    eprintln!("{md}");
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| dt |")).collect();
    assert_eq!(rows.len(), 4, "{md}");
    assert!(rows[3].contains("reference") && rows[0].contains("m = 32, dt = 2e-5 s"));
    assert_eq!(md.lines().filter(|l| l.starts_with("| grid |")).count(), 3);
    for ladder in ["implicit-tethers dt", "ros2 dt"] {
        assert_eq!(
            md.lines()
                .filter(|l| l.starts_with(&format!("| {ladder} | m = 32, dt = ")))
                .count(),
            4,
            "{md}"
        );
    }
    assert!(
        !md.contains("Missing:")
            && md.contains("Recommended settings")
            && md.contains("![Relative error against CPU time"),
        "{md}"
    );
    // Mixed precision: both quantities of the f32 runs against the f64 rung dt = 5e-6 s, and
    // what f32 adds is far below the scheme's own error there.
    let mixed: Vec<&str> = md
        .lines()
        .filter(|l| {
            l.starts_with("| frequency | m = 32, dt = 5e-6 s")
                || l.starts_with("| tip | m = 32, dt = 5e-6 s")
        })
        .collect();
    assert_eq!(mixed.len(), 2, "{md}");
    let verdict = md
        .lines()
        .find(|l| l.starts_with("Measured: frequency: f32 adds"))
        .unwrap_or_else(|| panic!("{md}"));
    assert_eq!(verdict.matches("(negligible)").count(), 2, "{verdict}");
    let png = std::fs::read(out_dir.join("small-ladders").join("precision_work.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}
