//! Published values of Appendix A, for comparison (golden data).

use serde::Serialize;

use crate::model::Active;

/// One row of Table 2 ("Comparison of theoretical and computational model regarding
/// values computed for c"), thesis Appendix A.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Table2Row {
    /// Drive, V_RMS.
    pub v_rms: f64,
    /// Active elements.
    pub active: Active,
    /// Theoretical model (Xu et al., ref 7), c in 1e6 / m^3.
    pub c_theory_1e6_per_m3: f64,
    /// The paper's percent error of the theoretical c in Eq 5, %.
    pub theory_percent_error: f64,
    /// The paper's computational model (left Riemann sum, 1000 subintervals, stop at
    /// 0.001 % error, start at c = 1e6 / m^3), c in 1e6 / m^3.
    pub c_computational_1e6_per_m3: f64,
}

const fn row(v_rms: f64, active: Active, t: f64, p: f64, c: f64) -> Table2Row {
    Table2Row {
        v_rms,
        active,
        c_theory_1e6_per_m3: t,
        theory_percent_error: p,
        c_computational_1e6_per_m3: c,
    }
}

/// Table 2 of Appendix A, in its order.
pub const TABLE2: [Table2Row; 12] = [
    row(200.0, Active::Eap, 0.1786, 0.0066, 0.5591),
    row(200.0, Active::Esc, 0.3774, 0.0384, 1.2579),
    row(200.0, Active::Both, 0.5714, 0.0409, 1.3692),
    row(400.0, Active::Eap, 1.3158, 0.0308, 0.7667),
    row(400.0, Active::Esc, 1.0000, 0.0580, 1.7924),
    row(400.0, Active::Both, 2.0964, 0.0160, 1.9510),
    row(800.0, Active::Eap, 3.3340, 0.2627, 1.0511),
    row(800.0, Active::Esc, 1.2500, 0.1278, 2.5540),
    row(800.0, Active::Both, 3.8910, 0.1951, 2.7523),
    row(1600.0, Active::Eap, 5.5866, 0.7582, 1.4978),
    row(1600.0, Active::Esc, 3.2250, 0.0697, 3.6392),
    row(1600.0, Active::Both, 6.5876, 0.7117, 3.9138),
];

/// The paper's stopping rule: `|LHS - RHS| / RHS < 0.001 %` of Eq 5.
pub const STOPPING_TOL_PCT: f64 = 0.001;

/// The paper's trade-study voltages, V_RMS.
pub const STUDY_VOLTAGES_V_RMS: [f64; 2] = [100.0, 650.0];
