//! The paper's own numbers, the only values of the report not read from the store; each is
//! labelled "paper" where it is shown. Lim & Peskin, SIAM J. Sci. Comput. 25 (2004).

/// (5.12): the bending modulus per unit spring stiffness, A / S0 (cm^3).
pub const BEND_MODULUS_PER_S0_CM3: f64 = 6.1278e-18;
/// (5.13): the twist modulus per unit spring stiffness, C / S0 (cm^3).
pub const TWIST_MODULUS_PER_S0_CM3: f64 = 3.9753e-18;
/// (6.3): the critical angular frequency of Wolgemuth, Powers and Goldstein's theory (1/s), as
/// the paper evaluates it (reproduced with L = 231.4 nm, docs/model.md).
pub const THEORY_OMEGA_C_PER_S: f64 = 62.0299;
/// (6.4): the crankshafting rate at onset of the same theory (1/s).
pub const THEORY_CHI_C_PER_S: f64 = 3.2020;

/// A row of Table 2: the measured motor frequency (Hz) and the motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Table2Row {
    /// Motor frequency (Hz), an output of the paper's runs.
    pub frequency_hz: f64,
    /// Overwhirling (true) or twirling (false).
    pub overwhirling: bool,
}

/// Table 2: motor frequency and dynamical motion.
pub const TABLE2: [Table2Row; 6] = [
    Table2Row {
        frequency_hz: 1.6949,
        overwhirling: false,
    },
    Table2Row {
        frequency_hz: 2.7397,
        overwhirling: false,
    },
    Table2Row {
        frequency_hz: 2.7855,
        overwhirling: false,
    },
    Table2Row {
        frequency_hz: 2.8249,
        overwhirling: true,
    },
    Table2Row {
        frequency_hz: 2.9126,
        overwhirling: true,
    },
    Table2Row {
        frequency_hz: 3.4364,
        overwhirling: true,
    },
];

/// Section 6: the critical motor frequency lies between these (Hz).
pub const CRITICAL_BRACKET_HZ: [f64; 2] = [2.7855, 2.8249];

/// Section 6: the frequency of the bistability experiment (Hz), just below critical.
pub const BISTABILITY_FREQUENCY_HZ: f64 = 2.7397;

/// Table 3 and section 6: steps of a typical run, CPU seconds per step, and CPU days in all.
pub const RUN_STEPS: u64 = 3_000_000;
/// CPU seconds per step on an SGI Origin 2000.
pub const CPU_S_PER_STEP: f64 = 1.26;
