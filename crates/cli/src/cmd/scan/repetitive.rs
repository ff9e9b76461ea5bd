//! `scan --repetitive`: the repetitive controller's design and check, its run, and its
//! part of the report (control::scan::repetitive).

use anyhow::{Result, bail};
use control::scan::repetitive::{
    self, RcDesign, Repetitive, RepetitiveOptions, RepetitiveRun, ZeroPhaseFir,
};
use control::scan::{LearningSource, RepetitiveStatus};
use piezo_io::frf_file;
use serde_json::{Value, json};

use super::{Scan, ScanArgs};

/// The repetitive controller of a scan: its design and, unless the check failed, its run.
pub(super) struct RcRun {
    pub design: RcDesign,
    pub run: Option<RepetitiveRun>,
}

/// `--rc-lead`: `auto` or a number of controller samples.
fn lead(s: &str) -> Result<Option<usize>> {
    if s.trim() == "auto" {
        return Ok(None);
    }
    match s.trim().parse::<usize>() {
        Ok(m) => Ok(Some(m)),
        Err(_) => bail!("--rc-lead '{s}': expected `auto` or a whole number of controller samples"),
    }
}

fn options(args: &ScanArgs) -> Result<RepetitiveOptions> {
    Ok(RepetitiveOptions {
        gain: args.rc_gain,
        lead: lead(&args.rc_lead)?,
        q_cutoff_hz: args.q_cutoff,
        gain_band: args.gain_band,
        phase_band_deg: args.phase_band,
    })
}

/// Check the flags before any work.
pub(super) fn check_args(args: &ScanArgs, n: usize, ts_s: f64) -> Result<()> {
    if !args.repetitive {
        return Ok(());
    }
    let o = options(args)?;
    o.validate()
        .map_err(|e| anyhow::anyhow!("--rc-gain/--q-cutoff/--gain-band/--phase-band: {e}"))?;
    // Q and a lead given by hand must fit in the period.
    let q = ZeroPhaseFir::gaussian(o.q_cutoff_hz, ts_s)
        .map_err(|e| anyhow::anyhow!("--q-cutoff: {e}"))?;
    Repetitive::new(n, o.lead.unwrap_or(0), o.gain, q)
        .map_err(|e| anyhow::anyhow!("--rc-lead/--q-cutoff: {e}"))?;
    if args.rc_periods < args.periods {
        bail!(
            "--rc-periods {}: fewer than the --periods {} measured",
            args.rc_periods,
            args.periods
        );
    }
    let total = n.saturating_mul(args.rc_periods as usize);
    if total > control::reference::MAX_HELD_SAMPLES {
        bail!(
            "--rc-periods: {total} samples a run, more than {}: fewer periods or a lower --rate",
            control::reference::MAX_HELD_SAMPLES
        );
    }
    Ok(())
}

/// Design the controller, print its check, run it unless the check fails (and --force
/// is not given).
pub(super) fn run(s: &mut Scan, args: &ScanArgs) -> Result<RcRun> {
    let src = match &args.frf {
        Some(p) => {
            if !s.inputs.contains(p) {
                s.inputs.push(p.clone());
            }
            LearningSource::Frf(frf_file::read_frf(p)?)
        }
        None => LearningSource::Model,
    };
    let (r, periods) = (&s.plan.period_um, args.rc_periods as usize);
    let design = repetitive::design(&s.model, &src, r, periods, &options(args)?)
        .map_err(|e| anyhow::anyhow!("--repetitive: {e}"))?;
    if !args.json {
        print_check(&design, args);
    }
    if !design.check.holds && !args.force {
        return Ok(RcRun { design, run: None });
    }
    let keep = args.output.is_some() || args.plot.is_some();
    let ff = s.inverse.as_ref().map(|i| i.feedforward_v.as_slice());
    let r = repetitive::run(&s.plan, &design, args.rc_periods as usize, ff, keep)?;
    if !args.json {
        print_run(&r, s.feedback.metrics.all.rms_error_um);
    }
    Ok(RcRun {
        design,
        run: Some(r),
    })
}

fn nm(um: f64) -> String {
    if um.is_finite() {
        format!("{:.2} nm", um * 1e3)
    } else {
        "infinite".into()
    }
}

fn print_check(d: &RcDesign, args: &ScanArgs) {
    let f = &d.filter;
    let c = &d.check;
    println!();
    println!(
        "repetitive control (plug-in, u = C (e + RC e)): kr {}, lead {} samples{}, Q a Gaussian of {} \
         taps ({:.3} at {} Hz)",
        f.gain,
        f.lead,
        if d.lead_automatic { " (chosen)" } else { "" },
        f.q.taps.len(),
        d.q_at_cutoff,
        args.q_cutoff
    );
    println!(
        "stability check |Q (1 - kr z^m T)| < 1 with the plant gain +-{} % and phase +-{} deg, on {} \
         frequencies up to Nyquist{}:",
        args.gain_band * 100.0,
        args.phase_band,
        c.frequencies,
        c.known_up_to_hz.map_or(String::new(), |f| format!(
            ", T taken as 0 above the FRF's {f} Hz"
        ))
    );
    println!(
        "  worst {:.4} at {:.1} Hz (nominal plant {:.4}; per period at the first harmonic {:.4}): {}",
        c.worst,
        c.worst_f_hz,
        c.nominal_worst,
        c.first_harmonic_factor,
        if c.holds {
            "HOLDS, the loop with the RC is stable over the band"
        } else if args.force {
            "FAILS (running anyway: --force)"
        } else {
            "FAILS: the RC is not run (--force runs it anyway)"
        }
    );
}

fn print_run(r: &RepetitiveRun, feedback_um: f64) {
    let n = r.periods.len();
    for p in &r.periods {
        println!(
            "  period {:>4}/{n}   RMS {:>10}  peak {:>10}  linearity {:.3} %",
            p.period + 1,
            nm(p.figures.rms_error_um),
            nm(p.figures.peak_error_um),
            p.figures.linearity_pct
        );
    }
    println!(
        "repetitive: RMS {} ({:.3} % of range) over the last {} period(s), {:.1} x below feedback \
         only{}",
        nm(r.last.all.rms_error_um),
        r.last.rms_error_pct_of_range,
        r.last.periods.len(),
        feedback_um / r.last.all.rms_error_um,
        if r.saturation_fraction > 0.0 {
            format!(
                "  SATURATED {:.2} % of samples",
                100.0 * r.saturation_fraction
            )
        } else {
            String::new()
        }
    );
}

/// Why the repetitive part failed, if it did.
pub(super) fn verdict(r: &RcRun, args: &ScanArgs) -> Option<String> {
    let c = &r.design.check;
    if !c.holds && !args.force {
        return Some(format!(
            "the repetitive controller's stability check fails: worst |Q (1 - kr z^m T)| = {:.4} at \
             {:.1} Hz with the plant gain +-{} % and phase +-{} deg; it was not run (--force runs it)",
            c.worst,
            c.worst_f_hz,
            args.gain_band * 100.0,
            args.phase_band
        ));
    }
    match r.run.as_ref().map(|x| x.status) {
        Some(RepetitiveStatus::Diverged) => {
            Some("the run under the repetitive controller diverged".into())
        }
        Some(RepetitiveStatus::ErrorGrew { best_um, last_um }) => Some(format!(
            "the repetitive controller did not converge: the RMS error of the last periods ({}) is more \
             than twice the best period's ({})",
            nm(last_um),
            nm(best_um)
        )),
        _ => None,
    }
}

fn finite(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// The `repetitive` object of `--json`.
pub(super) fn json(r: &RcRun, feedback_um: f64) -> Value {
    let f = &r.design.filter;
    let run = r.run.as_ref().map(|x| {
        json!({
            "periods": x.periods,
            "status": x.status,
            "improvement_factor": finite(feedback_um / x.last.all.rms_error_um),
            "final": {
                "rms_error_um": finite(x.last.all.rms_error_um),
                "rms_error_pct_of_range": finite(x.last.rms_error_pct_of_range),
                "peak_error_um": finite(x.last.all.peak_error_um),
                "linearity_pct": finite(x.last.all.linearity_pct),
                "saturation_fraction": x.saturation_fraction,
                "u_min_v": x.u_range_v.0,
                "u_max_v": x.u_range_v.1,
            },
        })
    });
    json!({
        "gain": f.gain,
        "lead_samples": f.lead,
        "lead_automatic": r.design.lead_automatic,
        "q_taps": f.q.taps.len(),
        "q_at_cutoff": r.design.q_at_cutoff,
        "stability_check": r.design.check,
        "run": run,
    })
}

/// The error per period of the repetitive run (% of range), and feedback alone's:
/// `[period, pct, span, feedback]`.
pub(super) fn per_period(r: &RepetitiveRun, s: &Scan) -> [Vec<f64>; 4] {
    let range = r.last.range_um;
    let (k, pct): (Vec<f64>, Vec<f64>) = r
        .periods
        .iter()
        .map(|p| {
            (
                (p.period + 1) as f64,
                100.0 * p.figures.rms_error_um / range,
            )
        })
        .unzip();
    let span = vec![1.0, k.last().copied().unwrap_or(1.0)];
    [
        k,
        pct,
        span,
        vec![s.feedback.metrics.rms_error_pct_of_range; 2],
    ]
}

/// The panel of [`per_period`]'s data.
pub(super) fn panel<'a>(d: &'a [Vec<f64>; 4], s: &Scan) -> crate::plot::Panel<'a> {
    let mut pan = crate::plot::Panel::new(
        format!(
            "repetitive control: RMS error over the central {} % of each line, per period",
            s.plan.central * 100.0
        ),
        "period",
        "RMS error (% of range)",
    )
    .line("repetitive", &d[0], &d[1], 2)
    .dashed("feedback only", &d[2], &d[3], 1);
    pan.x_scale = crate::plot::Scale::Linear;
    pan.hlines.push((1.0, "1 %".into()));
    pan
}
