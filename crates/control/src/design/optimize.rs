//! The largest nominal bandwidth subject to every response's bounds.
//!
//! `min_x  -min_nominal(bw(x)) / f1 + W sum_responses shortfall(x)^2`, Nelder-Mead in the
//! logarithms of the structure's parameters ([`super::structures`]) from the textbook
//! start, restarted from the best point. The objective runs on the coarse grids (each
//! response's own); a point that would become the best is checked for closed-loop
//! stability on every response with a model first (an unstable point is never the
//! best). The best point is then verified on the dense grids with the exact closed-loop
//! poles; if a bound fails there (a peak between coarse grid points), the design is
//! rerun with the bounds pulled in (cutting the margin the grid lost), at most three
//! times.

use serde::{Deserialize, Serialize};

use super::evaluate::{FastLaw, Figures, figures, objective_with};
use super::responses::{Response, ResponseKind};
use super::structures::{self, Method, Scales};
use super::{Bounds, DesignOptions};
use crate::controller::Controller;
use crate::error::{ControlError, Result};
use crate::tuning::neldermead;

/// Weight of the bounds' shortfall against the bandwidth (in units of `f1`).
const W: f64 = 200.0;

/// How the design ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", content = "detail", rename_all = "snake_case")]
pub enum DesignStatus {
    /// Every bound holds on every response (dense grids, exact poles).
    Met,
    /// Some bound fails on some response: the best point found is reported.
    BoundsNotMet(String),
}

/// A design and its figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignReport {
    /// The designer.
    pub method: Method,
    /// The controller.
    pub controller: Controller,
    /// Its parameters, named with units.
    pub parameters: Vec<(String, f64)>,
    /// The textbook start it was optimised from.
    pub start: Controller,
    /// The start's parameters.
    pub start_parameters: Vec<(String, f64)>,
    /// Objective evaluations.
    pub evaluations: usize,
    /// Design rounds (1 unless the dense check pulled the bounds in).
    pub rounds: usize,
    /// Figures on every verification response (dense grids, exact poles).
    pub figures: Vec<Figures>,
    /// How it ended.
    pub status: DesignStatus,
    /// The optimiser's parameter vector ([`super::structures`]), the start of a
    /// further design of the same structure (the noise objective, [`super::noise`]).
    #[serde(skip)]
    pub point: Vec<f64>,
}

/// The model's or the measured response (not a shifted-mode one).
pub(super) fn is_nominal(r: &Response) -> bool {
    matches!(r.kind, ResponseKind::Model | ResponseKind::Measured)
}

struct Objective<'a> {
    m: Method,
    sc: &'a Scales,
    coarse: &'a [Response],
    f1: f64,
    best: f64,
    evals: usize,
    shared: Shared,
}

/// The points of the coarse responses, each once (the shifted responses share the
/// logarithmic base with the model's), so that the law is evaluated once per point.
struct Shared {
    /// Per response, the index in `z` of each of its points.
    index: Vec<Vec<usize>>,
    /// The law's `(Cr, Cy)` at each `z` (reused between evaluations).
    law: Vec<(num_complex::Complex64, num_complex::Complex64)>,
    /// The points as arrays, for the law at all of them at once.
    points: super::batch::Points,
}

impl Shared {
    fn new(coarse: &[Response]) -> Shared {
        let mut seen = std::collections::HashMap::new();
        let mut z = Vec::new();
        let index = coarse
            .iter()
            .map(|r| {
                r.z.iter()
                    .map(|p| {
                        *seen
                            .entry((p.re.to_bits(), p.im.to_bits()))
                            .or_insert_with(|| {
                                z.push(*p);
                                z.len() - 1
                            })
                    })
                    .collect()
            })
            .collect();
        let law = vec![Default::default(); z.len()];
        let points = super::batch::Points::new(&z);
        Shared { index, law, points }
    }
}

impl Objective<'_> {
    fn value(&mut self, x: &[f64]) -> f64 {
        self.evals += 1;
        if x.iter().any(|v| !v.is_finite() || v.abs() > 30.0) {
            return f64::INFINITY;
        }
        let c = structures::controller(self.m, self.sc, x);
        let Ok(law) = FastLaw::new(&c, self.coarse[0].ts_s) else {
            return f64::INFINITY;
        };
        let mut bw = f64::INFINITY;
        let mut pen = 0.0;
        let sh = &mut self.shared;
        sh.points.eval(&law, &mut sh.law);
        for (r, index) in self.coarse.iter().zip(&sh.index) {
            let (b, short) = objective_with(r, |i| sh.law[index[i]]);
            if is_nominal(r) {
                let top = r.f_hz[r.f_hz.len() - 1];
                bw = bw.min(b.unwrap_or(top));
            }
            pen += short;
        }
        let v = -bw / self.f1 + W * pen;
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

/// Whether the loop closed by `c` is stable on every response's model (the discrete
/// closed-loop poles inside the unit circle).
pub(super) fn stable_on(coarse: &[Response], c: &Controller) -> bool {
    let Ok(d) = c.realise(coarse[0].ts_s) else {
        return false;
    };
    coarse
        .iter()
        .filter_map(|r| r.model.as_ref())
        .all(|m| super::evaluate::closed_loop_inside(m, &d, 1.0 - 1e-9).unwrap_or(false))
}

/// What the restarted search needs of a design objective.
pub(super) trait Search {
    /// The objective at the parameter vector `x` (infinite where it is not defined).
    fn value(&mut self, x: &[f64]) -> f64;
    /// Whether the loop with the controller at `x` is stable on every model.
    fn stable_at(&self, x: &[f64]) -> bool;
}

/// Nelder-Mead from `x0`, run `restarts + 1` times, each from the best point so far,
/// `per_run` evaluations each; a run's end replaces the best only when it is lower
/// and its loop is stable. Returns the best point.
pub(super) fn restarted(
    obj: &mut impl Search,
    x0: &[f64],
    restarts: usize,
    per_run: usize,
) -> Vec<f64> {
    let mut best = (x0.to_vec(), obj.value(x0));
    for _ in 0..=restarts {
        let r = neldermead::minimize(
            |p| obj.value(p),
            &best.0,
            &structures::steps(&best.0),
            per_run,
            1e-6,
        );
        if r.f < best.1 && obj.stable_at(&r.x) {
            best = (r.x, r.f);
        }
    }
    best.0
}

pub(super) fn tightened(r: &[Response], k: usize) -> Vec<Response> {
    let f = k as f64;
    r.iter()
        .map(|x| Response {
            bounds: Bounds {
                gm_db: x.bounds.gm_db + 0.3 * f,
                pm_deg: x.bounds.pm_deg + 1.0 * f,
                ms: x.bounds.ms.map(|m| 1.0 + (m - 1.0) * (1.0 - 0.03 * f)),
            },
            ..x.clone()
        })
        .collect()
}

/// Design by `m` with scales `sc` on the coarse responses, verified on `verify`.
pub fn design(
    m: Method,
    sc: &Scales,
    coarse: &[Response],
    verify: &[Response],
    opts: &DesignOptions,
) -> Result<DesignReport> {
    opts.validate()?;
    if coarse.is_empty() || !coarse.iter().any(is_nominal) || sc.modes.is_empty() {
        return Err(ControlError::BadModel(
            "a design needs a nominal response (a model or a measurement) and a mode to treat"
                .into(),
        ));
    }
    if !(sc.g0 > 0.0 && sc.g0.is_finite()) {
        return Err(ControlError::BadModel(format!(
            "the loop's static gain |H P(0)| = {} must be finite and nonzero",
            sc.g0
        )));
    }
    let x0 = structures::start(m, sc);
    let start = structures::controller(m, sc, &x0);
    let mut x = x0.clone();
    let mut evals = 0;
    let mut rounds = 0;
    // Nelder-Mead evaluates about twice per iteration.
    let per_run = (opts.max_evaluations / (2 * (opts.restarts + 1))).max(5);
    let mut figs: Vec<Figures> = Vec::new();
    for round in 0..4 {
        rounds = round + 1;
        let grid = tightened(coarse, round);
        let mut obj = Objective {
            m,
            sc,
            coarse: &grid,
            f1: sc.modes[0].f_hz,
            best: f64::INFINITY,
            evals: 0,
            shared: Shared::new(&grid),
        };
        x = restarted(&mut obj, &x, opts.restarts, per_run);
        evals += obj.evals;
        let c = structures::controller(m, sc, &x);
        figs = verify
            .iter()
            .map(|r| figures(r, &c))
            .collect::<Result<Vec<_>>>()?;
        if figs.iter().all(|f| f.meets_bounds) {
            break;
        }
    }
    let controller = structures::controller(m, sc, &x);
    let failed: Vec<String> = figs
        .iter()
        .filter(|f| !f.meets_bounds)
        .map(|f| f.response.clone())
        .collect();
    let status = if failed.is_empty() {
        DesignStatus::Met
    } else {
        DesignStatus::BoundsNotMet(format!(
            "the bounds fail on {} after {rounds} rounds",
            failed.join(", ")
        ))
    };
    Ok(DesignReport {
        method: m,
        parameters: structures::describe(m, sc, &x),
        start_parameters: structures::describe(m, sc, &x0),
        controller,
        start,
        evaluations: evals,
        rounds,
        figures: figs,
        status,
        point: x,
    })
}

/// A bound that holds the design where it is: its value within 3 % of the bound.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Binding {
    /// The response.
    pub response: String,
    /// "GM (dB)", "|PM| (deg)", "Ms".
    pub bound: String,
    /// The design's value.
    pub value: f64,
    /// The bound.
    pub limit: f64,
    /// Where (Hz).
    pub f_hz: f64,
}

/// The bounds that are active at the design (within 3 %), on the verification figures.
pub fn binding(r: &DesignReport, verify: &[Response]) -> Vec<Binding> {
    let mut out = Vec::new();
    for (fg, resp) in r.figures.iter().zip(verify) {
        let b = resp.bounds;
        if let Some(m) = b.ms {
            if fg.ms >= 1.0 + (m - 1.0) * 0.97 {
                out.push(Binding {
                    response: fg.response.clone(),
                    bound: "Ms".into(),
                    value: fg.ms,
                    limit: m,
                    f_hz: fg.ms_f_hz,
                });
            }
        }
        if let Some(c) = fg
            .phase_crossovers
            .iter()
            .min_by(|x, y| x.margin.abs().total_cmp(&y.margin.abs()))
        {
            if c.margin.abs() <= b.gm_db * 1.03 + 0.05 {
                out.push(Binding {
                    response: fg.response.clone(),
                    bound: "GM (dB)".into(),
                    value: c.margin,
                    limit: b.gm_db,
                    f_hz: c.f_hz,
                });
            }
        }
        if let Some(c) = fg
            .gain_crossovers
            .iter()
            .min_by(|x, y| x.margin.abs().total_cmp(&y.margin.abs()))
        {
            if c.margin.abs() <= b.pm_deg * 1.03 + 0.5 {
                out.push(Binding {
                    response: fg.response.clone(),
                    // The bound is on the distance to -180 deg either way: a crossover
                    // whose phase is past -180 (PM < 0 in a stable loop) has a margin of
                    // phase lead, |PM|, as MATLAB's allmargin counts it.
                    bound: "|PM| (deg)".into(),
                    value: c.margin.abs(),
                    limit: b.pm_deg,
                    f_hz: c.f_hz,
                });
            }
        }
    }
    out
}
