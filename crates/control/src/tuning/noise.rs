//! Noise-aware PID tuning: the smallest predicted RMS position noise (the budget of
//! [`crate::budget`], Fleming 2014) subject to a closed-loop bandwidth and the robustness
//! bounds `|S| <= Ms`, `|T| <= Mt`; or the largest bandwidth subject to a bound on the
//! noise; and the bandwidth / resolution trade-off curve.
//!
//! Everything is computed on the sampled loop as it runs (the ZOH plant `H P_d(z)` under
//! the discrete law at `Ts`, [`crate::sampled::margins`]):
//! - the noise: [`crate::budget::predict`] of the sources on the [`BudgetLoop`] of the
//!   candidate (the tuner hands the budget the loop's discrete transfer functions, not
//!   gains, so any controller that has a `C(z)` can be budgeted the same way);
//! - the bandwidth: the lowest frequency where `|T_ry| = |C1 H P_d / (1 + (C1 + C2) H
//!   P_d)|` falls below `1 / sqrt 2` (-3 dB), on `z = e^{j w Ts}`;
//! - `Ms = max |1 / (1 + (C1 + C2) H P_d)|`, `Mt = max |(C1 + C2) H P_d / (1 + ...)|`.
//!
//! The frequency grid is logarithmic from 0.1 Hz to the Nyquist frequency with dense
//! points around every lightly damped pole of the plant. The gains are searched on a
//! grid of `kp` (both signs, up to the digital critical gain of P control) and `ln ki`
//! (around the integral gain whose integrator alone would give the bandwidth asked for),
//! then refined by Nelder-Mead from the best feasible point (infeasible points are
//! `+inf`). Starting controllers (e.g. the Ms design) are candidates too, so that the
//! result is never worse than a feasible start.

use num_complex::Complex64;
use plant::Ss;
use serde::{Deserialize, Serialize};

use crate::budget::{BudgetLoop, Source, predict};
use crate::discrete::DiscretePid;
use crate::error::{ControlError, Result};
use crate::pid::Pid;
use crate::sampled::margins::{eval_zpoly, zoh_plant, zpoly_ss};
use crate::tuning::neldermead::minimize;

#[cfg(test)]
mod tests;

/// What the design optimises.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NoiseObjective {
    /// The smallest predicted RMS position noise with a bandwidth of at least this.
    MinNoise {
        /// Smallest closed-loop bandwidth (Hz).
        min_bandwidth_hz: f64,
    },
    /// The largest bandwidth with a predicted RMS position noise of at most this.
    MaxBandwidth {
        /// Largest RMS position noise (um).
        max_rms_um: f64,
    },
}

/// Options of the noise-aware design.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseTuneOptions {
    /// The objective.
    pub objective: NoiseObjective,
    /// Bound on `max |S|` (> 1).
    pub ms: f64,
    /// Bound on `max |T|` (> 1).
    pub mt: f64,
    /// Derivative gain searched too (a PID with filter `tf_s`): `Some(tf_s)`; a PI: `None`.
    pub pid_tf_s: Option<f64>,
}

impl NoiseTuneOptions {
    /// Check the bounds.
    pub fn validate(&self) -> Result<()> {
        let bad = |name, reason: String| Err(ControlError::InvalidParameter { name, reason });
        for (name, v) in [("ms", self.ms), ("mt", self.mt)] {
            if !(v > 1.0 && v.is_finite()) {
                return bad(name, format!("{v} must exceed 1"));
            }
        }
        match self.objective {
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
            _ => match self.pid_tf_s {
                Some(t) if !(t > 0.0 && t.is_finite()) => {
                    bad("tf_s", format!("derivative filter {t} s must be positive"))
                }
                _ => Ok(()),
            },
        }
    }
}

/// One evaluated controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoisePoint {
    /// The controller.
    pub pid: Pid,
    /// Predicted RMS position noise (um).
    pub rms_um: f64,
    /// Closed-loop bandwidth of the sampled loop (Hz).
    pub bandwidth_hz: f64,
    /// `max |S|`.
    pub ms: f64,
    /// `max |T|`.
    pub mt: f64,
    /// Quantisers too coarse for the white model (name, RMS of their signal in steps):
    /// when not empty, `rms_um` is no prediction.
    pub doubtful: Vec<(String, f64)>,
}

/// How the design ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", content = "detail", rename_all = "snake_case")]
pub enum NoiseTuneStatus {
    /// The refinement converged on a feasible point.
    Converged,
    /// The refinement stopped at its iteration limit; its best feasible point is kept.
    MaxIterations,
    /// No controller searched meets the bounds.
    Infeasible(String),
}

/// The result of a noise-aware design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseDesign {
    /// The best feasible controller (None when infeasible).
    pub best: Option<NoisePoint>,
    /// How it ended.
    pub status: NoiseTuneStatus,
    /// Controllers evaluated.
    pub evaluations: usize,
}

/// The loop evaluated for many controllers: the ZOH plant once, its response on the grid.
pub struct NoiseTuner {
    hp: Ss,
    ts_s: f64,
    sources: Vec<Source>,
    freqs_hz: Vec<f64>,
    hp_on_grid: Vec<Complex64>,
    /// `|H P_d(1)|`, the DC gain, and its sign.
    dc: f64,
    /// The digital critical gain of P control (the largest |kp| searched).
    kp_max: f64,
    evaluations: std::cell::Cell<usize>,
}

impl NoiseTuner {
    /// The sampled loop of the continuous plant `p` (V -> um) with sensor gain `H` at
    /// period `ts_s`, and the noise sources to budget.
    pub fn new(p: &Ss, sensor_gain: f64, ts_s: f64, sources: Vec<Source>) -> Result<NoiseTuner> {
        let hp = zoh_plant(p, sensor_gain, ts_s)?;
        let nyq = 0.5 / ts_s;
        let mut f: Vec<f64> = (0..=800)
            .map(|i| 0.1 * (nyq / 0.1f64).powf(i as f64 / 800.0))
            .collect();
        for z in hp.a.clone().complex_eigenvalues().iter() {
            let (r, th) = (z.norm(), z.arg().abs());
            if r < 0.5 || th == 0.0 {
                continue;
            }
            let fc = th / (2.0 * std::f64::consts::PI * ts_s);
            let hw = ((1.0 - r) / (2.0 * std::f64::consts::PI * ts_s)).max(1e-6 * nyq);
            f.extend((-60..=60).map(|i| fc + hw * 0.15 * i as f64));
        }
        f.retain(|x| *x > 0.0 && *x <= nyq);
        f.sort_by(|a, b| a.total_cmp(b));
        f.dedup();
        let hp_on_grid: Vec<Complex64> = f.iter().map(|fz| hp.eval(zf(*fz, ts_s))).collect();
        let dc = hp.eval(Complex64::new(1.0, 0.0)).re;
        if !(dc.is_finite() && dc != 0.0) {
            return Err(ControlError::BadModel(
                "noise-aware tuning needs a plant with a finite, nonzero DC gain".into(),
            ));
        }
        // The smallest |K| where K H P_d crosses -1 on the grid: -1 / Re where Im changes sign.
        let mut kp_max = f64::INFINITY;
        for w in hp_on_grid.windows(2) {
            if w[0].im.signum() != w[1].im.signum() {
                let k = -1.0 / w[0].re * dc.signum();
                if k > 0.0 {
                    kp_max = kp_max.min(k);
                }
            }
        }
        if !kp_max.is_finite() {
            kp_max = 10.0 / dc.abs();
        }
        Ok(NoiseTuner {
            hp,
            ts_s,
            sources,
            freqs_hz: f,
            hp_on_grid,
            dc,
            kp_max,
            evaluations: std::cell::Cell::new(0),
        })
    }

    /// The predicted noise, bandwidth and peaks of `pid`; `None` when its sampled loop is
    /// unstable or it is not a valid controller.
    pub fn evaluate(&self, pid: &Pid) -> Option<NoisePoint> {
        self.evaluations.set(self.evaluations.get() + 1);
        let law = DiscretePid::new(pid, self.ts_s).ok()?.coefficients();
        let c1 = zpoly_ss(&law.error, self.ts_s).ok()?;
        let c = match &law.measurement {
            Some(c2) => plant::interconnect::parallel(&c1, &zpoly_ss(c2, self.ts_s).ok()?).ok()?,
            None => c1,
        };
        let lp = BudgetLoop {
            g: self.hp.clone(),
            c,
            ts_s: self.ts_s,
        };
        let pred = predict(&lp, &self.sources).ok()?;
        let (mut ms, mut mt, mut bw) = (0.0f64, 0.0f64, None);
        for (f, hp) in self.freqs_hz.iter().zip(&self.hp_on_grid) {
            let z = zf(*f, self.ts_s);
            let c1 = eval_zpoly(&law.error, z);
            let cy = c1
                + law
                    .measurement
                    .as_ref()
                    .map_or(Complex64::new(0.0, 0.0), |c2| eval_zpoly(c2, z));
            let den = 1.0 + cy * hp;
            ms = ms.max(1.0 / den.norm());
            mt = mt.max((cy * hp / den).norm());
            if bw.is_none() && (c1 * hp / den).norm() < std::f64::consts::FRAC_1_SQRT_2 {
                bw = Some(*f);
            }
        }
        Some(NoisePoint {
            pid: *pid,
            rms_um: pred.total_rms_um,
            bandwidth_hz: bw.unwrap_or(0.5 / self.ts_s),
            ms,
            mt,
            doubtful: pred.doubtful,
        })
    }

    fn pid_of(&self, x: &[f64], tf_s: Option<f64>) -> Pid {
        let mut p = Pid::pi(x[0], self.dc.signum() * x[1].exp());
        if let Some(t) = tf_s {
            p.kd = x[2];
            p.tf_s = t;
        }
        p
    }

    /// The grid of the search: `kp` over both signs up to the critical gain, `ki`
    /// around the integrator that alone gives `bw_hz` (`ki |H P(0)| = 2 pi bw`), `kd`
    /// (a PID) around zero.
    fn grid(&self, bw_hz: f64, tf_s: Option<f64>) -> Vec<Vec<f64>> {
        let ki0 = (2.0 * std::f64::consts::PI * bw_hz / self.dc.abs()).ln();
        let kps: Vec<f64> = (-12..=12)
            .map(|i| self.dc.signum() * self.kp_max * i as f64 / 13.0)
            .collect();
        let kis: Vec<f64> = (-10..=30)
            .map(|i| ki0 + 0.1 * i as f64 * std::f64::consts::LN_10 / 2.0)
            .collect();
        let kds: Vec<f64> = match tf_s {
            Some(t) => (-4..=4)
                .map(|i| self.dc.signum() * self.kp_max * t * i as f64)
                .collect(),
            None => vec![0.0],
        };
        let mut out = Vec::new();
        for kp in &kps {
            for ki in &kis {
                for kd in &kds {
                    out.push(match tf_s {
                        Some(_) => vec![*kp, *ki, *kd],
                        None => vec![*kp, *ki],
                    });
                }
            }
        }
        out
    }

    /// The design for `opts`, with `starts` as candidates too.
    pub fn design(&self, opts: &NoiseTuneOptions, starts: &[Pid]) -> Result<NoiseDesign> {
        opts.validate()?;
        let bw_guess = match opts.objective {
            NoiseObjective::MinNoise { min_bandwidth_hz } => min_bandwidth_hz,
            NoiseObjective::MaxBandwidth { .. } => 30.0,
        };
        let grid: Vec<(Vec<f64>, Option<NoisePoint>)> = self
            .grid(bw_guess, opts.pid_tf_s)
            .into_iter()
            .map(|x| {
                let e = self.evaluate(&self.pid_of(&x, opts.pid_tf_s));
                (x, e)
            })
            .collect();
        Ok(self.refine(opts, None, &grid, starts))
    }

    /// The largest bandwidth that meets the Ms/Mt bounds of `opts`, whatever the noise.
    pub fn max_bandwidth(&self, opts: &NoiseTuneOptions) -> Option<NoisePoint> {
        let o = NoiseTuneOptions {
            objective: NoiseObjective::MaxBandwidth {
                max_rms_um: f64::MAX,
            },
            ..*opts
        };
        self.design(&o, &[]).ok()?.best
    }

    /// The trade-off curve: the smallest predicted noise at each bandwidth `b` of
    /// `bandwidths_hz`, the bandwidth held within `[b, 1.02 b]` (one search grid for
    /// all), with `starts` as candidates.
    pub fn tradeoff(
        &self,
        opts: &NoiseTuneOptions,
        bandwidths_hz: &[f64],
        starts: &[Pid],
    ) -> Result<Vec<(f64, NoiseDesign)>> {
        let lo = bandwidths_hz.iter().copied().fold(f64::INFINITY, f64::min);
        let grid: Vec<(Vec<f64>, Option<NoisePoint>)> = self
            .grid(lo.max(1e-3), opts.pid_tf_s)
            .into_iter()
            .map(|x| {
                let e = self.evaluate(&self.pid_of(&x, opts.pid_tf_s));
                (x, e)
            })
            .collect();
        let mut out = Vec::new();
        for &b in bandwidths_hz {
            let o = NoiseTuneOptions {
                objective: NoiseObjective::MinNoise {
                    min_bandwidth_hz: b,
                },
                ..*opts
            };
            o.validate()?;
            out.push((b, self.refine(&o, Some(1.02 * b), &grid, starts)));
        }
        Ok(out)
    }

    /// The best grid point with at least the bandwidth of `opts`, its `ln ki` bisected
    /// until the bandwidth is at most `hi` too.
    fn band_start(
        &self,
        opts: &NoiseTuneOptions,
        hi: f64,
        grid: &[(Vec<f64>, Option<NoisePoint>)],
    ) -> Option<(f64, Vec<f64>, NoisePoint)> {
        let (x, _) = grid
            .iter()
            .filter_map(|(x, e)| e.as_ref().map(|e| (x, Self::cost(opts, None, e))))
            .filter(|(_, c)| c.is_finite())
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        let lo_bw = hi / 1.02;
        let (mut lo, mut up) = (x[1] - 3.0 * std::f64::consts::LN_10, x[1]);
        for _ in 0..40 {
            let mut xm = x.clone();
            xm[1] = 0.5 * (lo + up);
            let e = self.evaluate(&self.pid_of(&xm, opts.pid_tf_s))?;
            if e.bandwidth_hz < lo_bw {
                lo = xm[1];
            } else if e.bandwidth_hz > hi {
                up = xm[1];
            } else {
                let c = Self::cost(opts, Some(hi), &e);
                return c.is_finite().then_some((c, xm, e));
            }
        }
        None
    }

    /// The cost of a point under `opts` (and a bandwidth of at most `bw_hi`): `+inf`
    /// when infeasible.
    fn cost(opts: &NoiseTuneOptions, bw_hi: Option<f64>, e: &NoisePoint) -> f64 {
        if e.ms > opts.ms || e.mt > opts.mt || bw_hi.is_some_and(|h| e.bandwidth_hz > h) {
            return f64::INFINITY;
        }
        match opts.objective {
            NoiseObjective::MinNoise { min_bandwidth_hz } => {
                if e.bandwidth_hz >= min_bandwidth_hz {
                    e.rms_um
                } else {
                    f64::INFINITY
                }
            }
            NoiseObjective::MaxBandwidth { max_rms_um } => {
                if e.rms_um <= max_rms_um {
                    -e.bandwidth_hz
                } else {
                    f64::INFINITY
                }
            }
        }
    }

    fn refine(
        &self,
        opts: &NoiseTuneOptions,
        bw_hi: Option<f64>,
        grid: &[(Vec<f64>, Option<NoisePoint>)],
        starts: &[Pid],
    ) -> NoiseDesign {
        let n0 = self.evaluations.get();
        let mut best: Option<(f64, Vec<f64>, NoisePoint)> = None;
        let mut consider = |x: Vec<f64>, e: &NoisePoint| {
            let c = Self::cost(opts, bw_hi, e);
            if c.is_finite() && best.as_ref().is_none_or(|b| c < b.0) {
                best = Some((c, x, e.clone()));
            }
        };
        for (x, e) in grid {
            if let Some(e) = e {
                consider(x.clone(), e);
            }
        }
        for s in starts {
            let ki = s.ki * self.dc.signum();
            if ki <= 0.0 || (opts.pid_tf_s.is_none() && s.kd != 0.0) {
                continue;
            }
            if let Some(e) = self.evaluate(s) {
                let mut x = vec![s.kp, ki.ln()];
                if opts.pid_tf_s.is_some() {
                    x.push(s.kd);
                }
                consider(x, &e);
            }
        }
        // A band of bandwidths no grid point falls in: from the best point above it,
        // the integral gain bisected down into the band.
        if let (None, Some(hi)) = (&best, bw_hi) {
            best = self.band_start(opts, hi, grid);
        }
        let Some((_, x0, e0)) = best else {
            return NoiseDesign {
                best: None,
                status: NoiseTuneStatus::Infeasible(
                    "no controller searched meets the bandwidth, noise and Ms/Mt bounds".into(),
                ),
                evaluations: self.evaluations.get() - n0 + grid.len(),
            };
        };
        let mut step = vec![0.05 * self.kp_max.max(x0[0].abs()), 0.1];
        if opts.pid_tf_s.is_some() {
            step.push(0.05 * self.kp_max * opts.pid_tf_s.unwrap_or(0.0) + 1e-12);
        }
        let nm = minimize(
            |x| {
                self.evaluate(&self.pid_of(x, opts.pid_tf_s))
                    .map_or(f64::INFINITY, |e| Self::cost(opts, bw_hi, &e))
            },
            &x0,
            &step,
            150,
            1e-7,
        );
        let refined = self.evaluate(&self.pid_of(&nm.x, opts.pid_tf_s));
        let pick = match refined {
            Some(e) if Self::cost(opts, bw_hi, &e) <= Self::cost(opts, bw_hi, &e0) => e,
            _ => e0,
        };
        NoiseDesign {
            best: Some(pick),
            status: if nm.converged {
                NoiseTuneStatus::Converged
            } else {
                NoiseTuneStatus::MaxIterations
            },
            evaluations: self.evaluations.get() - n0 + grid.len(),
        }
    }
}

fn zf(f_hz: f64, ts_s: f64) -> Complex64 {
    Complex64::from_polar(1.0, 2.0 * std::f64::consts::PI * f_hz * ts_s)
}
