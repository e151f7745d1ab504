//! The immersed boundary coupling of section 4: the periodic grid (4.1)-(4.2), the 4-point
//! kernel (4.10), spreading (4.9) and interpolation (4.13).

pub mod footprint;
pub mod grid;
pub mod kernel;
pub mod transfer;

pub use footprint::Footprint;
pub use grid::Grid;
pub use kernel::{phi, Stencil};
pub use transfer::Stencils;
