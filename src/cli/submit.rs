//! `whirl submit`: the stages of a study that are not done, as Slurm batch jobs that follow its
//! DAG ([`crate::workflow::slurm`]); and the jobs section of `whirl plan`.

use std::path::PathBuf;

use clap::Args;

use crate::cli::{load, StoreArgs};
use crate::store::Store;
use crate::workflow::runner::{Event, NodeState, Runner};
use crate::workflow::slurm::{self, Queue};
use crate::workflow::study::Study;
use crate::Error;

/// `whirl submit STUDY`.
#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// The study file.
    pub study: PathBuf,
    /// Print the job scripts and the sbatch commands; write and submit nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// An sbatch option for every job, passed to sbatch as written after whirl's own (so it
    /// overrides them); repeatable, one token each: `--sbatch-arg=--partition=long
    /// --sbatch-arg=--cpus-per-task=2`.
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// Each job's time limit, HH:MM:SS or D-HH:MM:SS (at least 00:05:00); the partition's
    /// default if absent. A job warned of its limit saves a checkpoint and requeues itself.
    #[arg(long, value_name = "HH:MM:SS")]
    pub time: Option<String>,
}

/// The sbatch command as a shell line; the dependency of a dry run holds shell variables.
fn command_line(cmd: &[String]) -> String {
    cmd.iter()
        .map(|a| {
            if a.starts_with("--dependency=") {
                a.clone()
            } else {
                slurm::shell_quote(a)
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Runs `whirl submit`.
pub fn run(args: SubmitArgs, store: &StoreArgs) -> Result<(), Error> {
    let study = load(&args.study)?;
    let opts = slurm::Options {
        whirl: std::env::current_exe().map_err(|source| Error::Io {
            context: "finding the whirl binary".into(),
            source,
        })?,
        time_limit: args.time.clone(),
        sbatch_args: args.sbatch_args.clone(),
    };
    let store = Store::open(&store.store)?;
    let mut ignore = |_: Event| {};
    let rows = Runner::new(&store, &mut ignore).plan(&study)?;
    let record = slurm::plan(&study, &rows, &store, &opts)?;
    if record.jobs.is_empty() {
        println!(
            "whirl submit: every stage of `{}` is done; nothing to submit",
            study.name
        );
        return Ok(());
    }
    if args.dry_run {
        println!(
            "# whirl submit --dry-run: study `{}`, {} jobs; nothing written, nothing submitted",
            study.name,
            record.jobs.len()
        );
        for job in &record.jobs {
            println!("\n# ==> {} <==", job.script.display());
            print!("{}", slurm::script(&record, job, &opts));
        }
        println!("\n# ==> the sbatch commands, parents first <==");
        for (i, job) in record.jobs.iter().enumerate() {
            println!(
                "j{}=$({})   # {}",
                i + 1,
                command_line(&job.sbatch),
                job.stage
            );
        }
        return Ok(());
    }
    refuse_if_active(&store, &study)?;
    slurm::write_scripts(&store, &record, &opts)?;
    let record = slurm::submit(&store, &study, record, &opts)?;
    println!(
        "whirl submit: study `{}`: {} jobs submitted",
        study.name,
        record.jobs.len()
    );
    println!(
        "  {:<20} {:<10} {:<12} branches",
        "stage", "job", "waits for"
    );
    for job in &record.jobs {
        let after: Vec<&str> = job
            .after
            .iter()
            .filter_map(|&a| record.jobs[a].job_id.as_deref())
            .collect();
        let branches = if job.array {
            let nodes: Vec<String> = job
                .branches
                .iter()
                .map(|b| format!("{}: {}", b.index, b.node))
                .collect();
            format!("array of {}: {}", nodes.len(), nodes.join(", "))
        } else {
            "-".to_string()
        };
        println!(
            "  {:<20} {:<10} {:<12} {branches}",
            job.stage,
            job.job_id.as_deref().unwrap_or("-"),
            if after.is_empty() {
                "-".to_string()
            } else {
                after.join(",")
            },
        );
    }
    println!(
        "scripts, logs and the record: {}; `whirl plan {}` shows the jobs' states",
        record.jobs[0]
            .script
            .parent()
            .map_or(String::new(), |p| p.display().to_string()),
        args.study.display()
    );
    Ok(())
}

/// Refuses (bad input) to submit again while jobs of the study's last submission are queued or
/// running: they would compete for the same entries.
fn refuse_if_active(store: &Store, study: &Study) -> Result<(), Error> {
    let Some(old) = slurm::load_record(store, study)? else {
        return Ok(());
    };
    let Queue::Known(entries) = slurm::query(&old) else {
        return Ok(());
    };
    let active: Vec<String> = entries
        .iter()
        .filter(|e| slurm::is_active(&e.state))
        .map(|e| format!("{} ({})", e.id, e.state))
        .collect();
    if active.is_empty() {
        return Ok(());
    }
    let ids: Vec<&str> = old
        .jobs
        .iter()
        .filter(|j| {
            slurm::entries_of(&entries, j)
                .iter()
                .any(|e| slurm::is_active(&e.state))
        })
        .filter_map(|j| j.job_id.as_deref())
        .collect();
    Err(Error::Input(format!(
        "jobs of study `{}` from an earlier `whirl submit` are still queued or running: {}; wait for them to end (`whirl plan {}`), or cancel them with `scancel {}`, then submit again",
        study.name,
        active.join(", "),
        study.path.display(),
        ids.join(" ")
    )))
}

/// How long ago `then` (Unix seconds) was.
fn ago(then: u64) -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let s = now.saturating_sub(then);
    match s {
        0..=119 => format!("{s} s ago"),
        120..=7199 => format!("{} min ago", s / 60),
        7200..=172_799 => format!("{} h ago", s / 3600),
        _ => format!("{} days ago", s / 86_400),
    }
}

/// The jobs section of `whirl plan`: the states of the study's recorded jobs (nothing if it was
/// never submitted). `done[i]` says whether node `i` is done.
pub fn print_jobs(store: &Store, study: &Study, done: &[bool]) -> Result<(), Error> {
    let Some(record) = slurm::load_record(store, study)? else {
        return Ok(());
    };
    println!(
        "\nslurm jobs of `{}` (submitted {}; {}):",
        study.name,
        ago(record.submitted_unix_s),
        slurm::record_path(store, study)?.display()
    );
    let entries = match slurm::query(&record) {
        Queue::Unavailable(why) => {
            let ids: Vec<String> = record
                .jobs
                .iter()
                .map(|j| format!("{} {}", j.stage, j.job_id.as_deref().unwrap_or("-")))
                .collect();
            println!("  {why}; jobs recorded: {}", ids.join(", "));
            return Ok(());
        }
        Queue::Known(entries) => entries,
    };
    println!("  {:<20} {:<10} state", "stage", "job");
    for job in &record.jobs {
        let stage_done = study.nodes_of(&job.stage).iter().all(|&i| done[i]);
        let mine = slurm::entries_of(&entries, job);
        let state = if mine.is_empty() {
            if stage_done {
                "ended; the stage is done".to_string()
            } else {
                format!(
                    "ended (not in the queue); the stage is not done: see {}",
                    slurm::log_of(job)
                )
            }
        } else {
            mine.iter()
                .map(|e| {
                    let reason = if e.reason.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", e.reason)
                    };
                    format!("{} {}{reason}", e.id, e.state)
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        println!(
            "  {:<20} {:<10} {state}",
            job.stage,
            job.job_id.as_deref().unwrap_or("-")
        );
    }
    Ok(())
}

/// Whether each node of a plan is done, for [`print_jobs`].
pub fn done_nodes(rows: &[crate::workflow::runner::PlanRow]) -> Vec<bool> {
    rows.iter().map(|r| r.state == NodeState::Done).collect()
}
