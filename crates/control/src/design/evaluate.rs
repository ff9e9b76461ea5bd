//! The figures of a two-degree-of-freedom law `u = Cr r - Cy y` on a response of the
//! sampled plant `H P_d`: `L = Cy H P_d` (the loop cut at the plant input, the one loop
//! there is), `S = 1 / (1 + L)`, `T = L S`, and the tracking response `r -> y`,
//! `Cr H P_d S`.
//!
//! - bandwidth: the first frequency where `|r -> y|` falls below `1/sqrt 2` (-3 dB),
//!   interpolated in `ln f`;
//! - every gain crossover `|L| = 1` with its phase margin (`wrap(arg L + 180)`, the
//!   bounds on its magnitude, as [`crate::margins`] picks the margin), every phase crossover (`L`
//!   real and negative) with its gain margin, interpolated between grid points;
//! - `Ms = max |S|`, `Mt = max |T|` on the grid;
//! - on a model: the closed-loop poles, from the realisation of the law and `H P_d`.
//!
//! The law's responses come from each part's discrete form ([`crate::controller`]'s own
//! discretisation), combined by the structure's formulas (the same as its realisation:
//! a test checks them against [`crate::controller::DiscreteController`]).

use nalgebra::DMatrix;
use num_complex::Complex64;
use plant::Ss;
use serde::{Deserialize, Serialize};

use super::Bounds;
use super::responses::Response;
use crate::controller::{Controller, Feedback, Part, Placement, StateSpace2, part_ss};
use crate::error::Result;

/// A gain or phase crossover on a response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Crossing {
    /// Frequency (Hz).
    pub f_hz: f64,
    /// Phase margin (deg) at a gain crossover, gain margin (dB) at a phase crossover.
    pub margin: f64,
}

/// The figures of a law on one response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    /// The response's name.
    pub response: String,
    /// -3 dB of r -> y (Hz); `None` when it never falls that low on the grid.
    pub bandwidth_hz: Option<f64>,
    /// Every gain crossover with its phase margin (deg).
    pub gain_crossovers: Vec<Crossing>,
    /// Every phase crossover with its gain margin (dB).
    pub phase_crossovers: Vec<Crossing>,
    /// The phase margin of smallest magnitude (deg, `wrap(arg L + 180)` in (-180, 180]
    /// as [`crate::margins`] takes it: the angle between `L` and -1 at the crossover);
    /// `None`: no gain crossover.
    pub pm_deg: Option<f64>,
    /// The gain margin of smallest magnitude (dB); `None`: no phase crossover.
    pub gm_db: Option<f64>,
    /// `max |S|` and its frequency (Hz).
    pub ms: f64,
    /// Where `|S|` peaks (Hz).
    pub ms_f_hz: f64,
    /// `max |T|`.
    pub mt: f64,
    /// Largest closed-loop `|z|` (on a model); `None` for data alone.
    pub max_pole_abs: Option<f64>,
    /// Whether the bounds of the response hold (and, on a model, the loop is stable).
    pub meets_bounds: bool,
}

/// One part's discrete transfer function as `(num, den)` in descending powers of `z`
/// (order at most two: the parts of the designers), or its realisation.
pub(super) enum PartTf {
    Poly([f64; 3], [f64; 3]),
    Ss(Ss),
}

fn part_tf(ss: &Ss) -> PartTf {
    let n = ss.order();
    match n {
        0 => PartTf::Poly([0.0, 0.0, ss.d], [0.0, 0.0, 1.0]),
        1 => {
            let (a, bc) = (ss.a[(0, 0)], ss.b[0] * ss.c[0]);
            // d + bc / (z - a) = (d z + bc - d a) / (z - a)
            PartTf::Poly([0.0, ss.d, bc - ss.d * a], [0.0, 1.0, -a])
        }
        2 => {
            let a = &ss.a;
            let tr = a[(0, 0)] + a[(1, 1)];
            let det = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)];
            let (b, c) = (&ss.b, &ss.c);
            // C adj(zI - A) B with adj = [[z - a11, a01], [a10, z - a00]].
            let z1 = c[0] * b[0] + c[1] * b[1];
            let z0 = c[0] * (-a[(1, 1)] * b[0] + a[(0, 1)] * b[1])
                + c[1] * (a[(1, 0)] * b[0] - a[(0, 0)] * b[1]);
            PartTf::Poly([ss.d, z1 - ss.d * tr, z0 + ss.d * det], [1.0, -tr, det])
        }
        _ => PartTf::Ss(ss.clone()),
    }
}

impl PartTf {
    #[inline]
    fn eval(&self, z: Complex64) -> Complex64 {
        match self {
            PartTf::Poly(n, d) => {
                let num = (z * n[0] + n[1]) * z + n[2];
                let den = (z * d[0] + d[1]) * z + d[2];
                num / den
            }
            PartTf::Ss(s) => s.eval(z),
        }
    }
}

/// `c0 z^2 + c1 z + c2` for real `c`, with `z^2` given.
#[inline]
pub(super) fn quadratic(c: &[f64; 3], z: Complex64, z2: Complex64) -> Complex64 {
    Complex64::new(
        c[0] * z2.re + c[1] * z.re + c[2],
        c[0] * z2.im + c[1] * z.im,
    )
}

/// The product of a chain's parts at `z` (`z2 = z^2`): the numerators and the
/// denominators multiplied apart, one division at the end (1 for an empty chain).
#[inline]
fn chain_at(v: &[PartTf], z: Complex64, z2: Complex64) -> Complex64 {
    let (mut num, mut den) = match v.first() {
        None => return Complex64::new(1.0, 0.0),
        Some(PartTf::Poly(n, d)) => (quadratic(n, z, z2), quadratic(d, z, z2)),
        Some(PartTf::Ss(s)) => (s.eval(z), Complex64::new(1.0, 0.0)),
    };
    for p in &v[1..] {
        match p {
            PartTf::Poly(n, d) => {
                num *= quadratic(n, z, z2);
                den *= quadratic(d, z, z2);
            }
            PartTf::Ss(s) => num *= s.eval(z),
        }
    }
    num / den
}

fn chain_tf(parts: &[Part], ts_s: f64) -> Result<Vec<PartTf>> {
    parts
        .iter()
        .map(|p| {
            let (ss, meas) = part_ss(p, ts_s)?;
            if meas.is_some() {
                return Err(crate::ControlError::NotApplicable(format!(
                    "part \"{}\": a derivative on the measurement inside a designer's structure",
                    p.name
                )));
            }
            Ok(part_tf(&ss))
        })
        .collect()
}

/// The law's parts at the loop period, ready to evaluate.
pub struct FastLaw {
    pub(super) reference: Vec<PartTf>,
    pub(super) tracking: Vec<PartTf>,
    pub(super) inner: Option<(Vec<PartTf>, f64, f64, Placement)>,
}

impl FastLaw {
    /// The parts of `c` at period `ts_s`.
    pub fn new(c: &Controller, ts_s: f64) -> Result<FastLaw> {
        Ok(FastLaw {
            reference: chain_tf(&c.reference, ts_s)?,
            tracking: chain_tf(&c.tracking, ts_s)?,
            inner: match &c.inner {
                None => None,
                Some(l) => Some((
                    chain_tf(&l.parts, ts_s)?,
                    match l.feedback {
                        Feedback::Negative => -1.0,
                        Feedback::Positive => 1.0,
                    },
                    l.feedthrough,
                    l.placement,
                )),
            },
        })
    }

    /// `(Cr(z), Cy(z))`.
    #[inline]
    pub fn eval(&self, z: Complex64) -> (Complex64, Complex64) {
        let z2 = z * z;
        let prod = |v: &[PartTf]| chain_at(v, z, z2);
        let t = prod(&self.tracking);
        let f = if self.reference.is_empty() {
            None
        } else {
            Some(prod(&self.reference))
        };
        let k = self.inner.as_ref().map(|(k, ..)| prod(k));
        self.combine(t, f, k)
    }

    /// `(Cr, Cy)` from the chains' values: tracking `t`, reference `f` (`None`: no
    /// reference parts), inner `k` (`None`: no inner loop).
    #[inline]
    pub(super) fn combine(
        &self,
        t: Complex64,
        f: Option<Complex64>,
        k: Option<Complex64>,
    ) -> (Complex64, Complex64) {
        let tf = |x: Complex64| f.map_or(x, |f| x * f);
        match (&self.inner, k) {
            (None, _) | (_, None) => (tf(t), t),
            (Some((_, s, df, placement)), Some(k)) => {
                let den = 1.0 - s * k * df;
                match placement {
                    // u = K (v + s y~): Cr = K T F / den, Cy = K (T - s) / den.
                    Placement::Series => (tf(k * t) / den, k * (t - s) / den),
                    // u = v + s K y~: Cr = T F / den, Cy = (T - s K) / den.
                    Placement::Parallel => (tf(t) / den, (t - s * k) / den),
                }
            }
        }
    }
}

impl FastLaw {
    /// The plant the tracking parts see (for the Bode figure): `N H P_d` for notches
    /// (every tracking part but a PID), `K' H P_d / (1 + K' H P_d)` for a series inner
    /// loop (IRC, `K' = K / (1 - s K Df)`), `H P_d / (1 - s K H P_d)` for a parallel one
    /// (PPF, `s` the feedback's sign).
    pub fn damped(&self, c: &Controller, z: Complex64, hp: Complex64) -> Complex64 {
        let prod = |v: &[PartTf]| {
            v.iter()
                .fold(Complex64::new(1.0, 0.0), |acc, p| acc * p.eval(z))
        };
        match &self.inner {
            None => {
                let n = self
                    .tracking
                    .iter()
                    .zip(&c.tracking)
                    .filter(|(_, p)| !matches!(p.kind, crate::controller::PartKind::Pid(_)))
                    .fold(Complex64::new(1.0, 0.0), |acc, (t, _)| acc * t.eval(z));
                n * hp
            }
            Some((k, s, df, placement)) => {
                let k = prod(k);
                match placement {
                    Placement::Series => {
                        let kk = k / (1.0 - s * k * df);
                        kk * hp / (1.0 + kk * hp)
                    }
                    Placement::Parallel => hp / (1.0 - s * k * (hp + df)),
                }
            }
        }
    }
}

/// Wrap a phase (deg) to `(-180, 180]`.
fn wrap(p: f64) -> f64 {
    let mut x = (p + 180.0).rem_euclid(360.0) - 180.0;
    if x <= -180.0 {
        x += 360.0;
    }
    x
}

/// The figures of `law` on `resp` (`poles`: the closed-loop `max |z|` when known).
pub fn figures_of(resp: &Response, law: &FastLaw, poles: Option<f64>) -> Figures {
    let n = resp.f_hz.len();
    let mut l = Vec::with_capacity(n);
    let mut bw = None;
    let (mut ms, mut ms_f, mut mt) = (0.0f64, 0.0, 0.0f64);
    let mut prev_try = f64::NAN;
    for i in 0..n {
        let (cr, cy) = law.eval(resp.z[i]);
        let li = cy * resp.hp[i];
        let s = 1.0 / (1.0 + li);
        let sm = s.norm();
        if sm > ms || !sm.is_finite() {
            ms = sm;
            ms_f = resp.f_hz[i];
        }
        mt = mt.max((li * s).norm());
        let tr = (cr * resp.hp[i] * s).norm();
        if bw.is_none() && tr < std::f64::consts::FRAC_1_SQRT_2 {
            bw = Some(if i == 0 || !prev_try.is_finite() {
                resp.f_hz[0]
            } else {
                let (a, b) = (prev_try, tr);
                let t = (a - std::f64::consts::FRAC_1_SQRT_2) / (a - b);
                (resp.f_hz[i - 1].ln() + t * (resp.f_hz[i].ln() - resp.f_hz[i - 1].ln())).exp()
            });
        }
        prev_try = tr;
        l.push(li);
    }
    let mut gx = Vec::new();
    let mut px = Vec::new();
    for i in 1..n {
        let (a, b) = (l[i - 1], l[i]);
        let (ma, mb) = (a.norm(), b.norm());
        if (ma - 1.0) * (mb - 1.0) < 0.0 {
            let t = (1.0 - ma) / (mb - ma);
            let v = a + (b - a) * t;
            let f = resp.f_hz[i - 1] + t * (resp.f_hz[i] - resp.f_hz[i - 1]);
            gx.push(Crossing {
                f_hz: f,
                margin: wrap(v.arg().to_degrees() + 180.0),
            });
        }
        if a.im * b.im < 0.0 || (b.im == 0.0 && b.re < 0.0) {
            let t = if b.im == 0.0 {
                1.0
            } else {
                a.im / (a.im - b.im)
            };
            let v = a + (b - a) * t;
            if v.re < 0.0 {
                let f = resp.f_hz[i - 1] + t * (resp.f_hz[i] - resp.f_hz[i - 1]);
                px.push(Crossing {
                    f_hz: f,
                    margin: -20.0 * (-v.re).log10(),
                });
            }
        }
    }
    let pm = gx
        .iter()
        .map(|c| c.margin)
        .min_by(|a, b| a.abs().total_cmp(&b.abs()));
    let gm = px
        .iter()
        .map(|c| c.margin)
        .min_by(|a, b| a.abs().total_cmp(&b.abs()));
    let b = resp.bounds;
    let meets = pm.is_none_or(|p| p.abs() >= b.pm_deg)
        && gm.is_none_or(|g| g.abs() >= b.gm_db)
        && b.ms.is_none_or(|m| ms <= m)
        && poles.is_none_or(|p| p < 1.0);
    Figures {
        response: resp.name.clone(),
        bandwidth_hz: bw,
        gain_crossovers: gx,
        phase_crossovers: px,
        pm_deg: pm,
        gm_db: gm,
        ms,
        ms_f_hz: ms_f,
        mt,
        max_pole_abs: poles,
        meets_bounds: meets,
    }
}

/// How far the figures are from the bounds (0 when they hold): the sum of the squared
/// relative shortfalls.
pub fn shortfall(fg: &Figures, b: &Bounds) -> f64 {
    shortfall_of(fg.pm_deg, fg.gm_db, fg.ms, b)
}

fn shortfall_of(pm: Option<f64>, gm: Option<f64>, ms: f64, b: &Bounds) -> f64 {
    let mut s = 0.0;
    if let Some(p) = pm {
        s += ((b.pm_deg - p.abs()).max(0.0) / b.pm_deg.max(1.0)).powi(2);
    }
    if let Some(g) = gm {
        s += ((b.gm_db - g.abs()).max(0.0) / b.gm_db.max(1.0)).powi(2);
    }
    if let Some(m) = b.ms {
        s += ((ms - m).max(0.0) / (m - 1.0)).powi(2);
    }
    s
}

/// `|z|` as `sqrt(re^2 + im^2)`: the loop's values are far from overflow, and `hypot`
/// was a third of a design's instructions.
#[inline]
fn abs(z: Complex64) -> f64 {
    z.norm_sqr().sqrt()
}

/// What the optimiser needs of [`figures_of`] and [`shortfall`], in one pass without
/// allocation: `(bandwidth, shortfall)`, the bandwidth `None` when `|r -> y|` never
/// falls below -3 dB on the grid. The same crossings, interpolations and margins as
/// [`figures_of`] (a test checks them against it).
pub fn objective_of(resp: &Response, law: &FastLaw) -> (Option<f64>, f64) {
    objective_with(resp, |i| law.eval(resp.z[i]))
}

/// [`objective_of`] with the law's `(Cr, Cy)` at the response's `i`-th point given by
/// `law_at` (the optimiser evaluates the law once per frequency its responses share).
#[inline]
pub fn objective_with(
    resp: &Response,
    law_at: impl Fn(usize) -> (Complex64, Complex64),
) -> (Option<f64>, f64) {
    let n = resp.f_hz.len();
    let mut bw = None;
    let mut ms = 0.0f64;
    let mut prev_try = f64::NAN;
    let (mut pm, mut gm): (Option<f64>, Option<f64>) = (None, None);
    let mut prev: Option<(Complex64, f64)> = None;
    for i in 0..n {
        let (cr, cy) = law_at(i);
        let li = cy * resp.hp[i];
        let d = abs(1.0 + li);
        let sm = 1.0 / d;
        if sm > ms || !sm.is_finite() {
            ms = sm;
        }
        let tr = abs(cr * resp.hp[i]) / d;
        if bw.is_none() && tr < std::f64::consts::FRAC_1_SQRT_2 {
            bw = Some(if i == 0 || !prev_try.is_finite() {
                resp.f_hz[0]
            } else {
                let (a, b) = (prev_try, tr);
                let t = (a - std::f64::consts::FRAC_1_SQRT_2) / (a - b);
                (resp.f_hz[i - 1].ln() + t * (resp.f_hz[i].ln() - resp.f_hz[i - 1].ln())).exp()
            });
        }
        prev_try = tr;
        let mb = abs(li);
        if let Some((a, ma)) = prev {
            let b = li;
            if (ma - 1.0) * (mb - 1.0) < 0.0 {
                let t = (1.0 - ma) / (mb - ma);
                let v = a + (b - a) * t;
                let m = wrap(v.arg().to_degrees() + 180.0);
                if pm.is_none_or(|p| m.abs() < p.abs()) {
                    pm = Some(m);
                }
            }
            if a.im * b.im < 0.0 || (b.im == 0.0 && b.re < 0.0) {
                let t = if b.im == 0.0 {
                    1.0
                } else {
                    a.im / (a.im - b.im)
                };
                let v = a + (b - a) * t;
                if v.re < 0.0 {
                    let m = -20.0 * (-v.re).log10();
                    if gm.is_none_or(|g| m.abs() < g.abs()) {
                        gm = Some(m);
                    }
                }
            }
        }
        prev = Some((li, mb));
    }
    (bw, shortfall_of(pm, gm, ms, &resp.bounds))
}

/// The largest closed-loop `|z|` of the discrete law `k` on the discrete plant `hp`
/// (input the command, output the measurement, no feed-through: [`zoh_plant`]'s form).
///
/// [`zoh_plant`]: crate::sampled::margins::zoh_plant
pub fn closed_loop_max_abs(hp: &Ss, k: &StateSpace2) -> Result<f64> {
    Ok(plant::linalg::eigenvalues(&closed_loop_matrix(hp, k))?
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max))
}

/// [`closed_loop_max_abs`] by the optimiser's QR iteration without Schur vectors
/// ([`super::spectral::spectral_radius`]).
pub fn closed_loop_radius(hp: &Ss, k: &StateSpace2) -> Result<f64> {
    super::spectral::spectral_radius(&closed_loop_matrix(hp, k))
}

/// Whether every closed-loop pole has `|z| < rho` ([`super::spectral::inside`]: the
/// characteristic polynomial's Schur-Cohn test away from the circle, the QR iteration
/// near it).
pub fn closed_loop_inside(hp: &Ss, k: &StateSpace2, rho: f64) -> Result<bool> {
    super::spectral::inside(&closed_loop_matrix(hp, k), rho)
}

/// The closed loop's state matrix, plant states first.
fn closed_loop_matrix(hp: &Ss, k: &StateSpace2) -> DMatrix<f64> {
    let (np, nc) = (hp.order(), k.order());
    let mut a = DMatrix::<f64>::zeros(np + nc, np + nc);
    // u = c xc + d_y (Cp x + Dp u) -> u = (c xc + d_y Cp x) / (1 - d_y Dp).
    let den = 1.0 - k.d_y * hp.d;
    let cu_p = &hp.c * (k.d_y / den);
    let cu_c = &k.c / den;
    a.view_mut((0, 0), (np, np))
        .copy_from(&(&hp.a + &hp.b * cu_p.transpose()));
    a.view_mut((0, np), (np, nc))
        .copy_from(&(&hp.b * cu_c.transpose()));
    // xc+ = Ac xc + b_y (Cp x + Dp u).
    let cy_p = &hp.c + &cu_p * hp.d;
    a.view_mut((np, 0), (nc, np))
        .copy_from(&(&k.b_y * cy_p.transpose()));
    a.view_mut((np, np), (nc, nc))
        .copy_from(&(&k.a + &k.b_y * (&cu_c * hp.d).transpose()));
    a
}

/// The figures of controller `c` on `resp`, with the closed-loop poles on a model.
pub fn figures(resp: &Response, c: &Controller) -> Result<Figures> {
    let law = FastLaw::new(c, resp.ts_s)?;
    let poles = match &resp.model {
        Some(m) => Some(closed_loop_max_abs(m, &c.realise(resp.ts_s)?)?),
        None => None,
    };
    Ok(figures_of(resp, &law, poles))
}
