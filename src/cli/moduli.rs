//! `whirl moduli`: the section-5 measurement as a table, JSON, CSV and PNG (Fig. 8).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use crate::output::plot::{line_plot, Axes, Axis, Series, Style};
use crate::physics::elastic::moduli::{
    critical_frequencies, measure, EnergyFit, Moduli, ModuliParams,
};
use crate::physics::lattice::{Lattice, LatticeParams};
use crate::physics::units::{nm, to_nm};
use crate::Error;

/// The paper's bending modulus per unit stiffness, A / S0 (5.12) (cm^3).
pub const PAPER_BEND_PER_S0: f64 = 6.1278e-18;
/// The paper's twist modulus per unit stiffness, C / S0 (5.13) (cm^3).
pub const PAPER_TWIST_PER_S0: f64 = 3.9753e-18;
/// The filament radius a_f of Table 1 (nm), used in (6.1)-(6.2).
const RADIUS_NM: f64 = 11.5;
/// The fluid viscosity mu of Table 1 (poise).
const VISCOSITY_POISE: f64 = 0.01;
/// The two lengths (nm) for (6.1)-(6.2): the paper's stated L_f, and the free length that its
/// (6.3) actually used (docs/model.md).
const THEORY_LENGTHS_NM: [f64; 2] = [278.2, 231.4];

/// Arguments of `whirl moduli`.
#[derive(Debug, Args)]
pub struct ModuliArgs {
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Write the Fig. 8 samples and fits as CSV files (fig8_twist.csv, fig8_bend.csv) in DIR.
    #[arg(long, value_name = "DIR")]
    csv: Option<PathBuf>,
    /// Write Fig. 8 as PNG plots (fig8_twist.png, fig8_bend.png), each with its SVG twin, in DIR.
    #[arg(long, value_name = "DIR")]
    png: Option<PathBuf>,
    /// Subunits per layer, N.
    #[arg(long)]
    subunits_per_layer: Option<usize>,
    /// Inner layer radius (nm).
    #[arg(long)]
    inner_radius_nm: Option<f64>,
    /// Outer layer radius (nm).
    #[arg(long)]
    outer_radius_nm: Option<f64>,
    /// Axial rise per subunit (nm).
    #[arg(long)]
    rise_nm: Option<f64>,
    /// Subunits per layer in the motor part.
    #[arg(long)]
    motor_subunits: Option<usize>,
    /// Largest twist density of the fit (rad/nm).
    #[arg(long)]
    twist_max_rad_per_nm: Option<f64>,
    /// Largest curvature of the fit (1/nm).
    #[arg(long)]
    curvature_max_per_nm: Option<f64>,
    /// Samples per energy curve.
    #[arg(long)]
    samples: Option<usize>,
}

/// The JSON output of `whirl moduli --json`.
#[derive(Debug, Serialize)]
struct ModuliReport {
    bend_modulus_per_s0_cm3: f64,
    twist_modulus_per_s0_cm3: f64,
    bend_modulus_dyne_cm2: f64,
    twist_modulus_dyne_cm2: f64,
    paper_bend_modulus_per_s0_cm3: f64,
    paper_twist_modulus_per_s0_cm3: f64,
    bend_relative_difference: f64,
    twist_relative_difference: f64,
    points: usize,
    links: usize,
    axis_springs: usize,
    length_nm: f64,
    inner_radius_nm: f64,
    bend_fit_range_per_cm: [f64; 2],
    twist_fit_range_rad_per_cm: [f64; 2],
    bend_fit_relative_rms_residual: f64,
    twist_fit_relative_rms_residual: f64,
    fit_samples: usize,
    /// omega_c of (6.1) (rad/s), keyed by the length used, e.g. "231.4nm".
    omega_c_per_s: BTreeMap<String, f64>,
    /// chi_c of (6.2) (rad/s), keyed by the length used.
    chi_c_per_s: BTreeMap<String, f64>,
}

fn lattice_params(a: &ModuliArgs) -> LatticeParams {
    let d = LatticeParams::default();
    LatticeParams {
        subunits_per_layer: a.subunits_per_layer.unwrap_or(d.subunits_per_layer),
        inner_radius_nm: a.inner_radius_nm.unwrap_or(d.inner_radius_nm),
        outer_radius_nm: a.outer_radius_nm.unwrap_or(d.outer_radius_nm),
        rise_nm: a.rise_nm.unwrap_or(d.rise_nm),
        motor_subunits: a.motor_subunits.unwrap_or(d.motor_subunits),
        ..d
    }
}

fn fit_params(a: &ModuliArgs) -> ModuliParams {
    let d = ModuliParams::default();
    ModuliParams {
        twist_max_rad_per_nm: a.twist_max_rad_per_nm.unwrap_or(d.twist_max_rad_per_nm),
        curvature_max_per_nm: a.curvature_max_per_nm.unwrap_or(d.curvature_max_per_nm),
        samples: a.samples.unwrap_or(d.samples),
    }
}

fn report(lattice: &Lattice, m: &Moduli) -> ModuliReport {
    let mut omega_c = BTreeMap::new();
    let mut chi_c = BTreeMap::new();
    for l in THEORY_LENGTHS_NM {
        let (w, chi) = critical_frequencies(
            m.bend.modulus_dyne_cm2,
            nm(RADIUS_NM),
            nm(l),
            VISCOSITY_POISE,
        );
        omega_c.insert(format!("{l}nm"), w);
        chi_c.insert(format!("{l}nm"), chi);
    }
    ModuliReport {
        bend_modulus_per_s0_cm3: m.bend.modulus_per_s0_cm3,
        twist_modulus_per_s0_cm3: m.twist.modulus_per_s0_cm3,
        bend_modulus_dyne_cm2: m.bend.modulus_dyne_cm2,
        twist_modulus_dyne_cm2: m.twist.modulus_dyne_cm2,
        paper_bend_modulus_per_s0_cm3: PAPER_BEND_PER_S0,
        paper_twist_modulus_per_s0_cm3: PAPER_TWIST_PER_S0,
        bend_relative_difference: m.bend.modulus_per_s0_cm3 / PAPER_BEND_PER_S0 - 1.0,
        twist_relative_difference: m.twist.modulus_per_s0_cm3 / PAPER_TWIST_PER_S0 - 1.0,
        points: lattice.point_count(),
        links: lattice.links.len(),
        axis_springs: lattice.axis_springs.len(),
        length_nm: to_nm(m.length_cm),
        inner_radius_nm: lattice.params.inner_radius_nm,
        bend_fit_range_per_cm: m.bend.range_per_cm,
        twist_fit_range_rad_per_cm: m.twist.range_per_cm,
        bend_fit_relative_rms_residual: m.bend.relative_rms_residual,
        twist_fit_relative_rms_residual: m.twist.relative_rms_residual,
        fit_samples: m.bend.samples.len(),
        omega_c_per_s: omega_c,
        chi_c_per_s: chi_c,
    }
}

fn print_table(r: &ModuliReport) {
    println!("whirl moduli: section 5 of Lim & Peskin (2004) on the reconstructed lattice");
    println!(
        "lattice: {} points, {} links, {} axis springs; L_f = {:.2} nm; inner radius {} nm",
        r.points, r.links, r.axis_springs, r.length_nm, r.inner_radius_nm
    );
    println!();
    println!(
        "{:<16}{:>14}{:>22}{:>13}",
        "", "whirl", "paper (5.12)-(5.13)", "difference"
    );
    let row = |name: &str, ours: f64, paper: f64| {
        println!(
            "{name:<16}{ours:>14.4e}{paper:>22.4e}{:>12.2} %",
            100.0 * (ours / paper - 1.0)
        )
    };
    row(
        "A / S0 (cm^3)",
        r.bend_modulus_per_s0_cm3,
        PAPER_BEND_PER_S0,
    );
    row(
        "C / S0 (cm^3)",
        r.twist_modulus_per_s0_cm3,
        PAPER_TWIST_PER_S0,
    );
    println!(
        "{:<16}{:>14.4}{:>22.4}",
        "A / C",
        r.bend_modulus_per_s0_cm3 / r.twist_modulus_per_s0_cm3,
        PAPER_BEND_PER_S0 / PAPER_TWIST_PER_S0
    );
    println!();
    println!(
        "fits over {} samples: |kappa| <= {:.3e} /cm (rms residual {:.1e}), |Omega| <= {:.3e} rad/cm (rms residual {:.1e})",
        r.fit_samples,
        r.bend_fit_range_per_cm[1],
        r.bend_fit_relative_rms_residual,
        r.twist_fit_range_rad_per_cm[1],
        r.twist_fit_relative_rms_residual
    );
    println!("(6.1)-(6.2) with this A, a_f = {RADIUS_NM} nm, mu = {VISCOSITY_POISE} poise:");
    for (key, w) in &r.omega_c_per_s {
        println!(
            "  L = {key:>8}: omega_c = {w:8.4} /s ({:.4} Hz), chi_c = {:.4} /s",
            w / std::f64::consts::TAU,
            r.chi_c_per_s[key]
        );
    }
    println!("  paper (6.3)-(6.4): omega_c = 62.0299 /s (9.8724 Hz), chi_c = 3.2020 /s, from L = 231.4 nm");
}

fn write_csv(
    dir: &Path,
    name: &str,
    header: &str,
    fit: &EnergyFit,
    m: &Moduli,
) -> Result<(), Error> {
    let path = dir.join(name);
    let mut text = format!("{header},energy_erg,fit_energy_erg\n");
    for s in &fit.samples {
        let f = fit.energy_at(s[0], m.stiffness_dyne_per_cm, m.length_cm);
        text.push_str(&format!("{:e},{:e},{:e}\n", s[0], s[1], f));
    }
    std::fs::write(&path, text).map_err(|source| Error::Io {
        context: format!("writing {}", path.display()),
        source,
    })
}

fn write_png(
    dir: &Path,
    name: &str,
    title: &str,
    x: Axis,
    fit: &EnergyFit,
    m: &Moduli,
) -> Result<(), Error> {
    let dots: Vec<(f64, f64)> = fit.samples.iter().map(|s| (s[0], s[1])).collect();
    let (lo, hi) = (fit.range_per_cm[0], fit.range_per_cm[1]);
    let curve: Vec<(f64, f64)> = (0..=200)
        .map(|i| lo + (hi - lo) * i as f64 / 200.0)
        .map(|v| (v, fit.energy_at(v, m.stiffness_dyne_per_cm, m.length_cm)))
        .collect();
    let series = [
        Series {
            label: "energy (4.6) of the deformed lattice",
            points: &dots,
            style: Style::Markers,
            colour: None,
        },
        Series {
            label: "least-squares parabola",
            points: &curve,
            style: Style::Line,
            colour: None,
        },
    ];
    line_plot(
        &dir.join(name),
        &Axes {
            title,
            x,
            y: Axis {
                name: "energy",
                unit: "erg",
            },
            equal_aspect: false,
        },
        &series,
    )
    .map_err(Error::Output)
}

fn create_dir(dir: &Path) -> Result<(), Error> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        context: format!("creating {}", dir.display()),
        source,
    })
}

/// Runs `whirl moduli`.
pub fn run(args: ModuliArgs) -> Result<(), Error> {
    let lattice = Lattice::build(&lattice_params(&args))?;
    let m = measure(&lattice, &fit_params(&args))?;
    let r = report(&lattice, &m);
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).expect("the report serialises")
        );
    } else {
        print_table(&r);
    }
    if let Some(dir) = &args.csv {
        create_dir(dir)?;
        write_csv(
            dir,
            "fig8_twist.csv",
            "twist_density_rad_per_cm",
            &m.twist,
            &m,
        )?;
        write_csv(dir, "fig8_bend.csv", "curvature_per_cm", &m.bend, &m)?;
    }
    if let Some(dir) = &args.png {
        create_dir(dir)?;
        write_png(
            dir,
            "fig8_twist.png",
            "Fig. 8(a): energy vs twist density",
            Axis {
                name: "twist density Omega",
                unit: "rad/cm",
            },
            &m.twist,
            &m,
        )?;
        write_png(
            dir,
            "fig8_bend.png",
            "Fig. 8(b): energy vs curvature",
            Axis {
                name: "curvature kappa",
                unit: "1/cm",
            },
            &m.bend,
            &m,
        )?;
    }
    Ok(())
}
