//! `whirl export STUDY STAGE --vtk DIR`.

use std::path::PathBuf;

use clap::Args;

use crate::cli::{load, StoreArgs};
use crate::output::report::StudyView;
use crate::store::Store;
use crate::Error;

/// `whirl export STUDY STAGE --vtk DIR`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The study file.
    pub study: PathBuf,
    /// The run stage whose checkpoints to export (all its branches).
    pub stage: String,
    /// Write VTK XML files (`.vtp` per checkpoint, `.pvd` collections) into DIR, one subfolder
    /// per branch when the stage is swept. Positions in nm, forces in dyne.
    #[arg(long, value_name = "DIR")]
    pub vtk: PathBuf,
}

/// Runs `whirl export`.
pub fn export(args: ExportArgs, store: &StoreArgs) -> Result<(), Error> {
    let study = load(&args.study)?;
    // Check the stage before opening the store, so a typo is named even without a store.
    study.stage_nodes(&args.stage)?;
    let store = Store::open_existing(&store.store)?;
    let view = StudyView::new(&store, &study)?;
    let branches = crate::output::export::export_vtk(&view, &args.stage, &args.vtk)?;
    for b in &branches {
        println!(
            "{}: {} checkpoints -> {}{}",
            b.node,
            b.steps.len(),
            b.filament_pvd.display(),
            b.markers_pvd
                .as_ref()
                .map_or(String::new(), |m| format!(", {}", m.display()))
        );
    }
    println!(
        "whirl export: {} branches into {}; open the .pvd files in ParaView (positions in nm, forces in dyne, time in s)",
        branches.len(),
        args.vtk.display()
    );
    Ok(())
}
