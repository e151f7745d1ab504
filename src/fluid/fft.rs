//! The three-dimensional real-to-complex FFT of a periodic m^3 field.
//!
//! Forward: a real-to-complex transform (realfft) along the contiguous z axis, then complex
//! transforms (rustfft) along y and x. The spectrum is stored as m x m x (m/2 + 1) complex
//! values, index (kx * m + ky) * (m/2 + 1) + kz, kz fastest; kx and ky run over 0..m (k and k - m
//! are the same wavenumber), kz over 0..=m/2. The sign convention is
//! F(k) = sum_j f(j) exp(-2 pi i k . j / m), unnormalised: [`Fft3::inverse`] of
//! [`Fft3::forward`] returns m^3 times the input.

use std::sync::Arc;

use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

/// Plans and scratch for 3-D FFTs of one grid size; transforms allocate nothing.
pub struct Fft3 {
    m: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
    /// One real z line (the real-to-complex transform overwrites its input).
    line: Vec<f64>,
    /// (m/2 + 1) lines of length m gathered along the y or x axis.
    lines: Vec<Complex<f64>>,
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
            lines: vec![Complex::default(); nz * m],
            scratch: vec![Complex::default(); scratch_len],
        }
    }

    /// Cells per side.
    pub fn m(&self) -> usize {
        self.m
    }

    /// Length of a spectrum, m * m * (m/2 + 1).
    pub fn spectrum_len(&self) -> usize {
        self.m * self.m * (self.m / 2 + 1)
    }

    /// The unnormalised forward transform of the real field `field` (length m^3) into
    /// `spectrum` (length [`Fft3::spectrum_len`]).
    pub fn forward(&mut self, field: &[f64], spectrum: &mut [Complex<f64>]) {
        let (m, nz) = (self.m, self.m / 2 + 1);
        assert_eq!(field.len(), m * m * m, "field is not m^3");
        assert_eq!(spectrum.len(), self.spectrum_len(), "wrong spectrum length");
        for (input, output) in field.chunks_exact(m).zip(spectrum.chunks_exact_mut(nz)) {
            self.line.copy_from_slice(input);
            self.r2c
                .process_with_scratch(&mut self.line, output, &mut self.scratch)
                .expect("buffer lengths are fixed at construction");
        }
        for (outer_stride, axis_stride) in [(m * nz, nz), (nz, m * nz)] {
            transform_axis(
                spectrum,
                m,
                outer_stride,
                axis_stride,
                self.forward.as_ref(),
                &mut self.lines,
                &mut self.scratch,
            );
        }
    }

    /// The unnormalised inverse transform of `spectrum` into the real field `field`. The
    /// spectrum is used as scratch and holds garbage afterwards. Only the Hermitian part of the
    /// spectrum is represented by a real field; round-off in the imaginary parts of the
    /// self-conjugate z modes (kz = 0, m/2) is dropped.
    pub fn inverse(&mut self, spectrum: &mut [Complex<f64>], field: &mut [f64]) {
        let (m, nz) = (self.m, self.m / 2 + 1);
        assert_eq!(field.len(), m * m * m, "field is not m^3");
        assert_eq!(spectrum.len(), self.spectrum_len(), "wrong spectrum length");
        for (outer_stride, axis_stride) in [(nz, m * nz), (m * nz, nz)] {
            transform_axis(
                spectrum,
                m,
                outer_stride,
                axis_stride,
                self.inverse.as_ref(),
                &mut self.lines,
                &mut self.scratch,
            );
        }
        for (input, output) in spectrum.chunks_exact_mut(nz).zip(field.chunks_exact_mut(m)) {
            input[0].im = 0.0;
            input[nz - 1].im = 0.0;
            self.c2r
                .process_with_scratch(input, output, &mut self.scratch)
                .expect("buffer lengths are fixed at construction");
        }
    }
}

/// Applies `fft` (length m) along one of the two complex axes of the spectrum: for each of the m
/// values of the other complex axis (offset `outer_stride`), the m x (m/2 + 1) values at offsets
/// q * `axis_stride` + kz are gathered into contiguous lines, transformed, and scattered back.
fn transform_axis(
    spectrum: &mut [Complex<f64>],
    m: usize,
    outer_stride: usize,
    axis_stride: usize,
    fft: &dyn Fft<f64>,
    lines: &mut [Complex<f64>],
    scratch: &mut [Complex<f64>],
) {
    let nz = m / 2 + 1;
    for outer in 0..m {
        let block = &mut spectrum[outer * outer_stride..];
        for q in 0..m {
            let row = &block[q * axis_stride..][..nz];
            for (kz, &value) in row.iter().enumerate() {
                lines[kz * m + q] = value;
            }
        }
        fft.process_with_scratch(lines, scratch);
        for q in 0..m {
            let row = &mut block[q * axis_stride..][..nz];
            for (kz, value) in row.iter_mut().enumerate() {
                *value = lines[kz * m + q];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The transform of a single real Fourier mode cos(2 pi k . j / m) is m^3 / 2 at k and at
    /// -k (only k is stored when kz > 0), and the round trip returns m^3 times the input.
    #[test]
    fn single_mode_and_round_trip() {
        let m = 8;
        let nz = m / 2 + 1;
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
            let at = [idx / (m * nz), (idx / nz) % m, idx % nz];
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
