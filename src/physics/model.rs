//! The model of one scene: the lattice placed in the box, the fluid solver and scratch, and the
//! one step function of the paper's section 4. The model owns everything a step needs, so a step
//! allocates nothing; what a later step depends on lives in [`State`], which is what a checkpoint
//! saves.

use thiserror::Error;

use crate::physics::elastic::{add_elastic_forces, check_domain, SpringError, SpringLaw};
use crate::physics::fluid::FluidSolver;
use crate::physics::ib::{Footprint, Grid, Stencils};
use crate::physics::integrator::{Integrator, TetherSolve, REMEASURE_DRIFT_H};
use crate::physics::lattice::{AxisSpring, Lattice, Link};
use crate::physics::param::ParamError;
use crate::physics::scene::Scene;
use crate::physics::units::nm;

/// Everything a later step depends on: exactly what a checkpoint must hold to continue bit for
/// bit.
///
/// Flat slices, not `ndarray` arrays: the step hands each velocity component to the FFTs and
/// the stencils as one contiguous slice and the points as `[f64; 3]`, allocating nothing. The
/// shapes ([points, 3], [3, m^3]) are given where a state becomes a checkpoint, one copy each
/// way ([`crate::workflow::stages::state_to_checkpoint`], [`crate::workflow::stages::checkpoint_to_state`]).
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Steps taken.
    pub step: u64,
    /// Simulated time (s), step * dt.
    pub time: f64,
    /// IB point positions X (cm).
    pub positions: Vec<[f64; 3]>,
    /// The fluid velocity u^n (cm/s), one Vec of m^3 per component; only with inertia.
    pub velocity: Option<[Vec<f64>; 3]>,
    /// Fluid marker positions (cm); only if the scene has markers.
    pub markers: Option<Vec<[f64; 3]>>,
    /// The unwrapped motor angle (rad) at the last step, for unwrapping the next.
    pub motor_angle: f64,
    /// The unwrapped azimuth of the tip about the motor axis (rad), for unwrapping the next.
    pub tip_azimuth: f64,
    /// The configuration (cm) the implicit integrators last measured the tethers' mobility at,
    /// where it is not the straight lattice ([`crate::physics::integrator`]); `None` before the first
    /// measurement anew and always with the explicit integrator.
    pub tether_reference: Option<Vec<[f64; 3]>>,
}

/// The guard's limit on the advective CFL number max |u| dt / h of the fluid (with advection):
/// the explicit upwind advection of (4.11) is stable up to 1. The points' own limit, the scene's
/// `max_step_fraction_of_h`, is checked first.
pub const MAX_CFL: f64 = 1.0;

/// What stopped a run: the guard's checks, with the worst point.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Tripped {
    /// A position or velocity became NaN or infinite.
    #[error("point {point} has a non-finite position or velocity")]
    NonFinite {
        /// The first such point.
        point: usize,
    },
    /// A point moved too far in one step for the kernel to resolve.
    #[error("point {point} moved {moved_h:.3} h in one step, more than the guard's {limit_h} h")]
    FastPoint {
        /// The point.
        point: usize,
        /// How far it moved, in mesh widths.
        moved_h: f64,
        /// The guard's limit, in mesh widths.
        limit_h: f64,
    },
    /// The fluid moved too far in one step for the explicit upwind advection (4.11): an
    /// advective CFL number max |u| dt / h beyond the guard's limit. Only with advection.
    #[error("the fluid at grid cell {cell:?} moved {cfl:.3} h in one step (advective CFL number), more than the guard's {limit_h} h")]
    FastFluid {
        /// The cell (i, j, k) of the largest |u^{n+1}|.
        cell: [usize; 3],
        /// max |u| dt / h.
        cfl: f64,
        /// The guard's limit, [`MAX_CFL`].
        limit_h: f64,
    },
    /// The elastic energy ran away.
    #[error("elastic energy {energy:.3e} erg exceeds {limit:.3e} erg, the energy of every link strained by 50 %")]
    RunawayEnergy {
        /// The energy (erg).
        energy: f64,
        /// The limit (erg).
        limit: f64,
    },
    /// A spring left the domain of its law.
    #[error(transparent)]
    Spring(#[from] SpringError),
    /// The implicit tethers' system could not be set up at the straight lattice.
    #[error("the implicit tethers' mobility could not be measured: {0}")]
    Tethers(String),
}

impl Tripped {
    /// What to change, for the message.
    pub fn fix(&self) -> &'static str {
        match self {
            Tripped::Spring(_) => {
                "the motor or the bend drives the link there: a smaller motor_force_dyne or bend also helps"
            }
            Tripped::FastFluid { .. } => {
                "reduce dt_s, density_g_per_cm3 or motor_force_dyne, or set advection = false"
            }
            _ => "reduce dt_s or the stiffness (see `whirl plan` for the stability estimate)",
        }
    }
}

/// A run stopped by the guard, at a step and time, with the check that tripped. The state is
/// left at the last good step.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("step {step} (t = {time:.6e} s): {tripped}; the state is kept at step {step}; {}", tripped.fix())]
pub struct StepError {
    /// The last good step.
    pub step: u64,
    /// Its time (s).
    pub time: f64,
    /// What tripped.
    pub tripped: Tripped,
}

/// The scene assembled for time stepping.
pub struct Model {
    /// The scene.
    pub scene: Scene,
    /// The grid.
    pub grid: Grid,
    /// The lattice in its own frame (straight, axis = z axis).
    pub lattice: Lattice,
    /// Links with rest lengths (as built).
    links: Vec<Link>,
    /// Axis springs with their anchors placed in the box.
    axis_springs: Vec<AxisSpring>,
    /// The motor axis (x, y) in the box (cm).
    axis: [f64; 2],
    /// Height of the filament's base in the box (cm).
    base_z: f64,
    /// The outer motor points' positions relative to the axis at t = 0, for the motor angle.
    motor_reference: Vec<[f64; 2]>,
    /// The guard's energy limit (erg): sum over links of S0/2 (L0/2)^2.
    energy_limit: f64,
    fluid: FluidSolver,
    stencils: Stencils,
    marker_stencils: Stencils,
    forces: Vec<[f64; 3]>,
    point_velocity: Vec<[f64; 3]>,
    marker_velocity: Vec<[f64; 3]>,
    new_positions: Vec<[f64; 3]>,
    /// The spread force; zero outside `spread_footprint`.
    force_field: [Vec<f64>; 3],
    /// The z lines on which `force_field` may be nonzero.
    spread_footprint: Footprint,
    /// The z lines the Stokes step computes: those of the point and marker stencils.
    footprint: Footprint,
    /// u^{n+1}; swapped into the state when a step with inertia is accepted. In Stokes scenes
    /// it is valid on `footprint` only.
    velocity_scratch: [Vec<f64>; 3],
    /// The straight lattice as placed in the box (cm): where the tethers' mobility is first
    /// measured.
    straight_positions: Vec<[f64; 3]>,
    /// The implicit solve of the axis springs with the implicit integrators, measured at the
    /// first step that needs it and anew as the filament bends ([`Model::prepare_tethers`]).
    tethers: Option<TetherSolve>,
    /// ROS2's first stage velocity k1 of the points (cm/s).
    first_stage: Vec<[f64; 3]>,
    /// ROS2's first stage velocity of the markers (cm/s).
    marker_first_stage: Vec<[f64; 3]>,
    /// Marker positions being built: ROS2's second stage X_m^n + dt V1, then X_m^{n+1} (cm).
    marker_stage: Vec<[f64; 3]>,
    /// Energy and largest point speed of the last step.
    last: StepSummary,
}

/// By-products of the last step, for diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepSummary {
    /// Elastic energy (4.6) at X^n, including the axis springs (erg).
    pub elastic_energy: f64,
    /// Largest point speed |U_k| (cm/s).
    pub max_speed: f64,
}

impl Model {
    /// Assembles the scene: validates it, builds the lattice, places it in the box with its axis
    /// through the box's centre in x and y and its centre at the box's centre in z, moved by the
    /// scene's offset, and makes the FFT plans and all scratch.
    pub fn new(scene: &Scene) -> Result<Model, ParamError> {
        Model::with_threads(scene, crate::physics::pool::default_threads())
    }

    /// Like [`Model::new`], with the fluid solve on `threads` threads (1 or 2). The thread count
    /// is not physics: results are bitwise the same for any count.
    pub fn with_threads(scene: &Scene, threads: usize) -> Result<Model, ParamError> {
        scene.validate()?;
        let grid = Grid::new(scene.grid, nm(scene.box_nm))?;
        let lattice = Lattice::build(&scene.lattice)?;
        let half = 0.5 * grid.box_length();
        let offset = scene.offset_nm.map(nm);
        let axis = [half + offset[0], half + offset[1]];
        let base_z = half - 0.5 * lattice.length() + offset[2];
        let axis_springs: Vec<AxisSpring> = lattice
            .axis_springs
            .iter()
            .map(|a| AxisSpring {
                anchor: [
                    axis[0] + a.anchor[0],
                    axis[1] + a.anchor[1],
                    base_z + a.anchor[2],
                ],
                ..*a
            })
            .collect();
        let fluid = FluidSolver::with_threads(grid, scene.fluid_params(), threads)?;
        let motor_reference = lattice
            .motor_points
            .iter()
            .map(|&k| {
                [
                    lattice.positions[k as usize][0],
                    lattice.positions[k as usize][1],
                ]
            })
            .collect();
        let energy_limit = lattice
            .links
            .iter()
            .map(|l| 0.5 * l.stiffness * (0.5 * l.rest_length).powi(2))
            .sum();
        let straight_positions = lattice
            .positions
            .iter()
            .map(|p| [p[0] + axis[0], p[1] + axis[1], p[2] + base_z])
            .collect();
        let n = lattice.point_count();
        let markers = scene.markers.as_ref().map_or(0, |m| m.around * m.along);
        let field = || {
            [
                vec![0.0; grid.len()],
                vec![0.0; grid.len()],
                vec![0.0; grid.len()],
            ]
        };
        Ok(Model {
            scene: scene.clone(),
            grid,
            links: lattice.links.clone(),
            axis_springs,
            axis,
            base_z,
            motor_reference,
            energy_limit,
            fluid,
            stencils: Stencils::new(grid),
            marker_stencils: Stencils::new(grid),
            forces: vec![[0.0; 3]; n],
            point_velocity: vec![[0.0; 3]; n],
            marker_velocity: vec![[0.0; 3]; markers],
            new_positions: vec![[0.0; 3]; n],
            force_field: field(),
            spread_footprint: Footprint::empty(&grid),
            footprint: Footprint::empty(&grid),
            velocity_scratch: field(),
            lattice,
            straight_positions,
            tethers: None,
            first_stage: vec![[0.0; 3]; n],
            marker_first_stage: vec![[0.0; 3]; markers],
            marker_stage: vec![[0.0; 3]; markers],
            last: StepSummary::default(),
        })
    }

    /// The initial state: the lattice placed in the box, its free part bent by the scene's
    /// initial curvature (the bend map of section 5 above the motor, which stays straight), the
    /// fluid at rest, markers on their cylinder.
    pub fn initial_state(&self) -> State {
        let kappa = self.scene.initial_bend_per_nm / nm(1.0);
        let z_m = self.lattice.motor_top();
        let positions = self
            .lattice
            .positions
            .iter()
            .map(|&p| {
                let q = if p[2] > z_m {
                    let b = crate::physics::elastic::moduli::bend_point(
                        [p[0], p[1], p[2] - z_m],
                        kappa,
                    );
                    [b[0], b[1], b[2] + z_m]
                } else {
                    p
                };
                self.to_box(q)
            })
            .collect();
        let markers = self.scene.markers.as_ref().map(|m| {
            let length = self.lattice.length();
            let mut out = Vec::with_capacity(m.around * m.along);
            for j in 0..m.along {
                let z = length * (j as f64 + 0.5) / m.along as f64;
                for i in 0..m.around {
                    let t = std::f64::consts::TAU * i as f64 / m.around as f64;
                    out.push(self.to_box([
                        nm(m.radius_nm) * t.cos(),
                        nm(m.radius_nm) * t.sin(),
                        z,
                    ]));
                }
            }
            out
        });
        let velocity = self.scene.inertia.then(|| {
            [
                vec![0.0; self.grid.len()],
                vec![0.0; self.grid.len()],
                vec![0.0; self.grid.len()],
            ]
        });
        State {
            step: 0,
            time: 0.0,
            positions,
            velocity,
            markers,
            motor_angle: 0.0,
            tip_azimuth: 0.0,
            tether_reference: None,
        }
    }

    /// From the filament's frame to the box.
    fn to_box(&self, p: [f64; 3]) -> [f64; 3] {
        [p[0] + self.axis[0], p[1] + self.axis[1], p[2] + self.base_z]
    }

    /// The motor axis (x, y) in the box (cm).
    pub fn axis(&self) -> [f64; 2] {
        self.axis
    }

    /// Height of the top of the motor part in the box (cm).
    pub fn motor_top_z(&self) -> f64 {
        self.base_z + self.lattice.motor_top()
    }

    /// The outer motor points' positions relative to the axis at t = 0.
    pub fn motor_reference(&self) -> &[[f64; 2]] {
        &self.motor_reference
    }

    /// By-products of the last step.
    pub fn last_step(&self) -> StepSummary {
        self.last
    }

    /// The spring law.
    pub fn spring_law(&self) -> &SpringLaw {
        &self.scene.spring
    }

    /// The link table and axis springs as placed in the box.
    pub fn springs(&self) -> (&[Link], &[AxisSpring]) {
        (&self.links, &self.axis_springs)
    }

    /// The elastic force F_e (4.4) at `positions` into `forces` (dyne per point): the links of
    /// the lattice under the scene's spring law and the axis springs of the motor part. Returns
    /// the elastic energy (erg).
    pub fn elastic_force(
        &self,
        positions: &[[f64; 3]],
        forces: &mut [[f64; 3]],
    ) -> Result<f64, SpringError> {
        forces.fill([0.0; 3]);
        add_elastic_forces(
            &self.scene.spring,
            &self.links,
            &self.axis_springs,
            positions,
            forces,
        )
    }

    /// The total force F = F_e + F_mot (4.8) at `positions` into `forces` (dyne per point): the
    /// force a step spreads to the fluid. Returns the elastic energy (erg).
    pub fn total_force(
        &self,
        positions: &[[f64; 3]],
        forces: &mut [[f64; 3]],
    ) -> Result<f64, SpringError> {
        let energy = self.elastic_force(positions, forces)?;
        self.add_motor_force(positions, forces);
        Ok(energy)
    }

    /// Calls `apply(k, [f_x, f_y])` with the motor force (2.2), (4.7) (dyne) on each of the N
    /// outer motor points k at `positions`: c (T_k - T_mean), T_k the unit azimuthal tangent
    /// z x r / |r| at point k's position r relative to the axis and T_mean the mean of the N
    /// tangents. The filament turns counterclockwise seen from its free end (section 3). The
    /// motor is a couple: its net force is zero by construction, where c T_k alone would leave
    /// c T of one subunit over whenever N is not a whole number of turns of the 11
    /// protofilaments (the paper's motor part, N = 100 = 9 x 11 + 1, would push its base
    /// sideways with a force c). The torque about the axis is then c R_out (N - 1/N), 1/N^2
    /// below c T_k's.
    fn for_each_motor_force(&self, positions: &[[f64; 3]], mut apply: impl FnMut(usize, [f64; 2])) {
        let c = self.scene.motor_force_dyne;
        let tangent = |k: u32| {
            let p = positions[k as usize];
            let (rx, ry) = (p[0] - self.axis[0], p[1] - self.axis[1]);
            let r = rx.hypot(ry);
            [-ry / r, rx / r]
        };
        let points = &self.lattice.motor_points;
        let mut mean = [0.0; 2];
        for &k in points {
            let t = tangent(k);
            mean = [mean[0] + t[0], mean[1] + t[1]];
        }
        let n = points.len() as f64;
        let mean = [mean[0] / n, mean[1] / n];
        for &k in points {
            let t = tangent(k);
            apply(k as usize, [c * (t[0] - mean[0]), c * (t[1] - mean[1])]);
        }
    }

    /// Adds the motor force ([`Model::for_each_motor_force`]) to `forces` (dyne per point).
    pub fn add_motor_force(&self, positions: &[[f64; 3]], forces: &mut [[f64; 3]]) {
        self.for_each_motor_force(positions, |k, f| {
            forces[k][0] += f[0];
            forces[k][1] += f[1];
        });
    }

    /// The motor's torque about its axis at `positions` (dyne cm): the z component of
    /// sum_k (X_k - axis) x F_mot,k.
    pub fn motor_torque(&self, positions: &[[f64; 3]]) -> f64 {
        let mut torque = 0.0;
        self.for_each_motor_force(positions, |k, f| {
            let (rx, ry) = (
                positions[k][0] - self.axis[0],
                positions[k][1] - self.axis[1],
            );
            torque += rx * f[1] - ry * f[0];
        });
        torque
    }

    /// Steps 1 and 2 of [`Model::step`]: the total force F^n (4.8) at `positions` into the force
    /// scratch and spread to the grid, f^n = sum_k F_k^n delta_h(x - X_k^n) (4.9), clearing only
    /// the z lines the last spread occupied. Returns the elastic energy (erg).
    fn spread_total_force(&mut self, positions: &[[f64; 3]]) -> Result<f64, SpringError> {
        let mut forces = std::mem::take(&mut self.forces);
        let energy = self.total_force(positions, &mut forces);
        self.forces = forces;
        let energy = energy?;
        self.spread_footprint.zero(&mut self.force_field);
        self.spread_footprint.clear();
        self.stencils.update(positions);
        self.stencils.add_to_footprint(&mut self.spread_footprint);
        self.spread_footprint.finish();
        self.stencils
            .spread_add_on(self.fluid.pool(), &self.forces, &mut self.force_field);
        Ok(energy)
    }

    /// The fluid velocity (cm/s) of `state` at the points `probes`, interpolated with the
    /// 4-point kernel as (4.13) interpolates it at the IB points: with inertia the state's own
    /// u^n; in a Stokes scene the steady Stokes flow of the force F^n (4.8) at X^n, i.e. the
    /// u^{n+1} with which [`Model::step`] moves the points from `state`. Leaves `state` as it is.
    pub fn velocity_at(
        &mut self,
        state: &State,
        probes: &[[f64; 3]],
    ) -> Result<Vec<[f64; 3]>, SpringError> {
        let mut stencils = Stencils::new(self.grid);
        stencils.update(probes);
        let mut out = vec![[0.0; 3]; probes.len()];
        match &state.velocity {
            Some(u) => stencils.interpolate_on(self.fluid.pool(), u, &mut out),
            None => {
                self.spread_total_force(&state.positions)?;
                self.fluid.solve_on(
                    &self.force_field,
                    &Footprint::full(&self.grid),
                    &mut self.velocity_scratch,
                );
                stencils.interpolate_on(self.fluid.pool(), &self.velocity_scratch, &mut out);
            }
        }
        Ok(out)
    }

    /// The fluid solve of one stage: spreads F (4.8) at `positions` (4.9), solves (4.11)-(4.12)
    /// for u^{n+1} from the state's `velocity` u^n (steady Stokes when it has none, computed
    /// only on the z lines the point and marker stencils read), and interpolates it at the
    /// points into `point_velocity` and at `markers` into `marker_velocity` (4.13). Returns
    /// the elastic energy at `positions` (erg).
    fn stage_velocity(
        &mut self,
        positions: &[[f64; 3]],
        markers: Option<&[[f64; 3]]>,
        velocity: Option<&[Vec<f64>; 3]>,
    ) -> Result<f64, SpringError> {
        let energy = self.spread_total_force(positions)?;
        if let Some(markers) = markers {
            self.marker_stencils.update(markers);
        }
        match velocity {
            Some(u) => self.fluid.solve_into(
                &self.force_field,
                Some(&self.spread_footprint),
                Some(u),
                &mut self.velocity_scratch,
            ),
            None => {
                self.footprint.copy_from(&self.spread_footprint);
                if markers.is_some() {
                    self.marker_stencils.add_to_footprint(&mut self.footprint);
                }
                self.footprint.finish();
                self.fluid.solve_on(
                    &self.force_field,
                    &self.footprint,
                    &mut self.velocity_scratch,
                );
            }
        }
        self.stencils.interpolate_on(
            self.fluid.pool(),
            &self.velocity_scratch,
            &mut self.point_velocity,
        );
        if markers.is_some() {
            self.marker_stencils.interpolate_on(
                self.fluid.pool(),
                &self.velocity_scratch,
                &mut self.marker_velocity,
            );
        }
        Ok(energy)
    }

    /// Makes [`Model::tethers`] the tethers' solve measured at `state`'s tether reference (the
    /// straight lattice if it has none), and measures it anew at `state` when a point has moved
    /// more than [`REMEASURE_DRIFT_H`] mesh widths from that reference in its distance from the
    /// axis and its height ([`TetherSolve::drift`]), recording `state` as the new reference.
    /// Nothing for the explicit integrator or a scene without axis springs.
    fn prepare_tethers(&mut self, state: &mut State) -> Result<(), Tripped> {
        if !self.scene.integrator.tethers_implicit() || self.axis_springs.is_empty() {
            return Ok(());
        }
        let reference = state
            .tether_reference
            .as_deref()
            .unwrap_or(&self.straight_positions);
        if self
            .tethers
            .as_ref()
            .is_none_or(|t| t.measured_at() != reference)
        {
            self.tethers = Some(self.measure_tethers(reference)?);
        }
        let drift = self
            .tethers
            .as_ref()
            .map_or(0.0, |t| t.drift(&state.positions));
        if drift > REMEASURE_DRIFT_H * self.grid.h {
            self.tethers = Some(self.measure_tethers(&state.positions)?);
            state.tether_reference = Some(state.positions.clone());
        }
        Ok(())
    }

    /// The tethers' implicit solve measured at `positions` (cm).
    fn measure_tethers(&self, positions: &[[f64; 3]]) -> Result<TetherSolve, Tripped> {
        TetherSolve::new(
            self.grid,
            self.scene.viscosity_poise,
            self.fluid.threads(),
            self.scene.integrator.implicit_step(self.scene.dt_s),
            self.axis,
            &self.axis_springs,
            positions,
        )
        .map_err(|e| Tripped::Tethers(e.to_string()))
    }

    /// One time step of the IB method (section 4), from step n to n + 1:
    ///
    /// 1. compute the elastic force F_e^n (4.4) from X^n and add the motor force F_mot^n (4.7)
    ///    to obtain F^n (4.8);
    /// 2. spread F^n to the grid: f^n = sum_k F_k^n delta_h(x - X_k^n) (4.9);
    /// 3. solve (4.11)-(4.12) for u^{n+1} (steady Stokes when the scene has no inertia);
    /// 4. interpolate u^{n+1} at X^n and move the points: X^{n+1} = X^n + dt J u^{n+1} (4.13);
    ///    fluid markers move the same way.
    ///
    /// That is the explicit integrator; the implicit ones replace the interpolated velocity by
    /// the stage velocities of [`crate::physics::integrator`] (ROS2 with a second solve at
    /// X^n + dt k1). The guard checks the new state before it is accepted: on a non-finite
    /// value, a point moving more than the scene's fraction of h, the fluid moving more than
    /// [`MAX_CFL`] h (with advection), runaway energy, or a spring outside its law's domain,
    /// the step fails and `state` is left at step n. (With inertia, `state.velocity` is
    /// u^{n+1} only when the step succeeds.)
    pub fn step(&mut self, state: &mut State) -> Result<(), StepError> {
        let (step, time) = (state.step, state.time);
        let fail = |tripped: Tripped| StepError {
            step,
            time,
            tripped,
        };
        self.prepare_tethers(state).map_err(fail)?;
        let energy = self
            .stage_velocity(
                &state.positions,
                state.markers.as_deref(),
                state.velocity.as_ref(),
            )
            .map_err(|e| fail(e.into()))?;
        if energy > self.energy_limit || !energy.is_finite() {
            return Err(fail(Tripped::RunawayEnergy {
                energy,
                limit: self.energy_limit,
            }));
        }
        let dt = self.scene.dt_s;
        if let Some(tethers) = &mut self.tethers {
            tethers.solve(&state.positions, &mut self.point_velocity);
        }
        if self.scene.integrator == Integrator::Ros2 {
            // ROS2's second stage at X^n + dt k1, then the points' step velocity
            // 3/2 k1 + 1/2 k2 with (I + h M K_t) k2 = U(X^n + dt k1) - 2 k1.
            std::mem::swap(&mut self.first_stage, &mut self.point_velocity);
            std::mem::swap(&mut self.marker_first_stage, &mut self.marker_velocity);
            advance(
                &state.positions,
                &self.first_stage,
                dt,
                &mut self.new_positions,
            );
            if let Some(markers) = &state.markers {
                advance(
                    markers,
                    &self.marker_first_stage,
                    dt,
                    &mut self.marker_stage,
                );
            }
            let stage = std::mem::take(&mut self.new_positions);
            let marker_stage = std::mem::take(&mut self.marker_stage);
            let second = self.stage_velocity(
                &stage,
                state.markers.as_ref().map(|_| marker_stage.as_slice()),
                None,
            );
            self.new_positions = stage;
            self.marker_stage = marker_stage;
            second.map_err(|e| fail(e.into()))?;
            for (u, k1) in self.point_velocity.iter_mut().zip(&self.first_stage) {
                *u = [u[0] - 2.0 * k1[0], u[1] - 2.0 * k1[1], u[2] - 2.0 * k1[2]];
            }
            if let Some(tethers) = &mut self.tethers {
                tethers.solve(&state.positions, &mut self.point_velocity);
            }
            for (u, k1) in self.point_velocity.iter_mut().zip(&self.first_stage) {
                *u = [
                    1.5 * k1[0] + 0.5 * u[0],
                    1.5 * k1[1] + 0.5 * u[1],
                    1.5 * k1[2] + 0.5 * u[2],
                ];
            }
            // The markers, where W vanishes, take Heun's step (V1 + V2) / 2.
            for (v, v1) in self
                .marker_velocity
                .iter_mut()
                .zip(&self.marker_first_stage)
            {
                *v = [
                    0.5 * (v1[0] + v[0]),
                    0.5 * (v1[1] + v[1]),
                    0.5 * (v1[2] + v[2]),
                ];
            }
        }
        // Move the points with their step velocity, checking each.
        let limit_h = self.scene.max_step_fraction_of_h;
        let mut worst = (0usize, 0.0f64);
        for (k, u) in self.point_velocity.iter().enumerate() {
            let speed = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            if !speed.is_finite() {
                return Err(fail(Tripped::NonFinite { point: k }));
            }
            if speed > worst.1 {
                worst = (k, speed);
            }
        }
        advance(
            &state.positions,
            &self.point_velocity,
            dt,
            &mut self.new_positions,
        );
        let moved_h = worst.1 * dt / self.grid.h;
        if moved_h > limit_h {
            return Err(fail(Tripped::FastPoint {
                point: worst.0,
                moved_h,
                limit_h,
            }));
        }
        // The tan law's domain at X^{n+1}, so that a failing step keeps a state inside it.
        check_domain(&self.scene.spring, &self.links, &self.new_positions)
            .map_err(|e| fail(e.into()))?;
        // The advective CFL check on u^{n+1}: the check above sees only the points.
        if self.scene.advection {
            let (cell, speed) = max_speed_cell(&self.velocity_scratch, self.grid.m);
            let cfl = speed * dt / self.grid.h;
            if cfl > MAX_CFL || cfl.is_nan() {
                return Err(fail(Tripped::FastFluid {
                    cell,
                    cfl,
                    limit_h: MAX_CFL,
                }));
            }
        }
        if let Some(markers) = &mut state.markers {
            advance(markers, &self.marker_velocity, dt, &mut self.marker_stage);
            std::mem::swap(markers, &mut self.marker_stage);
        }
        // Accept the step.
        std::mem::swap(&mut state.positions, &mut self.new_positions);
        if let Some(u) = &mut state.velocity {
            std::mem::swap(u, &mut self.velocity_scratch);
        }
        state.step += 1;
        state.time = state.step as f64 * dt;
        self.last = StepSummary {
            elastic_energy: energy,
            max_speed: worst.1,
        };
        Ok(())
    }
}

/// X + dt U into `out`, point by point (cm).
fn advance(positions: &[[f64; 3]], velocities: &[[f64; 3]], dt: f64, out: &mut [[f64; 3]]) {
    for ((x, u), new) in positions.iter().zip(velocities).zip(out) {
        *new = [x[0] + dt * u[0], x[1] + dt * u[1], x[2] + dt * u[2]];
    }
}

/// The cell (i, j, k) of the largest |u| on an m^3 grid (index (i * m + j) * m + k), and |u|;
/// a non-finite |u| wins.
fn max_speed_cell(u: &[Vec<f64>; 3], m: usize) -> ([usize; 3], f64) {
    let mut worst = (0usize, 0.0f64);
    for (n, ((a, b), c)) in u[0].iter().zip(&u[1]).zip(&u[2]).enumerate() {
        let s2 = a * a + b * b + c * c;
        if s2 > worst.1 || s2.is_nan() {
            worst = (n, s2);
            if !s2.is_finite() {
                break;
            }
        }
    }
    let n = worst.0;
    ([n / (m * m), (n / m) % m, n % m], worst.1.sqrt())
}
