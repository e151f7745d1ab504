//! `whirl movie STUDY STAGE [--branch N ...] [--out FILE]`: runs as an animated GIF of their
//! side and top views, side by side in time, from their checkpoints in the store (only reads
//! the store).

use std::path::PathBuf;

use crate::physics::analysis::Outcome;
use crate::workflow::stages::RunAnalysis;
use clap::Args;

use crate::cli::{load, StoreArgs};
use crate::output::report::figures::{movie, run_label, Family, RunRef};
use crate::output::report::StudyView;
use crate::store::Store;
use crate::Error;

/// `whirl movie STUDY STAGE`.
#[derive(Debug, Args)]
pub struct MovieArgs {
    /// The study file.
    pub study: PathBuf,
    /// The run stage to draw.
    pub stage: String,
    /// The branch of a swept stage to draw (0-based, in the order `whirl plan` lists the
    /// stage's branches); needed when the stage has more than one. Given more than once, the
    /// branches side by side (e.g. a twirling and an overwhirling run).
    #[arg(long, value_name = "N")]
    pub branch: Vec<usize>,
    /// The GIF to write; default `<stage>.gif`, `<stage>_<sweep values>.gif` for one branch of
    /// a swept stage (e.g. `twirl_motor_force_dyne-2.5e-12.gif`), or `<stage>_branches_0_1.gif`
    /// for several, in the current folder.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// The frames at most, evenly spread over the runs' checkpoints (the first and the last
    /// among them).
    #[arg(long, value_name = "N", default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..))]
    pub frames: u32,
}

/// Runs `whirl movie`.
pub fn run(args: MovieArgs, store: &StoreArgs) -> Result<(), Error> {
    let study = load(&args.study)?;
    // Check the stage and the branches before opening the store, so a typo is named even
    // without a store.
    let nodes = crate::output::export::run_stage_nodes(&study, &args.stage, "whirl movie")?;
    let branches = match args.branch.as_slice() {
        [] if nodes.len() == 1 => vec![0],
        b if !b.is_empty() && b.iter().all(|&b| b < nodes.len()) => b.to_vec(),
        b => {
            let listed: Vec<String> = nodes
                .iter()
                .enumerate()
                .map(|(k, &i)| format!("{k}: {}", study.nodes[i].id))
                .collect();
            let wrong: Vec<String> = b
                .iter()
                .filter(|&&b| b >= nodes.len())
                .map(|b| b.to_string())
                .collect();
            return Err(Error::Input(format!(
                "{}: stage `{}` has {} branches{}; choose with --branch N (repeat it to draw several side by side), N among {}",
                study.path.display(),
                args.stage,
                nodes.len(),
                if wrong.is_empty() { String::new() } else { format!(", no branch {}", wrong.join(", ")) },
                listed.join(", ")
            )));
        }
    };
    let store = Store::open_existing(&store.store)?;
    let view = StudyView::new(&store, &study)?;
    let mut runs = Vec::new();
    for &b in &branches {
        let i = nodes[b];
        let node = &study.nodes[i];
        let (Some(key), Some(end)) = (view.run_key(i), view.run_end(i)) else {
            return Err(Error::Input(format!(
                "cannot draw `{}`: {}",
                node.id,
                view.missing(i)
            )));
        };
        let analysis = match view.analysis_of(i)? {
            Some(cp) => Some(RunAnalysis::from_attrs(&cp.attrs)?.analysis),
            None => None,
        };
        let run = RunRef {
            label: run_label(
                &format!("c = {:e} dyne", node.scene.motor_force_dyne),
                analysis.as_ref(),
            ),
            key,
            scene: node.scene.clone(),
            family: Family::of(analysis.map_or(Outcome::Undecided, |a| a.outcome)),
        };
        runs.push((run, end));
    }
    let out = args.out.unwrap_or_else(|| {
        PathBuf::from(match branches.as_slice() {
            _ if nodes.len() == 1 => format!("{}.gif", args.stage),
            &[b] => {
                let node = &study.nodes[nodes[b]];
                format!(
                    "{}_{}.gif",
                    args.stage,
                    crate::output::export::branch_folder(&node.id, &node.stage)
                )
            }
            b => {
                let list: Vec<String> = b.iter().map(|b| b.to_string()).collect();
                format!("{}_branches_{}.gif", args.stage, list.join("_"))
            }
        })
    });
    let frames = movie(&store, &runs, &out, args.frames as usize)?;
    let drawn: Vec<String> = branches
        .iter()
        .zip(&runs)
        .map(|(&b, (run, _))| format!("`{}` ({})", study.nodes[nodes[b]].id, run.label))
        .collect();
    println!(
        "whirl movie: {frames} frames of {} -> {}",
        drawn.join(", "),
        out.display()
    );
    Ok(())
}
