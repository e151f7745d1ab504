//! Real-space difference operators of (4.11)-(4.12) on the periodic grid: the central
//! divergence D0 . u and the upwind advection sum_alpha u_alpha D_alpha^± u.

use crate::physics::ib::Grid;

/// Flat indices of the forward and backward neighbours of (i, j, k) along x, y and z.
#[inline]
fn neighbours(grid: &Grid, i: usize, j: usize, k: usize) -> ([usize; 3], [usize; 3]) {
    let m = grid.m;
    let (up, down) = (|a: usize| (a + 1) % m, |a: usize| (a + m - 1) % m);
    (
        [
            grid.index(up(i), j, k),
            grid.index(i, up(j), k),
            grid.index(i, j, up(k)),
        ],
        [
            grid.index(down(i), j, k),
            grid.index(i, down(j), k),
            grid.index(i, j, down(k)),
        ],
    )
}

/// The central-difference divergence (4.12), D0 . u = sum_alpha (u_alpha(x + h e_alpha) -
/// u_alpha(x - h e_alpha)) / (2h), of the grid field `u` (cm/s) into `out` (1/s, length m^3).
pub fn divergence(grid: &Grid, u: &[Vec<f64>; 3], out: &mut [f64]) {
    let m = grid.m;
    assert_eq!(out.len(), grid.len(), "out is not m^3");
    let inv_2h = 0.5 / grid.h;
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                let (fwd, bwd) = neighbours(grid, i, j, k);
                let sum: f64 = (0..3).map(|a| u[a][fwd[a]] - u[a][bwd[a]]).sum();
                out[grid.index(i, j, k)] = sum * inv_2h;
            }
        }
    }
}

/// The upwind advection term of (4.11), sum_alpha u_alpha D_alpha^± u, per component of `u`
/// (cm/s), into `out` (cm/s^2). D_alpha^+ (forward difference) is used where u_alpha < 0 and
/// D_alpha^- (backward difference) where u_alpha > 0; a zero u_alpha contributes nothing.
pub fn upwind_advection(grid: &Grid, u: &[Vec<f64>; 3], out: &mut [Vec<f64>; 3]) {
    let m = grid.m;
    let inv_h = 1.0 / grid.h;
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                let p = grid.index(i, j, k);
                let (fwd, bwd) = neighbours(grid, i, j, k);
                let velocity = [u[0][p], u[1][p], u[2][p]];
                for (component, target) in u.iter().zip(out.iter_mut()) {
                    let here = component[p];
                    let sum: f64 = (0..3)
                        .map(|a| {
                            let v = velocity[a];
                            if v < 0.0 {
                                v * (component[fwd[a]] - here)
                            } else if v > 0.0 {
                                v * (here - component[bwd[a]])
                            } else {
                                0.0
                            }
                        })
                        .sum();
                    target[p] = sum * inv_h;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn grid() -> Grid {
        Grid::new(16, 16.0 * 7.1875e-7).unwrap()
    }

    /// u = (c, sin(2 pi i / m), 0): the advection of u_y is c times the backward difference of
    /// sin along x where c > 0, and the forward difference where c < 0; u_x is uniform so its
    /// advection vanishes.
    #[test]
    fn upwind_picks_the_upstream_side() {
        let g = grid();
        let m = g.m;
        let wave = |i: usize| (2.0 * PI * i as f64 / m as f64).sin();
        for c in [3.0, -2.0] {
            let mut u = [vec![c; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
            for i in 0..m {
                for j in 0..m {
                    for k in 0..m {
                        u[1][g.index(i, j, k)] = wave(i);
                    }
                }
            }
            let mut out = [vec![0.0; g.len()], vec![0.0; g.len()], vec![0.0; g.len()]];
            upwind_advection(&g, &u, &mut out);
            for i in 0..m {
                let p = g.index(i, 5, 7);
                let expected = if c > 0.0 {
                    c * (wave(i) - wave((i + m - 1) % m)) / g.h
                } else {
                    c * (wave((i + 1) % m) - wave(i)) / g.h
                };
                assert!((out[1][p] - expected).abs() < 1e-9 * expected.abs().max(1.0 / g.h));
                assert_eq!(out[0][p], 0.0);
                assert_eq!(out[2][p], 0.0);
            }
        }
    }

    /// D0 . u of u = (sin(2 pi i / m), 0, 0) is (sin(2 pi (i+1)/m) - sin(2 pi (i-1)/m)) / 2h.
    #[test]
    fn divergence_is_central() {
        let g = grid();
        let m = g.m;
        let wave = |i: usize| (2.0 * PI * i as f64 / m as f64).sin();
        let mut u = [vec![0.0; g.len()], vec![1.0; g.len()], vec![2.0; g.len()]];
        for i in 0..m {
            for j in 0..m {
                for k in 0..m {
                    u[0][g.index(i, j, k)] = wave(i);
                }
            }
        }
        let mut div = vec![0.0; g.len()];
        divergence(&g, &u, &mut div);
        for i in 0..m {
            let expected = (wave((i + 1) % m) - wave((i + m - 1) % m)) / (2.0 * g.h);
            assert!((div[g.index(i, 3, 9)] - expected).abs() < 1e-9 / g.h);
        }
    }
}
