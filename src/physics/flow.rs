//! The mean flow around the filament: the pumping of Fig. 12 measured on the fluid itself.
//!
//! Fluid markers measure the Lagrangian drift of the few fluid particles they start on, which
//! near a whirling free end depends on where they start (they ride the flow the sweeping tip
//! makes). The mean flow is the Eulerian counterpart: the fluid velocity u averaged over the
//! azimuth theta about the motor axis and over the saved states of a window,
//!
//!   <u_z>(r, z) = (1 / (N_s N_theta)) sum_states sum_theta u_z(r cos theta, r sin theta, z),
//!
//! and likewise <u_r> with u_r = u . (cos theta, sin theta, 0), on an (r, z) grid of probes, u
//! interpolated as (4.13) interpolates it at the IB points ([`Model::velocity_at`]). The flow rate
//! toward the free end through the disc of radius R at height z is
//! Q(R, z) = int_0^R <u_z> 2 pi r dr. In the periodic box the flow rate through a whole cross
//! section is zero (the mean velocity is held at zero and u is divergence free), so fluid pumped
//! one way near the filament returns the other way farther out.

use ndarray::Array2;

use crate::physics::elastic::SpringError;
use crate::physics::model::{Model, State};

/// Probes on each circle: the azimuthal mean is taken over this many equally spaced angles.
pub const PROBE_AZIMUTHS: usize = 16;

/// The version of the mean-flow measurement (probe layout and averaging): in the key of an
/// analysis of a run with markers, bumped when what it computes changes.
pub const MEAN_FLOW_VERSION: u32 = 1;

/// The azimuthal and time mean of the axial and radial fluid velocity on an (r, z) grid.
#[derive(Debug, Clone, PartialEq)]
pub struct MeanFlow {
    /// Probe radii from the motor axis (cm): r_j = j h / 2 for j = 0, 1, ... while r_j <= L / 2 - h
    /// (L the box side), inside the circle the box inscribes.
    pub radius: Vec<f64>,
    /// Probe heights above the top of the motor part (cm): 2m levels h / 2 apart (m grid cells
    /// per side) covering one box height, centred on the middle of the filament.
    pub height: Vec<f64>,
    /// <u_z> (cm/s), [height, radius]; positive toward the free end. Stored as it is
    /// (`flow_axial_velocity` of an analysis).
    pub axial: Array2<f64>,
    /// <u_r> (cm/s), [height, radius]; positive away from the axis (`flow_radial_velocity`).
    pub radial: Array2<f64>,
    /// The states averaged.
    pub states: usize,
}

impl MeanFlow {
    /// An empty mean (no states yet) on the probe grid of `model`'s box.
    pub fn new(model: &Model) -> MeanFlow {
        let h = model.grid.h;
        let box_side = model.grid.box_length();
        let radii = ((0.5 * box_side - h) / (0.5 * h)).floor().max(0.0) as usize + 1;
        let levels = 2 * model.grid.m;
        let middle = model.motor_top_z() - model.lattice.motor_top() + 0.5 * model.lattice.length();
        let first = middle - 0.5 * box_side - model.motor_top_z();
        MeanFlow {
            radius: (0..radii).map(|j| 0.5 * h * j as f64).collect(),
            height: (0..levels).map(|i| first + 0.5 * h * i as f64).collect(),
            axial: Array2::zeros((levels, radii)),
            radial: Array2::zeros((levels, radii)),
            states: 0,
        }
    }

    /// The probe points in the box (cm), [height][radius][azimuth] in that order.
    fn probes(&self, model: &Model) -> Vec<[f64; 3]> {
        let [ax, ay] = model.axis();
        let z0 = model.motor_top_z();
        let mut out = Vec::with_capacity(self.axial.len() * PROBE_AZIMUTHS);
        for &z in &self.height {
            for &r in &self.radius {
                for (c, s) in azimuths() {
                    out.push([ax + r * c, ay + r * s, z0 + z]);
                }
            }
        }
        out
    }

    /// Adds one state to the mean.
    pub fn add(&mut self, model: &mut Model, state: &State) -> Result<(), SpringError> {
        let probes = self.probes(model);
        let u = model.velocity_at(state, &probes)?;
        let n = self.states as f64;
        // The probes' rings in the cells' order: [height, radius] row by row.
        let cells = self.axial.iter_mut().zip(self.radial.iter_mut());
        for ((axial, radial), ring) in cells.zip(u.chunks(PROBE_AZIMUTHS)) {
            let (mut uz, mut ur) = (0.0, 0.0);
            for (v, (c, s)) in ring.iter().zip(azimuths()) {
                uz += v[2];
                ur += v[0] * c + v[1] * s;
            }
            let k = PROBE_AZIMUTHS as f64;
            *axial = (n * *axial + uz / k) / (n + 1.0);
            *radial = (n * *radial + ur / k) / (n + 1.0);
        }
        self.states += 1;
        Ok(())
    }
}

/// (cos theta, sin theta) of the probe azimuths theta = 2 pi k / [`PROBE_AZIMUTHS`].
fn azimuths() -> impl Iterator<Item = (f64, f64)> {
    (0..PROBE_AZIMUTHS).map(|k| {
        let t = std::f64::consts::TAU * k as f64 / PROBE_AZIMUTHS as f64;
        (t.cos(), t.sin())
    })
}

/// The flow rate (cm^3/s) through the disc of each probe radius, Q(R) = int_0^R u_z 2 pi r dr by
/// the trapezoid rule over the probe radii, from a profile `axial` (cm/s) on `radius` (cm).
pub fn flow_rate(radius: &[f64], axial: &[f64]) -> Vec<f64> {
    let mut q = 0.0;
    let mut out = Vec::with_capacity(radius.len());
    for j in 0..radius.len() {
        if j > 0 {
            let f = |i: usize| std::f64::consts::TAU * radius[i] * axial[i];
            q += 0.5 * (f(j - 1) + f(j)) * (radius[j] - radius[j - 1]);
        }
        out.push(q);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::scene::Scene;

    /// A state with inertia whose fluid velocity is u = (beta x', beta y', w) about the axis
    /// (x', y' from the axis): the kernel interpolates a linear field exactly, so the mean flow
    /// is <u_r> = beta r and <u_z> = w at every probe.
    #[test]
    fn the_mean_of_a_linear_field_is_exact() {
        let scene = Scene {
            grid: 16,
            box_nm: 230.0,
            lattice: crate::physics::lattice::LatticeParams {
                subunits_per_layer: 300,
                ..Default::default()
            },
            ..Scene::default()
        };
        let mut model = Model::new(&scene).unwrap();
        let mut state = model.initial_state();
        let (beta, w) = (3.0, -2e-6);
        let [ax, ay] = model.axis();
        let h = model.grid.h;
        let m = model.grid.m;
        let field = || vec![0.0; model.grid.len()];
        let mut u = [field(), field(), field()];
        // Grid point (i, j, k) is at (i h, j h, k h).
        for i in 0..m {
            for j in 0..m {
                for k in 0..m {
                    let idx = model.grid.index(i, j, k);
                    u[0][idx] = beta * (i as f64 * h - ax);
                    u[1][idx] = beta * (j as f64 * h - ay);
                    u[2][idx] = w;
                }
            }
        }
        state.velocity = Some(u);
        let mut flow = MeanFlow::new(&model);
        flow.add(&mut model, &state).unwrap();
        // The periodic field is linear only inside the box: u_r is checked where the probes'
        // stencils (2 h either side) do not wrap.
        assert_eq!(flow.axial.dim(), (flow.height.len(), flow.radius.len()));
        for i in 0..flow.height.len() {
            for (j, &r) in flow.radius.iter().enumerate() {
                let (uz, ur) = (flow.axial[[i, j]], flow.radial[[i, j]]);
                assert!((uz - w).abs() < 1e-12 * w.abs(), "u_z {uz} at {i},{j}");
                if r < 0.5 * model.grid.box_length() - 3.0 * h {
                    assert!((ur - beta * r).abs() < 1e-9 * beta * h, "u_r {ur} at r {r}");
                }
            }
        }
        assert_eq!(flow.states, 1);
    }

    #[test]
    fn the_flow_rate_of_a_uniform_axial_flow_is_its_speed_times_the_disc() {
        let r: Vec<f64> = (0..11).map(|j| 0.1 * j as f64).collect();
        let q = flow_rate(&r, &[2.0; 11]);
        for (qj, rj) in q.iter().zip(&r) {
            assert!((qj - 2.0 * std::f64::consts::PI * rj * rj).abs() < 1e-12);
        }
    }
}
