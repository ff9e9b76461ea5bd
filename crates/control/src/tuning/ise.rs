//! PI, PID and PI-D tuned for the smallest integral squared error of a step (thesis
//! Eq 4.5), with the ISE computed exactly ([`crate::lyap::step_ise`]), not by a
//! truncated simulation.
//!
//! Unconstrained, the optimum may have gains of the wrong sign: on the thesis's
//! 6th-order loop it is `Kp = -3.312, Ki = +31317` (ISE 4.79e-4 um^2 s, docs/golden.md), a
//! controller zero in the right half plane, which is what the thesis reports in 5.3
//! ("negative controller gains"). The report names every wrong-signed gain, and says
//! when the optimum runs away to the search bound (unbounded). The constrained variant
//! keeps the gains right-signed and checks the voltage limits for a given step by
//! simulating the saturated sampled-data loop ([`crate::sampled::simulate`]): a
//! candidate is admissible only if the controller output never leaves the limits and
//! the sampled loop settles.

use plant::Ss;
use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};
use crate::loops::closed_loop_ss;
use crate::lyap::step_ise;
use crate::pid::{DerivativeOn, Pid};
use crate::reference::Reference;
use crate::sampled::{Drive, LoopConfig, simulate};
use crate::tuning::neldermead;

/// Which gains are tuned.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum IseStructure {
    /// `Kp + Ki / s`.
    Pi,
    /// `Kp + Ki / s + Kd s / (Tf s + 1)` on the error (needs `tf_s > 0`).
    Pid {
        /// Derivative filter time constant (s).
        tf_s: f64,
    },
    /// PI on the error, derivative on the measurement (thesis Fig 4.16).
    PiD {
        /// Derivative filter time constant (s); 0 allowed for a strictly proper plant.
        tf_s: f64,
    },
}

/// The voltage-limit check of the constrained variant.
#[derive(Debug, Clone, PartialEq)]
pub struct VoltageCheck {
    /// The sampled-data loop (plant, limits, converters) to simulate.
    pub cfg: LoopConfig,
    /// Step size (um).
    pub step_um: f64,
    /// Simulated time (s).
    pub duration_s: f64,
}

/// Options of [`ise`].
#[derive(Debug, Clone, PartialEq)]
pub struct IseOptions {
    /// Which gains.
    pub structure: IseStructure,
    /// Keep the gains right-signed (the sign of the loop's DC gain).
    pub sign_constraint: bool,
    /// Check the voltage limits by simulation.
    pub voltage: Option<VoltageCheck>,
    /// Starting controller (must give a stable loop); `None`: a slow integral controller.
    pub start: Option<Pid>,
    /// Iteration limit of the simplex.
    pub max_iter: usize,
}

impl Default for IseOptions {
    fn default() -> Self {
        IseOptions {
            structure: IseStructure::Pi,
            sign_constraint: false,
            voltage: None,
            start: None,
            max_iter: 4000,
        }
    }
}

/// How the search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IseStatus {
    /// The simplex converged to an interior optimum.
    Converged,
    /// The iteration limit was reached; the best iterate is reported.
    MaxIterations,
    /// The ISE keeps falling as the gains grow: the optimum is at the search bound.
    Unbounded,
}

/// The result of an ISE tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IseReport {
    /// The best controller found.
    pub pid: Pid,
    /// Its exact ISE for the step (um^2 s; unit step when no voltage check).
    pub ise_um2_s: f64,
    /// How the search ended.
    pub status: IseStatus,
    /// Simplex iterations.
    pub iterations: usize,
    /// Gains whose sign is opposite to the loop's DC gain ("kp", "ki", "kd").
    pub wrong_sign: Vec<String>,
    /// Whether the sign constraint and the voltage check were applied.
    pub constrained: bool,
    /// Sampled-loop figures at the optimum, when the voltage check was applied:
    /// (u_min V, u_max V).
    pub voltage_range_v: Option<(f64, f64)>,
}

const BOUND: f64 = 1e6;

fn build(structure: IseStructure, x: &[f64], scale: &[f64]) -> Pid {
    let g = |i: usize| x[i] * scale[i];
    match structure {
        IseStructure::Pi => Pid::pi(g(0), g(1)),
        IseStructure::Pid { tf_s } => Pid {
            kd: g(2),
            tf_s,
            ..Pid::pi(g(0), g(1))
        },
        IseStructure::PiD { tf_s } => Pid {
            kd: g(2),
            tf_s,
            derivative_on: DerivativeOn::Measurement,
            ..Pid::pi(g(0), g(1))
        },
    }
}

fn voltage_ok(v: &VoltageCheck, pid: &Pid) -> Option<(f64, f64)> {
    let step = Reference::Step {
        amplitude_um: v.step_um,
        t0_s: 0.0,
    };
    let (_, m) = simulate(&v.cfg, &Drive::Closed(*pid), &step, v.duration_s).ok()?;
    m.status.check().ok()?;
    let settled = m.steady_state_error_um.abs() <= 0.02 * v.step_um.abs();
    (m.saturation_fraction == 0.0 && settled).then_some((m.u_min_v, m.u_max_v))
}

/// Tune for the smallest exact ISE of a unit step (of `voltage.step_um` when given).
pub fn ise(p: &Ss, sensor_gain: f64, opts: &IseOptions) -> Result<IseReport> {
    if !p.timebase.is_continuous() {
        return Err(ControlError::BadModel(
            "ISE tuning needs a continuous plant".into(),
        ));
    }
    if let IseStructure::Pid { tf_s } = opts.structure {
        if !(tf_s > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "tf_s",
                reason: "an ISE-optimal PID with the derivative on the error needs a \
                         derivative filter (tf_s > 0): an unfiltered one turns the step into \
                         an impulse"
                    .into(),
            });
        }
    }
    let dc = p
        .dcgain()
        .map(|g| g * sensor_gain)
        .filter(|g| g.is_finite() && *g != 0.0)
        .ok_or_else(|| {
            ControlError::BadModel("ISE tuning needs a plant with a finite, nonzero DC gain".into())
        })?;
    let sgn = super::loop_sign(dc);
    let poles = p.poles()?;
    if poles.iter().any(|q| q.re >= 0.0) {
        return Err(ControlError::BadModel(
            "the plant is unstable (or has a pole at 0): ISE tuning needs a stable plant".into(),
        ));
    }
    let slow = poles.iter().map(|q| q.norm()).fold(f64::INFINITY, f64::min);
    // Default start: a slow integral controller, slowed down until the loop is stable.
    let start = opts.start.unwrap_or_else(|| {
        let mut ki = sgn * 0.05 * slow.min(1e6) / dc.abs();
        for _ in 0..8 {
            let stable = closed_loop_ss(p, sensor_gain, &Pid::pi(0.0, ki))
                .and_then(|cl| cl.is_stable())
                .unwrap_or(false);
            if stable {
                break;
            }
            ki *= 0.1;
        }
        Pid::pi(0.0, ki)
    });
    let n = match opts.structure {
        IseStructure::Pi => 2,
        _ => 3,
    };
    let mut scale = vec![
        if start.kp != 0.0 {
            start.kp.abs()
        } else {
            1.0 / dc.abs()
        },
        if start.ki != 0.0 {
            start.ki.abs()
        } else {
            slow / dc.abs()
        },
        if start.kd != 0.0 {
            start.kd.abs()
        } else {
            1.0 / (dc.abs() * slow)
        },
    ];
    scale.truncate(n);
    let x0: Vec<f64> = [start.kp, start.ki, start.kd][..n]
        .iter()
        .zip(&scale)
        .map(|(g, s)| g / s)
        .collect();
    let amp = opts.voltage.as_ref().map_or(1.0, |v| v.step_um);
    let constrained = opts.sign_constraint || opts.voltage.is_some();
    let cost = |x: &[f64]| -> f64 {
        if x.iter().any(|v| v.abs() > BOUND) {
            return f64::INFINITY;
        }
        let pid = build(opts.structure, x, &scale);
        if opts.sign_constraint && [pid.kp, pid.ki, pid.kd].iter().any(|g| sgn * g < 0.0) {
            return f64::INFINITY;
        }
        let j = match closed_loop_ss(p, sensor_gain, &pid).and_then(|cl| step_ise(&cl, amp)) {
            Ok(Some(j)) => j,
            _ => return f64::INFINITY,
        };
        if let Some(v) = &opts.voltage {
            if voltage_ok(v, &pid).is_none() {
                return f64::INFINITY;
            }
        }
        j
    };
    if !cost(&x0).is_finite() {
        return Err(ControlError::NotApplicable(
            "the starting controller does not give a stable (admissible) loop: \
             give a stabilising start"
                .into(),
        ));
    }
    let steps: Vec<f64> = x0.iter().map(|v| 0.2 * v.abs().max(0.05)).collect();
    let mut r = neldermead::minimize(&cost, &x0, &steps, opts.max_iter, 1e-9);
    let mut iterations = r.iterations;
    // Restart once from the result: the simplex can stall on a curved valley.
    for _ in 0..3 {
        let steps: Vec<f64> = r.x.iter().map(|v| 0.05 * v.abs().max(1e-3)).collect();
        let r2 = neldermead::minimize(&cost, &r.x, &steps, opts.max_iter, 1e-10);
        iterations += r2.iterations;
        let better = r2.f < r.f * (1.0 - 1e-10);
        r = if r2.f <= r.f { r2 } else { r };
        if !better {
            break;
        }
    }
    let pid = build(opts.structure, &r.x, &scale);
    let status = if r.x.iter().any(|v| v.abs() > 0.5 * BOUND) {
        IseStatus::Unbounded
    } else if r.converged {
        IseStatus::Converged
    } else {
        IseStatus::MaxIterations
    };
    let mut wrong_sign = Vec::new();
    for (name, g) in [("kp", pid.kp), ("ki", pid.ki), ("kd", pid.kd)] {
        if sgn * g < 0.0 {
            wrong_sign.push(name.to_string());
        }
    }
    let voltage_range_v = opts.voltage.as_ref().and_then(|v| voltage_ok(v, &pid));
    Ok(IseReport {
        pid,
        ise_um2_s: r.f,
        status,
        iterations,
        wrong_sign,
        constrained,
        voltage_range_v,
    })
}
