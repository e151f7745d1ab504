//! The three-dimensional real-to-complex FFT of a periodic m^3 field.
//!
//! Forward: a real-to-complex transform (realfft) along the contiguous z axis, written out
//! transposed so that y is contiguous; complex transforms (rustfft) along y; one transposition
//! so that x is contiguous; complex transforms along x. The spectrum is stored as
//! (m/2 + 1) x m x m complex values, index (kz * m + ky) * m + kx, kx fastest; kx and ky run over
//! 0..m (k and k - m are the same wavenumber), kz over 0..=m/2. The sign convention is
//! F(k) = sum_j f(j) exp(-2 pi i k . j / m), unnormalised: [`Fft3::inverse`] of
//! [`Fft3::forward`] returns m^3 times the input.

use std::sync::Arc;

use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

/// Side of the square tiles of the x-y transposition.
const TILE: usize = 16;

/// Plans and scratch for 3-D FFTs of one grid size; transforms allocate nothing.
pub struct Fft3 {
    m: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
    /// One real z line (the real-to-complex transform overwrites its input).
    line: Vec<f64>,
    /// One transformed z line, m/2 + 1 values.
    z_line: Vec<Complex<f64>>,
    /// The half-transformed field with y contiguous: index (x * (m/2 + 1) + kz) * m + y.
    y_major: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl std::fmt::Debug for Fft3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fft3")
            .field("m", &self.m)
            .finish_non_exhaustive()
    }
}

impl Fft3 {
    /// Plans the transforms of an m^3 grid (m even).
    pub fn new(m: usize) -> Fft3 {
        assert!(m >= 2 && m % 2 == 0, "Fft3 needs an even m, got {m}");
        let mut real_planner = RealFftPlanner::<f64>::new();
        let r2c = real_planner.plan_fft_forward(m);
        let c2r = real_planner.plan_fft_inverse(m);
        let mut planner = FftPlanner::<f64>::new();
        let forward = planner.plan_fft_forward(m);
        let inverse = planner.plan_fft_inverse(m);
        let scratch_len = [
            r2c.get_scratch_len(),
            c2r.get_scratch_len(),
            forward.get_inplace_scratch_len(),
            inverse.get_inplace_scratch_len(),
        ]
        .into_iter()
        .max()
        .unwrap_or(0);
        let nz = m / 2 + 1;
        Fft3 {
            m,
            r2c,
            c2r,
            forward,
            inverse,
            line: vec![0.0; m],
            z_line: vec![Complex::default(); nz],
            y_major: vec![Complex::default(); m * m * nz],
            scratch: vec![Complex::default(); scratch_len],
        }
    }

    /// Cells per side.
    pub fn m(&self) -> usize {
        self.m
    }

    /// Length of a spectrum, (m/2 + 1) * m * m.
    pub fn spectrum_len(&self) -> usize {
        self.m * self.m * (self.m / 2 + 1)
    }

    /// The unnormalised forward transform of the real field `field` (length m^3) into
    /// `spectrum` (length [`Fft3::spectrum_len`]).
    pub fn forward(&mut self, field: &[f64], spectrum: &mut [Complex<f64>]) {
        let (m, nz) = (self.m, self.m / 2 + 1);
        assert_eq!(field.len(), m * m * m, "field is not m^3");
        assert_eq!(spectrum.len(), self.spectrum_len(), "wrong spectrum length");
        for (x, slab) in self.y_major.chunks_exact_mut(nz * m).enumerate() {
            for y in 0..m {
                let p = (x * m + y) * m;
                self.line.copy_from_slice(&field[p..p + m]);
                self.r2c
                    .process_with_scratch(&mut self.line, &mut self.z_line, &mut self.scratch)
                    .expect("buffer lengths are fixed at construction");
                for (kz, &value) in self.z_line.iter().enumerate() {
                    slab[kz * m + y] = value;
                }
            }
        }
        self.forward
            .process_with_scratch(&mut self.y_major, &mut self.scratch);
        transpose_xy(m, &self.y_major, spectrum, Direction::ToSpectrum);
        self.forward
            .process_with_scratch(spectrum, &mut self.scratch);
    }

    /// The unnormalised inverse transform of `spectrum` into the real field `field`. The
    /// spectrum is used as scratch and holds garbage afterwards. Only the Hermitian part of the
    /// spectrum is represented by a real field; round-off in the imaginary parts of the
    /// self-conjugate z modes (kz = 0, m/2) is dropped.
    pub fn inverse(&mut self, spectrum: &mut [Complex<f64>], field: &mut [f64]) {
        let (m, nz) = (self.m, self.m / 2 + 1);
        assert_eq!(field.len(), m * m * m, "field is not m^3");
        assert_eq!(spectrum.len(), self.spectrum_len(), "wrong spectrum length");
        self.inverse
            .process_with_scratch(spectrum, &mut self.scratch);
        transpose_xy(m, spectrum, &mut self.y_major, Direction::FromSpectrum);
        self.inverse
            .process_with_scratch(&mut self.y_major, &mut self.scratch);
        for (x, slab) in self.y_major.chunks_exact(nz * m).enumerate() {
            for y in 0..m {
                for (kz, value) in self.z_line.iter_mut().enumerate() {
                    *value = slab[kz * m + y];
                }
                self.z_line[0].im = 0.0;
                self.z_line[nz - 1].im = 0.0;
                let p = (x * m + y) * m;
                self.c2r
                    .process_with_scratch(&mut self.z_line, &mut field[p..p + m], &mut self.scratch)
                    .expect("buffer lengths are fixed at construction");
            }
        }
    }
}

/// Which way [`transpose_xy`] copies.
#[derive(Clone, Copy)]
enum Direction {
    /// From the y-major layout (x, kz, y) to the spectrum layout (kz, y, x).
    ToSpectrum,
    /// From the spectrum layout (kz, y, x) back to the y-major layout (x, kz, y).
    FromSpectrum,
}

/// Copies between the y-major layout, index (x * (m/2 + 1) + kz) * m + y, and the spectrum
/// layout, index (kz * m + y) * m + x: for each kz an m x m transposition, in square tiles so
/// that both sides stay in cache.
fn transpose_xy(m: usize, from: &[Complex<f64>], to: &mut [Complex<f64>], direction: Direction) {
    let nz = m / 2 + 1;
    let y_major = |x: usize, kz: usize, y: usize| (x * nz + kz) * m + y;
    let spectral = |x: usize, kz: usize, y: usize| (kz * m + y) * m + x;
    for kz in 0..nz {
        for x0 in (0..m).step_by(TILE) {
            for y0 in (0..m).step_by(TILE) {
                for x in x0..(x0 + TILE).min(m) {
                    for y in y0..(y0 + TILE).min(m) {
                        let (src, dst) = match direction {
                            Direction::ToSpectrum => (y_major(x, kz, y), spectral(x, kz, y)),
                            Direction::FromSpectrum => (spectral(x, kz, y), y_major(x, kz, y)),
                        };
                        to[dst] = from[src];
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The transform of a single real Fourier mode cos(2 pi k . j / m) is m^3 / 2 at k and at
    /// -k (only k is stored when kz > 0, at index (kz * m + ky) * m + kx), and the round trip
    /// returns m^3 times the input.
    #[test]
    fn single_mode_and_round_trip() {
        let m = 8;
        let k = [1usize, 3, 2];
        let mut fft = Fft3::new(m);
        let field: Vec<f64> = (0..m * m * m)
            .map(|p| {
                let j = [p / (m * m), (p / m) % m, p % m];
                let phase: usize = (0..3).map(|a| k[a] * j[a]).sum();
                (2.0 * std::f64::consts::PI * phase as f64 / m as f64).cos()
            })
            .collect();
        let mut spectrum = vec![Complex::default(); fft.spectrum_len()];
        fft.forward(&field, &mut spectrum);
        let n3 = (m * m * m) as f64;
        for (idx, value) in spectrum.iter().enumerate() {
            let at = [idx % m, (idx / m) % m, idx / (m * m)];
            let expected = if at == k { n3 / 2.0 } else { 0.0 };
            assert!(
                (value - Complex::new(expected, 0.0)).norm() < 1e-9,
                "mode {at:?}: {value}"
            );
        }
        let mut back = vec![0.0; m * m * m];
        fft.inverse(&mut spectrum, &mut back);
        for (b, f) in back.iter().zip(&field) {
            assert!((b / n3 - f).abs() < 1e-13);
        }
    }
}
