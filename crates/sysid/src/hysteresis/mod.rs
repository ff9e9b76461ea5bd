//! Hysteresis and creep identified in front of a linear model (a Hammerstein chain).
//!
//! The record is `y = G[w] + noise`, `w = H[v]` the generalised Prandtl-Ishlinskii model
//! of [`plant::hysteresis`] (plays, output polynomial, offset, creep lags) and `G` the
//! linear dynamics identified by the existing procedure (or none: a quasi-static record,
//! `G = 1`). With the play thresholds and the creep time constants fixed beforehand,
//! `w` is linear in every remaining parameter, and so is `G[w]` because `G` is linear:
//! each parameter's regressor is its own term of `H` pushed through `G`. The weights
//! then come from one constrained least-squares problem, solved with clarabel:
//!
//! ```text
//!  minimise |Phi theta - y|^2   subject to   a_i >= 0, a_0 >= eps, c_i >= 0,
//!                                             a_0 + p'(v_j) >= eps on a grid over the range
//! ```
//!
//! The non-negative play weights and the slope constraint make the model invertible
//! over the operating range ([`plant::hysteresis::Hysteresis::check_invertible`]), so
//! the identified model always has the exact inverse a feedforward needs.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use plant::hysteresis::{Creep, Hysteresis, PrandtlIshlinskii, loop_width};

use crate::error::{Result, SysidError};
use crate::iddata::IoData;
use crate::model::PolyModel;

mod frame;
#[cfg(test)]
mod tests;

pub use frame::orient;

/// Most samples an identification takes (2^24: five and a half minutes at 50 kHz).
pub const MAX_SAMPLES: usize = 1 << 24;

/// What to identify.
#[derive(Debug, Clone, PartialEq)]
pub struct HysteresisOptions {
    /// Number of play operators (thresholds spread over half the input range).
    pub plays: usize,
    /// Degree of the memoryless output polynomial (0: the classical model; at most 3).
    pub poly_degree: usize,
    /// Time constants of the creep lags (s); empty: no creep.
    pub creep_taus_s: Vec<f64>,
    /// Input range the thresholds span and the model must be invertible over (V);
    /// `None`: the record's own range.
    pub range_v: Option<(f64, f64)>,
    /// Samples at the start left out of the fit (the regressors still run through
    /// them, so the plays' memory is right when the fit starts).
    pub skip: usize,
}

impl Default for HysteresisOptions {
    fn default() -> Self {
        HysteresisOptions {
            plays: 12,
            poly_degree: 0,
            creep_taus_s: Vec::new(),
            range_v: None,
            skip: 0,
        }
    }
}

/// An identified hysteresis model with its figures.
#[derive(Debug, Clone)]
pub struct HysteresisFit {
    /// The model (`w` in the input's unit, the effective voltage into `G`).
    pub model: Hysteresis,
    /// Input range the model was identified over and is invertible over (V).
    pub range_v: (f64, f64),
    /// Fit of the simulated output (thesis Eq 3.13), over the scored samples (%).
    pub fit_percent: f64,
    /// RMS of the simulation error, in the output's unit.
    pub rms_error: f64,
    /// Width of the model's major loop over the range, in % of its output span.
    pub loop_width_percent: f64,
    /// The simulated output `G[H[v]]`, every sample.
    pub simulated: Vec<f64>,
    /// How the constrained least-squares problem ended.
    pub solver: String,
}

/// Identify hysteresis (and creep) in front of `linear` (`None`: `G = 1`) from `data`.
pub fn identify(
    data: &IoData,
    linear: Option<&PolyModel>,
    opts: &HysteresisOptions,
) -> Result<HysteresisFit> {
    let (v, y) = (data.u(), data.y());
    check(data, opts)?;
    let range = match opts.range_v {
        Some(r) => r,
        None => v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            }),
    };
    if !(range.1 > range.0) || !range.0.is_finite() || !range.1.is_finite() {
        return Err(SysidError::BadOption {
            name: "range",
            reason: format!(
                "the input range {} .. {} V is empty: hysteresis needs an input that moves",
                range.0, range.1
            ),
        });
    }
    let thresholds = PrandtlIshlinskii::uniform_thresholds(range.1 - range.0, opts.plays);
    let creep = if opts.creep_taus_s.is_empty() {
        None
    } else {
        let ones = vec![1.0; opts.creep_taus_s.len()];
        Some(Creep::new(opts.creep_taus_s.clone(), ones, data.ts_s())?)
    };
    let through = |x: Vec<f64>| match linear {
        Some(g) => g.simulate(&x),
        None => x,
    };
    let layout = Layout::new(opts);
    let columns = regressors(v, &thresholds, opts.poly_degree, creep.as_ref(), &through);
    let theta = solve(&columns, y, opts.skip, &layout, range)?;
    let model = assemble(&theta.0, &thresholds, &layout, creep, data.ts_s())?;
    let simulated = through(model.apply(v));
    let scored = opts.skip..y.len();
    let (fit_percent, rms_error) = score(&y[scored.clone()], &simulated[scored]);
    let (width, span) = loop_width(&model, range.0, range.1, 4096);
    Ok(HysteresisFit {
        model,
        range_v: range,
        fit_percent,
        rms_error,
        loop_width_percent: if span > 0.0 {
            100.0 * width / span
        } else {
            0.0
        },
        simulated,
        solver: theta.1,
    })
}

/// One regressor per parameter, each pushed through the linear part: the plays, the
/// powers of `v`, the constant, the creep lags (the order of [`Layout`]).
fn regressors(
    v: &[f64],
    thresholds: &[f64],
    poly_degree: usize,
    creep: Option<&Creep>,
    through: &dyn Fn(Vec<f64>) -> Vec<f64>,
) -> Vec<Vec<f64>> {
    let mut columns =
        Vec::with_capacity(thresholds.len() + poly_degree + 1 + creep.map_or(0, Creep::len));
    for r in thresholds {
        let mut z = 0.0;
        let col = v
            .iter()
            .map(|&x| {
                z = plant::hysteresis::play(*r, z, x);
                z
            })
            .collect();
        columns.push(through(col));
    }
    for k in 1..=poly_degree {
        columns.push(through(v.iter().map(|x| x.powi(k as i32)).collect()));
    }
    columns.push(through(vec![1.0; v.len()]));
    if let Some(c) = creep {
        for lag in c.lag_responses(v) {
            columns.push(through(lag));
        }
    }
    columns
}

fn check(data: &IoData, opts: &HysteresisOptions) -> Result<()> {
    if !(1..=plant::hysteresis::MAX_PLAYS).contains(&opts.plays) {
        return Err(SysidError::BadOption {
            name: "plays",
            reason: format!(
                "{} play operators (1 to {})",
                opts.plays,
                plant::hysteresis::MAX_PLAYS
            ),
        });
    }
    if opts.poly_degree > plant::hysteresis::MAX_POLY_DEGREE {
        return Err(SysidError::BadOption {
            name: "poly_degree",
            reason: format!(
                "degree {} (at most {})",
                opts.poly_degree,
                plant::hysteresis::MAX_POLY_DEGREE
            ),
        });
    }
    if data.len() > MAX_SAMPLES {
        return Err(SysidError::BadOption {
            name: "record",
            reason: format!("{} samples (at most {MAX_SAMPLES})", data.len()),
        });
    }
    let params = Layout::new(opts).count;
    let needed = opts.skip + 10 * params;
    if data.len() < needed {
        return Err(SysidError::TooShort {
            what: format!(
                "hysteresis with {params} parameters after skipping {}",
                opts.skip
            ),
            needed,
            got: data.len(),
        });
    }
    Ok(())
}

/// Where each parameter sits in `theta`.
struct Layout {
    plays: usize,
    poly: usize,
    creep: usize,
    count: usize,
}

impl Layout {
    fn new(opts: &HysteresisOptions) -> Layout {
        let (plays, poly, creep) = (opts.plays, opts.poly_degree, opts.creep_taus_s.len());
        Layout {
            plays,
            poly,
            creep,
            count: plays + poly + 1 + creep,
        }
    }
    fn offset(&self) -> usize {
        self.plays + self.poly
    }
}

/// The constrained least-squares solution and how the solver ended.
fn solve(
    columns: &[Vec<f64>],
    y: &[f64],
    skip: usize,
    layout: &Layout,
    range: (f64, f64),
) -> Result<(Vec<f64>, String)> {
    let p = columns.len();
    // Column scaling: every scaled column has unit RMS over the scored samples.
    let scale: Vec<f64> = columns
        .iter()
        .map(|c| {
            let s = (c[skip..].iter().map(|x| x * x).sum::<f64>() / (c.len() - skip) as f64).sqrt();
            if s > 0.0 { 1.0 / s } else { 1.0 }
        })
        .collect();
    let n = (y.len() - skip) as f64;
    let mut gram = vec![vec![0.0; p]; p];
    let mut rhs = vec![0.0; p];
    for i in 0..p {
        let ci = &columns[i][skip..];
        rhs[i] = ci.iter().zip(&y[skip..]).map(|(a, b)| a * b).sum::<f64>() * scale[i] / n;
        for j in 0..=i {
            let cj = &columns[j][skip..];
            let g = ci.iter().zip(cj).map(|(a, b)| a * b).sum::<f64>() * scale[i] * scale[j] / n;
            gram[i][j] = g;
            gram[j][i] = g;
        }
    }
    // The smallest slope allowed, from the mean slope of the record's loop.
    let eps = 1e-3 * mean_slope(&gram, &rhs, &scale);
    let (a, b) = constraints(layout, &scale, range, eps);
    // clarabel takes the upper triangle of P.
    let upper: Vec<Vec<f64>> = (0..p)
        .map(|i| {
            (0..p)
                .map(|j| if j >= i { gram[i][j] } else { 0.0 })
                .collect()
        })
        .collect();
    let pm = CscMatrix::from(&upper);
    let q: Vec<f64> = rhs.iter().map(|r| -r).collect();
    let am = CscMatrix::from(&a);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .build()
        .map_err(|e| solver_error(format!("{e:?}")))?;
    let mut solver = DefaultSolver::new(&pm, &q, &am, &b, &[NonnegativeConeT(b.len())], settings)
        .map_err(|e| solver_error(format!("{e:?}")))?;
    solver.solve();
    let status = solver.solution.status;
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let x = polish(&gram, &rhs, &solver.solution.x, layout, &scale, range, eps);
            let theta = x.iter().zip(&scale).map(|(x, s)| x * s).collect();
            let how = if status == SolverStatus::Solved {
                "solved"
            } else {
                "almost solved (reduced accuracy)"
            };
            Ok((theta, how.to_string()))
        }
        other => Err(solver_error(format!(
            "the constrained least-squares problem ended {other:?}"
        ))),
    }
}

/// The interior-point solution refined to the exact least-squares solution on its
/// active set: the parameters clarabel left at a bound stay there, the others solve the
/// normal equations restricted to them (Cholesky). Kept only if it still meets every
/// constraint; otherwise clarabel's own solution is returned.
fn polish(
    gram: &[Vec<f64>],
    rhs: &[f64],
    x: &[f64],
    layout: &Layout,
    scale: &[f64],
    range: (f64, f64),
    eps: f64,
) -> Vec<f64> {
    let p = x.len();
    let bounded = |i: usize| i < layout.plays || i > layout.offset();
    let floor = |i: usize| if i == 0 { eps / scale[0] } else { 0.0 };
    let top = x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let free: Vec<usize> = (0..p)
        .filter(|&i| !bounded(i) || x[i] - floor(i) > 1e-7 * top)
        .collect();
    let mut out: Vec<f64> = (0..p)
        .map(|i| if bounded(i) { floor(i) } else { 0.0 })
        .collect();
    let m = free.len();
    let g = nalgebra::DMatrix::from_fn(m, m, |a, b| gram[free[a]][free[b]]);
    // Right-hand side less what the parameters held at their bounds explain.
    let r = nalgebra::DVector::from_fn(m, |a, _| {
        rhs[free[a]]
            - (0..p)
                .filter(|j| !free.contains(j))
                .map(|j| gram[free[a]][j] * out[j])
                .sum::<f64>()
    });
    let Some(chol) = g.cholesky() else {
        return x.to_vec();
    };
    let sol = chol.solve(&r);
    for (a, &i) in free.iter().enumerate() {
        out[i] = sol[a];
    }
    let meets = (0..p).all(|i| !bounded(i) || out[i] >= floor(i) - 1e-12 * top)
        && (layout.poly == 0 || {
            let lo = (0..=64)
                .map(|j| {
                    let v = range.0 + (range.1 - range.0) * j as f64 / 64.0;
                    let mut slope = out[0] * scale[0];
                    for k in 1..=layout.poly {
                        slope += k as f64
                            * v.powi(k as i32 - 1)
                            * out[layout.plays + k - 1]
                            * scale[layout.plays + k - 1];
                    }
                    slope
                })
                .fold(f64::INFINITY, f64::min);
            lo >= eps * (1.0 - 1e-9)
        });
    if meets { out } else { x.to_vec() }
}

fn solver_error(reason: String) -> SysidError {
    SysidError::BadOption {
        name: "hysteresis fit",
        reason,
    }
}

/// `A theta <= b` rows (clarabel: `A x + s = b`, `s >= 0`) in scaled coordinates.
fn constraints(
    layout: &Layout,
    scale: &[f64],
    range: (f64, f64),
    eps: f64,
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let p = layout.count;
    let mut a = Vec::new();
    let mut b = Vec::new();
    let nonneg = |i: usize, floor: f64, a: &mut Vec<Vec<f64>>, b: &mut Vec<f64>| {
        let mut row = vec![0.0; p];
        row[i] = -scale[i];
        a.push(row);
        b.push(-floor);
    };
    nonneg(0, eps, &mut a, &mut b);
    for i in 1..layout.plays {
        nonneg(i, 0.0, &mut a, &mut b);
    }
    for i in 0..layout.creep {
        nonneg(layout.offset() + 1 + i, 0.0, &mut a, &mut b);
    }
    if layout.poly >= 1 {
        // a_0 + sum_k k p_k v^(k-1) >= eps at 64 points of the range.
        for j in 0..=64 {
            let v = range.0 + (range.1 - range.0) * j as f64 / 64.0;
            let mut row = vec![0.0; p];
            row[0] = -scale[0];
            for k in 1..=layout.poly {
                row[layout.plays + k - 1] =
                    -(k as f64) * v.powi(k as i32 - 1) * scale[layout.plays + k - 1];
            }
            a.push(row);
            b.push(-eps);
        }
    }
    (a, b)
}

/// The record's mean slope of `w` against `v`: the least-squares gain of the
/// zero-threshold play alone (absolute, in unscaled units).
fn mean_slope(gram: &[Vec<f64>], rhs: &[f64], scale: &[f64]) -> f64 {
    // One regressor, the zero-threshold play: y ~ a v.
    let a = rhs[0] / gram[0][0];
    let s = (a * scale[0]).abs();
    if s.is_finite() && s > 0.0 { s } else { 1.0 }
}

fn assemble(
    theta: &[f64],
    thresholds: &[f64],
    layout: &Layout,
    creep: Option<Creep>,
    ts_s: f64,
) -> Result<Hysteresis> {
    // The interior-point solution meets the bounds to about 1e-9: clip the rest.
    let weights: Vec<f64> = theta[..layout.plays].iter().map(|a| a.max(0.0)).collect();
    let pi = PrandtlIshlinskii::new(thresholds.to_vec(), weights)?;
    let poly = theta[layout.plays..layout.offset()].to_vec();
    let offset = theta[layout.offset()];
    let creep = match creep {
        Some(c) => {
            let gains = theta[layout.offset() + 1..]
                .iter()
                .map(|c| c.max(0.0))
                .collect();
            Some(Creep::new(c.taus_s().to_vec(), gains, ts_s)?)
        }
        None => None,
    };
    Ok(Hysteresis {
        pi,
        poly,
        offset,
        creep,
    })
}

/// Fit % (thesis Eq 3.13) and RMS error.
fn score(y: &[f64], sim: &[f64]) -> (f64, f64) {
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let err: f64 = y.iter().zip(sim).map(|(a, b)| (a - b) * (a - b)).sum();
    let dev: f64 = y.iter().map(|a| (a - mean) * (a - mean)).sum();
    let fit = if dev > 0.0 {
        100.0 * (1.0 - (err / dev).sqrt())
    } else {
        f64::NAN
    };
    (fit, (err / n).sqrt())
}
