//! Spreading (4.9) and interpolation (4.13) between the Lagrangian points and the periodic grid.
//!
//! In the paper's scheme both use the same positions X^n within a step, so the stencils are
//! computed once per step by [`Stencils::update`] and reused for [`Stencils::spread`] and
//! [`Stencils::interpolate`].

use super::kernel::Stencil;
use super::{Footprint, Grid};
use crate::physics::pool::{part, Pool, SharedSlice};

/// The stencils of all IB points at one configuration X^n, and the grid they live on.
///
/// Owns its storage: after the first [`Stencils::update`] with a given number of points, later
/// updates, spreads and interpolations allocate nothing.
#[derive(Debug, Clone)]
pub struct Stencils {
    grid: Grid,
    stencils: Vec<Stencil>,
}

impl Stencils {
    /// Empty stencils on `grid`; call [`Stencils::update`] before spreading.
    pub fn new(grid: Grid) -> Stencils {
        Stencils {
            grid,
            stencils: Vec::new(),
        }
    }

    /// The grid the stencils refer to.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Number of points of the last update.
    pub fn len(&self) -> usize {
        self.stencils.len()
    }

    /// True if no points have been set.
    pub fn is_empty(&self) -> bool {
        self.stencils.is_empty()
    }

    /// Recomputes the stencils for the positions X_k (cm). Positions may lie anywhere: they
    /// are wrapped onto the periodic grid. Reuses the storage of earlier updates.
    pub fn update(&mut self, positions: &[[f64; 3]]) {
        let grid = self.grid;
        self.stencils.clear();
        self.stencils
            .extend(positions.iter().map(|&x| Stencil::new(&grid, x)));
    }

    /// Spreading (4.9): f(x) = sum_k F_k delta_h(x - X_k) on every grid point x, with
    /// delta_h = phi phi phi / h^3 (4.10). `forces` are the point forces F_k (dyne, not
    /// densities: 4.3), in the order of the positions of the last update; `field` receives the
    /// force density f (dyne/cm^3), one `Vec` of length m^3 per component. `field` is zeroed
    /// first.
    ///
    /// Total force and torque are conserved: sum_x f h^3 = sum_k F_k, and
    /// sum_x x × f h^3 = sum_k X_k × F_k when no stencil crosses the periodic seam.
    pub fn spread(&self, forces: &[[f64; 3]], field: &mut [Vec<f64>; 3]) {
        assert_eq!(forces.len(), self.stencils.len(), "one force per IB point");
        for component in field.iter_mut() {
            assert_eq!(component.len(), self.grid.len(), "field is not m^3");
            component.fill(0.0);
        }
        self.spread_add(forces, field);
    }

    /// Adds the columns (x, y) that the stencils touch to `footprint`: the support of a spread
    /// force, and every grid value an interpolation reads, lies on these z lines.
    pub fn add_to_footprint(&self, footprint: &mut Footprint) {
        assert_eq!(footprint.m(), self.grid.m, "footprint of another grid");
        for s in &self.stencils {
            for &i in &s.index[0] {
                for &j in &s.index[1] {
                    footprint.insert(i, j);
                }
            }
        }
    }

    /// Like [`Stencils::spread`], but adds the force density to `field` instead of zeroing it
    /// first. Spreading onto a field that is zero on the stencils' footprint
    /// ([`Stencils::add_to_footprint`], cleared by [`Footprint::zero`]) and everywhere else
    /// gives the same field as [`Stencils::spread`].
    pub fn spread_add(&self, forces: &[[f64; 3]], field: &mut [Vec<f64>; 3]) {
        assert_eq!(forces.len(), self.stencils.len(), "one force per IB point");
        let m = self.grid.m;
        for component in field.iter() {
            assert_eq!(component.len(), self.grid.len(), "field is not m^3");
        }
        let inv_h3 = 1.0 / (self.grid.h * self.grid.h * self.grid.h);
        for (s, force) in self.stencils.iter().zip(forces) {
            let scaled = force.map(|f| f * inv_h3);
            s.visit(m, |p, w| {
                for (component, f) in field.iter_mut().zip(scaled) {
                    component[p] += w * f;
                }
            });
        }
    }

    /// [`Stencils::spread_add`] on the threads of `pool`: thread t writes the grid planes x with
    /// x mod threads = t, adding the points in their order, so every grid value is the same sum
    /// in the same order as on one thread, bit for bit.
    pub fn spread_add_on(&self, pool: &Pool, forces: &[[f64; 3]], field: &mut [Vec<f64>; 3]) {
        assert_eq!(forces.len(), self.stencils.len(), "one force per IB point");
        let m = self.grid.m;
        for component in field.iter() {
            assert_eq!(component.len(), self.grid.len(), "field is not m^3");
        }
        let threads = pool.threads();
        let inv_h3 = 1.0 / (self.grid.h * self.grid.h * self.grid.h);
        let fields = field.each_mut().map(|c| SharedSlice::new(c));
        pool.run(&|t| {
            for (s, force) in self.stencils.iter().zip(forces) {
                let scaled = force.map(|f| f * inv_h3);
                for (&i, &wx) in s.index[0].iter().zip(&s.weight[0]) {
                    if i % threads != t {
                        continue;
                    }
                    for (&j, &wy) in s.index[1].iter().zip(&s.weight[1]) {
                        let row = (i * m + j) * m;
                        let wxy = wx * wy;
                        for (component, f) in fields.iter().zip(scaled) {
                            // SAFETY: plane x = i belongs to thread t alone.
                            let line = unsafe { component.slice(row..row + m) };
                            for (&k, &wz) in s.index[2].iter().zip(&s.weight[2]) {
                                line[k] += wxy * wz * f;
                            }
                        }
                    }
                }
            }
        });
    }

    /// [`Stencils::interpolate`] on the threads of `pool`, the points split between them: bitwise
    /// the same velocities.
    pub fn interpolate_on(&self, pool: &Pool, field: &[Vec<f64>; 3], velocities: &mut [[f64; 3]]) {
        assert_eq!(
            velocities.len(),
            self.stencils.len(),
            "one velocity per IB point"
        );
        let threads = pool.threads();
        let n = velocities.len();
        let shared = SharedSlice::new(velocities);
        pool.run(&|t| {
            let range = part(n, t, threads);
            // SAFETY: the parts are disjoint.
            let out = unsafe { shared.slice(range.clone()) };
            self.interpolate_range(range.start, field, out);
        });
    }

    /// Interpolation (4.13): U_k = sum_x u(x) delta_h(x - X_k) h^3, the velocity of each point
    /// (cm/s) from the grid velocity `field` (cm/s). Writes one vector per point into
    /// `velocities`, in the order of the positions of the last update.
    ///
    /// Interpolation is the adjoint of spreading: <S F, u> h^3 = <F, J u>.
    pub fn interpolate(&self, field: &[Vec<f64>; 3], velocities: &mut [[f64; 3]]) {
        assert_eq!(
            velocities.len(),
            self.stencils.len(),
            "one velocity per IB point"
        );
        self.interpolate_range(0, field, velocities);
    }

    /// Interpolation at the points first.. first + velocities.len().
    fn interpolate_range(&self, first: usize, field: &[Vec<f64>; 3], velocities: &mut [[f64; 3]]) {
        let m = self.grid.m;
        for component in field {
            assert_eq!(component.len(), self.grid.len(), "field is not m^3");
        }
        let stencils = &self.stencils[first..first + velocities.len()];
        for (s, velocity) in stencils.iter().zip(velocities.iter_mut()) {
            let mut sum = [0.0; 3];
            s.visit(m, |p, w| {
                for (acc, component) in sum.iter_mut().zip(field) {
                    *acc += w * component[p];
                }
            });
            *velocity = sum;
        }
    }
}
