//! `whirl simulate`: one run of a scene, from a straight or bent filament, for a number of steps
//! or simulated seconds, with progress, a summary, and the diagnostics as CSV.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::cli::progress::Progress;
use crate::physics::diagnostics::{self, Sample};
use crate::physics::model::{Model, State};
use crate::physics::scene::Scene;
use crate::physics::simulation::{Callbacks, Control, Ended, Simulation};
use crate::physics::stability;
use crate::Error;

/// Arguments of `whirl simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// A scene file (TOML, the fields of a study's `[scene]`); the paper's scene if absent.
    #[arg(long, value_name = "FILE")]
    scene: Option<PathBuf>,
    /// Number of steps to take.
    #[arg(long, conflicts_with = "duration_s")]
    steps: Option<u64>,
    /// Simulated time to run (s).
    #[arg(long)]
    duration_s: Option<f64>,
    /// Motor force c per outer motor point (dyne).
    #[arg(long)]
    motor_force_dyne: Option<f64>,
    /// Curvature of the initial bend of the free part (1/nm); 0 for straight.
    #[arg(long)]
    initial_bend_per_nm: Option<f64>,
    /// Grid cells per side.
    #[arg(long)]
    grid: Option<usize>,
    /// Time step (s).
    #[arg(long)]
    dt_s: Option<f64>,
    /// Steady Stokes each step (no inertia, no advection).
    #[arg(long)]
    stokes: bool,
    /// The time integrator: "explicit" (the paper's scheme), "implicit-tethers" (the motor's
    /// axis springs implicit, so dt may reach the lattice's own stability limit, about 1.5e-4 s
    /// in the paper's scene against 1.3e-5 s) or "ros2" (the same, second order; needs
    /// --stokes).
    #[arg(long, value_name = "NAME", value_parser = clap::builder::PossibleValuesParser::new(
        crate::physics::integrator::Integrator::ALL.map(|i| i.name())
    ))]
    integrator: Option<String>,
    /// Steps between diagnostic samples (in place of the scene's diagnostics_every_s).
    #[arg(long)]
    every: Option<usize>,
    /// Write the diagnostics to this CSV file.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Run even if dt exceeds the stability estimate.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    threads: super::ThreadsArg,
}

fn scene(args: &SimulateArgs) -> Result<Scene, Error> {
    let mut scene = match &args.scene {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
                context: format!("reading scene {}", path.display()),
                source,
            })?;
            toml::from_str(&text)
                .map_err(|e| Error::Input(format!("scene {}: {e}", path.display())))?
        }
        None => Scene::default(),
    };
    if args.stokes {
        (scene.inertia, scene.advection) = (false, false);
    }
    scene.motor_force_dyne = args.motor_force_dyne.unwrap_or(scene.motor_force_dyne);
    scene.initial_bend_per_nm = args
        .initial_bend_per_nm
        .unwrap_or(scene.initial_bend_per_nm);
    scene.grid = args.grid.unwrap_or(scene.grid);
    scene.dt_s = args.dt_s.unwrap_or(scene.dt_s);
    if let Some(name) = &args.integrator {
        scene.integrator = crate::physics::integrator::Integrator::from_name(name)?;
    }
    if let Some(every) = args.every {
        scene.diagnostics_every = every;
        scene.diagnostics_every_s = None;
    }
    Ok(scene)
}

/// Checks, before the run, that the CSV file `path` can be written (its folder exists and takes
/// a new file, or the file exists and opens for writing), leaving nothing behind.
fn check_writable(path: &Path) -> Result<(), Error> {
    let bad = |why: String| {
        Error::Input(format!(
            "--csv {}: {why}; pick a writable path (its folder must exist)",
            path.display()
        ))
    };
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !folder.is_dir() {
        return Err(bad(format!(
            "the folder {} does not exist",
            folder.display()
        )));
    }
    if path.is_dir() {
        return Err(bad("it is a folder".into()));
    }
    let opened = if path.exists() {
        std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map(|_| ())
    } else {
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .and_then(|_| std::fs::remove_file(path))
    };
    opened.map_err(|e| bad(format!("cannot write it: {e}")))
}

/// Writes samples as CSV with the column names of [`diagnostics::NAMES`].
fn write_csv(path: &PathBuf, samples: &[Sample]) -> Result<(), Error> {
    let mut text = diagnostics::NAMES.join(",");
    text.push('\n');
    for s in samples {
        let row: Vec<String> = s.values().iter().map(|v| format!("{v:e}")).collect();
        text.push_str(&row.join(","));
        text.push('\n');
    }
    std::fs::write(path, text).map_err(|source| Error::Io {
        context: format!("writing {}", path.display()),
        source,
    })
}

/// The callbacks of `whirl simulate`: stop at an interrupt request, keep every sample, show
/// progress.
struct Recorder {
    samples: Vec<Sample>,
    progress: Progress,
}

impl Callbacks for Recorder {
    type Error = Error;

    fn before_step(&mut self, state: &State) -> Result<(), Error> {
        match crate::workflow::interrupt::requested() {
            Some(signal) => Err(Error::Interrupted {
                signal,
                stage: None,
                step: state.step,
            }),
            None => Ok(()),
        }
    }

    fn after_step(&mut self, state: &State, sample: Option<&Sample>) -> Result<Control, Error> {
        if let Some(s) = sample {
            self.samples.push(*s);
            self.progress.update(state.step, state.time);
        }
        Ok(Control::Continue)
    }
}

/// Runs `whirl simulate`.
pub fn run(args: SimulateArgs) -> Result<(), Error> {
    if let Some(path) = &args.csv {
        check_writable(path)?;
    }
    let scene = scene(&args)?;
    let model = Model::with_threads(&scene, args.threads.get())?;
    for w in scene.warnings() {
        eprintln!("whirl: warning: {w}");
    }
    let steps = match (args.steps, args.duration_s) {
        (Some(n), _) => n,
        (None, Some(t)) if t.is_finite() && t > 0.0 => (t / scene.dt_s).round() as u64,
        (None, Some(t)) => {
            return Err(
                crate::ParamError::new("duration_s", t, "must be a finite number > 0").into(),
            )
        }
        (None, None) => 1000,
    };
    if steps > crate::store::MAX_STEP {
        let (name, value) = match args.duration_s {
            Some(t) if args.steps.is_none() => ("duration_s", format!("{t:e}")),
            _ => ("steps", steps.to_string()),
        };
        return Err(crate::ParamError::new(
            name,
            value,
            format!(
                "must come to at most {} steps (of dt_s = {:e} s), the longest run whirl stores",
                crate::store::MAX_STEP,
                scene.dt_s
            ),
        )
        .into());
    }
    let state = model.initial_state();
    let est = stability::estimate(&model, &state, 60)?;
    println!(
        "scene: {}^3 grid, box {} nm, dt {:e} s, {}, {} integrator, {} transforms, c = {:e} dyne, initial bend {:e} /nm, {} steps ({:e} s)",
        scene.grid,
        scene.box_nm,
        scene.dt_s,
        if scene.inertia { "Navier-Stokes (the paper's scheme)" } else { "steady Stokes" },
        scene.integrator.name(),
        scene.transform_precision.name(),
        scene.motor_force_dyne,
        scene.initial_bend_per_nm,
        steps,
        // Shown to 10 significant digits, without the round-off of steps x dt.
        format!("{:.9e}", steps as f64 * scene.dt_s)
            .parse::<f64>()
            .expect("a formatted number")
    );
    println!(
        "stability: largest stable dt {:.3e} s (lambda_max {:.3e} /s); dt is {:.0} % of it; stiffest: {}",
        est.max_stable_dt_s,
        est.lambda_max_per_s,
        100.0 * est.dt_ratio,
        est.stiffest.first().map_or("-", |s| s.description.as_str())
    );
    if !args.force {
        est.refuse_unstable(scene.dt_s, "pass --force to run it anyway")?;
    }
    let mut sim = Simulation::new(model, state);
    let mut recorder = Recorder {
        samples: vec![sim.sample()],
        progress: Progress::new("simulate", 0, steps),
    };
    let started = std::time::Instant::now();
    let ended = sim.run_until(steps, &mut recorder);
    // The last step is sampled too: the CSV ends at the run's end, or where an interrupt
    // stopped it.
    let failed = matches!(ended, Ok(Ended::Failed(_)));
    if !failed && recorder.samples.last().map(|s| s.step) != Some(sim.state.step) {
        recorder.samples.push(sim.sample());
    }
    let Recorder { samples, progress } = recorder;
    let outcome = match ended {
        Ok(Ended::Target | Ended::Early) => Ok(()),
        Ok(Ended::Failed(e)) => Err(e.into()),
        Err(e) => Err(e),
    };
    progress.finish();
    let wall = started.elapsed().as_secs_f64();
    if let Some(path) = &args.csv {
        write_csv(path, &samples)?;
    }
    outcome?;
    let last = samples.last().expect("at least the initial sample");
    let t: Vec<f64> = samples.iter().map(|s| s.time_s).collect();
    let angle: Vec<f64> = samples.iter().map(|s| s.motor_angle_rad).collect();
    let end = last.time_s;
    let freq = diagnostics::slope(&t, &angle, [0.5 * end, end]).map(|w| w / std::f64::consts::TAU);
    println!(
        "done: {} steps in {:.2} s ({:.2} ms/step); motor frequency over the second half {}; tip height {:.2} nm above the motor; bend angle {:.2} deg; elastic energy {:.3e} erg",
        steps,
        wall,
        1e3 * wall / steps.max(1) as f64,
        freq.map_or("-".to_string(), |f| format!("{f:.4} Hz")),
        last.tip_height_nm,
        last.bend_angle_deg,
        last.elastic_energy_erg
    );
    Ok(())
}
