//! The stability estimate of the explicit IB step (docs/model.md).
//!
//! At the paper's Reynolds number the step is forward Euler on dX/dt = M F(X), with M = J L^-1 S
//! the IB mobility (spread, Stokes solve, interpolate) and F = -K dX near a configuration, K the
//! springs' Hessian. Forward Euler is stable while dt < 2 / lambda_max(M K). M is symmetric
//! positive semi-definite (interpolation is the adjoint of spreading), so M K has the real
//! eigenvalues of M^1/2 K M^1/2, and a power iteration on M K finds lambda_max. With inertia the
//! fluid adds a memory of relative size rho h^2 / (mu dt) ~ 1e-5, which this estimate neglects.

use serde::Serialize;

use crate::physics::elastic::add_hessian_product;
use crate::physics::fluid::{FluidParams, FluidSolver, Precision};
use crate::physics::ib::Stencils;
use crate::physics::lattice::LinkKind;
use crate::physics::model::{Model, State};
use crate::physics::param::ParamError;

/// A spring that carries much of the fastest mode's energy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StiffSpring {
    /// "link 123 (outer 1-start, points 4-5)" or "axis spring of point 600".
    pub description: String,
    /// Its share of the mode's elastic energy.
    pub energy_share: f64,
}

/// The estimate: the largest eigenvalue of M K, the largest stable dt, the stiffest springs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StabilityEstimate {
    /// lambda_max(M K) (1/s).
    pub lambda_max_per_s: f64,
    /// 2 / lambda_max (s).
    pub max_stable_dt_s: f64,
    /// The scene's dt divided by the largest stable one.
    pub dt_ratio: f64,
    /// Power iterations used.
    pub iterations: usize,
    /// The springs that carry most of the fastest mode's energy, largest first.
    pub stiffest: Vec<StiffSpring>,
}

impl StabilityEstimate {
    /// Refuses a dt beyond this estimate (the one stability refusal of `whirl simulate` and
    /// `whirl run`): a [`ParamError`] on `dt_s` naming the estimate, lambda_max, the three
    /// stiffest springs with their share of the fastest mode's energy, and the fixes, the last
    /// one `run_anyway` (how the caller lets an unstable dt run).
    pub fn refuse_unstable(&self, dt_s: f64, run_anyway: &str) -> Result<(), ParamError> {
        if self.dt_ratio <= 1.0 {
            return Ok(());
        }
        let names: Vec<String> = self
            .stiffest
            .iter()
            .take(3)
            .map(|s| format!("{} ({:.0} %)", s.description, 100.0 * s.energy_share))
            .collect();
        Err(ParamError::new(
            "dt_s",
            format!("{dt_s:e}"),
            format!(
                "must be below the estimated largest stable dt {:.3e} s, and is {:.2} times it \
                 (lambda_max {:.3e} /s); the stiffest springs: {}; lower dt_s below {:.3e} s or \
                 the stiffness (lattice.axis_stiffness_per_s0, lattice.stiffness_dyne_per_cm), \
                 or {run_anyway}",
                self.max_stable_dt_s,
                self.dt_ratio,
                self.lambda_max_per_s,
                names.join("; "),
                self.max_stable_dt_s,
            ),
        ))
    }
}

/// Estimates the largest stable dt of `model`'s scene at `state` by `iterations` power
/// iterations (40 to 100 are enough: the leading eigenvalues of the many similar axis springs
/// cluster, so the value converges long before the vector does).
pub fn estimate(
    model: &Model,
    state: &State,
    iterations: usize,
) -> Result<StabilityEstimate, ParamError> {
    let grid = model.grid;
    let mut stokes = FluidSolver::new(
        grid,
        FluidParams {
            mu: model.scene.viscosity_poise,
            rho: 0.0,
            dt: 0.0,
            inertia: false,
            advection: false,
            precision: Precision::Double,
        },
    )?;
    let mut stencils = Stencils::new(grid);
    stencils.update(&state.positions);
    let n = state.positions.len();
    let (links, axis) = model.springs();
    // An integrator that takes the axis springs implicitly is limited by the lattice alone.
    let axis = if model.scene.integrator.tethers_implicit() {
        &[]
    } else {
        axis
    };
    let law = model.spring_law();
    // A deterministic start vector, so estimates are reproducible.
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut v: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            std::array::from_fn(|_| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
        })
        .collect();
    let norm = |v: &[[f64; 3]]| v.iter().flatten().map(|c| c * c).sum::<f64>().sqrt();
    let mut kv = vec![[0.0; 3]; n];
    let mut field = [
        vec![0.0; grid.len()],
        vec![0.0; grid.len()],
        vec![0.0; grid.len()],
    ];
    let mut u = field.clone();
    let mut lambda = 0.0;
    let iterations = iterations.max(1);
    for _ in 0..iterations {
        let s = norm(&v);
        v.iter_mut().flatten().for_each(|c| *c /= s);
        kv.fill([0.0; 3]);
        add_hessian_product(law, links, axis, &state.positions, &v, &mut kv);
        stencils.spread(&kv, &mut field);
        stokes.solve(&field, &mut u);
        stencils.interpolate(&u, &mut v);
        lambda = norm(&v);
    }
    // The mode's energy in each spring, as a share of v . K v.
    let mut shares: Vec<(f64, String)> = Vec::with_capacity(links.len() + axis.len());
    let total: f64 = {
        kv.fill([0.0; 3]);
        add_hessian_product(law, links, axis, &state.positions, &v, &mut kv);
        v.iter()
            .zip(&kv)
            .map(|(a, b)| a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
            .sum::<f64>()
            .abs()
    };
    let mut one = vec![[0.0; 3]; n];
    for (i, l) in links.iter().enumerate() {
        let e = link_energy(model, state, &v, &mut one, std::slice::from_ref(l), &[]);
        shares.push((e, describe_link(i, l.kind, l.k1, l.k2)));
    }
    for a in axis {
        let e = link_energy(model, state, &v, &mut one, &[], std::slice::from_ref(a));
        shares.push((
            e,
            format!(
                "axis spring of point {} (stiffness {:.3e} dyne/cm)",
                a.point, a.stiffness
            ),
        ));
    }
    shares.sort_by(|a, b| b.0.total_cmp(&a.0));
    let dt_max = 2.0 / lambda;
    Ok(StabilityEstimate {
        lambda_max_per_s: lambda,
        max_stable_dt_s: dt_max,
        dt_ratio: model.scene.dt_s / dt_max,
        iterations,
        stiffest: shares
            .into_iter()
            .take(5)
            .map(|(e, description)| StiffSpring {
                description,
                energy_share: if total > 0.0 { e / total } else { 0.0 },
            })
            .collect(),
    })
}

/// The mode's quadratic form dv . K_l dv over the given springs alone (twice their energy), so
/// that the shares add up to v . K v.
fn link_energy(
    model: &Model,
    state: &State,
    v: &[[f64; 3]],
    scratch: &mut [[f64; 3]],
    links: &[crate::physics::lattice::Link],
    axis: &[crate::physics::lattice::AxisSpring],
) -> f64 {
    let touched: Vec<usize> = links
        .iter()
        .flat_map(|l| [l.k1 as usize, l.k2 as usize])
        .chain(axis.iter().map(|a| a.point as usize))
        .collect();
    for &k in &touched {
        scratch[k] = [0.0; 3];
    }
    add_hessian_product(
        model.spring_law(),
        links,
        axis,
        &state.positions,
        v,
        scratch,
    );
    touched
        .iter()
        .map(|&k| v[k][0] * scratch[k][0] + v[k][1] * scratch[k][1] + v[k][2] * scratch[k][2])
        .sum::<f64>()
}

fn describe_link(i: usize, kind: LinkKind, k1: u32, k2: u32) -> String {
    match kind {
        LinkKind::InLayer { layer, offset } => {
            format!("link {i} ({layer:?} layer, {offset}-start, points {k1}-{k2})")
        }
        LinkKind::InterLayer { offset } => {
            format!("link {i} (inter-layer P{offset:+}, points {k1}-{k2})")
        }
    }
}
