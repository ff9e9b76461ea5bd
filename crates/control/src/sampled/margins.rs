//! Margins of the loop that runs: the sampled-data loop of [`crate::sampled`] analysed in
//! the z domain at the controller period `Ts`.
//!
//! The loop (thesis Fig 5.1, 5.3; the arithmetic of [`crate::sampled::simulate`]):
//!
//! ```text
//!  y_m,k = H (C x_k + D u_{k-1})            measurement before the new output
//!  u_k   = C1(z) e_k - C2(z) y_m,k           the law of crate::discrete::DiscretePid
//!  x_{k+1} = Ad x_k + Bd u_k                 ZOH of P over one period
//! ```
//!
//! so `H P_d(z) = H (C (zI - Ad)^-1 Bd + D z^-1)` with `Ad = e^{A Ts}`, `Bd = int_0^Ts
//! e^{A t} dt B`; the loop has no delay besides the hold (the controller's output is
//! applied at the sample it is computed from; a feedthrough `D` of the plant reaches
//! the next measurement, one sample later). Cut at the error, `L = C1 H P_d / (1 + C2 H
//! P_d)`; at the plant input `L = (C1 + C2) H P_d` (as [`crate::loops::Cut`]).
//!
//! On `z = e^{j w Ts}`, `0 < w <= pi / Ts`: every gain crossover `|L| = 1` and phase
//! crossover (`L` real and negative, the Nyquist frequency included, where `L` is real),
//! the gain and phase margins, the delay margin `PM / w_c` in seconds and in samples,
//! `Ms = 1 / min |1 + L|`, `Mt = max |T|`; the closed-loop poles from the eigenvalues of
//! the loop's state matrix (stable when all `|z| < 1`); the root locus `1 + K L(z) = 0`
//! on the unit circle (`K = -1 / L(e^{j w Ts})` where `L` is real, at `z = 1` and `z = -1`
//! too), each checked against the eigenvalues of `A - K B C / (1 + K D)` with a residual
//! scaled to the gain; and the
//! digital critical point of proportional control, the smallest `K > 0` of the locus of
//! `H P_d` alone (the sampled counterpart of [`crate::rootlocus::critical_gain`]).

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use plant::discretize::{self, Method};
use plant::{Ss, Timebase};
use serde::{Deserialize, Serialize};

use crate::discrete::{DiscretePid, ZPoly};
use crate::error::{ControlError, Result};
use crate::freqgrid::{self, GridOptions, bisect, sign_changes};
use crate::loops::{Cut, open_loop};
use crate::margins::{self, GainCrossover, Peak, PhaseCrossover, on_grid};
use crate::pid::Pid;
use crate::sampled::RunStatus;

const TAU: f64 = 2.0 * std::f64::consts::PI;

/// The sampled loop's pieces at period `ts_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledLoop {
    /// Controller period (s).
    pub ts_s: f64,
    /// `H P_d(z)`: the ZOH plant with the sensor gain, as the loop measures it.
    pub hp: Ss,
    /// The law's error path `C1(z)`.
    pub c1: ZPoly,
    /// The law's derivative on the measurement `C2(z)` (subtracted from `u`).
    pub c2: Option<ZPoly>,
    /// Where the loop is cut.
    pub cut: Cut,
}

/// A pole of the sampled closed loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ZPole {
    /// Real part in the z-plane.
    pub re: f64,
    /// Imaginary part in the z-plane.
    pub im: f64,
    /// `|z|` (stable below 1).
    pub abs: f64,
    /// Oscillation frequency `|arg z| / (2 pi Ts)` (Hz): 0 for a positive real pole, the
    /// Nyquist frequency for a negative real one.
    pub f_hz: f64,
    /// Damping of `ln(z) / Ts`.
    pub damping: f64,
}

/// The closed-loop poles of the sampled loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampledClosedLoop {
    /// Every pole, by decreasing `|z|`.
    pub poles: Vec<ZPole>,
    /// Largest `|z|`.
    pub max_abs: f64,
    /// All poles strictly inside the unit circle.
    pub stable: bool,
}

/// A gain at which a closed-loop pole (pair) of `1 + K L(z) = 0` is on the unit circle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UnitCircleCrossing {
    /// The gain `K` (positive or negative; 1 is the loop as it stands).
    pub gain: f64,
    /// Frequency `arg(z) / Ts` (rad/s): 0 at `z = 1`, `pi / Ts` at `z = -1`.
    pub omega_rad_s: f64,
    /// Frequency (Hz).
    pub f_hz: f64,
    /// Period of the oscillation (s); `None` at `z = 1`.
    pub period_s: Option<f64>,
    /// Distance of the nearest eigenvalue of `A - K B C / (1 + K D)` from `e^{j w Ts}`,
    /// never below the eigenvalues' rounding (as [`crate::rootlocus::AxisCrossing`]);
    /// crossings above `1e-6` are not reported.
    pub residual: Option<f64>,
}

/// A gain crossover of the sampled loop, with its delay margin in samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampledGainCrossover {
    /// The crossover (its `delay_margin_s` is `PM / w`).
    #[serde(flatten)]
    pub crossover: GainCrossover,
    /// The delay margin in controller periods.
    pub delay_margin_samples: f64,
}

/// Everything the z-domain analysis finds for one sampled loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampledMargins {
    /// Controller period (s).
    pub ts_s: f64,
    /// Nyquist frequency `1 / (2 Ts)` (Hz): the upper end of the analysis.
    pub nyquist_hz: f64,
    /// Every gain crossover below Nyquist, increasing in frequency.
    pub gain_crossovers: Vec<SampledGainCrossover>,
    /// Every phase crossover up to Nyquist, increasing in frequency.
    pub phase_crossovers: Vec<PhaseCrossover>,
    /// The gain margin (dB): of the phase crossover with the smallest |GM| in dB; `None`
    /// (JSON null) when it is infinite.
    pub gain_margin_db: Option<f64>,
    /// Its frequency (Hz).
    pub gain_margin_f_hz: Option<f64>,
    /// The phase margin (deg): of the gain crossover with the smallest |PM|; `None`
    /// when there is no gain crossover (infinite).
    pub phase_margin_deg: Option<f64>,
    /// Its frequency (Hz).
    pub phase_margin_f_hz: Option<f64>,
    /// Smallest delay margin over the gain crossovers (s), when the closed loop is stable.
    pub delay_margin_s: Option<f64>,
    /// The same in controller periods.
    pub delay_margin_samples: Option<f64>,
    /// `min |1 + L|` and its frequency.
    pub stability_margin: Peak,
    /// `Ms = 1 / min |1 + L|`.
    pub ms: Peak,
    /// `Mt = max |T|`.
    pub mt: Peak,
    /// Closed-loop poles and the verdict.
    pub closed_loop: SampledClosedLoop,
    /// Unit-circle crossings of `1 + K L(z) = 0`, sorted by `K`.
    pub root_locus: Vec<UnitCircleCrossing>,
    /// The digital critical point of proportional control on `H P_d` (the smallest
    /// `K > 0` on the unit circle, for a stable `P_d`): `None` when there is none.
    pub critical: Option<UnitCircleCrossing>,
}

/// `zp` at the point `z` of the z-plane.
pub fn eval_zpoly(zp: &ZPoly, z: Complex64) -> Complex64 {
    let zi = 1.0 / z;
    let horner = |c: &[f64]| {
        c.iter()
            .rev()
            .fold(Complex64::new(0.0, 0.0), |acc, &x| acc * zi + x)
    };
    horner(&zp.num) / horner(&zp.den)
}

/// A state-space realisation of `zp` (controllable canonical form) at period `ts_s`.
pub fn zpoly_ss(zp: &ZPoly, ts_s: f64) -> Result<Ss> {
    let tb = Timebase::discrete(ts_s)?;
    let m = zp.num.len().max(zp.den.len()) - 1;
    let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(0.0);
    let b0 = at(&zp.num, 0);
    if m == 0 {
        return Ok(Ss::gain(b0, tb));
    }
    let mut a = DMatrix::<f64>::zeros(m, m);
    for j in 0..m {
        a[(0, j)] = -at(&zp.den, j + 1);
    }
    for i in 1..m {
        a[(i, i - 1)] = 1.0;
    }
    let mut b = DVector::<f64>::zeros(m);
    b[0] = 1.0;
    let c = DVector::<f64>::from_fn(m, |j, _| at(&zp.num, j + 1) - b0 * at(&zp.den, j + 1));
    Ok(Ss::new(a, b, c, b0, tb)?)
}

/// `H P_d(z)` of the continuous plant `p` (V -> um) at period `ts_s`: ZOH, in the
/// parallel form when the poles are distinct (as the loop runs it), with a plant
/// feedthrough delayed by one sample.
pub fn zoh_plant(p: &Ss, sensor_gain: f64, ts_s: f64) -> Result<Ss> {
    let par = p.to_zpk().and_then(|z| Ss::parallel_form(&z));
    let pd = match par {
        Ok(par) => discretize::c2d(&par, ts_s, Method::Zoh)?,
        Err(_) => discretize::c2d(p, ts_s, Method::Zoh)?,
    };
    let n = pd.order();
    if pd.d == 0.0 {
        return Ok(Ss::new(
            pd.a.clone(),
            pd.b.clone(),
            &pd.c * sensor_gain,
            0.0,
            pd.timebase,
        )?);
    }
    // State [x; u_{k-1}]: y_k = C x_k + D u_{k-1}.
    let mut a = DMatrix::<f64>::zeros(n + 1, n + 1);
    a.view_mut((0, 0), (n, n)).copy_from(&pd.a);
    let mut b = DVector::<f64>::zeros(n + 1);
    b.rows_mut(0, n).copy_from(&pd.b);
    b[n] = 1.0;
    let mut c = DVector::<f64>::zeros(n + 1);
    c.rows_mut(0, n).copy_from(&(&pd.c * sensor_gain));
    c[n] = pd.d * sensor_gain;
    Ok(Ss::new(a, b, c, 0.0, pd.timebase)?)
}

impl SampledLoop {
    /// The sampled loop of the continuous plant `p` (V -> um), sensor gain `H` and
    /// controller `pid` run at period `ts_s`, cut at `cut`.
    pub fn new(p: &Ss, sensor_gain: f64, pid: &Pid, cut: Cut, ts_s: f64) -> Result<SampledLoop> {
        if !p.timebase.is_continuous() {
            return Err(ControlError::BadModel(format!(
                "the sampled loop needs a continuous plant, got a {} one",
                p.timebase
            )));
        }
        let law = DiscretePid::new(pid, ts_s)?.coefficients();
        Ok(SampledLoop {
            ts_s,
            hp: zoh_plant(p, sensor_gain, ts_s)?,
            c1: law.error,
            c2: law.measurement,
            cut,
        })
    }

    /// `L(z)` at a point of the z-plane.
    pub fn eval(&self, z: Complex64) -> Complex64 {
        let hp = self.hp.eval(z);
        let c1 = eval_zpoly(&self.c1, z);
        match (&self.c2, self.cut) {
            (None, _) => c1 * hp,
            (Some(c2), Cut::PlantInput) => (c1 + eval_zpoly(c2, z)) * hp,
            (Some(c2), Cut::Error) => c1 * hp / (1.0 + eval_zpoly(c2, z) * hp),
        }
    }

    /// `L(e^{j w Ts})`.
    pub fn eval_w(&self, omega_rad_s: f64) -> Complex64 {
        self.eval(Complex64::from_polar(1.0, omega_rad_s * self.ts_s))
    }

    /// A realisation of `L` (for its root locus).
    pub fn l_ss(&self) -> Result<Ss> {
        let c1 = zpoly_ss(&self.c1, self.ts_s)?;
        Ok(match (&self.c2, self.cut) {
            (None, _) => plant::interconnect::series(&self.hp, &c1)?,
            (Some(c2), Cut::PlantInput) => {
                let c = plant::interconnect::parallel(&c1, &zpoly_ss(c2, self.ts_s)?)?;
                plant::interconnect::series(&self.hp, &c)?
            }
            (Some(c2), Cut::Error) => {
                let inner =
                    plant::interconnect::feedback(&self.hp, &zpoly_ss(c2, self.ts_s)?, -1.0)?;
                plant::interconnect::series(&inner, &c1)?
            }
        })
    }

    /// The closed-loop poles (the same for either cut): zeros of `1 + (C1 + C2) H P_d`.
    pub fn closed_loop(&self) -> Result<SampledClosedLoop> {
        let lu = SampledLoop {
            cut: Cut::PlantInput,
            ..self.clone()
        }
        .l_ss()?;
        let poles = closed_poles(&lu, 1.0)?;
        Ok(closed_loop_of(&poles, self.ts_s))
    }
}

/// Eigenvalues of `A - K B C / (1 + K D)` of the realisation `l`.
pub(crate) fn closed_poles(l: &Ss, k: f64) -> Result<Vec<Complex64>> {
    let den = 1.0 + k * l.d;
    if den.abs() <= 1e-14 {
        return Err(ControlError::BadModel(
            "1 + K L vanishes at infinite frequency: the closed loop is ill-posed".into(),
        ));
    }
    let a = &l.a - (&l.b * l.c.transpose()) * (k / den);
    Ok(plant::poly::conjugate_clean(plant::linalg::eigenvalues(
        &a,
    )?))
}

pub(crate) fn closed_loop_of(poles: &[Complex64], ts_s: f64) -> SampledClosedLoop {
    let mut rows: Vec<ZPole> = poles
        .iter()
        .map(|&z| {
            let m = plant::Mode::of(z, Timebase::Discrete { ts_s });
            ZPole {
                re: z.re,
                im: z.im,
                abs: z.norm(),
                f_hz: z.arg().abs() / (TAU * ts_s),
                damping: m.damping,
            }
        })
        .collect();
    rows.sort_by(|a, b| b.abs.total_cmp(&a.abs).then(b.im.total_cmp(&a.im)));
    let max_abs = rows.first().map_or(0.0, |p| p.abs);
    SampledClosedLoop {
        stable: rows.iter().all(|p| p.abs < 1.0),
        poles: rows,
        max_abs,
    }
}

/// The frequency grid of the sampled loop (rad/s, in `(0, pi / Ts)`): the continuous
/// loop's mode-resolving grid up to just below Nyquist (the ZOH keeps the poles,
/// `z = e^{p Ts}`), and a linear grid of 2000 points over the band.
fn grid(p: &Ss, sensor_gain: f64, pid: &Pid, cut: Cut, ts_s: f64, opts: &GridOptions) -> Vec<f64> {
    let wn = std::f64::consts::PI / ts_s;
    let top = wn * (1.0 - 1e-9);
    let o = GridOptions {
        omega_max: Some(top),
        ..*opts
    };
    let mut g: Vec<f64> = p
        .to_zpk()
        .ok()
        .and_then(|z| open_loop(&z, sensor_gain, pid, cut).ok())
        .map(|ol| freqgrid::model_grid(&ol.l, &o))
        .unwrap_or_default();
    g.extend((1..=2000).map(|i| top * i as f64 / 2000.0));
    g.retain(|w| *w > 0.0 && *w <= top);
    if g.is_empty() || g[0] > wn * 1e-6 {
        g.extend(plant::freq::logspace(wn * 1e-6, top, 1200));
    }
    g.sort_by(|a, b| a.total_cmp(b));
    g.dedup_by(|a, b| (*a - *b).abs() <= 1e-13 * b.abs());
    g
}

/// The unit-circle crossings of `1 + K L(z)` for the response `ev` on `grid`, with the
/// ends `z = 1` (when `L(1)` is finite) and `z = -1`; each checked on the realisation
/// `l` and kept only when an eigenvalue of the closed loop at that gain lies within
/// `1e-6` of the unit-circle point.
fn unit_circle_crossings(
    grid: &[f64],
    ev: &dyn Fn(f64) -> Complex64,
    l: &Ss,
    ts_s: f64,
) -> Vec<UnitCircleCrossing> {
    let wn = std::f64::consts::PI / ts_s;
    let im: Vec<f64> = grid
        .iter()
        .map(|&w| {
            let v = ev(w);
            v.im / v.norm()
        })
        .collect();
    let mut ws = sign_changes(grid, &im, |w| {
        let v = ev(w);
        v.im / v.norm()
    });
    ws.push(wn);
    // z = 1 unless the loop has a pole there (an integrator: L(1) is infinite).
    let pole_at_one = l
        .poles()
        .map_or(true, |p| p.iter().any(|z| (z - 1.0).norm() < 1e-9));
    if !pole_at_one {
        ws.insert(0, 0.0);
    }
    let mut out: Vec<UnitCircleCrossing> = ws
        .into_iter()
        .filter_map(|w| {
            let v = ev(w);
            if !(v.norm().is_finite() && v.re != 0.0) {
                return None;
            }
            let k = -1.0 / v.re;
            let zc = Complex64::from_polar(1.0, w * ts_s);
            let residual = crate::rootlocus::gain_scaled_residual(l, k, zc, 1.0);
            if !residual.is_some_and(|r| r <= crate::rootlocus::MAX_RESIDUAL) {
                return None;
            }
            Some(UnitCircleCrossing {
                gain: k,
                omega_rad_s: w,
                f_hz: w / TAU,
                period_s: (w > 0.0).then(|| TAU / w),
                residual,
            })
        })
        .collect();
    out.sort_by(|a, b| a.gain.total_cmp(&b.gain));
    out
}

/// The z-domain figures of the sampled loop of `p`, `H` and `pid` at period `ts_s`, cut
/// at `cut`, on a grid with the density of `opts` (its upper end is Nyquist).
pub fn sampled_margins(
    p: &Ss,
    sensor_gain: f64,
    pid: &Pid,
    cut: Cut,
    ts_s: f64,
    opts: &GridOptions,
) -> Result<SampledMargins> {
    let sl = SampledLoop::new(p, sensor_gain, pid, cut, ts_s)?;
    let g = grid(p, sensor_gain, pid, cut, ts_s, opts);
    let lu = SampledLoop {
        cut: Cut::PlantInput,
        ..sl.clone()
    }
    .l_ss()?;
    figures(ts_s, &sl.hp, &|z| sl.eval(z), &sl.l_ss()?, &lu, &g)
}

/// The z-domain figures of a loop given by its response `eval` on the z-plane, its
/// realisation `l_ss` at the cut, the realisation `lu_ss` at the plant input (for the
/// closed-loop poles) and the ZOH plant `hp`, on the grid `g` (rad/s, below Nyquist).
pub(crate) fn figures(
    ts_s: f64,
    hp: &Ss,
    eval: &dyn Fn(Complex64) -> Complex64,
    l_ss: &Ss,
    lu_ss: &Ss,
    g: &[f64],
) -> Result<SampledMargins> {
    let wn = std::f64::consts::PI / ts_s;
    let ev = |w: f64| eval(Complex64::from_polar(1.0, w * ts_s));
    let l1 = eval(Complex64::new(1.0, 0.0));
    let t0 = if l1.norm().is_finite() {
        (l1 / (1.0 + l1)).norm()
    } else {
        1.0
    };
    let mut m = on_grid(g, &ev, t0);
    // Nyquist: L(-1) is real; a phase crossover when it is negative, and a candidate for
    // the extrema of |1 + L| and |T|.
    let ln = eval(Complex64::new(-1.0, 0.0));
    if ln.re < 0.0 && ln.norm().is_finite() {
        m.phase_crossovers
            .push(margins::phase_crossover(wn, Complex64::new(ln.re, 0.0)));
    }
    if (1.0 + ln).norm() < m.stability_margin.value {
        m.stability_margin = Peak::new(wn, (1.0 + ln).norm());
        m.ms = Peak::new(wn, 1.0 / (1.0 + ln).norm());
    }
    if (ln / (1.0 + ln)).norm() > m.mt.value {
        m.mt = Peak::new(wn, (ln / (1.0 + ln)).norm());
    }
    margins::pick(&mut m);
    let closed_loop = closed_loop_of(&closed_poles(lu_ss, 1.0)?, ts_s);
    let root_locus = unit_circle_crossings(g, &ev, l_ss, ts_s);
    let critical = digital_critical(hp, ts_s, g)?;
    let delay_margin_s = if closed_loop.stable {
        m.gain_crossovers
            .iter()
            .map(|c| c.delay_margin_s)
            .min_by(|a, b| a.total_cmp(b))
    } else {
        None
    };
    Ok(SampledMargins {
        ts_s,
        nyquist_hz: wn / TAU,
        gain_crossovers: m
            .gain_crossovers
            .iter()
            .map(|&c| SampledGainCrossover {
                crossover: c,
                delay_margin_samples: c.delay_margin_s / ts_s,
            })
            .collect(),
        phase_crossovers: m.phase_crossovers.clone(),
        gain_margin_db: m.gain.map(|g| g.gain_margin_db),
        gain_margin_f_hz: m.gain.map(|g| g.f_hz),
        phase_margin_deg: m.phase.map(|p| p.phase_margin_deg),
        phase_margin_f_hz: m.phase.map(|p| p.f_hz),
        delay_margin_s,
        delay_margin_samples: delay_margin_s.map(|d| d / ts_s),
        stability_margin: m.stability_margin,
        ms: m.ms,
        mt: m.mt,
        closed_loop,
        root_locus,
        critical,
    })
}

/// The digital critical point of proportional control on `H P_d`: the smallest `K > 0`
/// that puts a pole on the unit circle, for a stable `P_d`.
fn digital_critical(hp: &Ss, ts_s: f64, g: &[f64]) -> Result<Option<UnitCircleCrossing>> {
    if !hp.poles()?.iter().all(|p| p.norm() < 1.0) {
        return Ok(None);
    }
    let ev = |w: f64| hp.eval(Complex64::from_polar(1.0, w * ts_s));
    Ok(unit_circle_crossings(g, &ev, hp, ts_s)
        .into_iter()
        .find(|c| c.gain > 0.0))
}

/// The largest `|z|` of the closed loop of the realisation `l` under gain `k` (for
/// checks and bisection on the gain).
pub fn max_pole_abs(l: &Ss, k: f64) -> Result<f64> {
    Ok(closed_poles(l, k)?
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max))
}

/// Bisect the gain `k` in `[lo, hi]` (`max |z|` below 1 at `lo`, above at `hi`) to where
/// the largest closed-loop `|z|` of `l` under `k` is 1.
pub fn bisect_critical_gain(l: &Ss, lo: f64, hi: f64) -> Result<f64> {
    let f = |k: f64| max_pole_abs(l, k).map_or(f64::NAN, |m| m - 1.0);
    Ok(bisect(f, lo, hi))
}

#[cfg(test)]
mod tests;

/// `|z|` with six decimals, or in exponent form when large.
pub fn fmt_abs(x: f64) -> String {
    if x < 1e3 {
        format!("{x:.6}")
    } else {
        format!("{x:.4e}")
    }
}

/// What makes the loop that ran (or was designed) unstable, in words a person reads:
/// closed-loop poles of the sampled loop outside the unit circle, and a run that
/// diverged. `None` when the sampled loop is stable and the run (if any) stayed finite.
pub fn instability(
    closed_loop: Option<&SampledClosedLoop>,
    status: Option<&RunStatus>,
) -> Option<String> {
    let mut parts = Vec::new();
    if let Some(cl) = closed_loop.filter(|c| !c.stable) {
        let out: Vec<&ZPole> = cl.poles.iter().filter(|p| p.abs >= 1.0).collect();
        let worst = out[0];
        parts.push(format!(
            "the sampled loop is UNSTABLE: {} closed-loop pole(s) on or outside the unit \
             circle (largest |z| = {} at {:.2} Hz)",
            out.len(),
            fmt_abs(worst.abs),
            worst.f_hz
        ));
    }
    if let Some(RunStatus::Diverged(d)) = status {
        parts.push(d.to_string());
    }
    (!parts.is_empty()).then(|| parts.join("; "))
}
