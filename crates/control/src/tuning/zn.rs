//! Closed-loop Ziegler-Nichols tuning from the model (thesis 5.3, Table 5.2).
//!
//! The critical gain `Kcr` and period `Pcr` come from the first imaginary-axis crossing
//! of the root locus of `K H P` ([`crate::rootlocus::critical_gain`]). Thesis Table 5.2:
//!
//! | controller | K         | Ti        | Td          |
//! |------------|-----------|-----------|-------------|
//! | P          | 0.5 Kcr   | inf       | 0           |
//! | PI         | 0.45 Kcr  | 0.83 Pcr  | 0           |
//! | PID        | 0.6 Kcr   | 0.5 Pcr   | 0.125 Pcr   |
//!
//! The thesis prints its PI (Eq 5.6) as `0.864 (1 + 1 / (3.46e-4 s)) = 0.864 + 2894/s`.
//! The two forms disagree: `K / Ti = 0.864 / 3.46e-4 = 2497`, while `2894 = 1 / 3.455e-4`
//! is `1 / Ti` without the factor `K`. Table 5.2 with `Kcr = 1.9218`, `Pcr = 0.4004 ms`
//! gives `K = 0.8648`, `Ti = 3.323e-4 s` (`Ki = 2602`); only the printed parallel form
//! `0.864 + 2894/s` reproduces the thesis's margins, bandwidth and step (docs/golden.md), so it
//! is kept as [`ZnReport::thesis_printed`].

use plant::Zpk;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::pid::{Pid, StandardForm};
use crate::rootlocus::{self, AxisCrossing};

/// The three rules of Table 5.2 and the thesis's printed PI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZnReport {
    /// The critical point (first positive-gain crossing).
    pub critical: AxisCrossing,
    /// Every imaginary-axis crossing of the locus, positive and negative gain.
    pub crossings: Vec<AxisCrossing>,
    /// P: 0.5 Kcr.
    pub p: Pid,
    /// PI: 0.45 Kcr, Ti = 0.83 Pcr.
    pub pi: Pid,
    /// PID: 0.6 Kcr, Ti = 0.5 Pcr, Td = 0.125 Pcr (derivative filter `tf_s`).
    pub pid: Pid,
    /// Thesis Eq 5.6 as printed in parallel form: 0.864 + 2894/s.
    pub thesis_printed: Pid,
    /// The standard form the thesis printed beside it: 0.864 (1 + 1/(3.46e-4 s)).
    pub thesis_printed_standard: Pid,
}

/// Why the thesis's two printed forms of Eq 5.6 differ.
pub const THESIS_FORMS_NOTE: &str = "thesis Eq 5.6 prints 0.864 (1 + 1/(3.46e-4 s)) = 0.864 + 2894/s, \
but K/Ti = 0.864/3.46e-4 = 2497: 2894 = 1/3.455e-4 is 1/Ti without the factor K. Table 5.2 \
with the model's Kcr and Pcr gives the PI above; only the printed parallel form 0.864 + 2894/s \
reproduces the thesis's margins (92 deg, 4.1 dB), bandwidth (21.4 Hz) and step (29 ms)";

/// Ziegler-Nichols from the loop `H P` (unit controller); the PID's derivative gets the
/// filter time constant `tf_s` (0: unfiltered).
pub fn zn(hp: &Zpk, tf_s: f64) -> Result<ZnReport> {
    let crossings = rootlocus::axis_crossings(hp)?;
    let critical = rootlocus::critical_gain(hp)?;
    let kcr = critical.gain;
    let pcr = critical.period_s.unwrap_or(f64::INFINITY);
    let p = Pid::pi(0.5 * kcr, 0.0);
    let pi = Pid::from_standard(StandardForm {
        k: 0.45 * kcr,
        ti_s: Some(0.83 * pcr),
        td_s: 0.0,
    });
    let mut pid = Pid::from_standard(StandardForm {
        k: 0.6 * kcr,
        ti_s: Some(0.5 * pcr),
        td_s: 0.125 * pcr,
    });
    pid.tf_s = tf_s;
    Ok(ZnReport {
        critical,
        crossings,
        p,
        pi,
        pid,
        thesis_printed: Pid::pi(0.864, 2894.0),
        thesis_printed_standard: Pid::from_standard(StandardForm {
            k: 0.864,
            ti_s: Some(3.46e-4),
            td_s: 0.0,
        }),
    })
}
