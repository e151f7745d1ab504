//! The report's figures read as a paper's: every PNG has an SVG twin; axes read in their unit
//! (no decade factor "[x 1e..]" in a label); legends name the physics ("c = 2.3e-12 dyne (0.40
//! M_c): twirling, 1.23 Hz"), not store nodes (no `outcome[motor_force_dyne=...]`); and each
//! outcome gets a movie that decodes as a GIF with a frame per checkpoint. `whirl movie` writes
//! the same for any run, and refuses bad input with exit code 2 and a message naming the fix.

mod support;

use std::path::Path;

use serde_json::Value;
use support::{run_steps, whirl, Dir};
use whirl::store::{Key, Store};

/// The tiny scene (16^3, a 28 nm filament, steady Stokes) with a Table 2 section: the moduli
/// (for M_c), two runs of 400 steps with a checkpoint every 100, and their analyses.
const STUDY: &str = r#"
version = 1
name = "figures"
report = "table2"

[scene]
grid = 16
box_nm = 115.0
inertia = false
advection = false
initial_bend_per_nm = 2e-3
diagnostics_every = 10

[scene.lattice]
subunits_per_layer = 60
motor_subunits = 24

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "moduli"
kind = "moduli"
from = "filament"

[[stage]]
id = "twirl"
kind = "run"
from = "filament"
duration_s = 0.002
checkpoint_every_s = 0.0005
sweep = { "scene.motor_force_dyne" = [2.3e-12, 4.6e-12] }

[[stage]]
id = "outcome"
kind = "analyze"
from = "twirl"
window_s = [0.0, 0.002]
"#;

/// The text of every `<text>` element of an SVG.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = &t[t.find('>')? + 1..t.find("</text>")?];
            Some(body.trim().to_string())
        })
        .collect()
}

/// The frames of the GIF at `path`, decoded (each frame of the right size).
fn gif_frames(path: &Path) -> usize {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::Indexed);
    let mut decoder = options
        .read_info(std::fs::File::open(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (w, h) = (decoder.width(), decoder.height());
    let mut n = 0;
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert!(frame.width <= w && frame.height <= h && !frame.buffer.is_empty());
        n += 1;
    }
    n
}

/// The checkpoints the store holds for each branch of the run stage `twirl` that it holds.
fn checkpoints(store: &Path, study: &Path) -> Vec<usize> {
    let shown = whirl(store, &["show", study.to_str().unwrap(), "twirl", "--json"]);
    assert!(shown.status.success());
    let shown: Value = serde_json::from_slice(&shown.stdout).unwrap();
    let s = Store::open_existing(store).unwrap();
    shown
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|b| {
            let key: Key = b["key"].as_str()?.parse().ok()?;
            Some(s.trajectory(&key).steps().ok()?.len())
        })
        .filter(|&n| n > 0)
        .collect()
}

#[test]
fn the_figures_read_in_physics_with_svg_twins_and_a_movie_per_outcome() {
    let d = Dir::new("figures");
    let study = d.study(STUDY);
    let f = study.to_str().unwrap();
    let store = d.store();
    assert_eq!(run_steps(&store, &[f]), 800);
    let frames = checkpoints(&store, &study);
    assert!(frames.iter().all(|&n| n >= 3), "{frames:?}");

    let out = d.0.join("report");
    let o = whirl(&store, &["report", f, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let dir = out.join("figures");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();

    // Every PNG has its SVG twin; nothing is left under a temporary name.
    let pngs: Vec<&String> = names.iter().filter(|n| n.ends_with(".png")).collect();
    assert!(pngs.len() >= 4, "{names:?}");
    for png in &pngs {
        let svg = png.replace(".png", ".svg");
        assert!(names.contains(&svg), "no {svg} beside {png}: {names:?}");
    }
    assert!(!names.iter().any(|n| n.contains(".tmp.")), "{names:?}");

    // No decade factor, no node id, in any text of any figure.
    for svg in names.iter().filter(|n| n.ends_with(".svg")) {
        let texts = svg_texts(&std::fs::read_to_string(dir.join(svg)).unwrap());
        assert!(!texts.is_empty(), "{svg} has no text");
        for t in &texts {
            assert!(
                !t.contains("[x 1e") && !t.contains('[') && !t.contains("outcome"),
                "{svg}: {t:?}"
            );
        }
    }
    // The legend of Fig. 9 names each case by its force, M / M_c, outcome and frequency, and
    // the fit; the time axis reads in ms (the runs last 2 ms).
    let fig9 = svg_texts(&std::fs::read_to_string(dir.join("table2_motor_angle.svg")).unwrap());
    for c in ["2.3e-12", "4.6e-12"] {
        let label = fig9
            .iter()
            .find(|t| t.starts_with(&format!("c = {c} dyne (")))
            .unwrap_or_else(|| panic!("no legend for c = {c}: {fig9:?}"));
        assert!(
            label.contains(" M_c): ") && label.ends_with(" Hz"),
            "{label}"
        );
    }
    assert!(
        fig9.iter()
            .any(|t| t.starts_with("fitted line over the window")),
        "{fig9:?}"
    );
    assert!(fig9.iter().any(|t| t == "time (ms)"), "{fig9:?}");

    // The movie of a run per outcome, side by side, linked from the report: a frame per
    // checkpoint (the runs save theirs at the same times).
    assert_eq!(
        names.iter().filter(|n| n.ends_with(".gif")).count(),
        1,
        "{names:?}"
    );
    assert!(md.contains("(figures/table2_movie.gif)"), "{md}");
    let n = gif_frames(&dir.join("table2_movie.gif"));
    assert!(
        frames.iter().all(|&f| f == n),
        "{n} frames, checkpoints {frames:?}"
    );
}

#[test]
fn whirl_movie_draws_a_branch_and_names_the_fix_for_bad_input() {
    let d = Dir::new("movie");
    let study = d.study(STUDY);
    let f = study.to_str().unwrap();
    let store = d.store();
    let fails = |args: &[&str], expect: &[&str]| {
        let o = whirl(&store, &[&["movie", f], args].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for e in expect {
            assert!(err.contains(e), "{args:?}: {err} lacks {e:?}");
        }
    };
    // A missing stage, a stage that is no run, a swept stage without its branch, a branch out
    // of range, a run not computed (branch 0), no frames.
    run_steps(&store, &[f, "--stage", "twirl", "--branch", "1"]);
    fails(&["twril"], &["no stage `twril`", "twirl"]);
    fails(&["outcome"], &["`outcome` is a", "run stages", "twirl"]);
    fails(&["twirl"], &["has 2 branches", "--branch N", "0: twirl["]);
    fails(
        &["twirl", "--branch", "1", "--branch", "3"],
        &["no branch 3", "1: twirl["],
    );
    fails(&["twirl", "--branch", "2"], &["no branch 2", "1: twirl["]);
    fails(&["twirl", "--branch", "0"], &["is missing", "whirl run"]);
    fails(&["twirl", "--branch", "1", "--frames", "0"], &["frames"]);

    // Branch 1 into `over.gif`, with `extra` arguments.
    let gif = d.0.join("over.gif");
    let branch_1 = |extra: &[&str]| {
        let args = [
            "movie",
            f,
            "twirl",
            "--branch",
            "1",
            "--out",
            gif.to_str().unwrap(),
        ];
        let o = whirl(&store, &[&args, extra].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let text = branch_1(&[]);
    let n = gif_frames(&gif);
    assert!(
        text.starts_with(&format!("whirl movie: {n} frames of `twirl[")),
        "{text}"
    );
    // Every checkpoint of branch 1, and fewer with --frames (the first and the last kept).
    let held = checkpoints(&store, &study);
    assert!(held == [n] && n >= 3, "{n} frames, checkpoints {held:?}");
    branch_1(&["--frames", "2"]);
    assert_eq!(gif_frames(&gif), 2);
    // Both branches side by side, under the default name in the current folder.
    run_steps(&store, &[f, "--stage", "twirl", "--branch", "0"]);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_whirl"))
        .current_dir(&d.0)
        .args(["--store", store.to_str().unwrap(), "movie", f, "twirl"])
        .args(["--branch", "0", "--branch", "1", "--frames", "3"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.trim_end().ends_with("-> twirl_branches_0_1.gif"),
        "{text}"
    );
    assert_eq!(gif_frames(&d.0.join("twirl_branches_0_1.gif")), 3);
}
