//! The study commands: `whirl run`, `plan`, `show`, `verify`, `gc` and `schema`.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use clap::Args;

use crate::cli::progress::Progress;
use crate::cli::{load, StoreArgs};
use crate::store::{Lookup, Store};
use crate::workflow::runner::{Event, NodeState, Runner};
use crate::workflow::study::Task;
use crate::Error;

/// `whirl run STUDY...`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The study files, computed in this order (with `--share`, a study whose remaining runs
    /// are other processes' is left for the next, and come back to).
    #[arg(required = true, value_name = "STUDY")]
    pub studies: Vec<PathBuf>,
    /// Compute only this stage (all its branches) and what it needs (one study only).
    #[arg(long, value_name = "ID")]
    pub stage: Option<String>,
    /// With `--stage`: compute only its branch N (0-based, in the order `whirl plan` lists the
    /// stage's branches) and what it needs; each task of a `whirl submit` job array runs one.
    #[arg(long, value_name = "N", requires = "stage")]
    pub branch: Option<usize>,
    /// Leave the runs another whirl process is computing (their trajectories locked) to it and
    /// compute the rest, then wait for those runs where stages below them are left, and compute
    /// those: start `whirl run --share --threads 1 STUDY...` once per core to run that many
    /// branches at once; a last `whirl run STUDY...` then computes what they left (`make
    /// JOBS=N`). With several studies, what is certain in any of them comes first; then a
    /// bisection whose next probe another process computes gets this one's core for the
    /// probes it may need after it (either side of the awaited one), so two processes bisect
    /// faster than one; only then does the process wait.
    #[arg(long)]
    pub share: bool,
    #[command(flatten)]
    pub threads: super::ThreadsArg,
}

/// `whirl plan STUDY`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The study file.
    pub study: PathBuf,
    /// One JSON array instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `whirl show STUDY STAGE`.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// The study file.
    pub study: PathBuf,
    /// The stage id.
    pub stage: String,
    /// One JSON array (one object per branch) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `whirl gc STUDY...`.
#[derive(Debug, Args)]
pub struct GcArgs {
    /// The studies whose outputs to keep; everything else in the store is removed.
    #[arg(required = true)]
    pub studies: Vec<PathBuf>,
    /// Only list what would be removed.
    #[arg(long)]
    pub dry_run: bool,
}

/// `whirl schema`.
#[derive(Debug, Args)]
pub struct SchemaArgs {
    /// Write `study.schema.json` and `checkpoint.schema.json` into DIR instead of printing the study schema.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Runs `whirl run`.
pub fn run(args: RunArgs, store: &StoreArgs) -> Result<(), Error> {
    if args.stage.is_some() && args.studies.len() > 1 {
        return Err(Error::Input(format!(
            "--stage names a stage of one study, and {} studies were given; run each study's stage with its own `whirl run STUDY --stage ID`",
            args.studies.len()
        )));
    }
    let studies = args
        .studies
        .iter()
        .map(|path| load(path))
        .collect::<Result<Vec<_>, Error>>()?;
    let study = &studies[0];
    let targets = match &args.stage {
        Some(s) => study.stage_nodes(s)?,
        None => Vec::new(),
    };
    let targets = match args.branch {
        None => targets,
        Some(b) if b < targets.len() => vec![targets[b]],
        Some(b) => {
            let branches: Vec<String> = targets
                .iter()
                .enumerate()
                .map(|(i, &n)| format!("{i}: {}", study.nodes[n].id))
                .collect();
            return Err(Error::Input(format!(
                "--branch {b}: stage `{}` has {} branches ({}); pick one of 0..{}",
                args.stage.as_deref().unwrap_or_default(),
                targets.len(),
                branches.join(", "),
                targets.len() - 1
            )));
        }
    };
    let store = Store::open(&store.store)?;
    let mut bar: Option<Progress> = None;
    let mut on_event = |e: Event| match e {
        Event::Reused { node } => println!("{node}: done, reused"),
        Event::Computing {
            node,
            steps: Some((from, to)),
        } => {
            println!("{node}: running steps {from}..{to}");
            bar = Some(Progress::new(&node, from, to));
        }
        Event::Computing { node, steps: None } => println!("{node}: computing"),
        Event::Progress { step, time, .. } => {
            if let Some(b) = &mut bar {
                b.update(step, time)
            }
        }
        Event::Done { node } => {
            if let Some(b) = bar.take() {
                b.finish();
            }
            println!("{node}: done");
        }
        Event::Stopped {
            node,
            step,
            total,
            message,
            recorded,
        } => {
            if let Some(b) = bar.take() {
                b.finish();
            }
            println!(
                "{node}: stopped by the guard after step {step} of {total}{}: {message}",
                if recorded { " (recorded earlier)" } else { "" }
            );
        }
        Event::Overwhirled {
            node,
            step,
            total,
            time,
        } => {
            if let Some(b) = bar.take() {
                b.finish();
            }
            println!(
                "{node}: overwhirled at step {step} of {total} ({time:.4} s): the tip fell below the top of the motor part; the run ends here (end_at_overwhirling)"
            );
        }
        Event::Decided {
            node,
            step,
            ending,
            time,
        } => {
            if let Some(b) = bar.take() {
                b.finish();
            }
            println!(
                "{node}: {} at step {step} ({time:.4} s); the run ends here (until_decided)",
                ending.short()
            );
        }
        Event::Speculating {
            node,
            waits_for,
            probe,
        } => {
            println!(
                "{node}: its next probe `{waits_for}` is another whirl's (--share): running `{probe}`, which it may need after that one"
            );
        }
        Event::Warning(w) => eprintln!("whirl: warning: {w}"),
    };
    let mut runner = Runner::new(&store, &mut on_event);
    runner.threads = args.threads.get();
    crate::store::provenance::set_threads(runner.threads);
    runner.share = args.share;
    // A guard stop lets the rest of the study go on: its summary, then its error (exit 1).
    let runs: Vec<(&crate::workflow::study::Study, &[usize])> = studies
        .iter()
        .enumerate()
        .map(|(i, s)| (s, if i == 0 { &targets[..] } else { &[][..] }))
        .collect();
    let outcome = runner.run_studies(&runs);
    if matches!(outcome, Err(ref e) if !matches!(e, Error::Step(_))) {
        return outcome;
    }
    let mut stops = String::new();
    if !runner.stopped.is_empty() {
        stops = format!(
            "; {} runs stopped by the guard, their recorded outcome (allow_unstable_dt): {}",
            runner.stopped.len(),
            runner.stopped.join(", ")
        );
    }
    if !runner.blocked.is_empty() {
        stops += &format!(
            "; {} stages not computed below them: {}",
            runner.blocked.len(),
            runner.blocked.join(", ")
        );
    }
    if !runner.busy.is_empty() {
        stops += &format!(
            "; {} stages left to the other whirl processes computing them (--share; run `whirl run {}` again when they finish): {}",
            runner.busy.len(),
            args.studies
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" "),
            runner.busy.join(", ")
        );
    }
    println!(
        "whirl run: {} steps executed, {} stages computed, {} reused{stops}",
        runner.steps_executed, runner.computed, runner.reused
    );
    outcome
}

/// Runs `whirl plan`.
pub fn plan(args: PlanArgs, store: &StoreArgs) -> Result<(), Error> {
    let study = load(&args.study)?;
    let store = Store::open(&store.store)?;
    let mut ignore = |_: Event| {};
    let rows = Runner::new(&store, &mut ignore).plan_with_stability(&study)?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&rows).expect("rows serialise")
        );
        return Ok(());
    }
    println!(
        "{:<40} {:<8} {:<18} {:<26} {:<50} why",
        "stage", "kind", "key", "state", "stability: dt / largest stable dt"
    );
    let mut footnote = false;
    let mut refused = Vec::new();
    let mut warnings = Vec::new();
    let done = super::submit::done_nodes(&rows);
    for r in rows {
        warnings.extend(r.warnings.iter().map(|w| format!("{}: {w}", r.node)));
        let state = match r.state {
            NodeState::Done => "done".to_string(),
            NodeState::Partial { step, total } => format!("partial at step {step} of {total}"),
            NodeState::Stopped { step, total, .. } => format!("stopped at step {step} of {total}"),
            NodeState::Missing => "missing".to_string(),
            NodeState::Waiting => "waiting".to_string(),
        };
        let key = r
            .key
            .as_deref()
            .map_or("-".to_string(), |k| k[..16].to_string());
        let stability = r.stability.as_ref().map_or("-".to_string(), |p| {
            let s = &p.estimate;
            let initial = p.stability_at != "start_state";
            footnote |= initial;
            if s.dt_ratio > 1.0 && !p.allow_unstable_dt {
                refused.push(r.node.clone());
            }
            let stiffest = s.stiffest_springs.first().map_or("-", |d| {
                // The kind and index only: "axis spring of point 600", "link 12".
                d.split(" (").next().unwrap_or(d)
            });
            format!(
                "{:.2} of {:.2e} s{}{}; {}",
                s.dt_ratio,
                s.max_stable_dt_s,
                if initial { "*" } else { "" },
                match (s.dt_ratio > 1.0, p.allow_unstable_dt) {
                    (true, false) => " UNSTABLE",
                    (true, true) => " unstable, allowed",
                    _ => "",
                },
                stiffest
            )
        });
        println!(
            "{:<40} {:<8} {:<18} {:<26} {:<50} {}",
            r.node, r.kind, key, state, stability, r.why
        );
    }
    if footnote {
        println!("* estimated at the scene's own initial state (straight or bent lattice): the stage's input is not computed yet");
    }
    for w in warnings {
        println!("warning: {w}");
    }
    if !refused.is_empty() {
        println!(
            "`whirl run` refuses {}: dt_s exceeds the estimated largest stable dt; lower dt_s or the stiffness, or set allow_unstable_dt = true in the stage's scene",
            refused.join(", ")
        );
    }
    super::submit::print_jobs(&store, &study, &done)
}

/// Runs `whirl show`.
pub fn show(args: ShowArgs, store: &StoreArgs) -> Result<(), Error> {
    let study = load(&args.study)?;
    let nodes = study.stage_nodes(&args.stage)?;
    let store = Store::open(&store.store)?;
    let mut ignore = |_: Event| {};
    let rows = Runner::new(&store, &mut ignore).plan(&study)?;
    let mut out = Vec::new();
    for i in nodes {
        let node = &study.nodes[i];
        let row = &rows[i];
        let mut v = serde_json::json!({"node": node.id, "kind": node.kind().name(), "key": row.key, "state": row.state});
        if let (Some(key), false) = (&row.key, matches!(node.task, Task::Run(_))) {
            let key = key
                .parse()
                .map_err(|e: crate::store::StoreError| Error::Store(e))?;
            if let Lookup::Damaged(d) = store.load_result(&key)? {
                return Err(Error::Input(format!(
                    "{d}; `whirl run {}` recomputes it",
                    args.study.display()
                )));
            }
        }
        if let (Some(key), NodeState::Done) = (&row.key, &row.state) {
            let key = key
                .parse()
                .map_err(|e: crate::store::StoreError| Error::Store(e))?;
            match node.task {
                Task::Run(_) => {
                    let steps = row.end_step.expect("a done run has an end step");
                    let traj = store.trajectory(&key);
                    let series = traj.series(Some(steps))?;
                    let last: serde_json::Map<String, serde_json::Value> = series
                        .names()
                        .iter()
                        .map(|n| {
                            (
                                n.clone(),
                                serde_json::json!(series.column(n).and_then(|c| c.last())),
                            )
                        })
                        .collect();
                    v["steps"] = steps.into();
                    v["digest"] = traj.load(steps)?.content_digest().into();
                    v["provenance"] = provenance_of(&traj.checkpoint_dir(steps)?)?;
                    v["builds"] = builds_of(&store, &key)?;
                    v["checkpoints"] = serde_json::json!(traj.steps()?);
                    v["last_sample"] = serde_json::Value::Object(last);
                    v["path"] = traj.dir().display().to_string().into();
                }
                _ => {
                    if let Lookup::Found(cp) = store.load_result(&key)? {
                        v["digest"] = cp.content_digest().into();
                        let mut attrs = cp.attrs.clone();
                        if let Some(o) = attrs.as_object_mut() {
                            o.remove("digests");
                            o.remove("whirl");
                        }
                        v["result"] = attrs;
                        v["provenance"] = provenance_of(&store.entry_dir(&key))?;
                        v["builds"] = builds_of(&store, &key)?;
                        v["path"] = store.entry_dir(&key).display().to_string().into();
                    }
                }
            }
        }
        out.push(v);
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&out).expect("serialises")
        );
    } else {
        for v in out {
            println!("{}", serde_json::to_string_pretty(&v).expect("serialises"));
        }
    }
    Ok(())
}

/// The provenance record of the group at `dir` (`null` for a group of a whirl before it), for
/// `whirl show`.
fn provenance_of(dir: &Path) -> Result<serde_json::Value, Error> {
    let header = crate::store::checkpoint::read_header(dir)?;
    Ok(serde_json::to_value(header.provenance).expect("serialises"))
}

/// The builds that wrote the groups of the entry of `key` ([`crate::store::provenance::tally`]),
/// for `whirl show`: more than one when a run was resumed by another build.
fn builds_of(store: &Store, key: &crate::store::Key) -> Result<serde_json::Value, Error> {
    let records: Vec<_> = store.provenance(key)?.into_iter().map(|(_, p)| p).collect();
    let tally = crate::store::provenance::tally(&records);
    Ok(serde_json::to_value(tally).expect("serialises"))
}

/// `whirl report` arguments.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The study files.
    #[arg(required = true)]
    pub studies: Vec<PathBuf>,
    /// The report folder (report.md and the figures).
    #[arg(long, default_value = "report")]
    pub out: PathBuf,
}

/// Runs `whirl report`.
pub fn report(args: ReportArgs, store: &StoreArgs) -> Result<(), Error> {
    let studies = args
        .studies
        .iter()
        .map(|p| load(p))
        .collect::<Result<Vec<_>, _>>()?;
    // As `whirl plan`: a store that does not exist yet is opened empty, and every stage is
    // reported missing with the command that computes it.
    let store = Store::open(&store.store)?;
    let path = crate::output::report::write(&store, &studies, &args.out)?;
    println!("report: {}", path.display());
    Ok(())
}

/// Runs `whirl verify`: rechecks every digest in the store; exit code 2 if anything is damaged.
pub fn verify(store: &StoreArgs) -> Result<(), Error> {
    let store = Store::open_existing(&store.store)?;
    let report = store.verify()?;
    let damaged: Vec<String> = report.repairs().map(|r| r.to_string()).collect();
    for d in &damaged {
        println!("damaged: {d}");
    }
    println!(
        "whirl verify: {} entries checked, {} damaged groups",
        report.entries.len(),
        damaged.len()
    );
    if damaged.is_empty() {
        Ok(())
    } else {
        Err(Error::Input(format!(
            "{} damaged groups in {}; damaged groups are never read, and `whirl run` of a study \
             that uses an entry repairs it as each line says (`whirl gc` removes the entries \
             none of your studies uses)",
            damaged.len(),
            store.root().display()
        )))
    }
}

/// Runs `whirl gc`.
pub fn gc(args: GcArgs, store: &StoreArgs) -> Result<(), Error> {
    let store = Store::open_existing(&store.store)?;
    let mut keep = HashSet::new();
    for path in &args.studies {
        let study = load(path)?;
        let mut ignore = |_: Event| {};
        keep.extend(Runner::new(&store, &mut ignore).keys(&study)?);
    }
    let report = store.gc_with(
        &keep,
        &crate::store::GcOptions {
            dry_run: args.dry_run,
            ..Default::default()
        },
    )?;
    let verb = if args.dry_run {
        "would remove"
    } else {
        "removed"
    };
    let mib = |b: u64| b as f64 / f64::from(1u32 << 20);
    for (key, size) in &report.removed {
        println!("{verb} entry {key} ({:.1} MiB)", mib(*size));
    }
    for key in &report.in_use {
        println!("kept entry {key}: a running whirl holds it or reads it");
    }
    for path in report.removed_tmp.iter().chain(&report.removed_locks) {
        println!("{verb} {}", path.display());
    }
    println!(
        "whirl gc: {verb} {} entries, {} abandoned temporary files and {} stale locks ({:.1} MiB); kept {} entries the studies need and {} in use",
        report.removed.len(),
        report.removed_tmp.len(),
        report.removed_locks.len(),
        mib(report.bytes_freed),
        report.kept.len(),
        report.in_use.len()
    );
    Ok(())
}

/// Runs `whirl schema`.
pub fn schema(args: SchemaArgs) -> Result<(), Error> {
    let study = crate::workflow::study::schema_text();
    match args.out {
        None => print!("{study}"),
        Some(dir) => {
            std::fs::create_dir_all(&dir).map_err(|source| Error::Io {
                context: format!("creating {}", dir.display()),
                source,
            })?;
            for (name, text) in [
                ("study.schema.json", study),
                (
                    "checkpoint.schema.json",
                    crate::workflow::stages::checkpoint_schema_text(),
                ),
            ] {
                let path = dir.join(name);
                std::fs::write(&path, text).map_err(|source| Error::Io {
                    context: format!("writing {}", path.display()),
                    source,
                })?;
            }
        }
    }
    Ok(())
}
