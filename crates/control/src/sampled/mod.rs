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
//! The amplifier's voltage noise (white at `P`'s input) is drawn through `P` from its own
//! stream and added to the plant's output ([`amplifier`]).

use plant::Ss;
use plant::hysteresis::Hysteresis;
use plant::signal::{Iir, Rng};
use serde::{Deserialize, Serialize};

use crate::discrete::{DiscretePid, PidState};
use crate::error::{ControlError, Result};
use crate::pid::Pid;
use crate::reference::Reference;
use crate::stepinfo::StepInfoOptions;

pub mod amplifier;
mod blocked;
mod check;
mod discrete_plant;
mod fast;
pub mod general;
mod inputs;
pub mod margins;
mod metrics;
mod quantizer;
mod status;
mod trace;

use check::check_run;
use discrete_plant::FastPlant;
use fast::fast_closed_loop;
use metrics::Acc;
pub use quantizer::Quantizer;
pub use status::{Divergence, RunMetrics, RunStatus};
pub(crate) use trace::{Kept, simulate_into};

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
    /// Closed loop with a general controller's law `u = Cr r - Cy y` ([`crate::controller`]);
    /// no anti-windup (the command is clamped, the states run on).
    General(Box<crate::controller::Controller>),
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
    /// Amplifier voltage noise (V/sqrt(Hz) one-sided, white at the plant input; [`amplifier`]).
    #[serde(default)]
    pub amplifier_v_per_rthz: Option<f64>,
    /// Seed of the disturbance and noise.
    pub seed: u64,
    /// Feedforward voltage added to the controller's command before the saturation, one
    /// sample per controller period (the last held after its end): a model inverse or a
    /// learned input previewed from a known reference.
    pub feedforward_v: Option<Vec<f64>>,
    /// Rate-independent hysteresis (and creep) between the applied voltage and the
    /// linear plant, stepped once per controller period (the voltage is held over it):
    /// the Hammerstein chain of `plant::hysteresis`. Its creep lags must be discretised
    /// at `ts_s`.
    #[serde(skip)]
    pub hysteresis: Option<Hysteresis>,
    /// A repetitive controller ([`crate::scan::repetitive`]), stepped once per controller
    /// period with the measured error; its output is added to the error (the reference)
    /// the law sees, `u = C (e + RC e)`, before the limits. A recorded voltage ignores it.
    #[serde(skip)]
    pub repetitive: Option<crate::scan::Repetitive>,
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
            amplifier_v_per_rthz: None,
            seed: 1,
            feedforward_v: None,
            hysteresis: None,
            repetitive: None,
        }
    }

    /// Check the configuration.
    pub fn validate(&self) -> Result<()> {
        if !self.plant.timebase.is_continuous() {
            let tb = &self.plant.timebase;
            let msg = format!("the loop needs a continuous plant, got a {tb} one");
            return Err(ControlError::BadModel(msg));
        }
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
        if let Some(ff) = &self.feedforward_v {
            if ff.is_empty() {
                return Err(ControlError::BadSignal(
                    "the feedforward has no samples".into(),
                ));
            }
            if let Some(i) = ff.iter().position(|x| !x.is_finite()) {
                return Err(ControlError::BadSignal(format!(
                    "feedforward sample {i} is {}",
                    ff[i]
                )));
            }
        }
        if let Some(h) = &self.hysteresis {
            h.validate()
                .map_err(|e| ControlError::BadModel(format!("hysteresis: {e}")))?;
            if let Some(c) = &h.creep {
                if (c.ts_s() - self.ts_s).abs() > 1e-9 * self.ts_s {
                    return Err(ControlError::InvalidParameter {
                        name: "hysteresis",
                        reason: format!(
                            "creep discretised at {} s, the loop runs at {} s",
                            c.ts_s(),
                            self.ts_s
                        ),
                    });
                }
            }
        }
        if let Some(n) = &self.noise {
            if !(n.sd_um >= 0.0) || n.c.first() != Some(&1.0) || n.d.first() != Some(&1.0) {
                return Err(ControlError::InvalidParameter {
                    name: "noise",
                    reason: "sd must be >= 0 and C, D must start with 1".into(),
                });
            }
        }
        self.amplifier_v_per_rthz
            .map_or(Ok(()), amplifier::check_level)?;
        Ok(())
    }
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
        Kept::default(),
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
    let (trace, m) = run(
        cfg,
        drive,
        reference,
        duration_s,
        opts,
        true,
        true,
        Kept::default(),
    )?;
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
    Ok(run(
        cfg,
        drive,
        reference,
        duration_s,
        opts,
        false,
        true,
        Kept::default(),
    )?
    .1)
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
    Ok(run(
        cfg,
        drive,
        reference,
        duration_s,
        opts,
        false,
        false,
        Kept::default(),
    )?
    .1)
}

/// How the drive computes the command: the discrete law, a feedforward gain or a
/// recorded voltage.
enum Law<'a> {
    Closed(DiscretePid),
    General(Box<crate::controller::StateSpace2>),
    Feedforward(f64),
    Voltage(&'a [f64]),
}

impl<'a> Law<'a> {
    fn new(cfg: &LoopConfig, drive: &'a Drive) -> Result<Law<'a>> {
        match drive {
            Drive::Closed(c) => Ok(Law::Closed(DiscretePid::new(c, cfg.ts_s)?)),
            Drive::General(c) => Ok(Law::General(Box::new(general::realise(c, cfg.ts_s)?))),
            Drive::OpenFeedforward => {
                let k = cfg
                    .plant
                    .dcgain()
                    .map(|g| g * cfg.sensor_gain)
                    .filter(|g| *g != 0.0 && g.is_finite())
                    .ok_or_else(|| {
                        ControlError::BadModel(
                            "open-loop feedforward needs a plant with a finite, nonzero DC gain"
                                .into(),
                        )
                    })?;
                Ok(Law::Feedforward(1.0 / k))
            }
            Drive::OpenVoltage(v) => {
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
                Ok(Law::Voltage(v))
            }
        }
    }
}

/// The disturbance's angular frequency, peak and phase: the first draws of `Rng::new(cfg.seed)`.
pub fn draw_disturbance(cfg: &LoopConfig, rng: &mut Rng) -> Option<(f64, f64, f64)> {
    cfg.disturbance.map(|d| {
        let f = d.freq_hz.0 + (d.freq_hz.1 - d.freq_hz.0) * rng.uniform();
        let amp = (d.amplitude_mean_um + d.amplitude_sd_um * rng.normal()).max(0.0);
        let phase = 2.0 * std::f64::consts::PI * rng.uniform();
        (2.0 * std::f64::consts::PI * f, amp, phase)
    })
}

/// One run, its step metrics against the run's final value unless `opts` gives one
/// (see [`metrics::with_final_value`]); a kept trace fills `buf`'s columns.
#[allow(clippy::too_many_arguments)]
fn run(
    cfg: &LoopConfig,
    drive: &Drive,
    reference: &Reference,
    duration_s: f64,
    opts: &StepInfoOptions,
    keep: bool,
    allow_fast: bool,
    buf: Kept,
) -> Result<(Option<Trace>, RunMetrics)> {
    let mut buf = Some(buf);
    metrics::with_final_value(reference, opts, |o| {
        let buf = buf.take().unwrap_or_default();
        run_once(cfg, drive, reference, duration_s, o, keep, allow_fast, buf)
    })
}

#[allow(clippy::too_many_arguments)]
fn run_once(
    cfg: &LoopConfig,
    drive: &Drive,
    reference: &Reference,
    duration_s: f64,
    opts: &StepInfoOptions,
    keep: bool,
    allow_fast: bool,
    buf: Kept,
) -> Result<(Option<Trace>, RunMetrics)> {
    let n_ctrl = check_run(cfg, reference, duration_s, opts, keep)?;
    let m = cfg.oversample;
    let h = cfg.ts_s / m as f64;
    let mut fast = FastPlant::new(&cfg.plant, h)?;
    let law = Law::new(cfg, drive)?;

    // The common case (closed loop, ideal converters, no noise, controller-rate trace,
    // metrics only) goes through a tight loop with the same arithmetic; a test checks
    // that both paths give identical metrics. A run that diverged there is run again
    // through the general loop, which finds where.
    let plain = cfg.feedforward_v.is_none() && cfg.hysteresis.is_none();
    let plain = plain && cfg.repetitive.is_none() && cfg.amplifier_v_per_rthz.is_none();
    if let (Law::Closed(c), false, 1, true, None, None, None, None, None, None) = (
        &law,
        keep,
        m,
        plain,
        &cfg.dac,
        &cfg.decoder,
        &cfg.adc,
        &cfg.disturbance,
        &cfg.noise,
        &fast.dense,
    ) {
        if allow_fast {
            if let Some(metrics) = fast_closed_loop(&fast, c, cfg, reference, opts, n_ctrl) {
                return Ok((None, metrics));
            }
            fast = FastPlant::new(&cfg.plant, h)?;
        }
    }
    let mut buf = Some(buf);
    let mut kept = || keep.then(|| buf.take().unwrap_or_default().reuse(n_ctrl * m));
    let amp = amplifier::AmplifierDraw::of(cfg, h)?;
    let blocked = (allow_fast && blocked::applies(cfg, &fast))
        .then(|| {
            blocked::run(
                &fast,
                &law,
                cfg,
                reference,
                opts,
                n_ctrl,
                kept(),
                amp.clone(),
            )
        })
        .flatten();
    let (tr, acc, saturated, diverged) = blocked.unwrap_or_else(|| {
        general_loop(&mut fast, &law, cfg, reference, opts, n_ctrl, kept(), amp)
    });
    let mut metrics = acc.finish(saturated, n_ctrl);
    if let Some(d) = diverged {
        metrics.status = RunStatus::Diverged(d);
    }
    Ok((keep.then_some(tr), metrics))
}

/// The loop in every configuration: converters, disturbance, noise, oversampled trace.
/// `amp` draws the amplifier noise's share of the position at each output sample.
#[allow(clippy::too_many_arguments)]
fn general_loop(
    fast: &mut FastPlant,
    law: &Law<'_>,
    cfg: &LoopConfig,
    reference: &Reference,
    opts: &StepInfoOptions,
    n_ctrl: usize,
    kept: Option<Kept>,
    mut amp: Option<amplifier::AmplifierDraw>,
) -> (Trace, Acc, usize, Option<Divergence>) {
    let mut tr = kept.map(|k| k.trace);
    let m = cfg.oversample;
    let h = cfg.ts_s / m as f64;
    let hgain = cfg.sensor_gain;
    let mut rng = Rng::new(cfg.seed);
    let dist = draw_disturbance(cfg, &mut rng);
    // Sensor noise: the innovation's sd and the filter C/D at rest.
    let mut noise = cfg.noise.as_ref().map(|n| (n.sd_um, Iir::new(&n.c, &n.d)));
    let total = n_ctrl * m;
    let mut acc = Acc::new(reference, opts, total, h);
    let mut st = PidState::default();
    let mut gst = match law {
        Law::General(g) => g.rest(),
        _ => Default::default(),
    };
    // The hysteresis chain's state; `w_prev` is what the linear plant was last driven by.
    let mut hyst = cfg.hysteresis.as_ref().map(|h| (h, h.rest()));
    let mut w_prev = 0.0;
    let ff = cfg.feedforward_v.as_deref();
    let mut rc = cfg.repetitive.as_ref().map(|f| f.start());
    let mut saturated = 0usize;
    let mut diverged = None;
    let (lo, hi) = cfg.u_limits_v.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    // With a DAC the limits are its levels inside them, so that they hold after it.
    let (lo, hi) = cfg.dac.map_or((lo, hi), |q| q.levels_within(lo, hi));
    for k in 0..n_ctrl {
        let t = k as f64 * cfg.ts_s;
        let r = reference.at(t, k);
        let d_um = dist.map_or(0.0, |(w, a, ph)| a * (w * t + ph).sin());
        let pos = hgain * amplifier::add(&mut amp, fast.output(w_prev) + d_um);
        let mut meas = pos;
        if let Some((sd_um, iir)) = &mut noise {
            meas += iir.step(*sd_um * rng.normal());
        }
        if let Some(q) = &cfg.decoder {
            meas = q.apply(meas);
        }
        if let Some(q) = &cfg.adc {
            meas = q.apply(meas);
        }
        let uff = ff.map_or(0.0, |v| *v.get(k).or(v.last()).unwrap_or(&0.0));
        let r_c = rc.as_mut().map_or(r, |s| r + s.step(r - meas));
        let command = uff
            + match law {
                Law::Closed(c) => {
                    c.step(&mut st, k == 0, r_c - meas, meas, lo - uff, hi - uff)
                        .0
                }
                Law::General(g) => g.step(&mut gst, r_c, meas),
                Law::Feedforward(g) => r_c * g,
                Law::Voltage(v) => *v.get(k).or(v.last()).unwrap_or(&0.0),
            };
        let mut u = clamp(command, lo, hi);
        if u != command {
            saturated += 1;
        }
        if let Some(q) = &cfg.dac {
            u = clamp(q.apply(u), lo, hi);
        }
        let w = hyst.as_mut().map_or(u, |(h, s)| h.step(s, u));
        for j in 0..m {
            let tj = t + j as f64 * h;
            let pj = if j == 0 {
                pos
            } else {
                let dj = dist.map_or(0.0, |(w, a, ph)| a * (w * tj + ph).sin());
                hgain * amplifier::add(&mut amp, fast.output(w) + dj)
            };
            if !pj.is_finite() && diverged.is_none() {
                diverged = Some(Divergence {
                    sample: k * m + j,
                    t_s: tj,
                    position_um: pj,
                });
            }
            acc.push(tj, r, pj, u);
            if let Some(tr) = &mut tr {
                tr.push(tj, r, pj, meas, u, command);
            }
            fast.advance(w);
        }
        w_prev = w;
    }
    (tr.unwrap_or_default(), acc, saturated, diverged)
}

/// `x` limited to `[lo, hi]` (lo <= hi checked once, outside the loop).
#[inline(always)]
pub(super) fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if x > hi {
        hi
    } else if x < lo {
        lo
    } else {
        x
    }
}
