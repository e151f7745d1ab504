//! The set of grid columns (x, y) — whole z lines — that a set of stencils touches: where a
//! spread force can be nonzero, and where an interpolation reads the velocity.

use super::Grid;

/// A set of (x, y) columns of an m^3 grid; each column is the z line of m points at that x, y.
/// Allocation free after construction.
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    m: usize,
    /// Column (x, y) at x * m + y.
    column: Vec<bool>,
    /// The x with at least one column, in increasing order once [`Footprint::finish`]ed.
    xs: Vec<usize>,
    has_x: Vec<bool>,
    full: bool,
}

impl Footprint {
    /// The empty footprint of `grid`.
    pub fn empty(grid: &Grid) -> Footprint {
        let m = grid.m;
        Footprint {
            m,
            column: vec![false; m * m],
            xs: Vec::with_capacity(m),
            has_x: vec![false; m],
            full: false,
        }
    }

    /// Every column of `grid`.
    pub fn full(grid: &Grid) -> Footprint {
        let m = grid.m;
        Footprint {
            m,
            column: vec![true; m * m],
            xs: (0..m).collect(),
            has_x: vec![true; m],
            full: true,
        }
    }

    /// Cells per side.
    pub fn m(&self) -> usize {
        self.m
    }

    /// Makes this set a copy of `other` (of the same grid) without allocating.
    pub fn copy_from(&mut self, other: &Footprint) {
        assert_eq!(self.m, other.m, "footprint of another grid");
        self.clear();
        self.column.copy_from_slice(&other.column);
        self.has_x.copy_from_slice(&other.has_x);
        self.xs.extend_from_slice(&other.xs);
        self.full = other.full;
    }

    /// Removes every column.
    pub fn clear(&mut self) {
        for &x in &self.xs {
            self.has_x[x] = false;
            self.column[x * self.m..(x + 1) * self.m].fill(false);
        }
        self.xs.clear();
        self.full = false;
    }

    /// Adds the column (x, y), both in 0..m.
    #[inline]
    pub fn insert(&mut self, x: usize, y: usize) {
        self.column[x * self.m + y] = true;
        if !self.has_x[x] {
            self.has_x[x] = true;
            self.xs.push(x);
        }
    }

    /// Sorts the x list and notes whether every column is present; call after inserting.
    pub fn finish(&mut self) {
        self.xs.sort_unstable();
        self.full = self.column.iter().all(|&c| c);
    }

    /// True if the column (x, y) is in the set.
    #[inline]
    pub fn contains(&self, x: usize, y: usize) -> bool {
        self.column[x * self.m + y]
    }

    /// True if every column is in the set.
    pub fn is_full(&self) -> bool {
        self.full
    }

    /// True if every column at `x` is in the set.
    pub fn is_full_at(&self, x: usize) -> bool {
        self.full || self.column[x * self.m..(x + 1) * self.m].iter().all(|&c| c)
    }

    /// The x that have at least one column, increasing.
    pub fn xs(&self) -> &[usize] {
        &self.xs
    }

    /// Number of columns.
    pub fn len(&self) -> usize {
        self.column.iter().filter(|&&c| c).count()
    }

    /// True if there are no columns.
    pub fn is_empty(&self) -> bool {
        self.xs.is_empty()
    }

    /// Sets the columns of the set to zero in each component of `field` (length m^3).
    pub fn zero(&self, field: &mut [Vec<f64>; 3]) {
        let m = self.m;
        for component in field.iter_mut() {
            assert_eq!(component.len(), m * m * m, "field is not m^3");
            for &x in &self.xs {
                for y in 0..m {
                    if self.contains(x, y) {
                        let p = (x * m + y) * m;
                        component[p..p + m].fill(0.0);
                    }
                }
            }
        }
    }
}
