//! The sampled-data loop as the thesis ran it on dSPACE (thesis Fig 2.13, 5.1, 5.3).
//!
//! ```text
//!  r --(+)-- e --> C (discrete PID, Ts) --> sat [lo, hi] --> DAC --ZOH--> P(s) --+--> y
//!       | -                                                                    |
//!       +-- ADC <-- decoder <-- (+ noise) <-- H (sensor, -1) <-- (+ disturbance)-+
//! ```
//!
//! The continuous plant `P` (amplifier and actuator, volts in, micrometres out) is
//! discretised exactly (ZOH) at the controller period, or at a fraction of it when a
//! finer output trace is asked for; the input is held over the whole controller period.
//! Positions are reported in the sensor's frame (`H y`), the frame of the reference and
//! of the thesis's plots. The measurement taken at sample `k` sees the state before the
//! controller's new output is applied.

use plant::discretize::{self, Method};
use plant::{Ss, Timebase};
use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};
use crate::pid::{AntiWindup, DerivativeOn, Pid};
use crate::reference::Reference;
use crate::rng::Rng;
#[cfg(test)]
use crate::stepinfo::step_info;
use crate::stepinfo::{StepInfo, StepInfoOptions};

/// Uniform quantiser with clipping: `clamp(round(x / lsb) lsb, min, max)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantizer {
    /// Step between levels (in the unit of the signal it acts on).
    pub lsb: f64,
    /// Lowest representable value.
    pub min: f64,
    /// Highest representable value.
    pub max: f64,
}

impl Quantizer {
    /// An `bits`-bit converter spanning `[min, max]` of the signal it acts on.
    pub fn bits(bits: u32, min: f64, max: f64) -> Result<Quantizer> {
        if !(1..=32).contains(&bits) || !(max > min) || !min.is_finite() || !max.is_finite() {
            return Err(ControlError::InvalidParameter {
                name: "quantizer",
                reason: format!("{bits} bits over [{min}, {max}]"),
            });
        }
        Ok(Quantizer {
            lsb: (max - min) / f64::powi(2.0, bits as i32),
            min,
            max,
        })
    }

    /// Quantise one value.
    #[inline]
    pub fn apply(&self, x: f64) -> f64 {
        ((x / self.lsb).round() * self.lsb).clamp(self.min, self.max)
    }
}

/// The low-frequency disturbance of thesis 2.7: a sinusoid added to the displacement,
/// its frequency uniform in a band and its peak amplitude normal (truncated at zero),
/// drawn once per run from the seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Disturbance {
    /// Frequency band (Hz), thesis: 0.1 .. 0.5.
    pub freq_hz: (f64, f64),
    /// Mean peak amplitude (um), thesis: 0.0348.
    pub amplitude_mean_um: f64,
    /// Standard deviation of the peak amplitude (um), thesis: 0.0185.
    pub amplitude_sd_um: f64,
}

/// Sensor noise: white Gaussian noise of standard deviation `sd_um`, filtered by
/// `c(q^-1) / d(q^-1)` at the controller rate (the Box-Jenkins noise model C/D).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorNoise {
    /// Standard deviation of the white innovation (um).
    pub sd_um: f64,
    /// Numerator in q^-1, starting with 1.
    pub c: Vec<f64>,
    /// Denominator in q^-1, starting with 1.
    pub d: Vec<f64>,
}

/// What drives the plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "snake_case")]
pub enum Drive {
    /// Closed loop with a PID-family controller.
    Closed(Pid),
    /// Open loop: `u = r / K_dc`, the reference scaled by the inverse DC gain of `H P`.
    OpenFeedforward,
    /// Open loop with a recorded voltage, one sample per controller period.
    OpenVoltage(Vec<f64>),
}

/// Everything the loop needs besides the reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopConfig {
    /// Continuous plant, volts in, micrometres out (actuator frame).
    pub plant: Ss,
    /// Sensor gain `H` (thesis: -1, coordinate reversal).
    pub sensor_gain: f64,
    /// Controller period (s), thesis: 20 us.
    pub ts_s: f64,
    /// Output trace samples per controller period (1: the controller rate).
    pub oversample: usize,
    /// Saturation of the controller output (V), thesis: -50 .. 500.
    pub u_limits_v: Option<(f64, f64)>,
    /// DAC quantisation of the voltage (expressed at the amplifier output, V).
    pub dac: Option<Quantizer>,
    /// Displacement decoder resolution (um) (OVD-20: 8 nm steps at 2 um/V).
    pub decoder: Option<Quantizer>,
    /// ADC quantisation of the measurement (expressed in um).
    pub adc: Option<Quantizer>,
    /// Low-frequency disturbance on the displacement.
    pub disturbance: Option<Disturbance>,
    /// Sensor noise.
    pub noise: Option<SensorNoise>,
    /// Seed of the disturbance and noise.
    pub seed: u64,
}

/// Time series of one run; all on the output grid (`ts_s / oversample`). Signals
/// computed at the controller rate (measurement, voltage, error, reference) are held
/// between controller samples.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// Time (s).
    pub t_s: Vec<f64>,
    /// Reference (um).
    pub reference_um: Vec<f64>,
    /// True position in the sensor frame, disturbance included, no noise (um).
    pub position_um: Vec<f64>,
    /// Measured position after noise, decoder and ADC (um).
    pub measured_um: Vec<f64>,
    /// Voltage applied to the actuator after saturation and DAC (V).
    pub voltage_v: Vec<f64>,
    /// Controller output before saturation (V).
    pub command_v: Vec<f64>,
    /// Tracking error `reference - position` (um).
    pub error_um: Vec<f64>,
}

/// Summary figures of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// Step metrics on the true position (step references only).
    pub step: Option<StepInfo>,
    /// Steady-state error: reference minus the mean position over the last 5 % (um).
    pub steady_state_error_um: f64,
    /// Largest applied voltage (V).
    pub u_max_v: f64,
    /// Smallest applied voltage (V).
    pub u_min_v: f64,
    /// Fraction of controller samples with the output saturated.
    pub saturation_fraction: f64,
    /// Integral of |error| (um s).
    pub iae_um_s: f64,
    /// Integral of error^2 (um^2 s).
    pub ise_um2_s: f64,
    /// Largest |error| after the first 10 % of the run (um).
    pub max_abs_error_um: f64,
}

/// Up to this many 2x2 blocks go to the unrolled inner loop (plants of order <= 8).
const MAX_BLOCKS: usize = 4;

/// The plant discretised for the inner loop, without allocation per step: block-diagonal
/// (parallel form) with at most [`MAX_BLOCKS`] 2x2 blocks in fixed arrays (padded with
/// zero blocks, so the loops unroll), or dense when the poles are repeated or the plant
/// is larger. Real poles are paired into diagonal 2x2 blocks.
struct FastPlant {
    n: usize,
    /// Block coefficients: A row-major (4), B (2), C (2) per block.
    a: [[f64; 4]; MAX_BLOCKS],
    b: [[f64; 2]; MAX_BLOCKS],
    c: [[f64; 2]; MAX_BLOCKS],
    /// Dense fallback: A row-major, B, C.
    dense: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    d: f64,
    /// Number of blocks in use (the rest are zero padding).
    blocks: usize,
    /// Block state.
    xb: [f64; 2 * MAX_BLOCKS],
    /// Dense state and scratch.
    xd: Vec<f64>,
    tmp: Vec<f64>,
}

impl FastPlant {
    fn dense(ss: &Ss) -> FastPlant {
        let n = ss.order();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = ss.a[(i, j)];
            }
        }
        FastPlant {
            n,
            a: [[0.0; 4]; MAX_BLOCKS],
            b: [[0.0; 2]; MAX_BLOCKS],
            c: [[0.0; 2]; MAX_BLOCKS],
            dense: Some((
                a,
                ss.b.iter().copied().collect(),
                ss.c.iter().copied().collect(),
            )),
            d: ss.d,
            blocks: 0,
            xb: [0.0; 2 * MAX_BLOCKS],
            xd: vec![0.0; n],
            tmp: vec![0.0; n],
        }
    }

    /// Discretise `plant` with ZOH at `h`, in parallel form when possible.
    fn new(plant: &Ss, h: f64) -> Result<FastPlant> {
        let dense = discretize::c2d(plant, h, Method::Zoh)?;
        let fallback = || FastPlant::dense(&dense);
        let Ok(par) = plant.to_zpk().and_then(|z| Ss::parallel_form(&z)) else {
            return Ok(fallback());
        };
        let Ok(pd) = discretize::c2d(&par, h, Method::Zoh) else {
            return Ok(fallback());
        };
        // The two realisations must agree before the fast one is trusted.
        let nyq = std::f64::consts::PI / h;
        for w in [0.0, 1e-3 * nyq, 0.01 * nyq, 0.1 * nyq, 0.3 * nyq, 0.7 * nyq] {
            let z = plant::zpk::point(pd.timebase, w);
            let (x, y) = (pd.eval(z), dense.eval(z));
            if !((x - y).norm() <= 1e-8 * y.norm().max(1e-300)) {
                return Ok(fallback());
            }
        }
        let n = par.order();
        let mut blocks: Vec<([f64; 4], [f64; 2], [f64; 2])> = Vec::new();
        let mut reals: Vec<(f64, f64, f64)> = Vec::new();
        let mut k = 0;
        while k < n {
            if k + 1 < n && par.a[(k, k + 1)] != 0.0 {
                blocks.push((
                    [
                        pd.a[(k, k)],
                        pd.a[(k, k + 1)],
                        pd.a[(k + 1, k)],
                        pd.a[(k + 1, k + 1)],
                    ],
                    [pd.b[k], pd.b[k + 1]],
                    [pd.c[k], pd.c[k + 1]],
                ));
                k += 2;
            } else {
                reals.push((pd.a[(k, k)], pd.b[k], pd.c[k]));
                k += 1;
            }
        }
        for pair in reals.chunks(2) {
            let (a0, b0, c0) = pair[0];
            let (a1, b1, c1) = pair.get(1).copied().unwrap_or((0.0, 0.0, 0.0));
            blocks.push(([a0, 0.0, 0.0, a1], [b0, b1], [c0, c1]));
        }
        if blocks.len() > MAX_BLOCKS {
            return Ok(fallback());
        }
        let mut fp = FastPlant {
            n: 2 * MAX_BLOCKS,
            a: [[0.0; 4]; MAX_BLOCKS],
            b: [[0.0; 2]; MAX_BLOCKS],
            c: [[0.0; 2]; MAX_BLOCKS],
            dense: None,
            d: pd.d,
            blocks: blocks.len(),
            xb: [0.0; 2 * MAX_BLOCKS],
            xd: Vec::new(),
            tmp: Vec::new(),
        };
        for (i, (a, b, c)) in blocks.into_iter().enumerate() {
            fp.a[i] = a;
            fp.b[i] = b;
            fp.c[i] = c;
        }
        Ok(fp)
    }

    #[inline(always)]
    fn output(&self, u: f64) -> f64 {
        if let Some((_, _, c)) = &self.dense {
            return self.d * u + c.iter().zip(&self.xd).map(|(c, x)| c * x).sum::<f64>();
        }
        let x = &self.xb;
        let mut y = self.d * u;
        for i in 0..MAX_BLOCKS {
            y += self.c[i][0] * x[2 * i] + self.c[i][1] * x[2 * i + 1];
        }
        y
    }

    #[inline(always)]
    fn advance(&mut self, u: f64) {
        if let Some((a, b, _)) = &self.dense {
            let n = self.n;
            for ((t, row), b) in self.tmp.iter_mut().zip(a.chunks_exact(n)).zip(b) {
                *t = b * u
                    + row
                        .iter()
                        .zip(self.xd.iter())
                        .map(|(a, x)| a * x)
                        .sum::<f64>();
            }
            self.xd.copy_from_slice(&self.tmp[..n]);
            return;
        }
        let x = &mut self.xb;
        for i in 0..MAX_BLOCKS {
            let (x0, x1) = (x[2 * i], x[2 * i + 1]);
            let a = &self.a[i];
            x[2 * i] = a[0] * x0 + a[1] * x1 + self.b[i][0] * u;
            x[2 * i + 1] = a[2] * x0 + a[3] * x1 + self.b[i][1] * u;
        }
    }
}

impl LoopConfig {
    /// The loop with ideal converters, no disturbance or noise, the controller-rate trace
    /// and voltage limits `u_limits_v`: the setting of the thesis's model simulations.
    pub fn ideal(
        plant: Ss,
        sensor_gain: f64,
        ts_s: f64,
        u_limits_v: Option<(f64, f64)>,
    ) -> LoopConfig {
        LoopConfig {
            plant,
            sensor_gain,
            ts_s,
            oversample: 1,
            u_limits_v,
            dac: None,
            decoder: None,
            adc: None,
            disturbance: None,
            noise: None,
            seed: 1,
        }
    }

    /// Check the configuration.
    pub fn validate(&self) -> Result<()> {
        self.plant.timebase.require_continuous_plant()?;
        if !(self.ts_s > 0.0 && self.ts_s.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: "ts_s",
                reason: format!("controller period {} s must be positive", self.ts_s),
            });
        }
        if self.oversample == 0 || self.oversample > 1000 {
            return Err(ControlError::InvalidParameter {
                name: "oversample",
                reason: format!("{} must be in 1..=1000", self.oversample),
            });
        }
        if let Some((lo, hi)) = self.u_limits_v {
            if !(lo < hi) || !lo.is_finite() || !hi.is_finite() {
                return Err(ControlError::InvalidParameter {
                    name: "u_limits_v",
                    reason: format!("limits [{lo}, {hi}] V must be finite with lower < upper"),
                });
            }
        }
        if !self.sensor_gain.is_finite() || self.sensor_gain == 0.0 {
            return Err(ControlError::InvalidParameter {
                name: "sensor_gain",
                reason: format!("{} must be finite and nonzero", self.sensor_gain),
            });
        }
        if let Some(n) = &self.noise {
            if !(n.sd_um >= 0.0) || n.c.first() != Some(&1.0) || n.d.first() != Some(&1.0) {
                return Err(ControlError::InvalidParameter {
                    name: "noise",
                    reason: "sd must be >= 0 and C, D must start with 1".into(),
                });
            }
        }
        Ok(())
    }
}

trait RequireContinuous {
    fn require_continuous_plant(&self) -> Result<()>;
}

impl RequireContinuous for Timebase {
    fn require_continuous_plant(&self) -> Result<()> {
        if self.is_continuous() {
            Ok(())
        } else {
            Err(ControlError::BadModel(format!(
                "the loop needs a continuous plant, got a {self} one"
            )))
        }
    }
}

struct PidState {
    xi: f64,
    d: f64,
    sig_prev: f64,
    a: f64,
    b: f64,
}

/// Run the loop for `duration_s` seconds with reference `reference`, driven by `drive`,
/// and keep the whole trace. Step metrics use the default options (2 % band).
pub fn simulate(
    cfg: &LoopConfig,
    drive: &Drive,
    reference: &Reference,
    duration_s: f64,
) -> Result<(Trace, RunMetrics)> {
    let (trace, m) = run(
        cfg,
        drive,
        reference,
        duration_s,
        &StepInfoOptions::default(),
        true,
        true,
    )?;
    Ok((trace.unwrap_or_default(), m))
}

/// As [`simulate`], with step-metric options.
pub fn simulate_with(
    cfg: &LoopConfig,
    drive: &Drive,
    reference: &Reference,
    duration_s: f64,
    opts: &StepInfoOptions,
) -> Result<(Trace, RunMetrics)> {
    let (trace, m) = run(cfg, drive, reference, duration_s, opts, true, true)?;
    Ok((trace.unwrap_or_default(), m))
}

/// Run the loop and compute the metrics on the fly, without storing a trace: constant
/// memory, whatever the length of the run.
pub fn simulate_metrics(
    cfg: &LoopConfig,
    drive: &Drive,
    reference: &Reference,
    duration_s: f64,
    opts: &StepInfoOptions,
) -> Result<RunMetrics> {
    Ok(run(cfg, drive, reference, duration_s, opts, false, true)?.1)
}

/// [`simulate_metrics`] through the general loop only (to check the fast path against).
#[doc(hidden)]
pub fn simulate_metrics_general(
    cfg: &LoopConfig,
    drive: &Drive,
    reference: &Reference,
    duration_s: f64,
    opts: &StepInfoOptions,
) -> Result<RunMetrics> {
    Ok(run(cfg, drive, reference, duration_s, opts, false, false)?.1)
}

fn run(
    cfg: &LoopConfig,
    drive: &Drive,
    reference: &Reference,
    duration_s: f64,
    opts: &StepInfoOptions,
    keep: bool,
    allow_fast: bool,
) -> Result<(Option<Trace>, RunMetrics)> {
    opts.validate()?;
    cfg.validate()?;
    reference.validate()?;
    if !(duration_s > 0.0 && duration_s.is_finite()) {
        return Err(ControlError::InvalidParameter {
            name: "duration_s",
            reason: format!("{duration_s} s must be positive"),
        });
    }
    let n_ctrl = (duration_s / cfg.ts_s).round() as usize;
    if n_ctrl < 2 {
        return Err(ControlError::InvalidParameter {
            name: "duration_s",
            reason: format!("{duration_s} s is less than two controller periods"),
        });
    }
    if n_ctrl.saturating_mul(cfg.oversample) > 100_000_000 {
        return Err(ControlError::InvalidParameter {
            name: "duration_s",
            reason: "more than 1e8 output samples: shorten the run or lower the oversampling"
                .into(),
        });
    }
    let m = cfg.oversample;
    let h = cfg.ts_s / m as f64;
    let mut fast = FastPlant::new(&cfg.plant, h)?;
    let hgain = cfg.sensor_gain;

    let mut pid = match drive {
        Drive::Closed(c) => {
            c.validate()?;
            let denom = c.tf_s + cfg.ts_s;
            Some((
                c,
                PidState {
                    xi: 0.0,
                    d: 0.0,
                    sig_prev: 0.0,
                    a: c.tf_s / denom,
                    b: c.kd / denom,
                },
            ))
        }
        _ => None,
    };
    let ff_gain = match drive {
        Drive::OpenFeedforward => {
            let k = cfg
                .plant
                .dcgain()
                .map(|g| g * hgain)
                .filter(|g| *g != 0.0 && g.is_finite())
                .ok_or_else(|| {
                    ControlError::BadModel(
                        "open-loop feedforward needs a plant with a finite, nonzero DC gain".into(),
                    )
                })?;
            1.0 / k
        }
        _ => 0.0,
    };
    if let Drive::OpenVoltage(v) = drive {
        if v.is_empty() {
            return Err(ControlError::BadSignal(
                "the recorded voltage has no samples".into(),
            ));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(ControlError::BadSignal(format!(
                "voltage sample {i} is {}",
                v[i]
            )));
        }
    }

    let mut rng = Rng::new(cfg.seed);
    let dist = cfg.disturbance.map(|d| {
        let f = d.freq_hz.0 + (d.freq_hz.1 - d.freq_hz.0) * rng.uniform();
        let amp = (d.amplitude_mean_um + d.amplitude_sd_um * rng.normal()).max(0.0);
        let phase = 2.0 * std::f64::consts::PI * rng.uniform();
        (2.0 * std::f64::consts::PI * f, amp, phase)
    });
    // Noise filter state (direct form II transposed).
    let noise = cfg.noise.clone();
    let mut nz = vec![0.0; noise.as_ref().map_or(0, |n| n.c.len().max(n.d.len()))];

    // The common case (closed loop, ideal converters, no noise, controller-rate trace,
    // metrics only) goes through a tight loop with the same arithmetic; a test checks
    // that both paths give identical metrics.
    if let (Drive::Closed(c), false, 1, None, None, None, None, None, None) = (
        drive,
        keep,
        m,
        &cfg.dac,
        &cfg.decoder,
        &cfg.adc,
        &cfg.disturbance,
        &cfg.noise,
        &fast.dense,
    ) {
        if allow_fast {
            return Ok((
                None,
                fast_closed_loop(&fast, c, cfg, reference, opts, n_ctrl)?,
            ));
        }
    }
    let total = n_ctrl * m;
    let cap = if keep { total } else { 0 };
    let mut tr = Trace {
        t_s: Vec::with_capacity(cap),
        reference_um: Vec::with_capacity(cap),
        position_um: Vec::with_capacity(cap),
        measured_um: Vec::with_capacity(cap),
        voltage_v: Vec::with_capacity(cap),
        command_v: Vec::with_capacity(cap),
        error_um: Vec::with_capacity(cap),
    };
    let mut acc = Acc::new(reference, opts, total, h);
    let mut u_prev = 0.0;
    let mut saturated = 0usize;
    let (lo, hi) = cfg.u_limits_v.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    for k in 0..n_ctrl {
        let t = k as f64 * cfg.ts_s;
        let r = reference.at(t, k);
        let d_um = dist.map_or(0.0, |(w, a, ph)| a * (w * t + ph).sin());
        let pos = hgain * (fast.output(u_prev) + d_um);
        let mut meas = pos;
        if let Some(nm) = &noise {
            let e = nm.sd_um * rng.normal();
            meas += filter_step(&nm.c, &nm.d, &mut nz, e);
        }
        if let Some(q) = &cfg.decoder {
            meas = q.apply(meas);
        }
        if let Some(q) = &cfg.adc {
            meas = q.apply(meas);
        }
        let err_meas = r - meas;
        let command = match drive {
            Drive::Closed(_) => {
                let (c, st) = pid
                    .as_mut()
                    .map(|(c, s)| (*c, s))
                    .ok_or_else(|| ControlError::BadModel("no controller".into()))?;
                let sig = match c.derivative_on {
                    DerivativeOn::Error => err_meas,
                    DerivativeOn::Measurement => -meas,
                };
                if k == 0 && c.derivative_on == DerivativeOn::Measurement {
                    st.sig_prev = sig;
                }
                if c.kd != 0.0 {
                    st.d = st.a * st.d + st.b * (sig - st.sig_prev);
                    st.sig_prev = sig;
                }
                let u = c.kp * err_meas + st.xi + st.d;
                let usat = clamp(u, lo, hi);
                match c.anti_windup {
                    AntiWindup::None => st.xi += c.ki * cfg.ts_s * err_meas,
                    AntiWindup::Clamping => {
                        let push = c.ki * err_meas;
                        if !((u > hi && push > 0.0) || (u < lo && push < 0.0)) {
                            st.xi += c.ki * cfg.ts_s * err_meas;
                        }
                    }
                    AntiWindup::BackCalculation { tt_s } => {
                        st.xi += cfg.ts_s * (c.ki * err_meas + (usat - u) / tt_s);
                    }
                }
                u
            }
            Drive::OpenFeedforward => r * ff_gain,
            Drive::OpenVoltage(v) => *v.get(k).or(v.last()).unwrap_or(&0.0),
        };
        let mut u = clamp(command, lo, hi);
        if u != command {
            saturated += 1;
        }
        if let Some(q) = &cfg.dac {
            u = q.apply(u);
        }
        for j in 0..m {
            let tj = t + j as f64 * h;
            let pj = if j == 0 {
                pos
            } else {
                let dj = dist.map_or(0.0, |(w, a, ph)| a * (w * tj + ph).sin());
                hgain * (fast.output(u) + dj)
            };
            acc.push(tj, r, pj, u);
            if keep {
                tr.t_s.push(tj);
                tr.reference_um.push(r);
                tr.position_um.push(pj);
                tr.measured_um.push(meas);
                tr.voltage_v.push(u);
                tr.command_v.push(command);
                tr.error_um.push(r - pj);
            }
            fast.advance(u);
        }
        u_prev = u;
    }
    if acc.diverged {
        return Err(ControlError::BadModel(
            "the simulation diverged (non-finite position): the loop is unstable and unbounded"
                .into(),
        ));
    }
    let metrics = acc.finish(saturated, n_ctrl);
    Ok((keep.then_some(tr), metrics))
}

/// The closed loop with ideal converters and no noise, metrics only: the same arithmetic
/// as the general loop in [`run`], with everything in locals.
fn fast_closed_loop(
    plant: &FastPlant,
    c: &Pid,
    cfg: &LoopConfig,
    reference: &Reference,
    opts: &StepInfoOptions,
    n: usize,
) -> Result<RunMetrics> {
    // Dispatch on the number of blocks in use, so that the block loops unroll exactly.
    match plant.blocks {
        0 | 1 => fast_closed_loop_n::<1>(plant, c, cfg, reference, opts, n),
        2 => fast_closed_loop_n::<2>(plant, c, cfg, reference, opts, n),
        3 => fast_closed_loop_n::<3>(plant, c, cfg, reference, opts, n),
        _ => fast_closed_loop_n::<MAX_BLOCKS>(plant, c, cfg, reference, opts, n),
    }
}

fn fast_closed_loop_n<const NB: usize>(
    plant: &FastPlant,
    c: &Pid,
    cfg: &LoopConfig,
    reference: &Reference,
    opts: &StepInfoOptions,
    n: usize,
) -> Result<RunMetrics> {
    c.validate()?;
    let ts = cfg.ts_s;
    let hgain = cfg.sensor_gain;
    let (lo, hi) = cfg.u_limits_v.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let denom = c.tf_s + ts;
    let (da, db) = (c.tf_s / denom, c.kd / denom);
    let (kp, ki_ts) = (c.kp, c.ki * ts);
    let on_meas = c.derivative_on == DerivativeOn::Measurement;
    let (a, b, cc, dd) = (plant.a, plant.b, plant.c, plant.d);
    let mut x = [0.0f64; 2 * MAX_BLOCKS];
    let (mut xi, mut dstate, mut sig_prev) = (0.0f64, 0.0f64, 0.0f64);
    let mut u_prev = 0.0f64;
    let mut acc = Acc::new(reference, opts, n, ts);
    let mut step_acc = acc.step.take();
    let (tail_start, skip) = (acc.tail_start, acc.skip);
    let (mut iae, mut ise, mut tail_sum, mut max_err) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut u_max, mut u_min) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut saturated = 0usize;
    let step = match reference {
        Reference::Step { amplitude_um, t0_s } => Some((*amplitude_um, *t0_s)),
        _ => None,
    };
    for k in 0..n {
        let t = k as f64 * ts;
        let r = match step {
            Some((amp, t0)) => {
                if t >= t0 {
                    amp
                } else {
                    0.0
                }
            }
            None => reference.at(t, k),
        };
        let mut y = dd * u_prev;
        for i in 0..NB {
            y += cc[i][0] * x[2 * i] + cc[i][1] * x[2 * i + 1];
        }
        let pos = hgain * y;
        let e = r - pos;
        if c.kd != 0.0 {
            let sig = if on_meas { -pos } else { e };
            if k == 0 && on_meas {
                sig_prev = sig;
            }
            dstate = da * dstate + db * (sig - sig_prev);
            sig_prev = sig;
        }
        let command = kp * e + xi + dstate;
        let usat = clamp(command, lo, hi);
        match c.anti_windup {
            AntiWindup::None => xi += ki_ts * e,
            AntiWindup::Clamping => {
                let push = c.ki * e;
                if !((command > hi && push > 0.0) || (command < lo && push < 0.0)) {
                    xi += ki_ts * e;
                }
            }
            AntiWindup::BackCalculation { tt_s } => xi += ts * (c.ki * e + (usat - command) / tt_s),
        }
        if usat != command {
            saturated += 1;
        }
        iae += e.abs();
        ise += e * e;
        if k >= tail_start {
            tail_sum += pos;
        }
        if k >= skip && e.abs() > max_err {
            max_err = e.abs();
        }
        if usat > u_max {
            u_max = usat;
        }
        if usat < u_min {
            u_min = usat;
        }
        if let Some(s) = step_acc.as_mut() {
            s.push(t, pos);
        }
        for i in 0..NB {
            let (x0, x1) = (x[2 * i], x[2 * i + 1]);
            x[2 * i] = a[i][0] * x0 + a[i][1] * x1 + b[i][0] * usat;
            x[2 * i + 1] = a[i][2] * x0 + a[i][3] * x1 + b[i][1] * usat;
        }
        u_prev = usat;
    }
    // A non-finite position makes the sums non-finite: one check at the end suffices.
    if !(iae.is_finite() && ise.is_finite() && tail_sum.is_finite()) {
        return Err(ControlError::BadModel(
            "the simulation diverged (non-finite position): the loop is unstable and unbounded"
                .into(),
        ));
    }
    acc.k = n;
    acc.iae = iae;
    acc.ise = ise;
    acc.tail_sum = tail_sum;
    acc.max_err = max_err;
    acc.u_max = u_max;
    acc.u_min = u_min;
    acc.last_r = reference.at((n - 1) as f64 * ts, n - 1);
    acc.step = step_acc;
    Ok(acc.finish(saturated, n))
}

/// `x` limited to `[lo, hi]` (lo <= hi checked once, outside the loop).
#[inline(always)]
fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if x > hi {
        hi
    } else if x < lo {
        lo
    } else {
        x
    }
}

fn filter_step(c: &[f64], d: &[f64], z: &mut [f64], e: f64) -> f64 {
    // y = (c/d) e, direct form II transposed; c[0] = d[0] = 1.
    let n = z.len();
    let cc = |i: usize| c.get(i).copied().unwrap_or(0.0);
    let dd = |i: usize| d.get(i).copied().unwrap_or(0.0);
    let y = cc(0) * e + z.first().copied().unwrap_or(0.0);
    for i in 0..n {
        let next = if i + 1 < n { z[i + 1] } else { 0.0 };
        z[i] = next + cc(i + 1) * e - dd(i + 1) * y;
    }
    y
}

/// Step metrics computed on the fly, with exactly the definitions of
/// [`crate::stepinfo::step_info`] (checked by a test). Internal "not yet" markers are
/// NaN; the public result uses `Option`.
struct StepAcc {
    t_step: f64,
    y0: f64,
    yf: f64,
    change: f64,
    sign: f64,
    lo_level: f64,
    hi_level: f64,
    band: f64,
    settling_pct: f64,
    started: bool,
    first_t: f64,
    prev_t: f64,
    prev_y: f64,
    n_after: usize,
    t_lo: f64,
    t_hi: f64,
    last_out: (f64, f64),
    after_out: (f64, f64),
    any_out: bool,
    last_was_out: bool,
    peak: f64,
    peak_t: f64,
    max_along: f64,
    min_along: f64,
}

impl StepAcc {
    fn new(t_step: f64, y0: f64, yf: f64, opts: &StepInfoOptions) -> StepAcc {
        let change = yf - y0;
        let (lo, hi) = opts.rise_limits_pct;
        StepAcc {
            t_step,
            y0,
            yf,
            change,
            sign: change.signum(),
            lo_level: y0 + change * lo / 100.0,
            hi_level: y0 + change * hi / 100.0,
            band: opts.settling_pct / 100.0 * change.abs(),
            settling_pct: opts.settling_pct,
            started: false,
            first_t: f64::NAN,
            prev_t: f64::NAN,
            prev_y: f64::NAN,
            n_after: 0,
            t_lo: f64::NAN,
            t_hi: f64::NAN,
            last_out: (f64::NAN, f64::NAN),
            after_out: (f64::NAN, f64::NAN),
            any_out: false,
            last_was_out: false,
            peak: 0.0,
            peak_t: 0.0,
            max_along: f64::NEG_INFINITY,
            min_along: f64::INFINITY,
        }
    }

    #[inline(always)]
    fn cross(&self, t: f64, y: f64, level: f64) -> f64 {
        if self.n_after == 0 {
            return t;
        }
        let (t0, y0) = (self.prev_t, self.prev_y);
        let frac = if y != y0 {
            (level - y0) / (y - y0)
        } else {
            1.0
        };
        t0 + frac.clamp(0.0, 1.0) * (t - t0)
    }

    #[inline(always)]
    fn push(&mut self, t: f64, y: f64) {
        if !self.started {
            if t < self.t_step {
                return;
            }
            self.started = true;
            self.first_t = t;
        }
        if self.t_hi.is_nan() {
            if self.t_lo.is_nan() && self.sign * (y - self.lo_level) >= 0.0 {
                self.t_lo = self.cross(t, y, self.lo_level);
            }
            if self.sign * (y - self.hi_level) >= 0.0 {
                self.t_hi = self.cross(t, y, self.hi_level);
            }
        }
        let e = (y - self.yf).abs();
        if self.last_was_out {
            self.after_out = (t, e);
        }
        self.last_was_out = e > self.band;
        if self.last_was_out {
            self.last_out = (t, e);
            self.any_out = true;
        }
        let along = self.sign * (y - self.y0);
        let dev = along.abs();
        if dev > self.peak {
            self.peak = dev;
            self.peak_t = t;
        }
        if along > self.max_along {
            self.max_along = along;
        }
        if along < self.min_along {
            self.min_along = along;
        }
        self.prev_t = t;
        self.prev_y = y;
        self.n_after += 1;
    }

    fn finish(&self) -> Option<StepInfo> {
        if self.n_after < 2 {
            return None;
        }
        let opt = |v: f64| if v.is_nan() { None } else { Some(v) };
        let settling_time_s = if !self.any_out {
            Some(self.first_t - self.t_step)
        } else if self.last_was_out {
            None
        } else {
            let ((t0, e0), (t1, e1)) = (self.last_out, self.after_out);
            let frac = if e0 != e1 {
                ((e0 - self.band) / (e0 - e1)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            Some(t0 + frac * (t1 - t0) - self.t_step)
        };
        let c = self.change.abs();
        Some(StepInfo {
            rise_time_s: match (opt(self.t_lo), opt(self.t_hi)) {
                (Some(a), Some(b)) => Some(b - a),
                _ => None,
            },
            rise_time_0_s: opt(self.t_hi).map(|b| b - self.t_step),
            settling_time_s,
            settling_pct: self.settling_pct,
            overshoot_pct: ((self.max_along - c) / c * 100.0).max(0.0),
            undershoot_pct: (-self.min_along / c * 100.0).max(0.0),
            peak: self.peak,
            peak_time_s: self.peak_t - self.t_step,
            final_value: self.yf,
        })
    }
}

/// Run metrics accumulated sample by sample.
struct Acc {
    h: f64,
    total: usize,
    k: usize,
    tail_start: usize,
    skip: usize,
    iae: f64,
    ise: f64,
    tail_sum: f64,
    last_r: f64,
    max_err: f64,
    u_max: f64,
    u_min: f64,
    step: Option<StepAcc>,
    diverged: bool,
}

impl Acc {
    fn new(reference: &Reference, opts: &StepInfoOptions, total: usize, h: f64) -> Acc {
        let step =
            match reference {
                Reference::Step { amplitude_um, t0_s } if *amplitude_um != 0.0 => Some(
                    StepAcc::new(*t0_s, 0.0, opts.final_value.unwrap_or(*amplitude_um), opts),
                ),
                _ => None,
            };
        let tail = (total / 20).max(1);
        Acc {
            h,
            total,
            k: 0,
            tail_start: total - tail,
            skip: total / 10,
            iae: 0.0,
            ise: 0.0,
            tail_sum: 0.0,
            last_r: 0.0,
            max_err: 0.0,
            u_max: f64::NEG_INFINITY,
            u_min: f64::INFINITY,
            step,
            diverged: false,
        }
    }

    #[inline(always)]
    fn push(&mut self, t: f64, r: f64, y: f64, u: f64) {
        if !y.is_finite() {
            self.diverged = true;
        }
        let e = r - y;
        self.iae += e.abs();
        self.ise += e * e;
        if self.k >= self.tail_start {
            self.tail_sum += y;
        }
        if self.k >= self.skip {
            self.max_err = self.max_err.max(e.abs());
        }
        if u > self.u_max {
            self.u_max = u;
        }
        if u < self.u_min {
            self.u_min = u;
        }
        self.last_r = r;
        if let Some(s) = self.step.as_mut() {
            s.push(t, y);
        }
        self.k += 1;
    }

    fn finish(&self, saturated: usize, n_ctrl: usize) -> RunMetrics {
        let tail = (self.total - self.tail_start) as f64;
        RunMetrics {
            step: self.step.as_ref().and_then(|s| s.finish()),
            steady_state_error_um: self.last_r - self.tail_sum / tail,
            u_max_v: self.u_max,
            u_min_v: self.u_min,
            saturation_fraction: saturated as f64 / n_ctrl as f64,
            iae_um_s: self.iae * self.h,
            ise_um2_s: self.ise * self.h,
            max_abs_error_um: self.max_err,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn online_step_metrics_equal_step_info() {
        // A lightly damped second-order response with overshoot and ringing.
        let h = 1e-3;
        let t: Vec<f64> = (0..20_000).map(|k| k as f64 * h).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                if t < 0.5 {
                    0.0
                } else {
                    1.0 - (-(t - 0.5) * 0.8).exp() * (6.0 * (t - 0.5)).cos()
                }
            })
            .collect();
        let opts = StepInfoOptions {
            final_value: Some(1.0),
            settling_pct: 5.0,
            ..Default::default()
        };
        let want = step_info(&t, &y, 0.5, 0.0, &opts).unwrap();
        let mut acc = StepAcc::new(0.5, 0.0, 1.0, &opts);
        for (a, b) in t.iter().zip(&y) {
            acc.push(*a, *b);
        }
        assert_eq!(acc.finish().unwrap(), want);
    }
}
