//! Peskin's 4-point function phi of (4.10) and the per-point stencil of the smoothed delta
//! function delta_h(x) = phi(x_1 / h) phi(x_2 / h) phi(x_3 / h) / h^3.

use super::Grid;

/// Peskin's 4-point function (4.10), r in units of the mesh width h:
///
/// ```text
/// phi(r) = (3 - 2|r| + sqrt(1 + 4|r| - 4 r^2)) / 8    for |r| <= 1,
///          (5 - 2|r| - sqrt(-7 + 12|r| - 4 r^2)) / 8  for 1 <= |r| <= 2,
///          0                                          for |r| >= 2.
/// ```
///
/// For every real r it satisfies sum_j phi(r - j) = 1, sum_j (r - j) phi(r - j) = 0,
/// sum_j phi(r - j)^2 = 3/8 and sum_{j even} phi(r - j) = sum_{j odd} phi(r - j) = 1/2.
pub fn phi(r: f64) -> f64 {
    let a = r.abs();
    if a <= 1.0 {
        (3.0 - 2.0 * a + (1.0 + 4.0 * a - 4.0 * a * a).sqrt()) / 8.0
    } else if a < 2.0 {
        (5.0 - 2.0 * a - (-7.0 + 12.0 * a - 4.0 * a * a).sqrt()) / 8.0
    } else {
        0.0
    }
}

/// The four values phi(d + 1), phi(d), phi(d - 1), phi(d - 2) for d in [0, 1): the weights of the
/// grid points floor(r) - 1 .. floor(r) + 2 seen from r = floor(r) + d.
///
/// All four branches of (4.10) share one square root q = sqrt(1 + 4d - 4d^2):
/// phi(d + 1) = (3 - 2d - q) / 8, phi(d) = (3 - 2d + q) / 8, phi(d - 1) = (1 + 2d + q) / 8,
/// phi(d - 2) = (1 + 2d - q) / 8.
#[inline]
fn weights(d: f64) -> [f64; 4] {
    let q = (1.0 + 4.0 * d - 4.0 * d * d).sqrt();
    [
        (3.0 - 2.0 * d - q) / 8.0,
        (3.0 - 2.0 * d + q) / 8.0,
        (1.0 + 2.0 * d + q) / 8.0,
        (1.0 + 2.0 * d - q) / 8.0,
    ]
}

/// The support of delta_h(x - X) for one Lagrangian point X: along each axis alpha, the four
/// grid indices `index[alpha][q]` (already reduced modulo m) and their weights
/// `weight[alpha][q]` = phi(X_alpha / h - j_q), where j_q = floor(X_alpha / h) - 1 + q is the
/// unwrapped index. Each axis's weights sum to 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stencil {
    /// Grid indices per axis, in 0..m.
    pub index: [[usize; 4]; 3],
    /// Dimensionless weights phi per axis (the 1 / h^3 of delta_h is not included).
    pub weight: [[f64; 4]; 3],
}

impl Stencil {
    /// Calls `f(p, w)` for the 64 grid points of the stencil on a grid of `m` cells per side, in
    /// a fixed order (x, then y, then z), with p the flat index (i m + j) m + k and w the
    /// product of the three 1-D weights (without 1/h^3). Spreading and interpolation both walk
    /// the stencil this way, so they are adjoint by construction.
    #[inline(always)]
    pub fn visit(&self, m: usize, mut f: impl FnMut(usize, f64)) {
        for (&i, &wx) in self.index[0].iter().zip(&self.weight[0]) {
            for (&j, &wy) in self.index[1].iter().zip(&self.weight[1]) {
                let row = (i * m + j) * m;
                let wxy = wx * wy;
                for (&k, &wz) in self.index[2].iter().zip(&self.weight[2]) {
                    f(row + k, wxy * wz);
                }
            }
        }
    }

    /// The stencil of a point at `x` (cm). Any finite position is allowed: positions outside
    /// [0, L) are wrapped onto the periodic grid, so a point and its periodic images have the
    /// same indices (and the same weights up to the round-off of x mod L).
    pub fn new(grid: &Grid, x: [f64; 3]) -> Stencil {
        debug_assert!(
            x.iter().all(|c| c.is_finite()),
            "IB point position not finite: {x:?}"
        );
        let mut index = [[0usize; 4]; 3];
        let mut weight = [[0.0; 4]; 3];
        for alpha in 0..3 {
            let r = x[alpha] / grid.h;
            let floor = r.floor();
            weight[alpha] = weights(r - floor);
            let first = floor as i64 - 1;
            for (q, slot) in index[alpha].iter_mut().enumerate() {
                *slot = grid.wrap(first + q as i64);
            }
        }
        Stencil { index, weight }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// phi(r - j) for the 6 integers j around r: covers the whole support.
    fn shifted(r: f64) -> impl Iterator<Item = (i64, f64)> {
        let j0 = r.floor() as i64 - 2;
        (j0..j0 + 6).map(move |j| (j, r - j as f64))
    }

    proptest! {
        #[test]
        fn zeroth_moment_is_one(r in -50.0f64..50.0) {
            let s: f64 = shifted(r).map(|(_, d)| phi(d)).sum();
            prop_assert!((s - 1.0).abs() < 1e-14, "sum = {s}");
        }

        #[test]
        fn first_moment_vanishes(r in -50.0f64..50.0) {
            let s: f64 = shifted(r).map(|(_, d)| d * phi(d)).sum();
            prop_assert!(s.abs() < 1e-13, "first moment = {s}");
        }

        #[test]
        fn sum_of_squares_is_three_eighths(r in -50.0f64..50.0) {
            let s: f64 = shifted(r).map(|(_, d)| phi(d) * phi(d)).sum();
            prop_assert!((s - 0.375).abs() < 1e-14, "sum of squares = {s}");
        }

        #[test]
        fn even_and_odd_sums_are_one_half(r in -50.0f64..50.0) {
            let even: f64 = shifted(r).filter(|(j, _)| j % 2 == 0).map(|(_, d)| phi(d)).sum();
            let odd: f64 = shifted(r).filter(|(j, _)| j % 2 != 0).map(|(_, d)| phi(d)).sum();
            prop_assert!((even - 0.5).abs() < 1e-14, "even sum = {even}");
            prop_assert!((odd - 0.5).abs() < 1e-14, "odd sum = {odd}");
        }

        #[test]
        fn stencil_matches_phi(x in -3e-5f64..6e-5, y in -3e-5f64..6e-5, z in -3e-5f64..6e-5) {
            let grid = Grid::new(16, 1.15e-5).unwrap();
            let s = Stencil::new(&grid, [x, y, z]);
            for (alpha, c) in [x, y, z].into_iter().enumerate() {
                let r = c / grid.h;
                let first = r.floor() as i64 - 1;
                for q in 0..4 {
                    let j = first + q as i64;
                    prop_assert_eq!(s.index[alpha][q], j.rem_euclid(16) as usize);
                    let w = phi(r - j as f64);
                    prop_assert!((s.weight[alpha][q] - w).abs() < 1e-14,
                        "axis {alpha} q {q}: {} vs {w}", s.weight[alpha][q]);
                }
            }
        }
    }

    #[test]
    fn phi_values() {
        assert_eq!(phi(0.0), 0.5);
        assert_eq!(phi(1.0), 0.25);
        assert_eq!(phi(-1.0), 0.25);
        assert_eq!(phi(2.0), 0.0);
        assert_eq!(phi(2.5), 0.0);
        // Continuity at |r| = 1 and symmetry.
        assert!((phi(1.0 - 1e-12) - phi(1.0 + 1e-12)).abs() < 1e-11);
        assert_eq!(phi(0.3), phi(-0.3));
    }
}
