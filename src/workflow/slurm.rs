//! Slurm: `whirl submit` turns the stages of a study that are not done into batch jobs that
//! follow the study's DAG, and `whirl plan` shows their states.
//!
//! - One job per stage that is not done ([`crate::workflow::runner::Runner::plan`], which computes
//!   nothing). A stage with one branch is a plain job running `whirl run STUDY --stage ID`; a
//!   swept stage (several branches) is a job array over the branches that are not done, each
//!   task running `whirl run STUDY --stage ID --branch $SLURM_ARRAY_TASK_ID`.
//! - A job waits for the job of its input's stage (`--dependency=afterok:ID`; for an array, for
//!   all its tasks), so jobs are submitted in the study's order, parents first.
//! - Time limits: every job has `--signal=B:USR1@120`: 120 s ([`SIGNAL_LEAD_S`]) before its
//!   limit Slurm signals the batch shell, which forwards SIGUSR1 to whirl; whirl saves a
//!   checkpoint at the next step and exits with code 3 ([`crate::workflow::interrupt`]); the job then
//!   requeues itself (`--requeue`, `scontrol requeue`; logs in `--open-mode=append`), and its
//!   next run continues from that checkpoint, while the jobs after it keep waiting. Slurm starts
//!   a requeued job no sooner than about two minutes later.
//! - Files, written atomically into the store: `jobs/<study>/<stage>.sh` (the scripts),
//!   `jobs/<study>/<stage>-<job id>.log` (their output; `-<array id>_<task>` for arrays),
//!   `jobs/<study>/jobs.json` (the [`JobsRecord`]: job ids, branches, the sbatch commands).
//!
//! The jobs run the same `whirl` binary that submitted them (its absolute path), on the same
//! store and study file (absolute paths), so the cluster's nodes must see them where the login
//! node does (a shared file system).

use std::collections::HashMap;
use std::io::ErrorKind;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

use crate::store::Store;
use crate::workflow::runner::{NodeState, PlanRow};
use crate::workflow::study::Study;
use crate::Error;

/// Seconds before its time limit at which Slurm warns a job with SIGUSR1
/// (`--signal=B:USR1@120`): enough for whirl to finish a step and write a checkpoint.
pub const SIGNAL_LEAD_S: u64 = 120;

/// The shortest `--time` accepted (s): a job must be able to run for a while before its
/// warning, or it would be warned, save and requeue without progress.
pub const MIN_TIME_LIMIT_S: u64 = 300;

/// The format of [`JobsRecord`] files.
pub const JOBS_FORMAT: u32 = 1;

/// The file name of the jobs record in a study's jobs folder.
pub const RECORD_FILE: &str = "jobs.json";

/// One branch of a stage that a job computes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Branch {
    /// Its index among the stage's branches (`whirl run --branch`, the array task id).
    pub index: usize,
    /// Its node id, e.g. `after[bend_per_nm=0.002]`.
    pub node: String,
}

/// One batch job: one stage, all its branches that are not done.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// The stage id.
    pub stage: String,
    /// A job array (the stage has more than one branch): one task per entry of `branches`,
    /// with the branch index as the task id.
    pub array: bool,
    /// The branches it computes.
    pub branches: Vec<Branch>,
    /// The jobs it waits for (`afterok`), as indices into [`JobsRecord::jobs`].
    pub after: Vec<usize>,
    /// The batch script.
    pub script: PathBuf,
    /// The log file, as Slurm's `--output` pattern (`%j` the job id; `%A_%a` array and task).
    pub log: PathBuf,
    /// The job id sbatch gave it (for an array, the array's id); `None` before submission.
    pub job_id: Option<String>,
    /// The sbatch command line (with the ids of the jobs it waits for, once known).
    pub sbatch: Vec<String>,
}

/// What `whirl submit` submitted, in `<store>/jobs/<study>/jobs.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobsRecord {
    /// [`JOBS_FORMAT`].
    pub format: u32,
    /// The study's name.
    pub study_name: String,
    /// The study file (absolute).
    pub study: PathBuf,
    /// The store (absolute).
    pub store: PathBuf,
    /// The whirl binary the jobs run (absolute).
    pub whirl: PathBuf,
    /// When it was submitted (seconds since the Unix epoch).
    pub submitted_unix_s: u64,
    /// The jobs, parents before children.
    pub jobs: Vec<Job>,
}

/// How to submit: the binary, the time limit, extra sbatch options.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// The whirl binary the jobs run; its absolute path goes into the scripts.
    pub whirl: PathBuf,
    /// Each job's time limit as given (`[D-]HH:MM:SS`, checked by [`parse_time_limit`]); the
    /// cluster's default if `None`.
    pub time_limit: Option<String>,
    /// Extra sbatch options for every job, passed as written after whirl's own.
    pub sbatch_args: Vec<String>,
}

/// Reads a time limit `[D-]HH:MM:SS` into seconds; refuses (bad input) anything else and limits
/// below [`MIN_TIME_LIMIT_S`].
pub fn parse_time_limit(text: &str) -> Result<u64, Error> {
    let bad = |why: &str| {
        Error::Input(format!(
            "--time {text}: {why}; write the limit as HH:MM:SS or D-HH:MM:SS, e.g. --time 12:00:00 or --time 2-00:00:00"
        ))
    };
    let (days, hms) = match text.split_once('-') {
        Some((d, rest)) if !d.is_empty() && d.chars().all(|c| c.is_ascii_digit()) => (
            d.parse::<u64>()
                .map_err(|_| bad("the days are not a number"))?,
            rest,
        ),
        Some(_) => return Err(bad("the days are not a number")),
        None => (0, text),
    };
    let parts: Vec<&str> = hms.split(':').collect();
    let [h, m, s] = parts[..] else {
        return Err(bad("not of the form HH:MM:SS"));
    };
    let num = |p: &str, max: u64| -> Result<u64, Error> {
        match p.parse::<u64>() {
            Ok(v) if !p.is_empty() && p.chars().all(|c| c.is_ascii_digit()) && v < max => Ok(v),
            _ => Err(bad(&format!("`{p}` is not a number below {max}"))),
        }
    };
    let seconds = days * 86_400
        + num(h, if days > 0 { 24 } else { u64::MAX })? * 3600
        + num(m, 60)? * 60
        + num(s, 60)?;
    if seconds < MIN_TIME_LIMIT_S {
        return Err(bad(&format!(
            "a job needs at least {} minutes: Slurm warns it {SIGNAL_LEAD_S} s before its limit, and it then saves a checkpoint and requeues",
            MIN_TIME_LIMIT_S / 60
        )));
    }
    Ok(seconds)
}

/// `s` quoted for a POSIX shell (single quotes), unless it is made of safe characters only.
pub fn shell_quote(s: &str) -> String {
    let safe = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if safe {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// Array indices as Slurm writes them: ranges and single indices, e.g. `0-3,5`.
pub fn array_spec(indices: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if j > i {
            format!("{}-{}", indices[i], indices[j])
        } else {
            indices[i].to_string()
        });
        i = j + 1;
    }
    parts.join(",")
}

/// The folder of the study's jobs: `<store>/jobs/<study name>`. Refuses (bad input) a study
/// name that cannot name a folder.
pub fn jobs_dir(store: &Store, study: &Study) -> Result<PathBuf, Error> {
    let name = &study.name;
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
    if !ok {
        return Err(Error::Input(format!(
            "{}: the study's name `{name}` names its jobs folder in the store; use letters, digits, `-`, `_` and `.` (not first)",
            study.path.display()
        )));
    }
    Ok(store.jobs_dir().join(name))
}

fn absolute(path: &Path, what: &str) -> Result<PathBuf, Error> {
    path.canonicalize().map_err(|source| Error::Io {
        context: format!("resolving the {what} {}", path.display()),
        source,
    })
}

/// Refuses paths that a `#SBATCH` line or the scripts cannot hold.
fn check_path(path: &Path, what: &str) -> Result<(), Error> {
    let text = path.to_string_lossy();
    if text
        .chars()
        .any(|c| c.is_whitespace() || c == '"' || c == '\'')
    {
        return Err(Error::Input(format!(
            "the {what} {text} contains a space or a quote, which `#SBATCH` lines cannot hold; use a path without them"
        )));
    }
    Ok(())
}

/// The jobs for the stages of `study` that are not done, given its plan `rows` (from
/// [`crate::workflow::runner::Runner::plan`], one per node), parents first, with their sbatch commands
/// waiting for placeholders (`$j1`, ...) until submitted: nothing is written or submitted.
/// Refuses (bad input) a bad time limit, a study name that cannot name a folder, and paths
/// with spaces or quotes.
pub fn plan(
    study: &Study,
    rows: &[PlanRow],
    store: &Store,
    opts: &Options,
) -> Result<JobsRecord, Error> {
    if let Some(t) = &opts.time_limit {
        parse_time_limit(t)?;
    }
    let store = Store::open_existing(absolute(store.root(), "store")?)?;
    let dir = jobs_dir(&store, study)?;
    let mut record = JobsRecord {
        format: JOBS_FORMAT,
        study_name: study.name.clone(),
        study: absolute(&study.path, "study file")?,
        store: store.root().to_path_buf(),
        whirl: absolute(&opts.whirl, "whirl binary")?,
        submitted_unix_s: 0,
        jobs: Vec::new(),
    };
    for (p, what) in [
        (&record.study, "study file"),
        (&record.store, "store"),
        (&record.whirl, "whirl binary"),
    ] {
        check_path(p, what)?;
    }
    // Stages in the study's order (every node comes after its input).
    let mut stages: Vec<&str> = Vec::new();
    for n in &study.nodes {
        if !stages.contains(&n.stage.as_str()) {
            stages.push(&n.stage);
        }
    }
    let mut job_of_stage: HashMap<&str, usize> = HashMap::new();
    for stage in stages {
        let nodes = study.nodes_of(stage);
        let branches: Vec<Branch> = nodes
            .iter()
            .enumerate()
            .filter(|(_, &n)| rows[n].state != NodeState::Done)
            .map(|(index, &n)| Branch {
                index,
                node: study.nodes[n].id.clone(),
            })
            .collect();
        if branches.is_empty() {
            continue;
        }
        let input_stage = study.nodes[nodes[0]]
            .input()
            .map(|from| study.nodes[from.node].stage.as_str());
        let after: Vec<usize> = input_stage
            .and_then(|s| job_of_stage.get(s).copied())
            .into_iter()
            .collect();
        let array = nodes.len() > 1;
        let log = dir.join(if array {
            format!("{stage}-%A_%a.log")
        } else {
            format!("{stage}-%j.log")
        });
        job_of_stage.insert(stage, record.jobs.len());
        let mut job = Job {
            stage: stage.to_string(),
            array,
            branches,
            after,
            script: dir.join(format!("{stage}.sh")),
            log,
            job_id: None,
            sbatch: Vec::new(),
        };
        let placeholders: Vec<String> = job.after.iter().map(|&a| placeholder(a)).collect();
        job.sbatch = sbatch_command(&job, &placeholders, opts);
        record.jobs.push(job);
    }
    Ok(record)
}

/// The shell variable standing for job `i`'s id in a dry run.
fn placeholder(i: usize) -> String {
    format!("$j{}", i + 1)
}

/// The sbatch command of `job`, waiting for the jobs whose ids are `after_ids`.
pub fn sbatch_command(job: &Job, after_ids: &[String], opts: &Options) -> Vec<String> {
    let mut cmd = vec!["sbatch".to_string(), "--parsable".to_string()];
    if !after_ids.is_empty() {
        cmd.push(format!("--dependency=afterok:{}", after_ids.join(":")));
    }
    cmd.extend(opts.sbatch_args.iter().cloned());
    cmd.push(job.script.display().to_string());
    cmd
}

/// The batch script of `job`.
pub fn script(record: &JobsRecord, job: &Job, opts: &Options) -> String {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    let mut s = String::from("#!/bin/bash\n");
    s += &format!(
        "# whirl job: study `{}` ({}), stage `{}`; written by `whirl submit`.\n",
        record.study_name,
        record.study.display(),
        job.stage
    );
    if job.array {
        s += "# Array task N computes branch N of the stage (`whirl run --stage ID --branch N`):\n";
        for b in &job.branches {
            s += &format!("#   {}: {}\n", b.index, b.node);
        }
    }
    s += &format!(
        "# {SIGNAL_LEAD_S} s before the time limit Slurm sends SIGUSR1 to this shell, which passes it\n\
         # to whirl; whirl saves a checkpoint at its next step and exits with code 3, and the job\n\
         # requeues itself to continue from it (jobs waiting for this one keep waiting).\n"
    );
    s += &format!(
        "#SBATCH --job-name={}\n",
        shell_quote(&format!("whirl-{}-{}", record.study_name, job.stage))
    );
    s += &format!("#SBATCH --output={}\n", job.log.display());
    s += "#SBATCH --open-mode=append\n#SBATCH --requeue\n";
    s += &format!("#SBATCH --signal=B:USR1@{SIGNAL_LEAD_S}\n");
    if job.array {
        let indices: Vec<usize> = job.branches.iter().map(|b| b.index).collect();
        s += &format!("#SBATCH --array={}\n", array_spec(&indices));
    }
    if let Some(t) = &opts.time_limit {
        s += &format!("#SBATCH --time={t}\n");
    }
    s += "set -u\n";
    s += &format!(
        "cmd=({} --store {} run {} --stage {}{})\n",
        q(&record.whirl),
        q(&record.store),
        q(&record.study),
        shell_quote(&job.stage),
        if job.array {
            " --branch \"$SLURM_ARRAY_TASK_ID\""
        } else {
            ""
        }
    );
    s += r#"echo "whirl job ${SLURM_JOB_ID:-} (restart ${SLURM_RESTART_COUNT:-0}) on $(hostname) at $(date -u +%FT%TZ): ${cmd[*]}"
"${cmd[@]}" &
child=$!
# SIGUSR1 (the time-limit warning) goes to this shell only: pass it on. SIGTERM (scancel, the
# limit itself) reaches whirl directly: keep waiting while it saves its checkpoint.
warned=0
trap 'warned=1; kill -USR1 "$child" 2>/dev/null' USR1
trap 'echo "whirl job: SIGTERM; waiting for whirl to save a checkpoint"' TERM
rc=0
while kill -0 "$child" 2>/dev/null; do wait "$child"; rc=$?; done
wait "$child" 2>/dev/null
last=$?
if [ "$last" -ne 127 ]; then rc=$last; fi
if [ "$rc" -eq 3 ] && [ "$warned" -eq 1 ] && [ -n "${SLURM_JOB_ID:-}" ]; then
  id=${SLURM_JOB_ID}
  if [ -n "${SLURM_ARRAY_JOB_ID:-}" ]; then id=${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}; fi
  echo "whirl job: interrupted before the time limit, checkpoint saved; requeueing job $id to continue"
  scontrol requeue "$id" && exit 0
  echo "whirl job: scontrol requeue $id failed; run \`whirl submit\` again to continue" >&2
fi
echo "whirl job: whirl exited with code $rc"
exit "$rc"
"#;
    s
}

/// Writes the scripts of `record` into the store, atomically.
pub fn write_scripts(store: &Store, record: &JobsRecord, opts: &Options) -> Result<(), Error> {
    for job in &record.jobs {
        store.write_file(&job.script, script(record, job, opts).as_bytes())?;
    }
    Ok(())
}

/// The record's path: `<store>/jobs/<study>/jobs.json`.
pub fn record_path(store: &Store, study: &Study) -> Result<PathBuf, Error> {
    Ok(jobs_dir(store, study)?.join(RECORD_FILE))
}

/// Writes the record atomically.
pub fn write_record(store: &Store, study: &Study, record: &JobsRecord) -> Result<PathBuf, Error> {
    let path = record_path(store, study)?;
    let text = serde_json::to_string_pretty(record).expect("records serialise") + "\n";
    store.write_file(&path, text.as_bytes())?;
    Ok(path)
}

/// The study's jobs record, if `whirl submit` wrote one.
pub fn load_record(store: &Store, study: &Study) -> Result<Option<JobsRecord>, Error> {
    let path = record_path(store, study)?;
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(Error::Io {
                context: format!("reading {}", path.display()),
                source,
            })
        }
    };
    let record: JobsRecord = serde_json::from_str(&text).map_err(|e| {
        Error::Input(format!(
            "{}: not a jobs record of this whirl ({e}); remove it and run `whirl submit` again",
            path.display()
        ))
    })?;
    Ok(Some(record))
}

/// Runs a Slurm command and returns its stdout; `Err` with a message naming the command and
/// its stderr (or that it is not installed).
fn slurm_command(args: &[String]) -> Result<String, (bool, String)> {
    let out = Command::new(&args[0]).args(&args[1..]).output();
    match out {
        Err(e) if e.kind() == ErrorKind::NotFound => {
            Err((true, format!("`{}` not found on PATH", args[0])))
        }
        Err(e) => Err((false, format!("cannot run `{}`: {e}", args[0]))),
        Ok(o) if !o.status.success() => Err((
            false,
            format!(
                "`{}` failed ({}): {}",
                args.iter()
                    .map(|a| shell_quote(a))
                    .collect::<Vec<_>>()
                    .join(" "),
                o.status,
                String::from_utf8_lossy(&o.stderr).trim()
            ),
        )),
        Ok(o) => Ok(String::from_utf8_lossy(&o.stdout).into_owned()),
    }
}

/// Submits the jobs of `record` with `sbatch --parsable`, parents first, filling in the job
/// ids and the commands run, and records them (also when a submission fails: the record then
/// holds the jobs submitted before it, and the error lists them).
pub fn submit(
    store: &Store,
    study: &Study,
    mut record: JobsRecord,
    opts: &Options,
) -> Result<JobsRecord, Error> {
    record.submitted_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    for i in 0..record.jobs.len() {
        let ids: Vec<String> = record.jobs[i]
            .after
            .iter()
            .map(|&a| record.jobs[a].job_id.clone().expect("parents go first"))
            .collect();
        let cmd = sbatch_command(&record.jobs[i], &ids, opts);
        match slurm_command(&cmd) {
            Ok(out) => {
                // --parsable prints "id" or "id;cluster".
                let id = out.trim().split(';').next().unwrap_or("").to_string();
                if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
                    return Err(failed(
                        store,
                        study,
                        record,
                        i,
                        format!("sbatch printed `{}`, not a job id", out.trim()),
                    ));
                }
                record.jobs[i].job_id = Some(id);
                record.jobs[i].sbatch = cmd;
            }
            Err((missing, why)) => {
                let why = if missing {
                    format!("{why}: `whirl submit` needs Slurm's sbatch, on a cluster's login node; `whirl submit --dry-run` prints the jobs without it")
                } else {
                    format!("{why}; fix the sbatch options (--sbatch-arg, --time) or the cluster's limits it names, then run `whirl submit` again")
                };
                return Err(failed(store, study, record, i, why));
            }
        }
    }
    write_record(store, study, &record)?;
    Ok(record)
}

/// The error of a submission that failed at job `i`, after recording the jobs before it.
fn failed(store: &Store, study: &Study, mut record: JobsRecord, i: usize, why: String) -> Error {
    let stage = record.jobs[i].stage.clone();
    record.jobs.truncate(i);
    if record.jobs.is_empty() {
        return Error::Input(format!("submitting stage `{stage}`: {why}"));
    }
    let ids: Vec<String> = record
        .jobs
        .iter()
        .filter_map(|j| j.job_id.clone())
        .collect();
    let recorded = match write_record(store, study, &record) {
        Ok(p) => format!("recorded in {}", p.display()),
        Err(e) => format!("not recorded: {e}"),
    };
    Error::Input(format!(
        "submitting stage `{stage}`: {why}. Jobs {} were submitted before it ({recorded}); cancel them with `scancel {}` or let them run",
        ids.join(", "),
        ids.join(" ")
    ))
}

/// One job (or array task) as the queue knows it.
#[derive(Debug, Clone, PartialEq)]
pub struct QueueEntry {
    /// The job id, `ID` or `ARRAYID_TASK`.
    pub id: String,
    /// Slurm's state, e.g. `PENDING`, `RUNNING`, `COMPLETED`.
    pub state: String,
    /// Why it is pending (`Dependency`, `BeginTime`, ...), or empty.
    pub reason: String,
}

/// What Slurm says about the jobs of a record.
#[derive(Debug, Clone, PartialEq)]
pub enum Queue {
    /// Slurm's commands are missing or fail: why.
    Unavailable(String),
    /// The jobs and array tasks of the record: those in the queue (`squeue`), and those that
    /// left it, from accounting (`sacct`) if the cluster keeps it.
    Known(Vec<QueueEntry>),
}

/// Whether queue entry `id` belongs to job `job_id` (the job itself or one of its tasks).
fn belongs(id: &str, job_id: &str) -> bool {
    id == job_id
        || id
            .strip_prefix(job_id)
            .is_some_and(|rest| rest.starts_with('_'))
}

/// Asks `squeue` (and `sacct`, where accounting is kept) about the jobs of `record`.
pub fn query(record: &JobsRecord) -> Queue {
    let ids: Vec<&str> = record
        .jobs
        .iter()
        .filter_map(|j| j.job_id.as_deref())
        .collect();
    if ids.is_empty() {
        return Queue::Known(Vec::new());
    }
    let mut squeue: Vec<String> = ["squeue", "-h", "-r", "-o", "%i|%T|%r", "-j"]
        .map(String::from)
        .to_vec();
    squeue.push(ids.join(","));
    let text = match slurm_command(&squeue) {
        Ok(t) => t,
        Err((true, why)) => return Queue::Unavailable(format!("slurm not available ({why})")),
        // squeue fails so when none of the ids is known any more: none is queued.
        Err((false, why)) if why.contains("Invalid job id") => String::new(),
        Err((false, why)) => return Queue::Unavailable(format!("slurm not available: {why}")),
    };
    let parse = |line: &str| {
        let mut f = line.trim().split('|');
        let id = f.next()?.trim().to_string();
        let state = f.next()?.trim().to_string();
        let reason = f.next().unwrap_or("").trim().to_string();
        ids.iter().any(|j| belongs(&id, j)).then(|| QueueEntry {
            id,
            state,
            reason: if reason == "None" {
                String::new()
            } else {
                reason
            },
        })
    };
    let mut entries: Vec<QueueEntry> = text.lines().filter_map(parse).collect();
    // Jobs no longer in the queue: accounting, if the cluster keeps it (errors mean it does not).
    let gone: Vec<&str> = ids
        .iter()
        .copied()
        .filter(|j| !entries.iter().any(|e| belongs(&e.id, j)))
        .collect();
    if !gone.is_empty() {
        let sacct = vec![
            "sacct".to_string(),
            "-n".into(),
            "-P".into(),
            "-X".into(),
            "-o".into(),
            "JobID,State".into(),
            "-j".into(),
            gone.join(","),
        ];
        if let Ok(text) = slurm_command(&sacct) {
            entries.extend(text.lines().filter_map(parse));
        }
    }
    Queue::Known(entries)
}

/// The queue entries of job `job` of a record (empty if it left the queue and there is no
/// accounting).
pub fn entries_of<'q>(entries: &'q [QueueEntry], job: &Job) -> Vec<&'q QueueEntry> {
    match &job.job_id {
        Some(id) => entries.iter().filter(|e| belongs(&e.id, id)).collect(),
        None => Vec::new(),
    }
}

/// The log file(s) of a submitted job: its `--output` pattern with the job id put in (`*` for
/// the task of an array).
pub fn log_of(job: &Job) -> String {
    let id = job.job_id.as_deref().unwrap_or("*");
    job.log
        .display()
        .to_string()
        .replace("%j", id)
        .replace("%A", id)
        .replace("%a", "*")
}

/// Slurm states in which a job is still queued or running.
pub fn is_active(state: &str) -> bool {
    matches!(
        state.split_whitespace().next().unwrap_or(""),
        "PENDING"
            | "RUNNING"
            | "REQUEUED"
            | "REQUEUE_FED"
            | "REQUEUE_HOLD"
            | "RESIZING"
            | "SUSPENDED"
            | "COMPLETING"
            | "CONFIGURING"
            | "SIGNALING"
            | "STAGE_OUT"
            | "STOPPED"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits_parse_and_bad_ones_name_the_form() {
        assert_eq!(parse_time_limit("12:00:00").unwrap(), 12 * 3600);
        assert_eq!(parse_time_limit("2-01:30:05").unwrap(), 2 * 86_400 + 5405);
        assert_eq!(parse_time_limit("100:00:00").unwrap(), 360_000);
        for bad in [
            "1:00",
            "00:61:00",
            "01:00:00:00",
            "x-01:00:00",
            "00:04:59",
            "1-25:00:00",
            ":10:00",
            "+1:00:00",
        ] {
            let e = parse_time_limit(bad).unwrap_err().to_string();
            assert!(
                e.contains(&format!("--time {bad}")) && e.contains("HH:MM:SS"),
                "{bad}: {e}"
            );
            assert_eq!(Error::Input(e).exit_code(), 2);
        }
        assert!(parse_time_limit("00:04:00")
            .unwrap_err()
            .to_string()
            .contains("at least 5 minutes"));
    }

    #[test]
    fn array_specs_are_ranges() {
        assert_eq!(array_spec(&[0, 1]), "0-1");
        assert_eq!(array_spec(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
        assert_eq!(array_spec(&[3]), "3");
    }

    #[test]
    fn shell_quoting_keeps_safe_words_and_quotes_the_rest() {
        assert_eq!(shell_quote("/a/b-c.toml"), "/a/b-c.toml");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
    }

    #[test]
    fn queue_entries_belong_to_their_job_and_its_tasks_only() {
        assert!(belongs("14", "14") && belongs("14_0", "14") && belongs("14_[0-1]", "14"));
        assert!(!belongs("140", "14") && !belongs("1", "14"));
        assert!(is_active("PENDING") && is_active("RUNNING") && !is_active("COMPLETED"));
        assert!(!is_active("CANCELLED by 0") && !is_active("FAILED"));
    }
}
