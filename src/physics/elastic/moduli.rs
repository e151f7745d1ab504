//! "Measuring" the bending modulus A and the twist modulus C (paper section 5).
//!
//! The straight lattice is twisted by the map (5.1) at twist densities Omega, and bent by the map
//! (5.8)-(5.10) at curvatures kappa; the elastic energy (4.6) of each deformed lattice is fitted
//! by least squares to E = (C / 2) Omega^2 L_f (5.2) and E = (A / 2) kappa^2 L_f (5.11). The
//! samples are symmetric about zero, so terms odd in Omega or kappa (the lattice is chiral) drop
//! out of the fit; the quartic terms show in the residual, which is reported with the range.
//!
//! L_f is the lattice's own length, (N - 1) rises = 277.9 nm for the default N = 589 (the paper
//! gives 278.2 nm, within one rise of it).

use serde::Serialize;

use crate::physics::elastic::{elastic_energy, SpringLaw};
use crate::physics::lattice::Lattice;
use crate::physics::param::{require_positive, ParamError};
use crate::physics::units::nm;

/// The sampling of the two energy curves of Fig. 8.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ModuliParams {
    /// Largest twist density sampled, |Omega| <= this (rad/nm). Default 0.01 rad/nm: a total
    /// twist of 2.8 rad over the filament, below the onset twist of about 6.8 rad
    /// (docs/model.md) and small enough that quartic terms change C by well under 1 %.
    pub twist_max_rad_per_nm: f64,
    /// Largest curvature sampled, |kappa| <= this (1/nm). Default 1e-3 /nm: radius of curvature
    /// 1 um, tip deflection about 39 nm = 1.7 diameters.
    pub curvature_max_per_nm: f64,
    /// Number of samples on each curve, spread evenly over [-max, max]. Default 21.
    pub samples: usize,
}

impl Default for ModuliParams {
    fn default() -> Self {
        ModuliParams {
            twist_max_rad_per_nm: 0.01,
            curvature_max_per_nm: 1e-3,
            samples: 21,
        }
    }
}

/// One least-squares fit of E = (modulus / 2) x^2 L_f through the origin.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnergyFit {
    /// The fitted modulus per unit spring stiffness, modulus / S0 (cm^3).
    pub modulus_per_s0_cm3: f64,
    /// The fitted modulus (dyne cm^2) at the lattice's S0.
    pub modulus_dyne_cm2: f64,
    /// The sampled range of x, [-max, max] (1/cm): twist density (rad/cm) or curvature (1/cm).
    pub range_per_cm: [f64; 2],
    /// Root-mean-square misfit of the samples relative to the largest sampled energy.
    pub relative_rms_residual: f64,
    /// The samples: x (1/cm) and E (erg), the dots of Fig. 8.
    pub samples: Vec<[f64; 2]>,
}

impl EnergyFit {
    /// The fitted parabola's energy at x (erg).
    pub fn energy_at(&self, x: f64, s0: f64, length: f64) -> f64 {
        0.5 * self.modulus_per_s0_cm3 * s0 * x * x * length
    }
}

/// The result of the section-5 measurement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Moduli {
    /// Bending modulus A, from (5.11).
    pub bend: EnergyFit,
    /// Twist modulus C, from (5.2).
    pub twist: EnergyFit,
    /// L_f used in the fits (cm).
    pub length_cm: f64,
    /// Spring stiffness S0 (dyne/cm).
    pub stiffness_dyne_per_cm: f64,
}

/// The twist map (5.1): rotates the point about the z axis by Omega z.
pub fn twist_point(p: [f64; 3], omega: f64) -> [f64; 3] {
    let (s, c) = (omega * p[2]).sin_cos();
    [p[0] * c - p[1] * s, p[0] * s + p[1] * c, p[2]]
}

/// Bends the straight filament (axis = z axis) to curvature `kappa` (1/cm) in the y-z plane,
/// along the centerline alpha(s) = (0, R - R cos(s/R), R sin(s/R)) of (5.3), R = 1/kappa: the
/// point at height z and transverse offset (x, y) goes to alpha(z) + y n(z) + x e_x, with n the
/// principal normal (5.5).
///
/// This form is the identity at kappa = 0, so it serves for initial bends; the moduli use the
/// paper's own map, [`paper_bend_point`].
pub fn bend_point(p: [f64; 3], kappa: f64) -> [f64; 3] {
    let (s, c) = (kappa * p[2]).sin_cos();
    // (1 - cos(kappa z)) / kappa and sin(kappa z) / kappa, with their limits at kappa = 0.
    let (one_minus_cos_over_k, sin_over_k) = if kappa == 0.0 {
        (0.0, p[2])
    } else {
        (2.0 * (0.5 * kappa * p[2]).sin().powi(2) / kappa, s / kappa)
    };
    [p[0], p[1] * c + one_minus_cos_over_k, sin_over_k - p[1] * s]
}

/// The bend map of the paper, (5.8)-(5.10): x' = r sin(beta) = y, y' = r cos(z/R) cos(beta) +
/// R - R cos(z/R), z' = -r sin(z/R) cos(beta) + R sin(z/R). It is [`bend_point`] preceded by the
/// swap of x and y, a reflection: so the paper bends the mirror image of the lattice, which has
/// the energy of the lattice itself bent in the x-z plane instead of the y-z plane.
pub fn paper_bend_point(p: [f64; 3], kappa: f64) -> [f64; 3] {
    bend_point([p[1], p[0], p[2]], kappa)
}

/// Elastic energy (4.6) of the lattice's links (no axis springs: they are not the filament's
/// material) after applying `map` to every point.
fn deformed_energy(lattice: &Lattice, map: impl Fn([f64; 3]) -> [f64; 3]) -> f64 {
    let x: Vec<[f64; 3]> = lattice.positions.iter().map(|&p| map(p)).collect();
    elastic_energy(&SpringLaw::Linear, &lattice.links, &[], &x)
        .expect("the linear law is defined everywhere")
}

/// Least-squares fit of E = (M / 2) x^2 L over `samples`: M = 2 sum(x^2 E) / (L sum(x^4)).
fn fit(samples: Vec<[f64; 2]>, length: f64, s0: f64) -> EnergyFit {
    let sx4: f64 = samples.iter().map(|s| s[0].powi(4)).sum();
    let sx2e: f64 = samples.iter().map(|s| s[0].powi(2) * s[1]).sum();
    let modulus = 2.0 * sx2e / (length * sx4);
    let emax = samples.iter().fold(0.0f64, |a, s| a.max(s[1]));
    let rms = (samples
        .iter()
        .map(|s| (s[1] - 0.5 * modulus * s[0] * s[0] * length).powi(2))
        .sum::<f64>()
        / samples.len() as f64)
        .sqrt();
    let xmax = samples.iter().fold(0.0f64, |a, s| a.max(s[0].abs()));
    EnergyFit {
        modulus_per_s0_cm3: modulus / s0,
        modulus_dyne_cm2: modulus,
        range_per_cm: [-xmax, xmax],
        relative_rms_residual: rms / emax,
        samples,
    }
}

/// Measures A and C of `lattice` by the procedure of section 5.
pub fn measure(lattice: &Lattice, params: &ModuliParams) -> Result<Moduli, ParamError> {
    let twist_max =
        require_positive("twist_max_rad_per_nm", params.twist_max_rad_per_nm)? / nm(1.0);
    let kappa_max =
        require_positive("curvature_max_per_nm", params.curvature_max_per_nm)? / nm(1.0);
    if params.samples < 2 {
        return Err(ParamError::new(
            "samples",
            params.samples,
            "must be at least 2",
        ));
    }
    let grid = |max: f64| {
        (0..params.samples).map(move |i| -max + 2.0 * max * i as f64 / (params.samples - 1) as f64)
    };
    let twist: Vec<[f64; 2]> = grid(twist_max)
        .map(|o| [o, deformed_energy(lattice, |p| twist_point(p, o))])
        .collect();
    let bend: Vec<[f64; 2]> = grid(kappa_max)
        .map(|k| [k, deformed_energy(lattice, |p| paper_bend_point(p, k))])
        .collect();
    let s0 = lattice.params.stiffness_dyne_per_cm;
    let length = lattice.length();
    Ok(Moduli {
        bend: fit(bend, length, s0),
        twist: fit(twist, length, s0),
        length_cm: length,
        stiffness_dyne_per_cm: s0,
    })
}

/// The predictions (6.1)-(6.2) of Wolgemuth, Powers and Goldstein for a filament of bending
/// modulus `a_mod` (dyne cm^2), radius `radius` (cm) and length `length` (cm) in a fluid of
/// viscosity `mu` (poise): omega_c = 0.563 (4/pi) A / (mu (a L)^2) and
/// chi_c = 20.9 (a / L)^2 omega_c, both in rad/s.
pub fn critical_frequencies(a_mod: f64, radius: f64, length: f64, mu: f64) -> (f64, f64) {
    let omega_c = 0.563 * 4.0 / std::f64::consts::PI * a_mod / (mu * (radius * length).powi(2));
    (omega_c, 20.9 * (radius / length).powi(2) * omega_c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::lattice::LatticeParams;

    /// The paper's (5.8)-(5.10), literally, with beta = atan2(y, x) and r = |(x, y)|.
    fn literal_5_8_to_5_10(p: [f64; 3], kappa: f64) -> [f64; 3] {
        let r_curv = 1.0 / kappa;
        let (r, beta) = (p[0].hypot(p[1]), p[1].atan2(p[0]));
        let zr = p[2] / r_curv;
        [
            r * beta.sin(),
            r * zr.cos() * beta.cos() + r_curv - r_curv * zr.cos(),
            -r * zr.sin() * beta.cos() + r_curv * zr.sin(),
        ]
    }

    #[test]
    fn paper_bend_map_is_the_literal_5_8_to_5_10() {
        let lat = Lattice::build(&LatticeParams::default()).unwrap();
        let kappa = 1e4;
        for &p in lat.positions.iter().step_by(37) {
            let ours = paper_bend_point(p, kappa);
            let paper = literal_5_8_to_5_10(p, kappa);
            for c in 0..3 {
                assert!((ours[c] - paper[c]).abs() < 1e-18, "{ours:?} vs {paper:?}");
            }
        }
        // Bending in the y-z or the x-z plane costs nearly the same: the lattice is close to
        // isotropic in bending, as an 11-fold structure should be.
        let e_yz = deformed_energy(&lat, |p| bend_point(p, kappa));
        let e_paper = deformed_energy(&lat, |p| paper_bend_point(p, kappa));
        assert!((e_yz - e_paper).abs() < 0.01 * e_yz, "{e_yz} vs {e_paper}");
    }

    #[test]
    fn maps_are_identities_at_zero_and_keep_the_radius() {
        let p = [1e-6, -5e-7, 2e-5];
        assert_eq!(bend_point(p, 0.0), p);
        assert_eq!(twist_point(p, 0.0), p);
        let q = twist_point(p, 1e5);
        assert!((q[0].hypot(q[1]) - p[0].hypot(p[1])).abs() < 1e-20);
        // The bent centerline keeps arclength: the axis point at height z lies at arclength z.
        let k = 1e4;
        let a = bend_point([0.0, 0.0, 2e-5], k);
        assert!(((a[1] - 1.0 / k).hypot(a[2]) - 1.0 / k).abs() < 1e-15);
    }

    #[test]
    fn moduli_match_the_paper() {
        let lat = Lattice::build(&LatticeParams::default()).unwrap();
        let m = measure(&lat, &ModuliParams::default()).unwrap();
        let a = m.bend.modulus_per_s0_cm3;
        let c = m.twist.modulus_per_s0_cm3;
        assert!((a / 6.1278e-18 - 1.0).abs() < 0.01, "A / S0 = {a:e}");
        assert!((c / 3.9753e-18 - 1.0).abs() < 0.02, "C / S0 = {c:e}");
        assert!(m.bend.relative_rms_residual < 0.01 && m.twist.relative_rms_residual < 0.01);
    }

    #[test]
    fn critical_frequency_reproduces_the_papers_6_3_with_the_free_length() {
        let (w, chi) = critical_frequencies(6.1278e-22, 1.15e-6, 2.314e-5, 0.01);
        assert!((w - 62.0299).abs() < 0.01, "{w}");
        assert!((chi - 3.2020).abs() < 0.001, "{chi}");
        let (w_full, _) = critical_frequencies(6.1278e-22, 1.15e-6, 2.782e-5, 0.01);
        assert!((w_full - 42.9).abs() < 0.1, "{w_full}");
    }
}
