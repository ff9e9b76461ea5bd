//! Every design judged on the loop that runs: the sampled loop of the rig (ZOH plant,
//! the law at the loop period, the voltage limits, the converters), on the model and
//! with every actuator mode shifted ([`super::perturb`]): the sampled margins of
//! [`crate::sampled::general::sampled_margins_general`] (every crossing, GM, PM, Ms, Mt,
//! closed-loop poles), the bandwidth of
//! [`crate::sampled::general::bandwidth_hz`] and the step of
//! [`crate::sampled::simulate`] (rise, settling, overshoot, voltage range).

use plant::{Ss, Zpk};
use serde::{Deserialize, Serialize};

use super::perturb::frequency_scaled;
use crate::controller::Controller;
use crate::error::Result;
use crate::freqgrid::GridOptions;
use crate::loops::Cut;
use crate::reference::Reference;
use crate::sampled::general::{bandwidth_hz, sampled_margins_general};
use crate::sampled::margins::SampledMargins;
use crate::sampled::{Drive, LoopConfig, Quantizer, RunMetrics, Trace, simulate_with};
use crate::stepinfo::StepInfoOptions;

/// The rig a design is judged on.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// The actuator (continuous, V -> um).
    pub actuator: Zpk,
    /// The amplifier (unity DC gain), if any.
    pub amplifier: Option<Zpk>,
    /// Sensor gain `H`.
    pub sensor_gain: f64,
    /// Controller period (s).
    pub ts_s: f64,
    /// Voltage limits (V).
    pub u_limits_v: (f64, f64),
    /// DAC, decoder, ADC.
    pub converters: [Option<Quantizer>; 3],
}

impl Rig {
    /// `amplifier x actuator(alpha)` in state space.
    pub fn plant(&self, alpha: f64) -> Result<Ss> {
        let g = frequency_scaled(&self.actuator, alpha)?;
        let p = match &self.amplifier {
            Some(a) => a.series(&g)?,
            None => g,
        };
        Ok(p.to_ss()?)
    }
}

/// One case: the design on the rig with the modes times `alpha`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// "model", "modes -15 %", "modes +15 %".
    pub name: String,
    /// The frequency factor.
    pub alpha: f64,
    /// -3 dB of r -> y on the sampled loop (Hz); `None`: never below.
    pub bandwidth_hz: Option<f64>,
    /// The sampled loop's figures (every crossing, GM, PM, Ms, Mt, poles).
    pub margins: SampledMargins,
    /// The step of the loop that runs (limits, converters).
    pub step: RunMetrics,
}

/// A design judged on every case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Judgement {
    /// The design's name.
    pub name: String,
    /// Model first, then the shifts.
    pub cases: Vec<Case>,
}

/// The name of the case `alpha`.
pub fn case_name(alpha: f64) -> String {
    if alpha == 1.0 {
        "model".into()
    } else {
        format!("modes {:+.0} %", 100.0 * (alpha - 1.0))
    }
}

/// Judge `c` on `rig` for every factor of `alphas` (the step of `step_um` for
/// `duration_s`); `trace`: also the model's step trace (for a figure).
pub fn judge(
    name: &str,
    c: &Controller,
    rig: &Rig,
    alphas: &[f64],
    step_um: f64,
    duration_s: f64,
    trace: bool,
) -> Result<(Judgement, Option<Trace>)> {
    let law = c.realise(rig.ts_s)?;
    let mut cases = Vec::new();
    let mut model_trace = None;
    for &alpha in alphas {
        let p = rig.plant(alpha)?;
        let margins = sampled_margins_general(
            &p,
            rig.sensor_gain,
            &law,
            Cut::PlantInput,
            &GridOptions::default(),
        )?;
        let bw = bandwidth_hz(&p, rig.sensor_gain, &law)?;
        let [dac, decoder, adc] = rig.converters;
        let cfg = LoopConfig {
            dac,
            decoder,
            adc,
            ..LoopConfig::ideal(p, rig.sensor_gain, rig.ts_s, Some(rig.u_limits_v))
        };
        let drive = match c.as_pid() {
            Some(pid) => Drive::Closed(pid),
            None => Drive::General(Box::new(c.clone())),
        };
        let reference = Reference::Step {
            amplitude_um: step_um,
            t0_s: 0.0,
        };
        // With converters, against the reference: a type-1 loop ends there, and the last
        // sample of a limit cycle between DAC levels would move the band with where the
        // run stops.
        let opts = StepInfoOptions {
            final_value: rig
                .converters
                .iter()
                .any(Option::is_some)
                .then_some(step_um),
            ..Default::default()
        };
        let (tr, step) = simulate_with(&cfg, &drive, &reference, duration_s, &opts)?;
        if trace && alpha == 1.0 {
            model_trace = Some(tr);
        }
        cases.push(Case {
            name: case_name(alpha),
            alpha,
            bandwidth_hz: bw,
            margins,
            step,
        });
    }
    Ok((
        Judgement {
            name: name.to_string(),
            cases,
        },
        model_trace,
    ))
}

/// The Bode data of a design on the rig's model (sampled loop, up to Nyquist): the
/// plant `H P_d`, the plant the tracking parts see ([`super::evaluate::FastLaw::damped`])
/// and the loop `L = Cy H P_d`, magnitudes in dB and phases in degrees (unwrapped).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bode {
    /// Frequencies (Hz).
    pub f_hz: Vec<f64>,
    /// `|H P_d|` (dB).
    pub plant_db: Vec<f64>,
    /// The damped plant (dB).
    pub damped_db: Vec<f64>,
    /// `|L|` (dB).
    pub loop_db: Vec<f64>,
    /// `arg L` (deg, unwrapped).
    pub loop_phase_deg: Vec<f64>,
}

/// [`Bode`] of `c` on `rig` (modes as they stand).
pub fn bode(c: &Controller, rig: &Rig) -> Result<Bode> {
    let r = super::responses::from_model(
        &rig.actuator,
        rig.amplifier.as_ref(),
        rig.sensor_gain,
        rig.ts_s,
        1.0,
        super::Bounds::NOMINAL,
        true,
    )?;
    let law = super::evaluate::FastLaw::new(c, rig.ts_s)?;
    let db = |x: num_complex::Complex64| 20.0 * x.norm().log10();
    let mut out = Bode {
        f_hz: r.f_hz.clone(),
        plant_db: Vec::new(),
        damped_db: Vec::new(),
        loop_db: Vec::new(),
        loop_phase_deg: Vec::new(),
    };
    let mut ph = Vec::new();
    for (z, hp) in r.z.iter().zip(&r.hp) {
        let (_, cy) = law.eval(*z);
        let l = cy * hp;
        out.plant_db.push(db(*hp));
        out.damped_db.push(db(law.damped(c, *z, *hp)));
        out.loop_db.push(db(l));
        ph.push(l.arg().to_degrees());
    }
    out.loop_phase_deg = plant::freq::unwrap_deg(&ph);
    Ok(out)
}

/// Whether the step on the first case (the model as it stands) settles within the run.
pub fn settles(j: &Judgement) -> bool {
    j.cases
        .first()
        .and_then(|c| c.step.step.as_ref())
        .is_some_and(|s| s.settling_time_s.is_some())
}
