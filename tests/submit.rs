//! `whirl submit` and the jobs section of `whirl plan`, against stand-ins for sbatch and squeue
//! (small scripts on PATH that record their arguments and answer like Slurm); the real Slurm
//! test is tests/slurm/run.sh (`make slurm-test`). Also `whirl run --branch`, which the job
//! arrays use.

mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use support::Dir;
use whirl::workflow::slurm::shell_quote;

/// A tiny study (the 16^3 scene of `support::tiny_scene`, steady Stokes): a lattice, a 200-step
/// warm-up, a bend sweep of two branches, a run and an analysis per branch.
const STUDY: &str = r#"
version = 1
name = "tiny"

[scene]
grid = 16
box_nm = 115.0
inertia = false
advection = false
diagnostics_every = 10

[scene.lattice]
subunits_per_layer = 60
motor_subunits = 24

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "warmup"
kind = "run"
from = "filament"
duration_s = 0.001
checkpoint_every_s = 0.001     # few fsyncs: the test is about jobs, not checkpoints

[[stage]]
id = "bent"
kind = "perturb"
from = { stage = "warmup", time_s = 0.001 }
sweep = { bend_per_nm = [2e-3, 4e-3] }

[[stage]]
id = "after"
kind = "run"
from = "bent"
duration_s = 0.0005
checkpoint_every_s = 0.0005

[[stage]]
id = "outcome"
kind = "analyze"
from = "after"
window_s = [0.0, 0.0005]
"#;

/// A folder of stand-in Slurm commands, put first on PATH.
struct FakeSlurm {
    bin: PathBuf,
}

impl FakeSlurm {
    /// `sbatch` records its arguments (one line per call) and prints `<100 + n>;cluster` for its
    /// n-th call, as `sbatch --parsable` does; it fails with a Slurm-like message when called
    /// with `--partition=nope`.
    fn new(d: &Dir) -> FakeSlurm {
        let bin = d.0.join("bin");
        std::fs::create_dir_all(&bin).unwrap();
        let f = FakeSlurm { bin };
        f.script(
            "sbatch",
            r#"calls="${0%/*}/sbatch.calls"
n=0; [ -f "$calls.n" ] && n=$(< "$calls.n")
n=$((n + 1)); echo "$n" > "$calls.n"
for a in "$@"; do
  if [ "$a" = --partition=nope ]; then
    echo "sbatch: error: invalid partition specified: nope" >&2
    echo "sbatch: error: Batch job submission failed: Invalid partition name specified" >&2
    exit 1
  fi
done
echo "$*" >> "$calls"
echo "$((100 + n));cluster""#,
        );
        f
    }

    fn script(&self, name: &str, body: &str) {
        let path = self.bin.join(name);
        std::fs::write(&path, format!("#!/bin/bash\n{body}\n")).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    }

    /// The arguments of every sbatch call so far.
    fn calls(&self) -> Vec<String> {
        std::fs::read_to_string(self.bin.join("sbatch.calls"))
            .unwrap_or_default()
            .lines()
            .map(String::from)
            .collect()
    }

    /// PATH with the stand-ins only (no real Slurm, whether or not this machine has one).
    fn path(&self) -> String {
        self.bin.display().to_string()
    }
}

/// Runs whirl with `--store store`, `args` and PATH `path`.
fn whirl_path(store: &Path, path: &str, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_whirl"))
        .env("PATH", path)
        .arg("--store")
        .arg(store)
        .args(args)
        .output()
        .expect("whirl runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `bash -n`: the script parses.
fn bash_parses(script: &str) -> bool {
    let mut child = Command::new("bash")
        .arg("-n")
        .stdin(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(script.as_bytes())
        .unwrap();
    child.wait().unwrap().success()
}

fn record(store: &Path) -> serde_json::Value {
    let path = store.join("jobs/tiny/jobs.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn a_dry_run_prints_a_job_per_stage_that_follows_the_dag_and_writes_nothing() {
    let d = Dir::new("submit-dry");
    let study = d.study(STUDY);
    let fake = FakeSlurm::new(&d);
    let out = whirl_path(
        &d.store(),
        &fake.path(),
        &[
            "submit",
            study.to_str().unwrap(),
            "--dry-run",
            "--time",
            "01:30:00",
            "--sbatch-arg=--partition=long",
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{}", text(&out));
    // One script per stage, in the study's order, then the sbatch commands.
    let scripts: Vec<&str> = stdout.split("\n# ==> ").skip(1).collect();
    assert_eq!(scripts.len(), 6, "5 scripts and the commands: {stdout}");
    let store = d.store().canonicalize().unwrap();
    for (script, stage) in scripts
        .iter()
        .zip(["filament", "warmup", "bent", "after", "outcome"])
    {
        let (path, body) = script.split_once(" <==\n").unwrap();
        assert_eq!(
            Path::new(path),
            store.join(format!("jobs/tiny/{stage}.sh")),
            "{stage}"
        );
        assert!(bash_parses(body), "{stage}: the script parses: {body}");
        for line in [
            "#SBATCH --signal=B:USR1@120",
            "#SBATCH --requeue",
            "#SBATCH --open-mode=append",
            "#SBATCH --time=01:30:00",
            &format!("#SBATCH --job-name=whirl-tiny-{stage}"),
        ] {
            assert!(body.contains(line), "{stage}: {line}: {body}");
        }
        let array = stage != "filament" && stage != "warmup";
        assert_eq!(body.contains("#SBATCH --array=0-1\n"), array, "{stage}");
        assert_eq!(
            body.contains("--branch \"$SLURM_ARRAY_TASK_ID\""),
            array,
            "{stage}"
        );
        assert!(
            body.contains(&format!(
                "--store {} run {} --stage {stage}",
                shell_quote(&store.display().to_string()),
                shell_quote(&study.canonicalize().unwrap().display().to_string())
            )),
            "{stage}: absolute paths: {body}"
        );
    }
    let commands: Vec<&str> = scripts[5].lines().skip(1).collect();
    assert!(commands[0].starts_with("j1=$(sbatch --parsable --partition=long "));
    for (i, c) in commands.iter().enumerate().skip(1) {
        assert!(
            c.starts_with(&format!(
                "j{}=$(sbatch --parsable --dependency=afterok:$j{i} --partition=long ",
                i + 1
            )),
            "each job waits for its input's: {c}"
        );
    }
    assert!(fake.calls().is_empty(), "nothing submitted");
    assert!(!d.store().join("jobs").exists(), "nothing written");
}

#[test]
fn submit_records_the_job_ids_and_chains_them_then_submits_only_what_is_not_done() {
    let d = Dir::new("submit-real");
    let study = d.study(STUDY);
    let s = study.to_str().unwrap();
    let fake = FakeSlurm::new(&d);
    let out = whirl_path(
        &d.store(),
        &fake.path(),
        &["submit", s, "--time", "00:10:00"],
    );
    assert!(out.status.success(), "{}", text(&out));
    let calls = fake.calls();
    assert_eq!(calls.len(), 5, "{calls:?}");
    let jobs_dir = d.store().canonicalize().unwrap().join("jobs/tiny");
    assert_eq!(
        calls[0],
        format!("--parsable {}", jobs_dir.join("filament.sh").display())
    );
    for (i, stage) in ["warmup", "bent", "after", "outcome"].iter().enumerate() {
        assert_eq!(
            calls[i + 1],
            format!(
                "--parsable --dependency=afterok:{} {}",
                101 + i,
                jobs_dir.join(format!("{stage}.sh")).display()
            )
        );
        let script = std::fs::read_to_string(jobs_dir.join(format!("{stage}.sh"))).unwrap();
        assert!(bash_parses(&script) && script.contains("#SBATCH --time=00:10:00"));
    }
    let rec = record(&d.store());
    let ids: Vec<&str> = rec["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["job_id"].as_str().unwrap())
        .collect();
    assert_eq!(
        ids,
        ["101", "102", "103", "104", "105"],
        "the ids, cluster name cut"
    );
    assert_eq!(
        rec["jobs"][4]["branches"][1]["node"],
        "outcome[bend_per_nm=0.004]"
    );

    // Compute the warm-up and branch 0 locally: the next submission leaves them out, and the
    // arrays cover the branches that are not done.
    for args in [
        vec!["run", s, "--stage", "warmup"],
        vec!["run", s, "--stage", "after", "--branch", "0"],
    ] {
        let o = whirl_path(&d.store(), &fake.path(), &args);
        assert!(o.status.success(), "{}", text(&o));
    }
    let plan = whirl_path(&d.store(), &fake.path(), &["plan", s, "--json"]);
    let rows: serde_json::Value = serde_json::from_slice(&plan.stdout).unwrap();
    let done: Vec<&str> = rows
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["state"] == "done")
        .map(|r| r["node"].as_str().unwrap())
        .collect();
    assert_eq!(
        done,
        [
            "filament",
            "warmup",
            "bent[bend_per_nm=0.002]",
            "after[bend_per_nm=0.002]"
        ],
        "--branch 0 computed that branch only"
    );
    let out = whirl_path(&d.store(), &fake.path(), &["submit", s, "--dry-run"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", text(&out));
    let arrays: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("#SBATCH --array="))
        .collect();
    assert_eq!(
        arrays,
        [
            "#SBATCH --array=1",
            "#SBATCH --array=1",
            "#SBATCH --array=0-1"
        ],
        "bent and after: branch 1; outcome: both"
    );
    let first = stdout.lines().find(|l| l.starts_with("j1=")).unwrap();
    assert!(
        first.contains("bent.sh") && first.ends_with("# bent") && !first.contains("--dependency"),
        "bent waits for nothing (the warm-up is done): {first}"
    );
    assert!(!stdout.contains("filament.sh <==") && !stdout.contains("warmup.sh <=="));

    // An earlier submission's jobs still queued: refused, naming them.
    fake.script(
        "squeue",
        "echo '101|COMPLETED|None'; echo '104_1|RUNNING|None'; echo '105_0|PENDING|Dependency'; echo '999|RUNNING|None'",
    );
    let out = whirl_path(&d.store(), &fake.path(), &["submit", s]);
    let err = text(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("still queued or running: 104_1 (RUNNING), 105_0 (PENDING)")
            && err.contains("scancel 104 105"),
        "{err}"
    );
    assert_eq!(fake.calls().len(), 5, "nothing submitted");

    // `whirl plan` shows the recorded jobs' states.
    let out = whirl_path(&d.store(), &fake.path(), &["plan", s]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", text(&out));
    let line = |stage: &str| {
        stdout
            .lines()
            .find(|l| l.starts_with(&format!("  {stage} ")))
            .unwrap_or_else(|| panic!("no jobs line for {stage}: {stdout}"))
            .to_string()
    };
    assert!(line("after").contains("104_1 RUNNING"), "{stdout}");
    assert!(
        line("outcome").contains("105_0 PENDING (Dependency)"),
        "{stdout}"
    );
    assert!(line("filament").contains("101 COMPLETED"), "{stdout}");
    assert!(
        line("warmup").contains("ended; the stage is done"),
        "{stdout}"
    );
    assert!(
        line("bent").contains("ended (not in the queue); the stage is not done: see")
            && line("bent").ends_with("jobs/tiny/bent-103_*.log"),
        "{stdout}"
    );

    // squeue fails when it knows none of the ids any more (Slurm 22.05): all ended.
    fake.script(
        "squeue",
        "echo 'slurm_load_jobs error: Invalid job id specified' >&2; exit 1",
    );
    let out = whirl_path(&d.store(), &fake.path(), &["plan", s]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        !stdout.contains("slurm not available")
            && stdout
                .lines()
                .any(|l| l.starts_with("  after ") && l.contains("ended (not in the queue)")),
        "{stdout}"
    );
}

#[test]
fn missing_or_failing_slurm_commands_say_what_to_do() {
    let d = Dir::new("submit-errors");
    let study = d.study(STUDY);
    let s = study.to_str().unwrap();
    let empty = d.0.join("empty-bin");
    std::fs::create_dir_all(&empty).unwrap();
    let no_slurm = empty.to_str().unwrap();

    let out = whirl_path(&d.store(), no_slurm, &["submit", s]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("`sbatch` not found on PATH") && err.contains("--dry-run"),
        "{err}"
    );
    assert!(!d.store().join("jobs/tiny/jobs.json").exists());

    let fake = FakeSlurm::new(&d);
    let out = whirl_path(
        &d.store(),
        &fake.path(),
        &["submit", s, "--sbatch-arg=--partition=nope"],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("submitting stage `filament`")
            && err.contains("invalid partition specified: nope")
            && err.contains("fix the sbatch options"),
        "{err}"
    );

    // A failure after the first job: the record keeps it, and the message names it.
    fake.script(
        "sbatch",
        r#"n=0; f="${0%/*}/n"; [ -f "$f" ] && n=$(< "$f"); n=$((n + 1)); echo "$n" > "$f"
if [ "$n" -ge 2 ]; then echo "sbatch: error: QOSMaxSubmitJobPerUserLimit" >&2; exit 1; fi
echo 7"#,
    );
    let out = whirl_path(&d.store(), &fake.path(), &["submit", s]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("submitting stage `warmup`")
            && err.contains("QOSMaxSubmitJobPerUserLimit")
            && err.contains("Jobs 7 were submitted before it")
            && err.contains("scancel 7"),
        "{err}"
    );
    let rec = record(&d.store());
    assert_eq!(rec["jobs"].as_array().unwrap().len(), 1);
    assert_eq!(rec["jobs"][0]["job_id"], "7");

    // `whirl plan` with a record but no Slurm: says so, and does not fail.
    let out = whirl_path(&d.store(), no_slurm, &["plan", s]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        stdout.contains(
            "slurm not available (`squeue` not found on PATH); jobs recorded: filament 7"
        ),
        "{stdout}"
    );

    // Bad input: exit 2, naming the input and the form.
    for (args, says) in [
        (vec!["submit", s, "--time", "90"], "--time 90: not of the form HH:MM:SS"),
        (vec!["submit", s, "--time", "00:02:00"], "at least 5 minutes"),
        (vec!["run", s, "--stage", "after", "--branch", "2"], "--branch 2: stage `after` has 2 branches (0: after[bend_per_nm=0.002], 1: after[bend_per_nm=0.004])"),
    ] {
        let out = whirl_path(&d.store(), no_slurm, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says) && !err.contains("panicked"), "{args:?}: {err}");
    }
}
