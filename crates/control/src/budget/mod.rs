//! The noise budget of a sampled loop: position noise in nm RMS, source by source.
//!
//! Fleming (*Measuring and predicting resolution in nanopositioning systems*,
//! Mechatronics 2014) defines the resolution of a positioning loop from its closed-loop
//! position noise and predicts it from the noise spectra and the loop. The loop here is
//! the one `simulate` runs, at the controller rate `T` (thesis Fig 5.1):
//!
//! ```text
//!   e = -(p + n),  u = C(z) e,  p = G(z) (u + q) + d
//! ```
//!
//! `G` the ZOH plant in the sensor's frame (`H` times amplifier and actuator), `C` the
//! discrete controller, `n` what enters with the measurement (sensor noise, decoder and
//! ADC quantisation), `q` what enters with the voltage (DAC quantisation), `d` what
//! moves the stage itself (the floor disturbance of thesis 2.7; the amplifier noise's
//! sampled share, [`crate::sampled::amplifier`]). Each
//! source reaches the position `p` through its own path:
//!
//! | source enters | path to `p` | |
//! |---|---|---|
//! | with the measurement | `-T = -G C / (1 + G C)` | [`Path::Sensor`] |
//! | with the voltage | `G S = G / (1 + G C)` | [`Path::Actuator`] |
//! | on the stage | `S = 1 / (1 + G C)` | [`Path::Stage`] |
//!
//! The variance of each source's contribution is exact: the closed loop (and the
//! source's shaping filter) in state space, driven by white noise, has the stationary
//! covariance `X = A X A^T + B B^T` (solved by Smith's doubling), and the variance is
//! `C X C^T + D D^T`. The cumulative RMS against frequency comes from the spectra on a
//! grid and ends, at the Nyquist frequency, on the exact figure to the grid's accuracy
//! (a test holds them within 0.5 %).

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use plant::Ss;

use crate::discrete::ZPoly;
use crate::error::{ControlError, Result};
use crate::sampled::general::GeneralLoop;
use crate::sampled::margins::{SampledLoop, zpoly_ss};

pub mod fit;
mod grid;
pub mod limit_cycle;
mod sources;
pub mod spectrum;
#[cfg(test)]
mod tests;

pub use fit::{FitOptions, SpectrumFit, fit_psd};
use grid::grid;
pub use sources::{clipped_normal_second_moment, normal_cdf, rig_sources};
pub use spectrum::{Band, NoiseSpectrum};

/// Where a source enters the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Path {
    /// With the measurement (sensor noise, decoder, ADC): through `-T`.
    Sensor,
    /// With the held voltage (DAC): through `G S`.
    Actuator,
    /// On the stage itself (floor vibration): through `S`.
    Stage,
}

impl Path {
    /// The transfer function's name.
    pub fn transfer(&self) -> &'static str {
        match self {
            Path::Sensor => "T",
            Path::Actuator => "G S",
            Path::Stage => "S",
        }
    }
}

/// The spectrum of a source, in the unit of where it enters (um, or V on the actuator
/// path).
#[derive(Debug, Clone, PartialEq)]
pub enum Spectrum {
    /// White noise of standard deviation `sd` per sample at the loop rate, shaped by
    /// `c(q^-1) / d(q^-1)` (the Box-Jenkins noise model C/D of the plant file).
    Shaped {
        /// Standard deviation of the white innovation.
        sd: f64,
        /// Numerator in `q^-1`, starting with 1.
        c: Vec<f64>,
        /// Denominator in `q^-1`, starting with 1.
        d: Vec<f64>,
    },
    /// Uniform quantisation error of step `lsb`, white: variance `lsb^2 / 12` (valid when
    /// the signal moves over several steps between samples, as noise makes it).
    Quantization {
        /// Step.
        lsb: f64,
    },
    /// A sinusoid of frequency uniform in `band_hz` and peak amplitude
    /// `max(0, N(mean, sd))`, as the loop draws the floor disturbance: its expected
    /// power `E[a^2] / 2` spread evenly over the band.
    RandomSine {
        /// Frequency band (Hz).
        band_hz: (f64, f64),
        /// Mean of the peak amplitude.
        amplitude_mean: f64,
        /// Standard deviation of the peak amplitude.
        amplitude_sd: f64,
    },
}

/// One source of the budget.
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    /// Name a person reads (e.g. "sensor noise (C/D, 2 nm)").
    pub name: String,
    /// Where it enters.
    pub path: Path,
    /// Its spectrum.
    pub spectrum: Spectrum,
}

/// The loop of the budget: discrete plant and controller at one period.
#[derive(Debug, Clone)]
pub struct BudgetLoop {
    /// `G(z)`: the ZOH plant in the sensor's frame (V -> um), strictly proper.
    pub g: Ss,
    /// `C(z)`: the discrete controller (um -> V).
    pub c: Ss,
    /// Loop period (s).
    pub ts_s: f64,
}

impl BudgetLoop {
    /// The loop `simulate` runs: `G` the ZOH plant with the sensor gain, `C` the whole
    /// law seen from the measurement (`C1 + C2` when a derivative acts on the
    /// measurement: with the reference at rest both act on `-y`).
    pub fn of_sampled(lp: &SampledLoop) -> Result<BudgetLoop> {
        let c1 = zpoly_ss(&lp.c1, lp.ts_s)?;
        let c = match &lp.c2 {
            Some(c2) => plant::interconnect::parallel(&c1, &zpoly_ss(c2, lp.ts_s)?)?,
            None => c1,
        };
        Ok(BudgetLoop {
            g: lp.hp.clone(),
            c,
            ts_s: lp.ts_s,
        })
    }
}

impl BudgetLoop {
    /// The loop under a general controller `u = Cr r - Cy y` (2-DOF, notch-PI, IRC-PI,
    /// PPF-PI; [`crate::controller`]): with the reference at rest `u = -Cy y`, so the
    /// budget's `C` is the law's `Cy` (the reference path `Cr` carries no noise).
    pub fn of_general(lp: &GeneralLoop) -> Result<BudgetLoop> {
        Ok(BudgetLoop {
            g: lp.hp.clone(),
            c: lp.law.cy_ss()?,
            ts_s: lp.law.ts_s,
        })
    }
}

/// One source's share.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceShare {
    /// The source's name.
    pub name: String,
    /// Its path.
    pub path: Path,
    /// RMS of its contribution to the position (um), exact.
    pub rms_um: f64,
    /// Cumulative RMS against frequency (um), on [`Budget::freqs_hz`].
    pub cumulative_um: Vec<f64>,
}

/// The noise budget of a loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Budget {
    /// Frequencies of the cumulative curves (Hz), from near 0 to the Nyquist frequency.
    pub freqs_hz: Vec<f64>,
    /// Each source.
    pub sources: Vec<SourceShare>,
    /// RMS of the position noise (um): the sources are independent, so their
    /// variances add.
    pub total_rms_um: f64,
    /// Cumulative total RMS (um) on `freqs_hz`.
    pub cumulative_um: Vec<f64>,
    /// RMS of the controller's command `u` the stochastic sources cause (V).
    pub command_rms_v: f64,
    /// Quantisers whose white-noise model is doubtful: the signal they quantise moves
    /// by less than two steps RMS, so the error is not white (it may be a constant or
    /// a limit cycle; `simulate --quantization` shows which). Each entry names the
    /// source and the signal's RMS in steps.
    pub doubtful: Vec<(String, f64)>,
}

impl Budget {
    /// Resolution as Fleming defines it: six standard deviations of the position
    /// noise (um), the peak-to-peak band that holds 99.7 % of a Gaussian's samples.
    pub fn resolution_6sigma_um(&self) -> f64 {
        6.0 * self.total_rms_um
    }
}

/// The predicted RMS alone, without the curves against frequency (what a tuner
/// evaluates many times).
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// RMS of the position noise (um).
    pub total_rms_um: f64,
    /// RMS of the command the stochastic sources cause (V).
    pub command_rms_v: f64,
    /// Quantisers too coarse for the white model, as [`Budget::doubtful`].
    pub doubtful: Vec<(String, f64)>,
}

/// The predicted RMS position noise of `sources` on `lp`, exact, without the cumulative
/// curves of [`budget`].
pub fn predict(lp: &BudgetLoop, sources: &[Source]) -> Result<Prediction> {
    let cl = ClosedLoop::new(lp)?;
    let (vars, command_var, measured_var) = variances(&cl, sources)?;
    let total_var: f64 = vars.iter().sum();
    Ok(Prediction {
        total_rms_um: total_var.sqrt(),
        command_rms_v: command_var.sqrt(),
        doubtful: doubtful(sources, command_var, measured_var),
    })
}

/// Each source's position variance, and the command's and measurement's variances.
fn variances(cl: &ClosedLoop, sources: &[Source]) -> Result<(Vec<f64>, f64, f64)> {
    let (mut vars, mut command_var, mut measured_var) = (Vec::new(), 0.0, 0.0);
    for s in sources {
        check_source(s)?;
        command_var += cl.command_variance(s)?;
        measured_var += cl.measured_variance(s)?;
        vars.push(cl.variance(s)?);
    }
    Ok((vars, command_var, measured_var))
}

/// The budget of `sources` on `lp`.
pub fn budget(lp: &BudgetLoop, sources: &[Source]) -> Result<Budget> {
    let cl = ClosedLoop::new(lp)?;
    let freqs = grid(lp, &cl, sources);
    let (vars, command_var, measured_var) = variances(&cl, sources)?;
    let mut shares = Vec::with_capacity(sources.len());
    let mut total_cum = vec![0.0; freqs.len()];
    for (s, var) in sources.iter().zip(&vars) {
        let cum = cl.cumulative_variance(s, &freqs);
        for (t, c) in total_cum.iter_mut().zip(&cum) {
            *t += c;
        }
        shares.push(SourceShare {
            name: s.name.clone(),
            path: s.path,
            rms_um: var.sqrt(),
            cumulative_um: cum.iter().map(|v| v.sqrt()).collect(),
        });
    }
    let total_var: f64 = vars.iter().sum();
    Ok(Budget {
        freqs_hz: freqs,
        sources: shares,
        total_rms_um: total_var.sqrt(),
        cumulative_um: total_cum.iter().map(|v| v.sqrt()).collect(),
        command_rms_v: command_var.sqrt(),
        doubtful: doubtful(sources, command_var, measured_var),
    })
}

/// Quantisers whose signal moves by less than two steps RMS.
fn doubtful(sources: &[Source], command_var: f64, measured_var: f64) -> Vec<(String, f64)> {
    // The signal each quantiser sees moves with the measurement (position and sensor
    // noise, sensor side) or the command (actuator side).
    sources
        .iter()
        .filter_map(|s| match s.spectrum {
            Spectrum::Quantization { lsb } => {
                let moves = match s.path {
                    Path::Actuator => command_var.sqrt(),
                    _ => measured_var.sqrt(),
                };
                (moves < 2.0 * lsb).then(|| (s.name.clone(), moves / lsb))
            }
            _ => None,
        })
        .collect()
}

fn check_source(s: &Source) -> Result<()> {
    let bad = |reason: String| ControlError::InvalidParameter {
        name: "noise source",
        reason: format!("{}: {reason}", s.name),
    };
    match &s.spectrum {
        Spectrum::Shaped { sd, c, d } => {
            if !(sd.is_finite() && *sd >= 0.0) {
                return Err(bad(format!("standard deviation {sd}")));
            }
            if c.first() != Some(&1.0) || d.first() != Some(&1.0) {
                return Err(bad("the shaping filter's c and d must start with 1".into()));
            }
            if c.iter().chain(d).any(|x| !x.is_finite()) {
                return Err(bad("non-finite shaping filter coefficient".into()));
            }
        }
        Spectrum::Quantization { lsb } => {
            if !(lsb.is_finite() && *lsb > 0.0) {
                return Err(bad(format!("quantisation step {lsb}")));
            }
        }
        Spectrum::RandomSine {
            band_hz,
            amplitude_mean,
            amplitude_sd,
        } => {
            if !(band_hz.0 > 0.0 && band_hz.1 >= band_hz.0 && band_hz.1.is_finite()) {
                return Err(bad(format!("band {} .. {} Hz", band_hz.0, band_hz.1)));
            }
            if !(amplitude_mean.is_finite() && amplitude_sd.is_finite() && *amplitude_sd >= 0.0) {
                return Err(bad(format!(
                    "amplitude mean {amplitude_mean}, sd {amplitude_sd}"
                )));
            }
        }
    }
    Ok(())
}

/// The closed loop `p` from `(n, q, d)`, state `[x_g; x_c]`.
struct ClosedLoop {
    a: DMatrix<f64>,
    b_meas: DVector<f64>,
    b_volt: DVector<f64>,
    c_pos: DVector<f64>,
    c_u: DVector<f64>,
    ts_s: f64,
    g: Ss,
    c: Ss,
}

impl ClosedLoop {
    fn new(lp: &BudgetLoop) -> Result<ClosedLoop> {
        let (g, c) = (&lp.g, &lp.c);
        if g.d != 0.0 {
            return Err(ControlError::InvalidParameter {
                name: "plant",
                reason: "the sampled plant must be strictly proper (a ZOH plant is)".into(),
            });
        }
        let (ng, nc) = (g.order(), c.order());
        let n = ng + nc;
        let mut a = DMatrix::<f64>::zeros(n, n);
        // x_g+ = (Ag - Bg Dc Cg) x_g + Bg Cc x_c + Bg q - Bg Dc (d + n)
        // x_c+ = -Bc Cg x_g + Ac x_c - Bc (d + n)
        let bg_dc_cg = &g.b * g.c.transpose() * c.d;
        a.view_mut((0, 0), (ng, ng)).copy_from(&(&g.a - bg_dc_cg));
        a.view_mut((0, ng), (ng, nc))
            .copy_from(&(&g.b * c.c.transpose()));
        a.view_mut((ng, 0), (nc, ng))
            .copy_from(&(-(&c.b * g.c.transpose())));
        a.view_mut((ng, ng), (nc, nc)).copy_from(&c.a);
        let mut b_meas = DVector::<f64>::zeros(n);
        b_meas.rows_mut(0, ng).copy_from(&(-(&g.b * c.d)));
        b_meas.rows_mut(ng, nc).copy_from(&(-&c.b));
        let mut b_volt = DVector::<f64>::zeros(n);
        b_volt.rows_mut(0, ng).copy_from(&g.b);
        let mut c_pos = DVector::<f64>::zeros(n);
        c_pos.rows_mut(0, ng).copy_from(&g.c);
        // u = Cc x_c + Dc e, e = -(Cg x_g + d + n).
        let mut c_u = DVector::<f64>::zeros(n);
        c_u.rows_mut(0, ng).copy_from(&(-(&g.c * c.d)));
        c_u.rows_mut(ng, nc).copy_from(&c.c);
        let eig = a.clone().complex_eigenvalues();
        if let Some(p) = eig.iter().find(|p| p.norm() >= 1.0) {
            return Err(ControlError::InvalidParameter {
                name: "loop",
                reason: format!(
                    "the sampled closed loop is unstable (pole at |z| = {:.6}): position noise has no stationary RMS",
                    p.norm()
                ),
            });
        }
        Ok(ClosedLoop {
            a,
            b_meas,
            b_volt,
            c_pos,
            c_u,
            ts_s: lp.ts_s,
            g: g.clone(),
            c: c.clone(),
        })
    }

    /// Input vector and direct term of `path` (the stage path adds `d` to `p`).
    fn path(&self, path: Path) -> (&DVector<f64>, f64) {
        match path {
            Path::Sensor => (&self.b_meas, 0.0),
            Path::Actuator => (&self.b_volt, 0.0),
            Path::Stage => (&self.b_meas, 1.0),
        }
    }

    /// Exact variance of the source's contribution to the position.
    fn variance(&self, s: &Source) -> Result<f64> {
        let (_, dd) = self.path(s.path);
        self.variance_of(s, &self.c_pos, dd)
    }

    /// Exact variance of the source's contribution to the controller's command `u`
    /// (before the DAC), the stochastic sources only (the disturbance is slow).
    fn command_variance(&self, s: &Source) -> Result<f64> {
        if matches!(s.spectrum, Spectrum::RandomSine { .. }) {
            return Ok(0.0);
        }
        let du = match s.path {
            Path::Actuator => 0.0,
            Path::Sensor | Path::Stage => -self.c.d,
        };
        self.variance_of(s, &self.c_u, du)
    }

    /// Exact variance of the source's contribution to the measurement `p + n` (before
    /// the sensor-side quantisers), the stochastic sources only.
    fn measured_variance(&self, s: &Source) -> Result<f64> {
        if matches!(s.spectrum, Spectrum::RandomSine { .. }) {
            return Ok(0.0);
        }
        let dd = match s.path {
            Path::Actuator => 0.0,
            Path::Sensor | Path::Stage => 1.0,
        };
        self.variance_of(s, &self.c_pos, dd)
    }

    /// Variance of the output `c_out x + dd w` for the source's input `w`.
    fn variance_of(&self, s: &Source, c_out: &DVector<f64>, dd: f64) -> Result<f64> {
        let (b, _) = self.path(s.path);
        match &s.spectrum {
            Spectrum::Quantization { lsb } => {
                Ok(lsb * lsb / 12.0 * white_variance(&self.a, b, c_out, dd))
            }
            Spectrum::Shaped { sd, c, d } => {
                let f = zpoly_ss(
                    &ZPoly {
                        num: c.clone(),
                        den: d.clone(),
                    },
                    self.ts_s,
                )?;
                let (af, bf, cf, df) = (f.a, f.b, f.c, f.d);
                // Series: white e -> filter -> loop input.
                let (nf, n) = (af.nrows(), self.a.nrows());
                let mut a = DMatrix::<f64>::zeros(n + nf, n + nf);
                a.view_mut((0, 0), (nf, nf)).copy_from(&af);
                a.view_mut((nf, 0), (n, nf))
                    .copy_from(&(b * cf.transpose()));
                a.view_mut((nf, nf), (n, n)).copy_from(&self.a);
                let mut bb = DVector::<f64>::zeros(n + nf);
                bb.rows_mut(0, nf).copy_from(&bf);
                bb.rows_mut(nf, n).copy_from(&(b * df));
                let mut cc = DVector::<f64>::zeros(n + nf);
                cc.rows_mut(0, nf).copy_from(&(&cf * dd));
                cc.rows_mut(nf, n).copy_from(c_out);
                Ok(sd * sd * white_variance(&a, &bb, &cc, dd * df))
            }
            Spectrum::RandomSine {
                band_hz,
                amplitude_mean,
                amplitude_sd,
            } => {
                let power = 0.5 * clipped_normal_second_moment(*amplitude_mean, *amplitude_sd);
                // The mean of |S|^2 over the band (Simpson on 81 points: |S|^2 is smooth
                // over a band far below the loop's dynamics).
                let m = 80;
                let h = (band_hz.1 - band_hz.0) / m as f64;
                let mut acc = 0.0;
                for i in 0..=m {
                    let w = if i == 0 || i == m {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    acc += w * self.gain2(s.path, band_hz.0 + i as f64 * h);
                }
                let mean = if m > 0 && h > 0.0 {
                    acc * h / 3.0 / (band_hz.1 - band_hz.0)
                } else {
                    self.gain2(s.path, band_hz.0)
                };
                Ok(power * mean)
            }
        }
    }

    /// `|path(e^{j 2 pi f T})|^2`.
    fn gain2(&self, path: Path, f_hz: f64) -> f64 {
        let z = Complex64::from_polar(1.0, 2.0 * std::f64::consts::PI * f_hz * self.ts_s);
        let g = self.g.eval(z);
        let c = self.c.eval(z);
        let s = 1.0 / (1.0 + g * c);
        let h = match path {
            Path::Sensor => g * c * s,
            Path::Actuator => g * s,
            Path::Stage => s,
        };
        h.norm_sqr()
    }

    /// Cumulative variance from 0 to each grid frequency (trapezoids of the one-sided
    /// spectrum; the random sine's power is spread evenly over its band).
    fn cumulative_variance(&self, s: &Source, freqs: &[f64]) -> Vec<f64> {
        let density = |f: f64| -> f64 {
            match &s.spectrum {
                Spectrum::Quantization { lsb } => {
                    2.0 * self.ts_s * lsb * lsb / 12.0 * self.gain2(s.path, f)
                }
                Spectrum::Shaped { sd, c, d } => {
                    let z = Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * f * self.ts_s);
                    let num = c
                        .iter()
                        .rev()
                        .fold(Complex64::new(0.0, 0.0), |acc, x| acc * z + x);
                    let den = d
                        .iter()
                        .rev()
                        .fold(Complex64::new(0.0, 0.0), |acc, x| acc * z + x);
                    2.0 * self.ts_s * sd * sd * (num / den).norm_sqr() * self.gain2(s.path, f)
                }
                Spectrum::RandomSine {
                    band_hz,
                    amplitude_mean,
                    amplitude_sd,
                } => {
                    if f < band_hz.0 || f > band_hz.1 || band_hz.1 <= band_hz.0 {
                        0.0
                    } else {
                        0.5 * clipped_normal_second_moment(*amplitude_mean, *amplitude_sd)
                            / (band_hz.1 - band_hz.0)
                            * self.gain2(s.path, f)
                    }
                }
            }
        };
        // A sine of one frequency (a band of zero width) is a line: a step at it.
        if let Spectrum::RandomSine {
            band_hz: (f0, f1),
            amplitude_mean,
            amplitude_sd,
        } = &s.spectrum
        {
            if f1 <= f0 {
                let v = 0.5
                    * clipped_normal_second_moment(*amplitude_mean, *amplitude_sd)
                    * self.gain2(s.path, *f0);
                return freqs
                    .iter()
                    .map(|f| if f >= f0 { v } else { 0.0 })
                    .collect();
            }
        }
        let mut out = Vec::with_capacity(freqs.len());
        let mut acc = 0.0;
        // From 0 to the first grid point at the first point's density (an integrator in
        // C makes the paths 0/0 at f = 0 itself).
        let mut prev = (0.0, freqs.first().map_or(0.0, |f| density(*f)));
        for &f in freqs {
            let d = density(f);
            acc += 0.5 * (d + prev.1) * (f - prev.0);
            prev = (f, d);
            out.push(acc);
        }
        out
    }
}

/// Variance of `y = C x + D w` for unit white `w`, `x+ = A x + B w`, stable `A`:
/// `C X C^T + D^2`, `X = A X A^T + B B^T` by Smith's doubling
/// (`X <- X + A_k X A_k^T`, `A_k <- A_k^2`) until `A_k` vanishes.
fn white_variance(a: &DMatrix<f64>, b: &DVector<f64>, c: &DVector<f64>, d: f64) -> f64 {
    let mut x = b * b.transpose();
    let mut ak = a.clone();
    for _ in 0..64 {
        let next = &x + &ak * &x * ak.transpose();
        ak = &ak * &ak;
        let done = ak.amax() < 1e-18;
        x = next;
        if done {
            break;
        }
    }
    (c.transpose() * &x * c)[(0, 0)] + d * d
}
