//! The amplifier's voltage noise: one model, drawn by the sampled loop and budgeted.
//!
//! The model (docs/noise.md, "The amplifier's noise"): a continuous-time white voltage
//! noise `v(t)` of one-sided density `a` (V/sqrt(Hz), the plant file's
//! `[noise] amplifier_v_per_rthz`), in the volts of the loop's plant input (the
//! amplifier's output scale, where the DAC's quantisation is expressed too), added to the
//! held command where it enters the amplifier: it reaches the stage through the whole
//! continuous plant `P(s)` (amplifier dynamics and actuator), so the amplifier's own
//! bandwidth shapes it. Its two-sided autocorrelation is `(a^2 / 2) delta(t)`. The
//! plant is linear, so the position is `P (u + v) = P u + P v`: the noise's share `P v`
//! is a stationary Gaussian process of its own, added to the plant's output.
//!
//! Sampled at period `h`, that share is exactly `x+ = Ad x + w`, `y = c x` with
//! `Ad = e^{A h}` and `w` white of covariance
//! `Qd = (a^2 / 2) int_0^h e^{A s} b b^T e^{A^T s} ds` (Van Loan's method), started in
//! its stationary distribution (`Sigma = Ad Sigma Ad^T + Qd`: the amplifier was on
//! before the run). [`AmplifierDraw`] draws it so (`n` normals a sample, from its own
//! seeded stream), on the loop's output grid. The budget takes the same process at the
//! controller period as a shaped source on the stage path (it adds to the sampled
//! position, then the loop acts on it through `S`): its spectral factor, the
//! innovations form of the steady Kalman predictor ([`sampled_position_noise`]), a
//! monic `C/D` with one white innovation, whose second-order statistics are the
//! process's. The two realisations are independent computations of one model; the
//! tests hold them together.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use num_complex::Complex64;
use plant::signal::{Iir, Rng};
use plant::{Ss, Zpk};

use super::{LoopConfig, SensorNoise};
use crate::error::{ControlError, Result};

/// The largest level accepted (V/sqrt(Hz)): 10 mV/sqrt(Hz) is about 1 V RMS over a
/// 10 kHz amplifier, far beyond a positioning amplifier (a larger figure is a unit
/// mistake).
pub const MAX_V_PER_RTHZ: f64 = 1e-2;

/// The seed of the amplifier's stream is the loop's seed xor this ("amplifie"), so
/// that its draws leave every other stream as it was.
const STREAM: u64 = 0x616D_706C_6966_6965;

fn bad(reason: String) -> ControlError {
    ControlError::InvalidParameter {
        name: "amplifier_v_per_rthz",
        reason,
    }
}

/// Check a level: finite, `0 <= a <= MAX_V_PER_RTHZ`.
pub fn check_level(v_per_rthz: f64) -> Result<()> {
    if !(v_per_rthz.is_finite() && (0.0..=MAX_V_PER_RTHZ).contains(&v_per_rthz)) {
        return Err(bad(format!(
            "expected 0 .. {MAX_V_PER_RTHZ} V/sqrt(Hz) (one-sided, at the amplifier's output), found {v_per_rthz}"
        )));
    }
    Ok(())
}

/// Check that the amplifier noise can go through `plant`: continuous, strictly proper,
/// stable (as [`sampled_position_noise`] needs).
pub fn check_plant(plant: &Ss) -> Result<()> {
    realisation(plant).map(|_| ())
}

/// The plant the noise goes through, in a well-conditioned realisation (real modal
/// form, or the zero-pole form when poles repeat). Refused unless it is continuous,
/// strictly proper (white noise through a direct term has no finite variance) and
/// stable (the open plant's share of the noise must be stationary).
fn realisation(plant: &Ss) -> Result<Ss> {
    if !plant.timebase.is_continuous() {
        return Err(bad("the amplifier noise needs a continuous plant".into()));
    }
    if plant.d != 0.0 {
        return Err(bad(
            "the plant has a direct term: white voltage noise through it has no finite variance"
                .into(),
        ));
    }
    let z: Zpk = plant
        .to_zpk()
        .map_err(|e| ControlError::BadModel(e.to_string()))?;
    if let Some(p) = z.poles.iter().find(|p| !(p.re < 0.0)) {
        return Err(bad(format!(
            "the plant has a pole at {p:.4} rad/s, not in the left half plane: its share of the noise is not stationary"
        )));
    }
    let modal = Ss::parallel_form(&z).or_else(|_| Ss::from_zpk(&z));
    Ok(match modal {
        Ok(m) if m.d == 0.0 => m,
        _ => plant.clone(),
    })
}

/// The plant's share of a unit-level noise (1 V/sqrt(Hz)) sampled at `h`: `Ad`, `Qd`,
/// the output row and the stationary covariance, in the realisation's coordinates.
#[derive(Debug, Clone)]
pub(crate) struct Sampled {
    pub(crate) ad: DMatrix<f64>,
    pub(crate) qd: DMatrix<f64>,
    pub(crate) c: DVector<f64>,
    pub(crate) sigma: DMatrix<f64>,
}

impl Sampled {
    /// Van Loan: `exp([[-A, b b^T / 2], [0, A^T]] h) = [[., F12], [0, F22]]`,
    /// `Ad = F22^T`, `Qd = Ad F12`; `Sigma` by Smith's doubling.
    pub(crate) fn new(plant: &Ss, h: f64) -> Result<Sampled> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(bad(format!("sample period {h} s")));
        }
        let ss = realisation(plant)?;
        let n = ss.order();
        let mut m = DMatrix::<f64>::zeros(2 * n, 2 * n);
        m.view_mut((0, 0), (n, n)).copy_from(&(-&ss.a * h));
        m.view_mut((0, n), (n, n))
            .copy_from(&(&ss.b * ss.b.transpose() * (0.5 * h)));
        m.view_mut((n, n), (n, n))
            .copy_from(&(ss.a.transpose() * h));
        let e = plant::linalg::expm(&m);
        let ad = e.view((n, n), (n, n)).transpose();
        let qd = &ad * e.view((0, n), (n, n));
        let qd = (&qd + qd.transpose()) * 0.5;
        let sigma = stationary(&ad, &qd)?;
        if !ad
            .iter()
            .chain(qd.iter())
            .chain(sigma.iter())
            .all(|x| x.is_finite())
        {
            return Err(ControlError::BadModel(
                "the amplifier noise's discretisation is not finite".into(),
            ));
        }
        Ok(Sampled {
            ad,
            qd,
            c: ss.c.clone(),
            sigma,
        })
    }

    /// Variance of the sampled share at unit level (um^2 per (V/sqrt(Hz))^2).
    pub(crate) fn variance(&self) -> f64 {
        (self.c.transpose() * &self.sigma * &self.c)[(0, 0)]
    }
}

/// `Sigma = A Sigma A^T + Q` by Smith's doubling (`A` stable).
fn stationary(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let mut x = q.clone();
    let mut ak = a.clone();
    for _ in 0..64 {
        x = &x + &ak * &x * ak.transpose();
        ak = &ak * &ak;
        if ak.amax() < 1e-18 {
            return Ok((&x + x.transpose()) * 0.5);
        }
    }
    Err(ControlError::BadModel(
        "the amplifier noise's stationary covariance did not converge (a pole too close to the unit circle at this period)".into(),
    ))
}

/// A factor `L` of a symmetric positive semidefinite `Q` (`L L^T = Q`), from its
/// eigenvectors (the tiny negative eigenvalues of rounding set to zero), row-major.
fn factor(q: &DMatrix<f64>) -> Vec<f64> {
    let n = q.nrows();
    let e = SymmetricEigen::new(q.clone());
    let mut l = vec![0.0; n * n];
    for j in 0..n {
        let s = e.eigenvalues[j].max(0.0).sqrt();
        for i in 0..n {
            l[i * n + j] = e.eigenvectors[(i, j)] * s;
        }
    }
    l
}

/// The amplifier noise's share of the position as the loop draws it, sample by sample
/// at the loop's output period (actuator frame, um).
#[derive(Debug, Clone)]
pub(crate) struct AmplifierDraw {
    n: usize,
    /// `Ad`, row-major.
    ad: Vec<f64>,
    /// A factor of `Qd` at the level, row-major.
    l: Vec<f64>,
    c: Vec<f64>,
    x: Vec<f64>,
    tmp: Vec<f64>,
    xi: Vec<f64>,
    rng: Rng,
}

impl AmplifierDraw {
    /// The draw of `cfg`'s amplifier noise at the output period `h`, started in its
    /// stationary distribution; `None` without one (or at level zero).
    pub(crate) fn of(cfg: &LoopConfig, h: f64) -> Result<Option<AmplifierDraw>> {
        let Some(a) = cfg.amplifier_v_per_rthz else {
            return Ok(None);
        };
        check_level(a)?;
        if a == 0.0 {
            return Ok(None);
        }
        let s = Sampled::new(&cfg.plant, h)?;
        let n = s.c.len();
        let scale = |v: Vec<f64>| v.into_iter().map(|x| x * a).collect::<Vec<_>>();
        let l = scale(factor(&s.qd));
        let l0 = scale(factor(&s.sigma));
        let mut rng = Rng::new(cfg.seed ^ STREAM);
        let xi: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let x = (0..n)
            .map(|i| (0..n).map(|j| l0[i * n + j] * xi[j]).sum())
            .collect();
        Ok(Some(AmplifierDraw {
            n,
            ad: s.ad.transpose().iter().copied().collect(),
            l,
            c: s.c.iter().copied().collect(),
            x,
            tmp: vec![0.0; n],
            xi,
            rng,
        }))
    }

    /// The share at this sample (um, actuator frame), then one step on.
    #[inline]
    pub(crate) fn next(&mut self) -> f64 {
        let n = self.n;
        let y = self.c.iter().zip(&self.x).map(|(c, x)| c * x).sum();
        for v in self.xi.iter_mut() {
            *v = self.rng.normal();
        }
        for (i, t) in self.tmp.iter_mut().enumerate() {
            let (ad, l) = (&self.ad[i * n..(i + 1) * n], &self.l[i * n..(i + 1) * n]);
            *t = ad.iter().zip(&self.x).map(|(a, x)| a * x).sum::<f64>()
                + l.iter().zip(&self.xi).map(|(l, w)| l * w).sum::<f64>();
        }
        std::mem::swap(&mut self.x, &mut self.tmp);
        y
    }
}

/// `y` plus the next draw of `amp`, or `y` itself (the same bits) without one.
#[inline]
pub(crate) fn add(amp: &mut Option<AmplifierDraw>, y: f64) -> f64 {
    match amp {
        Some(g) => y + g.next(),
        None => y,
    }
}

/// The amplifier noise's share of the sampled position at period `ts_s`, in the sensor's
/// frame (`H P v`), as white noise of standard deviation `sd_um` shaped by a monic
/// `C(q^-1) / D(q^-1)`: the spectral factor of the sampled process, from the
/// innovations form of its steady Kalman predictor (`D` from the poles `e^{p T}`, `C`
/// from the eigenvalues of `Ad - K c`, `sd^2` the innovation variance). Refused when the
/// polynomial form does not hold the process's variance (to 1e-6).
pub fn sampled_position_noise(
    plant: &Ss,
    sensor_gain: f64,
    v_per_rthz: f64,
    ts_s: f64,
) -> Result<SensorNoise> {
    check_level(v_per_rthz)?;
    let s = Sampled::new(plant, ts_s)?;
    let (ad, c) = (&s.ad, &s.c);
    // The Riccati recursion of the one-step predictor, from the stationary covariance:
    // P+ = Ad P Ad^T + Qd - g g^T / (c^T P c), g = Ad P c; it decreases to its limit.
    let mut p = s.sigma.clone();
    let mut re = (c.transpose() * &p * c)[(0, 0)];
    let mut converged = false;
    for _ in 0..2_000_000 {
        let g = ad * &p * c;
        let next = ad * &p * ad.transpose() + &s.qd - &g * g.transpose() / re;
        p = (&next + next.transpose()) * 0.5;
        let r = (c.transpose() * &p * c)[(0, 0)];
        let done = (re - r).abs() <= 1e-15 * r;
        re = r;
        if done {
            converged = true;
            break;
        }
    }
    if !converged || !(re > 0.0) {
        return Err(ControlError::BadModel(
            "the amplifier noise's spectral factor (Kalman predictor) did not converge".into(),
        ));
    }
    let k = ad * &p * c / re;
    let zeros = (ad - &k * c.transpose()).complex_eigenvalues();
    // The poles from `Ad` itself (block-diagonal in the modal realisation).
    let poles = ad.complex_eigenvalues();
    let cq = expand(zeros.iter().copied());
    let dq = expand(poles.iter().copied());
    let sd = sensor_gain.abs() * v_per_rthz * re.sqrt();
    // The filter's variance, sd^2 sum h_k^2, against the process's.
    let want = (sensor_gain * v_per_rthz).powi(2) * s.variance();
    let got = sd * sd * impulse_energy(&cq, &dq)?;
    if !((got / want - 1.0).abs() < 1e-6) {
        return Err(ControlError::BadModel(format!(
            "the amplifier noise's C/D at {:.0} Hz holds {got:.6e} um^2 of the process's {want:.6e} (the polynomial form is ill-conditioned here)",
            1.0 / ts_s
        )));
    }
    Ok(SensorNoise {
        sd_um: sd,
        c: cq,
        d: dq,
    })
}

/// `prod (1 - r q^-1)` as real coefficients of `q^0, q^-1, ...` (the roots come in
/// conjugate pairs).
fn expand(roots: impl Iterator<Item = Complex64>) -> Vec<f64> {
    let mut c = vec![Complex64::new(1.0, 0.0)];
    for r in roots {
        c.push(Complex64::new(0.0, 0.0));
        for i in (1..c.len()).rev() {
            let prev = c[i - 1];
            c[i] -= r * prev;
        }
    }
    c.iter().map(|x| x.re).collect()
}

/// `sum h_k^2` of the impulse response of `c / d` (stable), to 1e-15.
fn impulse_energy(c: &[f64], d: &[f64]) -> Result<f64> {
    let mut f = Iir::new(c, d);
    let (mut sum, mut tail) = (0.0, 0.0);
    for k in 0..50_000_000usize {
        let h = f.step(if k == 0 { 1.0 } else { 0.0 });
        let h2 = h * h;
        sum += h2;
        tail = if k % 1000 == 0 { h2 } else { tail.max(h2) };
        if k % 1000 == 999 && tail * 1000.0 <= 1e-16 * sum {
            return Ok(sum);
        }
    }
    Err(ControlError::BadModel(
        "the amplifier noise's C/D decays too slowly at this period".into(),
    ))
}

#[cfg(test)]
#[path = "amplifier_tests.rs"]
mod tests;
