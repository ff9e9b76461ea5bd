//! The responses a design must hold on: `H P_d(e^{j w Ts})`, the plant as the sampled
//! loop sees it (ZOH, sensor gain), each on its own frequency grid, with the bounds it
//! must meet and, where there is one, a model for the closed-loop poles.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use plant::{Frf, Ss, Timebase, Zpk};
use serde::{Deserialize, Serialize};

use super::Bounds;
use super::perturb::frequency_scaled;
use crate::error::{ControlError, Result};
use crate::sampled::margins::zoh_plant;

const TAU: f64 = 2.0 * std::f64::consts::PI;

/// What a response is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ResponseKind {
    /// The model as it stands.
    Model,
    /// The model with every actuator mode frequency times `alpha`.
    Shifted {
        /// The factor (0.85: -15 %).
        alpha: f64,
    },
    /// A measured response.
    Measured,
    /// A measured response with its actuator's frequencies times `alpha` (the hold and
    /// the amplifier divided out before the shift and put back after).
    MeasuredShifted {
        /// The factor.
        alpha: f64,
    },
}

/// One response on its grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    /// A name a person reads ("model", "model, modes -15 %", a file name).
    pub name: String,
    /// What it is.
    pub kind: ResponseKind,
    /// Frequencies (Hz), increasing, below Nyquist.
    pub f_hz: Vec<f64>,
    /// `e^{j w Ts}` at each.
    pub z: Vec<Complex64>,
    /// `H P_d` at each.
    pub hp: Vec<Complex64>,
    /// The discrete `H P_d` (input the command, output the measurement), for the
    /// closed-loop poles; `None` for data alone.
    pub model: Option<Ss>,
    /// The bounds on it.
    pub bounds: Bounds,
    /// Controller period (s).
    pub ts_s: f64,
}

/// A modal model `sum (a_i + b_i s) / (s^2 + 2 zeta_i w_i s + w_i^2) + d` (the fit of
/// `sysid::modal`), for the closed-loop poles of a design made on measured data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModalModel {
    /// `(f_hz, damping, a, b)` per mode.
    pub modes: Vec<(f64, f64, f64, f64)>,
    /// Feed-through `d`.
    pub feedthrough: f64,
}

impl ModalModel {
    /// A continuous realisation (block diagonal, one companion block per mode).
    pub fn to_ss(&self) -> Result<Ss> {
        let n = 2 * self.modes.len();
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        let mut c = DVector::zeros(n);
        for (i, &(f, z, ai, bi)) in self.modes.iter().enumerate() {
            let w = TAU * f;
            let k = 2 * i;
            // x1' = x2, x2' = -w^2 x1 - 2 z w x2 + u; y = a x1 + b x2.
            a[(k, k + 1)] = 1.0;
            a[(k + 1, k)] = -w * w;
            a[(k + 1, k + 1)] = -2.0 * z * w;
            b[k + 1] = 1.0;
            c[k] = ai;
            c[k + 1] = bi;
        }
        Ok(Ss::new(a, b, c, self.feedthrough, Timebase::Continuous)?)
    }
}

/// The grid of a design on a model: a logarithmic base from 1 Hz to just below Nyquist
/// and a band around every lightly damped root of `hp` (`f (1 +- 8 zeta)`).
pub fn model_grid(hp: &Zpk, ts_s: f64, dense: bool) -> Vec<f64> {
    let nyq = 0.5 / ts_s;
    let top = nyq * (1.0 - 1e-6);
    let (nlog, nband) = if dense { (1200, 160) } else { (110, 28) };
    let mut f = plant::freq::logspace(1.0, top, nlog);
    for r in hp.zeros.iter().chain(&hp.poles) {
        let fn_hz = r.norm() / TAU;
        let zeta = -r.re / r.norm().max(1e-300);
        if r.im <= 0.0 || zeta >= 0.3 || fn_hz >= top {
            continue;
        }
        let half = 8.0 * zeta.max(2e-3);
        for k in 0..=nband {
            let x = fn_hz * (1.0 - half + 2.0 * half * k as f64 / nband as f64);
            if x > 1.0 && x < top {
                f.push(x);
            }
        }
    }
    f.sort_by(|a, b| a.total_cmp(b));
    f.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs());
    f
}

fn unit_points(f: &[f64], ts_s: f64) -> Vec<Complex64> {
    f.iter()
        .map(|x| Complex64::from_polar(1.0, TAU * x * ts_s))
        .collect()
}

/// The response of the model `amplifier x actuator(alpha)` with sensor gain `h` behind
/// the loop's ZOH at `ts_s`, on the coarse (design) or dense (verification) grid.
pub fn from_model(
    actuator: &Zpk,
    amplifier: Option<&Zpk>,
    sensor_gain: f64,
    ts_s: f64,
    alpha: f64,
    bounds: Bounds,
    dense: bool,
) -> Result<Response> {
    let g = frequency_scaled(actuator, alpha)?;
    let p = match amplifier {
        Some(a) => a.series(&g)?,
        None => g,
    };
    let pd = zoh_plant(&p.to_ss()?, sensor_gain, ts_s)?;
    let f = model_grid(&p, ts_s, dense);
    let z = unit_points(&f, ts_s);
    let hp = z.iter().map(|&x| pd.eval(x)).collect();
    let (name, kind) = if alpha == 1.0 {
        ("model".to_string(), ResponseKind::Model)
    } else {
        (
            format!("model, modes {:+.0} %", 100.0 * (alpha - 1.0)),
            ResponseKind::Shifted { alpha },
        )
    };
    Ok(Response {
        name,
        kind,
        f_hz: f,
        z,
        hp,
        model: Some(pd),
        bounds,
        ts_s,
    })
}

/// `H` at `f` by linear interpolation of `ln |H|` and the unwrapped phase in `ln f`;
/// `None` outside the measured band.
fn interpolate(f: &[f64], ln_mag: &[f64], phase: &[f64], x: f64) -> Option<Complex64> {
    if x < f[0] || x > f[f.len() - 1] {
        return None;
    }
    let i = f.partition_point(|v| *v < x).clamp(1, f.len() - 1);
    let t = (x.ln() - f[i - 1].ln()) / (f[i].ln() - f[i - 1].ln());
    let m = ln_mag[i - 1] + t * (ln_mag[i] - ln_mag[i - 1]);
    let p = phase[i - 1] + t * (phase[i] - phase[i - 1]);
    Some(Complex64::from_polar(m.exp(), p))
}

/// A measured response of `H P` (`identify --frf-out`), times the amplifier's `A(jw)`
/// when the record was taken without it (`amplifier`), with its actuator's frequencies
/// times `alpha`: `H_alpha(w) = H(w / alpha) A(jw) Z(w) / (A(jw / alpha) Z(w / alpha))`
/// with `Z(w) = e^{-j w Ts / 2}` the hold's delay, at the bins whose `w / alpha` lies in
/// the measured band and below Nyquist. `model`: a model for the closed-loop poles.
pub fn from_frf(
    name: &str,
    frf: &Frf,
    amplifier: Option<&Zpk>,
    ts_s: f64,
    alpha: f64,
    bounds: Bounds,
    model: Option<Ss>,
) -> Result<Response> {
    if frf.f_hz.len() < 8 {
        return Err(ControlError::BadSignal(format!(
            "{name}: a design needs a response at 8 frequencies at least, got {}",
            frf.f_hz.len()
        )));
    }
    let nyq = 0.5 / ts_s;
    let ln_mag: Vec<f64> = frf.h.iter().map(|h| h.norm().max(1e-300).ln()).collect();
    let phase: Vec<f64> = plant::freq::unwrap_deg(&frf.phase_deg())
        .iter()
        .map(|d| d.to_radians())
        .collect();
    let amp = |f: f64| {
        amplifier.map_or(Complex64::new(1.0, 0.0), |a| {
            a.eval(Complex64::new(0.0, TAU * f))
        })
    };
    let hold = |f: f64| Complex64::from_polar(1.0, -std::f64::consts::PI * f * ts_s);
    let mut fs = Vec::new();
    let mut hs = Vec::new();
    for &f in &frf.f_hz {
        if !(f > 0.0 && f < nyq) {
            continue;
        }
        let src = f / alpha;
        let Some(h) = interpolate(&frf.f_hz, &ln_mag, &phase, src) else {
            continue;
        };
        let v = if alpha == 1.0 {
            h * amp(f)
        } else {
            // The amplifier was never in the record; the hold was: undo it at the
            // source frequency and apply it at the target.
            h * amp(f) * hold(f) / hold(src)
        };
        fs.push(f);
        hs.push(v);
    }
    if fs.len() < 8 {
        return Err(ControlError::BadSignal(format!(
            "{name}: only {} frequencies remain below Nyquist and inside the band after the shift",
            fs.len()
        )));
    }
    let (label, kind) = if alpha == 1.0 {
        (name.to_string(), ResponseKind::Measured)
    } else {
        (
            format!("{name}, modes {:+.0} %", 100.0 * (alpha - 1.0)),
            ResponseKind::MeasuredShifted { alpha },
        )
    };
    let z = unit_points(&fs, ts_s);
    Ok(Response {
        name: label,
        kind,
        f_hz: fs,
        z,
        hp: hs,
        model,
        bounds,
        ts_s,
    })
}

/// The discrete `H P_d` of a modal model (times the amplifier) behind the loop's ZOH,
/// its modes times `alpha` (residues scaled so that each mode's static gain is kept);
/// `sensor_gain` 1 for a fit to a measured `H P`, which has the sensor's sign in it.
pub fn modal_plant(
    m: &ModalModel,
    amplifier: Option<&Zpk>,
    sensor_gain: f64,
    ts_s: f64,
    alpha: f64,
) -> Result<Ss> {
    let shifted = ModalModel {
        modes: m
            .modes
            .iter()
            .map(|&(f, z, a, b)| (f * alpha, z, a * alpha * alpha, b * alpha))
            .collect(),
        feedthrough: m.feedthrough,
    };
    let g = shifted.to_ss()?;
    let p = match amplifier {
        Some(a) => plant::interconnect::series(&a.to_ss()?, &g)?,
        None => g,
    };
    zoh_plant(&p, sensor_gain, ts_s)
}

/// A measured `H P` taken without the amplifier, times the amplifier's `A(j w)` (the
/// loop's plant is `A P`): what `tune --method ms --frf` designs on, as the damping
/// designers do in [`from_frf`].
pub fn times_amplifier(frf: &Frf, amplifier: &Zpk) -> Result<Frf> {
    let h = frf
        .f_hz
        .iter()
        .zip(&frf.h)
        .map(|(&f, &h)| h * amplifier.eval(Complex64::new(0.0, TAU * f)))
        .collect();
    Ok(Frf::new(frf.f_hz.clone(), h, frf.coherence.clone())?)
}
