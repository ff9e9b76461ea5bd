//! The hunting prediction ([`control::budget::limit_cycle`]) against seeded runs, shared
//! by `tests/limit_cycle.rs` (which asserts the agreement) and
//! `examples/noise_converters.rs` (which measures it on every configuration).

#![allow(dead_code)]

use control::budget::BudgetLoop;
use control::budget::limit_cycle::{Hunting, HuntingOptions, hunting};
use control::sampled::{Drive, Quantizer, draw_disturbance};
use plant::signal::Rng;

use crate::noise_runs::*;

pub fn drive(law: &Law) -> Drive {
    match law {
        Law::Pid(p) => Drive::Closed(*p),
        Law::General(c) => Drive::General(Box::new(c.clone())),
    }
}

/// The table of `law` with `converters` and the thesis rig's sensor noise.
pub fn table(law: &Law, converters: [Option<Quantizer>; 3], opts: &HuntingOptions) -> Hunting {
    hunting(&config(1, converters), &drive(law), &budget_loop(law), opts).unwrap()
}

/// The predicted mean square (um^2) of the run `seed` over its window (as
/// [`run_mean_square`] takes it): `a^2` along the drawn sine's level path, plus the
/// drawn sine's residual through `S`.
pub fn conditional_mean_square(
    h: &Hunting,
    lp: &BudgetLoop,
    seed: u64,
    duration_s: f64,
) -> (f64, f64) {
    let cfg = config(seed, [None; 3]);
    let (w, amp, ph) = draw_disturbance(&cfg, &mut Rng::new(seed)).unwrap();
    let (b, f) = conditional_budget(lp, [None; 3], seed);
    let residual = b
        .sources
        .iter()
        .find(|s| s.name == "the drawn sine")
        .unwrap()
        .rms_um
        .powi(2);
    let half = 0.5 / f;
    let window = ((duration_s - SETTLE_S) / half).floor() * half;
    let (k0, n) = ((SETTLE_S / TS) as usize, (window / TS).round() as usize);
    let stride = 20;
    let (mut acc, mut cnt) = (0.0, 0);
    for k in (k0..k0 + n).step_by(stride) {
        let t = k as f64 * TS;
        acc += h.at(amp * (w * t + ph).sin() / h.step_um);
        cnt += 1;
    }
    (acc / cnt as f64 + residual, f)
}

pub struct HuntingComparison {
    pub predicted_nm: f64,
    pub measured_nm: f64,
    /// Relative standard error of the measured RMS against the prediction (ratio of
    /// the pooled means, by the delta method).
    pub standard_error: f64,
    pub per_run: Vec<(f64, f64)>,
}

/// Ten seeded runs of `duration_s` against the table's conditional predictions.
pub fn compare_hunting(
    law: &Law,
    converters: [Option<Quantizer>; 3],
    h: &Hunting,
    duration_s: f64,
) -> HuntingComparison {
    let lp = budget_loop(law);
    let mut per_run = Vec::new();
    for seed in 1..=10 {
        let (p, f) = conditional_mean_square(h, &lp, seed, duration_s);
        let m = run_mean_square(law, converters, seed, f, duration_s);
        per_run.push((p, m));
    }
    let n = per_run.len() as f64;
    let sp: f64 = per_run.iter().map(|r| r.0).sum();
    let sm: f64 = per_run.iter().map(|r| r.1).sum();
    let r = sm / sp;
    let resid2: f64 = per_run.iter().map(|(p, m)| (m - r * p).powi(2)).sum();
    let se_ratio = (resid2 / (n - 1.0)).sqrt() * n.sqrt() / sm;
    HuntingComparison {
        predicted_nm: (sp / n).sqrt() * 1e3,
        measured_nm: (sm / n).sqrt() * 1e3,
        standard_error: 0.5 * se_ratio,
        per_run,
    }
}
