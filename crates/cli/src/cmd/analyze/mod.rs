//! `piezoctl analyze`: poles and zeros (thesis Table 4.2), DC gain, every gain and phase
//! crossover with its margin, delay margin, Ms, Mt, closed-loop poles, bandwidth,
//! resonant peak, the root locus's imaginary-axis crossings and, with a controller, the
//! step of the sampled-data loop at the voltage limits, and the z-domain figures of the
//! sampled loop as it runs. An unstable sampled loop (or a diverged step) exits with code
//! 3 after the report. The report is the library's
//! ([`control::report`]); this module reads the files and renders it.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use crate::args::loops::{self, LoopArgs, load_loop_plant};
use crate::outcome::Failed;
use crate::render::{emit, loop_figure, loop_text};
use piezo_io::controller_file::{self, ControllerLaw};

mod general;
use piezo_io::frf_file::read_frf;

/// Arguments of `piezoctl analyze`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::ANALYZE)]
pub struct AnalyzeArgs {
    /// Plant file (TOML, format in data/plant/thesis.toml), or `thesis` / `thesis-bj` for
    /// the embedded models. Default: the embedded thesis plant (Eq 5.3).
    pub model: Option<PathBuf>,
    /// Controller: a file (TOML, format in data/controllers/zn_pi.toml) or an embedded one
    /// (zn-pi, ise-pi, pi-d). Default: the unit proportional gain K = 1.
    #[arg(long)]
    pub controller: Option<String>,
    /// Measured frequency response of H P (volts to measured micrometres, sensor
    /// included) as CSV with a header `f_hz,re,im` (optionally `,coherence`): the margins
    /// are computed on these data instead of the model.
    #[arg(long)]
    pub frf: Option<PathBuf>,
    /// Plant, loop and step-test options.
    #[command(flatten)]
    pub common: LoopArgs,
}

/// Run `piezoctl analyze`.
pub fn run(args: &AnalyzeArgs) -> Result<()> {
    let lp = load_loop_plant(args.model.as_deref(), args.common.no_amplifier)?;
    let controller = match &args.controller {
        None => None,
        Some(c) => {
            let src = controller_file::controller_source(c)?;
            let any = controller_file::load_any_controller(&src)?;
            any.check_rate(args.common.ts_s(), "--rate")?;
            match (&any.law, any.pid.clone()) {
                (ControllerLaw::General(g), _) => return general::run(&lp, &any, g, args),
                (_, spec) => spec,
            }
        }
    };
    let frf = args.frf.as_deref().map(read_frf).transpose()?;
    let built = loops::analyze(
        &lp,
        controller.as_ref().map(|c| (c.name.as_str(), c.pid)),
        frf.as_ref(),
        &args.common,
    )?;
    if args.common.json {
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&built.report)?
        ))?;
    } else {
        emit(&loop_text::print_report(&built.report))?;
    }
    if let Some(p) = &args.common.plot {
        loop_figure::plot_report(p, &built)?;
        if !args.common.json {
            emit(&format!("plot written to {}\n", p.display()))?;
        }
    }
    if let Some(w) = built.report.unstable_plant_warning() {
        eprintln!("warning: {w}");
    }
    // After the report and the plot: a loop that does not hold is not a success.
    match built.report.instability() {
        Some(why) => Err(Failed::new(format!("{}: {why}", lp.spec.source_name)).into()),
        None => Ok(()),
    }
}
