//! `piezoctl identify`: from a recorded experiment to a validated model (thesis ch. 3).
//!
//! With no options: Welch H1 and coherence (resonances and anti-resonances in Hz), the
//! thesis's ARX procedure (3.2.2: delay scan at order 4, order scan by AIC, pole-zero
//! cancellations), then the candidates ARX [4 4 nk], OE [4 4 nk] and BJ [4 1 1 4 nk]
//! compared by fit % (Eq 3.13) on the validation record (`--validate`, else the
//! estimation record, which the report says), and the best one reported with its
//! poles and zeros (Hz, damping), DC gain and matched-d2c continuous form.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};

use sysid::model::PolyModel;
use sysid::pem::{FitStatus, PemOptions};
use sysid::spectra::{WelchOptions, welch};
use sysid::validate::{InitialState, compare};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::cmd::channels::ChannelArgs;
use crate::io::atomic::write_atomic;
use crate::io::record::IoPair;

mod output;
mod report;

use report::{Candidate, Report, roots_out};

/// Model structures `identify` can fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StructureArg {
    /// Run the thesis procedure and compare ARX, OE and BJ (default).
    Auto,
    /// ARX by least squares.
    Arx,
    /// ARMAX by prediction-error minimisation.
    Armax,
    /// Output error.
    Oe,
    /// Box-Jenkins.
    Bj,
    /// Continuous-time transfer function fitted to the FRF.
    Tf,
}

/// Arguments of `piezoctl identify`.
#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// Recording (.mcap or .csv) with the input voltage and the measured output.
    pub file: PathBuf,
    #[command(flatten)]
    pub channels: ChannelArgs,
    /// Independent validation record (same channels); fit % is computed on it.
    #[arg(long)]
    pub validate: Option<PathBuf>,
    /// Model structure.
    #[arg(long, value_enum, default_value = "auto")]
    pub structure: StructureArg,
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
    /// Welch segment length in samples (default 8192).
    #[arg(long, default_value_t = 8192)]
    pub nperseg: usize,
    /// Initial state of the validation simulation: `estimate` (MATLAB compare's
    /// default) or `zero`.
    #[arg(long, default_value = "estimate", value_parser = ["estimate", "zero"])]
    pub initial_state: String,
    /// Write the chosen model (discrete and continuous forms, data, fit) as TOML.
    #[arg(short = 'o', long)]
    pub output_model: Option<PathBuf>,
    /// Write a Bode plot (magnitude, phase) of estimate and model with the coherence
    /// beneath (.svg or .png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write the estimated frequency response (Welch H1) as CSV with columns
    /// `f_hz,re,im,coherence` (volts to recorded output), the format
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
}

/// A fitted candidate before its validation.
struct Fitted {
    name: String,
    model: PolyModel,
    sd: Option<Vec<f64>>,
    status: Option<FitStatus>,
    iterations: Option<usize>,
}

impl Fitted {
    fn arx(name: String, f: sysid::arx::ArxFit) -> Fitted {
        Fitted {
            name,
            model: f.model,
            sd: Some(f.sd),
            status: None,
            iterations: None,
        }
    }

    fn pem(name: String, r: sysid::pem::FitReport) -> Fitted {
        Fitted {
            name,
            model: r.model,
            sd: r.sd,
            status: Some(r.status),
            iterations: Some(r.iterations),
        }
    }
}

/// Records at least this long get a progress bar (on a terminal).
const PROGRESS_MIN_SAMPLES: usize = 1 << 16;

/// A bar over the stages of the fit, on stderr; hidden when stderr is not a terminal
/// or the record is short.
fn progress(stages: u64, samples: usize) -> ProgressBar {
    use std::io::IsTerminal;
    if samples < PROGRESS_MIN_SAMPLES || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(Some(stages), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} identify [{bar:24}] {pos}/{len} {msg} ({elapsed})")
    {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.enable_steady_tick(std::time::Duration::from_millis(100));
    pb
}

fn read_pair(path: &Path, a: &IdentifyArgs) -> Result<IoPair> {
    let p = a.channels.read_pair(path)?;
    let mean = p.u.iter().sum::<f64>() / p.u.len().max(1) as f64;
    if p.u
        .iter()
        .all(|v| (v - mean).abs() < 1e-12 * mean.abs().max(1e-300))
    {
        bail!(
            "{}: input channel {} is constant: it is not persistently exciting, nothing can be identified",
            path.display(),
            p.input.0
        );
    }
    Ok(p)
}

/// Run `piezoctl identify`.
pub fn run(a: &IdentifyArgs) -> Result<()> {
    if !(0.0..=1.0).contains(&a.frf_min_coherence) {
        bail!(
            "--frf-min-coherence {}: expected a coherence in [0, 1]",
            a.frf_min_coherence
        );
    }
    if let Some(p) = &a.frf_out {
        let ext = p
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        if ext != "csv" {
            bail!(
                "--frf-out {}: unknown extension '{ext}', expected .csv",
                p.display()
            );
        }
    }
    // The estimation and validation records are read at the same time (decoding JSON
    // blocks is most of the reading).
    let (est, val) = std::thread::scope(|scope| {
        let val = a
            .validate
            .as_ref()
            .map(|p| scope.spawn(move || read_pair(p, a)));
        (read_pair(&a.file, a), val.map(|h| h.join()))
    });
    let est = est?;
    let val = match (val, &a.validate) {
        (Some(Ok(v)), Some(p)) => {
            let v = v?;
            if (v.ts_s - est.ts_s).abs() > 1e-9 * est.ts_s {
                bail!(
                    "{}: sample rate {} Hz differs from the estimation record's {} Hz",
                    p.display(),
                    1.0 / v.ts_s,
                    1.0 / est.ts_s
                );
            }
            Some(v)
        }
        (Some(Err(_)), _) => bail!("internal error: reading the validation record panicked"),
        _ => None,
    };
    let fits: u64 = match a.structure {
        StructureArg::Auto => 3,
        _ => 1,
    };
    let scan = u64::from(a.nk.is_none() && !matches!(a.structure, StructureArg::Tf));
    let pb = progress(1 + scan + fits, est.u.len());
    let (vu, vy) = match &val {
        Some(v) => (&v.u, &v.y),
        None => (&est.u, &est.y),
    };
    let init = if a.initial_state == "zero" {
        InitialState::Zero
    } else {
        InitialState::Estimate
    };
    let fs = crate::io::record::round_rate(1.0 / est.ts_s);
    let ts = est.ts_s;
    let wopts = WelchOptions {
        nperseg: a.nperseg,
        ..Default::default()
    };
    pb.set_message("frequency response");
    let spectra = welch(&est.u, &est.y, fs, &wopts).with_context(|| {
        format!(
            "{}: frequency response (--nperseg {})",
            a.file.display(),
            a.nperseg
        )
    })?;
    pb.inc(1);
    let ctx = |what: &str| format!("{}: {what}", a.file.display());
    let opts = PemOptions {
        max_iter: a.max_iter as usize,
        ..Default::default()
    };
    let mut candidates = Vec::new();
    let mut best: Option<(f64, String, PolyModel, Option<Vec<f64>>)> = None;
    let mut consider = |f: Fitted, cands: &mut Vec<Candidate>| -> Result<()> {
        pb.inc(1);
        let fit = compare(&f.model, vu, vy, init)
            .with_context(|| ctx("validation"))?
            .fit_percent;
        cands.push(Candidate {
            name: f.name.clone(),
            fit_percent: fit,
            status: f.status,
            iterations: f.iterations,
        });
        if best.as_ref().is_none_or(|b| fit > b.0) {
            best = Some((fit, f.name, f.model, f.sd));
        }
        Ok(())
    };
    let (mut arx_delay, mut arx_order, mut arx_cancel) = (None, None, None);
    let nk = match a.nk {
        Some(k) => k,
        None if matches!(a.structure, StructureArg::Tf) => 1,
        None => {
            pb.set_message("ARX delay and order scan");
            let rep = sysid::arx::arx_procedure(
                &est.u,
                &est.y,
                ts,
                &sysid::arx::ArxProcedure {
                    max_order: 6,
                    ..Default::default()
                },
            )
            .with_context(|| ctx("ARX order procedure"))?;
            arx_delay = Some(rep.nk);
            let o = rep.chosen.model.orders();
            arx_order = Some((o.na, o.nb));
            arx_cancel = Some(rep.cancellations.len());
            pb.inc(1);
            rep.nk
        }
    };
    let mut tf_fit = None;
    match a.structure {
        StructureArg::Auto => {
            // The three candidates are independent: OE and BJ (the long ones) run on
            // threads of their own while ARX runs here; they are reported in order.
            pb.set_message("ARX, OE and BJ");
            let (m, o, b) = std::thread::scope(|scope| {
                let oe = scope.spawn(|| sysid::pem::oe(&est.u, &est.y, ts, 4, 4, nk, &opts));
                let bj = scope.spawn(|| sysid::pem::bj(&est.u, &est.y, ts, 4, 1, 1, 4, nk, &opts));
                let m = sysid::arx::arx(&est.u, &est.y, ts, 4, 4, nk);
                let join = |h: std::thread::ScopedJoinHandle<'_, _>, what: &str| {
                    h.join()
                        .map_err(|_| anyhow::anyhow!("internal error: the {what} fit panicked"))
                };
                (m, join(oe, "OE"), join(bj, "BJ"))
            });
            let m = m.with_context(|| ctx("ARX"))?;
            let o = o?.with_context(|| ctx("OE"))?;
            let b = b?.with_context(|| ctx("BJ"))?;
            consider(Fitted::arx(format!("ARX [4 4 {nk}]"), m), &mut candidates)?;
            consider(Fitted::pem(format!("OE [4 4 {nk}]"), o), &mut candidates)?;
            consider(
                Fitted::pem(format!("BJ [4 1 1 4 {nk}]"), b),
                &mut candidates,
            )?;
        }
        StructureArg::Arx => {
            pb.set_message("ARX");
            let m = sysid::arx::arx(&est.u, &est.y, ts, a.na, a.nb, nk)
                .with_context(|| ctx("ARX (--na, --nb)"))?;
            consider(
                Fitted::arx(format!("ARX [{} {} {nk}]", a.na, a.nb), m),
                &mut candidates,
            )?;
        }
        StructureArg::Armax => {
            pb.set_message("ARMAX");
            let r = sysid::pem::armax(&est.u, &est.y, ts, a.na, a.nb, a.nc, nk, &opts)
                .with_context(|| ctx("ARMAX (--na, --nb, --nc)"))?;
            consider(
                Fitted::pem(format!("ARMAX [{} {} {} {nk}]", a.na, a.nb, a.nc), r),
                &mut candidates,
            )?;
        }
        StructureArg::Oe => {
            pb.set_message("OE");
            let r = sysid::pem::oe(&est.u, &est.y, ts, a.nb, a.nf, nk, &opts)
                .with_context(|| ctx("OE (--nb, --nf)"))?;
            consider(
                Fitted::pem(format!("OE [{} {} {nk}]", a.nb, a.nf), r),
                &mut candidates,
            )?;
        }
        StructureArg::Bj => {
            pb.set_message("BJ");
            let r = sysid::pem::bj(&est.u, &est.y, ts, a.nb, a.nc, a.nd, a.nf, nk, &opts)
                .with_context(|| ctx("BJ (--nb, --nc, --nd, --nf)"))?;
            consider(
                Fitted::pem(format!("BJ [{} {} {} {} {nk}]", a.nb, a.nc, a.nd, a.nf), r),
                &mut candidates,
            )?;
        }
        StructureArg::Tf => {
            pb.set_message("transfer function fit");
            let t = sysid::tffit::tffit(
                &spectra.frf,
                &sysid::tffit::TfFitOptions {
                    n_poles: a.nf,
                    n_zeros: a.nf.saturating_sub(1),
                    ..Default::default()
                },
            )
            .with_context(|| ctx("transfer function fit (--nf poles)"))?;
            tf_fit = Some(t);
            pb.inc(1);
        }
    }
    pb.finish_and_clear();
    let (chosen, model, sd) = match best {
        Some((_, name, m, sd)) => (name, Some(m), sd),
        None => ("continuous tf".to_string(), None, None),
    };
    let (poles, zeros, dc, cz, cp, cg) = match (&model, &tf_fit) {
        (Some(m), _) => {
            let z = m.g_zpk()?;
            let dc = z.dcgain();
            let c = m.g_continuous().ok();
            (
                roots_out(&z, false),
                roots_out(&z, true),
                dc,
                c.as_ref().map(|c| roots_out(c, true)).unwrap_or_default(),
                c.as_ref().map(|c| roots_out(c, false)).unwrap_or_default(),
                c.map(|c| c.gain),
            )
        }
        (None, Some(t)) => (
            roots_out(&t.zpk, false),
            roots_out(&t.zpk, true),
            t.zpk.dcgain(),
            roots_out(&t.zpk, true),
            roots_out(&t.zpk, false),
            Some(t.zpk.gain),
        ),
        _ => unreachable!("a model or a tf fit"),
    };
    let report = Report {
        file: a.file.display().to_string(),
        input: format!(
            "{}{}",
            est.input.0,
            est.input
                .1
                .as_deref()
                .map(|u| format!(" [{u}]"))
                .unwrap_or_default()
        ),
        output: format!(
            "{}{}",
            est.output.0,
            est.output
                .1
                .as_deref()
                .map(|u| format!(" [{u}]"))
                .unwrap_or_default()
        ),
        input_unit: est.input.1.clone(),
        output_unit: est.output.1.clone(),
        samples: est.u.len(),
        sample_rate_hz: fs,
        notes: est.notes.clone(),
        validation: match &a.validate {
            Some(p) => p.display().to_string(),
            None => "estimation record (no --validate given)".into(),
        },
        initial_state: format!("{init:?}").to_lowercase(),
        resonances_hz: spectra.resonances.iter().map(|p| p.f_hz).collect(),
        antiresonances_hz: spectra.antiresonances.iter().map(|p| p.f_hz).collect(),
        low_coherence_bins: spectra.low_coherence.iter().filter(|&&b| b).count(),
        arx_delay,
        arx_order_chosen: arx_order,
        arx_cancellations: arx_cancel,
        candidates,
        chosen,
        params_sd: sd,
        innovation_sd: model.as_ref().map(|m| {
            let e = m.residuals(&est.u, &est.y);
            (e.iter().map(|v| v * v).sum::<f64>() / e.len().max(1) as f64).sqrt()
        }),
        model: model.clone(),
        poles,
        zeros,
        dc_gain_db: dc.map(|g| 20.0 * g.abs().log10()),
        dc_gain: dc,
        continuous_zeros: cz,
        continuous_poles: cp,
        continuous_gain: cg,
    };
    let mut inputs = vec![a.file.as_path()];
    if let Some(v) = &a.validate {
        inputs.push(v.as_path());
    }
    if let Some(p) = &a.frf_out {
        output::write_frf_csv(p, &inputs, &spectra.frf, a.frf_min_coherence)?;
    }
    let tf_zpk = tf_fit.as_ref().map(|t| &t.zpk);
    if let Some(p) = &a.output_model {
        let text = output::plant_file(&report, tf_zpk)?;
        write_atomic(p, &inputs, |w| {
            w.write_all(text.as_bytes())?;
            Ok(())
        })?;
    }
    if let Some(p) = &a.plot {
        let model_h = |w: &[f64]| -> Result<Vec<num_complex::Complex64>> {
            Ok(match (&model, tf_zpk) {
                (Some(m), _) => m.g_zpk()?.freqresp(w),
                (None, Some(z)) => z.freqresp(w),
                _ => Vec::new(),
            })
        };
        output::bode_plot(p, &spectra, &model_h)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        report::print_report(&report);
    }
    Ok(())
}
