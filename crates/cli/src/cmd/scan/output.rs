//! What `scan` prints and writes: the report (text or JSON), the per-iteration traces
//! (MCAP), the feedforward file and the plot; and its verdict.

use std::path::Path;

use anyhow::{Result, bail};
use control::scan::{ConvergenceCheck, IterationFigures, LearningStatus, ScanMetrics, Trial};
use piezo_io::feedforward_file::{self, Feedforward};
use piezo_io::{atomic, mcap_out};
use serde_json::{Value, json};

use super::{Scan, ScanArgs};
use crate::plot::{self, Panel};

fn ext(p: &Path) -> String {
    p.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// Every output checked before the work.
pub(super) fn check_outputs(args: &ScanArgs) -> Result<()> {
    for (p, flag, exts) in [
        (&args.output, "-o", &["mcap"][..]),
        (&args.feedforward_out, "--feedforward-out", &["csv"][..]),
        (&args.plot, "--plot", &["svg", "png"][..]),
    ] {
        if let Some(p) = p {
            if !exts.contains(&ext(p).as_str()) {
                bail!(
                    "{flag} {}: unknown extension '{}', expected .{}",
                    p.display(),
                    ext(p),
                    exts.join(", .")
                );
            }
            atomic::check_output(p, flag, exts, &[])?;
        }
    }
    if args.feedforward_out.is_some() && !args.inverse && args.ilc == 0 {
        bail!("--feedforward-out: there is no feedforward to write without --inverse or --ilc");
    }
    Ok(())
}

fn nm(um: f64) -> String {
    if um.is_finite() {
        format!("{:.2} nm", um * 1e3)
    } else {
        "infinite".into()
    }
}

fn line(name: &str, m: &ScanMetrics, sat: f64) {
    println!(
        "  {name:<24} RMS {:>10} ({:.3} % of range)  peak {:>10}  linearity {:.3} %{}",
        nm(m.all.rms_error_um),
        m.rms_error_pct_of_range,
        nm(m.all.peak_error_um),
        m.all.linearity_pct,
        if sat > 0.0 {
            format!("  SATURATED {:.2} % of samples", 100.0 * sat)
        } else {
            String::new()
        }
    );
}

pub(super) fn print_head(s: &Scan, args: &ScanArgs) {
    let p = &s.plan;
    println!("piezoctl scan: {}", s.profile);
    println!("  plant:      {}", s.plant_name);
    println!("  controller: {}", s.controller_name);
    println!(
        "  loop:       {} kHz sampled, limits {}, {} converters, noise {}{}",
        args.rate / 1e3,
        s.limits_v
            .map_or("none".into(), |(a, b)| format!("{a}..{b} V")),
        if args.quantization {
            "the plant file's"
        } else {
            "ideal"
        },
        if args.noise { "on" } else { "off" },
        if args.plant_gain_error != 0.0 {
            format!(
                ", plant gain off by {:+} % (filters from the file's plant)",
                args.plant_gain_error * 100.0
            )
        } else {
            String::new()
        }
    );
    println!(
        "  runs:       {} samples a period, {} warm-up and {} measured periods; metrics on the true \
         position over the central {} % of each line",
        p.n(),
        p.warmup_periods,
        p.periods,
        p.central * 100.0
    );
    println!();
    line(
        "feedback only",
        &s.feedback.metrics,
        s.feedback.saturation_fraction,
    );
    if let Some(i) = &s.inverse {
        line(
            "inverse feedforward",
            &i.trial.metrics,
            i.trial.saturation_fraction,
        );
        print_inverse(s, i);
    }
}

fn print_inverse(s: &Scan, i: &super::InverseRun) {
    let (lo, hi) = range(&i.feedforward_v);
    let what = match &i.zpetc {
        Some(z) => format!(
            "ZPETC, {} zero(s) left uncancelled{}, {} samples of preview",
            z.uncancelled_zeros.len(),
            if z.uncancelled_zeros.is_empty() {
                String::new()
            } else {
                format!(
                    " ({})",
                    z.uncancelled_zeros
                        .iter()
                        .map(|c| if c.im == 0.0 {
                            format!("{:.4}", c.re)
                        } else {
                            format!("{:.4}{:+.4}j", c.re, c.im)
                        })
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            },
            z.preview_samples()
        ),
        None => "exact periodic stable inverse".into(),
    };
    println!("    ({what}; feedforward {lo:.3}..{hi:.3} V)");
    if i.beyond_limits > 0.0 {
        let (a, b) = s.limits_v.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        println!(
            "    the inverse alone would saturate: {:.2} % of its samples beyond {a}..{b} V",
            100.0 * i.beyond_limits
        );
    }
}

fn range(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        })
}

pub(super) fn print_check(c: &ConvergenceCheck, args: &ScanArgs) {
    println!();
    println!(
        "convergence check |Q (1 - L T)| < 1 with the plant gain +-{} % and phase +-{} deg, on {} \
         frequencies{}{}:",
        args.gain_band * 100.0,
        args.phase_band,
        c.frequencies,
        if c.dc_excluded {
            " (DC left out: the controller integrates)"
        } else {
            ""
        },
        c.learnt_up_to_hz.map_or(String::new(), |f| format!(
            ", nothing learnt above the FRF's {f} Hz"
        ))
    );
    println!(
        "  worst {:.4} at {:.1} Hz (nominal plant {:.4}): {}",
        c.worst,
        c.worst_f_hz,
        c.nominal_worst,
        if c.holds {
            "HOLDS, the learning converges monotonically over the band"
        } else if args.force {
            "FAILS (learning anyway: --force)"
        } else {
            "FAILS: nothing is learnt (--force learns anyway)"
        }
    );
    println!();
}

pub(super) fn print_iteration(f: &IterationFigures, n: usize) {
    println!(
        "  iteration {:>3}/{n}   RMS {:>10} ({:.3} %)  peak {:>10}  linearity {:.3} %{}",
        f.iteration,
        nm(f.rms_error_um),
        f.rms_error_pct_of_range,
        nm(f.peak_error_um),
        f.linearity_pct,
        if f.saturation_fraction > 0.0 {
            format!("  SATURATED {:.2} %", 100.0 * f.saturation_fraction)
        } else {
            String::new()
        }
    );
}

fn metrics_json(t: &Trial) -> Value {
    json!({
        "rms_error_um": finite(t.metrics.all.rms_error_um),
        "rms_error_pct_of_range": finite(t.metrics.rms_error_pct_of_range),
        "peak_error_um": finite(t.metrics.all.peak_error_um),
        "linearity_pct": finite(t.metrics.all.linearity_pct),
        "saturation_fraction": t.saturation_fraction,
        "u_min_v": t.u_range_v.0,
        "u_max_v": t.u_range_v.1,
        "periods": t.metrics.periods,
    })
}

fn finite(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// Why the run failed, if it did.
fn verdict(s: &Scan, args: &ScanArgs) -> Option<String> {
    for (what, t) in [
        ("feedback-only", Some(&s.feedback)),
        ("inverse", s.inverse.as_ref().map(|i| &i.trial)),
    ] {
        if let Some(t) = t {
            if !t.status.is_finished() {
                return Some(format!("the {what} run diverged"));
            }
        }
    }
    if let Some(d) = &s.design {
        if !d.check.holds && !args.force {
            return Some(format!(
                "the convergence check fails: worst |Q (1 - L T)| = {:.4} at {:.1} Hz with the plant \
                 gain +-{} % and phase +-{} deg; nothing was learnt (--force learns anyway)",
                d.check.worst,
                d.check.worst_f_hz,
                args.gain_band * 100.0,
                args.phase_band
            ));
        }
    }
    if let Some(w) = s
        .repetitive
        .as_ref()
        .and_then(|r| super::repetitive::verdict(r, args))
    {
        return Some(w);
    }
    match s.learning.as_ref().map(|l| l.status) {
        Some(LearningStatus::Diverged { iteration }) => Some(format!(
            "the learning diverged: iteration {iteration}'s run became infinite"
        )),
        Some(LearningStatus::ErrorGrew { first_um, last_um }) => Some(format!(
            "the learning did not converge: the RMS error grew from {} to {}",
            nm(first_um),
            nm(last_um)
        )),
        _ => None,
    }
}

fn report_json(s: &Scan, args: &ScanArgs, why: &Option<String>) -> Value {
    let fb = s.feedback.metrics.all.rms_error_um;
    let inverse = s.inverse.as_ref().map(|i| {
        let (lo, hi) = range(&i.feedforward_v);
        json!({
            "method": match i.method { control::scan::InverseMethod::Zpetc => "zpetc", _ => "exact" },
            "preview_samples": i.zpetc.as_ref().map(|z| z.preview_samples()),
            "uncancelled_zeros": i.zpetc.as_ref().map(|z| z.uncancelled_zeros.iter().map(|c| [c.re, c.im]).collect::<Vec<_>>()),
            "feedforward_min_v": lo,
            "feedforward_max_v": hi,
            "beyond_limits_fraction": i.beyond_limits,
            "would_saturate": i.beyond_limits > 0.0,
            "improvement_factor": finite(fb / i.trial.metrics.all.rms_error_um),
            "run": metrics_json(&i.trial),
        })
    });
    let ilc = s.learning.as_ref().map(|l| {
        json!({
            "iterations": l.iterations,
            "status": l.status,
            "improvement_factor": finite(fb / l.iterations.last().map_or(f64::NAN, |f| f.rms_error_um)),
            "final": metrics_json(&l.last),
        })
    });
    json!({
        "profile": s.profile,
        "plant": s.plant_name,
        "controller": s.controller_name,
        "rate_hz": args.rate,
        "samples_per_period": s.plan.n(),
        "warmup_periods": s.plan.warmup_periods,
        "measured_periods": s.plan.periods,
        "central_pct": s.plan.central * 100.0,
        "range_um": s.feedback.metrics.range_um,
        "plant_gain_error_pct": args.plant_gain_error * 100.0,
        "feedback": metrics_json(&s.feedback),
        "inverse": inverse,
        "convergence_check": s.design.as_ref().map(|d| d.check),
        "ilc": ilc,
        "repetitive": s.repetitive.as_ref().map(|r| super::repetitive::json(r, fb)),
        "verdict": why.clone().unwrap_or_else(|| "ok".into()),
    })
}

/// Print the summary (or the JSON), write the outputs, and give the verdict.
pub(super) fn finish(s: &Scan, args: &ScanArgs) -> Result<()> {
    let why = verdict(s, args);
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report_json(s, args, &why))?
        );
    } else if let Some(l) = &s.learning {
        let last = l.iterations.last().expect("iteration 0 always runs");
        println!();
        println!(
            "learnt: RMS {} -> {} over {} iterations ({:.1} x below feedback only)",
            nm(s.feedback.metrics.all.rms_error_um),
            nm(last.rms_error_um),
            last.iteration,
            s.feedback.metrics.all.rms_error_um / last.rms_error_um
        );
    }
    let inputs: Vec<&Path> = s.inputs.iter().map(|p| p.as_path()).collect();
    if let Some(p) = &args.feedforward_out {
        let u = s
            .learning
            .as_ref()
            .map(|l| l.feedforward_v.clone())
            .or_else(|| s.inverse.as_ref().map(|i| i.feedforward_v.clone()))
            .expect("checked before the work");
        let ff = Feedforward {
            rate_hz: args.rate,
            periodic: true,
            voltage_v: u,
            reference_um: Some(s.plan.period_um.clone()),
        };
        let note = format!("{}; {}; {}", s.profile, s.plant_name, s.controller_name);
        feedforward_file::write_feedforward(p, &inputs, &ff, &note)?;
    }
    if let Some(p) = &args.output {
        write_traces(p, &inputs, s, args.rate)?;
    }
    if let Some(p) = &args.plot {
        draw(p, s)?;
    }
    match why {
        Some(w) => {
            if !args.json {
                println!("verdict: {w}");
            }
            Err(crate::outcome::Failed::new(w).into())
        }
        None => Ok(()),
    }
}

/// The runs kept, named: feedback, inverse, iteration_00 ...
fn runs(s: &Scan) -> Vec<(String, &control::Trace)> {
    let mut v = Vec::new();
    if let Some(t) = &s.feedback.trace {
        v.push(("feedback".to_string(), t));
    }
    if let Some(t) = s.inverse.as_ref().and_then(|i| i.trial.trace.as_ref()) {
        v.push(("inverse".to_string(), t));
    }
    if let Some(l) = &s.learning {
        for (k, t) in l.traces.iter().enumerate() {
            v.push((format!("iteration_{k:02}"), t));
        }
    }
    if let Some(t) = s
        .repetitive
        .as_ref()
        .and_then(|r| r.run.as_ref()?.trace.as_ref())
    {
        v.push(("repetitive".to_string(), t));
    }
    v
}

fn write_traces(p: &Path, inputs: &[&Path], s: &Scan, rate_hz: f64) -> Result<()> {
    let runs = runs(s);
    let topics: Vec<[String; 4]> = runs
        .iter()
        .map(|(n, _)| ["reference", "position", "error", "voltage"].map(|q| format!("/{n}/{q}")))
        .collect();
    let mut signals = Vec::new();
    for ((_, t), tp) in runs.iter().zip(&topics) {
        for (i, (unit, quantity, values)) in [
            ("um", "reference position (sensor frame)", &t.reference_um),
            ("um", "true position (sensor frame)", &t.position_um),
            ("um", "tracking error reference - position", &t.error_um),
            ("V", "voltage applied to the actuator", &t.voltage_v),
        ]
        .into_iter()
        .enumerate()
        {
            signals.push(mcap_out::Signal {
                topic: &tp[i],
                unit,
                quantity,
                values,
            });
        }
    }
    Ok(atomic::write_atomic(p, inputs, |w| {
        Ok(mcap_out::write_from(
            w,
            &signals,
            rate_hz,
            mcap_out::Layout::Block(1000),
            0,
        )?)
    })?)
}

fn draw(p: &Path, s: &Scan) -> Result<()> {
    let rc = s.repetitive.as_ref().and_then(|r| r.run.as_ref());
    let rc = rc.map(|r| super::repetitive::per_period(r, s));
    let mut panels = Vec::new();
    let (its, pct): (Vec<f64>, Vec<f64>) = s
        .learning
        .as_ref()
        .map(|l| {
            l.iterations
                .iter()
                .map(|f| (f.iteration as f64, f.rms_error_pct_of_range))
                .unzip()
        })
        .unwrap_or_default();
    let fb = [s.feedback.metrics.rms_error_pct_of_range; 2];
    let span = [0.0, its.last().copied().unwrap_or(1.0)];
    if !its.is_empty() {
        let mut pan = Panel::new(
            format!(
                "RMS error over the central {} % of each line",
                s.plan.central * 100.0
            ),
            "iteration",
            "RMS error (% of range)",
        )
        .line("learning", &its, &pct, 0)
        .dashed("feedback only", &span, &fb, 1);
        pan.x_scale = plot::Scale::Linear;
        pan.hlines.push((1.0, "1 %".into()));
        panels.push(pan);
    }
    if let Some(d) = &rc {
        panels.push(super::repetitive::panel(d, s));
    }
    // The last measured period of each run kept.
    let n = s.plan.n();
    let runs = runs(s);
    let t: Vec<f64> = (0..n).map(|k| k as f64 * s.plan.cfg.ts_s).collect();
    let start = |tr: &control::Trace| tr.position_um.len().saturating_sub(n);
    let mut pos = Panel::new("the last measured period", "", "position (um)").time_axis();
    let mut err = Panel::new("tracking error", "", "error (um)").time_axis();
    if let Some((_, tr)) = runs.first() {
        pos = pos.dashed("reference", &t, &tr.reference_um[start(tr)..], 5);
    }
    // Feedback, the inverse, the repetitive run and the last iteration.
    let mut shown: Vec<&(String, &control::Trace)> = runs
        .iter()
        .filter(|(n, _)| !n.starts_with("iteration"))
        .collect();
    if let Some(last) = runs.iter().rfind(|(n, _)| n.starts_with("iteration")) {
        shown.push(last);
    }
    for (i, (name, tr)) in shown.into_iter().enumerate() {
        pos = pos.line(name.replace('_', " "), &t, &tr.position_um[start(tr)..], i);
        err = err.line(name.replace('_', " "), &t, &tr.error_um[start(tr)..], i);
    }
    panels.push(pos);
    panels.push(err);
    plot::draw(p, &panels)
}
