//! `piezoctl identify`: from a recorded experiment to a validated model (thesis ch. 3).
//!
//! With no options: Welch H1 and coherence (resonances and anti-resonances in Hz), the
//! thesis's ARX procedure (3.2.2: delay scan at order 4, order scan by AIC, pole-zero
//! cancellations), then the candidates ARX [4 4 nk], OE [4 4 nk] and BJ [4 1 1 4 nk]
//! compared by fit % (Eq 3.13) on the validation record (`--validate`, else the
//! estimation record, which the report says), and the best one reported with its
//! poles and zeros (Hz, damping), DC gain and matched-d2c continuous form.
//!
//! The procedure itself is [`sysid::procedure::identify`]; this module turns the flags
//! into its [`Options`] (in [`IdentifyArgs::options`]), reads the records, shows the
//! progress bar and renders the report (text, JSON, plot, files).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;

use sysid::model::Structure;
use sysid::procedure::{self, Options, Progress, Stage, Step, Structures};
use sysid::validate::InitialState;

use indicatif::{ProgressBar, ProgressStyle};

use crate::args::channels::ChannelArgs;
use crate::args::prep::{PrepArgs, prep_note};
use crate::args::validation::ValidationArgs;
use piezo_io::atomic::{check_output, write_atomic};
use piezo_io::plant_file::{Rig, plant_source};
use piezo_io::record::Selected;

mod output;
mod report;

use report::Report;

/// The `--structure` values: each name with its help, and the procedure's structure
/// it stands for (the one list; `sysid` knows nothing of flags).
const STRUCTURES: [(&str, &str, Structures); 6] = [
    (
        "auto",
        "Run the thesis procedure and compare ARX, OE and BJ (default)",
        Structures::Auto,
    ),
    ("arx", "ARX by least squares", Structures::Arx),
    (
        "armax",
        "ARMAX by prediction-error minimisation",
        Structures::Armax,
    ),
    ("oe", "Output error", Structures::Oe),
    ("bj", "Box-Jenkins", Structures::Bj),
    (
        "tf",
        "Continuous-time transfer function fitted to the FRF",
        Structures::Tf,
    ),
];

/// clap's parser of `--structure`: one of [`STRUCTURES`].
fn structure_parser() -> impl clap::builder::TypedValueParser<Value = Structures> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(STRUCTURES.map(|(name, help, _)| PossibleValue::new(name).help(help)))
        .map(|s| {
            STRUCTURES
                .iter()
                .find(|(name, _, _)| *name == s)
                .map(|(_, _, st)| *st)
                .expect("clap accepted only the listed names")
        })
}

/// Arguments of `piezoctl identify`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::IDENTIFY)]
pub struct IdentifyArgs {
    /// Recording (.mcap or .csv) with the input voltage and the measured output.
    pub file: PathBuf,
    #[command(flatten)]
    pub channels: ChannelArgs,
    #[command(flatten)]
    pub val: ValidationArgs,
    #[command(flatten)]
    pub prep: PrepArgs,
    /// Model structure.
    #[arg(long, default_value = "auto", value_parser = structure_parser())]
    pub structure: Structures,
    /// Order of A (ARX, ARMAX).
    #[arg(long, default_value_t = 4)]
    pub na: usize,
    /// Number of B coefficients.
    #[arg(long, default_value_t = 4)]
    pub nb: usize,
    /// Order of C (ARMAX, BJ).
    #[arg(long, default_value_t = 1)]
    pub nc: usize,
    /// Order of D (BJ).
    #[arg(long, default_value_t = 1)]
    pub nd: usize,
    /// Order of F (OE, BJ); for `tf` the number of poles.
    #[arg(long, default_value_t = 4)]
    pub nf: usize,
    /// Input delay in samples; default: the ARX delay scan's choice.
    #[arg(long)]
    pub nk: Option<usize>,
    /// Largest number of Levenberg-Marquardt iterations of the ARMAX/OE/BJ fits; a fit
    /// stopped there keeps its best iterate and the report says so.
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_iter: u64,
    /// Welch segment length in samples. Default 8192 (the thesis's 6.1 Hz bins at 50
    /// kHz), halved for shorter records until about 32 half-overlapping segments are
    /// averaged (the report says so).
    #[arg(long)]
    pub nperseg: Option<usize>,
    /// Initial state of the validation simulation: `estimate` (MATLAB compare's
    /// default) or `zero`.
    #[arg(long, default_value = "estimate", value_parser = ["estimate", "zero"])]
    pub initial_state: String,
    /// Write the chosen model (discrete and continuous forms, data, fit) as TOML.
    #[arg(
        short = 'o',
        long = "out",
        alias = "output-model",
        value_name = "FILE.toml"
    )]
    pub output_model: Option<PathBuf>,
    /// The rest of the loop that the -o plant file carries around the identified
    /// actuator (amplifier, sensor, converters, limits): `thesis` (the embedded thesis
    /// rig, data/plant/thesis.toml; the default), a plant file of your rig, or `none`
    /// (the actuator alone, with a sensor sign and the thesis's operating range). The
    /// sensor gain's sign is set so that the loop's feedback is negative with the
    /// model's DC gain.
    #[arg(long, value_name = "FILE|thesis|none")]
    pub rig: Option<PathBuf>,
    /// Write a Bode plot (magnitude, phase) of estimate and model with the coherence
    /// beneath (.svg or .png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write the estimated frequency response (Welch H1) as CSV with columns
    /// `f_hz,re,im,coherence`: the response of H P, i.e. volts to recorded output
    /// times the sensor gain the -o plant file carries (-1 when the DC gain is
    /// negative, as the thesis's sensor reversal), the format
    /// `piezoctl tune --method ms --frf FILE` reads. The DC bin and the bins with
    /// coherence under --frf-min-coherence are left out.
    #[arg(long, value_name = "FILE.csv")]
    pub frf_out: Option<PathBuf>,
    /// Smallest coherence of a bin written by --frf-out (default 0.6, the threshold
    /// below which bins are marked unreliable; 0 writes every bin).
    #[arg(long, default_value_t = 0.6, requires = "frf_out")]
    pub frf_min_coherence: f64,
    /// Print the report as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Show the progress bar on stderr even when stderr is not a terminal (then as
    /// plain lines, at most one a second) or the record is short; by default it is
    /// drawn only on a terminal, for records of at least 65536 samples.
    #[arg(long)]
    pub progress: bool,
}

impl IdentifyArgs {
    /// The flags as the procedure's options (the one place they are turned into them).
    pub fn options(&self) -> Options {
        Options {
            structures: self.structure,
            na: self.na,
            nb: self.nb,
            nc: self.nc,
            nd: self.nd,
            nf: self.nf,
            nk: self.nk,
            max_iter: usize::try_from(self.max_iter).unwrap_or(usize::MAX),
            nperseg: self.nperseg,
            initial_state: if self.initial_state == "zero" {
                InitialState::Zero
            } else {
                InitialState::Estimate
            },
            skip: self.prep.skip,
            ..Options::default()
        }
    }
}

/// Records at least this long get a progress bar (on a terminal).
const PROGRESS_MIN_SAMPLES: usize = 1 << 16;

/// A bar over the stages of the fit, on stderr: on a terminal for a record of at least
/// [`PROGRESS_MIN_SAMPLES`], always with `--progress` (as plain lines when stderr is not
/// a terminal).
fn progress(stages: u64, samples: usize, forced: bool) -> ProgressBar {
    let target = match crate::render::progress::target(forced) {
        Some(t) if forced || samples >= PROGRESS_MIN_SAMPLES => t,
        _ => return ProgressBar::hidden(),
    };
    let pb = ProgressBar::with_draw_target(Some(stages), target);
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} identify [{bar:24}] {pos}/{len} {msg} ({elapsed})")
    {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.enable_steady_tick(std::time::Duration::from_millis(100));
    pb
}

/// The bar's message for a stage starting.
fn stage_message(s: Stage) -> Option<&'static str> {
    Some(match s {
        Stage::FrequencyResponse => "frequency response",
        Stage::ArxScan => "ARX delay and order scan",
        Stage::DelayCheck => "delay check: IV at the scan's delay and its neighbours",
        Stage::Fits(Structures::Auto) => "ARX, OE and BJ",
        Stage::Fits(Structures::Arx) => "ARX",
        Stage::Fits(Structures::Armax) => "ARMAX",
        Stage::Fits(Structures::Oe) => "OE",
        Stage::Fits(Structures::Bj) => "BJ",
        Stage::Fits(Structures::Tf) => "transfer function fit",
        _ => return None,
    })
}

/// The procedure's error with the file and the flags that matter.
fn procedure_error(e: procedure::Error, file: &Path) -> anyhow::Error {
    let at = |what: &str| format!("{}: {what}", file.display());
    match e {
        procedure::Error::Sysid { step, source } => {
            let what = match step {
                Step::FrequencyResponse { nperseg } => {
                    Some(format!("frequency response (--nperseg {nperseg})"))
                }
                Step::ArxScan => Some("ARX order procedure".into()),
                Step::Fit {
                    structure,
                    procedure: true,
                } => Some(structure.to_string()),
                Step::Fit { structure, .. } => Some(
                    match structure {
                        Structure::Arx => "ARX (--na, --nb)",
                        Structure::Armax => "ARMAX (--na, --nb, --nc)",
                        Structure::Oe => "OE (--nb, --nf)",
                        Structure::Bj => "BJ (--nb, --nc, --nd, --nf)",
                    }
                    .into(),
                ),
                Step::TfFit => Some("transfer function fit (--nf poles)".into()),
                Step::Validation => Some("validation".into()),
                _ => None,
            };
            match what {
                Some(w) => anyhow::Error::new(source).context(at(&w)),
                None => source.into(),
            }
        }
        procedure::Error::Plant {
            step: Step::Hold,
            source,
        } => anyhow::Error::new(source)
            .context("the fitted transfer function behind a zero-order hold"),
        procedure::Error::Plant { source, .. } => source.into(),
        procedure::Error::Panicked(s) => anyhow!("internal error: the {s} fit panicked"),
        e => e.into(),
    }
}

/// A record read with `channels`, cut to `window` (`flag`) and detrended as asked; its
/// input must not be constant.
fn read_record(
    path: &Path,
    channels: &ChannelArgs,
    a: &IdentifyArgs,
    window: Option<&sysid::iddata::Window>,
    flag: &str,
) -> Result<Selected> {
    let mut p = channels.read(path)?;
    let (data, trend) = a
        .prep
        .prepare(p.data, window, flag)
        .with_context(|| path.display().to_string())?;
    p.data = data;
    if let Some(n) = prep_note(&p.data, window, trend.as_ref()) {
        p.notes.push(n);
    }
    let u = p.data.u();
    let mean = u.iter().sum::<f64>() / u.len().max(1) as f64;
    if u.iter()
        .all(|v| (v - mean).abs() < 1e-12 * mean.abs().max(1e-300))
    {
        bail!(
            "{}: input channel {} is constant: it is not persistently exciting, nothing can be identified",
            path.display(),
            p.data.input().name
        );
    }
    Ok(p)
}

/// The rig of `--rig` (default: the embedded thesis rig); `None` for `none`.
fn rig(a: &IdentifyArgs) -> Result<Option<Rig>> {
    match a.rig.as_deref() {
        Some(p) if p == Path::new("none") => Ok(None),
        p => {
            let src = plant_source(p)?;
            Ok(Some(Rig::from_source(&src).with_context(|| {
                format!(
                    "--rig {}",
                    p.map_or("thesis".into(), |p| p.display().to_string())
                )
            })?))
        }
    }
}

/// Run `piezoctl identify`.
pub fn run(a: &IdentifyArgs) -> Result<()> {
    if !(0.0..=1.0).contains(&a.frf_min_coherence) {
        bail!(
            "--frf-min-coherence {}: expected a coherence in [0, 1]",
            a.frf_min_coherence
        );
    }
    // Every output is checked before any work: a bad path fails now, not after the
    // fit and after other outputs were written.
    let mut inputs = vec![a.file.as_path()];
    if let Some(v) = &a.val.validate {
        inputs.push(v.as_path());
    }
    if let Some(p) = &a.output_model {
        check_output(p, "-o", &["toml"], &inputs)?;
    }
    if let Some(p) = &a.plot {
        check_output(p, "--plot", &["svg", "png"], &inputs)?;
    }
    if let Some(p) = &a.frf_out {
        check_output(p, "--frf-out", &["csv"], &inputs)?;
    }
    let rig = if a.output_model.is_some() || a.rig.is_some() {
        rig(a)?
    } else {
        None
    };
    // The estimation and validation records are read at the same time (decoding JSON
    // blocks is most of the reading).
    let val_channels = a.val.channels(&a.channels);
    let (est, val) = std::thread::scope(|scope| {
        let val = a.val.validate.as_ref().map(|p| {
            let vc = &val_channels;
            scope.spawn(move || {
                read_record(p, vc, a, a.val.validate_range.as_ref(), "--validate-range")
            })
        });
        (
            read_record(&a.file, &a.channels, a, a.prep.range.as_ref(), "--range"),
            val.map(|h| h.join()),
        )
    });
    let est = est?;
    if !est.physical_rate && (a.output_model.is_some() || a.frf_out.is_some()) {
        bail!(
            "{}: no time column and no --sample-rate, so no sample period for a model or \
             FRF file (-o, --frf-out): give the rate with --sample-rate",
            a.file.display()
        );
    }
    let val = match (val, &a.val.validate) {
        (Some(Ok(v)), Some(p)) => {
            let v = v?;
            let (vts, ets) = (v.data.ts_s(), est.data.ts_s());
            if (vts - ets).abs() > 1e-9 * ets {
                bail!(
                    "{}: sample rate {} Hz differs from the estimation record's {} Hz",
                    p.display(),
                    1.0 / vts,
                    1.0 / ets
                );
            }
            Some(v)
        }
        (Some(Err(_)), _) => bail!("internal error: reading the validation record panicked"),
        _ => None,
    };
    let opts = a.options();
    let pb = progress(opts.work_units(), est.data.len(), a.progress);
    let found =
        procedure::identify(
            &est.data,
            val.as_ref().map(|v| &v.data),
            &opts,
            &mut |p| match p {
                Progress::Started(s) => {
                    if let Some(m) = stage_message(s) {
                        pb.set_message(m);
                    }
                }
                Progress::Finished(
                    Stage::FrequencyResponse | Stage::ArxScan | Stage::Candidate,
                ) => pb.inc(1),
                Progress::Finished(_) => {}
            },
        )
        .map_err(|e| procedure_error(e, &a.file))?;
    pb.finish_and_clear();
    let mut report = Report::new(a, &est, &opts, &found);
    if let Some(v) = &val {
        report
            .notes
            .extend(v.notes.iter().map(|n| format!("validation record: {n}")));
    }
    if a.output_model.is_some() {
        report.rig = Some(rig.as_ref().map_or_else(
            || "none (--rig none): the actuator alone, a sensor sign and the thesis's operating range".to_string(),
            |r| format!("amplifier, sensor, converters and limits from {} (--rig)", r.source_name),
        ));
    }
    write_outputs(a, &inputs, &report, &found, rig)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        report::print_report(&report);
    }
    Ok(())
}

/// Write the files asked for, one after the other; should one still fail (disk full),
/// the ones already written by this run are removed, so that no half set of outputs is
/// left. --frf-out is H P, with the sensor sign of the -o plant file (-1 for a negative
/// DC gain), which is what `tune --frf` expects.
fn write_outputs(
    a: &IdentifyArgs,
    inputs: &[&Path],
    report: &Report,
    found: &procedure::IdentifyReport,
    rig: Option<Rig>,
) -> Result<()> {
    let frf_sign = if report.dc_gain.is_some_and(|g| g < 0.0) {
        -1.0
    } else {
        1.0
    };
    let spectra = &found.spectra;
    let model = &found.model;
    let mut written: Vec<&Path> = Vec::new();
    let result = (|| -> Result<()> {
        if let Some(p) = &a.frf_out {
            output::write_frf_csv(p, inputs, &spectra.frf, a.frf_min_coherence, frf_sign)?;
            written.push(p);
        }
        let tf_zpk = found.tf_fit.as_ref().map(|t| &t.zpk);
        if let Some(p) = &a.output_model {
            let text = output::plant_file(report, tf_zpk, rig)?;
            write_atomic(p, inputs, |w| {
                w.write_all(text.as_bytes())?;
                Ok(())
            })?;
            written.push(p);
        }
        if let Some(p) = &a.plot {
            let model_h = |w: &[f64]| -> Result<Vec<num_complex::Complex64>> {
                Ok(match (model, tf_zpk) {
                    (Some(m), _) => m.g_zpk()?.freqresp(w),
                    (None, Some(z)) => z.freqresp(w),
                    _ => Vec::new(),
                })
            };
            output::bode_plot(p, &a.file, found, &model_h)?;
            written.push(p);
        }
        Ok(())
    })();
    if let Err(e) = result {
        for p in &written {
            let _ = std::fs::remove_file(p);
        }
        return Err(e);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        args: IdentifyArgs,
    }

    fn options(argv: &[&str]) -> Options {
        let mut all = vec!["identify", "rec.mcap"];
        all.extend_from_slice(argv);
        Cli::try_parse_from(all)
            .expect("valid flags")
            .args
            .options()
    }

    #[test]
    fn the_flags_defaults_are_the_procedures_defaults() {
        assert_eq!(options(&[]), Options::default());
    }

    #[test]
    fn each_flag_lands_in_its_option() {
        let o = options(&[
            "--structure",
            "bj",
            "--na",
            "3",
            "--nb",
            "2",
            "--nc",
            "5",
            "--nd",
            "6",
            "--nf",
            "7",
            "--nk",
            "8",
            "--max-iter",
            "9",
            "--nperseg",
            "1024",
            "--initial-state",
            "zero",
        ]);
        assert_eq!(
            o,
            Options {
                structures: Structures::Bj,
                na: 3,
                nb: 2,
                nc: 5,
                nd: 6,
                nf: 7,
                nk: Some(8),
                max_iter: 9,
                nperseg: Some(1024),
                initial_state: InitialState::Zero,
                ..Options::default()
            }
        );
        assert_eq!(options(&["--structure", "tf"]).structures, Structures::Tf);
    }
}
