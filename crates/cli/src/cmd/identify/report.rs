//! The report of `piezoctl identify`: what was found, as text or JSON.

use serde::Serialize;

use sysid::model::PolyModel;
use sysid::pem::FitStatus;

/// One fitted candidate and its validation fit.
#[derive(Debug, Serialize)]
pub(super) struct Candidate {
    pub(super) name: String,
    pub(super) fit_percent: f64,
    pub(super) status: Option<FitStatus>,
    pub(super) iterations: Option<usize>,
}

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
    pub(super) sample_rate_hz: f64,
    pub(super) notes: Vec<String>,
    pub(super) validation: String,
    pub(super) initial_state: String,
    pub(super) resonances_hz: Vec<f64>,
    pub(super) antiresonances_hz: Vec<f64>,
    pub(super) low_coherence_bins: usize,
    pub(super) arx_delay: Option<usize>,
    pub(super) arx_order_chosen: Option<(usize, usize)>,
    pub(super) arx_cancellations: Option<usize>,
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
}

/// Roots of `z` (zeros or poles) with their modes.
pub(super) fn roots_out(z: &plant::Zpk, zeros: bool) -> Vec<RootOut> {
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
    println!(
        "{}: {} samples at {} Hz; input {}, output {}",
        r.file, r.samples, r.sample_rate_hz, r.input, r.output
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
            .map(|f| format!("{f:.1}"))
            .collect::<Vec<_>>()
            .join(", ");
        format!("{s} Hz")
    };
    println!(
        "FRF: resonances {}; anti-resonances {}; {} bins below coherence 0.6",
        list(&r.resonances_hz),
        list(&r.antiresonances_hz),
        r.low_coherence_bins
    );
    if let (Some(nk), Some((na, nb))) = (r.arx_delay, r.arx_order_chosen) {
        println!(
            "ARX procedure: delay {nk} samples; AIC order [{na} {nb}]; {} pole-zero cancellations",
            r.arx_cancellations.unwrap_or(0)
        );
    }
    println!(
        "fit % (Eq 3.13) on {} (initial state {}):",
        r.validation, r.initial_state
    );
    for c in &r.candidates {
        let st = c
            .status
            .map(|s| format!("  ({s:?}, {} iterations)", c.iterations.unwrap_or(0)))
            .unwrap_or_default();
        println!("  {:<20} {:>7.2} %{st}", c.name, c.fit_percent);
        if c.status.is_some_and(|s| !s.converged()) {
            println!(
                "  {:<20} note: did not converge ({:?}): the best iterate is reported",
                "",
                c.status.expect("checked")
            );
        }
    }
    println!("chosen: {}", r.chosen);
    for (what, v) in [("poles", &r.poles), ("zeros", &r.zeros)] {
        for p in v.iter().filter(|p| p.im >= 0.0) {
            println!(
                "  {what:<5} {:>12.6} {:+.6}i   {:>9.1} Hz  damping {:.4}",
                p.re, p.im, p.f_hz, p.damping
            );
        }
    }
    if let (Some(db), Some(g)) = (r.dc_gain_db, r.dc_gain) {
        println!("DC gain {db:.2} dB ({g:+.5} output units per input unit)");
    }
    if !r.continuous_poles.is_empty() {
        println!(
            "continuous (matched d2c, thesis Eq 3.14): gain {:.4e}",
            r.continuous_gain.unwrap_or(f64::NAN)
        );
        for p in r.continuous_poles.iter().filter(|p| p.im >= 0.0) {
            println!(
                "  pole {:>10.1} {:+.1}i   {:>9.1} Hz  damping {:.4}",
                p.re, p.im, p.f_hz, p.damping
            );
        }
        for z in r.continuous_zeros.iter().filter(|p| p.im >= 0.0) {
            println!(
                "  zero {:>10.1} {:+.1}i   {:>9.1} Hz  damping {:.4}",
                z.re, z.im, z.f_hz, z.damping
            );
        }
    }
}
