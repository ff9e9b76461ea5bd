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

use sysid::model::{PolyModel, Structure};
use sysid::pem::{FitStatus, PemOptions};
use sysid::spectra::{WelchOptions, welch};
use sysid::validate::{InitialState, compare};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::cmd::channels::ChannelArgs;
use piezo_io::atomic::{check_output, write_atomic};
use piezo_io::record::IoPair;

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
    #[arg(short = 'o', long)]
    pub output_model: Option<PathBuf>,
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

/// `v` sorted in ascending order.
fn ascending(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// Candidates whose fits are this close (percentage points) count as a tie.
const FIT_TIE_POINTS: f64 = 0.01;

/// The candidate to report: the best fit, except that among fits within
/// [`FIT_TIE_POINTS`] of it the structure with the fuller noise model is preferred
/// (BJ, then ARMAX, then OE, then ARX): it predicts as well and also describes the
/// disturbance. Returns its index and, when the tie rule decided, a note saying so.
fn choose(fitted: &[(f64, Fitted)]) -> (Option<usize>, Option<String>) {
    let rank = |s: Structure| match s {
        Structure::Bj => 3,
        Structure::Armax => 2,
        Structure::Oe => 1,
        Structure::Arx => 0,
    };
    let Some(top) = fitted.iter().map(|f| f.0).reduce(f64::max) else {
        return (None, None);
    };
    let by_fit = fitted.iter().position(|f| f.0 == top);
    let pick = fitted
        .iter()
        .enumerate()
        .filter(|(_, f)| f.0 >= top - FIT_TIE_POINTS)
        .max_by_key(|(i, f)| (rank(f.1.model.structure), std::cmp::Reverse(*i)))
        .map(|(i, _)| i);
    let note = match (pick, by_fit) {
        (Some(p), Some(b)) if p != b => Some(format!(
            "{} fits within {FIT_TIE_POINTS} points of {} ({:.4} vs {:.4} %): the structure with a noise model is preferred",
            fitted[p].1.name, fitted[b].1.name, fitted[p].0, fitted[b].0
        )),
        _ => None,
    };
    (pick, note)
}

/// The thesis's Welch segment length (8192 samples: 6.1 Hz bins at 50 kHz).
const DEFAULT_NPERSEG: usize = 8192;

/// Half-overlapping Welch segments the default segment length keeps at least.
const MIN_SEGMENTS: usize = 32;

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
    // Every output is checked before any work: a bad path fails now, not after the
    // fit and after other outputs were written.
    let mut inputs = vec![a.file.as_path()];
    if let Some(v) = &a.validate {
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
    let fs = piezo_io::record::round_rate(1.0 / est.ts_s);
    let ts = est.ts_s;
    let mut notes_extra = Vec::new();
    // The default keeps at least ~30 half-overlapping segments: fewer make the H1 and
    // coherence estimates too noisy for the fits (and coherence biased towards 1).
    let nperseg = match a.nperseg {
        Some(n) => n,
        None => {
            let mut n = DEFAULT_NPERSEG;
            while n > 64 && n * MIN_SEGMENTS / 2 > est.u.len() {
                n /= 2;
            }
            if n != DEFAULT_NPERSEG {
                notes_extra.push(format!(
                    "record of {} samples: Welch segments of {n} samples ({:.1} Hz bins), so that about {MIN_SEGMENTS} segments are averaged (the default {DEFAULT_NPERSEG} needs {} samples)",
                    est.u.len(),
                    fs / n as f64,
                    DEFAULT_NPERSEG * MIN_SEGMENTS / 2
                ));
            }
            n
        }
    };
    let wopts = WelchOptions {
        nperseg,
        ..Default::default()
    };
    pb.set_message("frequency response");
    let spectra = welch(&est.u, &est.y, fs, &wopts).with_context(|| {
        format!(
            "{}: frequency response (--nperseg {nperseg})",
            a.file.display()
        )
    })?;
    if spectra.segments == 1 {
        notes_extra.push(
            "one Welch segment: the coherence is 1 by construction and says nothing; use a shorter --nperseg".into(),
        );
    }
    pb.inc(1);
    let ctx = |what: &str| format!("{}: {what}", a.file.display());
    let opts = PemOptions {
        max_iter: a.max_iter as usize,
        ..Default::default()
    };
    let mut candidates = Vec::new();
    let mut fitted: Vec<(f64, Fitted)> = Vec::new();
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
        fitted.push((fit, f));
        Ok(())
    };
    let (mut arx_delay, mut arx_order, mut arx_cancel) = (None, None, None);
    let mut delay_check: Vec<(usize, f64)> = Vec::new();
    let mut nk = match a.nk {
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
            // The ARX delay scan is biased by coloured noise (a multisine record can
            // make it pick one sample too many): when it chose the delay, the
            // instrumental-variable estimate (consistent under coloured noise, and
            // cheap) is made at that delay and its neighbours, and the best validation
            // fit decides, the scan's delay winning ties within 0.01 points.
            if a.nk.is_none() {
                pb.set_message("delay check: IV at the scan's delay and its neighbours");
                let ks: Vec<usize> = (nk.saturating_sub(1)..=nk + 1).collect();
                let fits: Vec<(usize, Option<f64>)> = std::thread::scope(|scope| {
                    let hs: Vec<_> = ks
                        .iter()
                        .map(|&k| {
                            let (u, y) = (&est.u, &est.y);
                            scope.spawn(move || {
                                let m = sysid::iv::iv(u, y, ts, a.nf, a.nb, k).ok()?;
                                compare(&m, vu, vy, init).ok().map(|c| c.fit_percent)
                            })
                        })
                        .collect();
                    ks.iter()
                        .zip(hs)
                        .map(|(&k, h)| (k, h.join().ok().flatten()))
                        .collect()
                });
                let mut best: Option<(f64, usize)> = None;
                for (k, f) in fits {
                    let Some(f) = f else { continue };
                    delay_check.push((k, f));
                    let better = match best {
                        None => true,
                        Some((bf, bk)) if bk == nk => f > bf + FIT_TIE_POINTS,
                        Some((bf, _)) => f > bf || (k == nk && f >= bf - FIT_TIE_POINTS),
                    };
                    if better {
                        best = Some((f, k));
                    }
                }
                nk = best.map(|b| b.1).unwrap_or(nk);
            }
            pb.set_message("ARX, OE and BJ");
            let (m, o, b) = std::thread::scope(|scope| {
                let oe = scope.spawn(|| sysid::pem::oe(&est.u, &est.y, ts, a.nb, a.nf, nk, &opts));
                let bj = scope.spawn(|| {
                    sysid::pem::bj(&est.u, &est.y, ts, a.nb, a.nc, a.nd, a.nf, nk, &opts)
                });
                let m = sysid::arx::arx(&est.u, &est.y, ts, a.na, a.nb, nk);
                let join = |h: std::thread::ScopedJoinHandle<'_, _>, what: &str| {
                    h.join()
                        .map_err(|_| anyhow::anyhow!("internal error: the {what} fit panicked"))
                };
                (m, join(oe, "OE"), join(bj, "BJ"))
            });
            let m = m.with_context(|| ctx("ARX"))?;
            let o = o?.with_context(|| ctx("OE"))?;
            let b = b?.with_context(|| ctx("BJ"))?;
            consider(
                Fitted::arx(format!("ARX [{} {} {nk}]", a.na, a.nb), m),
                &mut candidates,
            )?;
            consider(
                Fitted::pem(format!("OE [{} {} {nk}]", a.nb, a.nf), o),
                &mut candidates,
            )?;
            consider(
                Fitted::pem(format!("BJ [{} {} {} {} {nk}]", a.nb, a.nc, a.nd, a.nf), b),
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
                    // A zero-order hold lags half a sample: removed before the fit, it
                    // is put back by the hold the validation simulates behind.
                    delay_s: 0.5 * ts,
                    ..Default::default()
                },
            )
            .with_context(|| ctx("transfer function fit (--nf poles)"))?;
            // Validated like the others: the continuous model behind a zero-order hold
            // at the record's period, simulated on the validation record.
            let held = plant::Ss::from_zpk(&t.zpk)
                .and_then(|ss| plant::discretize::c2d(&ss, ts, plant::discretize::Method::Zoh))
                .and_then(|d| d.to_zpk())
                .map(|z| z.to_tf())
                .context("the fitted transfer function behind a zero-order hold")?;
            let m = PolyModel::from_discrete_tf(&held)?;
            let fit = compare(&m, vu, vy, init)
                .with_context(|| ctx("validation"))?
                .fit_percent;
            candidates.push(Candidate {
                name: format!(
                    "continuous tf ({} poles, {} zeros; ZOH)",
                    t.zpk.poles.len(),
                    t.zpk.zeros.len()
                ),
                fit_percent: fit,
                status: Some(t.status),
                iterations: Some(t.iterations),
            });
            notes_extra.push(format!(
                "continuous fit to the FRF with the zero-order hold's half-sample lag ({:.1} us) taken out; validated behind a zero-order hold",
                0.5e6 * ts
            ));
            tf_fit = Some(t);
            pb.inc(1);
        }
    }
    pb.finish_and_clear();
    let (chosen, choice_note) = choose(&fitted);
    let (chosen, model, sd) = match chosen.map(|i| fitted.swap_remove(i).1) {
        Some(f) => (f.name, Some(f.model), f.sd),
        None => ("continuous tf".to_string(), None, None),
    };
    let mut notes = est.notes.clone();
    notes.extend(notes_extra);
    notes.extend(choice_note);
    // A delay beyond the first sample is poles at z = 0: reported as the delay, not
    // as poles, and kept out of the matched continuous form (which cannot take it).
    let (poles, zeros, dc, cz, cp, cg, delay) = match (&model, &tf_fit) {
        (Some(m), _) => {
            let z = m.g_zpk()?;
            let dc = z.dcgain();
            let (rest, delay) = plant::discretize::split_delay(&z)?;
            let c = m.g_continuous_delay().ok().map(|c| c.0);
            if let Some(c) = &c {
                let dropped = rest.zeros.len().saturating_sub(c.zeros.len());
                if dropped > 0 {
                    notes.push(format!(
                        "{dropped} discrete zero(s) at the origin or on the negative real axis have no matched continuous equivalent (z = e^(s Ts) never reaches them): the continuous form leaves them out"
                    ));
                }
            }
            (
                roots_out(&rest, false),
                roots_out(&rest, true),
                dc,
                c.as_ref().map(|c| roots_out(c, true)).unwrap_or_default(),
                c.as_ref().map(|c| roots_out(c, false)).unwrap_or_default(),
                c.map(|c| c.gain),
                delay,
            )
        }
        (None, Some(t)) => (
            roots_out(&t.zpk, false),
            roots_out(&t.zpk, true),
            t.zpk.dcgain(),
            Vec::new(),
            Vec::new(),
            None,
            0,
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
        notes,
        input_delay_samples: model.as_ref().map(|m| m.nk),
        extra_delay_samples: delay,
        continuous_fit: tf_fit.is_some(),
        validation: match &a.validate {
            Some(p) => p.display().to_string(),
            None => "estimation record (no --validate given)".into(),
        },
        initial_state: format!("{init:?}").to_lowercase(),
        resonances_hz: ascending(spectra.resonances.iter().map(|p| p.f_hz).collect()),
        antiresonances_hz: ascending(spectra.antiresonances.iter().map(|p| p.f_hz).collect()),
        low_coherence_bins: spectra.low_coherence.iter().filter(|&&b| b).count(),
        arx_delay,
        arx_order_chosen: arx_order,
        arx_cancellations: arx_cancel,
        delay_check,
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
    // Written one after the other; should one still fail (disk full), the ones already
    // written by this run are removed, so that no half set of outputs is left.
    // --frf-out is H P, with the sensor sign of the -o plant file (-1 for a negative
    // DC gain), which is what `tune --frf` expects.
    let frf_sign = if report.dc_gain.is_some_and(|g| g < 0.0) {
        -1.0
    } else {
        1.0
    };
    let mut written: Vec<&Path> = Vec::new();
    let result = (|| -> Result<()> {
        if let Some(p) = &a.frf_out {
            output::write_frf_csv(p, &inputs, &spectra.frf, a.frf_min_coherence, frf_sign)?;
            written.push(p);
        }
        let tf_zpk = tf_fit.as_ref().map(|t| &t.zpk);
        if let Some(p) = &a.output_model {
            let text = output::plant_file(&report, tf_zpk)?;
            write_atomic(p, &inputs, |w| {
                w.write_all(text.as_bytes())?;
                Ok(())
            })?;
            written.push(p);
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
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        report::print_report(&report);
    }
    Ok(())
}
