//! From the parts to one realisation: each part discretised at the loop period, then
//! connected in state space (each part's states once), the inner loop's algebraic
//! feed-through solved in closed form.

use nalgebra::{DMatrix, DVector};
use plant::discretize::{self, Method};
use plant::{Ss, Timebase};

use super::law::StateSpace2;
use super::{Controller, Feedback, InnerLoop, Part, PartKind, Placement};
use crate::discrete::{DiscretePid, ZPoly};
use crate::error::{ControlError, Result};
use crate::pid::DerivativeOn;
use crate::sampled::margins::zpoly_ss;

/// A discrete system with several inputs and one output.
#[derive(Debug, Clone)]
pub(super) struct Miso {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DVector<f64>,
    pub d: DVector<f64>,
}

impl Miso {
    /// The static combination `w . inputs`.
    fn gain(w: &[f64]) -> Miso {
        Miso {
            a: DMatrix::zeros(0, 0),
            b: DMatrix::zeros(0, w.len()),
            c: DVector::zeros(0),
            d: DVector::from_column_slice(w),
        }
    }

    fn order(&self) -> usize {
        self.a.nrows()
    }

    /// `g` driven by this system's output.
    fn then(&self, g: &Ss) -> Miso {
        let (n1, n2, m) = (self.order(), g.order(), self.d.len());
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a);
        a.view_mut((n1, n1), (n2, n2)).copy_from(&g.a);
        a.view_mut((n1, 0), (n2, n1))
            .copy_from(&(&g.b * self.c.transpose()));
        let mut b = DMatrix::zeros(n1 + n2, m);
        b.view_mut((0, 0), (n1, m)).copy_from(&self.b);
        b.view_mut((n1, 0), (n2, m))
            .copy_from(&(&g.b * self.d.transpose()));
        let mut c = DVector::zeros(n1 + n2);
        c.rows_mut(0, n1).copy_from(&(&self.c * g.d));
        c.rows_mut(n1, n2).copy_from(&g.c);
        Miso {
            a,
            b,
            c,
            d: &self.d * g.d,
        }
    }

    /// The sum of the outputs of two systems on the same inputs.
    fn plus(&self, o: &Miso) -> Miso {
        let (n1, n2, m) = (self.order(), o.order(), self.d.len());
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a);
        a.view_mut((n1, n1), (n2, n2)).copy_from(&o.a);
        let mut b = DMatrix::zeros(n1 + n2, m);
        b.view_mut((0, 0), (n1, m)).copy_from(&self.b);
        b.view_mut((n1, 0), (n2, m)).copy_from(&o.b);
        let mut c = DVector::zeros(n1 + n2);
        c.rows_mut(0, n1).copy_from(&self.c);
        c.rows_mut(n1, n2).copy_from(&o.c);
        Miso {
            a,
            b,
            c,
            d: &self.d + &o.d,
        }
    }

    /// Close the last input on the output (`w = u`): `u = (C x + D' v) / (1 - d_w)`.
    fn close_last(&self) -> Result<Miso> {
        let m = self.d.len() - 1;
        let dw = self.d[m];
        let den = 1.0 - dw;
        if den.abs() <= 1e-12 {
            return Err(ControlError::BadModel(format!(
                "the inner loop is ill-posed: 1 - D K(inf) = {den:e} (an algebraic loop without a solution)"
            )));
        }
        let bw = self.b.column(m).into_owned();
        let c = &self.c / den;
        let d = self.d.rows(0, m).into_owned() / den;
        Ok(Miso {
            a: &self.a + &bw * c.transpose(),
            b: self.b.columns(0, m).into_owned() + &bw * d.transpose(),
            c,
            d,
        })
    }

    /// Extend the inputs by zero columns to `m`.
    fn widen(&self, m: usize) -> Miso {
        let n = self.order();
        let mut b = DMatrix::zeros(n, m);
        b.view_mut((0, 0), (n, self.d.len())).copy_from(&self.b);
        let mut d = DVector::zeros(m);
        d.rows_mut(0, self.d.len()).copy_from(&self.d);
        Miso {
            a: self.a.clone(),
            b,
            c: self.c.clone(),
            d,
        }
    }
}

fn bad(name: &'static str, part: &Part, reason: String) -> ControlError {
    ControlError::InvalidParameter {
        name,
        reason: format!("part \"{}\": {reason}", part.name),
    }
}

fn finite(name: &'static str, part: &Part, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(name, part, format!("{v} is not finite")))
    }
}

/// `tan(w Ts / 2)` for a centre frequency below Nyquist.
fn prewarp(name: &'static str, part: &Part, f_hz: f64, ts_s: f64) -> Result<f64> {
    let nyq = 0.5 / ts_s;
    if !(f_hz > 0.0 && f_hz < nyq) {
        return Err(bad(
            name,
            part,
            format!("{f_hz} Hz must be positive and below the Nyquist frequency {nyq} Hz"),
        ));
    }
    Ok((std::f64::consts::PI * f_hz * ts_s).tan())
}

/// A biquad from its z^-1 numerator and denominator.
fn biquad(num: [f64; 3], den: [f64; 3], ts_s: f64) -> Result<Ss> {
    let a0 = den[0];
    zpoly_ss(
        &ZPoly {
            num: num.iter().map(|x| x / a0).collect(),
            den: den.iter().map(|x| x / a0).collect(),
        },
        ts_s,
    )
}

/// Tustin's map of `(s^2 + 2 z w s + w^2) / w^2` with `s = (w / t)(1 - q)/(1 + q)`:
/// the coefficients of `q^0, q^1, q^2` times `t^2` (`t = tan(w Ts / 2)`).
fn quad(zeta: f64, t: f64) -> [f64; 3] {
    [
        1.0 + 2.0 * zeta * t + t * t,
        2.0 * (t * t - 1.0),
        1.0 - 2.0 * zeta * t + t * t,
    ]
}

/// One part at the loop period, as a SISO discrete system (a PID's measurement path
/// apart).
pub(crate) fn part_ss(part: &Part, ts_s: f64) -> Result<(Ss, Option<Ss>)> {
    let tb = Timebase::discrete(ts_s)?;
    Ok(match &part.kind {
        PartKind::Gain { k } => (Ss::gain(finite("gain", part, *k)?, tb), None),
        PartKind::Pid(pid) => {
            let c = DiscretePid::new(pid, ts_s)
                .map_err(|e| bad("pid", part, e.to_string()))?
                .coefficients();
            let m = match (&c.measurement, pid.derivative_on) {
                (Some(m), DerivativeOn::Measurement) => Some(zpoly_ss(m, ts_s)?),
                _ => None,
            };
            (zpoly_ss(&c.error, ts_s)?, m)
        }
        PartKind::Integrator { k } => {
            let k = finite("integrator k", part, *k)?;
            let zp = ZPoly {
                num: vec![0.0, k * ts_s],
                den: vec![1.0, -1.0],
            };
            (zpoly_ss(&zp, ts_s)?, None)
        }
        PartKind::Notch {
            f_hz,
            zeta_zero,
            zeta_pole,
        } => {
            let t = prewarp("notch f_hz", part, *f_hz, ts_s)?;
            if !(*zeta_zero >= 0.0 && zeta_zero.is_finite()) {
                return Err(bad(
                    "notch zeta_zero",
                    part,
                    format!("{zeta_zero} must be >= 0"),
                ));
            }
            if !(*zeta_pole > 0.0 && zeta_pole.is_finite()) {
                return Err(bad(
                    "notch zeta_pole",
                    part,
                    format!("{zeta_pole} must be > 0"),
                ));
            }
            (
                biquad(quad(*zeta_zero, t), quad(*zeta_pole, t), ts_s)?,
                None,
            )
        }
        PartKind::SecondOrder { f_hz, zeta, gain } => {
            let t = prewarp("second_order f_hz", part, *f_hz, ts_s)?;
            if !(*zeta > 0.0 && zeta.is_finite()) {
                return Err(bad(
                    "second_order zeta",
                    part,
                    format!("{zeta} must be > 0"),
                ));
            }
            let g = finite("second_order gain", part, *gain)? * t * t;
            (biquad([g, 2.0 * g, g], quad(*zeta, t), ts_s)?, None)
        }
        PartKind::LeadLag {
            f_zero_hz,
            f_pole_hz,
            gain,
        } => {
            let g = finite("lead_lag gain", part, *gain)?;
            for (n, f) in [
                ("lead_lag f_zero_hz", f_zero_hz),
                ("lead_lag f_pole_hz", f_pole_hz),
            ] {
                prewarp(n, part, *f, ts_s)?;
            }
            let fm = (f_zero_hz * f_pole_hz).sqrt();
            let t = prewarp("lead_lag f_zero_hz", part, fm, ts_s)?;
            // s / w0 = (wm / (w0 t)) (1 - q) / (1 + q).
            let kz = f_pole_hz.sqrt() / f_zero_hz.sqrt() / t;
            let kp = f_zero_hz.sqrt() / f_pole_hz.sqrt() / t;
            let zp = ZPoly {
                num: vec![g * (kz + 1.0) / (kp + 1.0), g * (1.0 - kz) / (kp + 1.0)],
                den: vec![1.0, (1.0 - kp) / (kp + 1.0)],
            };
            (zpoly_ss(&zp, ts_s)?, None)
        }
        PartKind::Zpk { zpk, method } => {
            if !zpk.timebase.is_continuous() {
                return Err(bad("zpk", part, "the model must be continuous".into()));
            }
            if !zpk.is_proper() {
                return Err(bad(
                    "zpk",
                    part,
                    "the model is improper (more zeros than poles)".into(),
                ));
            }
            if let Method::Tustin {
                prewarp_hz: Some(f),
            } = method
            {
                prewarp("zpk prewarp_hz", part, *f, ts_s)?;
            }
            let ss = Ss::from_zpk(zpk).map_err(|e| bad("zpk", part, e.to_string()))?;
            let d =
                discretize::c2d(&ss, ts_s, *method).map_err(|e| bad("zpk", part, e.to_string()))?;
            (d, None)
        }
        PartKind::Sos(s) => {
            if (s.ts_s - ts_s).abs() > 1e-9 * ts_s {
                return Err(bad(
                    "sos ts_s",
                    part,
                    format!("sections given at {} s, the loop runs at {ts_s} s", s.ts_s),
                ));
            }
            s.validate().map_err(|e| bad("sos", part, e.to_string()))?;
            (s.to_ss()?, None)
        }
    })
}

/// The chain `parts` on the signal `sig` (inputs `m`, the measurement at `y_index`).
fn chain(parts: &[Part], mut sig: Miso, y_index: usize, ts_s: f64) -> Result<Miso> {
    let m = sig.d.len();
    for p in parts {
        let (ss, meas) = part_ss(p, ts_s)?;
        sig = sig.then(&ss);
        if let Some(c2) = meas {
            let mut w = vec![0.0; m];
            w[y_index] = -1.0;
            sig = sig.plus(&Miso::gain(&w).then(&c2));
        }
    }
    Ok(sig)
}

/// The realisation of `c` with inputs `(r, y)`.
pub(super) fn realise(c: &Controller, ts_s: f64) -> Result<StateSpace2> {
    // Prefilter on r, then the error F r - y.
    let f = chain(&c.reference, Miso::gain(&[1.0, 0.0]), 1, ts_s)?;
    let e = f.plus(&Miso::gain(&[0.0, -1.0]));
    let v = chain(&c.tracking, e, 1, ts_s)?;
    let law = match &c.inner {
        None => v,
        Some(inner) => close_inner(inner, &v, ts_s)?,
    };
    let sign_ok = law
        .a
        .iter()
        .chain(law.b.iter())
        .chain(law.c.iter())
        .chain(law.d.iter());
    if sign_ok.clone().any(|x| !x.is_finite()) {
        return Err(ControlError::BadModel(
            "the controller's realisation has non-finite entries".into(),
        ));
    }
    Ok(StateSpace2 {
        ts_s,
        a: law.a,
        b_r: law.b.column(0).into_owned(),
        b_y: law.b.column(1).into_owned(),
        c: law.c,
        d_r: law.d[0],
        d_y: law.d[1],
    })
}

/// The inner loop around `v` (inputs `r, y`): inputs `(r, y, u)`, then `u` closed.
fn close_inner(inner: &InnerLoop, v: &Miso, ts_s: f64) -> Result<Miso> {
    if !inner.feedthrough.is_finite() {
        return Err(ControlError::InvalidParameter {
            name: "inner feedthrough",
            reason: format!(
                "loop \"{}\": {} is not finite",
                inner.name, inner.feedthrough
            ),
        });
    }
    let s = match inner.feedback {
        Feedback::Negative => -1.0,
        Feedback::Positive => 1.0,
    };
    let v3 = v.widen(3);
    // sign * y~ = sign * (y + Df u).
    let yt = Miso::gain(&[0.0, s, s * inner.feedthrough]);
    let open = match inner.placement {
        Placement::Series => chain(&inner.parts, v3.plus(&yt), 1, ts_s)?,
        Placement::Parallel => v3.plus(&chain(&inner.parts, yt, 1, ts_s)?),
    };
    open.close_last()
}
