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

use std::sync::{Arc, Mutex};

use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use crate::physics::ib::{Footprint, Grid};
use crate::physics::param::{require_positive, ParamError};
use crate::physics::pool::{default_threads, part, Pool, SharedSlice};

/// Lines of x per work unit of the x transforms: the unit gathers `TILE` x lines of each
/// component (kz and TILE consecutive ky), transforms, projects and transforms them back.
const TILE: usize = 16;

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
    /// The floating-point type of the transforms and the projection.
    pub precision: Precision,
}

/// The floating-point type in which the solver transforms and projects. The grid fields it
/// reads and writes (force density, velocity) stay f64 either way, as do the Lagrangian
/// positions and forces: `Single` is mixed precision, rounding each z line of the source to
/// f32 on the way in and widening the velocity on the way out.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
pub enum Precision {
    /// f64 throughout (the default).
    #[default]
    #[serde(rename = "f64")]
    Double,
    /// f32 transforms: about twice the transform throughput (8 values per AVX register instead
    /// of 4), a relative round-off of about 1e-7 instead of 1e-16.
    #[serde(rename = "f32")]
    Single,
}

impl Precision {
    /// True for the default, f64.
    pub fn is_double(&self) -> bool {
        *self == Precision::Double
    }

    /// "f64" or "f32", as in a scene file.
    pub fn name(&self) -> &'static str {
        match self {
            Precision::Double => "f64",
            Precision::Single => "f32",
        }
    }
}

/// The floating-point types the solver runs in: rustfft's numbers with an exact conversion
/// from their values to f64 and a rounding one from f64.
pub trait Real: rustfft::FftNum + Default {
    /// `value` rounded to this type (exact for f64).
    fn of(value: f64) -> Self;
    /// This value as f64 (exact).
    fn wide(self) -> f64;
}

impl Real for f64 {
    #[inline(always)]
    fn of(value: f64) -> f64 {
        value
    }
    #[inline(always)]
    fn wide(self) -> f64 {
        self
    }
}

impl Real for f32 {
    #[inline(always)]
    fn of(value: f64) -> f32 {
        value as f32
    }
    #[inline(always)]
    fn wide(self) -> f64 {
        f64::from(self)
    }
}

/// The 1-D plans of length m.
struct Plans<T: Real> {
    r2c: Arc<dyn RealToComplex<T>>,
    c2r: Arc<dyn ComplexToReal<T>>,
    forward: Arc<dyn Fft<T>>,
    inverse: Arc<dyn Fft<T>>,
}

/// One thread's scratch.
#[derive(Debug)]
struct Scratch<T: Real> {
    /// One real z line per component, in the transforms' type.
    lines: [Vec<T>; 3],
    /// One transformed z line, m/2 + 1 values.
    z_line: Vec<Complex<T>>,
    /// The 1-D transforms' scratch.
    fft: Vec<Complex<T>>,
    /// TILE x lines per component.
    tile: [Vec<Complex<T>>; 3],
    /// One z line padded by its periodic neighbours, m + 2 values, then m zeros.
    pad: Vec<f64>,
}

/// What the forward transform transforms: the force itself (Stokes), or the right-hand side w
/// of (4.11), assembled one z line at a time.
#[derive(Clone, Copy)]
enum Source<'a> {
    Force(&'a [Vec<f64>; 3]),
    Inertial {
        force: &'a [Vec<f64>; 3],
        previous: &'a [Vec<f64>; 3],
        /// The z lines outside which the force vanishes (all if `None`): elsewhere the force is
        /// not read (saving a pass over memory) and taken as +0.0, its exact value there.
        support: Option<&'a Footprint>,
        /// Run the AVX2 build of the line loop.
        avx2: bool,
    },
}

/// The FFT solver of (4.11)-(4.12) on one grid, with its plans and all scratch: a
/// [`FluidSolver::solve`] allocates nothing.
///
/// The 3-D transforms are done in three passes, each split over the solver's threads (1 or 2):
/// real-to-complex along z and complex along y, per x slab; complex along x, the projection and
/// the inverse along x, per (kz, ky) tile; inverse along y and complex-to-real along z, per x
/// slab. Every value is computed by the same code whatever the thread count, so the result is
/// bitwise independent of it. [`FluidSolver::solve_on`] skips the z lines a footprint excludes.
/// The transforms run in the type of [`FluidParams::precision`].
pub struct FluidSolver {
    grid: Grid,
    params: FluidParams,
    transforms: Transforms,
    /// Every column.
    full: Footprint,
    pool: Pool,
    /// The CPU has AVX2: the hot loops run their AVX2 build (bitwise the same results).
    avx2: bool,
}

/// The solver's plans, tables and spectra in the type of its precision.
enum Transforms {
    Double(Spectral<f64>),
    Single(Spectral<f32>),
}

/// Plans, tables, spectra and scratch in one floating-point type.
struct Spectral<T: Real> {
    plans: Plans<T>,
    /// s(k) = sin(2 pi k / m) / h for k in 0..m, exactly odd in k and exactly 0 at k = 0, m/2.
    sine: Vec<T>,
    /// The projection's per-mode factors, tabulated once from s and from the symbol
    /// 4 sin^2(pi k / m) / h^2 of the Laplacian along each axis: [`Table`].
    table: Table<T>,
    /// The half-transformed components, y contiguous: index (x * (m/2 + 1) + kz) * m + y.
    half: [Vec<Complex<T>>; 3],
    /// One per thread.
    scratch: Vec<Mutex<Scratch<T>>>,
}

/// What a pass of the transforms needs besides the spectra.
#[derive(Clone, Copy)]
struct Context<'a> {
    grid: Grid,
    params: FluidParams,
    pool: &'a Pool,
    avx2: bool,
}

impl std::fmt::Debug for FluidSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FluidSolver")
            .field("grid", &self.grid)
            .field("params", &self.params)
            .field("threads", &self.pool.threads())
            .finish_non_exhaustive()
    }
}

impl FluidSolver {
    /// A solver for `grid` with `params`, on the default number of threads (the available
    /// parallelism, at most 2). mu must be > 0; with inertia, rho and dt must be > 0; advection
    /// requires inertia.
    pub fn new(grid: Grid, params: FluidParams) -> Result<FluidSolver, ParamError> {
        FluidSolver::with_threads(grid, params, default_threads())
    }

    /// A solver on `threads` threads (1 or 2; 0 is taken as 1, more as 2). The result of a solve
    /// does not depend on the thread count, bit for bit.
    pub fn with_threads(
        grid: Grid,
        params: FluidParams,
        threads: usize,
    ) -> Result<FluidSolver, ParamError> {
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
        // Computed for 0 <= k <= m/2 and mirrored, so that the symmetries are exact by
        // construction (the tabulated projection factors rely on them).
        let fold = |k: usize| k.min(m - k);
        let sine: Vec<f64> = (0..m)
            .map(|k| {
                let q = fold(k);
                if q == 0 || 2 * q == m {
                    0.0
                } else {
                    let value = (tau * q as f64 / m as f64).sin() / grid.h;
                    if q == k {
                        value
                    } else {
                        -value
                    }
                }
            })
            .collect();
        let laplacian: Vec<f64> = (0..m)
            .map(|k| {
                let half = (0.5 * tau * fold(k) as f64 / m as f64).sin();
                4.0 * half * half / (grid.h * grid.h)
            })
            .collect();
        let a0 = if params.inertia {
            params.rho / params.dt
        } else {
            0.0
        };
        let pool = Pool::new(threads);
        let symbols = (&sine[..], &laplacian[..], a0, params.mu);
        let transforms = match params.precision {
            Precision::Double => Transforms::Double(Spectral::new(m, symbols, pool.threads())),
            Precision::Single => Transforms::Single(Spectral::new(m, symbols, pool.threads())),
        };
        Ok(FluidSolver {
            grid,
            params,
            transforms,
            full: Footprint::full(&grid),
            pool,
            avx2: has_avx2(),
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

    /// The number of threads, 1 or 2.
    pub fn threads(&self) -> usize {
        self.pool.threads()
    }

    /// The solver's threads, for the transfers of the same step.
    pub fn pool(&self) -> &Pool {
        &self.pool
    }

    /// One fluid step (4.11)-(4.12): from the force density `force` f^n (dyne/cm^3) and, with
    /// inertia, the velocity u^n (cm/s) held in `velocity` on entry, writes u^{n+1} (cm/s,
    /// discretely divergence free, zero mean) into `velocity`. Without inertia the entry value
    /// of `velocity` is ignored. All fields are one `Vec` of length m^3 per component.
    pub fn solve(&mut self, force: &[Vec<f64>; 3], velocity: &mut [Vec<f64>; 3]) {
        self.check(force.iter().chain(velocity.iter()));
        let source = if self.params.inertia {
            Source::Inertial {
                force,
                previous: velocity,
                support: None,
                avx2: self.avx2,
            }
        } else {
            Source::Force(force)
        };
        let full = std::mem::replace(&mut self.full, Footprint::empty(&Grid { m: 0, h: 1.0 }));
        self.forward(source, &full);
        self.backward(&full, velocity);
        self.full = full;
    }

    /// One fluid step like [`FluidSolver::solve`], from u^n in `previous` (required with
    /// inertia, `None` without) into `out`, which need not hold anything on entry. If `support`
    /// is given, `force` must vanish outside its z lines, and is read only on them.
    pub fn solve_into(
        &mut self,
        force: &[Vec<f64>; 3],
        support: Option<&Footprint>,
        previous: Option<&[Vec<f64>; 3]>,
        out: &mut [Vec<f64>; 3],
    ) {
        assert_eq!(
            previous.is_some(),
            self.params.inertia,
            "u^n is needed exactly with inertia"
        );
        self.check(
            force
                .iter()
                .chain(out.iter())
                .chain(previous.into_iter().flatten()),
        );
        let source = match previous {
            Some(previous) => Source::Inertial {
                force,
                previous,
                support,
                avx2: self.avx2,
            },
            None => Source::Force(force),
        };
        let full = std::mem::replace(&mut self.full, Footprint::empty(&Grid { m: 0, h: 1.0 }));
        self.forward(source, &full);
        self.backward(&full, out);
        self.full = full;
    }

    /// The steady Stokes step (no inertia only) on a footprint: `force` must vanish outside the
    /// z lines of `footprint`, and u^{n+1} is written into `out` on those lines only (elsewhere
    /// `out` is left as it was). On the footprint the values are bitwise those of
    /// [`FluidSolver::solve`]; the transforms skip the lines that are zero on input or not
    /// needed on output.
    pub fn solve_on(
        &mut self,
        force: &[Vec<f64>; 3],
        footprint: &Footprint,
        out: &mut [Vec<f64>; 3],
    ) {
        assert!(!self.params.inertia, "solve_on is the steady Stokes step");
        assert_eq!(footprint.m(), self.grid.m, "footprint of another grid");
        self.check(force.iter().chain(out.iter()));
        self.forward(Source::Force(force), footprint);
        self.backward(footprint, out);
    }

    fn check<'a>(&self, fields: impl Iterator<Item = &'a Vec<f64>>) {
        for component in fields {
            assert_eq!(component.len(), self.grid.len(), "field is not m^3");
        }
    }

    /// What the passes read, and the spectra they write.
    fn parts(&mut self) -> (Context<'_>, &mut Transforms) {
        let context = Context {
            grid: self.grid,
            params: self.params,
            pool: &self.pool,
            avx2: self.avx2,
        };
        (context, &mut self.transforms)
    }

    /// The forward transforms of the source on the footprint (the source is read only here).
    fn forward(&mut self, source: Source<'_>, footprint: &Footprint) {
        let (context, transforms) = self.parts();
        match transforms {
            Transforms::Double(spectral) => spectral.forward(&context, source, footprint),
            Transforms::Single(spectral) => spectral.forward(&context, source, footprint),
        }
    }

    /// The projection and the inverse transforms into `out` on the footprint.
    fn backward(&mut self, footprint: &Footprint, out: &mut [Vec<f64>; 3]) {
        let (context, transforms) = self.parts();
        match transforms {
            Transforms::Double(spectral) => {
                spectral.middle(&context, footprint);
                spectral.backward(&context, footprint, out);
            }
            Transforms::Single(spectral) => {
                spectral.middle(&context, footprint);
                spectral.backward(&context, footprint, out);
            }
        }
    }
}

impl<T: Real> Spectral<T> {
    /// Plans, tables and scratch for an m^3 grid on `threads` threads; `symbols` are s(k), the
    /// Laplacian's symbol l(k) per axis (f64), a0 and mu.
    fn new(m: usize, symbols: (&[f64], &[f64], f64, f64), threads: usize) -> Spectral<T> {
        let (sine, laplacian, a0, mu) = symbols;
        let nz = m / 2 + 1;
        let table = Table::new(sine, laplacian, a0, mu);
        let mut real_planner = RealFftPlanner::<T>::new();
        let mut planner = FftPlanner::<T>::new();
        let plans = Plans {
            r2c: real_planner.plan_fft_forward(m),
            c2r: real_planner.plan_fft_inverse(m),
            forward: planner.plan_fft_forward(m),
            inverse: planner.plan_fft_inverse(m),
        };
        let scratch_len = [
            plans.r2c.get_scratch_len(),
            plans.c2r.get_scratch_len(),
            plans.forward.get_inplace_scratch_len(),
            plans.inverse.get_inplace_scratch_len(),
        ]
        .into_iter()
        .max()
        .unwrap_or(0);
        let scratch = (0..threads)
            .map(|_| {
                Mutex::new(Scratch {
                    lines: std::array::from_fn(|_| vec![T::zero(); m]),
                    z_line: vec![Complex::default(); nz],
                    fft: vec![Complex::default(); scratch_len],
                    tile: std::array::from_fn(|_| vec![Complex::default(); TILE * m]),
                    pad: vec![0.0; 2 * m + 2],
                })
            })
            .collect();
        Spectral {
            plans,
            sine: sine.iter().map(|&s| T::of(s)).collect(),
            table,
            half: std::array::from_fn(|_| vec![Complex::default(); m * nz * m]),
            scratch,
        }
    }

    /// Real-to-complex along z of the source on the footprint's lines, then complex along y,
    /// into `self.half`; x slabs without lines are left out (they stay zero for
    /// [`FluidSolver::middle`], which reads only the footprint's x).
    fn forward(&mut self, context: &Context<'_>, source: Source<'_>, footprint: &Footprint) {
        let Context {
            grid, params, pool, ..
        } = *context;
        let (m, nz) = (grid.m, grid.m / 2 + 1);
        let Spectral {
            plans,
            half,
            scratch,
            ..
        } = self;
        let threads = pool.threads();
        let halves = half.each_mut().map(|h| SharedSlice::new(h));
        let xs = footprint.xs();
        pool.run(&|t| {
            let mut guard = scratch[t].lock().unwrap_or_else(|e| e.into_inner());
            let s = &mut *guard;
            for &x in &xs[part(xs.len(), t, threads)] {
                // SAFETY: each x slab belongs to one thread.
                let mut slabs = halves
                    .each_ref()
                    .map(|h| unsafe { h.slice(x * nz * m..(x + 1) * nz * m) });
                if !footprint.is_full_at(x) {
                    for slab in &mut slabs {
                        slab.fill(Complex::default());
                    }
                }
                for y in (0..m).filter(|&y| footprint.contains(x, y)) {
                    source.column(&grid, &params, x, y, &mut s.lines, &mut s.pad);
                    for (line, slab) in s.lines.iter_mut().zip(&mut slabs) {
                        plans
                            .r2c
                            .process_with_scratch(line, &mut s.z_line, &mut s.fft)
                            .expect("buffer lengths are fixed at construction");
                        for (kz, &value) in s.z_line.iter().enumerate() {
                            slab[kz * m + y] = value;
                        }
                    }
                }
                for slab in slabs {
                    plans.forward.process_with_scratch(slab, &mut s.fft);
                }
            }
        });
    }

    /// Per (kz, ky) tile: the forward transform along x (inputs outside the footprint's x are
    /// zero), the projection, and the inverse along x, written back on the footprint's x.
    fn middle(&mut self, context: &Context<'_>, footprint: &Footprint) {
        let Context {
            grid, pool, avx2, ..
        } = *context;
        let m = grid.m;
        let nz = m / 2 + 1;
        let Spectral {
            plans,
            half,
            scratch,
            sine,
            table,
        } = self;
        let threads = pool.threads();
        let halves = half.each_mut().map(|h| SharedSlice::new(h));
        let xs = footprint.xs();
        let dense = xs.len() == m;
        let symbols = Symbols { sine, table };
        let blocks = m.div_ceil(TILE);
        let tiles = nz * blocks;
        pool.run(&|t| {
            let mut guard = scratch[t].lock().unwrap_or_else(|e| e.into_inner());
            let s = &mut *guard;
            for tile in part(tiles, t, threads) {
                let kz = tile / blocks;
                let ky0 = (tile % blocks) * TILE;
                let rows = TILE.min(m - ky0);
                for (buffer, half) in s.tile.iter_mut().zip(&halves) {
                    let buffer = &mut buffer[..rows * m];
                    if !dense {
                        buffer.fill(Complex::default());
                    }
                    for &x in xs {
                        let base = (x * nz + kz) * m + ky0;
                        // SAFETY: the (kz, ky0..ky0 + rows) entries belong to this tile.
                        let from = unsafe { half.slice(base..base + rows) };
                        for (r, &value) in from.iter().enumerate() {
                            buffer[r * m + x] = value;
                        }
                    }
                    plans.forward.process_with_scratch(buffer, &mut s.fft);
                }
                project_tile(avx2, &symbols, [kz, ky0, rows], &mut s.tile);
                for (buffer, half) in s.tile.iter_mut().zip(&halves) {
                    let buffer = &mut buffer[..rows * m];
                    plans.inverse.process_with_scratch(buffer, &mut s.fft);
                    for &x in xs {
                        let base = (x * nz + kz) * m + ky0;
                        // SAFETY: as above.
                        let to = unsafe { half.slice(base..base + rows) };
                        for (r, value) in to.iter_mut().enumerate() {
                            *value = buffer[r * m + x];
                        }
                    }
                }
            }
        });
    }

    /// Inverse along y and complex-to-real along z, on the footprint's lines, into `out`.
    fn backward(&mut self, context: &Context<'_>, footprint: &Footprint, out: &mut [Vec<f64>; 3]) {
        let Context { grid, pool, .. } = *context;
        let m = grid.m;
        let nz = m / 2 + 1;
        let Spectral {
            plans,
            half,
            scratch,
            ..
        } = self;
        let threads = pool.threads();
        let halves = half.each_mut().map(|h| SharedSlice::new(h));
        let outs = out.each_mut().map(|o| SharedSlice::new(o));
        let xs = footprint.xs();
        pool.run(&|t| {
            let mut guard = scratch[t].lock().unwrap_or_else(|e| e.into_inner());
            let s = &mut *guard;
            for &x in &xs[part(xs.len(), t, threads)] {
                // SAFETY: each x slab, of `half` and of `out`, belongs to one thread.
                let slabs = halves
                    .each_ref()
                    .map(|h| unsafe { h.slice(x * nz * m..(x + 1) * nz * m) });
                let line = &mut s.lines[0];
                for (slab, field) in slabs.into_iter().zip(&outs) {
                    plans.inverse.process_with_scratch(slab, &mut s.fft);
                    for y in (0..m).filter(|&y| footprint.contains(x, y)) {
                        for (kz, value) in s.z_line.iter_mut().enumerate() {
                            *value = slab[kz * m + y];
                        }
                        s.z_line[0].im = T::zero();
                        s.z_line[nz - 1].im = T::zero();
                        plans
                            .c2r
                            .process_with_scratch(&mut s.z_line, line, &mut s.fft)
                            .expect("buffer lengths are fixed at construction");
                        let p = (x * m + y) * m;
                        let to = unsafe { field.slice(p..p + m) };
                        for (to, &value) in to.iter_mut().zip(line.iter()) {
                            *to = value.wide();
                        }
                    }
                }
            }
        });
    }
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The projection's factors per mode, computed once per solver: 1 / |s|^2 (0 where |s| = 0, so
/// that the projection term vanishes there) and 1 / (m^3 a) (0 at the mean mode). Both depend
/// on ky and kx only through |ky| and |kx| (s^2 and l are exactly even), so rows are kept for
/// ky in 0..=m/2: index ((kz * (m/2 + 1)) + min(ky, m - ky)) * m + kx. Every value is stored
/// twice, once for the real and once for the imaginary part of the mode, so that the
/// projection runs over the spectrum as plain reals (no shuffles). Computed in f64 and rounded
/// to the solver's type.
struct Table<T: Real> {
    m: usize,
    inv_s2: Vec<T>,
    scale: Vec<T>,
    /// s(kx), each twice.
    sine: Vec<T>,
}

impl<T: Real> Table<T> {
    /// The factors for a = a0 + mu l; the same IEEE operations, in the same order, as the
    /// per-row computation this table replaces.
    fn new(sine: &[f64], laplacian: &[f64], a0: f64, mu: f64) -> Table<T> {
        let m = sine.len();
        let half = m / 2 + 1;
        let normalisation = 1.0 / (m * m * m) as f64;
        let mut inv_s2 = Vec::with_capacity(2 * half * half * m);
        let mut scale = Vec::with_capacity(2 * half * half * m);
        for kz in 0..half {
            for ky in 0..half {
                let (syy, szz) = (sine[ky] * sine[ky], sine[kz] * sine[kz]);
                let (ly, lz) = (laplacian[ky], laplacian[kz]);
                for kx in 0..m {
                    let s2 = sine[kx] * sine[kx] + syy + szz;
                    let inverse = if s2 > 0.0 { 1.0 / s2 } else { 0.0 };
                    let mean = kx == 0 && ky == 0 && kz == 0;
                    let factor = if mean {
                        0.0
                    } else {
                        normalisation / (a0 + mu * (laplacian[kx] + ly + lz))
                    };
                    inv_s2.extend([T::of(inverse); 2]);
                    scale.extend([T::of(factor); 2]);
                }
            }
        }
        let sine = sine.iter().flat_map(|&s| [T::of(s); 2]).collect();
        Table {
            m,
            inv_s2,
            scale,
            sine,
        }
    }

    /// The row (kz, ky) along kx, each value twice: (1 / |s|^2, 1 / (m^3 a)).
    #[inline(always)]
    fn row(&self, kz: usize, ky: usize) -> (&[T], &[T]) {
        let m = self.m;
        let p = 2 * (kz * (m / 2 + 1) + ky.min(m - ky)) * m;
        (&self.inv_s2[p..p + 2 * m], &self.scale[p..p + 2 * m])
    }
}

/// What the projection needs.
struct Symbols<'a, T: Real> {
    sine: &'a [T],
    table: &'a Table<T>,
}

/// Replaces w^ by u^ = (w^ - s (s . w^) / |s|^2) / a (divided by m^3) on the x lines of one
/// tile, `[kz, ky0, rows]`; u^(0) = 0. With `avx2` the same code compiled for AVX2: the same
/// IEEE operations in the same order (no contraction), so bitwise the same result.
fn project_tile<T: Real>(
    avx2: bool,
    symbols: &Symbols<'_, T>,
    at: [usize; 3],
    tile: &mut [Vec<Complex<T>>; 3],
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: `avx2` is set only where the CPU has AVX2.
        unsafe { project_tile_avx2(symbols, at, tile) };
        return;
    }
    let _ = avx2;
    project_tile_body(symbols, at, tile);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn project_tile_avx2<T: Real>(
    symbols: &Symbols<'_, T>,
    at: [usize; 3],
    tile: &mut [Vec<Complex<T>>; 3],
) {
    project_tile_body(symbols, at, tile);
}

#[inline(always)]
fn project_tile_body<T: Real>(
    symbols: &Symbols<'_, T>,
    [kz, ky0, rows]: [usize; 3],
    tile: &mut [Vec<Complex<T>>; 3],
) {
    let Symbols { sine, table } = *symbols;
    let m = sine.len();
    // The complex operations of the projection (complex times real, sums and differences)
    // act on the real and imaginary parts alike: the same IEEE operations on the spectrum as
    // plain reals, real and imaginary parts interleaved.
    let [wx, wy, wz] = tile.each_mut().map(|w| as_reals(&mut w[..rows * m]));
    let sine_x = &table.sine[..2 * m];
    for r in 0..rows {
        let ky = ky0 + r;
        let (inv_s2_row, scale_row) = table.row(kz, ky);
        let row = 2 * r * m..2 * (r + 1) * m;
        let (sy, sz) = (sine[ky], sine[kz]);
        for ((((wx, wy), wz), (&inv_s2, &scale)), &sx) in wx[row.clone()]
            .iter_mut()
            .zip(&mut wy[row.clone()])
            .zip(&mut wz[row])
            .zip(inv_s2_row.iter().zip(scale_row))
            .zip(sine_x)
        {
            let dot = *wx * sx + *wy * sy + *wz * sz;
            let sw = dot * inv_s2;
            *wx = (*wx - sw * sx) * scale;
            *wy = (*wy - sw * sy) * scale;
            *wz = (*wz - sw * sz) * scale;
        }
    }
}

/// The real and imaginary parts of `values`, interleaved.
#[inline(always)]
fn as_reals<T: Real>(values: &mut [Complex<T>]) -> &mut [T] {
    let len = 2 * values.len();
    // SAFETY: `Complex<T>` is `repr(C)` with fields re, im: two T without padding, with
    // the alignment of T; the borrow of `values` is handed on.
    unsafe { std::slice::from_raw_parts_mut(values.as_mut_ptr().cast::<T>(), len) }
}

impl Source<'_> {
    /// The source's z line at (x, y), per component, rounded to T, into `lines`.
    #[inline]
    fn column<T: Real>(
        &self,
        grid: &Grid,
        params: &FluidParams,
        x: usize,
        y: usize,
        lines: &mut [Vec<T>; 3],
        pad: &mut [f64],
    ) {
        let m = grid.m;
        let p = (x * m + y) * m;
        match *self {
            Source::Force(force) => {
                for (line, f) in lines.iter_mut().zip(force) {
                    for (to, &value) in line.iter_mut().zip(&f[p..p + m]) {
                        *to = T::of(value);
                    }
                }
            }
            Source::Inertial {
                force,
                previous,
                support,
                avx2,
            } => {
                let force = support.is_none_or(|s| s.contains(x, y)).then_some(force);
                #[cfg(target_arch = "x86_64")]
                if avx2 {
                    // SAFETY: `avx2` is set only where the CPU has AVX2.
                    unsafe {
                        inertial_column_avx2(grid, params, force, previous, [x, y], lines, pad)
                    };
                    return;
                }
                let _ = avx2;
                inertial_column(grid, params, force, previous, [x, y], lines, pad);
            }
        }
    }
}

/// [`inertial_column`] compiled for AVX2: bitwise the same result.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn inertial_column_avx2<T: Real>(
    grid: &Grid,
    params: &FluidParams,
    force: Option<&[Vec<f64>; 3]>,
    u: &[Vec<f64>; 3],
    at: [usize; 2],
    lines: &mut [Vec<T>; 3],
    pad: &mut [f64],
) {
    inertial_column(grid, params, force, u, at, lines, pad);
}

/// w = rho u^n / dt - rho (upwind advection of u^n, if on) + f^n on the z line (x, y): the
/// arithmetic of [`super::upwind_advection`] followed by the sum, one line at a time, in f64;
/// the sum is rounded to T.
#[inline(always)]
fn inertial_column<T: Real>(
    grid: &Grid,
    params: &FluidParams,
    force: Option<&[Vec<f64>; 3]>,
    u: &[Vec<f64>; 3],
    [x, y]: [usize; 2],
    lines: &mut [Vec<T>; 3],
    pad: &mut [f64],
) {
    let FluidParams { rho, dt, .. } = *params;
    let m = grid.m;
    let p = (x * m + y) * m;
    // pad[m + 2..] holds m zeros: the force's exact value off its support.
    let (pad, zeros) = pad.split_at_mut(m + 2);
    let zeros = &zeros[..m];
    let force_line = |c: usize| force.map_or(&*zeros, |f| &f[c][p..p + m]);
    if !params.advection {
        for (c, (line, u)) in lines.iter_mut().zip(u).enumerate() {
            for ((w, &f), &u) in line.iter_mut().zip(force_line(c)).zip(&u[p..p + m]) {
                *w = T::of(rho / dt * u + f);
            }
        }
        return;
    }
    let inv_h = 1.0 / grid.h;
    let rho_dt = rho / dt;
    let column = |i: usize, j: usize| (i * m + j) * m;
    let (x_up, x_down) = (column((x + 1) % m, y), column((x + m - 1) % m, y));
    let (y_up, y_down) = (column(x, (y + 1) % m), column(x, (y + m - 1) % m));
    let [vx, vy, vz] = u.each_ref().map(|c| &c[p..p + m]);
    // One upwind term v D^± of (4.11), branch free so that the line loop vectorises; the value
    // is the selected branch's, bit for bit.
    #[inline(always)]
    fn upwind(v: f64, forward: f64, here: f64, backward: f64) -> f64 {
        let downwind = v * (forward - here);
        let upwind = v * (here - backward);
        if v < 0.0 {
            downwind
        } else if v > 0.0 {
            upwind
        } else {
            0.0
        }
    }
    for (c, (line, component)) in lines.iter_mut().zip(u).enumerate() {
        // z neighbours from a periodically padded copy of the line.
        pad[1..m + 1].copy_from_slice(&component[p..p + m]);
        pad[0] = pad[m];
        pad[m + 1] = pad[1];
        let here = &pad[1..m + 1];
        let (zu, zd) = (&pad[2..m + 2], &pad[..m]);
        let (xu, xd) = (&component[x_up..x_up + m], &component[x_down..x_down + m]);
        let (yu, yd) = (&component[y_up..y_up + m], &component[y_down..y_down + m]);
        let f = force_line(c);
        let line = &mut line[..m];
        for k in 0..m {
            let h = here[k];
            let sum = upwind(vx[k], xu[k], h, xd[k])
                + upwind(vy[k], yu[k], h, yd[k])
                + upwind(vz[k], zu[k], h, zd[k]);
            line[k] = T::of(rho_dt * h - rho * (sum * inv_h) + f[k]);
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
            precision: Precision::Double,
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
