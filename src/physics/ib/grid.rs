//! The periodic Eulerian lattice g_{h,m} of (4.1)-(4.2): points j h for j in Z_m^3, with
//! arithmetic modulo m.

use crate::physics::param::{require_positive, ParamError};

/// A periodic cubic grid of `m` cells per side and mesh width `h` (cm).
///
/// Fields on the grid are stored as flat `Vec<f64>` of length m^3 in row-major order with the
/// third index fastest: the value at (i, j, k) is at `(i * m + j) * m + k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Cells per side.
    pub m: usize,
    /// Mesh width h (cm).
    pub h: f64,
}

impl Grid {
    /// The grid with `m` cells per side over a periodic box of side `box_cm`; h = box_cm / m.
    /// `m` must be even and at least 8 (the 4-point kernel needs 4 distinct cells on each side,
    /// and the central difference D0 assumes even m for its null modes at m/2).
    pub fn new(m: usize, box_cm: f64) -> Result<Grid, ParamError> {
        if m < 8 || m % 2 != 0 {
            return Err(ParamError::new(
                "grid",
                m,
                "must be an even number of cells per side, at least 8",
            ));
        }
        let box_cm = require_positive("box_nm", box_cm)?;
        Ok(Grid {
            m,
            h: box_cm / m as f64,
        })
    }

    /// Side of the periodic box (cm).
    pub fn box_length(&self) -> f64 {
        self.h * self.m as f64
    }

    /// Number of grid points, m^3.
    pub fn len(&self) -> usize {
        self.m * self.m * self.m
    }

    /// Always false: a grid has at least 8^3 points.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The flat index of grid point (i, j, k), each already reduced modulo m.
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.m + j) * self.m + k
    }

    /// Reduces any integer grid coordinate modulo m.
    #[inline]
    pub fn wrap(&self, i: i64) -> usize {
        i.rem_euclid(self.m as i64) as usize
    }
}
