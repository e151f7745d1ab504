//! The time integrators of the IB step, and the implicit treatment of the motor's axis springs.
//!
//! At the paper's Reynolds number a step is forward Euler on dX/dt = f(X) = M F(X) (M = J L^-1 S
//! the IB mobility), stable while dt < 2 / lambda_max(M K) ([`crate::physics::stability`]). In the paper's
//! scene the fastest mode is the collective motion of the inner motor points on their stiff
//! axis springs (10 S0): it caps dt at 1.3e-5 s, while the lattice alone allows 1.5e-4 s.
//!
//! The other integrators are Rosenbrock methods with the approximate Jacobian W = -M K_t of the
//! axis springs alone (K_t their Hessian): each stage solves, for the stage velocity k (cm/s)
//! from an explicit velocity r (the interpolated U of a fluid solve with every force),
//!
//! ```text
//! (I + h M K_t) k = r,      h = gamma dt,
//! ```
//!
//! a 3 |T| system coupled through the fluid on the tethered points T (a point-local fix would
//! miss that coupling). An axis spring of stiffness k_j at its rest length (as built) has the
//! Hessian k_j e_j e_j^T, e_j the unit radial vector, so K_t = B D B^T with B the |T| radial
//! columns and D = diag(k_j). The Woodbury identity gives k from a |T| x |T| system, with P
//! every lattice point:
//!
//! ```text
//! S = D^-1 + h B^T M_TT B,      k_P = r_P - h M_PT B S^-1 B^T r_T.
//! ```
//!
//! - `implicit-tethers`, the linearly implicit Euler step (h = dt): X^{n+1} = X^n + dt k with
//!   (I + dt M K_t) k = U(X^n). First order.
//! - `ros2`, the two-stage Rosenbrock-W method ROS2 (Verwer, Spee, Blom and Hundsdorfer, SIAM
//!   J. Sci. Comput. 20, 1999, eq. 2.1; h = [`ROS2_GAMMA`] dt):
//!   (I + h M K_t) k1 = U(X^n), (I + h M K_t) k2 = U(X^n + dt k1) - 2 k1,
//!   X^{n+1} = X^n + dt (3/2 k1 + 1/2 k2). It is second order for any W, so the approximations
//!   in W below cost stability margin, not order, as long as the stiffness is in W: the rows
//!   of W span every lattice point, since the far points feel the stiff tethers through the
//!   fluid, while the fluid markers, which W leaves out, show a reduced order.
//!   On the lattice's own links (which W leaves out) it is Heun's method: forward Euler's
//!   real-axis limit, and for a rotation at angle theta per step a growth 1 + theta^4/8 per
//!   step instead of forward Euler's 1 + theta^2/2, the spiral-out that makes the
//!   first-order drift of the filament at large dt.
//!
//! M_PT B is measured by |T| Stokes solves of a unit radial force at each tethered point, and
//! S is inverted, at the straight lattice first (the reference). The motor part turns about its
//! axis while its points stay on their tethers, so a stage rotates each turning point's r and
//! correction into and out of the reference by that point's own turn about the axis at X^n (the
//! turning points: the motor part and the points within [`NEAR_RADIUS_H`] mesh widths of a
//! tethered point), and every other point's by the tethered points' mean turn:
//! M(R X) = R M(X) R^T up to the grid's anisotropy. The filament's twist changes M from the
//! reference's too; like the anisotropy, that perturbs W only (the forces are exact), which
//! costs ROS2 neither order nor, at the tethers' stiffness, stability. Its bend does cost
//! stability as it grows (a run from the straight lattice's W was stopped by the guard at a
//! bend of 61 degrees), so W is measured anew at X^n when a point has moved more than
//! [`REMEASURE_DRIFT_H`] mesh widths from the reference in its distance from the axis and its
//! height, which turns and twists leave as they are ([`TetherSolve::drift`]). The reference is
//! part of the state a checkpoint saves, so a resumed run repeats the same W.
//!
//! The largest stable dt of both is the lattice's own, 2 / lambda_max(M K_links) (the stability
//! estimate leaves the axis springs out for them). `implicit-tethers` uses the Stokes mobility
//! also with inertia: its memory rho h^2 / (mu dt) is below 1e-5 at the paper's dt and smaller
//! at larger ones; `ros2` needs a steady Stokes scene. The guide: docs/integrators.md.

use serde::{Deserialize, Serialize};

use crate::physics::fluid::{FluidParams, FluidSolver, Precision};
use crate::physics::ib::{Footprint, Grid, Stencils};
use crate::physics::lattice::AxisSpring;
use crate::physics::param::ParamError;

/// The time integrator of a run: a scene field, `integrator = "explicit"` (the default, the
/// paper's scheme bit for bit, left out of the scene's JSON so existing keys stay valid),
/// `"implicit-tethers"` or `"ros2"`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
pub enum Integrator {
    /// Forward Euler on every force (the paper's section 4): stable below about 1.3e-5 s in the
    /// paper's scene, set by the axis springs.
    #[default]
    #[serde(rename = "explicit")]
    Explicit,
    /// The axis springs linearly implicit (one Rosenbrock stage through the fluid), the lattice
    /// and the motor forward Euler: first order, stable up to the lattice's own limit, about
    /// 1.5e-4 s in the paper's scene.
    #[serde(rename = "implicit-tethers")]
    ImplicitTethers,
    /// The two-stage Rosenbrock-W method ROS2 with the axis springs in W: second order, two
    /// Stokes solves a step, stable up to the lattice's own limit. Steady Stokes scenes only.
    #[serde(rename = "ros2")]
    Ros2,
}

impl Integrator {
    /// Every integrator, in the order `--help` lists them.
    pub const ALL: [Integrator; 3] = [
        Integrator::Explicit,
        Integrator::ImplicitTethers,
        Integrator::Ros2,
    ];

    /// The name in a scene file and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Integrator::Explicit => "explicit",
            Integrator::ImplicitTethers => "implicit-tethers",
            Integrator::Ros2 => "ros2",
        }
    }

    /// The integrator called `name`; the error lists the names.
    pub fn from_name(name: &str) -> Result<Integrator, ParamError> {
        Integrator::ALL
            .into_iter()
            .find(|i| i.name() == name)
            .ok_or_else(|| {
                ParamError::new(
                    "integrator",
                    name,
                    "must be \"explicit\", \"implicit-tethers\" or \"ros2\"",
                )
            })
    }

    /// The revision of this integrator's numerics, in the keys of its runs: bumped when its
    /// results change, so that a store does not reuse runs of an earlier revision. `None` for
    /// the explicit scheme, whose keys carry none and follow the solver version alone.
    pub fn revision(&self) -> Option<u32> {
        match self {
            Integrator::Explicit => None,
            Integrator::ImplicitTethers | Integrator::Ros2 => Some(3),
        }
    }

    /// True for the default, which scene JSON leaves out.
    pub fn is_explicit(&self) -> bool {
        *self == Integrator::Explicit
    }

    /// True if the axis springs are integrated implicitly, so the stability estimate leaves
    /// them out.
    pub fn tethers_implicit(&self) -> bool {
        *self != Integrator::Explicit
    }

    /// The dt (s) of the paper's scene that `whirl bench` times this integrator at: the
    /// paper's 5e-6 s for the explicit scheme, and for the implicit ones a fraction of the
    /// lattice's stability limit there (1.509e-4 s): two thirds for implicit-tethers, five
    /// sixths for ROS2, whose Table 2 cases at this dt are in docs/results/ros2.md.
    pub fn paper_scene_dt_s(&self) -> f64 {
        match self {
            Integrator::Explicit => 5e-6,
            Integrator::ImplicitTethers => 1e-4,
            Integrator::Ros2 => 1.25e-4,
        }
    }

    /// The implicit step h (s) of the tethers' linear system (I + h M K_t) k = r at time step
    /// `dt`: gamma dt, with gamma = 1 for the linearly implicit Euler step and
    /// [`ROS2_GAMMA`] for ROS2.
    pub fn implicit_step(&self, dt: f64) -> f64 {
        match self {
            Integrator::Ros2 => ROS2_GAMMA * dt,
            Integrator::Explicit | Integrator::ImplicitTethers => dt,
        }
    }
}

/// ROS2's gamma = 1 + 1/sqrt(2): with the exact Jacobian the method is then L-stable (Verwer,
/// Spee, Blom and Hundsdorfer, SIAM J. Sci. Comput. 20, 1999, eq. 2.2).
pub const ROS2_GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;

/// The turning points are the motor part and the points within this many mesh widths of a
/// tethered point: the 4-point kernels of two points interact directly within 4 h, beyond it
/// only through the fluid's far field, which the tethered points' mean turn carries well enough.
pub const NEAR_RADIUS_H: f64 = 4.0;

/// W is measured anew when a point has moved more than this many mesh widths from the
/// reference in its distance from the axis and its height ([`TetherSolve::drift`]): the 4-point
/// kernel's weights, and so the mobility between points, change on the scale of one mesh width.
pub const REMEASURE_DRIFT_H: f64 = 1.0;

/// The implicit correction of the axis springs for one scene and dt (module docs).
#[derive(Debug, Clone)]
pub struct TetherSolve {
    /// The configuration (cm) the mobility was measured at: the reference.
    measured_at: Vec<[f64; 3]>,
    /// The motor axis (x, y) in the box (cm).
    axis: [f64; 2],
    /// The turning points: each turns W's rows by its own turn about the axis
    /// ([`NEAR_RADIUS_H`]).
    turning: Vec<usize>,
    /// Their unit directions from the axis in the reference configuration (x, y).
    reference: Vec<[f64; 2]>,
    /// Whether each point is a turning point; the others turn with the tethered points' mean.
    is_turning: Vec<bool>,
    /// The tethered (inner motor) points.
    tethered: Vec<usize>,
    /// The tethered points' unit radial vectors e_j in the reference configuration: the
    /// columns of B.
    radial: Vec<[f64; 3]>,
    /// Each point's rotation (cos, sin) about the axis since the reference.
    rotation: Vec<[f64; 2]>,
    /// S^-1 = (D^-1 + h B^T M_TT B)^-1, |T| x |T| row-major (dyne/cm).
    s_inverse: Vec<f64>,
    /// -h M_PT B over every point P, (3 |P|) x |T| row-major (cm per dyne): each point's
    /// correction of k per unit of S^-1 B^T r.
    response: Vec<f64>,
    /// B^T R^T r (cm/s), one per tethered point.
    radial_scratch: Vec<f64>,
    /// S^-1 B^T R^T r (dyne/s), one per tethered point.
    forces: Vec<f64>,
}

impl TetherSolve {
    /// Measures the mobility of the tethered points in the reference configuration
    /// `positions` with |T| Stokes solves on `threads` threads, and factors the tethers' system
    /// for the implicit step h = `implicit_step` (s).
    pub fn new(
        grid: Grid,
        viscosity_poise: f64,
        threads: usize,
        implicit_step: f64,
        axis: [f64; 2],
        axis_springs: &[AxisSpring],
        positions: &[[f64; 3]],
    ) -> Result<TetherSolve, ParamError> {
        let tethered: Vec<usize> = axis_springs.iter().map(|a| a.point as usize).collect();
        let radial: Vec<[f64; 3]> = axis_springs
            .iter()
            .map(|a| {
                let p = positions[a.point as usize];
                let d = [p[0] - a.anchor[0], p[1] - a.anchor[1], p[2] - a.anchor[2]];
                let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                d.map(|c| c / len)
            })
            .collect();
        let motor_top = tethered
            .iter()
            .map(|&k| positions[k][2])
            .fold(f64::NEG_INFINITY, f64::max);
        let reach = NEAR_RADIUS_H * grid.h;
        let is_turning: Vec<bool> = (0..positions.len())
            .map(|k| {
                positions[k][2] <= motor_top
                    || tethered.iter().any(|&j| {
                        crate::physics::lattice::distance(positions[k], positions[j]) <= reach
                    })
            })
            .collect();
        let turning: Vec<usize> = (0..positions.len()).filter(|&k| is_turning[k]).collect();
        let reference = turning
            .iter()
            .map(|&k| {
                let (x, y) = (positions[k][0] - axis[0], positions[k][1] - axis[1]);
                let len = x.hypot(y);
                [x / len, y / len]
            })
            .collect();
        // The mobility columns M_PT e_j: a unit radial force at tethered point j, spread, solved
        // on the points' columns, interpolated at every point.
        let mut stokes = FluidSolver::with_threads(
            grid,
            FluidParams {
                mu: viscosity_poise,
                rho: 0.0,
                dt: 0.0,
                inertia: false,
                advection: false,
                precision: Precision::Double,
            },
            threads,
        )?;
        let mut stencils = Stencils::new(grid);
        stencils.update(positions);
        let mut footprint = Footprint::empty(&grid);
        stencils.add_to_footprint(&mut footprint);
        footprint.finish();
        let field = || std::array::from_fn::<Vec<f64>, 3, _>(|_| vec![0.0; grid.len()]);
        let (mut force, mut velocity) = (field(), field());
        let mut one = Stencils::new(grid);
        let mut at_points = vec![[0.0; 3]; positions.len()];
        let (nt, np) = (tethered.len(), positions.len());
        let mut mobility = vec![0.0; 3 * np * nt];
        for (j, (&k, e)) in tethered.iter().zip(&radial).enumerate() {
            one.update(&[positions[k]]);
            one.spread_add(&[*e], &mut force);
            stokes.solve_on(&force, &footprint, &mut velocity);
            stencils.interpolate(&velocity, &mut at_points);
            footprint.zero(&mut force);
            for (p, u) in at_points.iter().enumerate() {
                for c in 0..3 {
                    mobility[(3 * p + c) * nt + j] = u[c];
                }
            }
        }
        // S = D^-1 + h B^T M_TT B.
        let mut s = vec![0.0; nt * nt];
        for (i, (&p, e)) in tethered.iter().zip(&radial).enumerate() {
            for j in 0..nt {
                let along: f64 = (0..3).map(|c| e[c] * mobility[(3 * p + c) * nt + j]).sum();
                s[i * nt + j] = implicit_step * along;
            }
            s[i * nt + i] += 1.0 / axis_springs[i].stiffness;
        }
        let s_inverse = invert(nt, s).ok_or_else(|| {
            ParamError::new(
                "integrator",
                "implicit-tethers",
                "the tethers' implicit system is singular (axis springs of zero stiffness?)",
            )
        })?;
        let response = mobility.iter().map(|m| -implicit_step * m).collect();
        Ok(TetherSolve {
            measured_at: positions.to_vec(),
            axis,
            rotation: vec![[1.0, 0.0]; np],
            turning,
            reference,
            is_turning,
            tethered,
            radial,
            s_inverse,
            response,
            radial_scratch: vec![0.0; nt],
            forces: vec![0.0; nt],
        })
    }

    /// The configuration (cm) the mobility was measured at.
    pub fn measured_at(&self) -> &[[f64; 3]] {
        &self.measured_at
    }

    /// How far the filament has bent from the reference (cm): [`bend_drift`] about the axis.
    pub fn drift(&self, positions: &[[f64; 3]]) -> f64 {
        bend_drift(self.axis, &self.measured_at, positions)
    }

    /// Solves (I + h M K_t) k = r in place (module docs): `velocities` holds the explicit
    /// stage velocities r (cm/s) of every point on entry and k on return. Each turning point's
    /// frame is its own turn about the axis at `positions` (cm), every other point's the
    /// tethered points' mean turn; X^n for every stage of a step.
    pub fn solve(&mut self, positions: &[[f64; 3]], velocities: &mut [[f64; 3]]) {
        // Each turning point's rotation about the axis since the reference, as (cos, sin).
        for (&k, r0) in self.turning.iter().zip(&self.reference) {
            let (x, y) = (
                positions[k][0] - self.axis[0],
                positions[k][1] - self.axis[1],
            );
            let len = x.hypot(y);
            self.rotation[k] = [(r0[0] * x + r0[1] * y) / len, (r0[0] * y - r0[1] * x) / len];
        }
        // The other points turn with the tethered points' mean.
        let (mut cos, mut sin) = (0.0, 0.0);
        for &k in &self.tethered {
            cos += self.rotation[k][0];
            sin += self.rotation[k][1];
        }
        let len = f64::hypot(cos, sin);
        let mean = [cos / len, sin / len];
        for (r, &turning) in self.rotation.iter_mut().zip(&self.is_turning) {
            if !turning {
                *r = mean;
            }
        }
        // B^T r, each r_j in its point's reference frame.
        for ((b, &k), e) in self
            .radial_scratch
            .iter_mut()
            .zip(&self.tethered)
            .zip(&self.radial)
        {
            let [cos, sin] = self.rotation[k];
            let r = velocities[k];
            let r0 = [cos * r[0] + sin * r[1], -sin * r[0] + cos * r[1], r[2]];
            *b = e[0] * r0[0] + e[1] * r0[1] + e[2] * r0[2];
        }
        // S^-1 B^T r.
        let nt = self.tethered.len();
        for (i, f) in self.forces.iter_mut().enumerate() {
            let row = &self.s_inverse[i * nt..(i + 1) * nt];
            *f = row
                .iter()
                .zip(&self.radial_scratch)
                .map(|(a, b)| a * b)
                .sum();
        }
        // k = r - h M B S^-1 B^T r, each correction turned from its point's reference frame.
        for (p, (v, &[cos, sin])) in velocities.iter_mut().zip(&self.rotation).enumerate() {
            let mut d0 = [0.0; 3];
            for (c, d) in d0.iter_mut().enumerate() {
                let row = &self.response[(3 * p + c) * nt..(3 * p + c + 1) * nt];
                *d = row.iter().zip(&self.forces).map(|(a, b)| a * b).sum();
            }
            v[0] += cos * d0[0] - sin * d0[1];
            v[1] += sin * d0[0] + cos * d0[1];
            v[2] += d0[2];
        }
    }
}

/// The largest change (cm) over the points of (rho, z) between `reference` and `positions`, rho a
/// point's distance from the axis through `axis` (x, y) along z: a bend moves it, a turn or a
/// twist about the axis leaves it zero.
pub fn bend_drift(axis: [f64; 2], reference: &[[f64; 3]], positions: &[[f64; 3]]) -> f64 {
    let rho = |p: &[f64; 3]| (p[0] - axis[0]).hypot(p[1] - axis[1]);
    positions
        .iter()
        .zip(reference)
        .map(|(p, q)| (rho(p) - rho(q)).hypot(p[2] - q[2]))
        .fold(0.0, f64::max)
}

/// The inverse of the n x n row-major matrix `a` by Gauss-Jordan elimination with partial
/// pivoting; `None` if it is singular.
fn invert(n: usize, mut a: Vec<f64>) -> Option<Vec<f64>> {
    let mut inv = vec![0.0; n * n];
    for i in 0..n {
        inv[i * n + i] = 1.0;
    }
    for col in 0..n {
        let pivot =
            (col..n).max_by(|&r, &q| a[r * n + col].abs().total_cmp(&a[q * n + col].abs()))?;
        if a[pivot * n + col] == 0.0 || !a[pivot * n + col].is_finite() {
            return None;
        }
        for c in 0..n {
            a.swap(col * n + c, pivot * n + c);
            inv.swap(col * n + c, pivot * n + c);
        }
        let scale = 1.0 / a[col * n + col];
        for c in 0..n {
            a[col * n + c] *= scale;
            inv[col * n + c] *= scale;
        }
        for r in 0..n {
            if r != col {
                let f = a[r * n + col];
                if f != 0.0 {
                    for c in 0..n {
                        a[r * n + c] -= f * a[col * n + c];
                        inv[r * n + c] -= f * inv[col * n + c];
                    }
                }
            }
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_names_list_the_valid_ones() {
        for i in Integrator::ALL {
            assert_eq!(Integrator::from_name(i.name()).unwrap(), i);
        }
        let e = Integrator::from_name("rk4").unwrap_err().to_string();
        assert!(
            e.contains("explicit") && e.contains("implicit-tethers") && e.contains("ros2"),
            "{e}"
        );
    }

    #[test]
    fn bend_drift_ignores_turns_and_twists_and_measures_a_bend() {
        let axis = [3.0, -2.0];
        let reference: Vec<[f64; 3]> = (0..20)
            .map(|k| {
                let (t, r) = (0.7 * k as f64, 0.1 + 0.01 * k as f64);
                [
                    axis[0] + r * t.cos(),
                    axis[1] + r * t.sin(),
                    0.05 * k as f64,
                ]
            })
            .collect();
        // Each point turned about the axis by its own angle: a turn and a twist.
        let turned: Vec<[f64; 3]> = reference
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let a = 1.3 + 0.4 * k as f64;
                let (x, y) = (p[0] - axis[0], p[1] - axis[1]);
                let (c, s) = (a.cos(), a.sin());
                [axis[0] + c * x - s * y, axis[1] + s * x + c * y, p[2]]
            })
            .collect();
        assert!(bend_drift(axis, &reference, &turned) < 1e-15);
        // One point moved 0.03 outwards and 0.04 up: a drift of 0.05.
        let mut bent = turned.clone();
        let (x, y) = (bent[7][0] - axis[0], bent[7][1] - axis[1]);
        let r = x.hypot(y);
        bent[7] = [
            axis[0] + x * (r + 0.03) / r,
            axis[1] + y * (r + 0.03) / r,
            bent[7][2] + 0.04,
        ];
        assert!((bend_drift(axis, &reference, &bent) - 0.05).abs() < 1e-14);
    }

    #[test]
    fn inverse_times_matrix_is_identity() {
        let n = 5;
        let a: Vec<f64> = (0..n * n)
            .map(|i| ((i * 7 + 3) % 11) as f64 - 5.0 + if i % (n + 1) == 0 { 20.0 } else { 0.0 })
            .collect();
        let inv = invert(n, a.clone()).unwrap();
        for r in 0..n {
            for c in 0..n {
                let v: f64 = (0..n).map(|k| a[r * n + k] * inv[k * n + c]).sum();
                let expect = if r == c { 1.0 } else { 0.0 };
                assert!((v - expect).abs() < 1e-12, "({r},{c}) = {v}");
            }
        }
        assert!(invert(2, vec![1.0, 2.0, 2.0, 4.0]).is_none());
    }
}
