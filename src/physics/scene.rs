//! A scene: the physical and numerical setup of one run (box, grid, fluid, lattice, spring law,
//! motor, initial bend, optional fluid markers, scheme switches, guard). Parameters carry their
//! units in their names; the defaults are the paper's Tables 1 and 3.

use serde::{Deserialize, Serialize};

use crate::physics::elastic::SpringLaw;
use crate::physics::fluid::Precision;
use crate::physics::integrator::Integrator;
use crate::physics::lattice::LatticeParams;
use crate::physics::param::{require_non_negative, require_positive, ParamError};

/// Passive fluid markers (Figs. 10-12) on a cylinder around the filament.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MarkerParams {
    /// Distance of the markers from the filament axis (nm).
    pub radius_nm: f64,
    /// Markers around each ring.
    pub around: usize,
    /// Rings, evenly spaced from the base to the tip of the straight filament.
    pub along: usize,
}

/// The scene of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// Grid cells per side, m. Default 64 (Table 3).
    pub grid: usize,
    /// Side of the periodic cubic box (nm). Default 460 nm = 20 filament diameters (Table 3).
    pub box_nm: f64,
    /// Time step dt (s). Default 5e-6 s (Table 3).
    pub dt_s: f64,
    /// Fluid viscosity mu (poise). Default 0.01 (Table 1).
    pub viscosity_poise: f64,
    /// Fluid density rho (g/cm^3). Default 1 (Table 1).
    pub density_g_per_cm3: f64,
    /// Keep the time derivative of (4.11): the paper's scheme. Off: steady Stokes each step
    /// (the paper's effective regime at Re ~ 5e-9), and the state carries no fluid velocity.
    pub inertia: bool,
    /// Keep the upwind advection term of (4.11) (requires inertia). Default on: the paper's scheme.
    pub advection: bool,
    /// The lattice.
    pub lattice: LatticeParams,
    /// The spring law of the lattice's links. Default linear (4.6).
    pub spring: SpringLaw,
    /// Motor force c on each outer motor point (dyne), (2.2): F_mot = c T_mot. Not given in the
    /// paper (Table 2's frequencies are outputs); about 2.3e-12 dyne gives 2.8 Hz here.
    pub motor_force_dyne: f64,
    /// Curvature of the initial bend of the free part (1/nm), applied with the bend map of
    /// section 5 above the motor; 0 for a straight filament. The paper does not state its
    /// initial bend; 8.6e-4 /nm deflects the tip by about one diameter.
    pub initial_bend_per_nm: f64,
    /// Where the filament sits: its axis passes through the box's centre in x and y, and its
    /// middle is at the box's centre in z, moved by this offset (nm). The box is periodic, so an
    /// offset can put the filament across the boundary.
    pub offset_nm: [f64; 3],
    /// Fluid markers, if the scene has any.
    pub markers: Option<MarkerParams>,
    /// Steps between two diagnostic samples. Default 200 (1 ms at the paper's dt).
    pub diagnostics_every: usize,
    /// Simulated time between two diagnostic samples (s), in place of `diagnostics_every`: the
    /// cadence is then diagnostics_every_s / dt_s steps, which must be a whole number, so runs
    /// at different dt_s sample at the same times (a dt ladder compares like with like).
    /// Default: none (`diagnostics_every` steps). Left out of the scene's JSON when none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diagnostics_every_s: Option<f64>,
    /// The floating-point type of the fluid solver's transforms: "f64" (default) or "f32"
    /// (mixed precision: grid fields, forces and positions stay f64; about 1.4 to 2 times
    /// faster transforms, and the error it adds is measured by studies/precision.toml). Left
    /// out of the scene's JSON when "f64", so the keys of f64 runs do not change.
    #[serde(skip_serializing_if = "Precision::is_double")]
    pub transform_precision: Precision,
    /// The time integrator: "explicit" (default, the paper's scheme), "implicit-tethers" (the
    /// motor's axis springs linearly implicit through the fluid, so dt is limited by the
    /// lattice alone) or "ros2" (the same, second order, steady Stokes only): see
    /// docs/integrators.md. Left out of the scene's JSON when "explicit", so the keys of
    /// explicit runs do not change.
    #[serde(skip_serializing_if = "Integrator::is_explicit")]
    pub integrator: Integrator,
    /// The guard stops a run when a point moves more than this fraction of h in one step.
    /// Default 0.25: the 4-point kernel is smooth over h, and a stable run at the paper's dt
    /// moves points by about 1e-3 h per step.
    pub max_step_fraction_of_h: f64,
    /// Run even if dt_s exceeds the stability estimate (the largest eigenvalue of the IB
    /// mobility times the springs' Hessian, docs/model.md). Default false: `whirl run`
    /// refuses such a run stage before its first step, as `whirl simulate` does without
    /// `--force`. The guard still stops a forced run that blows up. Not physics: it is left out
    /// of a run's key (and out of the scene's JSON when false).
    #[serde(skip_serializing_if = "is_false")]
    pub allow_unstable_dt: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

/// Points closer than this fraction of h in the initial state, though more than h apart in the
/// straight lattice, mean the initial bend folds the filament onto itself.
pub const FOLD_FRACTION_OF_H: f64 = 0.5;

impl Default for Scene {
    fn default() -> Self {
        Scene {
            grid: 64,
            box_nm: 460.0,
            dt_s: 5e-6,
            viscosity_poise: 0.01,
            density_g_per_cm3: 1.0,
            inertia: true,
            advection: true,
            lattice: LatticeParams::default(),
            spring: SpringLaw::Linear,
            motor_force_dyne: 2.3e-12,
            initial_bend_per_nm: 0.0,
            offset_nm: [0.0; 3],
            markers: None,
            diagnostics_every: 200,
            diagnostics_every_s: None,
            transform_precision: Precision::Double,
            integrator: Integrator::Explicit,
            max_step_fraction_of_h: 0.25,
            allow_unstable_dt: false,
        }
    }
}

impl Scene {
    /// The paper's Stokes-mode scene: as [`Scene::default`] with inertia and advection off.
    pub fn stokes() -> Scene {
        Scene {
            inertia: false,
            advection: false,
            ..Scene::default()
        }
    }

    /// The fluid step's parameters (4.11)-(4.12) of this scene.
    pub fn fluid_params(&self) -> crate::physics::fluid::FluidParams {
        crate::physics::fluid::FluidParams {
            mu: self.viscosity_poise,
            rho: self.density_g_per_cm3,
            dt: self.dt_s,
            inertia: self.inertia,
            advection: self.advection,
            precision: self.transform_precision,
        }
    }

    /// Checks every parameter; the error names the parameter and what would be valid.
    ///
    /// Beyond the ranges of single parameters, two choices about resolution:
    ///
    /// - A grid so coarse that the mesh width h = box_nm / grid exceeds the filament's outer
    ///   radius is not refused but warned about ([`Scene::warnings`]): the run is stable and
    ///   cheap, which is what quick studies on 32^3 in the paper's box want, but the 4-point
    ///   kernel smears each point over more than two diameters, the two layers and the motor's
    ///   torque arm are not resolved, and the results (hydrodynamic radius, frequencies)
    ///   measure the grid rather than the filament.
    /// - An initial bend that folds the filament is refused (error on `initial_bend_per_nm`):
    ///   when two points that are more than h apart in the straight lattice come within
    ///   [`FOLD_FRACTION_OF_H`] h of each other in the bent initial state (the inner side of the
    ///   bend collapses through the centre of curvature, or the free part wraps onto itself),
    ///   the springs start far outside their rest lengths and the kernel cannot separate the
    ///   points.
    pub fn validate(&self) -> Result<(), ParamError> {
        require_positive("dt_s", self.dt_s)?;
        require_positive("viscosity_poise", self.viscosity_poise)?;
        require_positive("density_g_per_cm3", self.density_g_per_cm3)?;
        require_positive("box_nm", self.box_nm)?;
        crate::physics::ib::Grid::new(self.grid, crate::physics::units::nm(self.box_nm))?;
        self.check_fits_in_memory()?;
        if self.advection && !self.inertia {
            return Err(ParamError::new(
                "advection",
                true,
                "requires inertia = true (advection is part of the inertial term of (4.11))",
            ));
        }
        if self.integrator == Integrator::Ros2 && self.inertia {
            return Err(ParamError::new(
                "integrator",
                "ros2",
                "needs a steady Stokes scene (inertia = false): with inertia the fluid velocity is part of the state, which the two-stage step does not advance; use \"implicit-tethers\" with inertia",
            ));
        }
        self.lattice.validate()?;
        self.spring.validate()?;
        if !self.motor_force_dyne.is_finite() {
            return Err(ParamError::new(
                "motor_force_dyne",
                self.motor_force_dyne,
                "must be a finite number",
            ));
        }
        if !self.initial_bend_per_nm.is_finite() {
            return Err(ParamError::new(
                "initial_bend_per_nm",
                self.initial_bend_per_nm,
                "must be a finite number",
            ));
        }
        if self.diagnostics_every == 0 {
            return Err(ParamError::new(
                "diagnostics_every",
                0,
                "must be at least 1 step",
            ));
        }
        if let Some(every_s) = self.diagnostics_every_s {
            require_positive("diagnostics_every_s", every_s)?;
            let steps = every_s / self.dt_s;
            let whole = steps.round();
            if whole < 1.0 || (steps - whole).abs() > 1e-6 * whole {
                return Err(ParamError::new(
                    "diagnostics_every_s",
                    every_s,
                    format!(
                        "must be a whole number (at least 1) of steps of dt_s = {:e} s, but is {steps:.4} steps; use {:e} s, or give diagnostics_every (steps) instead",
                        self.dt_s,
                        whole.max(1.0) * self.dt_s
                    ),
                ));
            }
        }
        require_positive("max_step_fraction_of_h", self.max_step_fraction_of_h)?;
        let length_nm = self.lattice.rise_nm * (self.lattice.subunits_per_layer - 1) as f64;
        let footprint = length_nm + 4.0 * self.box_nm / self.grid.max(1) as f64;
        if footprint >= self.box_nm || 2.0 * self.lattice.outer_radius_nm >= self.box_nm / 2.0 {
            return Err(ParamError::new(
                "box_nm",
                self.box_nm,
                format!("must exceed the filament's length plus the kernel's support ({footprint:.1} nm) so it does not touch its periodic image"),
            ));
        }
        if self.offset_nm.iter().any(|c| !c.is_finite()) {
            return Err(ParamError::new(
                "offset_nm",
                format!("{:?}", self.offset_nm),
                "must be three finite numbers",
            ));
        }
        if self.initial_bend_per_nm != 0.0 {
            self.check_bend_does_not_fold("initial_bend_per_nm", self.initial_bend_per_nm)?;
        }
        if let Some(m) = &self.markers {
            require_non_negative("markers.radius_nm", m.radius_nm)?;
            if m.around == 0 || m.along == 0 {
                return Err(ParamError::new(
                    "markers",
                    format!("around = {}, along = {}", m.around, m.along),
                    "around and along must be at least 1",
                ));
            }
            if m.radius_nm >= self.box_nm / 2.0 {
                return Err(ParamError::new(
                    "markers.radius_nm",
                    m.radius_nm,
                    format!("must be less than half the box, {} nm", self.box_nm / 2.0),
                ));
            }
        }
        Ok(())
    }

    /// Steps between two diagnostic samples: diagnostics_every_s / dt_s (validated to be a whole
    /// number) if given, else diagnostics_every.
    pub fn sample_every(&self) -> u64 {
        match self.diagnostics_every_s {
            Some(every_s) => ((every_s / self.dt_s).round() as u64).max(1),
            None => self.diagnostics_every.max(1) as u64,
        }
    }

    /// What is allowed but probably not meant, one sentence each (what, why, what to change):
    /// `whirl simulate`, `whirl run` and `whirl plan` print them. Today: a mesh width above the
    /// filament's outer radius.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let h_nm = self.box_nm / self.grid as f64;
        if h_nm > self.lattice.outer_radius_nm {
            out.push(format!(
                "grid = {} is coarser than the filament: the mesh width h = box_nm / grid = {h_nm:.2} nm exceeds its outer radius {} nm, so the kernel does not resolve the filament and the results measure the grid; use grid >= {} for box_nm = {}",
                self.grid,
                self.lattice.outer_radius_nm,
                min_grid(self.box_nm / self.lattice.outer_radius_nm),
                self.box_nm
            ));
        }
        out
    }

    /// The fold check of [`Scene::validate`], also used for a perturb stage's bend (parameter
    /// `name`, curvature `bend_per_nm` applied to the straight lattice): the bent points against
    /// the straight lattice's, pairwise (the filament has a few thousand points at most).
    pub fn check_bend_does_not_fold(&self, name: &str, bend_per_nm: f64) -> Result<(), ParamError> {
        let h_nm = self.box_nm / self.grid as f64;
        let lattice = crate::physics::lattice::Lattice::build(&self.lattice)?;
        let kappa = bend_per_nm / crate::physics::units::nm(1.0);
        let z_m = lattice.motor_top();
        let bent: Vec<[f64; 3]> = lattice
            .positions
            .iter()
            .map(|&p| {
                if p[2] > z_m {
                    let b = crate::physics::elastic::moduli::bend_point(
                        [p[0], p[1], p[2] - z_m],
                        kappa,
                    );
                    [b[0], b[1], b[2] + z_m]
                } else {
                    p
                }
            })
            .collect();
        let h = crate::physics::units::nm(h_nm);
        let near = FOLD_FRACTION_OF_H * h;
        let dist = |a: &[f64; 3], b: &[f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let mut worst: Option<(usize, usize, f64, f64)> = None;
        for i in 0..bent.len() {
            for j in i + 1..bent.len() {
                let d = dist(&bent[i], &bent[j]);
                if d < near && !matches!(worst, Some(w) if w.2 <= d) {
                    let d0 = dist(&lattice.positions[i], &lattice.positions[j]);
                    if d0 > h {
                        worst = Some((i, j, d, d0));
                    }
                }
            }
        }
        if let Some((i, j, d, d0)) = worst {
            let free_nm = (lattice.length() - z_m) / crate::physics::units::nm(1.0);
            return Err(ParamError::new(
                name,
                bend_per_nm,
                format!(
                    "folds the filament: points {i} and {j}, {:.2} nm apart in the straight lattice, come within {:.3} nm (< {FOLD_FRACTION_OF_H} h = {:.2} nm) of each other when bent; use a smaller |{name}| (the inner side collapses at 1 / outer_radius_nm = {:.4} /nm, the {free_nm:.1} nm free part closes a circle at {:.4} /nm)",
                    d0 / crate::physics::units::nm(1.0),
                    d / crate::physics::units::nm(1.0),
                    FOLD_FRACTION_OF_H * h_nm,
                    1.0 / self.lattice.outer_radius_nm,
                    std::f64::consts::TAU / free_nm
                ),
            ));
        }
        Ok(())
    }
}

/// A lower bound of the bytes a model allocates per grid cell: twelve float64 values (the fluid
/// velocity, the force density and their spectra). Measured: about 115 bytes per cell at 64^3
/// (maximum resident size of `whirl simulate --steps 1`, both schemes), so a scene refused by
/// [`Scene::check_fits_in_memory`] cannot fit.
pub const MIN_BYTES_PER_CELL: u64 = 96;

impl Scene {
    /// The memory a model of this scene needs at least, in bytes: grid^3 cells of
    /// [`MIN_BYTES_PER_CELL`] (saturating).
    pub fn min_memory_bytes(&self) -> u64 {
        (self.grid as u64)
            .checked_pow(3)
            .and_then(|cells| cells.checked_mul(MIN_BYTES_PER_CELL))
            .unwrap_or(u64::MAX)
    }

    /// Refuses a grid whose fields cannot fit in this machine's memory (the kernel's total RAM;
    /// not checked where that cannot be read), before anything allocates or
    /// writes: an allocation failure would abort the process instead of reporting.
    fn check_fits_in_memory(&self) -> Result<(), ParamError> {
        let Some(total) = machine_memory_bytes() else {
            return Ok(());
        };
        let need = self.min_memory_bytes();
        if need <= total {
            return Ok(());
        }
        let gib = |b: u64| b as f64 / f64::from(1u32 << 30);
        let largest = ((total / MIN_BYTES_PER_CELL) as f64).cbrt().floor() as usize;
        Err(ParamError::new(
            "grid",
            self.grid,
            format!(
                "needs at least {:.1} GiB ({MIN_BYTES_PER_CELL} bytes per cell of grid^3), more \
                 than this machine's memory, {:.1} GiB (MemTotal, the kernel's total RAM); use grid <= {} \
                 here, or run it on a machine with more memory",
                gib(need),
                gib(total),
                largest - largest % 2
            ),
        ))
    }
}

/// This machine's memory in bytes (the kernel's `sysinfo` total RAM, what `MemTotal` of
/// `/proc/meminfo` shows), if the system call answers: a query of the kernel, not of the file
/// system, which the physics does not touch.
fn machine_memory_bytes() -> Option<u64> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: `sysinfo` fills the zeroed struct it is given and touches nothing else.
        let mut info: libc::sysinfo = unsafe { std::mem::zeroed() };
        if unsafe { libc::sysinfo(&mut info) } != 0 {
            return None;
        }
        (info.totalram as u64).checked_mul(u64::from(info.mem_unit))
    }
    #[cfg(not(target_os = "linux"))]
    {
        None
    }
}

/// The smallest even grid (the FFT needs an even m) of at least `cells` cells.
fn min_grid(cells: f64) -> usize {
    let m = cells.ceil() as usize;
    m + m % 2
}
