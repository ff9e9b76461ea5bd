//! The loop report: everything `piezoctl analyze` and `tune` say about a plant under a
//! controller, as one library call ([`LoopReport::of`], [`analyze_loop`]).
//!
//! On a model: poles and zeros (thesis Table 4.2), DC gain, every gain and phase
//! crossover with its margin, delay margin, Ms, Mt, closed-loop poles, bandwidth and
//! resonant peak ([`crate::margins`]), the root locus's imaginary-axis crossings
//! ([`crate::rootlocus`]), and with a controller the step of the continuous loop and of
//! the sampled-data loop at the voltage limits and converters ([`crate::sampled`]). On a
//! measured frequency response of `H P` the margins come from the data
//! ([`open_loop_frf`], [`crate::margins::margins_frf`]) and the root locus is left out.

use num_complex::Complex64;
use plant::{Frf, Mode, Ss, Timebase, Zpk};
use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};
use crate::freqgrid::GridOptions;
use crate::loops::{Cut, closed_loop_ss, open_loop};
use crate::margins::{Margins, margins_frf, margins_with};
use crate::pid::{DerivativeOn, Pid, StandardForm};
use crate::reference::Reference;
use crate::rootlocus::{AxisCrossing, axis_crossings};
use crate::sampled::margins::{SampledLoop, SampledMargins, instability, sampled_margins};
use crate::sampled::{Drive, LoopConfig, Quantizer, RunMetrics, Trace, simulate};
use crate::stepinfo::{StepInfo, StepInfoOptions, step_info};

/// The plant side of the loop: the model `P` (volts to micrometres), the sensor gain
/// `H`, the voltage limits and the converters (the rig of a plant file).
#[derive(Debug, Clone, PartialEq)]
pub struct LoopPlant {
    /// Name of the plant.
    pub name: String,
    /// Where it came from (a file name, or a note).
    pub source: String,
    /// Whether `P` includes the amplifier (`A G`) or is the actuator alone (`G`).
    pub amplifier: bool,
    /// `P`.
    pub p: Zpk,
    /// Its state space.
    pub p_ss: Ss,
    /// Sensor gain `H` (thesis: -1).
    pub sensor_gain: f64,
    /// Voltage limits of the sampled loop (V).
    pub u_limits_v: (f64, f64),
    /// DAC, displacement decoder and ADC of the sampled loop.
    pub converters: [Option<Quantizer>; 3],
}

impl LoopPlant {
    /// The sampled-data loop of this plant at period `ts_s`, at its voltage limits and
    /// converters, with no disturbance or noise (the step metrics are deterministic).
    pub fn loop_config(&self, ts_s: f64) -> LoopConfig {
        let [dac, decoder, adc] = self.converters;
        LoopConfig {
            dac,
            decoder,
            adc,
            ..LoopConfig::ideal(
                self.p_ss.clone(),
                self.sensor_gain,
                ts_s,
                Some(self.u_limits_v),
            )
        }
    }

    /// The loop `H P` under a unit controller.
    pub fn hp(&self) -> Zpk {
        self.p.scaled(self.sensor_gain)
    }
}

/// How the report is made.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportOptions {
    /// Where the loop is cut for the margins.
    pub cut: Cut,
    /// The model's frequency grid.
    pub grid: GridOptions,
    /// Step size of the step tests (um).
    pub step_um: f64,
    /// Controller period of the sampled-data loop (s).
    pub ts_s: f64,
    /// Length of the step tests (s); `None`: 2 / bandwidth, between 5 ms and 2 s.
    pub duration_s: Option<f64>,
}

/// A pole or zero as thesis Table 4.2 lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeRow {
    /// Real part (rad/s).
    pub re: f64,
    /// Imaginary part (rad/s).
    pub im: f64,
    /// Natural frequency (Hz).
    pub f_hz: f64,
    /// Damping ratio.
    pub damping: f64,
}

fn rows(modes: &[Mode]) -> Vec<ModeRow> {
    modes
        .iter()
        .map(|m| ModeRow {
            re: m.s.re,
            im: m.s.im,
            f_hz: m.f_hz,
            damping: m.damping,
        })
        .collect()
}

/// The plant as analysed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantSummary {
    /// Name in the file.
    pub name: String,
    /// Where it came from.
    pub source: String,
    /// Whether the amplifier is part of the loop.
    pub amplifier: bool,
    /// Sensor gain H.
    pub sensor_gain: f64,
    /// Poles of P.
    pub poles: Vec<ModeRow>,
    /// Zeros of P.
    pub zeros: Vec<ModeRow>,
    /// DC gain of H P (um/V).
    pub dc_gain_um_per_v: Option<f64>,
    /// DC gain of P in dB.
    pub dc_gain_db: Option<f64>,
    /// Whether P is stable.
    pub stable: bool,
}

impl PlantSummary {
    /// Poles, zeros and DC gain of `lp`.
    pub fn of(lp: &LoopPlant) -> PlantSummary {
        let dc = lp.p.dcgain().filter(|g| g.is_finite());
        PlantSummary {
            name: lp.name.clone(),
            source: lp.source.clone(),
            amplifier: lp.amplifier,
            sensor_gain: lp.sensor_gain,
            poles: rows(&lp.p.pole_modes()),
            zeros: rows(&lp.p.zero_modes()),
            dc_gain_um_per_v: dc.map(|g| g * lp.sensor_gain),
            dc_gain_db: dc.map(|g| 20.0 * g.abs().log10()),
            stable: lp.p.is_stable(),
        }
    }
}

/// A controller with both forms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerSummary {
    /// Name.
    pub name: String,
    /// Parallel form.
    pub pid: Pid,
    /// Standard form (`None` when kp = 0).
    pub standard: Option<StandardForm>,
}

/// The step tests.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepReport {
    /// Step size (um).
    pub step_um: f64,
    /// Controller period (s).
    pub ts_s: f64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Voltage limits (V).
    pub u_limits_v: (f64, f64),
    /// The converters the sampled-data loop modelled: DAC (V), displacement decoder
    /// and ADC (um); `None` where ideal.
    pub dac: Option<Quantizer>,
    /// See `dac`.
    pub decoder: Option<Quantizer>,
    /// See `dac`.
    pub adc: Option<Quantizer>,
    /// Metrics of the sampled-data loop (its `status` says whether it diverged).
    pub metrics: RunMetrics,
    /// Step metrics of the continuous loop with no limits or converters (the thesis's
    /// definition), sampled exactly on a fine grid; `None` when the closed loop is
    /// unstable.
    pub continuous: Option<StepInfo>,
}

/// Everything the report finds for one loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopReport {
    /// The plant.
    pub plant: PlantSummary,
    /// The controller (`None`: unit gain).
    pub controller: Option<ControllerSummary>,
    /// Where the loop was cut.
    pub cut: Cut,
    /// In words.
    pub cut_description: String,
    /// Whether the margins come from measured data.
    pub from_measured_frf: bool,
    /// The margins.
    pub margins: Margins,
    /// Root-locus imaginary-axis crossings of 1 + K L = 0 (models only).
    pub root_locus: Vec<AxisCrossing>,
    /// The loop that runs: the ZOH plant under the discrete law at the controller period,
    /// analysed in the z domain (models only; [`crate::sampled::margins`]).
    pub sampled: Option<SampledMargins>,
    /// The step tests (with a controller).
    pub step: Option<StepReport>,
}

impl LoopReport {
    /// A warning for an unstable open-loop plant: feedback makes sense (and may
    /// stabilise it), so the loop is analysed and the verdict decides; `None` for a
    /// stable plant.
    pub fn unstable_plant_warning(&self) -> Option<String> {
        let p = &self.plant;
        if p.stable {
            return None;
        }
        let rhp = p.poles.iter().filter(|m| m.re >= 0.0).count();
        Some(format!(
            "the plant {} is unstable in open loop ({rhp} pole(s) in the closed right half \
             plane): only feedback can hold it, and only the loop's verdict says whether it does",
            p.source
        ))
    }

    /// Why the loop is unstable, in words (`None`: the sampled loop is stable and its
    /// step stayed finite). The sampled loop decides: it is the one that runs.
    pub fn instability(&self) -> Option<String> {
        instability(
            self.sampled.as_ref().map(|s| &s.closed_loop),
            self.step.as_ref().map(|s| &s.metrics.status),
        )
    }
}

/// The report with the curves it was made from (for plots).
#[derive(Debug, Clone)]
pub struct LoopAnalysis {
    /// The report.
    pub report: LoopReport,
    /// The loop model `L` (on a model).
    pub l: Option<Zpk>,
    /// The measured loop `L` (on a frequency response).
    pub l_frf: Option<Frf>,
    /// The sampled step's trace (with a controller).
    pub trace: Option<Trace>,
    /// The sampled loop the `sampled` margins are of (models only), for its response.
    pub sampled_loop: Option<SampledLoop>,
}

impl LoopReport {
    /// The report of `lp` under `controller` (name and law; `None`: the unit gain), on
    /// the model or, with `frf`, on the measured response of `H P`.
    pub fn of(
        lp: &LoopPlant,
        controller: Option<(&str, Pid)>,
        frf: Option<&Frf>,
        opts: &ReportOptions,
    ) -> Result<LoopReport> {
        Ok(analyze_loop(lp, controller, frf, opts)?.report)
    }
}

/// Whether the loop of `pid` cut at `cut` is a product of a measured `H P` and the
/// controller (not with the derivative on the measurement cut at the error).
pub fn measured_cut_applies(pid: &Pid, cut: Cut) -> bool {
    !(pid.derivative_on == DerivativeOn::Measurement && pid.kd != 0.0 && cut == Cut::Error)
}

/// The measured open loop `L = C H P` from a measured `H P`, cut as `cut` says. With the
/// derivative on the measurement only the cut at the plant input is a product of the
/// data and the controller.
pub fn open_loop_frf(hp: &Frf, pid: &Pid, cut: Cut) -> Result<Frf> {
    if !measured_cut_applies(pid, cut) {
        return Err(ControlError::NotApplicable(
            "margins of a measured response with the derivative on the measurement need \
             the loop cut at the plant input"
                .into(),
        ));
    }
    let c = pid.to_zpk();
    let h: Vec<Complex64> = hp
        .f_hz
        .iter()
        .zip(&hp.h)
        .map(|(&f, &p)| c.eval(Complex64::new(0.0, 2.0 * std::f64::consts::PI * f)) * p)
        .collect();
    Ok(Frf::new(hp.f_hz.clone(), h, hp.coherence.clone())?)
}

/// The step of the continuous closed loop `r -> y_m` (no limits, no converters).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContinuousStep {
    /// Step metrics.
    pub info: StepInfo,
    /// `|y(end) - step|` (um).
    pub final_error_um: f64,
    /// Smallest control voltage, the feedthrough at t = 0+ included (V).
    pub u_min_v: f64,
    /// Largest control voltage (V).
    pub u_max_v: f64,
}

/// Step of `step_um` of the continuous loop of `p_ss` under `pid`, sampled exactly on
/// 40 001 points over `duration_s`.
pub fn continuous_step(
    p_ss: &Ss,
    sensor_gain: f64,
    pid: &Pid,
    step_um: f64,
    duration_s: f64,
) -> Result<ContinuousStep> {
    let cl = closed_loop_ss(p_ss, sensor_gain, pid)?;
    let tb = Timebase::Continuous;
    let y = Ss::new(cl.a.clone(), cl.b.clone(), -&cl.c_e, 1.0 - cl.d_e, tb)?;
    let u = Ss::new(cl.a.clone(), cl.b.clone(), cl.c_u.clone(), cl.d_u, tb)?;
    let n = 40_000;
    let dt = duration_s / n as f64;
    let (ry, ru) = (y.step(step_um, dt, n + 1)?, u.step(step_um, dt, n + 1)?);
    let t: Vec<f64> = (0..=n).map(|k| k as f64 * dt).collect();
    // Measured against the loop's final value, its DC gain, as `step_info` / `stepinfo`
    // take it for a system (a P-only loop settles short of the reference).
    let final_value = y
        .dcgain()
        .filter(|g| g.is_finite() && *g != 0.0)
        .map_or(ry[n], |g| g * step_um);
    let opts = StepInfoOptions {
        final_value: Some(final_value),
        ..Default::default()
    };
    let info = step_info(&t, &ry, 0.0, 0.0, &opts)?;
    let u_all = ru.iter().copied().chain([cl.d_u * step_um]);
    let (lo, hi) = u_all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    Ok(ContinuousStep {
        info,
        final_error_um: (ry[n] - step_um).abs(),
        u_min_v: lo,
        u_max_v: hi,
    })
}

/// Step metrics of the continuous loop when it is stable.
fn stable_continuous_step(
    lp: &LoopPlant,
    pid: &Pid,
    step_um: f64,
    duration_s: f64,
) -> Option<StepInfo> {
    let cl = closed_loop_ss(&lp.p_ss, lp.sensor_gain, pid).ok()?;
    if !cl.is_stable().ok()? {
        return None;
    }
    continuous_step(&lp.p_ss, lp.sensor_gain, pid, step_um, duration_s)
        .ok()
        .map(|s| s.info)
}

/// The report and its curves: margins on the model (or on `frf`, the measured `H P`),
/// root locus, closed loop and, with a controller, the step tests.
pub fn analyze_loop(
    lp: &LoopPlant,
    controller: Option<(&str, Pid)>,
    frf: Option<&Frf>,
    opts: &ReportOptions,
) -> Result<LoopAnalysis> {
    let pid = controller.map_or(Pid::pi(1.0, 0.0), |c| c.1);
    let ol = open_loop(&lp.p, lp.sensor_gain, &pid, opts.cut)?;
    let (margins, l_frf) = match frf {
        None => (margins_with(&ol.l, &opts.grid)?, None),
        Some(m) => {
            let l = open_loop_frf(m, &pid, opts.cut)?;
            (margins_frf(&l)?, Some(l))
        }
    };
    let (root_locus, sampled) = if frf.is_none() {
        (
            axis_crossings(&ol.l)?,
            Some(sampled_margins(
                &lp.p_ss,
                lp.sensor_gain,
                &pid,
                opts.cut,
                opts.ts_s,
                &opts.grid,
            )?),
        )
    } else {
        (Vec::new(), None)
    };
    let (step, trace) = match controller {
        None => (None, None),
        Some(_) => {
            let duration = opts.duration_s.unwrap_or_else(|| {
                margins
                    .bandwidth_hz
                    .map_or(0.1, |bw| (2.0 / bw).clamp(5e-3, 2.0))
            });
            let r = Reference::Step {
                amplitude_um: opts.step_um,
                t0_s: 0.0,
            };
            let cfg = lp.loop_config(opts.ts_s);
            let (tr, m) = simulate(&cfg, &Drive::Closed(pid), &r, duration)?;
            let step = StepReport {
                step_um: opts.step_um,
                ts_s: opts.ts_s,
                duration_s: duration,
                u_limits_v: lp.u_limits_v,
                dac: cfg.dac,
                decoder: cfg.decoder,
                adc: cfg.adc,
                metrics: m,
                continuous: stable_continuous_step(lp, &pid, opts.step_um, duration),
            };
            (Some(step), Some(tr))
        }
    };
    let report = LoopReport {
        plant: PlantSummary::of(lp),
        controller: controller.map(|(name, pid)| ControllerSummary {
            name: name.to_string(),
            pid,
            standard: pid.standard(),
        }),
        cut: opts.cut,
        cut_description: opts.cut.describe().to_string(),
        from_measured_frf: frf.is_some(),
        margins,
        root_locus,
        sampled,
        step,
    };
    Ok(LoopAnalysis {
        report,
        l: frf.is_none().then_some(ol.l),
        l_frf,
        trace,
        sampled_loop: match frf {
            None => Some(SampledLoop::new(
                &lp.p_ss,
                lp.sensor_gain,
                &pid,
                opts.cut,
                opts.ts_s,
            )?),
            Some(_) => None,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis_gh() -> LoopPlant {
        let p = plant::thesis::actuator_eq_3_15().to_zpk().unwrap();
        LoopPlant {
            name: "G".into(),
            source: "thesis Eq 3.15".into(),
            amplifier: false,
            p_ss: p.to_ss().unwrap(),
            p,
            sensor_gain: -1.0,
            u_limits_v: (-50.0, 500.0),
            converters: [None; 3],
        }
    }

    fn opts() -> ReportOptions {
        ReportOptions {
            cut: Cut::Error,
            grid: GridOptions::default(),
            step_um: 1.0,
            ts_s: 2e-5,
            duration_s: Some(0.01),
        }
    }

    #[test]
    fn measured_response_of_the_model_gives_the_model_margins() {
        // The model's own H P sampled densely as "measured" data: the phase margin of
        // P control K = 1 on G H agrees with the model's (thesis 4.3: 73.5 deg at
        // 2450 Hz; the model gives 73.44 deg, docs/ and `piezoctl reproduce`).
        let lp = thesis_gh();
        let f: Vec<f64> = (0..4000).map(|i| 100.0 * 1.0015f64.powi(i)).collect();
        let w: Vec<f64> = f.iter().map(|f| 2.0 * std::f64::consts::PI * f).collect();
        let frf = Frf::new(f, lp.hp().freqresp(&w), None).unwrap();
        let model = LoopReport::of(&lp, None, None, &opts()).unwrap();
        let data = LoopReport::of(&lp, None, Some(&frf), &opts()).unwrap();
        let (pm, pd) = (model.margins.phase.unwrap(), data.margins.phase.unwrap());
        // The data are interpolated linearly between points 0.15 % apart, near a resonance.
        assert!(
            (pm.phase_margin_deg - pd.phase_margin_deg).abs() < 0.2,
            "{pm:?} {pd:?}"
        );
        assert!((pm.phase_margin_deg - 73.44).abs() < 0.1, "{pm:?}");
        assert!(data.from_measured_frf && data.root_locus.is_empty());
        assert!(!model.root_locus.is_empty());
    }

    #[test]
    fn a_controller_brings_the_step_tests() {
        let lp = thesis_gh();
        let r =
            LoopReport::of(&lp, Some(("ISE-PI", Pid::pi(3030.85, 0.10))), None, &opts()).unwrap();
        let st = r.step.unwrap();
        assert!(st.metrics.status.is_finished());
        assert!(st.continuous.is_some());
        assert_eq!(r.controller.unwrap().name, "ISE-PI");
    }

    #[test]
    fn derivative_on_the_measurement_needs_the_plant_input_cut() {
        let frf = Frf::new(vec![1.0, 2.0], vec![Complex64::new(1.0, 0.0); 2], None).unwrap();
        let pid = Pid {
            kd: 1e-3,
            derivative_on: DerivativeOn::Measurement,
            ..Pid::pi(1.0, 1.0)
        };
        assert!(open_loop_frf(&frf, &pid, Cut::Error).is_err());
        let l = open_loop_frf(&frf, &pid, Cut::PlantInput).unwrap();
        assert_eq!(l.f_hz, frf.f_hz);
    }
}
