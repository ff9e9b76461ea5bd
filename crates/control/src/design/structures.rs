//! The three structures as general controllers, each a function of a parameter vector
//! (logarithms of scaled, positive parameters: every point of the optimiser's space is
//! a right-signed controller), and their textbook starts.
//!
//! Scales: `g0 = |H P(0)|` (um/V), `s0` its sign, `w1 = 2 pi f1` of the first treated
//! mode.
//!
//! - notch-PI: `u = N_1 ... N_m (kp + ki / s) (r - y)`, a notch per treated mode
//!   ([`notch`]: zeros at `f_z`, damping `zeta_z`, poles at `f_p`, damping `zeta_p`,
//!   unit DC gain; Tustin prewarped at `f_z`). Parameters `ln(kp g0), ln(ki g0 / w1)`,
//!   then per mode `ln(f_z / f_mode), ln zeta_z, ln(f_p / f_z), ln zeta_p`. Start: the notch on the mode with the mode's damping in its zeros and
//!   0.7 in its poles.
//! - IRC-PI (Aphale, Fleming & Moheimani 2007, with the outer integral tracking loop of
//!   Fleming & Leang ch 9): `u = K (v - y~)`, `y~ = y + Df u`, `K = Gamma / s`,
//!   `v = -(kt / s) (r - y)`; `Df = -s0 g0 (1 + c)` (beyond the static gain, so that
//!   `H P + Df` has a zero pair below the first mode). Parameters `ln(kt / w1),
//!   ln(Gamma g0 / w1), ln c`. Start: `Df = -2 H P(0)` (c = 1), `Gamma = w1 / g0`.
//! - PPF-PI: `u = (kp + ki / s)(r - y) + sum_i K_i y`, `K_i = g_i s0 / g0 w_f^2 /
//!   (s^2 + 2 zeta_f w_f s + w_f^2)`. Parameters `ln(kp g0), ln(ki g0 / w1)`, then per
//!   mode `ln(f_f / f_mode), ln zeta_f, ln g_i`. Start: tuned to the mode, damping 0.5,
//!   gain 0.2.

use num_complex::Complex64;
use plant::discretize::Method as Disc;
use plant::{Timebase, Zpk};
use serde::{Deserialize, Serialize};

use crate::controller::{Controller, Feedback, InnerLoop, Part, PartKind, Placement};
use crate::pid::Pid;

const TAU: f64 = 2.0 * std::f64::consts::PI;

/// The designer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Notch filters in series with a PI.
    NotchPi,
    /// Integral resonant control with an outer integral tracking loop.
    IrcPi,
    /// Positive position feedback per mode with an outer PI.
    PpfPi,
}

impl Method {
    /// The name a person reads.
    pub fn name(&self) -> &'static str {
        match self {
            Method::NotchPi => "notch-PI",
            Method::IrcPi => "IRC-PI",
            Method::PpfPi => "PPF-PI",
        }
    }
}

/// A mode the design treats (from the model's poles or a modal fit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModeTarget {
    /// Natural frequency (Hz).
    pub f_hz: f64,
    /// Damping ratio.
    pub damping: f64,
}

/// The scales of a structure.
#[derive(Debug, Clone, PartialEq)]
pub struct Scales {
    /// `|H P(0)|` (um/V).
    pub g0: f64,
    /// Its sign.
    pub s0: f64,
    /// The treated modes (at least one).
    pub modes: Vec<ModeTarget>,
}

impl Scales {
    fn w1(&self) -> f64 {
        TAU * self.modes[0].f_hz
    }
}

/// Names of the parameters (for the report), in the vector's order.
pub fn parameter_names(m: Method, n_modes: usize) -> Vec<String> {
    let mut v: Vec<String> = match m {
        Method::NotchPi | Method::PpfPi => vec!["kp g0".into(), "ki g0 / w1".into()],
        Method::IrcPi => vec!["kt / w1".into(), "Gamma g0 / w1".into(), "c".into()],
    };
    for i in 1..=n_modes {
        match m {
            Method::NotchPi => {
                v.push(format!("f_zero {i} / f_mode"));
                v.push(format!("zeta_zero {i}"));
                v.push(format!("f_pole {i} / f_zero {i}"));
                v.push(format!("zeta_pole {i}"));
            }
            Method::PpfPi => {
                v.push(format!("f{i} / f_mode"));
                v.push(format!("zeta {i}"));
                v.push(format!("g {i}"));
            }
            Method::IrcPi => {}
        }
    }
    v
}

/// The start of the optimisation (the logarithms of the textbook parameters).
pub fn start(m: Method, sc: &Scales) -> Vec<f64> {
    let ln = f64::ln;
    match m {
        Method::NotchPi => {
            let mut x = vec![ln(0.02), ln(0.25)];
            for md in &sc.modes {
                x.extend([0.0, ln(md.damping.max(1e-3)), 0.0, ln(0.7)]);
            }
            x
        }
        Method::IrcPi => vec![ln(0.2), 0.0, 0.0],
        Method::PpfPi => {
            let mut x = vec![ln(0.02), ln(0.25)];
            for _ in &sc.modes {
                x.extend([0.0, ln(0.5), ln(0.2)]);
            }
            x
        }
    }
}

/// Initial steps of the simplex (in the logarithms).
pub fn steps(x0: &[f64]) -> Vec<f64> {
    x0.iter().map(|_| 0.3).collect()
}

/// The controller of parameter vector `x` (logarithms, see the module's doc).
pub fn controller(m: Method, sc: &Scales, x: &[f64]) -> Controller {
    let e = |i: usize| x[i].exp();
    let (g0, s0, w1) = (sc.g0, sc.s0, sc.w1());
    match m {
        Method::NotchPi => {
            let mut parts: Vec<Part> = sc
                .modes
                .iter()
                .enumerate()
                .map(|(i, md)| {
                    let wz = TAU * md.f_hz * e(2 + 4 * i);
                    let wp = wz * e(4 + 4 * i);
                    Part::new(
                        &format!("notch {}", i + 1),
                        PartKind::Zpk {
                            zpk: notch(wz, e(3 + 4 * i), wp, e(5 + 4 * i)),
                            method: Disc::Tustin {
                                prewarp_hz: Some(wz / TAU),
                            },
                        },
                    )
                })
                .collect();
            parts.push(Part::new(
                "PI",
                PartKind::Pid(Pid::pi(s0 * e(0) / g0, s0 * e(1) * w1 / g0)),
            ));
            Controller::series(parts)
        }
        Method::IrcPi => {
            let kt = e(0) * w1;
            let gamma = -s0 * e(1) * w1 / g0;
            let df = -s0 * g0 * (1.0 + e(2));
            let integ = Zpk {
                zeros: vec![],
                poles: vec![Complex64::new(0.0, 0.0)],
                gain: gamma,
                timebase: Timebase::Continuous,
            };
            Controller {
                reference: vec![],
                tracking: vec![Part::new(
                    "tracking integrator",
                    PartKind::Integrator { k: -kt },
                )],
                inner: Some(InnerLoop {
                    name: "IRC".into(),
                    parts: vec![Part::new(
                        "IRC integrator",
                        PartKind::Zpk {
                            zpk: integ,
                            method: Disc::Tustin { prewarp_hz: None },
                        },
                    )],
                    feedthrough: df,
                    feedback: Feedback::Negative,
                    placement: Placement::Series,
                }),
            }
        }
        Method::PpfPi => {
            let parts = sc
                .modes
                .iter()
                .enumerate()
                .map(|(i, md)| {
                    Part::new(
                        &format!("PPF mode {}", i + 1),
                        PartKind::SecondOrder {
                            f_hz: md.f_hz * e(2 + 3 * i),
                            zeta: e(3 + 3 * i),
                            gain: s0 * e(4 + 3 * i) / g0,
                        },
                    )
                })
                .collect();
            Controller {
                reference: vec![],
                tracking: vec![Part::new(
                    "PI",
                    PartKind::Pid(Pid::pi(s0 * e(0) / g0, s0 * e(1) * w1 / g0)),
                )],
                inner: Some(InnerLoop {
                    name: "PPF".into(),
                    parts,
                    feedthrough: 0.0,
                    feedback: Feedback::Positive,
                    placement: Placement::Parallel,
                }),
            }
        }
    }
}

/// The notch `(wp / wz)^2 (s^2 + 2 zz wz s + wz^2) / (s^2 + 2 zp wp s + wp^2)` (unit DC
/// gain; zeros and poles at their own frequencies).
pub fn notch(wz: f64, zz: f64, wp: f64, zp: f64) -> Zpk {
    let pair = |w: f64, z: f64| {
        let re = -z * w;
        let im = w * (1.0 - z * z).max(0.0).sqrt();
        if z < 1.0 {
            vec![Complex64::new(re, im), Complex64::new(re, -im)]
        } else {
            let d = w * (z * z - 1.0).sqrt();
            vec![Complex64::new(re + d, 0.0), Complex64::new(re - d, 0.0)]
        }
    };
    Zpk {
        zeros: pair(wz, zz),
        poles: pair(wp, zp),
        gain: (wp / wz).powi(2),
        timebase: Timebase::Continuous,
    }
}

/// The parameters of `x` in their units, named, for the report.
pub fn describe(m: Method, sc: &Scales, x: &[f64]) -> Vec<(String, f64)> {
    let c = controller(m, sc, x);
    let mut out = Vec::new();
    for (_, p) in c.parts() {
        match &p.kind {
            PartKind::Pid(pid) => {
                out.push((format!("{} kp (V/um)", p.name), pid.kp));
                out.push((format!("{} ki (V/(um s))", p.name), pid.ki));
            }
            PartKind::Notch {
                f_hz,
                zeta_zero,
                zeta_pole,
            } => {
                out.push((format!("{} f (Hz)", p.name), *f_hz));
                out.push((format!("{} zeta_zero", p.name), *zeta_zero));
                out.push((format!("{} zeta_pole", p.name), *zeta_pole));
            }
            PartKind::SecondOrder { f_hz, zeta, gain } => {
                out.push((format!("{} f (Hz)", p.name), *f_hz));
                out.push((format!("{} zeta", p.name), *zeta));
                out.push((format!("{} gain (V/um)", p.name), *gain));
            }
            PartKind::Integrator { k } => out.push((format!("{} k (1/s)", p.name), *k)),
            PartKind::Zpk { zpk, .. } if zpk.zeros.len() == 2 => {
                let (z, q) = (zpk.zeros[0], zpk.poles[0]);
                let (wz, wp) = (
                    (zpk.zeros[0] * zpk.zeros[1]).norm().sqrt(),
                    (zpk.poles[0] * zpk.poles[1]).norm().sqrt(),
                );
                let _ = (z, q);
                out.push((format!("{} f_zero (Hz)", p.name), wz / TAU));
                out.push((
                    format!("{} zeta_zero", p.name),
                    -(zpk.zeros[0].re + zpk.zeros[1].re) / (2.0 * wz),
                ));
                out.push((format!("{} f_pole (Hz)", p.name), wp / TAU));
                out.push((
                    format!("{} zeta_pole", p.name),
                    -(zpk.poles[0].re + zpk.poles[1].re) / (2.0 * wp),
                ));
            }
            PartKind::Zpk { zpk, .. } => {
                out.push((format!("{} gain (V/(um s))", p.name), zpk.gain))
            }
            _ => {}
        }
    }
    if let Some(inner) = &c.inner {
        if inner.feedthrough != 0.0 {
            out.push((
                format!("{} feed-through Df (um/V)", inner.name),
                inner.feedthrough,
            ));
        }
    }
    out
}
