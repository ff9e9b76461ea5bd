//! Prediction-error minimisation for ARMAX, OE and BJ (thesis 3.2.1, Eqs 3.8-3.10).
//!
//! The predictor of `A y = B/F u + C/D e` has the error `e = D/C (A y - B/F u)`; the
//! criterion is `V(theta) = (1/N) sum e(t)^2` from zero initial conditions. Its
//! Jacobian is analytic, a set of filtered regressors (Ljung 1999, 10.3):
//!
//! ```text
//! de/da_k =  D/C      y(t-k)         de/dc_k = -1/C e(t-k)
//! de/db_k = -D/(C F)  u(t-nk-k+1)    de/dd_k =  1/C v(t-k),  v = A y - B/F u
//! de/df_k =  D/(C F)  w(t-k),        w = B/F u
//! ```
//!
//! Each iteration computes the triangular factor of `[J e]` by the block QR of
//! [`crate::lsq`] (one pass, no `J^T J`), then Levenberg-Marquardt steps
//! `min |e + J d|^2 + lambda |S d|^2`, `S` the column norms of `J`, are small dense
//! problems: only the cost is re-evaluated per trial damping. Steps that make `F` or
//! `D` unstable are rejected (the damping grows); unstable roots of `C` are reflected
//! into the unit circle. A run that stops at the iteration limit returns its best
//! iterate with [`FitStatus::MaxIterations`].
//!
//! Starts: ARMAX from Hannan-Rissanen (long ARX for the innovations, then least
//! squares with lagged innovations); OE from instrumental variables
//! ([`crate::iv`]); BJ from instrumental variables for `B, F` and Hannan-Rissanen for
//! the ARMA noise model `C/D` of the IV residual.

use serde::{Deserialize, Serialize};

use crate::arx::arx_slices;
use crate::error::{Result, SysidError, check_io};
use crate::filt::{reflect_unstable, spectral_radius};
use crate::iddata::IoData;
use crate::iv::iv_slices;
use crate::lsq::{Triangular, lagged_regression, solve_dense};
use crate::model::{Orders, PolyModel, Structure};

pub mod minimal;
pub(crate) mod pieces;
use pieces::{Work, cost_of, linearise, linearise_cost};

/// Options of the minimisation (plain data; see [`PemOptions::validate`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PemOptions {
    /// Largest number of Jacobian evaluations (iterations).
    pub max_iter: usize,
    /// Converged when an accepted step lowers the cost by less than this fraction.
    pub tol_cost: f64,
    /// Converged when `|step| <= tol_step (|theta| + tol_step)`.
    pub tol_step: f64,
    /// Initial Levenberg-Marquardt damping (relative to the scaled Gauss-Newton
    /// matrix); 0 starts with pure Gauss-Newton steps.
    pub lambda0: f64,
    /// Order of the long ARX model used for innovation estimates in the starts.
    pub long_order: usize,
    /// Stop, with [`FitStatus::NotMinimal`], at the first iterate (the start
    /// included) whose `B/F` has a pole-zero pair without which the simulation fit
    /// drops by less than this many points ([`minimal::cancelling_pair`]); `None` runs
    /// on. More iterations would only crawl along the pair's flat valley.
    pub stop_if_not_minimal: Option<f64>,
}

impl Default for PemOptions {
    fn default() -> Self {
        PemOptions {
            max_iter: 50,
            tol_cost: 1e-9,
            tol_step: 1e-9,
            lambda0: 1e-4,
            long_order: 10,
            stop_if_not_minimal: None,
        }
    }
}

impl PemOptions {
    /// Check the options.
    pub fn validate(&self) -> Result<()> {
        let ok = self.tol_cost >= 0.0
            && self.tol_step >= 0.0
            && self.lambda0 >= 0.0
            && self.long_order >= 1
            && self.stop_if_not_minimal.is_none_or(|t| t >= 0.0);
        if !ok {
            return Err(SysidError::BadOption {
                name: "pem options",
                reason: format!(
                    "tolerances and damping must be >= 0, long_order >= 1; got {self:?}"
                ),
            });
        }
        Ok(())
    }
}

/// Why the minimisation stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitStatus {
    /// The relative cost decrease fell below `tol_cost`.
    ConvergedCost,
    /// The step fell below `tol_step`.
    ConvergedStep,
    /// No damped step lowered the cost (at a minimum to working precision, or stuck).
    NoProgress,
    /// Stopped at `max_iter`; the best iterate is returned.
    MaxIterations,
    /// Stopped because the iterate has a pole-zero pair that cancels
    /// ([`PemOptions::stop_if_not_minimal`], [`FitReport::cancelling_pair`]): the
    /// model is not minimal.
    NotMinimal,
}

impl FitStatus {
    /// True for the two converged statuses.
    pub fn converged(&self) -> bool {
        matches!(self, FitStatus::ConvergedCost | FitStatus::ConvergedStep)
    }
}

/// One accepted iteration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Iteration {
    /// Cost `V` after the step.
    pub cost: f64,
    /// Damping used.
    pub lambda: f64,
    /// Relative step `|d| / |theta|`.
    pub step_rel: f64,
    /// Trial steps rejected before this one (higher cost or unstable F/D).
    pub rejected: usize,
}

/// The outcome of a prediction-error fit, converged or not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The model at the best iterate.
    pub model: PolyModel,
    /// Its free parameters (`[a, b, c, d, f]`, see [`PolyModel::param_names`]).
    pub params: Vec<f64>,
    /// Parameter standard deviations, `sqrt(diag(sigma^2 (J^T J)^-1))`; `None` when
    /// the Jacobian is rank deficient.
    pub sd: Option<Vec<f64>>,
    /// Why it stopped.
    pub status: FitStatus,
    /// Accepted iterations.
    pub iterations: usize,
    /// Cost `V` of the start and after each accepted iteration.
    pub cost_history: Vec<f64>,
    /// Per-iteration details.
    pub history: Vec<Iteration>,
    /// Final loss `V = (1/N) sum e^2`.
    pub loss: f64,
    /// Samples used.
    pub n_samples: usize,
    /// Akaike's final prediction error `V (1 + d/N) / (1 - d/N)`.
    pub fpe: f64,
    /// Akaike's information criterion `N ln V + 2 d`.
    pub aic: f64,
    /// The pole-zero pair that stopped the run ([`FitStatus::NotMinimal`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancelling_pair: Option<minimal::CancellingPair>,
}

fn admissible(m: &PolyModel) -> bool {
    spectral_radius(&m.f) < 1.0 && spectral_radius(&m.d) < 1.0 && spectral_radius(&m.c) < 1.0
}

/// Minimise the prediction error from the start `init` (its structure and orders fix
/// which parameters are free).
pub fn pem(data: &IoData, init: &PolyModel, opts: &PemOptions) -> Result<FitReport> {
    pem_slices(data.u(), data.y(), init, opts)
}

/// [`pem`] on bare slices (the last stage of ARMAX, OE and BJ).
fn pem_slices(u: &[f64], y: &[f64], init: &PolyModel, opts: &PemOptions) -> Result<FitReport> {
    opts.validate()?;
    let o = init.orders();
    let p = o.n_params();
    check_io(u, y, 2 * p + 2, "prediction-error fit")?;
    let n = y.len();
    let mut m = init.clone();
    m.c = reflect_unstable(&m.c);
    if !admissible(&m) {
        m.f = reflect_unstable(&m.f);
        m.d = reflect_unstable(&m.d);
    }
    let mut ws = Work::default();
    let (mut cancelling_pair, mut tri0, mut cost) = start(&m, u, y, opts, &mut ws);
    let not_minimal_start = cancelling_pair.is_some();
    if !cost.is_finite() {
        return Err(SysidError::BadOption {
            name: "initial model",
            reason: "its prediction errors are not finite".into(),
        });
    }
    let mut cost_history = vec![cost];
    let mut history = Vec::new();
    let mut lambda = opts.lambda0;
    let mut status = if not_minimal_start {
        FitStatus::NotMinimal
    } else {
        FitStatus::MaxIterations
    };
    let mut iterations = 0;
    let mut last_tri = None;
    let energy = y.iter().map(|v| v * v).sum::<f64>() / n as f64;
    while !not_minimal_start && iterations < opts.max_iter {
        if cost <= 1e-28 * energy {
            // An exact fit: nothing left to minimise.
            status = FitStatus::ConvergedCost;
            break;
        }
        let tri = match tri0.take() {
            Some(t) => t,
            None => linearise(&m, u, y),
        };
        let theta = m.params();
        let tri = last_tri.insert(tri);
        // Scaling: column norms of J (from R, whose columns have the same norms).
        let scale: Vec<f64> = (0..p)
            .map(|j| {
                let s: f64 = (0..=j).map(|i| tri.at(i, j).powi(2)).sum::<f64>().sqrt();
                if s > 0.0 { s } else { 1.0 }
            })
            .collect();
        let mut rejected = 0;
        let mut accepted = None;
        while rejected < 30 {
            let mut a = vec![0.0; 2 * p * p];
            let mut b = vec![0.0; 2 * p];
            for i in 0..p {
                for j in i..p {
                    a[i * p + j] = tri.at(i, j);
                }
                b[i] = -tri.at(i, p);
                a[(p + i) * p + i] = lambda.sqrt() * scale[i];
            }
            let Some(step) = solve_dense(&a, &b, 2 * p, p) else {
                lambda = (lambda * 10.0).max(1e-8);
                rejected += 1;
                continue;
            };
            let cand: Vec<f64> = theta.iter().zip(&step).map(|(t, d)| t + d).collect();
            let mut mc = m.with_params(&cand);
            mc.c = reflect_unstable(&mc.c);
            let c_new = if spectral_radius(&mc.f) < 1.0 && spectral_radius(&mc.d) < 1.0 {
                cost_of(&mc, u, y, &mut ws)
            } else {
                f64::INFINITY
            };
            if c_new.is_finite() && c_new <= cost {
                let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
                accepted = Some((
                    mc,
                    c_new,
                    norm(&step) / norm(&theta).max(f64::MIN_POSITIVE),
                    norm(&step),
                    norm(&theta),
                ));
                break;
            }
            lambda = (lambda * 10.0).max(1e-8);
            rejected += 1;
        }
        let Some((mc, c_new, step_rel, step_abs, theta_abs)) = accepted else {
            status = FitStatus::NoProgress;
            break;
        };
        iterations += 1;
        let decrease = (cost - c_new) / cost.max(f64::MIN_POSITIVE);
        m = mc;
        cost = c_new;
        cost_history.push(cost);
        history.push(Iteration {
            cost,
            lambda,
            step_rel,
            rejected,
        });
        lambda = if rejected == 0 { lambda / 10.0 } else { lambda };
        if lambda < 1e-12 {
            lambda = 0.0;
        }
        if let Some(tol) = opts.stop_if_not_minimal {
            cancelling_pair = minimal::cancelling_pair(&m, u, y, tol);
            if cancelling_pair.is_some() {
                status = FitStatus::NotMinimal;
                break;
            }
        }
        if step_abs <= opts.tol_step * (theta_abs + opts.tol_step) {
            status = FitStatus::ConvergedStep;
            break;
        }
        if decrease < opts.tol_cost {
            status = FitStatus::ConvergedCost;
            break;
        }
    }
    let sigma2 = cost * n as f64 / (n - p).max(1) as f64;
    let sd = final_sd(status, last_tri, tri0, &m, u, y, sigma2);
    let (nf, df) = (n as f64, p as f64);
    Ok(FitReport {
        params: m.params(),
        model: m,
        sd,
        status,
        iterations,
        cost_history,
        history,
        loss: cost,
        n_samples: n,
        fpe: cost * (1.0 + df / nf) / (1.0 - df / nf),
        aic: nf * cost.max(f64::MIN_POSITIVE).ln() + 2.0 * df,
        cancelling_pair,
    })
}

/// The start's cost, and its linearisation in the same pass (the first iteration's);
/// a start that is not minimal already ([`PemOptions::stop_if_not_minimal`]) is not
/// minimised, so its cost alone is taken, with the pair that cancels.
fn start(
    m: &PolyModel,
    u: &[f64],
    y: &[f64],
    opts: &PemOptions,
    ws: &mut Work,
) -> (Option<minimal::CancellingPair>, Option<Triangular>, f64) {
    let pair = opts
        .stop_if_not_minimal
        .and_then(|tol| minimal::cancelling_pair(m, u, y, tol));
    if pair.is_some() {
        return (pair, None, cost_of(m, u, y, ws));
    }
    let (t, c) = linearise_cost(m, u, y);
    (None, Some(t), c)
}

/// The parameters' standard deviations at the final iterate `m`: from the last
/// Jacobian when the run ended at (or a negligible step from) its point, otherwise
/// from one more linearisation there. A model that is not minimal has none: its
/// parameters are not identifiable.
fn final_sd(
    status: FitStatus,
    last_tri: Option<Triangular>,
    tri0: Option<Triangular>,
    m: &PolyModel,
    u: &[f64],
    y: &[f64],
    sigma2: f64,
) -> Option<Vec<f64>> {
    let tri = match (status, last_tri, tri0) {
        (FitStatus::NotMinimal, ..) => return None,
        (
            FitStatus::ConvergedCost | FitStatus::ConvergedStep | FitStatus::NoProgress,
            Some(t),
            _,
        ) => t,
        // No iteration moved the model: the start's factor is the final one.
        (_, None, Some(t)) => t,
        _ => linearise(m, u, y),
    };
    standard_deviations(&tri, m.orders().n_params(), sigma2)
}

/// `sqrt(diag(sigma^2 (J^T J)^-1))` from the factor of `[J e]`; `None` when `J` is
/// rank deficient.
fn standard_deviations(tri: &Triangular, p: usize, sigma2: f64) -> Option<Vec<f64>> {
    let ok = (0..p).all(|i| tri.at(i, i).abs() > 0.0 && tri.at(i, i).is_finite());
    ok.then(|| {
        let inv = tri.inverse_upper(p);
        (0..p)
            .map(|i| ((i..p).map(|j| inv[i * p + j].powi(2)).sum::<f64>() * sigma2).sqrt())
            .collect()
    })
}

fn not_exciting(what: &str, orders: &Orders) -> impl Fn(usize) -> SysidError {
    let s = format!("{what} {orders:?}");
    move |col| SysidError::NotExciting {
        what: s.clone(),
        column: format!("regressor #{}", col + 1),
    }
}

/// Innovations estimated by a long ARX model (or a long AR model when `u` is `None`).
/// On data that a lower order explains exactly (noise-free records) the long model is
/// rank deficient; the order is then halved until the regression is well posed.
fn innovations(
    u: Option<&[f64]>,
    y: &[f64],
    ts_s: f64,
    order: usize,
    nk: usize,
) -> Result<Vec<f64>> {
    let n = y.len();
    let mut long = order.min(n / 10).max(1);
    let zeros;
    let uu = match u {
        Some(u) => u,
        None => {
            zeros = vec![0.0; n];
            &zeros
        }
    };
    loop {
        let nb = if u.is_some() { long } else { 0 };
        match arx_slices(uu, y, ts_s, long, nb, nk) {
            Ok(f) => return Ok(f.model.residuals(uu, y)),
            Err(SysidError::NotExciting { .. }) if long > 1 => long /= 2,
            Err(SysidError::NotExciting { .. }) => return Ok(vec![0.0; n]),
            Err(e) => return Err(e),
        }
    }
}

/// ARMA(`nd`, `nc`) model `v = C/D e` by Hannan-Rissanen; both polynomials stable.
pub fn arma_start(
    v: &[f64],
    ts_s: f64,
    nd: usize,
    nc: usize,
    long_order: usize,
) -> Result<(Vec<f64>, Vec<f64>)> {
    if nd == 0 && nc == 0 {
        return Ok((vec![1.0], vec![1.0]));
    }
    let ehat = innovations(None, v, ts_s, long_order, 1)?;
    let neg: Vec<f64> = v.iter().map(|x| -x).collect();
    let orders = Orders {
        nc,
        nd,
        ..Orders::default()
    };
    let sol = match lagged_regression(v, &[(&neg, 1, nd), (&ehat, 1, nc)]) {
        Ok(s) => s,
        // White or vanishing residuals: start from C = D = 1.
        Err(_) if v.iter().all(|x| x.abs() < 1e-300) || ehat.iter().all(|x| x.abs() < 1e-300) => {
            return Ok((
                vec![1.0; 1].into_iter().chain(vec![0.0; nc]).collect(),
                vec![1.0].into_iter().chain(vec![0.0; nd]).collect(),
            ));
        }
        Err(col) => return Err(not_exciting("ARMA start", &orders)(col)),
    };
    let mut d = vec![1.0];
    d.extend_from_slice(&sol.theta[..nd]);
    let mut c = vec![1.0];
    c.extend_from_slice(&sol.theta[nd..]);
    Ok((reflect_unstable(&c), reflect_unstable(&d)))
}

/// ARMAX `A y = B u + C e` (MATLAB `armax(data, [na nb nc nk])`).
pub fn armax(
    data: &IoData,
    na: usize,
    nb: usize,
    nc: usize,
    nk: usize,
    opts: &PemOptions,
) -> Result<FitReport> {
    opts.validate()?;
    let (u, y, ts_s) = (data.u(), data.y(), data.ts_s());
    check_io(u, y, 4 * (na + nb + nc + nk) + 10, "ARMAX")?;
    let ehat = innovations(Some(u), y, ts_s, opts.long_order.max(na + nb), nk)?;
    let neg: Vec<f64> = y.iter().map(|x| -x).collect();
    let orders = Orders {
        na,
        nb,
        nc,
        nk,
        ..Orders::default()
    };
    // Innovations that vanish (noise-free data) leave C unidentifiable: start at C = 1.
    let quiet =
        ehat.iter().map(|x| x * x).sum::<f64>() <= 1e-24 * y.iter().map(|x| x * x).sum::<f64>();
    let nc_start = if quiet { 0 } else { nc };
    let sol = lagged_regression(y, &[(&neg, 1, na), (u, nk, nb), (&ehat, 1, nc_start)])
        .map_err(not_exciting("ARMAX start", &orders))?;
    let mut t = sol.theta.clone();
    t.resize(na + nb + nc, 0.0);
    let init = PolyModel::new(
        Structure::Armax,
        &t[..na],
        &t[na..na + nb],
        &t[na + nb..],
        &[],
        &[],
        nk,
        ts_s,
    );
    pem_slices(u, y, &init, opts)
}

/// Output error `y = B/F u + e` (MATLAB `oe(data, [nb nf nk])`).
pub fn oe(data: &IoData, nb: usize, nf: usize, nk: usize, opts: &PemOptions) -> Result<FitReport> {
    opts.validate()?;
    let (u, y, ts_s) = (data.u(), data.y(), data.ts_s());
    let init = iv_slices(u, y, ts_s, nf, nb, nk)?;
    pem_slices(u, y, &init, opts)
}

/// Box-Jenkins `y = B/F u + C/D e` (MATLAB `bj(data, [nb nc nd nf nk])`).
pub fn bj(
    data: &IoData,
    nb: usize,
    nc: usize,
    nd: usize,
    nf: usize,
    nk: usize,
    opts: &PemOptions,
) -> Result<FitReport> {
    opts.validate()?;
    let (u, y, ts_s) = (data.u(), data.y(), data.ts_s());
    let io = iv_slices(u, y, ts_s, nf, nb, nk)?;
    // The noise is stationary: the output error of a prefix is enough for the start
    // (simulated from rest, the prefix is that of the whole record's simulation).
    let k = y.len().min(1 << 16);
    let yw = io.simulate(&u[..k]);
    let head: Vec<f64> = y[..k].iter().zip(&yw).map(|(a, b)| a - b).collect();
    let (c, d) = arma_start(&head, ts_s, nd, nc, opts.long_order)?;
    let init = PolyModel::new(
        Structure::Bj,
        &[],
        &io.b,
        &c[1..],
        &d[1..],
        &io.f[1..],
        nk,
        ts_s,
    );
    pem_slices(u, y, &init, opts)
}
