//! Spreading (4.9), interpolation (4.13) and the fluid step (4.11)-(4.12) together, against
//! exact discrete identities and against known continuum results.

use std::f64::consts::PI;

use whirl::physics::fluid::{divergence, upwind_advection, FluidParams, FluidSolver, Precision};
use whirl::physics::ib::{Grid, Stencils};
use whirl::physics::model::Model;
use whirl::physics::scene::Scene;

mod support;

/// Paper's mesh width: 460 nm / 64 (cm).
const H: f64 = 460e-7 / 64.0;
/// Paper's viscosity (poise), density (g/cm^3) and time step (s).
const MU: f64 = 0.01;
const RHO: f64 = 1.0;
const DT: f64 = 5e-6;

/// SplitMix64: a small deterministic generator for test data.
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    fn vector(&mut self, lo: f64, hi: f64) -> [f64; 3] {
        [
            self.uniform(lo, hi),
            self.uniform(lo, hi),
            self.uniform(lo, hi),
        ]
    }
}

fn grid(m: usize) -> Grid {
    Grid::new(m, m as f64 * H).unwrap()
}

fn zeros(grid: &Grid) -> [Vec<f64>; 3] {
    std::array::from_fn(|_| vec![0.0; grid.len()])
}

fn stokes() -> FluidParams {
    FluidParams {
        mu: MU,
        rho: RHO,
        dt: DT,
        inertia: false,
        advection: false,
        precision: Precision::Double,
    }
}

fn with_inertia(advection: bool) -> FluidParams {
    FluidParams {
        inertia: true,
        advection,
        ..stokes()
    }
}

/// The largest absolute value; panics on a non-finite value (so NaN cannot pass a bound).
fn max_abs<'a>(values: impl IntoIterator<Item = &'a f64>) -> f64 {
    values.into_iter().fold(0.0, |acc: f64, &v| {
        assert!(v.is_finite(), "non-finite value {v}");
        acc.max(v.abs())
    })
}

fn max_abs_field(field: &[Vec<f64>; 3]) -> f64 {
    max_abs(field.iter().flatten())
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn assert_close_vec(got: [f64; 3], expected: [f64; 3], tol: f64, what: &str) {
    let scale = expected.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
    for c in 0..3 {
        assert!(
            (got[c] - expected[c]).abs() <= tol * scale,
            "{what}: component {c}: {} vs {} (scale {scale})",
            got[c],
            expected[c]
        );
    }
}

/// Spreads random forces at random points in the middle of the box (no stencil crosses the
/// seam): sum f h^3 = sum F and sum x × f h^3 = sum X × F to round-off.
#[test]
fn spreading_conserves_force_and_torque() {
    let g = grid(32);
    let mut rng = Rng(1);
    let positions: Vec<[f64; 3]> = (0..40).map(|_| rng.vector(8.0 * H, 24.0 * H)).collect();
    let forces: Vec<[f64; 3]> = (0..40).map(|_| rng.vector(-1e-9, 1e-9)).collect();
    let mut stencils = Stencils::new(g);
    stencils.update(&positions);
    let mut f = zeros(&g);
    stencils.spread(&forces, &mut f);

    let h3 = g.h.powi(3);
    let mut total = [0.0; 3];
    let mut torque = [0.0; 3];
    for i in 0..g.m {
        for j in 0..g.m {
            for k in 0..g.m {
                let p = g.index(i, j, k);
                let fp = [f[0][p] * h3, f[1][p] * h3, f[2][p] * h3];
                let x = [i as f64 * g.h, j as f64 * g.h, k as f64 * g.h];
                let t = cross(x, fp);
                for c in 0..3 {
                    total[c] += fp[c];
                    torque[c] += t[c];
                }
            }
        }
    }
    let mut expected_total = [0.0; 3];
    let mut expected_torque = [0.0; 3];
    for (x, force) in positions.iter().zip(&forces) {
        let t = cross(*x, *force);
        for c in 0..3 {
            expected_total[c] += force[c];
            expected_torque[c] += t[c];
        }
    }
    assert_close_vec(total, expected_total, 1e-12, "total force");
    // The torque about the origin is a sum of terms of size |X| |F|; cancellation among them
    // sets the round-off scale, not the (smaller) total.
    let scale = positions
        .iter()
        .zip(&forces)
        .map(|(x, f)| {
            x.iter().map(|v| v.abs()).sum::<f64>() * f.iter().map(|v| v.abs()).sum::<f64>()
        })
        .sum::<f64>();
    for c in 0..3 {
        assert!(
            (torque[c] - expected_torque[c]).abs() < 1e-13 * scale,
            "torque {c}: {} vs {}",
            torque[c],
            expected_torque[c]
        );
    }
}

/// <S F, u> h^3 = <F, J u> for random points (some outside [0, L)), forces and grid velocities.
#[test]
fn spreading_and_interpolation_are_adjoint() {
    let g = grid(16);
    let l = g.box_length();
    let mut rng = Rng(2);
    let positions: Vec<[f64; 3]> = (0..30).map(|_| rng.vector(-1.5 * l, 2.5 * l)).collect();
    let forces: Vec<[f64; 3]> = (0..30).map(|_| rng.vector(-1.0, 1.0)).collect();
    let u: [Vec<f64>; 3] =
        std::array::from_fn(|_| (0..g.len()).map(|_| rng.uniform(-1.0, 1.0)).collect());
    let mut stencils = Stencils::new(g);
    stencils.update(&positions);
    let mut f = zeros(&g);
    stencils.spread(&forces, &mut f);
    let mut velocities = vec![[0.0; 3]; positions.len()];
    stencils.interpolate(&u, &mut velocities);

    let h3 = g.h.powi(3);
    let lhs: f64 = (0..3)
        .map(|c| f[c].iter().zip(&u[c]).map(|(a, b)| a * b).sum::<f64>())
        .sum::<f64>()
        * h3;
    let rhs: f64 = forces
        .iter()
        .zip(&velocities)
        .map(|(a, b)| (0..3).map(|c| a[c] * b[c]).sum::<f64>())
        .sum();
    assert!(lhs.abs() > 0.1, "degenerate test data: {lhs}");
    assert!((lhs - rhs).abs() < 1e-12 * lhs.abs(), "{lhs} vs {rhs}");
}

/// A point outside [0, L) spreads and interpolates like its periodic image inside.
#[test]
fn wrapped_points_match_their_images() {
    let g = grid(16);
    let l = g.box_length();
    let mut rng = Rng(3);
    let inside: Vec<[f64; 3]> = (0..10).map(|_| rng.vector(0.0, l)).collect();
    let shifts = [[1.0, 0.0, -1.0], [-2.0, 3.0, 0.0], [0.0, -1.0, 1.0]];
    let forces: Vec<[f64; 3]> = (0..10).map(|_| rng.vector(-1.0, 1.0)).collect();
    let u: [Vec<f64>; 3] =
        std::array::from_fn(|_| (0..g.len()).map(|_| rng.uniform(-1.0, 1.0)).collect());

    let mut stencils = Stencils::new(g);
    stencils.update(&inside);
    let mut f_inside = zeros(&g);
    stencils.spread(&forces, &mut f_inside);
    let mut v_inside = vec![[0.0; 3]; inside.len()];
    stencils.interpolate(&u, &mut v_inside);

    for shift in shifts {
        let outside: Vec<[f64; 3]> = inside
            .iter()
            .map(|x| std::array::from_fn(|c| x[c] + shift[c] * l))
            .collect();
        stencils.update(&outside);
        let mut f_outside = zeros(&g);
        stencils.spread(&forces, &mut f_outside);
        let scale = max_abs_field(&f_inside);
        for c in 0..3 {
            for (a, b) in f_outside[c].iter().zip(&f_inside[c]) {
                assert!((a - b).abs() < 1e-9 * scale, "spread differs: {a} vs {b}");
            }
        }
        let mut v_outside = vec![[0.0; 3]; inside.len()];
        stencils.interpolate(&u, &mut v_outside);
        for (a, b) in v_outside.iter().zip(&v_inside) {
            assert_close_vec(*a, *b, 1e-9, "interpolated velocity");
        }
    }
}

/// D0 . u^{n+1} vanishes to round-off for random force and (not divergence-free) u^n, in all
/// three regimes.
#[test]
fn new_velocity_is_discretely_divergence_free() {
    let g = grid(16);
    let mut rng = Rng(4);
    let force: [Vec<f64>; 3] =
        std::array::from_fn(|_| (0..g.len()).map(|_| rng.uniform(-1e3, 1e3)).collect());
    let old: [Vec<f64>; 3] =
        std::array::from_fn(|_| (0..g.len()).map(|_| rng.uniform(-1e-4, 1e-4)).collect());
    let mut div = vec![0.0; g.len()];
    for params in [stokes(), with_inertia(false), with_inertia(true)] {
        let mut solver = FluidSolver::new(g, params).unwrap();
        let mut u = old.clone();
        solver.solve(&force, &mut u);
        let scale = max_abs_field(&u) / g.h;
        assert!(scale > 0.0);
        divergence(&g, &u, &mut div);
        let worst = max_abs(&div);
        assert!(
            worst < 1e-12 * scale,
            "{params:?}: max |D0 . u| = {worst:e}, max |u| / h = {scale:e}"
        );
    }
    // The check can fail: u^n itself is far from divergence-free.
    divergence(&g, &old, &mut div);
    let worst = max_abs(&div);
    assert!(worst > 1e-3 * max_abs_field(&old) / g.h);
}

/// The advection term enters (4.11) as -rho sum_alpha u_alpha^n D_alpha^± u^n on the right-hand
/// side: the step with advection equals the step without it under the force f - rho (advection
/// of u^n).
#[test]
fn advection_enters_as_minus_rho_times_the_upwind_term() {
    let g = grid(16);
    let mut rng = Rng(7);
    let force: [Vec<f64>; 3] =
        std::array::from_fn(|_| (0..g.len()).map(|_| rng.uniform(-1e6, 1e6)).collect());
    let old: [Vec<f64>; 3] =
        std::array::from_fn(|_| (0..g.len()).map(|_| rng.uniform(-1.0, 1.0)).collect());
    let mut advection = zeros(&g);
    upwind_advection(&g, &old, &mut advection);
    let shifted: [Vec<f64>; 3] = std::array::from_fn(|c| {
        force[c]
            .iter()
            .zip(&advection[c])
            .map(|(f, a)| f - RHO * a)
            .collect()
    });
    let mut with = old.clone();
    FluidSolver::new(g, with_inertia(true))
        .unwrap()
        .solve(&force, &mut with);
    let mut without = old.clone();
    FluidSolver::new(g, with_inertia(false))
        .unwrap()
        .solve(&shifted, &mut without);
    let mut unshifted = old.clone();
    FluidSolver::new(g, with_inertia(false))
        .unwrap()
        .solve(&force, &mut unshifted);
    let scale = max_abs_field(&with);
    for c in 0..3 {
        for p in 0..g.len() {
            assert!((with[c][p] - without[c][p]).abs() < 1e-12 * scale);
        }
    }
    // The advection term is not negligible here, so the comparison can fail.
    let effect = (0..3)
        .flat_map(|c| (0..g.len()).map(move |p| (c, p)))
        .fold(0.0f64, |acc, (c, p)| {
            acc.max((with[c][p] - unshifted[c][p]).abs())
        });
    assert!(
        effect > 1e-3 * scale,
        "advection effect {effect:e} vs {scale:e}"
    );
}

/// A single real Fourier mode of force, f = A cos(2 pi k . j / m + 0.3), gives exactly
/// u = P A cos(...) / a with P = I - s s^T / |s|^2 (P = I where s = 0), a = mu l (+ rho / dt).
#[test]
fn single_fourier_mode_gives_the_exact_discrete_solution() {
    let g = grid(16);
    let m = g.m;
    let amplitude = [3.0, -1.0, 2.0];
    let modes = [
        [1, 2, 3],
        [15, 0, 4],
        [8, 5, 1],
        [8, 0, 0],
        [8, 8, 8],
        [0, 8, 3],
    ];
    let single = |params: FluidParams| FluidParams {
        precision: Precision::Single,
        ..params
    };
    for params in [
        stokes(),
        with_inertia(false),
        with_inertia(true),
        single(stokes()),
        single(with_inertia(true)),
    ] {
        // f32 transforms round each value to 24 bits: a relative error of a few 1e-7 after
        // the twelve radix stages of a 16^3 round trip.
        let tolerance = match params.precision {
            Precision::Double => 1e-12,
            Precision::Single => 1e-5,
        };
        let mut solver = FluidSolver::new(g, params).unwrap();
        let mut worst = 0.0f64;
        for k in modes {
            let s: [f64; 3] = k.map(|ka| (2.0 * PI * ka as f64 / m as f64).sin() / g.h);
            let l: f64 = k
                .iter()
                .map(|&ka| 4.0 * (PI * ka as f64 / m as f64).sin().powi(2) / (g.h * g.h))
                .sum();
            let a = MU * l + if params.inertia { RHO / DT } else { 0.0 };
            let s2: f64 = s.iter().map(|v| v * v).sum();
            let projected: [f64; 3] = if s2 > 1e-20 / (g.h * g.h) {
                let sa: f64 = (0..3).map(|c| s[c] * amplitude[c]).sum();
                std::array::from_fn(|c| (amplitude[c] - s[c] * sa / s2) / a)
            } else {
                amplitude.map(|v| v / a)
            };
            let phase = |i: usize, j: usize, kk: usize| {
                2.0 * PI * (k[0] * i + k[1] * j + k[2] * kk) as f64 / m as f64 + 0.3
            };
            let mut force = zeros(&g);
            for i in 0..m {
                for j in 0..m {
                    for kk in 0..m {
                        let p = g.index(i, j, kk);
                        for c in 0..3 {
                            force[c][p] = amplitude[c] * phase(i, j, kk).cos();
                        }
                    }
                }
            }
            let mut u = zeros(&g);
            solver.solve(&force, &mut u);
            let scale = projected.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
            for i in 0..m {
                for j in 0..m {
                    for kk in 0..m {
                        let p = g.index(i, j, kk);
                        for c in 0..3 {
                            let expected = projected[c] * phase(i, j, kk).cos();
                            worst = worst.max((u[c][p] - expected).abs() / scale);
                            assert!(
                                (u[c][p] - expected).abs() < tolerance * scale,
                                "{params:?} k {k:?} at {:?} c {c}: {} vs {expected}",
                                [i, j, kk],
                                u[c][p]
                            );
                        }
                    }
                }
            }
        }
        eprintln!("{params:?}: largest relative error {worst:.2e}");
        if params.precision == Precision::Single {
            // The setting takes effect: the transforms really round to f32.
            assert!(worst > 1e-10, "f32 transforms as exact as f64: {worst:e}");
        }
    }
}

/// A net force gives a velocity of zero mean: a uniform force gives no flow at all, and a
/// single point force a flow whose mean vanishes, in every regime and over several steps.
#[test]
fn net_force_gives_zero_mean_velocity() {
    let g = grid(16);
    let uniform: [Vec<f64>; 3] = [1.0, -2.0, 0.5].map(|v| vec![v; g.len()]);
    let mut stencils = Stencils::new(g);
    stencils.update(&[[5.3 * H, 7.1 * H, 2.2 * H]]);
    let mut point = zeros(&g);
    stencils.spread(&[[1e-9, 2e-9, -3e-9]], &mut point);
    for params in [stokes(), with_inertia(false), with_inertia(true)] {
        let mut solver = FluidSolver::new(g, params).unwrap();
        let mut u = zeros(&g);
        for _ in 0..3 {
            solver.solve(&uniform, &mut u);
        }
        // Any response of the mean mode would be at least the Stokes scale f L^2 / mu (or
        // f dt / rho with inertia).
        let response = max_abs_field(&u);
        assert!(
            response < 1e-12 * g.h * g.h / MU,
            "{params:?}: {response:e}"
        );

        let mut u = zeros(&g);
        for _ in 0..3 {
            solver.solve(&point, &mut u);
            let n = g.len() as f64;
            let scale = max_abs_field(&u);
            assert!(scale > 0.0);
            for (c, component) in u.iter().enumerate() {
                let mean = component.iter().sum::<f64>() / n;
                assert!(
                    mean.abs() < 1e-13 * scale,
                    "{params:?}: mean u_{c} = {mean:e}, max {scale:e}"
                );
            }
        }
    }
}

/// The self-mobility of one point force in the paper's box (64^3, 460 nm, mu = 0.01):
/// u / F at the point, for the force along x, averaged over sub-grid positions, against
/// Hasimoto's periodic correction with hydrodynamic radius a = 1.255 h.
#[test]
fn periodic_self_mobility_matches_hasimoto() {
    let g = grid(64);
    let l = g.box_length();
    let a = 1.255 * g.h;
    let hasimoto = (1.0 - 2.837297 * a / l + 4.19 * (a / l).powi(3)) / (6.0 * PI * MU * a);
    assert!((hasimoto - 5.554e6).abs() < 1e3, "{hasimoto}");

    let mut solver = FluidSolver::new(g, stokes()).unwrap();
    let mut stencils = Stencils::new(g);
    let mut f = zeros(&g);
    let mut u = zeros(&g);
    let force = 1e-12;
    let offsets = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.5],
        [0.25, 0.5, 0.75],
        [0.5, 0.0, 0.0],
    ];
    let mut mobilities = Vec::new();
    for offset in offsets {
        let x = offset.map(|o| (32.0 + o) * g.h);
        stencils.update(&[x]);
        for direction in 0..3 {
            let mut point_force = [0.0; 3];
            point_force[direction] = force;
            stencils.spread(&[point_force], &mut f);
            solver.solve(&f, &mut u);
            let mut v = [[0.0; 3]];
            stencils.interpolate(&u, &mut v);
            mobilities.push(v[0][direction] / force);
        }
    }
    let mean = mobilities.iter().sum::<f64>() / mobilities.len() as f64;
    let spread = mobilities
        .iter()
        .fold(0.0f64, |acc, v| acc.max((v - mean).abs()));
    let listed: Vec<String> = mobilities.iter().map(|v| format!("{v:.5e}")).collect();
    println!("self-mobility per (offset, direction): {listed:?}");
    println!(
        "self-mobility: mean {mean:.5e} cm/(dyne s), max deviation {spread:.3e}, Hasimoto \
         {hasimoto:.5e}, ratio {:.5}",
        mean / hasimoto
    );
    assert!(
        (mean / hasimoto - 1.0).abs() < 0.01,
        "{mean:e} vs {hasimoto:e}"
    );
    // The 4-point kernel is nearly translation invariant: the sub-grid variation is small.
    assert!(spread < 0.02 * mean, "sub-grid variation {spread:e}");
}

/// Moving points and forces by whole grid cells shifts the velocity field and the interpolated
/// velocities exactly, to round-off.
#[test]
fn whole_cell_shifts_shift_the_solution() {
    let g = grid(16);
    let m = g.m as i64;
    let mut rng = Rng(5);
    let positions: Vec<[f64; 3]> = (0..12).map(|_| rng.vector(0.0, g.box_length())).collect();
    let forces: Vec<[f64; 3]> = (0..12).map(|_| rng.vector(-1e-9, 1e-9)).collect();
    let shift = [3i64, -5, 7];
    let moved: Vec<[f64; 3]> = positions
        .iter()
        .map(|x| std::array::from_fn(|c| x[c] + shift[c] as f64 * g.h))
        .collect();

    let mut stencils = Stencils::new(g);
    let mut f = zeros(&g);
    let mut results = Vec::new();
    for params in [stokes(), with_inertia(true)] {
        let mut solver = FluidSolver::new(g, params).unwrap();
        for x in [&positions, &moved] {
            stencils.update(x);
            stencils.spread(&forces, &mut f);
            let mut u = zeros(&g);
            // Two steps, so that inertia and advection act on a nonzero u^n.
            solver.solve(&f, &mut u);
            solver.solve(&f, &mut u);
            let mut v = vec![[0.0; 3]; x.len()];
            stencils.interpolate(&u, &mut v);
            results.push((u, v));
        }
    }
    for pair in results.chunks_exact(2) {
        let ((u0, v0), (u1, v1)) = (&pair[0], &pair[1]);
        let scale = max_abs_field(u0);
        for i in 0..m {
            for j in 0..m {
                for k in 0..m {
                    let p0 = g.index(i as usize, j as usize, k as usize);
                    let p1 = g.index(
                        g.wrap(i + shift[0]),
                        g.wrap(j + shift[1]),
                        g.wrap(k + shift[2]),
                    );
                    for c in 0..3 {
                        assert!((u0[c][p0] - u1[c][p1]).abs() < 1e-12 * scale);
                    }
                }
            }
        }
        for (a, b) in v0.iter().zip(v1) {
            assert_close_vec(*b, *a, 1e-11, "interpolated velocity");
        }
    }
}

/// One step from rest with inertia at the paper's parameters differs from the Stokes solution
/// mode by mode by the factor (rho / dt) / (rho / dt + mu l): between its values at the highest
/// mode (l = 12 / h^2, about rho h^2 / (12 mu dt) = 8.6e-7) and the lowest (l = 4 sin^2(pi / m)
/// / h^2, 2.7e-4 at m = 32).
#[test]
fn inertia_is_a_small_correction_at_the_paper_parameters() {
    let g = grid(32);
    let mut stencils = Stencils::new(g);
    let mut rng = Rng(6);
    let positions: Vec<[f64; 3]> = (0..8).map(|_| rng.vector(0.0, g.box_length())).collect();
    let forces: Vec<[f64; 3]> = (0..8).map(|_| rng.vector(-1e-9, 1e-9)).collect();
    stencils.update(&positions);
    let mut f = zeros(&g);
    stencils.spread(&forces, &mut f);

    let mut u_stokes = zeros(&g);
    FluidSolver::new(g, stokes())
        .unwrap()
        .solve(&f, &mut u_stokes);
    let norm = |u: &[Vec<f64>; 3]| u.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
    let l_min = 4.0 * (PI / g.m as f64).sin().powi(2) / (g.h * g.h);
    let l_max = 12.0 / (g.h * g.h);
    let upper = (RHO / DT) / (RHO / DT + MU * l_min);
    let lower = (RHO / DT) / (RHO / DT + MU * l_max);
    for advection in [false, true] {
        let mut u = zeros(&g);
        FluidSolver::new(g, with_inertia(advection))
            .unwrap()
            .solve(&f, &mut u);
        let diff: [Vec<f64>; 3] =
            std::array::from_fn(|c| u[c].iter().zip(&u_stokes[c]).map(|(a, b)| a - b).collect());
        let relative = norm(&diff) / norm(&u_stokes);
        println!(
            "inertia (advection {advection}): relative difference from Stokes {relative:.3e} \
             (bounds {lower:.2e} .. {upper:.2e}; rho h^2 / (mu dt) = {:.2e})",
            RHO * g.h * g.h / (MU * DT)
        );
        assert!(
            relative > lower && relative < upper,
            "relative difference {relative:e} outside ({lower:e}, {upper:e})"
        );
    }
}

/// Mixed precision on a whole run: the tiny scene's filament moved by 40 Stokes steps with f32
/// transforms differs from its f64 trajectory by 8.1e-8 of its displacement (measured
/// 2026-12-18), the round-off of f32 transforms. The test asks for 2e-8 to 3e-7, a factor of
/// about 4 either way for another machine's rounding (another FFT code path): an error in the
/// f32 path (a lost scale, a wrong rounding) fails it, as does a path that does not round to
/// f32. The lattice's forces are large and nearly cancel between neighbouring points; rounding
/// the spread force density to f32 must not swamp the net flow they leave.
#[test]
fn f32_transforms_follow_the_f64_trajectory() {
    let run = |precision: Precision| {
        let scene = Scene {
            transform_precision: precision,
            motor_force_dyne: 2e-11,
            ..support::tiny_scene(false, false)
        };
        let mut model = Model::new(&scene).unwrap();
        let mut state = model.initial_state();
        let start = state.positions.clone();
        for _ in 0..40 {
            model.step(&mut state).unwrap();
        }
        (start, state.positions)
    };
    let (start, double) = run(Precision::Double);
    let (_, single) = run(Precision::Single);
    let norm = |a: &[[f64; 3]], b: &[[f64; 3]]| {
        a.iter()
            .zip(b)
            .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>())
            .sum::<f64>()
            .sqrt()
    };
    let moved = norm(&double, &start);
    let difference = norm(&single, &double);
    eprintln!("displacement {moved:.3e} cm, f32 - f64 {difference:.3e} cm");
    assert!(moved > 0.0 && difference > 0.0, "{moved:e} {difference:e}");
    let relative = difference / moved;
    assert!((2e-8..3e-7).contains(&relative), "{relative:.2e}");
}
