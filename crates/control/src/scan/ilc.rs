//! Iterative learning control over the periods of a scan.
//!
//! The feedforward of the next period is learnt from the error of the last,
//!
//! ```text
//! u_{k+1} = Q (u_k + L e_k)
//! ```
//!
//! with `L = alpha / T_ff` (the process sensitivity of [`super::model`], from the model
//! or from a measured FRF of `H P`) and `Q` a zero-phase low-pass,
//! `Q(f) = 1 / (1 + (f / f_c)^(2 order))` (the magnitude of a Butterworth filter run
//! forwards and backwards). Both act on one period in the frequency domain, so they are
//! non-causal at no cost: the period is known in advance. In the periodic steady state
//! the error evolves as `e_{k+1} = Q (1 - L T) e_k + (1 - Q) (...)`, and the learning
//! converges monotonically (in the l2 norm of a period) when
//!
//! ```text
//! |Q (1 - L T)| < 1   at every frequency of the period's DFT
//! ```
//!
//! (Bristow, Tharayil and Alleyne 2006, "A survey of iterative learning control",
//! IEEE Control Systems 26(3), the robust monotone-convergence condition). The check is
//! made with the plant off by a stated band, `T` computed with `H P (1 + delta)
//! e^{j theta}` for `|delta| <= gain_band` and `|theta| <= phase_band`, and its worst
//! value is reported before the learning runs. An integrating controller makes `T = 0`
//! at DC: a constant feedforward does nothing there in steady state, so DC is not
//! learnt and is left out of the check (said in the result).

use num_complex::Complex64;
use plant::Frf;
use serde::{Deserialize, Serialize};

use super::model::LoopModel;
use super::spectrum::{Spectrum, bin_hz};
use crate::error::{ControlError, Result};

/// Settings of the learning law and of its convergence check.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IlcOptions {
    /// Learning gain `alpha` of `L = alpha / T_ff`, in (0, 2).
    pub learning_gain: f64,
    /// Cut-off of the zero-phase low-pass `Q` (Hz).
    pub q_cutoff_hz: f64,
    /// Order of `Q` (`|Q| = 1 / (1 + (f/f_c)^(2 order))`).
    pub q_order: u32,
    /// Relative gain uncertainty of the plant in the check (0.2: -20 % .. +20 %).
    pub gain_band: f64,
    /// Phase uncertainty of the plant in the check (degrees).
    pub phase_band_deg: f64,
}

impl Default for IlcOptions {
    fn default() -> IlcOptions {
        IlcOptions {
            learning_gain: 0.5,
            q_cutoff_hz: 1000.0,
            q_order: 2,
            gain_band: 0.2,
            phase_band_deg: 20.0,
        }
    }
}

impl IlcOptions {
    /// Check the settings.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, reason: String| {
            Err(ControlError::InvalidParameter { name, reason })
        };
        if !(self.learning_gain > 0.0 && self.learning_gain < 10.0) {
            return bad(
                "learning gain",
                format!("{} must be in (0, 10)", self.learning_gain),
            );
        }
        if !(1..=8).contains(&self.q_order) {
            return bad("Q order", format!("{} must be in 1..=8", self.q_order));
        }
        check_q_and_band(self.q_cutoff_hz, self.gain_band, self.phase_band_deg)
    }
}

/// The checks ILC and repetitive control share: the Q filter's cut-off and the
/// uncertainty band (gain fraction, phase in degrees) their convergence checks cover.
pub(super) fn check_q_and_band(
    q_cutoff_hz: f64,
    gain_band: f64,
    phase_band_deg: f64,
) -> Result<()> {
    let bad =
        |name: &'static str, reason: String| Err(ControlError::InvalidParameter { name, reason });
    if !(q_cutoff_hz > 0.0 && q_cutoff_hz.is_finite()) {
        return bad("Q cut-off", format!("{q_cutoff_hz} Hz must be positive"));
    }
    if !(0.0..1.0).contains(&gain_band) {
        return bad(
            "gain band",
            format!("{gain_band} must be in [0, 1) (a fraction)"),
        );
    }
    if !(0.0..180.0).contains(&phase_band_deg) {
        return bad(
            "phase band",
            format!("{phase_band_deg} deg must be in [0, 180)"),
        );
    }
    Ok(())
}

/// Where `L` comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum LearningSource {
    /// The model's `H P_d`.
    Model,
    /// A measured FRF of `H P` (as `identify --frf-out` writes it): interpolated in log
    /// magnitude and unwrapped phase; no learning above its highest frequency.
    Frf(Frf),
}

/// The robust monotone-convergence check, made before the learning runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConvergenceCheck {
    /// Worst `|Q (1 - L T)|` over the frequencies and the uncertainty band.
    pub worst: f64,
    /// The frequency of the worst value (Hz).
    pub worst_f_hz: f64,
    /// Worst value with the nominal plant (no uncertainty).
    pub nominal_worst: f64,
    /// The gain band checked (fraction).
    pub gain_band: f64,
    /// The phase band checked (degrees).
    pub phase_band_deg: f64,
    /// Number of frequencies checked (the DFT bins of a period up to Nyquist).
    pub frequencies: usize,
    /// DC left out: the controller integrates, `T(1) = 0`.
    pub dc_excluded: bool,
    /// With a measured FRF: its highest frequency, above which nothing is learnt (Hz).
    pub learnt_up_to_hz: Option<f64>,
    /// Whether `worst < 1`.
    pub holds: bool,
}

/// The learning filters on the DFT bins of one period, and their check.
#[derive(Debug, Clone)]
pub struct IlcDesign {
    /// Samples per period.
    pub n: usize,
    /// `L` on every bin.
    pub l: Vec<Complex64>,
    /// `Q` on every bin.
    pub q: Vec<f64>,
    /// The check.
    pub check: ConvergenceCheck,
    /// `(f_hz, nominal, worst)` of `|Q (1 - L T)|` on the bins up to Nyquist (to draw).
    pub curve: Vec<(f64, f64, f64)>,
}

/// The response of `H P` at `f_hz` from the source, `None` where it is not known.
pub(super) fn hp_of(model: &LoopModel, src: &LearningSource, f_hz: f64) -> Option<Complex64> {
    match src {
        LearningSource::Model => Some(model.hp_at(f_hz)),
        LearningSource::Frf(frf) => interpolate(frf, f_hz),
    }
}

/// Log-magnitude and unwrapped-phase interpolation of an FRF; below its first
/// frequency its first value, above its last none.
fn interpolate(frf: &Frf, f: f64) -> Option<Complex64> {
    let fs = &frf.f_hz;
    let last = *fs.last()?;
    if f > last * (1.0 + 1e-12) {
        return None;
    }
    if f <= fs[0] {
        return Some(frf.h[0]);
    }
    let i = fs.partition_point(|&x| x < f).clamp(1, fs.len() - 1);
    let (a, b) = (frf.h[i - 1], frf.h[i]);
    let w = (f - fs[i - 1]) / (fs[i] - fs[i - 1]);
    let (la, lb) = (a.norm().ln(), b.norm().ln());
    let pa = a.arg();
    let mut pb = b.arg();
    while pb - pa > std::f64::consts::PI {
        pb -= 2.0 * std::f64::consts::PI;
    }
    while pb - pa < -std::f64::consts::PI {
        pb += 2.0 * std::f64::consts::PI;
    }
    Some(Complex64::from_polar(
        (la + w * (lb - la)).exp(),
        pa + w * (pb - pa),
    ))
}

/// The points of the uncertainty band: 9 gains by 9 phases, corners included.
fn band(opts: &IlcOptions) -> Vec<Complex64> {
    let m = 9;
    let mut v = Vec::with_capacity(m * m);
    for i in 0..m {
        let d = -opts.gain_band + 2.0 * opts.gain_band * i as f64 / (m - 1) as f64;
        for j in 0..m {
            let th = (-opts.phase_band_deg + 2.0 * opts.phase_band_deg * j as f64 / (m - 1) as f64)
                .to_radians();
            v.push(Complex64::from_polar(1.0 + d, th));
        }
    }
    v
}

/// Design `L` and `Q` on the bins of a period of `n` samples and check the convergence.
pub fn design(
    model: &LoopModel,
    src: &LearningSource,
    n: usize,
    opts: &IlcOptions,
) -> Result<IlcDesign> {
    opts.validate()?;
    if n < 4 {
        return Err(ControlError::BadSignal(format!(
            "a period of {n} samples is too short to learn on"
        )));
    }
    let pts = band(opts);
    let half = n / 2;
    let (mut l_half, mut q_half) = (Vec::with_capacity(half + 1), Vec::with_capacity(half + 1));
    let mut curve = Vec::with_capacity(half + 1);
    let (mut worst, mut worst_f, mut nominal_worst) = (0.0f64, 0.0, 0.0f64);
    let mut dc_excluded = false;
    for k in 0..=half {
        let f = bin_hz(k, n, model.ts_s);
        let c = model.c_at(f);
        let hp = hp_of(model, src, f);
        let t = hp.map(|hp| LoopModel::t_ff(hp, c));
        let (l, q) = match t {
            Some(t) if t.norm() > 0.0 && t.is_finite() => (
                opts.learning_gain / t,
                1.0 / (1.0 + (f / opts.q_cutoff_hz).powi(2 * opts.q_order as i32)),
            ),
            _ => {
                if k == 0 {
                    dc_excluded = true;
                }
                (Complex64::new(0.0, 0.0), 0.0)
            }
        };
        l_half.push(l);
        q_half.push(q);
        let (mut nom, mut wc) = (0.0, 0.0);
        if let (Some(hp), true) = (hp, q > 0.0) {
            nom = q * (1.0 - l * LoopModel::t_ff(hp, c)).norm();
            wc = pts
                .iter()
                .map(|p| q * (1.0 - l * LoopModel::t_ff(hp * p, c)).norm())
                .fold(nom, f64::max);
        }
        if !(k == 0 && dc_excluded) {
            if wc > worst {
                worst = wc;
                worst_f = f;
            }
            nominal_worst = nominal_worst.max(nom);
        }
        curve.push((f, nom, wc));
    }
    let mut l = vec![Complex64::new(0.0, 0.0); n];
    let mut q = vec![0.0; n];
    for k in 0..n {
        let (i, conj) = if k <= half { (k, false) } else { (n - k, true) };
        l[k] = if conj { l_half[i].conj() } else { l_half[i] };
        q[k] = q_half[i];
    }
    let learnt_up_to_hz = match src {
        LearningSource::Frf(f) => f.f_hz.last().copied(),
        LearningSource::Model => None,
    };
    Ok(IlcDesign {
        n,
        l,
        q,
        check: ConvergenceCheck {
            worst,
            worst_f_hz: worst_f,
            nominal_worst,
            gain_band: opts.gain_band,
            phase_band_deg: opts.phase_band_deg,
            frequencies: half + 1 - usize::from(dc_excluded),
            dc_excluded,
            learnt_up_to_hz,
            holds: worst < 1.0,
        },
        curve,
    })
}

/// The learning step `u <- Q (u + L e)` on one period, in place (two DFTs of `n`; a
/// [`Learner`] keeps `u`'s spectrum and needs two of `n / 2`).
pub fn update(d: &IlcDesign, sp: &mut Spectrum, u: &mut [f64], e: &[f64]) {
    sp.map_pair(u, e, |k, fu, fe| d.q[k] * (fu + d.l[k] * fe));
}

/// The learning law with its state, `u_{k+1} = Q (u_k + L e_k)` from `u_0 = 0`: the
/// spectrum of `u` is kept from one iteration to the next (it is what the law maps), so
/// an iteration is one real DFT of the error and one real inverse, each of `n / 2`
/// complex points ([`super::spectrum::RealDft`]), and a map over the `n / 2 + 1`
/// non-negative bins. An odd period goes through [`update`].
pub struct Learner<'d> {
    d: &'d IlcDesign,
    sp: Spectrum,
    /// Bins `0 ..= n / 2` of `u` (even `n`).
    u_half: Vec<Complex64>,
    e_half: Vec<Complex64>,
    u: Vec<f64>,
}

impl<'d> Learner<'d> {
    /// The law of the design `d`, from `u = 0`.
    pub fn new(d: &'d IlcDesign) -> Learner<'d> {
        let n = d.n;
        let half = if n % 2 == 0 { n / 2 + 1 } else { 0 };
        Learner {
            d,
            sp: Spectrum::new(n),
            u_half: vec![Complex64::new(0.0, 0.0); half],
            e_half: vec![Complex64::new(0.0, 0.0); half],
            u: vec![0.0; n],
        }
    }

    /// The learnt signal `u` (one period).
    pub fn output(&self) -> &[f64] {
        &self.u
    }

    /// One step of the law with the error `e` of the last period.
    pub fn learn(&mut self, e: &[f64]) -> Result<()> {
        let n = self.d.n;
        if e.len() != n {
            return Err(ControlError::BadSignal(format!(
                "the error has {} samples, the learning filters are for {n}",
                e.len()
            )));
        }
        let d = self.d;
        let Some(rd) = self.sp.real() else {
            update(d, &mut self.sp, &mut self.u, e);
            return Ok(());
        };
        rd.forward(e, &mut self.e_half);
        let m = n / 2;
        for (k, (fu, fe)) in self.u_half.iter_mut().zip(&self.e_half).enumerate() {
            *fu = d.q[k] * (*fu + d.l[k] * fe);
        }
        // A real signal's DC and Nyquist bins are real (the inverse drops the rest).
        self.u_half[0].im = 0.0;
        self.u_half[m].im = 0.0;
        rd.inverse(&self.u_half, &mut self.u);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A design on a period of `n` with `L` and `Q` of a plausible shape (a lag and a
    /// low-pass), Hermitian as `design` makes them, and a complex `L` at Nyquist.
    fn toy(n: usize) -> IlcDesign {
        let mut l = vec![Complex64::new(0.0, 0.0); n];
        let mut q = vec![0.0; n];
        for k in 0..=n / 2 {
            let f = k as f64 / n as f64;
            let lk = Complex64::from_polar(0.5 + f, 3.0 * f);
            let qk = 1.0 / (1.0 + (f / 0.2).powi(4));
            l[k] = lk;
            q[k] = qk;
            l[(n - k) % n] = lk.conj();
            q[(n - k) % n] = qk;
        }
        l[0] = Complex64::new(0.0, 0.0);
        IlcDesign {
            n,
            l,
            q,
            check: ConvergenceCheck {
                worst: 0.5,
                worst_f_hz: 0.0,
                nominal_worst: 0.5,
                gain_band: 0.0,
                phase_band_deg: 0.0,
                frequencies: n / 2,
                dc_excluded: true,
                learnt_up_to_hz: None,
                holds: true,
            },
            curve: Vec::new(),
        }
    }

    #[test]
    fn learner_keeps_to_the_stateless_update() {
        // Even periods go through the half-size real DFTs with the spectrum kept, odd
        // ones through `update`: both are `u <- Q (u + L e)`, to rounding.
        for n in [4usize, 7, 12, 1000, 1001, 4096] {
            let d = toy(n);
            let mut learner = Learner::new(&d);
            let mut sp = Spectrum::new(n);
            let mut u = vec![0.0; n];
            for it in 0..6 {
                let e: Vec<f64> = (0..n)
                    .map(|i| ((i + 7 * it) as f64 * 0.05).sin() * 0.9f64.powi(it as i32))
                    .collect();
                learner.learn(&e).unwrap();
                update(&d, &mut sp, &mut u, &e);
                let scale = u.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                for (i, (a, b)) in learner.output().iter().zip(&u).enumerate() {
                    let diff = (a - b).abs();
                    assert!(diff <= 1e-13 * scale, "n {n} it {it} i {i}: {diff}");
                }
            }
            assert!(learner.learn(&[0.0; 3]).is_err());
        }
    }
}
