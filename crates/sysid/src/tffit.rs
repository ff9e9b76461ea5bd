//! Continuous-time transfer function fitted to a frequency response.
//!
//! `G(s) = N(s) / D(s)` with `deg N = nz`, `deg D = np`, fitted in the scaled variable
//! `x = s / w0` (`w0` the highest fitted frequency, so `|x| <= 1` and the monomial basis
//! stays well conditioned even where the unscaled coefficients run to 1e17):
//!
//! 1. Sanathanan-Koerner iterations: minimise
//!    `sum_i w_i |N(x_i) - H_i D(x_i)|^2 / |D_prev(x_i)|^2` (linear least squares by QR)
//!    until the poles settle;
//! 2. Levenberg-Marquardt on the true output error `sum_i w_i |N/D(x_i) - H_i|^2`
//!    with the analytic Jacobian `dG/dn_j = x^j / D`, `dG/dd_j = -G x^j / D`.
//!
//! Weights: `w_i = gamma_i^2 / |H_i|^2` over bins whose coherence `gamma_i^2` reaches the
//! threshold (others get 0), so that resonances and anti-resonances count alike and
//! unreliable bins do not count. Poles in the right half plane are reflected after
//! each iteration when `stable` is set. A known pure delay can be removed first.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use plant::{Frf, Mode, Tf, Timebase, Zpk};

use crate::error::{Result, SysidError};
use crate::iddata::IoData;
use crate::lsq::QrAccumulator;
use crate::pem::FitStatus;
use crate::spectra::WelchOptions;

/// Options of the fit (plain data, `serde(default)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TfFitOptions {
    /// Number of poles.
    pub n_poles: usize,
    /// Number of finite zeros.
    pub n_zeros: usize,
    /// Lowest frequency fitted (Hz).
    pub f_min_hz: f64,
    /// Highest frequency fitted (Hz); `None` = the highest bin.
    pub f_max_hz: Option<f64>,
    /// Bins with coherence below this are left out (thesis: 0.6).
    pub coherence_threshold: f64,
    /// Pure delay (s) removed from the data before fitting and not part of the model.
    pub delay_s: f64,
    /// Sanathanan-Koerner iterations (at most).
    pub sk_iterations: usize,
    /// Levenberg-Marquardt iterations (at most).
    pub lm_iterations: usize,
    /// Reflect right-half-plane poles.
    pub stable: bool,
}

impl Default for TfFitOptions {
    fn default() -> Self {
        TfFitOptions {
            n_poles: 4,
            n_zeros: 3,
            f_min_hz: 0.0,
            f_max_hz: None,
            coherence_threshold: 0.6,
            delay_s: 0.0,
            sk_iterations: 30,
            lm_iterations: 50,
            stable: true,
        }
    }
}

/// A fitted continuous-time model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TfFit {
    /// Zero-pole-gain form (the accurate one).
    pub zpk: Zpk,
    /// Polynomial form (descending powers of s).
    pub tf: Tf,
    /// One mode per real pole or complex pair (upper half plane), with Hz and damping.
    pub modes: Vec<Mode>,
    /// Status of the Levenberg-Marquardt refinement.
    pub status: FitStatus,
    /// Accepted LM iterations.
    pub iterations: usize,
    /// Weighted cost after SK and after each accepted LM iteration.
    pub cost_history: Vec<f64>,
    /// Bins used.
    pub bins_used: usize,
    /// Weighted relative fit of the response, `100 (1 - |W (G - H)| / |W H|)`.
    pub fit_percent: f64,
}

/// Evaluate a polynomial given in ascending powers at `x`.
fn poly_asc(c: &[f64], x: Complex64) -> Complex64 {
    c.iter()
        .rev()
        .fold(Complex64::new(0.0, 0.0), |acc, &v| acc * x + v)
}

/// The bins a fit uses, in the scaled variable `x = j w / w0`.
struct Bins {
    /// `j w / w0` per bin.
    x: Vec<Complex64>,
    /// The response with the known delay removed.
    hs: Vec<Complex64>,
    /// Weights `gamma^2 / |H|^2`.
    ws: Vec<f64>,
    /// The frequency scale (rad/s): the highest fitted frequency.
    w0: f64,
}

/// The trusted bins of `frf` in the band, with their weights (stage 0).
fn fitted_bins(frf: &Frf, opts: &TfFitOptions) -> Result<Bins> {
    let (np, nz) = (opts.n_poles, opts.n_zeros);
    let fmax = opts.f_max_hz.unwrap_or(f64::INFINITY);
    let mut xs = Vec::new();
    let mut hs = Vec::new();
    let mut ws = Vec::new();
    for (k, (&f, &h)) in frf.f_hz.iter().zip(&frf.h).enumerate() {
        let g = frf.coherence.as_ref().map_or(1.0, |c| c[k]);
        if f <= 0.0
            || f < opts.f_min_hz
            || f > fmax
            || g < opts.coherence_threshold
            || h.norm() == 0.0
        {
            continue;
        }
        let w = 2.0 * std::f64::consts::PI * f;
        xs.push(w);
        hs.push(h * Complex64::from_polar(1.0, w * opts.delay_s));
        ws.push(g / h.norm_sqr());
    }
    let nparam = nz + 1 + np;
    if xs.len() * 2 < nparam + 1 {
        return Err(SysidError::TooShort {
            what: format!("a {np}-pole {nz}-zero fit (trusted bins in the band)"),
            needed: nparam.div_ceil(2) + 1,
            got: xs.len(),
        });
    }
    let w0 = xs.iter().fold(0.0f64, |a, &b| a.max(b));
    let x: Vec<Complex64> = xs.iter().map(|w| Complex64::new(0.0, w / w0)).collect();
    Ok(Bins { x, hs, ws, w0 })
}

/// Stage 1, Sanathanan-Koerner: the numerator and (monic, ascending) denominator.
fn sanathanan_koerner(bins: &Bins, opts: &TfFitOptions) -> Result<(Vec<f64>, Vec<f64>)> {
    let (np, nz) = (opts.n_poles, opts.n_zeros);
    let nparam = nz + 1 + np;
    let Bins { x, hs, ws, .. } = bins;
    let m = x.len();
    // Unknowns: n_0..n_nz, d_0..d_{np-1}; d_np = 1; the start is D = x^np.
    let mut den = vec![0.0; np + 1];
    den[np] = 1.0;
    let mut num = vec![0.0; nz + 1];
    // One row buffer `[row, rhs]` pushed straight into the QR (as `solve_dense` would
    // push the rows of the whole matrix: the same factor, without the matrix).
    let mut row = vec![0.0; 2 * (nparam + 1)];
    for _ in 0..opts.sk_iterations {
        let mut acc = QrAccumulator::new(nparam + 1);
        for i in 0..m {
            let dprev = poly_asc(&den, x[i]);
            let s = ws[i].sqrt() / dprev.norm().max(1e-300);
            let (row_re, row_im) = row.split_at_mut(nparam + 1);
            let mut xp = Complex64::new(1.0, 0.0);
            for j in 0..=np {
                if j <= nz {
                    row_re[j] = xp.re * s;
                    row_im[j] = xp.im * s;
                }
                if j < np {
                    let t = -hs[i] * xp * s;
                    row_re[nz + 1 + j] = t.re;
                    row_im[nz + 1 + j] = t.im;
                } else {
                    let t = hs[i] * xp * s;
                    row_re[nparam] = t.re;
                    row_im[nparam] = t.im;
                }
                xp *= x[i];
            }
            acc.push_row(row_re);
            acc.push_row(row_im);
        }
        let Some(theta) = acc.finish().solve_last().ok().map(|s| s.theta) else {
            return Err(SysidError::NotExciting {
                what: "the frequency-domain fit".into(),
                column: "too few distinct frequencies for the orders".into(),
            });
        };
        num.copy_from_slice(&theta[..=nz]);
        let mut new_den = theta[nz + 1..].to_vec();
        new_den.push(1.0);
        if opts.stable {
            new_den = stabilise(&new_den)?;
        }
        let change: f64 = new_den
            .iter()
            .zip(&den)
            .map(|(p, q)| (p - q).abs())
            .sum::<f64>()
            / new_den.iter().map(|v| v.abs()).sum::<f64>();
        den = new_den;
        if change < 1e-12 {
            break;
        }
    }
    // The SK numerator with a stabilised denominator: refit N alone (linear).
    num = refit_numerator(&den, x, hs, ws, nz).unwrap_or(num);
    Ok((num, den))
}

/// What the Levenberg-Marquardt stage ends with.
struct Refined {
    /// `[n_0..n_nz, d_0..d_{np-1}]`.
    theta: Vec<f64>,
    /// Final cost.
    cost: f64,
    cost_history: Vec<f64>,
    status: FitStatus,
    iterations: usize,
}

/// The weighted residual `-(G - H)` (re, im interleaved) and its Jacobian at `theta`,
/// pushed row by row (`[jacobian row, residual]`, `2 m` rows) into a QR, with the
/// Jacobian's column norms. Every damping trial of an iteration continues from a copy
/// of this factor (the rows are the same; only the damping rows below them change).
fn jacobian_qr(bins: &Bins, theta: &[f64], nz: usize, np: usize) -> (QrAccumulator, Vec<f64>) {
    let nparam = nz + 1 + np;
    let Bins { x, hs, ws, .. } = bins;
    let m = x.len();
    let (nn, dd) = split(theta, nz, np);
    let mut acc = QrAccumulator::new(nparam + 1);
    let mut colsq = vec![0.0; nparam];
    let mut row = vec![0.0; 2 * (nparam + 1)];
    for i in 0..m {
        let d = poly_asc(&dd, x[i]);
        let g = poly_asc(&nn, x[i]) / d;
        let s = ws[i].sqrt();
        let e = (g - hs[i]) * s;
        let (re, im) = row.split_at_mut(nparam + 1);
        re[nparam] = -e.re;
        im[nparam] = -e.im;
        let mut xp = Complex64::new(1.0, 0.0);
        for j in 0..=np {
            if j <= nz {
                let t = xp / d * s;
                re[j] = t.re;
                im[j] = t.im;
            }
            if j < np {
                let t = -g * xp / d * s;
                re[nz + 1 + j] = t.re;
                im[nz + 1 + j] = t.im;
            }
            xp *= x[i];
        }
        for half in [&*re, &*im] {
            for (c, v) in colsq.iter_mut().zip(&half[..nparam]) {
                *c += v.powi(2);
            }
            acc.push_row(half);
        }
    }
    let colnorm = colsq.iter().map(|c| c.sqrt().max(1e-300)).collect();
    (acc, colnorm)
}

/// Stage 2, Levenberg-Marquardt on the output error from the SK estimate.
fn levenberg_marquardt(bins: &Bins, num: &[f64], den: &[f64], opts: &TfFitOptions) -> Refined {
    let (np, nz) = (opts.n_poles, opts.n_zeros);
    let nparam = nz + 1 + np;
    let Bins { x, hs, ws, .. } = bins;
    let mut theta: Vec<f64> = num.iter().chain(&den[..np]).copied().collect();
    let mut c0 = cost(num, den, x, hs, ws);
    let mut cost_history = vec![c0];
    let mut lambda: f64 = 1e-6;
    let mut status = FitStatus::MaxIterations;
    let mut iterations = 0;
    while iterations < opts.lm_iterations {
        let (jac_qr, colnorm) = jacobian_qr(bins, &theta, nz, np);
        let mut accepted = false;
        let mut tries = 0;
        let mut last_step = 0.0;
        let mut row = vec![0.0; nparam + 1];
        while tries < 20 {
            let mut acc = jac_qr.clone();
            for j in 0..nparam {
                row.fill(0.0);
                row[j] = lambda.sqrt() * colnorm[j];
                acc.push_row(&row);
            }
            let Some(step) = acc.finish().solve_last().ok().map(|s| s.theta) else {
                lambda *= 10.0;
                tries += 1;
                continue;
            };
            let cand: Vec<f64> = theta.iter().zip(&step).map(|(t, s)| t + s).collect();
            let (cn, cd) = split(&cand, nz, np);
            let stable_ok = !opts.stable || stabilise(&cd).map(|s| s == cd).unwrap_or(false);
            let c1 = cost(&cn, &cd, x, hs, ws);
            if stable_ok && c1 <= c0 {
                last_step = step.iter().map(|v| v * v).sum::<f64>().sqrt()
                    / theta.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
                let dec = (c0 - c1) / c0.max(1e-300);
                theta = cand;
                c0 = c1;
                cost_history.push(c1);
                accepted = true;
                lambda = (lambda / 10.0).max(1e-15);
                if dec < 1e-12 {
                    status = FitStatus::ConvergedCost;
                }
                break;
            }
            lambda *= 10.0;
            tries += 1;
        }
        if !accepted {
            status = FitStatus::NoProgress;
            break;
        }
        iterations += 1;
        if status == FitStatus::ConvergedCost {
            break;
        }
        if last_step < 1e-12 {
            status = FitStatus::ConvergedStep;
            break;
        }
    }
    Refined {
        theta,
        cost: c0,
        cost_history,
        status,
        iterations,
    }
}

/// Fit a continuous-time model to `frf`.
pub fn tffit(frf: &Frf, opts: &TfFitOptions) -> Result<TfFit> {
    let (np, nz) = (opts.n_poles, opts.n_zeros);
    if np == 0 || nz > np {
        return Err(SysidError::BadOption {
            name: "orders",
            reason: format!("need 1 <= poles and zeros <= poles, got {np} poles and {nz} zeros"),
        });
    }
    let bins = fitted_bins(frf, opts)?;
    let (num, den) = sanathanan_koerner(&bins, opts)?;
    let fit = levenberg_marquardt(&bins, &num, &den, opts);
    let w0 = bins.w0;
    let (nn, dd) = split(&fit.theta, nz, np);
    let desc = |c: &[f64]| c.iter().rev().copied().collect::<Vec<f64>>();
    let zeros: Vec<Complex64> = plant::poly::roots(&desc(&nn))?
        .iter()
        .map(|z| z * w0)
        .collect();
    let poles: Vec<Complex64> = plant::poly::roots(&desc(&dd))?
        .iter()
        .map(|p| p * w0)
        .collect();
    let gain = nn[nz] / dd[np] * w0.powi(np as i32 - nz as i32);
    let zpk = Zpk::new(zeros, poles, gain, Timebase::Continuous)?;
    let tf = zpk.to_tf();
    let modes = zpk
        .pole_modes()
        .into_iter()
        .filter(|md| md.s.im >= 0.0)
        .collect();
    let hnorm: f64 = bins
        .hs
        .iter()
        .zip(&bins.ws)
        .map(|(h, w)| h.norm_sqr() * w)
        .sum::<f64>()
        .sqrt();
    Ok(TfFit {
        zpk,
        tf,
        modes,
        status: fit.status,
        iterations: fit.iterations,
        bins_used: bins.x.len(),
        fit_percent: 100.0 * (1.0 - fit.cost.sqrt() / hnorm),
        cost_history: fit.cost_history,
    })
}

/// Estimate the frequency response of `data` by Welch ([`crate::spectra::welch`]) and
/// fit a continuous-time model to it (MATLAB `tfest(data, np, nz)` in the frequency
/// domain).
pub fn tfest(data: &IoData, welch: &WelchOptions, opts: &TfFitOptions) -> Result<TfFit> {
    tffit(&crate::spectra::welch(data, welch)?.frf, opts)
}

fn split(theta: &[f64], nz: usize, np: usize) -> (Vec<f64>, Vec<f64>) {
    let num = theta[..=nz].to_vec();
    let mut den = theta[nz + 1..nz + 1 + np].to_vec();
    den.push(1.0);
    (num, den)
}

fn cost(num: &[f64], den: &[f64], x: &[Complex64], h: &[Complex64], w: &[f64]) -> f64 {
    x.iter()
        .zip(h)
        .zip(w)
        .map(|((&xi, &hi), &wi)| (poly_asc(num, xi) / poly_asc(den, xi) - hi).norm_sqr() * wi)
        .sum()
}

/// Reflect right-half-plane roots of a monic polynomial in ascending powers.
fn stabilise(den: &[f64]) -> Result<Vec<f64>> {
    let desc: Vec<f64> = den.iter().rev().copied().collect();
    let r = plant::poly::roots(&desc)?;
    if r.iter().all(|p| p.re < 0.0) {
        return Ok(den.to_vec());
    }
    let moved: Vec<Complex64> = r
        .iter()
        .map(|p| {
            if p.re >= 0.0 {
                Complex64::new(-p.re.abs().max(1e-9), p.im)
            } else {
                *p
            }
        })
        .collect();
    let d = plant::poly::from_roots(&moved);
    Ok(d.iter().rev().copied().collect())
}

fn refit_numerator(
    den: &[f64],
    x: &[Complex64],
    h: &[Complex64],
    w: &[f64],
    nz: usize,
) -> Option<Vec<f64>> {
    let n = nz + 1;
    let mut acc = QrAccumulator::new(n + 1);
    let mut row = vec![0.0; 2 * (n + 1)];
    for i in 0..x.len() {
        let d = poly_asc(den, x[i]);
        let s = w[i].sqrt();
        let (re, im) = row.split_at_mut(n + 1);
        let mut xp = Complex64::new(1.0, 0.0);
        for j in 0..n {
            let t = xp / d * s;
            re[j] = t.re;
            im[j] = t.im;
            xp *= x[i];
        }
        re[n] = h[i].re * s;
        im[n] = h[i].im * s;
        acc.push_row(re);
        acc.push_row(im);
    }
    acc.finish().solve_last().ok().map(|s| s.theta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_continuous_model_is_recovered_from_its_response() {
        // Thesis Eq 3.15 at its own magnitudes (coefficients to 6.4e17).
        let g = Tf::new(
            vec![-307.4, -5.294e7, -1.867e11, -3.105e16],
            vec![1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17],
            Timebase::Continuous,
        )
        .unwrap();
        let truth = g.to_zpk().unwrap();
        let f: Vec<f64> = (1..=400).map(|k| k as f64 * 25.0).collect();
        let frf = Frf::from_fn(&f, |w| truth.eval(Complex64::new(0.0, w)));
        let fit = tffit(&frf, &TfFitOptions::default()).unwrap();
        let mut want = truth.poles.clone();
        let mut got = fit.zpk.poles.clone();
        plant::poly::sort_roots(&mut want);
        plant::poly::sort_roots(&mut got);
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).norm() < 1e-6 * b.norm(), "pole {a} vs {b}");
        }
        assert!((fit.zpk.gain - truth.gain).abs() < 1e-6 * truth.gain.abs());
        assert_eq!(fit.modes.len(), 2);
        assert!(
            (fit.modes[0].f_hz - 2436.2).abs() < 1.0 || (fit.modes[1].f_hz - 2436.2).abs() < 1.0
        );
    }

    #[test]
    fn a_record_of_a_held_plant_gives_back_its_resonance() {
        // 200 Hz, damping 0.05, behind a zero-order hold at 10 kHz: the response
        // estimated from the record, the hold's half-sample lag taken out, then the fit
        // up to 2 kHz (nearer Nyquist the held response is no longer the plant's).
        let (w0, zeta, ts) = (2.0 * std::f64::consts::PI * 200.0, 0.05, 1e-4);
        let g = Tf::new(
            vec![w0 * w0],
            vec![1.0, 2.0 * zeta * w0, w0 * w0],
            Timebase::Continuous,
        )
        .unwrap();
        let held = plant::discretize::c2d(
            &plant::Ss::from_zpk(&g.to_zpk().unwrap()).unwrap(),
            ts,
            plant::discretize::Method::Zoh,
        )
        .unwrap()
        .to_zpk()
        .unwrap()
        .to_tf();
        let m = crate::model::PolyModel::from_discrete_tf(&held).unwrap();
        let u = crate::signals::white_noise(1 << 15, 1.0, 3);
        let y = m.simulate(&u);
        let data = crate::iddata::io(&u, &y, ts);
        let welch = WelchOptions {
            nperseg: 2048,
            ..Default::default()
        };
        let opts = TfFitOptions {
            n_poles: 2,
            n_zeros: 1,
            delay_s: 0.5 * ts,
            f_max_hz: Some(2000.0),
            ..Default::default()
        };
        let fit = tfest(&data, &welch, &opts).unwrap();
        assert_eq!(fit.modes.len(), 1);
        let md = fit.modes[0];
        assert!((md.f_hz - 200.0).abs() < 0.01 * 200.0, "{} Hz", md.f_hz);
        assert!(
            (md.damping - zeta).abs() < 0.2 * zeta,
            "damping {}",
            md.damping
        );
    }
}
