//! SIGTERM and SIGUSR1 (Slurm's warning before a time limit) stop `whirl run` at the next step
//! boundary with a checkpoint saved there and exit code 3; rerunning continues from it with
//! nothing lost and ends bit for bit where an uninterrupted run ends. `whirl simulate` stops the
//! same way and writes its CSV up to the step reached.

mod support;

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, ChildStderr, Command, Stdio};

use support::{run_steps, whirl, Dir};
use whirl::store::{Key, LockOptions, LockStatus, StaleReason, Store};

/// Steps of the run stage: about 3 s on the tiny scene, long enough to be signalled mid-way.
const STEPS: u64 = 10_000;

/// A tiny study (the 16^3 scene of `support::tiny_scene`, steady Stokes): a lattice and one run
/// that checkpoints only at its end, so any other checkpoint was written because of a signal.
fn study_text() -> String {
    format!(
        r#"
version = 1
name = "signals"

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
id = "warmup"
kind = "run"
from = "filament"
duration_s = {duration}
checkpoint_every_s = {duration}
"#,
        duration = STEPS as f64 * 5e-6
    )
}

/// What a signalled process did: its exit code and everything it wrote to stderr.
struct Stopped {
    code: Option<i32>,
    stderr: String,
}

/// Runs `whirl ARGS`, waits until it prints a progress line on stderr (it is then integrating,
/// at least a tenth of the way in), sends it `signal`, and waits for it to end.
fn signalled(args: &[&str], signal: libc::c_int) -> Stopped {
    signalled_with(args, &[signal])
}

/// Sends `signal` to process `pid` (a child of this test).
fn kill(pid: u32, signal: libc::c_int) {
    // SAFETY: sending a signal to our own child process.
    assert_eq!(unsafe { libc::kill(pid as libc::pid_t, signal) }, 0);
}

/// As [`signalled`], with the signals `signals` sent in turn; more than one arrive together:
/// the process is stopped (SIGSTOP) while they are sent and continued (SIGCONT) after, so
/// the second is pending before the first has been handled, whatever the machine's load.
fn signalled_with(args: &[&str], signals: &[libc::c_int]) -> Stopped {
    let (mut child, mut stderr, mut seen) = started_until(args, " steps/s");
    if let [signal] = signals {
        kill(child.id(), *signal);
    } else {
        kill(child.id(), libc::SIGSTOP);
        for &signal in signals {
            kill(child.id(), signal);
        }
        kill(child.id(), libc::SIGCONT);
    }
    stderr.read_to_string(&mut seen).unwrap();
    let status = child.wait().unwrap();
    Stopped {
        code: status.code(),
        stderr: seen,
    }
}

/// Starts `whirl ARGS` and reads its stderr until a line containing `needle`: the process, the
/// rest of its stderr, and what it wrote up to there.
fn started_until(args: &[&str], needle: &str) -> (Child, BufReader<ChildStderr>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_whirl"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("whirl starts");
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    let mut line = String::new();
    while !line.contains(needle) {
        line.clear();
        let n = stderr.read_line(&mut line).unwrap();
        assert!(n > 0, "whirl ended before a line with `{needle}`: {seen}");
        seen.push_str(&line);
    }
    (child, stderr, seen)
}

/// The step named in "saved a checkpoint at step N".
fn saved_step(stderr: &str) -> u64 {
    let at = stderr
        .find("saved a checkpoint at step ")
        .unwrap_or_else(|| panic!("no checkpoint message: {stderr}"));
    stderr[at + "saved a checkpoint at step ".len()..]
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

fn warmup_key(store: &Path, study: &Path) -> Key {
    let out = whirl(store, &["plan", study.to_str().unwrap(), "--json"]);
    let rows: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    rows.as_array()
        .unwrap()
        .iter()
        .find(|r| r["node"] == "warmup")
        .and_then(|r| r["key"].as_str())
        .unwrap()
        .parse()
        .unwrap()
}

/// No lock file is left: the interrupted runs released their locks.
fn no_locks(store: &Path) -> bool {
    std::fs::read_dir(store.join("locks"))
        .unwrap()
        .all(|e| !e.unwrap().path().to_string_lossy().ends_with(".lock"))
}

#[test]
fn sigterm_then_sigusr1_save_checkpoints_and_the_rerun_ends_bit_for_bit() {
    let reference = Dir::new("signals-reference");
    let study = reference.study(&study_text());
    assert_eq!(
        run_steps(&reference.store(), &[study.to_str().unwrap()]),
        STEPS
    );
    let key = warmup_key(&reference.store(), &study);
    let open = |store: &Path| Store::open_existing(store).unwrap().trajectory(&key);
    let want = open(&reference.store());
    assert_eq!(
        want.steps().unwrap(),
        vec![0, STEPS],
        "checkpoints at 0 and the end only"
    );

    let d = Dir::new("signals");
    let study = d.study(&study_text());
    let store = d.store();
    let args = [
        "--store",
        store.to_str().unwrap(),
        "run",
        study.to_str().unwrap(),
    ];
    let mut steps_seen = vec![0];
    for signal in [libc::SIGTERM, libc::SIGUSR1, libc::SIGINT] {
        let name = whirl::workflow::interrupt::signal_name(signal);
        let stopped = signalled(&args, signal);
        assert_eq!(stopped.code, Some(3), "{name}: {}", stopped.stderr);
        assert!(
            stopped.stderr.contains(&format!("interrupted by {name}"))
                && stopped.stderr.contains("run the same command again"),
            "{}",
            stopped.stderr
        );
        let step = saved_step(&stopped.stderr);
        assert!(
            *steps_seen.last().unwrap() < step && step < STEPS,
            "{name} landed mid-run, after the previous stop: step {step}, before {steps_seen:?}"
        );
        steps_seen.push(step);
        assert_eq!(
            open(&store).steps().unwrap(),
            steps_seen,
            "{name}: a checkpoint at step {step}, which is not a cadence step"
        );
        assert!(no_locks(&store), "{name}: the lock is released");
        let verify = whirl(&store, &["verify"]);
        assert!(
            verify.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&verify.stdout)
        );
    }
    // A second signal before the first has stopped the run: the process exits at once with
    // 128 + the number of the signal it handled second (the two may be handled on two threads,
    // in either order), saving nothing more than a checkpoint it had begun; the store stays
    // consistent and the run resumes from its latest checkpoint.
    let twice = signalled_with(&args, &[libc::SIGINT, libc::SIGTERM]);
    assert!(
        [128 + libc::SIGINT, 128 + libc::SIGTERM].contains(&twice.code.unwrap_or(-1)),
        "two signals: exit code {:?}: {}",
        twice.code,
        twice.stderr
    );
    assert!(
        !twice.stderr.contains("run the same command again"),
        "no clean stop: {}",
        twice.stderr
    );
    let steps = open(&store).steps().unwrap();
    assert!(
        steps == steps_seen
            || steps[..steps.len() - 1] == steps_seen[..] && *steps.last().unwrap() < STEPS,
        "at most one more checkpoint, mid-run: {steps:?} after {steps_seen:?}"
    );
    steps_seen = steps;
    let verify = whirl(&store, &["verify"]);
    assert!(
        verify.status.success(),
        "after two signals: {}",
        String::from_utf8_lossy(&verify.stdout)
    );
    // The lock of the process that exited at once may be left behind, held by a dead process:
    // it is stale, and what follows breaks it as a rerun does.
    let status = Store::open_existing(&store)
        .unwrap()
        .lock_status(&key, LockOptions::default().stale_after)
        .unwrap();
    assert!(
        matches!(
            status,
            LockStatus::Free
                | LockStatus::Stale {
                    reason: StaleReason::DeadProcess,
                    ..
                }
        ),
        "{status:?}"
    );
    let last_stop = *steps_seen.last().unwrap();
    // `whirl plan` says where the run resumes and, from the wall time its checkpoint records,
    // about how long the rest takes.
    let why = || {
        let plan = whirl(&store, &["plan", study.to_str().unwrap(), "--json"]);
        let rows: serde_json::Value = serde_json::from_slice(&plan.stdout).unwrap();
        rows.as_array()
            .unwrap()
            .iter()
            .find(|r| r["node"] == "warmup")
            .unwrap()["why"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let partial = why();
    assert!(
        partial.starts_with(&format!(
            "partial: resumes from step {last_stop} to {STEPS}, about "
        )) && partial.contains(" more at the ")
            && partial.ends_with(" ms of wall time per step it has taken (an estimate)"),
        "{partial}"
    );
    // While a live process holds the run's lock, the plan says it is running there.
    let lock = Store::open_existing(&store)
        .unwrap()
        .lock(
            &key,
            &LockOptions {
                break_stale: true,
                ..LockOptions::default()
            },
        )
        .unwrap();
    let running = why();
    assert!(
        running.starts_with(&format!(
            "running now in process {} on ",
            std::process::id()
        )) && running.contains(&format!(
            ": its latest checkpoint at step {last_stop} of {STEPS}, about "
        )),
        "{running}"
    );
    lock.release().unwrap();
    assert_eq!(why(), partial);
    assert_eq!(
        run_steps(&store, &[study.to_str().unwrap()]),
        STEPS - last_stop,
        "the rerun continues from the last signal's checkpoint: nothing is recomputed"
    );
    let got = open(&store);
    assert_eq!(
        got.load(STEPS).unwrap().content_digest(),
        want.load(STEPS).unwrap().content_digest(),
        "the final checkpoint equals the uninterrupted run's, bit for bit"
    );
    assert_eq!(
        got.series(Some(STEPS)).unwrap(),
        want.series(Some(STEPS)).unwrap(),
        "so does the time series"
    );
    assert!(whirl(&store, &["verify"]).status.success());
    // `whirl show --json` reports the same content digest (what tests/slurm/run.sh compares).
    let shown = |store: &Path| -> serde_json::Value {
        let out = whirl(
            store,
            &["show", study.to_str().unwrap(), "warmup", "--json"],
        );
        assert!(out.status.success());
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()[0]["digest"].clone()
    };
    assert_eq!(shown(&store), want.load(STEPS).unwrap().content_digest());
    assert_eq!(shown(&store), shown(&reference.store()));
}

#[test]
fn simulate_stops_on_sigterm_and_writes_its_csv_up_to_the_step_reached() {
    let d = Dir::new("signals-simulate");
    let scene = d.0.join("scene.toml");
    std::fs::write(
        &scene,
        "grid = 16\nbox_nm = 115.0\ninertia = false\nadvection = false\n\
         initial_bend_per_nm = 2e-3\n[lattice]\nsubunits_per_layer = 60\nmotor_subunits = 24\n",
    )
    .unwrap();
    let csv = d.0.join("run.csv");
    let steps = STEPS.to_string();
    let stopped = signalled(
        &[
            "simulate",
            "--scene",
            scene.to_str().unwrap(),
            "--steps",
            &steps,
            "--every",
            "10",
            "--csv",
            csv.to_str().unwrap(),
        ],
        libc::SIGTERM,
    );
    assert_eq!(stopped.code, Some(3), "{}", stopped.stderr);
    assert!(
        stopped.stderr.contains("interrupted by SIGTERM at step"),
        "{}",
        stopped.stderr
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let last: u64 = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse::<f64>()
        .unwrap() as u64;
    assert!(0 < last && last < STEPS, "the CSV ends mid-run: {last}");
    assert!(
        stopped
            .stderr
            .contains(&format!("interrupted by SIGTERM at step {last};")),
        "the CSV ends at the step reached: {last}; {}",
        stopped.stderr
    );
}

/// Output into a pipe whose reader has gone (`whirl schema | head -c 0`) ends whirl by SIGPIPE,
/// as it ends other command-line tools, not by a panic in `println!`.
#[test]
fn a_closed_pipe_ends_whirl_by_sigpipe_without_a_panic() {
    use std::os::fd::FromRawFd;
    use std::os::unix::process::ExitStatusExt;
    let mut fds = [0; 2];
    // SAFETY: a two-element array for pipe(2); the read end is closed at once and the write
    // end handed to the child as its stdout, owned by the OwnedFd.
    let writer = unsafe {
        assert_eq!(libc::pipe(fds.as_mut_ptr()), 0);
        libc::close(fds[0]);
        std::os::fd::OwnedFd::from_raw_fd(fds[1])
    };
    let out = Command::new(env!("CARGO_BIN_EXE_whirl"))
        .arg("schema")
        .stdout(Stdio::from(writer))
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(
        out.status.signal(),
        Some(libc::SIGPIPE),
        "{:?}: {stderr}",
        out.status
    );
}

/// `whirl run --share` waiting for a run another process holds, which a stage of its study
/// needs, stops on SIGINT at once with exit code 3 and says what it waited for.
#[test]
fn a_sharing_run_waiting_for_another_process_stops_on_sigint_with_exit_code_3() {
    let d = Dir::new("signals-waiting");
    let text = study_text()
        + "\n[[stage]]\nid = \"outcome\"\nkind = \"analyze\"\nfrom = \"warmup\"\nwindow_s = [0.0, 0.05]\n";
    let study = d.study(&text);
    assert_eq!(
        run_steps(
            &d.store(),
            &[study.to_str().unwrap(), "--stage", "filament"]
        ),
        0
    );
    // This test process holds the warm-up's trajectory, as a whirl computing it would.
    let store = Store::open_existing(d.store()).unwrap();
    let held = store
        .lock(&warmup_key(&d.store(), &study), &LockOptions::default())
        .unwrap();
    let store_arg = d.store().display().to_string();
    let args = [
        "--store",
        &store_arg,
        "run",
        "--share",
        study.to_str().unwrap(),
    ];
    let (mut child, mut stderr, mut seen) =
        started_until(&args, "`outcome` waits for its input `warmup`");
    kill(child.id(), libc::SIGINT);
    stderr.read_to_string(&mut seen).unwrap();
    assert_eq!(child.wait().unwrap().code(), Some(3), "{seen}");
    assert!(
        seen.contains("interrupted by SIGINT while waiting for warmup, which another whirl is computing; this process had nothing unsaved: run the same command again to continue"),
        "{seen}"
    );
    held.release().unwrap();
    assert!(no_locks(&d.store()));
}
