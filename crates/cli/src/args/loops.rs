//! What `analyze`, `tune` and `reproduce` share on the command-line side: the loop's
//! flags ([`LoopArgs`], turned into [`control::report::ReportOptions`] here, once) and
//! the plant of the loop loaded from a plant file ([`load_loop_plant`]). The report
//! itself is a library call, [`control::report::analyze_loop`].

use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow, bail};
use clap::{Args, ValueEnum};
use control::Pid;
use control::freqgrid::GridOptions;
use control::loops::Cut;
use control::report::{self, LoopAnalysis, ReportOptions};
use plant::Frf;

use crate::units;
use piezo_io::plant_file::{self, PlantSpec};

/// Where the loop is cut (`--cut`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CutArg {
    /// At the error signal (outer loop): L = C1 H P / (1 + C2 H P).
    Error,
    /// At the plant input: L = (C1 + C2) H P.
    PlantInput,
}

impl From<CutArg> for Cut {
    fn from(c: CutArg) -> Cut {
        match c {
            CutArg::Error => Cut::Error,
            CutArg::PlantInput => Cut::PlantInput,
        }
    }
}

/// Options shared by `analyze` and `tune`: the plant, the loop and the step test.
#[derive(Debug, Clone, Args)]
pub struct LoopArgs {
    /// Analyse the actuator alone, leaving out the plant file's [amplifier] table (the
    /// thesis's chapter 4 loop G H).
    #[arg(long)]
    pub no_amplifier: bool,
    /// Where the loop is cut for the margins (the closed-loop poles do not depend on it).
    #[arg(long, value_enum, default_value = "error")]
    pub cut: CutArg,
    /// Step size of the sampled-data step test, with unit (e.g. 1um, 250nm).
    #[arg(long, default_value = "1um", value_parser = units::length_um)]
    pub step: f64,
    /// Controller rate of the sampled-data loop, with unit (thesis 2.6.2: 50kHz on
    /// dSPACE); a period (`20us`) is taken as its rate.
    #[arg(
        long = "rate",
        alias = "ts",
        default_value = "50kHz",
        value_parser = units::loop_rate_hz
    )]
    pub rate_hz: f64,
    /// Length of the step test, with unit (default: 2 / bandwidth, between 5 ms and 2 s).
    #[arg(long, value_parser = units::positive_time_s)]
    pub duration: Option<f64>,
    /// Density of the model's frequency grid in points per decade (a band around every
    /// lightly damped pole and zero is always added).
    #[arg(long, default_value_t = 200)]
    pub points_per_decade: usize,
    /// Highest frequency of the model's grid, with unit (default: 1000 x the fastest root).
    /// A crossing above it is not found: the report then warns.
    #[arg(long, value_parser = units::positive_frequency_hz)]
    pub f_max: Option<f64>,
    /// Quantise the sampled-data step as the plant file's converters do (DAC,
    /// displacement decoder, ADC). Off by default in every command, as in the thesis's
    /// model simulations (Table 5.3); a plant file without converters has none to model.
    #[arg(long)]
    pub quantization: bool,
    /// Print the figures as JSON on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Draw the open-loop Bode diagram with the margins marked, the Nyquist plot and the
    /// step response with the control voltage into this file (.svg or .png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

impl LoopArgs {
    /// The controller period (s), from `--rate`.
    pub fn ts_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// The library's options for these flags.
    pub fn report_options(&self) -> ReportOptions {
        ReportOptions {
            cut: self.cut.into(),
            grid: GridOptions {
                points_per_decade: self.points_per_decade.max(2),
                omega_max: self.f_max.map(|f| f * 2.0 * std::f64::consts::PI),
                ..Default::default()
            },
            step_um: self.step,
            ts_s: self.ts_s(),
            duration_s: self.duration,
        }
    }

    /// The defaults of every flag, with the cut `cut` (as `reproduce` runs the report).
    pub fn defaults(cut: CutArg) -> LoopArgs {
        LoopArgs {
            no_amplifier: false,
            cut,
            step: 1.0,
            rate_hz: (1.0 / plant::thesis::TS_S).round(),
            duration: None,
            points_per_decade: 200,
            f_max: None,
            quantization: false,
            json: false,
            plot: None,
        }
    }
}

/// The plant of the loop, resolved from a plant file.
#[derive(Debug, Clone)]
pub struct LoopPlant {
    /// The file's content.
    pub spec: PlantSpec,
    /// The loop's plant as the library takes it (amplifier x actuator, or the actuator
    /// alone; sensor, limits, converters).
    pub rig: report::LoopPlant,
}

impl LoopPlant {
    /// The loop of `spec`, with its amplifier or without.
    pub fn new(spec: PlantSpec, amplifier: bool) -> Result<LoopPlant> {
        let p = if amplifier {
            spec.loop_plant.clone()
        } else {
            spec.actuator.clone()
        };
        let p_ss = p
            .to_ss()
            .map_err(|e| anyhow!("{}: {e}", spec.source_name))?;
        let rig = report::LoopPlant {
            name: spec.name.clone(),
            source: spec.source_name.clone(),
            amplifier,
            p,
            p_ss,
            sensor_gain: spec.sensor_gain,
            u_limits_v: spec.operating_v,
            // The file's; the reported step drops them unless `--quantization` ([`analyze`]).
            converters: [spec.dac, spec.decoder, spec.adc],
        };
        Ok(LoopPlant { spec, rig })
    }
}

/// Load the plant (default: the embedded thesis plant).
pub fn load_loop_plant(model: Option<&Path>, no_amplifier: bool) -> Result<LoopPlant> {
    let src = plant_file::plant_source(model)?;
    let spec = plant_file::load_plant(&src)?;
    let amplifier = !(no_amplifier || spec.amplifier.is_none());
    let p = if amplifier {
        &spec.loop_plant
    } else {
        &spec.actuator
    };
    if p.poles.is_empty() {
        bail!(
            "{}: the plant has no poles (a static gain): there is no loop dynamics to analyse",
            spec.source_name
        );
    }
    LoopPlant::new(spec, amplifier)
}

/// The report of `lp` under `controller` with these flags, on the model or on the
/// measured response `frf` of `H P`.
pub fn analyze(
    lp: &LoopPlant,
    controller: Option<(&str, Pid)>,
    frf: Option<&Frf>,
    args: &LoopArgs,
) -> Result<LoopAnalysis> {
    let pid = controller.map_or(Pid::pi(1.0, 0.0), |c| c.1);
    if frf.is_some() && !report::measured_cut_applies(&pid, args.cut.into()) {
        bail!(
            "margins of a measured response with the derivative on the measurement \
             need the loop cut at the plant input (--cut plant-input)"
        );
    }
    let mut rig = lp.rig.clone();
    if !args.quantization {
        rig.converters = [None; 3];
    } else if rig.converters.iter().all(Option::is_none) {
        eprintln!(
            "warning: --quantization: {} declares no converters ([dac], [adc], [sensor] \
             resolution_um): nothing is quantised",
            lp.spec.source_name
        );
    }
    // A diverged step is part of the report (its verdict exits 3 after it), not an error.
    Ok(report::analyze_loop(
        &rig,
        controller,
        frf,
        &args.report_options(),
    )?)
}
