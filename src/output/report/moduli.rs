//! The moduli section: A / S0 and C / S0 of the `moduli` stage beside the paper's (5.12)-(5.13),
//! and the Fig. 8-like energy fits E / S0 = (A / S0) kappa^2 L / 2 (5.11) and
//! E / S0 = (C / S0) Omega^2 L / 2 (5.2).

use super::{paper, Report, StudyView};
use crate::output::plot::{line_plot, Axes, Axis, Series, Style};
use crate::Error;

/// The section; reads the stage `moduli`.
pub fn section(view: &StudyView, report: &mut Report) -> Result<(), Error> {
    report.heading(3, "Bending and twist moduli (section 5, Fig. 8)");
    let Some(&i) = view.nodes("moduli").first() else {
        report.paragraph("The study has no stage `moduli`.");
        return Ok(());
    };
    let Some(cp) = view.result(i)? else {
        report.paragraph(&view.missing(i));
        return Ok(());
    };
    let num = |k: &str| cp.attrs.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
    let (a, c) = (
        num("bend_modulus_per_s0_cm3"),
        num("twist_modulus_per_s0_cm3"),
    );
    let pct = |ours: f64, theirs: f64| format!("{:+.2} %", 100.0 * (ours / theirs - 1.0));
    report.table(
        &["", "ours (cm^3)", "paper (cm^3)", "difference"],
        &[
            vec![
                "A / S0 (5.12)".into(),
                format!("{a:.4e}"),
                format!("{:.4e}", paper::BEND_MODULUS_PER_S0_CM3),
                pct(a, paper::BEND_MODULUS_PER_S0_CM3),
            ],
            vec![
                "C / S0 (5.13)".into(),
                format!("{c:.4e}"),
                format!("{:.4e}", paper::TWIST_MODULUS_PER_S0_CM3),
                pct(c, paper::TWIST_MODULUS_PER_S0_CM3),
            ],
            vec![
                "A / C".into(),
                format!("{:.3}", a / c),
                format!(
                    "{:.3}",
                    paper::BEND_MODULUS_PER_S0_CM3 / paper::TWIST_MODULUS_PER_S0_CM3
                ),
                pct(
                    a / c,
                    paper::BEND_MODULUS_PER_S0_CM3 / paper::TWIST_MODULUS_PER_S0_CM3,
                ),
            ],
        ],
    );
    let (da, dc) = (
        100.0 * (a / paper::BEND_MODULUS_PER_S0_CM3 - 1.0),
        100.0 * (c / paper::TWIST_MODULUS_PER_S0_CM3 - 1.0),
    );
    report.finding(&format!(
        "Moduli (5.12)-(5.13), study `{}`: A / S0 {da:+.2} %, C / S0 {dc:+.2} % from the paper's: {}.",
        view.study.name,
        if da.abs() < 2.0 && dc.abs() < 2.0 { "reproduced within 2 %" } else { "not reproduced (more than 2 % off)" }
    ));
    let range = |k: &str| {
        cp.attrs
            .get(k)
            .and_then(|v| v.as_array())
            .map(|r| r.iter().filter_map(|x| x.as_f64()).collect::<Vec<f64>>())
            .unwrap_or_default()
    };
    report.paragraph(&format!(
        "Least-squares fits through the origin over curvature {:?} /cm and twist {:?} rad/cm (relative rms residuals {:.1e} and {:.1e}; the twist energy has quartic terms, so C depends a little on the range). The lattice is the reconstruction of docs/model.md; the differences are the lattice's (inner radius 4.45 nm, the half of the paper's \"about 8.9 nm\" channel), not tuned.",
        range("bend_fit_range_per_cm"),
        range("twist_fit_range_rad_per_cm"),
        num("bend_fit_relative_rms_residual"),
        num("twist_fit_relative_rms_residual"),
    ));
    let length = num("length_cm");
    for (name, x, e, modulus, label, axis) in [
        (
            "fig8_bend.png",
            "curvature",
            "bend_energy_per_s0",
            a,
            "bend",
            Axis {
                name: "curvature kappa",
                unit: "1/cm",
            },
        ),
        (
            "fig8_twist.png",
            "twist_density",
            "twist_energy_per_s0",
            c,
            "twist",
            Axis {
                name: "twist Omega",
                unit: "rad/cm",
            },
        ),
    ] {
        let (Some(xs), Some(es)) = (
            cp.array(x).and_then(|v| v.as_f64()),
            cp.array(e).and_then(|v| v.as_f64()),
        ) else {
            continue;
        };
        let dots: Vec<(f64, f64)> = xs.iter().zip(es).map(|(&x, &e)| (x, e)).collect();
        let curve: Vec<(f64, f64)> = dots
            .iter()
            .map(|&(x, _)| (x, 0.5 * modulus * x * x * length))
            .collect();
        let path = report.figure(
            name,
            &format!("Fig. 8 ({label}): the lattice's energy per S0 and the fitted parabola"),
        );
        line_plot(
            &path,
            &Axes {
                title: &format!("{label} energy of the lattice (4.6), per unit S0"),
                x: axis,
                y: Axis {
                    name: "energy / S0",
                    unit: "cm^2",
                },
                equal_aspect: false,
            },
            &[
                Series {
                    label: "lattice energy",
                    points: &dots,
                    style: Style::Markers,
                    colour: None,
                },
                Series {
                    label: "fit (modulus / 2) x^2 L",
                    points: &curve,
                    style: Style::Line,
                    colour: None,
                },
            ],
        )
        .map_err(Error::Output)?;
    }
    Ok(())
}
