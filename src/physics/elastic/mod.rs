//! Elasticity of the lattice: the spring laws, the elastic energy (4.6) and the elastic force
//! F_e = -dE/dX of (2.1), (4.4)-(4.5).
//!
//! Each link l joins points k1 and k2 with stretch x = |X_k1 - X_k2| - L0(l) and tension T(x)
//! (dyne); its energy is the integral of T from 0 to x, and its force on k1 is
//! F_k1 = -T(x) (X_k1 - X_k2) / |X_k1 - X_k2|, with F_k2 = -F_k1.

pub mod moduli;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::physics::lattice::{AxisSpring, Link};
use crate::physics::param::{require_positive, ParamError};

/// The length-tension relation of every lattice spring.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "law", rename_all = "lowercase", deny_unknown_fields)]
pub enum SpringLaw {
    /// The linear (Hookean) law of (4.6): T = S0 x, E = S0 x^2 / 2.
    Linear,
    /// The tan law (6.5): T = S0 (lambda / pi) tan(pi x / lambda),
    /// E = -S0 (lambda / pi)^2 ln cos(pi x / lambda). Stiffer than linear in both extension and
    /// compression; defined only for |x| < lambda / 2.
    Tan {
        /// lambda (nm).
        lambda_nm: f64,
    },
    /// The exp law (6.6): T = S0 lambda (exp(x / lambda) - 1),
    /// E = S0 lambda^2 (exp(x / lambda) - 1 - x / lambda). Stiffer in extension, softer in
    /// compression.
    Exp {
        /// lambda (nm).
        lambda_nm: f64,
    },
}

/// A spring evaluated outside the domain of its law.
#[derive(Debug, Clone, PartialEq, Error)]
#[error(
    "link {link} (points {k1}-{k2}) is stretched by {stretch_nm:.4} nm, outside the tan law's domain |L - L0| < lambda/2 = {limit_nm:.4} nm; use a smaller dt, a larger lambda_nm, or the exp law"
)]
pub struct SpringError {
    /// Index of the link in the link table.
    pub link: usize,
    /// Its first point.
    pub k1: u32,
    /// Its second point.
    pub k2: u32,
    /// Its stretch L - L0 (nm).
    pub stretch_nm: f64,
    /// The law's limit lambda / 2 (nm).
    pub limit_nm: f64,
}

impl SpringLaw {
    /// Checks the law's parameter.
    pub fn validate(&self) -> Result<(), ParamError> {
        match *self {
            SpringLaw::Linear => Ok(()),
            SpringLaw::Tan { lambda_nm } | SpringLaw::Exp { lambda_nm } => {
                require_positive("lambda_nm", lambda_nm).map(|_| ())
            }
        }
    }

    /// lambda in cm, or infinity for the linear law.
    fn lambda_cm(&self) -> f64 {
        match *self {
            SpringLaw::Linear => f64::INFINITY,
            SpringLaw::Tan { lambda_nm } | SpringLaw::Exp { lambda_nm } => {
                crate::physics::units::nm(lambda_nm)
            }
        }
    }

    /// Tension T(x) (dyne) and energy E(x) (erg) of a spring of stiffness `s0` (dyne/cm) at stretch
    /// `x` (cm); `None` outside the law's domain (the tan law at |x| >= lambda / 2).
    #[inline]
    pub fn tension_energy(&self, s0: f64, x: f64) -> Option<(f64, f64)> {
        match *self {
            SpringLaw::Linear => Some((s0 * x, 0.5 * s0 * x * x)),
            SpringLaw::Tan { .. } => {
                if self.outside_domain(x) {
                    return None;
                }
                let lam = self.lambda_cm();
                let arg = std::f64::consts::PI * x / lam;
                let c = lam / std::f64::consts::PI;
                Some((s0 * c * arg.tan(), -s0 * c * c * arg.cos().ln()))
            }
            SpringLaw::Exp { .. } => {
                let lam = self.lambda_cm();
                let em1 = (x / lam).exp_m1();
                Some((s0 * lam * em1, s0 * lam * lam * (em1 - x / lam)))
            }
        }
    }

    /// The spring's tangent stiffness dT/dx (dyne/cm) at stretch x, for the stability estimate;
    /// infinite outside the domain.
    pub fn tangent_stiffness(&self, s0: f64, x: f64) -> f64 {
        match *self {
            SpringLaw::Linear => s0,
            SpringLaw::Tan { .. } => {
                if self.outside_domain(x) {
                    f64::INFINITY
                } else {
                    s0 / (std::f64::consts::PI * x / self.lambda_cm()).cos().powi(2)
                }
            }
            SpringLaw::Exp { .. } => s0 * (x / self.lambda_cm()).exp(),
        }
    }

    /// Whether stretch `x` (cm) lies outside the law's domain: for the tan law (6.5)
    /// |pi x / lambda| >= pi / 2, i.e. |x| >= lambda / 2; the other laws are defined everywhere.
    #[inline]
    fn outside_domain(&self, x: f64) -> bool {
        match *self {
            SpringLaw::Tan { .. } => {
                (std::f64::consts::PI * x / self.lambda_cm()).abs() >= std::f64::consts::FRAC_PI_2
            }
            SpringLaw::Linear | SpringLaw::Exp { .. } => false,
        }
    }

    /// Half the width of the domain in nm (lambda / 2 for tan, infinite otherwise).
    fn limit_nm(&self) -> f64 {
        match *self {
            SpringLaw::Tan { lambda_nm } => lambda_nm / 2.0,
            _ => f64::INFINITY,
        }
    }
}

/// Adds the force of one spring between `a` and `b` to `fa` and `fb`; returns (energy, stretch)
/// or `None` outside the law's domain.
#[inline]
fn spring_force(
    law: &SpringLaw,
    s0: f64,
    rest: f64,
    a: [f64; 3],
    b: [f64; 3],
) -> Option<(f64, [f64; 3])> {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let (t, e) = law.tension_energy(s0, len - rest)?;
    let s = -t / len;
    Some((e, [s * d[0], s * d[1], s * d[2]]))
}

/// The elastic energy (4.6) of the link table at `positions` (erg), and the force on every point
/// added into `forces` (dyne). Axis springs ([`AxisSpring`]) are always linear: they hold the
/// motor on its axis and are not part of the filament's material.
pub fn add_elastic_forces(
    law: &SpringLaw,
    links: &[Link],
    axis_springs: &[AxisSpring],
    positions: &[[f64; 3]],
    forces: &mut [[f64; 3]],
) -> Result<f64, SpringError> {
    let mut energy = 0.0;
    for (i, l) in links.iter().enumerate() {
        let (k1, k2) = (l.k1 as usize, l.k2 as usize);
        let Some((e, f)) = spring_force(
            law,
            l.stiffness,
            l.rest_length,
            positions[k1],
            positions[k2],
        ) else {
            return Err(domain_error(law, i, l, positions));
        };
        energy += e;
        for c in 0..3 {
            forces[k1][c] += f[c];
            forces[k2][c] -= f[c];
        }
    }
    for a in axis_springs {
        let k = a.point as usize;
        let (e, f) = spring_force(
            &SpringLaw::Linear,
            a.stiffness,
            a.rest_length,
            positions[k],
            a.anchor,
        )
        .expect("the linear law is defined everywhere");
        energy += e;
        for c in 0..3 {
            forces[k][c] += f[c];
        }
    }
    Ok(energy)
}

/// The error for link `i` (`link`) at `positions`, outside the domain of `law`.
fn domain_error(law: &SpringLaw, i: usize, link: &Link, positions: &[[f64; 3]]) -> SpringError {
    let (k1, k2) = (link.k1 as usize, link.k2 as usize);
    let stretch =
        crate::physics::lattice::distance(positions[k1], positions[k2]) - link.rest_length;
    SpringError {
        link: i,
        k1: link.k1,
        k2: link.k2,
        stretch_nm: crate::physics::units::to_nm(stretch),
        limit_nm: law.limit_nm(),
    }
}

/// Checks that every link at `positions` lies in the domain of `law` (the tan law (6.5):
/// |L - L0| < lambda / 2; the other laws everywhere), the first link outside it being the
/// error that [`add_elastic_forces`] would give. Computes lengths only: no tension, energy or
/// force.
pub fn check_domain(
    law: &SpringLaw,
    links: &[Link],
    positions: &[[f64; 3]],
) -> Result<(), SpringError> {
    let SpringLaw::Tan { .. } = law else {
        return Ok(());
    };
    for (i, l) in links.iter().enumerate() {
        let (k1, k2) = (l.k1 as usize, l.k2 as usize);
        let stretch =
            crate::physics::lattice::distance(positions[k1], positions[k2]) - l.rest_length;
        if law.outside_domain(stretch) {
            return Err(domain_error(law, i, l, positions));
        }
    }
    Ok(())
}

/// The Hessian K = d^2 E / dX^2 of the springs at `positions`, applied to the displacement `v`
/// (cm), added into `out` (dyne): for each link with unit vector e, length L, stretch x and
/// tension T, K_l = T'(x) e e^T + (T / L) (I - e e^T) acts on v_k1 - v_k2. The linearised elastic
/// force is -K v; the stability estimate uses it ([`crate::physics::stability`]).
pub fn add_hessian_product(
    law: &SpringLaw,
    links: &[Link],
    axis_springs: &[AxisSpring],
    positions: &[[f64; 3]],
    v: &[[f64; 3]],
    out: &mut [[f64; 3]],
) {
    let product = |law: &SpringLaw, s0: f64, rest: f64, a: [f64; 3], b: [f64; 3], dv: [f64; 3]| {
        let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let e = d.map(|c| c / len);
        let x = len - rest;
        let tension = law.tension_energy(s0, x).map_or(f64::INFINITY, |(t, _)| t);
        let (k_axial, k_lateral) = (law.tangent_stiffness(s0, x), tension / len);
        let ev = e[0] * dv[0] + e[1] * dv[1] + e[2] * dv[2];
        std::array::from_fn::<f64, 3, _>(|c| k_axial * ev * e[c] + k_lateral * (dv[c] - ev * e[c]))
    };
    for l in links {
        let (k1, k2) = (l.k1 as usize, l.k2 as usize);
        let dv = [
            v[k1][0] - v[k2][0],
            v[k1][1] - v[k2][1],
            v[k1][2] - v[k2][2],
        ];
        let kv = product(
            law,
            l.stiffness,
            l.rest_length,
            positions[k1],
            positions[k2],
            dv,
        );
        for c in 0..3 {
            out[k1][c] += kv[c];
            out[k2][c] -= kv[c];
        }
    }
    for a in axis_springs {
        let k = a.point as usize;
        let kv = product(
            &SpringLaw::Linear,
            a.stiffness,
            a.rest_length,
            positions[k],
            a.anchor,
            v[k],
        );
        for c in 0..3 {
            out[k][c] += kv[c];
        }
    }
}

/// The elastic energy (4.6) alone (erg), without forces.
pub fn elastic_energy(
    law: &SpringLaw,
    links: &[Link],
    axis_springs: &[AxisSpring],
    positions: &[[f64; 3]],
) -> Result<f64, SpringError> {
    let mut forces = vec![[0.0; 3]; positions.len()];
    add_elastic_forces(law, links, axis_springs, positions, &mut forces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::lattice::{Lattice, LatticeParams};

    fn laws() -> [SpringLaw; 3] {
        [
            SpringLaw::Linear,
            SpringLaw::Tan { lambda_nm: 1.0 },
            SpringLaw::Exp { lambda_nm: 0.5 },
        ]
    }

    /// A small lattice, deformed by a deterministic pseudo-random displacement of size `amp` (cm).
    fn deformed(seed: u64, amp: f64) -> (Lattice, Vec<[f64; 3]>) {
        let lat = Lattice::build(&LatticeParams {
            subunits_per_layer: 40,
            motor_subunits: 12,
            ..Default::default()
        })
        .unwrap();
        let mut state = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let x = lat
            .positions
            .iter()
            .map(|p| [p[0] + amp * rnd(), p[1] + amp * rnd(), p[2] + amp * rnd()])
            .collect();
        (lat, x)
    }

    #[test]
    fn force_is_minus_the_gradient_of_energy() {
        for law in laws() {
            let (lat, x) = deformed(7, 1e-8);
            let mut f = vec![[0.0; 3]; x.len()];
            add_elastic_forces(&law, &lat.links, &lat.axis_springs, &x, &mut f).unwrap();
            let h = 1e-12;
            for k in [0usize, 17, 45, 79] {
                for c in 0..3 {
                    let mut xp = x.clone();
                    let mut xm = x.clone();
                    xp[k][c] += h;
                    xm[k][c] -= h;
                    let ep = elastic_energy(&law, &lat.links, &lat.axis_springs, &xp).unwrap();
                    let em = elastic_energy(&law, &lat.links, &lat.axis_springs, &xm).unwrap();
                    let fd = -(ep - em) / (2.0 * h);
                    assert!(
                        (fd - f[k][c]).abs() <= 1e-5 * f[k][c].abs().max(1e-14),
                        "{law:?} k={k} c={c}: {fd} vs {}",
                        f[k][c]
                    );
                }
            }
        }
    }

    #[test]
    fn hessian_product_is_the_derivative_of_the_force() {
        for law in laws() {
            let (lat, x) = deformed(11, 1e-8);
            let (_, dir) = deformed(12, 1.0);
            let v: Vec<[f64; 3]> = dir
                .iter()
                .zip(&lat.positions)
                .map(|(d, p)| [d[0] - p[0], d[1] - p[1], d[2] - p[2]])
                .collect();
            let mut kv = vec![[0.0; 3]; x.len()];
            add_hessian_product(&law, &lat.links, &lat.axis_springs, &x, &v, &mut kv);
            let eps = 1e-13;
            let force_at = |s: f64| {
                let y: Vec<[f64; 3]> = x
                    .iter()
                    .zip(&v)
                    .map(|(p, d)| [p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]])
                    .collect();
                let mut f = vec![[0.0; 3]; y.len()];
                add_elastic_forces(&law, &lat.links, &lat.axis_springs, &y, &mut f).unwrap();
                f
            };
            let (fp, fm) = (force_at(eps), force_at(-eps));
            let scale = kv.iter().flatten().fold(0.0f64, |a, c| a.max(c.abs()));
            for k in 0..x.len() {
                for c in 0..3 {
                    let fd = -(fp[k][c] - fm[k][c]) / (2.0 * eps);
                    assert!(
                        (fd - kv[k][c]).abs() < 1e-4 * scale,
                        "{law:?} k={k}: {fd} vs {}",
                        kv[k][c]
                    );
                }
            }
        }
    }

    #[test]
    fn internal_springs_exert_no_net_force_or_torque() {
        for law in laws() {
            for seed in 0..5 {
                let (lat, x) = deformed(seed, 1e-8);
                let mut f = vec![[0.0; 3]; x.len()];
                add_elastic_forces(&law, &lat.links, &[], &x, &mut f).unwrap();
                let scale: f64 = f.iter().map(|v| v[0].abs() + v[1].abs() + v[2].abs()).sum();
                let net: [f64; 3] = std::array::from_fn(|c| f.iter().map(|v| v[c]).sum());
                let torque: [f64; 3] = std::array::from_fn(|c| {
                    let (a, b) = ((c + 1) % 3, (c + 2) % 3);
                    x.iter()
                        .zip(&f)
                        .map(|(p, v)| p[a] * v[b] - p[b] * v[a])
                        .sum()
                });
                let size = 3e-5;
                for c in 0..3 {
                    assert!(net[c].abs() < 1e-12 * scale, "{law:?} net force {net:?}");
                    assert!(
                        torque[c].abs() < 1e-12 * scale * size,
                        "{law:?} net torque {torque:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn energy_and_force_are_invariant_under_translation_and_rotation() {
        for law in laws() {
            let (lat, x) = deformed(3, 1e-8);
            let mut f = vec![[0.0; 3]; x.len()];
            let e = add_elastic_forces(&law, &lat.links, &[], &x, &mut f).unwrap();
            let (c, s) = (0.3f64.cos(), 0.3f64.sin());
            let rot = |p: [f64; 3]| [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
            let shift = [1e-5, -2e-5, 3e-6];
            let y: Vec<[f64; 3]> = x
                .iter()
                .map(|&p| {
                    let r = rot(p);
                    [r[0] + shift[0], r[1] + shift[1], r[2] + shift[2]]
                })
                .collect();
            let mut g = vec![[0.0; 3]; y.len()];
            let e2 = add_elastic_forces(&law, &lat.links, &[], &y, &mut g).unwrap();
            assert!((e - e2).abs() <= 1e-9 * e, "{law:?}: {e} vs {e2}");
            let fmax = f.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
            for (fk, gk) in f.iter().zip(&g) {
                let rf = rot(*fk);
                for i in 0..3 {
                    assert!((rf[i] - gk[i]).abs() <= 1e-8 * fmax);
                }
            }
        }
    }

    #[test]
    fn nonlinear_laws_have_the_resting_stiffness_s0() {
        for law in laws() {
            let x = 1e-12;
            let (t, _) = law.tension_energy(2.0, x).unwrap();
            assert!((t / x - 2.0).abs() < 1e-3, "{law:?}");
            assert!((law.tangent_stiffness(2.0, 0.0) - 2.0).abs() < 1e-12);
        }
        let x = crate::physics::units::nm(0.3);
        let lin = SpringLaw::Linear.tension_energy(1.0, x).unwrap().0;
        let tan = SpringLaw::Tan { lambda_nm: 1.0 }
            .tension_energy(1.0, x)
            .unwrap()
            .0;
        let exp_ext = SpringLaw::Exp { lambda_nm: 1.0 }
            .tension_energy(1.0, x)
            .unwrap()
            .0;
        let exp_cmp = SpringLaw::Exp { lambda_nm: 1.0 }
            .tension_energy(1.0, -x)
            .unwrap()
            .0;
        assert!(
            tan > lin && exp_ext > lin && exp_cmp.abs() < lin,
            "tan stiffer, exp stiffer in extension, softer in compression"
        );
    }

    #[test]
    fn tan_law_past_half_lambda_is_an_error_naming_the_link() {
        let lat = Lattice::build(&LatticeParams {
            subunits_per_layer: 40,
            motor_subunits: 12,
            ..Default::default()
        })
        .unwrap();
        let mut x = lat.positions.clone();
        let law = SpringLaw::Tan { lambda_nm: 0.2 };
        x[5][2] += crate::physics::units::nm(0.15);
        let mut f = vec![[0.0; 3]; x.len()];
        let err = add_elastic_forces(&law, &lat.links, &lat.axis_springs, &x, &mut f).unwrap_err();
        assert!(err.k1 == 5 || err.k2 == 5);
        assert!(err.stretch_nm.abs() >= 0.1 && err.limit_nm == 0.1);
        let msg = err.to_string();
        assert!(
            msg.contains(&format!("link {}", err.link)) && msg.contains("lambda"),
            "{msg}"
        );
        assert!(f.iter().flatten().all(|v| v.is_finite()));
        // The domain check alone finds the same link, and passes the rest state and the laws
        // defined everywhere.
        assert_eq!(check_domain(&law, &lat.links, &x), Err(err));
        assert_eq!(check_domain(&law, &lat.links, &lat.positions), Ok(()));
        for everywhere in [SpringLaw::Linear, SpringLaw::Exp { lambda_nm: 0.2 }] {
            assert_eq!(check_domain(&everywhere, &lat.links, &x), Ok(()));
        }
    }

    #[test]
    fn bad_lambda_is_refused() {
        assert_eq!(
            SpringLaw::Tan { lambda_nm: 0.0 }
                .validate()
                .unwrap_err()
                .name,
            "lambda_nm"
        );
        assert_eq!(
            SpringLaw::Exp {
                lambda_nm: f64::INFINITY
            }
            .validate()
            .unwrap_err()
            .name,
            "lambda_nm"
        );
    }
}
