//! The report of `piezoctl identify`: what was found, as text or JSON.

use serde::Serialize;

use sysid::model::PolyModel;
use sysid::pem::FitStatus;
use sysid::procedure::rules::{DEFAULT_NPERSEG, FIT_TIE_POINTS, MIN_SEGMENTS};
use sysid::procedure::{IdentifyReport, Note, Options};

use super::IdentifyArgs;
use piezo_io::record::Selected;

/// One fitted candidate and its validation fit.
pub(super) type Candidate = sysid::procedure::Candidate;

/// A pole or zero with its natural frequency and damping.
#[derive(Debug, Serialize)]
pub(super) struct RootOut {
    pub(super) re: f64,
    pub(super) im: f64,
    pub(super) f_hz: f64,
    pub(super) damping: f64,
}

/// Everything `identify` found (printed as text, or as JSON with `--json`).
#[derive(Debug, Serialize)]
pub(super) struct Report {
    pub(super) file: String,
    pub(super) input: String,
    pub(super) output: String,
    /// Units of the input and output channels (from metadata), when known.
    pub(super) input_unit: Option<String>,
    pub(super) output_unit: Option<String>,
    pub(super) samples: usize,
    /// `None` for a record with no physical rate (a CSV with neither a time column nor
    /// `--sample-rate`): its frequencies are in cycles/sample.
    pub(super) sample_rate_hz: Option<f64>,
    /// `Hz`, or `cycles/sample` for a record with no physical rate.
    pub(super) frequency_unit: &'static str,
    pub(super) notes: Vec<String>,
    /// The chosen discrete model's input delay `nk` (samples).
    pub(super) input_delay_samples: Option<usize>,
    /// Samples of pure delay beyond the first (poles of G at z = 0, not listed as
    /// poles; the continuous form is without them).
    pub(super) extra_delay_samples: usize,
    /// The chosen model is the continuous fit to the FRF (`--structure tf`): `poles`
    /// and `zeros` are then in s.
    pub(super) continuous_fit: bool,
    pub(super) validation: String,
    pub(super) initial_state: String,
    pub(super) resonances_hz: Vec<f64>,
    pub(super) antiresonances_hz: Vec<f64>,
    pub(super) low_coherence_bins: usize,
    pub(super) arx_delay: Option<usize>,
    pub(super) arx_order_chosen: Option<(usize, usize)>,
    pub(super) arx_cancellations: Option<usize>,
    /// The delay check: the IV estimate's validation fit % at the scan's delay and its
    /// neighbours.
    pub(super) delay_check: Vec<(usize, f64)>,
    pub(super) candidates: Vec<Candidate>,
    pub(super) chosen: String,
    pub(super) model: Option<PolyModel>,
    pub(super) params_sd: Option<Vec<f64>>,
    /// RMS one-step prediction error of the chosen model on the estimation record
    /// (its innovation sd estimate, in output units).
    pub(super) innovation_sd: Option<f64>,
    pub(super) poles: Vec<RootOut>,
    pub(super) zeros: Vec<RootOut>,
    pub(super) dc_gain_db: Option<f64>,
    /// Signed DC gain (output units per input unit).
    pub(super) dc_gain: Option<f64>,
    pub(super) continuous_zeros: Vec<RootOut>,
    pub(super) continuous_poles: Vec<RootOut>,
    pub(super) continuous_gain: Option<f64>,
    /// Where the -o plant file's rest of the loop came from (`--rig`), when written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) rig: Option<String>,
}

/// The text of a note of the procedure (`physical`: the record has a sample rate, else
/// frequencies are in cycles/sample and times in samples).
fn note_text(n: &Note, physical: bool) -> String {
    match n {
        Note::ShorterSegments {
            samples,
            nperseg,
            bin_hz,
        } if !physical => format!(
            "record of {samples} samples: Welch segments of {nperseg} samples ({bin_hz:.5} cycles/sample bins), so that about {MIN_SEGMENTS} segments are averaged (the default {DEFAULT_NPERSEG} needs {} samples)",
            DEFAULT_NPERSEG * MIN_SEGMENTS / 2
        ),
        Note::HoldLagRemoved { .. } if !physical => "continuous fit to the FRF with the zero-order hold's half-sample lag taken out; validated behind a zero-order hold".into(),
        Note::ShorterSegments {
            samples,
            nperseg,
            bin_hz,
        } => format!(
            "record of {samples} samples: Welch segments of {nperseg} samples ({bin_hz:.1} Hz bins), so that about {MIN_SEGMENTS} segments are averaged (the default {DEFAULT_NPERSEG} needs {} samples)",
            DEFAULT_NPERSEG * MIN_SEGMENTS / 2
        ),
        Note::OneSegment => "one Welch segment: the coherence is 1 by construction and says nothing; use a shorter --nperseg".into(),
        Note::HoldLagRemoved { lag_s } => format!(
            "continuous fit to the FRF with the zero-order hold's half-sample lag ({:.1} us) taken out; validated behind a zero-order hold",
            lag_s * 1e6
        ),
        Note::TieRule {
            chosen,
            chosen_fit,
            best,
            best_fit,
        } => format!(
            "{chosen} fits within {FIT_TIE_POINTS} points of {best} ({chosen_fit:.4} vs {best_fit:.4} %): the structure with the fuller noise model, then the fewer parameters, is preferred"
        ),
        Note::ZerosWithoutContinuousMatch(dropped) => format!(
            "{dropped} discrete zero(s) at the origin or on the negative real axis have no matched continuous equivalent (z = e^(s Ts) never reaches them): the continuous form leaves them out"
        ),
        other => format!("{other:?}"),
    }
}

impl Report {
    /// The report of what the procedure found on the record `est` read for `a`.
    pub(super) fn new(
        a: &IdentifyArgs,
        est: &Selected,
        opts: &Options,
        r: &IdentifyReport,
    ) -> Report {
        let d = &est.data;
        let mut notes = est.notes.clone();
        notes.extend(r.notes.iter().map(|n| note_text(n, est.physical_rate)));
        let arx = r.arx_scan.as_ref();
        let forms = &r.forms;
        let cont = forms.matched_continuous.as_ref();
        Report {
            file: a.file.display().to_string(),
            input: d.input().label(),
            output: d.output().label(),
            input_unit: d.input().unit.clone(),
            output_unit: d.output().unit.clone(),
            samples: d.len(),
            sample_rate_hz: est.physical_rate.then(|| d.sample_rate_hz()),
            frequency_unit: if est.physical_rate {
                "Hz"
            } else {
                "cycles/sample"
            },
            notes,
            input_delay_samples: r.model.as_ref().map(|m| m.nk),
            extra_delay_samples: forms.extra_delay_samples,
            continuous_fit: r.tf_fit.is_some(),
            validation: match &a.val.validate {
                Some(p) => p.display().to_string(),
                None => "estimation record (no --validate given)".into(),
            },
            initial_state: crate::render::json_name(&opts.initial_state),
            resonances_hz: ascending(r.spectra.resonances.iter().map(|p| p.f_hz).collect()),
            antiresonances_hz: ascending(r.spectra.antiresonances.iter().map(|p| p.f_hz).collect()),
            low_coherence_bins: r.spectra.low_coherence.iter().filter(|&&b| b).count(),
            arx_delay: arx.map(|s| s.nk),
            arx_order_chosen: arx.map(|s| {
                let o = s.chosen.model.orders();
                (o.na, o.nb)
            }),
            arx_cancellations: arx.map(|s| s.cancellations.len()),
            delay_check: r.delay_check.clone(),
            candidates: r.candidates.clone(),
            chosen: r.chosen.clone(),
            params_sd: r.params_sd.clone(),
            innovation_sd: r.innovation_sd,
            model: r.model.clone(),
            poles: roots_out(&forms.zpk, false),
            zeros: roots_out(&forms.zpk, true),
            dc_gain_db: forms.dc_gain.map(|g| 20.0 * g.abs().log10()),
            dc_gain: forms.dc_gain,
            continuous_zeros: cont.map(|c| roots_out(c, true)).unwrap_or_default(),
            continuous_poles: cont.map(|c| roots_out(c, false)).unwrap_or_default(),
            continuous_gain: cont.map(|c| c.gain),
            rig: None,
        }
    }
}

/// `v` sorted in ascending order.
fn ascending(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// Roots of `z` (zeros or poles) with their modes.
fn roots_out(z: &plant::Zpk, zeros: bool) -> Vec<RootOut> {
    let modes = if zeros {
        z.zero_modes()
    } else {
        z.pole_modes()
    };
    let roots = if zeros { &z.zeros } else { &z.poles };
    roots
        .iter()
        .zip(modes)
        .map(|(r, m)| RootOut {
            re: r.re,
            im: r.im,
            f_hz: m.f_hz,
            damping: m.damping,
        })
        .collect()
}

/// The text report.
pub(super) fn print_report(r: &Report) {
    let rate = r.sample_rate_hz.map_or(
        "no stated sample rate (frequencies in cycles/sample)".into(),
        |fs| format!("{fs} Hz"),
    );
    println!(
        "{}: {} samples at {rate}; input {}, output {}",
        r.file, r.samples, r.input, r.output
    );
    let (unit, digits) = (
        r.frequency_unit,
        if r.sample_rate_hz.is_some() { 1 } else { 5 },
    );
    for n in &r.notes {
        println!("  note: {n}");
    }
    let list = |v: &[f64]| {
        if v.is_empty() {
            return "none".to_string();
        }
        let s = v
            .iter()
            .map(|f| format!("{f:.digits$}"))
            .collect::<Vec<_>>()
            .join(", ");
        format!("{s} {unit}")
    };
    println!(
        "FRF: resonances {}; anti-resonances {}; {} bins below coherence 0.6",
        list(&r.resonances_hz),
        list(&r.antiresonances_hz),
        r.low_coherence_bins
    );
    let samples = |n: usize| {
        if n == 1 {
            "1 sample".to_string()
        } else {
            format!("{n} samples")
        }
    };
    if let (Some(nk), Some((na, nb))) = (r.arx_delay, r.arx_order_chosen) {
        println!(
            "ARX procedure: delay {} (least loss at order 4); AIC order [{na} {nb}] (scanned 1..6); {} pole-zero cancellations",
            samples(nk),
            r.arx_cancellations.unwrap_or(0)
        );
    }
    if !r.delay_check.is_empty() {
        let fits: Vec<String> = r
            .delay_check
            .iter()
            .map(|(k, f)| format!("nk {k}: {f:.2} %"))
            .collect();
        println!(
            "delay check (IV estimate's fit on the validation data): {}; delay {}",
            fits.join(", "),
            r.input_delay_samples.map_or("?".into(), samples)
        );
    }
    println!(
        "fit % (Eq 3.13) on {} (initial state {}):",
        r.validation, r.initial_state
    );
    for c in &r.candidates {
        let st = c
            .status
            .map(|s| {
                let what = match s {
                    FitStatus::ConvergedCost => "converged: cost",
                    FitStatus::ConvergedStep => "converged: step",
                    FitStatus::NoProgress => "stopped: no progress",
                    FitStatus::MaxIterations => "stopped at --max-iter",
                    FitStatus::NotMinimal => "stopped: not minimal",
                };
                let k = c.iterations.unwrap_or(0);
                let plural = if k == 1 { "" } else { "s" };
                if s == FitStatus::NotMinimal && k == 0 {
                    "  (not minimised: its start is not minimal)".to_string()
                } else {
                    format!("  ({what}, {k} iteration{plural})")
                }
            })
            .unwrap_or_default();
        let from = c
            .start
            .as_ref()
            .map(|s| format!(", from the {s} start"))
            .unwrap_or_default();
        println!("  {:<24} {:>7.2} %{st}{from}", c.name, c.fit_percent);
        print_minima(c);
        if let Some(p) = &c.cancelling_pair {
            println!(
                "  {:<24} note: not minimal: its pole-zero pair at {:.1} Hz cancels (|p - z| = {:.1e} in z; without the pair the fit on the estimation record moves by {:+.1e} points)",
                "", p.frequency_hz, p.distance, -p.fit_drop_points,
            );
        }
        if c.status
            .is_some_and(|s| !s.converged() && s != FitStatus::NotMinimal)
        {
            println!(
                "  {:<24} note: did not converge: the best iterate is reported",
                ""
            );
        }
    }
    println!("chosen: {}", r.chosen);
    if let Some(rig) = &r.rig {
        println!("plant file (-o): {rig}");
    }
    let domain = if r.continuous_fit { "s" } else { "z" };
    if let Some(nk) = r.input_delay_samples {
        let extra = if r.extra_delay_samples > 0 {
            format!(
                "; beyond the first sample, {} of pure delay (poles at z = 0: not listed, and not in the continuous form)",
                samples(r.extra_delay_samples)
            )
        } else {
            String::new()
        };
        let us = r.sample_rate_hz.map_or(String::new(), |fs| {
            format!(" ({:.1} us)", nk as f64 * 1e6 / fs)
        });
        println!("  input delay {}{us}{extra}", samples(nk));
    }
    print_roots(&format!("poles ({domain})"), &r.poles, unit);
    print_roots(&format!("zeros ({domain})"), &r.zeros, unit);
    if r.continuous_fit {
        println!("  (the fitted model is continuous: no matched d2c form below)");
    }
    let units = match (&r.output_unit, &r.input_unit) {
        (Some(y), Some(u)) => format!("{y}/{u}"),
        _ => "output units per input unit".into(),
    };
    if let (Some(db), Some(g)) = (r.dc_gain_db, r.dc_gain) {
        println!("DC gain {db:.2} dB ({g:+.5} {units})");
    }
    if !r.continuous_poles.is_empty() && r.sample_rate_hz.is_some() {
        println!(
            "continuous form (matched d2c, thesis Eq 3.14): gain {:.4e}",
            r.continuous_gain.unwrap_or(f64::NAN)
        );
        print_roots("poles (s)", &r.continuous_poles, unit);
        print_roots("zeros (s)", &r.continuous_zeros, unit);
    }
}

/// The minima the starts of one candidate reached, starts that reached the same
/// minimum (loss equal to 1e-6) on one line.
fn print_minima(c: &Candidate) {
    if c.local_minima.len() <= 1 {
        return;
    }
    // Starts that reached the same minimum (loss equal to 1e-6) on one line.
    let mut groups: Vec<(Vec<&str>, f64, f64)> = Vec::new();
    for m in &c.local_minima {
        match groups
            .iter_mut()
            .find(|g| (g.2 - m.loss).abs() <= 1e-6 * m.loss.abs())
        {
            Some(g) => g.0.push(&m.start),
            None => groups.push((vec![&m.start], m.fit_percent, m.loss)),
        }
    }
    let m: Vec<String> = groups
        .iter()
        .map(|(starts, fit, loss)| {
            format!("{fit:.2} % (loss {loss:.4e}) from {}", starts.join(", "))
        })
        .collect();
    let what = if groups.len() == 1 {
        "every start reached one minimum:"
    } else {
        "local minima:"
    };
    println!("  {:<24} {what} {}", "", m.join("; "));
}

/// Roots sorted by frequency, a conjugate pair on one line as `re +- im i` (s-plane
/// roots in rad/s to 0.1, z-plane roots to 1e-6).
fn print_roots(what: &str, v: &[RootOut], unit: &str) {
    let s_plane = what.ends_with("(s)");
    let mut v: Vec<&RootOut> = v.iter().filter(|p| p.im >= 0.0).collect();
    v.sort_by(|a, b| a.f_hz.total_cmp(&b.f_hz));
    for p in v {
        let digits = if s_plane { 1 } else { 6 };
        let mut root = format!("{:.*}", digits, p.re);
        if p.im > 0.0 {
            root.push_str(&format!(" +- {:.*}i", digits, p.im));
        }
        println!(
            "  {what:<10} {root:>28}   {:>9.*} {unit}  damping {:.4}",
            if unit == "Hz" { 1 } else { 5 },
            p.f_hz,
            p.damping
        );
    }
}
