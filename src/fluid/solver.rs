//! The fluid step (4.11)-(4.12) by FFT.
//!
//! In Fourier space, with wavenumber index k (each component in 0..m, k and k - m the same
//! mode), the operators of (4.11)-(4.12) are diagonal:
//! - D0_alpha has the symbol i s_alpha with s_alpha = sin(2 pi k_alpha / m) / h (1/cm);
//! - the Laplacian sum_alpha D_alpha^+ D_alpha^- has the symbol -l with
//!   l = sum_alpha 4 sin^2(pi k_alpha / m) / h^2 (1/cm^2).
//!
//! (4.11) becomes a u^ + i s p^ = w^ with a = rho / dt + mu l and
//! w = rho u^n / dt - rho sum_alpha u_alpha^n D_alpha^± u^n + f^n, and (4.12) becomes
//! s . u^ = 0. Eliminating p^ projects w^ onto the plane orthogonal to s:
//! u^ = (w^ - s (s . w^) / |s|^2) / a. Where |s| = 0 but k != 0 (every component of k is 0 or
//! m/2) D0 annihilates the mode, no projection is needed and u^ = w^ / a.
//!
//! The mean (k = 0) mode has a = rho / dt without viscous damping, and a net force on the fluid
//! (the motor's axis springs pull on the filament) would accelerate the whole periodic box. The
//! mean velocity is therefore held at zero: u^(0) = 0, which is equivalent to a uniform pressure
//! gradient that balances the net force.

use rustfft::num_complex::Complex;

use super::difference::upwind_advection;
use super::fft::Fft3;
use crate::error::{require_positive, ParamError};
use crate::ib::Grid;

/// Physical and numerical parameters of the fluid step, CGS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidParams {
    /// Viscosity mu (poise = g / (cm s)).
    pub mu: f64,
    /// Density rho (g/cm^3); used only with `inertia`.
    pub rho: f64,
    /// Time step dt (s); used only with `inertia`.
    pub dt: f64,
    /// Keep the time derivative rho (u^{n+1} - u^n) / dt of (4.11). Without it each step is the
    /// steady Stokes problem mu l u^ = f^ projected (the paper's effective regime, Re ~ 5e-9),
    /// and no velocity history is kept.
    pub inertia: bool,
    /// Keep the upwind advection term of (4.11); requires `inertia`.
    pub advection: bool,
}

/// The FFT solver of (4.11)-(4.12) on one grid, with its plans and all scratch: a
/// [`FluidSolver::solve`] allocates nothing.
#[derive(Debug)]
pub struct FluidSolver {
    grid: Grid,
    params: FluidParams,
    fft: Fft3,
    /// s(k) = sin(2 pi k / m) / h for k in 0..m, exactly odd in k and exactly 0 at k = 0, m/2.
    sine: Vec<f64>,
    /// 4 sin^2(pi k / m) / h^2 for k in 0..m, exactly even in k.
    laplacian: Vec<f64>,
    /// The three components of w^ and then u^, in the layout of [`Fft3`].
    spectrum: [Vec<Complex<f64>>; 3],
    /// The right-hand side w in real space (inertia only; empty otherwise).
    rhs: [Vec<f64>; 3],
}

impl FluidSolver {
    /// A solver for `grid` with `params`. mu must be > 0; with inertia, rho and dt must be > 0;
    /// advection requires inertia.
    pub fn new(grid: Grid, params: FluidParams) -> Result<FluidSolver, ParamError> {
        require_positive("viscosity_poise", params.mu)?;
        if params.inertia {
            require_positive("density_g_per_cm3", params.rho)?;
            require_positive("dt_s", params.dt)?;
        } else if params.advection {
            return Err(ParamError::new(
                "advection",
                params.advection,
                "requires inertia = true (the advection term is rho u . grad u)",
            ));
        }
        let m = grid.m;
        let tau = 2.0 * std::f64::consts::PI;
        let signed = |k: usize| k as f64 - if 2 * k > m { m as f64 } else { 0.0 };
        let sine = (0..m)
            .map(|k| {
                if k == 0 || 2 * k == m {
                    0.0
                } else {
                    (tau * signed(k) / m as f64).sin() / grid.h
                }
            })
            .collect();
        let laplacian = (0..m)
            .map(|k| {
                let half = (0.5 * tau * signed(k) / m as f64).sin();
                4.0 * half * half / (grid.h * grid.h)
            })
            .collect();
        let fft = Fft3::new(m);
        let spectrum = std::array::from_fn(|_| vec![Complex::default(); fft.spectrum_len()]);
        let rhs = std::array::from_fn(|_| {
            if params.inertia {
                vec![0.0; grid.len()]
            } else {
                Vec::new()
            }
        });
        Ok(FluidSolver {
            grid,
            params,
            fft,
            sine,
            laplacian,
            spectrum,
            rhs,
        })
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The parameters.
    pub fn params(&self) -> &FluidParams {
        &self.params
    }

    /// One fluid step (4.11)-(4.12): from the force density `force` f^n (dyne/cm^3) and, with
    /// inertia, the velocity u^n (cm/s) held in `velocity` on entry, writes u^{n+1} (cm/s,
    /// discretely divergence free, zero mean) into `velocity`. Without inertia the entry value
    /// of `velocity` is ignored. All fields are one `Vec` of length m^3 per component.
    pub fn solve(&mut self, force: &[Vec<f64>; 3], velocity: &mut [Vec<f64>; 3]) {
        for component in force.iter().chain(velocity.iter()) {
            assert_eq!(component.len(), self.grid.len(), "field is not m^3");
        }
        let source = if self.params.inertia {
            self.inertial_rhs(force, velocity);
            &self.rhs
        } else {
            force
        };
        for (field, spectrum) in source.iter().zip(self.spectrum.iter_mut()) {
            self.fft.forward(field, spectrum);
        }
        self.project_and_invert();
        for (spectrum, field) in self.spectrum.iter_mut().zip(velocity.iter_mut()) {
            self.fft.inverse(spectrum, field);
        }
    }

    /// w = rho u^n / dt - rho (upwind advection of u^n, if on) + f^n into `self.rhs`.
    fn inertial_rhs(&mut self, force: &[Vec<f64>; 3], velocity: &[Vec<f64>; 3]) {
        let FluidParams { rho, dt, .. } = self.params;
        if self.params.advection {
            upwind_advection(&self.grid, velocity, &mut self.rhs);
        } else {
            for component in self.rhs.iter_mut() {
                component.fill(0.0);
            }
        }
        for ((w, u), f) in self.rhs.iter_mut().zip(velocity).zip(force) {
            for ((w, &u), &f) in w.iter_mut().zip(u).zip(f) {
                *w = rho / dt * u - rho * *w + f;
            }
        }
    }

    /// Replaces w^ in `self.spectrum` by u^ = (w^ - s (s . w^) / |s|^2) / a, divided by m^3 for
    /// the unnormalised inverse FFT; u^(0) = 0.
    fn project_and_invert(&mut self) {
        let m = self.grid.m;
        let nz = m / 2 + 1;
        let FluidParams { mu, rho, dt, .. } = self.params;
        let a0 = if self.params.inertia { rho / dt } else { 0.0 };
        let normalisation = 1.0 / (m * m * m) as f64;
        let [wx, wy, wz] = &mut self.spectrum;
        let mut p = 0;
        for kz in 0..nz {
            for ky in 0..m {
                for kx in 0..m {
                    let s = [self.sine[kx], self.sine[ky], self.sine[kz]];
                    let l = self.laplacian[kx] + self.laplacian[ky] + self.laplacian[kz];
                    let w = [wx[p], wy[p], wz[p]];
                    let u = if p == 0 {
                        [Complex::default(); 3]
                    } else {
                        let scale = normalisation / (a0 + mu * l);
                        let s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
                        if s2 > 0.0 {
                            let sw = (w[0] * s[0] + w[1] * s[1] + w[2] * s[2]) / s2;
                            std::array::from_fn(|c| (w[c] - sw * s[c]) * scale)
                        } else {
                            w.map(|wc| wc * scale)
                        }
                    };
                    [wx[p], wy[p], wz[p]] = u;
                    p += 1;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_are_checked() {
        let grid = Grid::new(8, 8e-7).unwrap();
        let ok = FluidParams {
            mu: 0.01,
            rho: 1.0,
            dt: 5e-6,
            inertia: true,
            advection: true,
        };
        assert!(FluidSolver::new(grid, ok).is_ok());
        let bad = [
            FluidParams { mu: 0.0, ..ok },
            FluidParams { rho: -1.0, ..ok },
            FluidParams { dt: f64::NAN, ..ok },
            FluidParams {
                inertia: false,
                ..ok
            },
        ];
        for params in bad {
            assert!(FluidSolver::new(grid, params).is_err(), "{params:?}");
        }
        // Without inertia, rho and dt are not used and not checked.
        let stokes = FluidParams {
            rho: 0.0,
            dt: 0.0,
            inertia: false,
            advection: false,
            ..ok
        };
        assert!(FluidSolver::new(grid, stokes).is_ok());
    }
}
