//! Robust PID: maximise the integral gain subject to `|S| <= Ms` and `|T| <= Mt` on a
//! frequency grid, as a sequence of linear programs solved with clarabel (Hast, Astrom,
//! Bernhardsson, Boyd, "PID design by convex-concave optimization", ECC 2013).
//!
//! With `L(j w) = (kp + ki / (j w) + kd j w / (Tf j w + 1)) P(j w)`, linear in the gains:
//! - `|S| <= Ms` is `|1 + L| >= 1 / Ms`, outside a circle: not convex. Around the current
//!   iterate `L_k` it is replaced by the half plane `Re(conj(u_k) (1 + L)) >= 1 / Ms`,
//!   `u_k = (1 + L_k) / |1 + L_k|`, which lies inside the true feasible set (since
//!   `|z| >= Re(conj(u) z)` for `|u| = 1`).
//! - `|T| <= Mt` is `|L - c| >= r` with `c = -Mt^2 / (Mt^2 - 1)`, `r = Mt / (Mt^2 - 1)`,
//!   linearised the same way.
//!
//! Each LP maximises `sign * ki` (sign of the plant's DC gain) over those half planes;
//! every iterate is feasible, and the segment between two iterates lies in the inner
//! approximation, so the Nyquist curve never passes through -1 at a grid frequency on the
//! way from the starting controller `C = 0` (stable for a stable plant). On a model the
//! result is verified on the dense margins grid, and any frequency where a bound is
//! exceeded is added to the grid and the sequence restarted (cutting planes).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use num_complex::Complex64;
use plant::{Frf, Zpk};
use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};
use crate::freqgrid::{self, GridOptions};
use crate::margins;
use crate::pid::Pid;

/// Controller structure of the design.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MsStructure {
    /// `kp + ki / s`.
    Pi,
    /// `kp + ki / s + kd s / (tf_s s + 1)`.
    Pid {
        /// Derivative filter time constant (s), > 0.
        tf_s: f64,
    },
}

/// Options of the design.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MsOptions {
    /// Bound on the sensitivity peak, > 1 (default 1.4).
    pub ms: f64,
    /// Bound on the complementary sensitivity peak, > 1 (default 1.4).
    pub mt: f64,
    /// Controller structure (default PI).
    pub structure: MsStructure,
    /// Linear programs per round at most (default 100).
    pub max_iter: usize,
    /// Relative change of ki that ends the sequence (default 1e-6).
    pub tol: f64,
    /// Grid density of the design grid on a model (points per decade, default 60).
    pub points_per_decade: usize,
    /// Keep kp and kd right-signed too (ki always is); default false, as Hast et al.
    pub sign_constraint: bool,
}

impl Default for MsOptions {
    fn default() -> Self {
        MsOptions {
            ms: 1.4,
            mt: 1.4,
            structure: MsStructure::Pi,
            max_iter: 100,
            tol: 1e-6,
            points_per_decade: 60,
            sign_constraint: false,
        }
    }
}

impl MsOptions {
    /// Check the bounds.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [("ms", self.ms), ("mt", self.mt)] {
            if !(v > 1.0 && v.is_finite()) {
                return Err(ControlError::InvalidParameter {
                    name,
                    reason: format!(
                        "{v} is infeasible: the peak must exceed 1 (|S| -> 1 at high \
                         frequency for a strictly proper loop, and |T(0)| = 1 with integral action)"
                    ),
                });
            }
        }
        if let MsStructure::Pid { tf_s } = self.structure {
            if !(tf_s > 0.0 && tf_s.is_finite()) {
                return Err(ControlError::InvalidParameter {
                    name: "tf_s",
                    reason: format!("derivative filter {tf_s} s must be positive"),
                });
            }
        }
        Ok(())
    }
}

/// How the design ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", content = "detail", rename_all = "snake_case")]
pub enum MsStatus {
    /// The sequence converged and the bounds hold.
    Converged,
    /// The LP limit was reached; the last (feasible) iterate is reported.
    MaxIterations,
    /// No controller with integral action meets the bounds on this grid.
    Infeasible(String),
    /// The solver failed on a subproblem; the last feasible iterate is reported.
    SolverFailed(String),
}

/// The result of an Ms/Mt design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MsReport {
    /// The controller.
    pub pid: Pid,
    /// How it ended.
    pub status: MsStatus,
    /// Linear programs solved.
    pub iterations: usize,
    /// Design grid size.
    pub grid_points: usize,
    /// Achieved Ms (on the verification grid: the model's dense grid, or the data).
    pub ms_achieved: f64,
    /// Achieved Mt.
    pub mt_achieved: f64,
    /// Integral gain after each LP.
    pub ki_history: Vec<f64>,
    /// Gains whose sign is opposite to the plant's DC gain ("kp", "kd").
    pub wrong_sign: Vec<String>,
}

/// The gains of `pid` ("kp", "ki", "kd") whose sign is opposite to `sgn`, the sign of
/// the loop's DC gain ([`super::loop_sign`]).
pub fn wrong_sign(pid: &Pid, sgn: f64) -> Vec<String> {
    [("kp", pid.kp), ("ki", pid.ki), ("kd", pid.kd)]
        .iter()
        .filter(|(_, g)| sgn * g < 0.0)
        .map(|(n, _)| n.to_string())
        .collect()
}

struct Basis {
    a: Vec<[Complex64; 3]>,
}

fn basis(omega: &[f64], p: &[Complex64], s: MsStructure) -> Basis {
    let a = omega
        .iter()
        .zip(p)
        .map(|(&w, &pv)| {
            let jw = Complex64::new(0.0, w);
            let d = match s {
                MsStructure::Pi => Complex64::new(0.0, 0.0),
                MsStructure::Pid { tf_s } => pv * jw / (1.0 + jw * tf_s),
            };
            [pv, pv / jw, d]
        })
        .collect();
    Basis { a }
}

/// Box on the scaled gains.
const BOX: f64 = 1e4;

fn loop_at(b: &[Complex64; 3], x: &[f64; 3]) -> Complex64 {
    b[0] * x[0] + b[1] * x[1] + b[2] * x[2]
}

/// One LP: maximise sign * ki subject to the linearised constraints around `xk`.
fn step(
    bs: &Basis,
    xk: &[f64; 3],
    opts: &MsOptions,
    sgn: f64,
    scale: &[f64; 3],
) -> std::result::Result<[f64; 3], String> {
    let nv = match opts.structure {
        MsStructure::Pi => 2,
        MsStructure::Pid { .. } => 3,
    };
    let (c, r) = {
        let m2 = opts.mt * opts.mt;
        (-m2 / (m2 - 1.0), opts.mt / (m2 - 1.0))
    };
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut rhs: Vec<f64> = Vec::new();
    for a in &bs.a {
        let lk = loop_at(a, xk);
        let u = (1.0 + lk) / (1.0 + lk).norm();
        // Re(conj(u) (1 + L)) >= 1/Ms  ->  -Re(conj(u) a) x <= Re(conj u) - 1/Ms
        rows.push((0..nv).map(|i| -(u.conj() * a[i]).re).collect());
        rhs.push(u.conj().re - 1.0 / opts.ms);
        let v = (lk - c) / (lk - c).norm();
        // Re(conj(v) (L - c)) >= r  ->  -Re(conj(v) a) x <= -r - Re(conj(v) c)
        rows.push((0..nv).map(|i| -(v.conj() * a[i]).re).collect());
        rhs.push(-r - (v.conj() * c).re);
    }
    let m_lin = rows.len();
    // Column-scaled problem: y = x / scale, with the box |y_i| <= BOX and sign * y_1 >= 0.
    let mut dense: Vec<Vec<f64>> = rows
        .iter()
        .map(|row| row.iter().zip(scale).map(|(a, s)| a * s).collect())
        .collect();
    for i in 0..nv {
        let mut e = vec![0.0; nv];
        e[i] = 1.0;
        dense.push(e.clone());
        rhs.push(BOX);
        e[i] = -1.0;
        dense.push(e);
        rhs.push(BOX);
    }
    for i in 0..nv {
        if i == 1 || opts.sign_constraint {
            let mut e = vec![0.0; nv];
            e[i] = -sgn;
            dense.push(e);
            rhs.push(0.0);
        }
    }
    let m = dense.len();
    let _ = m_lin;
    let a = CscMatrix::from(&dense);
    let p = CscMatrix::<f64>::zeros((nv, nv));
    let mut q = vec![0.0; nv];
    q[1] = -sgn;
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .build()
        .map_err(|e| format!("{e:?}"))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &rhs, &[NonnegativeConeT(m)], settings)
        .map_err(|e| format!("{e:?}"))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let y = &solver.solution.x;
            let mut x = [0.0; 3];
            for i in 0..nv {
                x[i] = y[i] * scale[i];
            }
            Ok(x)
        }
        s => Err(format!("{s:?}")),
    }
}

fn pid_of(x: &[f64; 3], s: MsStructure) -> Pid {
    match s {
        MsStructure::Pi => Pid::pi(x[0], x[1]),
        MsStructure::Pid { tf_s } => Pid {
            kd: x[2],
            tf_s,
            ..Pid::pi(x[0], x[1])
        },
    }
}

/// `scale`: typical sizes of (kp, ki, kd); the LP works in `x / scale` with the box
/// `|x_i| <= BOX scale_i`.
fn run(
    bs: &Basis,
    opts: &MsOptions,
    sgn: f64,
    scale: [f64; 3],
) -> (Pid, MsStatus, usize, Vec<f64>) {
    let mut x = [0.0; 3];
    let mut hist = Vec::new();
    for it in 0..opts.max_iter {
        match step(bs, &x, opts, sgn, &scale) {
            Ok(nx) => {
                let done = it > 0 && (nx[1] - x[1]).abs() <= opts.tol * nx[1].abs().max(1e-300);
                x = nx;
                hist.push(x[1]);
                if done {
                    if x[1] == 0.0 {
                        return (
                            pid_of(&x, opts.structure),
                            MsStatus::Infeasible(
                                "no integral gain is admissible under these bounds".into(),
                            ),
                            it + 1,
                            hist,
                        );
                    }
                    return (
                        pid_of(&x, opts.structure),
                        MsStatus::Converged,
                        it + 1,
                        hist,
                    );
                }
            }
            Err(e) => {
                let status = if it == 0 {
                    MsStatus::Infeasible(format!("the first subproblem has no solution ({e})"))
                } else {
                    MsStatus::SolverFailed(e)
                };
                return (pid_of(&x, opts.structure), status, it + 1, hist);
            }
        }
    }
    (
        pid_of(&x, opts.structure),
        MsStatus::MaxIterations,
        opts.max_iter,
        hist,
    )
}

/// Design from a continuous plant model `H P` (the loop with a unit controller).
pub fn ms_design(hp: &Zpk, opts: &MsOptions) -> Result<MsReport> {
    opts.validate()?;
    if !hp.timebase.is_continuous() || !hp.is_proper() {
        return Err(ControlError::BadModel(
            "the Ms/Mt design needs a proper continuous plant".into(),
        ));
    }
    if !hp.is_stable() {
        return Err(ControlError::BadModel(
            "the plant is unstable: the design starts from C = 0 and needs a stable plant".into(),
        ));
    }
    let dc = hp
        .dcgain()
        .filter(|g| g.is_finite() && *g != 0.0)
        .ok_or_else(|| ControlError::BadModel("the plant needs a finite nonzero DC gain".into()))?;
    let sgn = super::loop_sign(dc);
    let mut omega = freqgrid::model_grid(
        hp,
        &GridOptions {
            points_per_decade: opts.points_per_decade,
            ..Default::default()
        },
    );
    let mut total = 0;
    let mut last = (0.0, 0.0);
    // Each round adds the frequencies where a bound was exceeded, and designs for bounds
    // pulled in slightly, so that the peaks between grid points stay below the bounds.
    for shrink in [0.0, 1e-3, 3e-3, 1e-2, 3e-2, 0.1] {
        let design = MsOptions {
            ms: 1.0 + (opts.ms - 1.0) * (1.0 - shrink),
            mt: 1.0 + (opts.mt - 1.0) * (1.0 - shrink),
            ..*opts
        };
        let pv: Vec<Complex64> = omega
            .iter()
            .map(|&w| hp.eval(Complex64::new(0.0, w)))
            .collect();
        let bs = basis(&omega, &pv, opts.structure);
        let w1 = hp
            .poles
            .iter()
            .map(|p| p.norm())
            .filter(|m| *m > 0.0)
            .fold(f64::INFINITY, f64::min);
        let w1 = if w1.is_finite() { w1 } else { 1.0 };
        let p0 = dc.abs();
        let (pid, status, its, hist) = run(&bs, &design, sgn, [1.0 / p0, w1 / p0, 1.0 / (p0 * w1)]);
        total += its;
        let l = pid.to_zpk().series(hp)?;
        let m = margins::margins(&l)?;
        let stable = m.closed_loop.as_ref().is_some_and(|c| c.stable);
        let ok_s = m.ms.value <= opts.ms * (1.0 + 1e-6);
        let ok_t = m.mt.value <= opts.mt * (1.0 + 1e-6);
        last = (m.ms.value, m.mt.value);
        let done = (ok_s && ok_t && stable) || !matches!(status, MsStatus::Converged);
        if done {
            let status = if matches!(status, MsStatus::Converged) && !stable {
                MsStatus::Infeasible("the design loop is unstable".into())
            } else {
                status
            };
            let ws = wrong_sign(&pid, sgn);
            return Ok(MsReport {
                pid,
                status,
                iterations: total,
                grid_points: omega.len(),
                ms_achieved: m.ms.value,
                mt_achieved: m.mt.value,
                wrong_sign: ws,
                ki_history: hist,
            });
        }
        if !ok_s {
            omega.push(m.ms.omega_rad_s);
        }
        if !ok_t {
            omega.push(m.mt.omega_rad_s);
        }
        omega.sort_by(|a, b| a.total_cmp(b));
        omega.dedup();
    }
    Err(ControlError::NotApplicable(format!(
        "the Ms/Mt design kept violating the bounds between grid points after 6 refinements \
         (last: Ms {:.4}, Mt {:.4})",
        last.0, last.1
    )))
}

/// Design directly from a measured frequency response of `H P`.
pub fn ms_design_frf(hp: &Frf, opts: &MsOptions) -> Result<MsReport> {
    opts.validate()?;
    if hp.f_hz.len() < 3 || hp.f_hz[0] <= 0.0 {
        return Err(ControlError::BadSignal(
            "the Ms/Mt design needs a frequency response with at least 3 positive frequencies"
                .into(),
        ));
    }
    let omega: Vec<f64> = hp
        .f_hz
        .iter()
        .map(|f| f * 2.0 * std::f64::consts::PI)
        .collect();
    let sgn = super::loop_sign(hp.h[0].re);
    let p0 = hp.h[0].norm();
    let bs = basis(&omega, &hp.h, opts.structure);
    let w1 = (omega[0] * omega[omega.len() - 1]).sqrt();
    let (pid, status, its, hist) = run(&bs, opts, sgn, [1.0 / p0, w1 / p0, 1.0 / (p0 * w1)]);
    let c = pid.to_zpk();
    let l: Vec<Complex64> = omega
        .iter()
        .zip(&hp.h)
        .map(|(&w, &p)| c.eval(Complex64::new(0.0, w)) * p)
        .collect();
    let frf = Frf::new(hp.f_hz.clone(), l, None)?;
    let m = margins::margins_frf(&frf)?;
    let ws = wrong_sign(&pid, sgn);
    Ok(MsReport {
        pid,
        status,
        iterations: its,
        grid_points: omega.len(),
        ms_achieved: m.ms.value,
        mt_achieved: m.mt.value,
        wrong_sign: ws,
        ki_history: hist,
    })
}
