//! The noise objective of the damping designs (issue 16, item 2): the smallest
//! predicted RMS position noise (the budget of [`crate::budget`], Fleming 2014) with a
//! nominal bandwidth of at least a bound, or the largest nominal bandwidth with the
//! predicted noise under a bound, under the same robustness bounds the bandwidth
//! design keeps ([`super::Bounds`] on the model and on the shifted models).
//!
//! `min_x  rms(x) / rms(x0) + W (shortfall(x) + gap(x)^2)` (or, for the bandwidth under
//! a noise bound, `-bw(x) / f1 + W (shortfall(x) + excess(x)^2)`), Nelder-Mead in the
//! structure's parameters ([`super::structures`]) from a given start (the bandwidth
//! design, [`super::design`], or the previous point of a trade-off curve). `rms` is
//! exact (the closed loop's stationary covariance, [`crate::budget::predict`]) on the
//! first nominal response's model, through the law's `Cy` (the reference at rest, the
//! reference path carries no noise). A new best point is checked for closed-loop
//! stability on every model, and the result is verified on the dense grids; if a bound
//! fails there, the design is rerun with the bounds pulled in, at most three times. The
//! start is a candidate to the end: a design is never worse than a feasible start.

use serde::{Deserialize, Serialize};

use super::DesignOptions;
use super::evaluate::{FastLaw, Figures, figures, objective_with};
use super::optimize::{
    DesignReport, DesignStatus, Search, is_nominal, restarted, stable_on, tightened,
};
use super::responses::Response;
use super::structures::{self, Method, Scales};
use crate::budget::{BudgetLoop, Source, predict};
use crate::error::{ControlError, Result};
use crate::tuning::noise::NoiseObjective;

/// Weight of the bounds' shortfall.
const W: f64 = 200.0;

/// A noise-aware design and its figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseDesignReport {
    /// The design (controller, parameters, figures on the dense grids, status).
    pub design: DesignReport,
    /// Predicted RMS position noise (um) of the sources on the nominal model.
    pub rms_um: f64,
    /// Nominal bandwidth (Hz): the smallest over the nominal responses' dense grids.
    pub bandwidth_hz: f64,
    /// Quantisers too coarse for the white model ([`crate::budget::Prediction`]).
    pub doubtful: Vec<(String, f64)>,
}

/// A point checked on the dense grids.
struct Verified {
    figs: Vec<Figures>,
    bw: f64,
    p: crate::budget::Prediction,
    peak: f64,
}

/// A design's predicted noise and nominal bandwidth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoisePoint {
    /// Predicted RMS position noise (um).
    pub rms_um: f64,
    /// Nominal bandwidth (Hz), the dense grids.
    pub bandwidth_hz: f64,
    /// Quantisers too coarse for the white model.
    pub doubtful: Vec<(String, f64)>,
}

/// The sources and the model the noise is predicted on.
pub struct NoiseGoal<'a> {
    /// The objective.
    pub objective: NoiseObjective,
    /// The noise sources (the plant file's).
    pub sources: &'a [Source],
    /// Largest `|T_ry|` (r -> y) on the nominal responses; `None`: the start's (at
    /// least 1). Without it the optimiser would buy bandwidth with a tracking peak
    /// (a 2-DOF law's `Cr` is not bounded by the loop's GM/PM/Ms).
    pub max_tracking_peak: Option<f64>,
}

/// `max |T_ry|` of `law` on the nominal responses of `rs`.
fn tracking_peak(rs: &[&Response], law: &FastLaw) -> f64 {
    let mut peak = 0.0f64;
    for r in rs {
        for (z, hp) in r.z.iter().zip(&r.hp) {
            let (cr, cy) = law.eval(*z);
            peak = peak.max((cr * hp).norm() / (1.0 + cy * hp).norm());
        }
    }
    peak
}

/// `max |T_ry|` of the structure at `x` on the nominal responses of `rs`.
pub fn tracking_peak_of(m: Method, sc: &Scales, x: &[f64], rs: &[Response]) -> Result<f64> {
    let law = FastLaw::new(&structures::controller(m, sc, x), rs[0].ts_s)?;
    let nominal: Vec<&Response> = rs.iter().filter(|r| is_nominal(r)).collect();
    Ok(tracking_peak(&nominal, &law))
}

struct Objective<'a> {
    m: Method,
    sc: &'a Scales,
    coarse: &'a [Response],
    /// The dense nominal responses, for the bandwidth bound (a notch moved below the
    /// bandwidth cuts a narrow dip into `|T_ry|` that the coarse grid can miss).
    dense: Vec<&'a Response>,
    goal: &'a NoiseGoal<'a>,
    /// The loop of the budget: the first nominal model (`H P_d`).
    g: &'a plant::Ss,
    /// The start's RMS (the scale of the noise term).
    rms0: f64,
    f1: f64,
    /// The bound on `max |T_ry|`.
    peak_max: f64,
    best: f64,
    evals: usize,
}

/// The predicted noise of `c` on `g` at `ts_s`: `None` when the loop is unstable.
fn noise_of(
    g: &plant::Ss,
    c: &crate::controller::Controller,
    ts_s: f64,
    sources: &[Source],
) -> Option<crate::budget::Prediction> {
    let law = c.realise(ts_s).ok()?;
    let lp = BudgetLoop {
        g: g.clone(),
        c: law.cy_ss().ok()?,
        ts_s,
    };
    predict(&lp, sources).ok()
}

impl Objective<'_> {
    fn value(&mut self, x: &[f64]) -> f64 {
        self.evals += 1;
        if x.iter().any(|v| !v.is_finite() || v.abs() > 30.0) {
            return f64::INFINITY;
        }
        let ts = self.coarse[0].ts_s;
        let c = structures::controller(self.m, self.sc, x);
        let Ok(law) = FastLaw::new(&c, ts) else {
            return f64::INFINITY;
        };
        let mut bw = f64::INFINITY;
        let mut pen = 0.0;
        for r in self.coarse {
            let (b, short) = objective_with(r, |i| law.eval(r.z[i]));
            if is_nominal(r) {
                bw = bw.min(b.unwrap_or(r.f_hz[r.f_hz.len() - 1]));
            }
            pen += short;
        }
        let nominal: Vec<&Response> = self.coarse.iter().filter(|r| is_nominal(r)).collect();
        pen += ((tracking_peak(&nominal, &law) - self.peak_max).max(0.0) / self.peak_max).powi(2);
        let v = match self.goal.objective {
            NoiseObjective::MinNoise { min_bandwidth_hz } => {
                let mut gap = (1.0 - bw / min_bandwidth_hz).max(0.0);
                if pen == 0.0 && gap == 0.0 {
                    let b = self
                        .dense
                        .iter()
                        .map(|r| dense_bandwidth(r, &law, min_bandwidth_hz))
                        .fold(f64::INFINITY, f64::min);
                    gap = (1.0 - b / min_bandwidth_hz).max(0.0);
                }
                let p = pen + gap * gap;
                if p > 0.0 {
                    // Outside the bounds the noise is not computed: a barrier above
                    // every feasible value, falling towards the feasible set.
                    10.0 + W * p
                } else {
                    match noise_of(self.g, &c, ts, self.goal.sources) {
                        Some(n) => n.total_rms_um / self.rms0,
                        None => f64::INFINITY,
                    }
                }
            }
            NoiseObjective::MaxBandwidth { max_rms_um } => {
                match noise_of(self.g, &c, ts, self.goal.sources) {
                    Some(n) if n.total_rms_um <= max_rms_um => {
                        if pen == 0.0 {
                            bw = self
                                .dense
                                .iter()
                                .map(|r| dense_bandwidth(r, &law, bw))
                                .fold(bw, f64::min);
                        }
                        -bw / self.f1 + W * pen
                    }
                    // Over the noise bound: a barrier above every point under it.
                    Some(n) => 10.0 + W * (pen + (n.total_rms_um / max_rms_um - 1.0).powi(2)),
                    None => f64::INFINITY,
                }
            }
        };
        if !v.is_finite() {
            return f64::INFINITY;
        }
        if v < self.best {
            if !stable_on(self.coarse, &c) {
                return v + 1e3;
            }
            self.best = v;
        }
        v
    }
}

impl Search for Objective<'_> {
    fn value(&mut self, x: &[f64]) -> f64 {
        Objective::value(self, x)
    }
    fn stable_at(&self, x: &[f64]) -> bool {
        stable_on(self.coarse, &structures::controller(self.m, self.sc, x))
    }
}

/// The -3 dB frequency of `|T_ry|` on `r`'s grid if below `up_to_hz`, else `up_to_hz`.
fn dense_bandwidth(r: &Response, law: &FastLaw, up_to_hz: f64) -> f64 {
    for (i, f) in r.f_hz.iter().enumerate() {
        if *f >= up_to_hz {
            break;
        }
        let (cr, cy) = law.eval(r.z[i]);
        if (cr * r.hp[i]).norm() < std::f64::consts::FRAC_1_SQRT_2 * (1.0 + cy * r.hp[i]).norm() {
            return *f;
        }
    }
    up_to_hz
}

/// The nominal bandwidth on the verification figures (the smallest; the grid's top
/// when it never falls below -3 dB).
fn nominal_bandwidth(figs: &[Figures], verify: &[Response]) -> f64 {
    figs.iter()
        .zip(verify)
        .filter(|(_, r)| is_nominal(r))
        .map(|(f, r)| f.bandwidth_hz.unwrap_or(r.f_hz[r.f_hz.len() - 1]))
        .fold(f64::INFINITY, f64::min)
}

/// Whether a verified point meets the goal (bandwidth within 0.5 % of the bound: the
/// coarse grid the optimiser holds it on is not the dense one).
fn meets(goal: &NoiseGoal, bw: f64, rms: f64) -> bool {
    match goal.objective {
        NoiseObjective::MinNoise { min_bandwidth_hz } => bw >= 0.995 * min_bandwidth_hz,
        NoiseObjective::MaxBandwidth { max_rms_um } => rms <= max_rms_um,
    }
}

/// The noise-aware design by `m` with scales `sc` from the parameter vector `x0` (the
/// bandwidth design's [`DesignReport::point`], or another design of the same
/// structure and scales), on the coarse responses, verified on `verify`.
pub fn design_for_noise(
    m: Method,
    sc: &Scales,
    coarse: &[Response],
    verify: &[Response],
    opts: &DesignOptions,
    goal: &NoiseGoal,
    x0: &[f64],
) -> Result<NoiseDesignReport> {
    opts.validate()?;
    goal_check(goal)?;
    let g = coarse
        .iter()
        .filter(|r| is_nominal(r))
        .find_map(|r| r.model.as_ref())
        .ok_or_else(|| {
            ControlError::BadModel(
                "the noise objective needs a nominal response with a model (the plant file's)"
                    .into(),
            )
        })?;
    if x0.len() != structures::parameter_names(m, sc.modes.len()).len() {
        return Err(ControlError::InvalidParameter {
            name: "x0",
            reason: format!(
                "{} parameters for {} with {} mode(s)",
                x0.len(),
                m.name(),
                sc.modes.len()
            ),
        });
    }
    let ts = coarse[0].ts_s;
    let start = structures::controller(m, sc, x0);
    let rms0 = noise_of(g, &start, ts, goal.sources)
        .map(|p| p.total_rms_um)
        .filter(|r| *r > 0.0 && r.is_finite())
        .ok_or_else(|| {
            ControlError::BadModel(format!(
                "the start of the {} noise design has no stationary noise (unstable loop)",
                m.name()
            ))
        })?;
    let peak_max = match goal.max_tracking_peak {
        Some(p) => p,
        None => tracking_peak_of(m, sc, x0, verify)?.max(1.0),
    };
    let verified = |x: &[f64]| -> Result<Verified> {
        let c = structures::controller(m, sc, x);
        let figs = verify
            .iter()
            .map(|r| figures(r, &c))
            .collect::<Result<Vec<_>>>()?;
        let bw = nominal_bandwidth(&figs, verify);
        let peak = tracking_peak_of(m, sc, x, verify)?;
        let p = noise_of(g, &c, ts, goal.sources)
            .ok_or_else(|| ControlError::BadModel("the noise design's loop is unstable".into()))?;
        Ok(Verified { figs, bw, p, peak })
    };
    // The tracking peak within 1 % of its bound (the dense grid against the coarse).
    let ok = |v: &Verified| {
        v.figs.iter().all(|f| f.meets_bounds)
            && meets(goal, v.bw, v.p.total_rms_um)
            && v.peak <= 1.01 * peak_max
    };
    let better = |a: &Verified, b: &Verified| match goal.objective {
        NoiseObjective::MinNoise { .. } => a.p.total_rms_um < b.p.total_rms_um,
        NoiseObjective::MaxBandwidth { .. } => a.bw > b.bw,
    };
    let per_run = (opts.max_evaluations / (2 * (opts.restarts + 1))).max(5);
    let mut evals = 0;
    let mut rounds = 0;
    let mut x = x0.to_vec();
    let start_v = verified(x0)?;
    // The best verified point so far: the start, when it meets the goal.
    let mut kept: Option<(Vec<f64>, Verified)> = ok(&start_v).then(|| (x0.to_vec(), start_v));
    for round in 0..4 {
        rounds = round + 1;
        let grid = tightened(coarse, round);
        let mut obj = Objective {
            m,
            sc,
            coarse: &grid,
            dense: verify.iter().filter(|r| is_nominal(r)).collect(),
            goal,
            g,
            rms0,
            f1: sc.modes[0].f_hz,
            peak_max,
            best: f64::INFINITY,
            evals: 0,
        };
        x = restarted(&mut obj, &x, opts.restarts, per_run);
        evals += obj.evals;
        let v = verified(&x)?;

        if ok(&v) {
            if kept.as_ref().is_none_or(|k| better(&v, &k.1)) {
                kept = Some((x.clone(), v));
            }
            break;
        }
    }
    let (x, Verified { figs, bw, p, .. }, status) = match kept {
        Some((x, v)) => (x, v, DesignStatus::Met),
        None => {
            let v = verified(&x)?;
            let why =
                format!("no point found meets the bounds and the noise goal after {rounds} rounds");
            (x, v, DesignStatus::BoundsNotMet(why))
        }
    };
    Ok(NoiseDesignReport {
        design: DesignReport {
            method: m,
            controller: structures::controller(m, sc, &x),
            parameters: structures::describe(m, sc, &x),
            start,
            start_parameters: structures::describe(m, sc, x0),
            evaluations: evals,
            rounds,
            figures: figs,
            status,
            point: x,
        },
        rms_um: p.total_rms_um,
        bandwidth_hz: bw,
        doubtful: p.doubtful,
    })
}

fn goal_check(goal: &NoiseGoal) -> Result<()> {
    let bad = |name, reason: String| Err(ControlError::InvalidParameter { name, reason });
    if goal.sources.is_empty() {
        return bad("sources", "no noise source to design for".into());
    }
    match goal.objective {
        NoiseObjective::MinNoise { min_bandwidth_hz }
            if !(min_bandwidth_hz > 0.0 && min_bandwidth_hz.is_finite()) =>
        {
            bad(
                "min_bandwidth_hz",
                format!("{min_bandwidth_hz} Hz must be positive"),
            )
        }
        NoiseObjective::MaxBandwidth { max_rms_um }
            if !(max_rms_um > 0.0 && max_rms_um.is_finite()) =>
        {
            bad("max_rms_um", format!("{max_rms_um} um must be positive"))
        }
        _ => Ok(()),
    }
}

/// The predicted noise and nominal bandwidth of a design already made (the bandwidth
/// design): the reference point of a trade-off.
pub fn noise_point(
    r: &DesignReport,
    coarse: &[Response],
    verify: &[Response],
    sources: &[Source],
) -> Result<NoisePoint> {
    let g = coarse
        .iter()
        .filter(|r| is_nominal(r))
        .find_map(|r| r.model.as_ref())
        .ok_or_else(|| ControlError::BadModel("no nominal model to predict the noise on".into()))?;
    let p = noise_of(g, &r.controller, coarse[0].ts_s, sources)
        .ok_or_else(|| ControlError::BadModel("the design's loop is unstable".into()))?;
    Ok(NoisePoint {
        rms_um: p.total_rms_um,
        bandwidth_hz: nominal_bandwidth(&r.figures, verify),
        doubtful: p.doubtful,
    })
}

/// The bandwidth / resolution trade-off of one structure: the smallest predicted noise
/// at each of `n` bandwidths from `lowest` (a fraction of it, e.g. 0.05) to the
/// bandwidth design's `r` (logarithmically spaced), each designed from the point above
/// it (the first from `r`), highest first.
pub fn tradeoff(
    r: &DesignReport,
    sc: &Scales,
    coarse: &[Response],
    verify: &[Response],
    opts: &DesignOptions,
    sources: &[Source],
    (lowest, n): (f64, usize),
) -> Result<Vec<NoiseDesignReport>> {
    let top = noise_point(r, coarse, verify, sources)?.bandwidth_hz;
    if !(lowest > 0.0 && lowest < 1.0) || n < 2 {
        return Err(ControlError::InvalidParameter {
            name: "tradeoff",
            reason: format!("lowest fraction {lowest} must be in (0, 1), points {n} at least 2"),
        });
    }
    let peak = tracking_peak_of(r.method, sc, &r.point, verify)?.max(1.0);
    let mut out: Vec<NoiseDesignReport> = Vec::with_capacity(n);
    let mut x = r.point.clone();
    for i in 0..n {
        let b = top * lowest.powf(i as f64 / (n - 1) as f64);
        let goal = NoiseGoal {
            objective: NoiseObjective::MinNoise {
                min_bandwidth_hz: b,
            },
            sources,
            max_tracking_peak: Some(peak),
        };
        let d = design_for_noise(r.method, sc, coarse, verify, opts, &goal, &x)?;
        if d.design.status == DesignStatus::Met {
            x = d.design.point.clone();
        }
        out.push(d);
    }
    Ok(out)
}
