//! The fluid solve (4.11)-(4.12) by FFT on the periodic grid.
