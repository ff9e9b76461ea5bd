//! What `simulate` writes: the trace (CSV or MCAP), the plot and the report.

use super::*;

pub(super) fn ext_of(p: &Path, allowed: &[&str], flag: &str) -> Result<String> {
    let e = p
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if !allowed.contains(&e.as_str()) {
        bail!(
            "{flag} {}: unknown extension '{e}', expected one of .{}",
            p.display(),
            allowed.join(", .")
        );
    }
    Ok(e)
}

/// One signal of a trace file: its CSV column name and its MCAP topic.
pub(super) struct Column<'a> {
    pub csv: &'a str,
    pub signal: mcap_out::Signal<'a>,
}

impl<'a> Column<'a> {
    pub(super) fn new(
        csv: &'a str,
        topic: &'a str,
        unit: &'a str,
        quantity: &'a str,
        values: &'a [f64],
    ) -> Column<'a> {
        Column {
            csv,
            signal: mcap_out::Signal {
                topic,
                unit,
                quantity,
                values,
            },
        }
    }
}

/// Write signals sampled at `rate_hz` from t = 0 to `path`: CSV (the times `t_s` in a
/// `time_s` column first) or MCAP (one topic per signal), by the extension.
pub(super) fn write_columns(
    path: &Path,
    inputs: &[&Path],
    t_s: &[f64],
    columns: &[Column<'_>],
    rate_hz: f64,
    mcap: &crate::args::mcap::McapOutArgs,
) -> Result<()> {
    let ext = ext_of(path, &["csv", "mcap"], "-o")?;
    Ok(atomic::write_atomic(path, inputs, |w| {
        if ext == "csv" {
            let mut cols: Vec<(&str, &[f64])> = vec![("time_s", t_s)];
            cols.extend(columns.iter().map(|c| (c.csv, c.signal.values)));
            Ok(csv_out::write(w, &cols)?)
        } else {
            let signals: Vec<mcap_out::Signal<'_>> = columns
                .iter()
                .map(|c| mcap_out::Signal { ..c.signal })
                .collect();
            Ok(mcap_out::write_from(
                w,
                &signals,
                rate_hz,
                mcap.layout(),
                mcap.start_ns(),
            )?)
        }
    })?)
}

/// The columns of a loop trace.
pub(super) fn trace_columns(tr: &Trace) -> [Column<'_>; 6] {
    [
        Column::new(
            "reference_um",
            "/reference",
            "um",
            "reference position (sensor frame)",
            &tr.reference_um,
        ),
        Column::new(
            "position_um",
            "/position",
            "um",
            "true position (sensor frame)",
            &tr.position_um,
        ),
        Column::new(
            "measured_um",
            "/measured",
            "um",
            "measured position after noise, decoder and ADC",
            &tr.measured_um,
        ),
        Column::new(
            "voltage_v",
            "/voltage",
            "V",
            "actuator voltage after saturation and DAC",
            &tr.voltage_v,
        ),
        Column::new(
            "command_v",
            "/command",
            "V",
            "controller output before saturation",
            &tr.command_v,
        ),
        Column::new(
            "error_um",
            "/error",
            "um",
            "reference minus true position",
            &tr.error_um,
        ),
    ]
}

/// Min/max decimation to at most about `max_points` points (keeps peaks visible).
pub(super) fn decimate(t: &[f64], ys: &[&[f64]], max_points: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = t.len();
    if n <= max_points {
        return (t.to_vec(), ys.iter().map(|y| y.to_vec()).collect());
    }
    let bucket = n.div_ceil(max_points / 2);
    let mut tt = Vec::new();
    let mut out: Vec<Vec<f64>> = vec![Vec::new(); ys.len()];
    let mut start = 0;
    while start < n {
        let end = (start + bucket).min(n);
        tt.push(t[start]);
        tt.push(t[end - 1]);
        for (o, y) in out.iter_mut().zip(ys) {
            let seg = &y[start..end];
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            let (mut klo, mut khi) = (0, 0);
            for (k, v) in seg.iter().enumerate() {
                if *v < lo {
                    lo = *v;
                    klo = k;
                }
                if *v > hi {
                    hi = *v;
                    khi = k;
                }
            }
            if klo <= khi {
                o.push(lo);
                o.push(hi);
            } else {
                o.push(hi);
                o.push(lo);
            }
        }
        start = end;
    }
    (tt, out)
}

pub(super) fn draw(path: &Path, tr: &Trace, s: &Setup) -> Result<()> {
    let (t, cols) = decimate(
        &tr.t_s,
        &[
            &tr.reference_um,
            &tr.position_um,
            &tr.measured_um,
            &tr.voltage_v,
        ],
        6000,
    );
    let ctrl = s
        .controller
        .as_ref()
        .map_or("open loop".to_string(), |c| c.name.clone());
    let title = match s.cfg.u_limits_v {
        Some((lo, hi)) => format!("Actuator voltage (limits {lo} .. {hi} V)"),
        None => "Actuator voltage (no limits)".to_string(),
    };
    let mut volts = Panel::new(title, "time", "voltage (V)")
        .time_axis()
        .line("voltage", &t, &cols[3], 3);
    if let Some((lo, hi)) = s.cfg.u_limits_v {
        // Draw a limit only when the voltage comes near it, so small voltages stay legible.
        let vmin = cols[3].iter().copied().fold(f64::INFINITY, f64::min);
        let vmax = cols[3].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pad = 0.25 * (vmax - vmin).max(1.0);
        for l in [lo, hi] {
            if l >= vmin - pad && l <= vmax + pad {
                volts.hlines.push((l, format!("limit {l} V")));
            }
        }
    }
    let panels = [
        Panel::new(
            format!("{}: {}", s.reference_label, ctrl),
            "time",
            "position (um)",
        )
        .time_axis()
        .dashed("reference", &t, &cols[0], 5)
        .line("measured", &t, &cols[2], 2)
        .line("true position", &t, &cols[1], 0),
        volts,
    ];
    plot::draw(path, &panels)
}

pub(super) fn ms(v: Option<f64>) -> String {
    v.map_or("not reached".into(), |x| format!("{:.3} ms", x * 1e3))
}

pub(super) fn describe_loop(s: &Setup, args: &SimulateArgs) -> String {
    let mut parts = vec![format!("{} kHz sampled, ZOH plant", args.rate / 1e3)];
    match s.cfg.u_limits_v {
        Some((lo, hi)) => parts.push(format!("limits {lo}..{hi} V")),
        None => parts.push("no voltage limits".into()),
    }
    if let Some(q) = s.cfg.dac {
        parts.push(format!("DAC step {:.3} V", q.lsb));
    }
    if let Some(q) = s.cfg.decoder {
        parts.push(format!("decoder step {:.1} nm", q.lsb * 1e3));
    }
    if let Some(q) = s.cfg.adc {
        parts.push(format!("ADC step {:.2} nm", q.lsb * 1e3));
    }
    if !args.quantization {
        parts.push("ideal converters".into());
    } else if !has_converters(&s.plant) {
        parts.push("no converters in the plant file (nothing quantised)".into());
    }
    parts.push(if args.noise {
        format!("noise on (seed {})", args.seed)
    } else {
        "noise off".into()
    });
    parts.join(", ")
}

pub(super) fn print_report(s: &Setup, m: &RunMetrics, args: &SimulateArgs) {
    let ctrl = s.controller.as_ref().map_or("open loop".to_string(), |c| {
        format!("{} ({})", c.name, c.source_name)
    });
    println!(
        "piezoctl simulate: {} for {:.1} ms",
        s.reference_label,
        s.duration_s * 1e3
    );
    println!("  plant:      {} ({})", s.plant.name, s.plant.source_name);
    println!("  controller: {ctrl}");
    println!("  loop:       {}", describe_loop(s, args));
    if let Some(h) = &s.cfg.hysteresis {
        println!("  hysteresis: {}", compensation::describe(h));
    }
    println!();
    let row = |k: &str, v: String| println!("  {k:<28} {v}");
    if let Some(i) = &m.step {
        // As step_info / stepinfo: against the run's final value, not the reference.
        row("final value (metrics)", format!("{:.4} um", i.final_value));
        row("rise time (10-90 %)", ms(i.rise_time_s));
        row("rise time (0-90 %)", ms(i.rise_time_0_s));
        row(
            &format!("settling time ({} %)", i.settling_pct),
            i.settling_time_s
                .map_or("does not settle within the run".into(), |x| {
                    format!("{:.3} ms", x * 1e3)
                }),
        );
        row("overshoot", format!("{:.3} %", i.overshoot_pct));
        row("undershoot", format!("{:.3} %", i.undershoot_pct));
        row(
            "peak",
            format!("{:.4} um at {:.3} ms", i.peak, i.peak_time_s * 1e3),
        );
    }
    row(
        "steady-state error",
        format!(
            "{:.4} um (reference minus the mean position over the last 5 %)",
            m.steady_state_error_um
        ),
    );
    row(
        "voltage range",
        format!("{:.2} .. {:.2} V", m.u_min_v, m.u_max_v),
    );
    row(
        "time in saturation",
        format!("{:.2} %", 100.0 * m.saturation_fraction),
    );
    row("IAE", format!("{:.4e} um s", m.iae_um_s));
    row("ISE", format!("{:.4e} um^2 s", m.ise_um2_s));
    row(
        "max |error| (after 10 %)",
        format!("{:.4} um", m.max_abs_error_um),
    );
}

pub(super) fn json_report(s: &Setup, m: &RunMetrics, args: &SimulateArgs) -> serde_json::Value {
    let st = m.step.as_ref();
    json!({
        "reference": s.reference_label,
        "plant": s.plant.name,
        "plant_source": s.plant.source_name,
        "controller": s.controller.as_ref().map(|c| c.name.clone()),
        "controller_source": s.controller.as_ref().map(|c| c.source_name.clone()),
        "open_loop": s.controller.is_none(),
        "rate_hz": args.rate,
        "duration_s": s.duration_s,
        "limits_v": s.cfg.u_limits_v.map(|(a, b)| [a, b]),
        "quantization": args.quantization,
        "converters": converters_json(&s.cfg),
        "noise": args.noise,
        "seed": args.seed,
        "final_value_um": st.map(|i| i.final_value),
        "final_position_um": m.final_position_um,
        "rise_time_s": st.and_then(|i| i.rise_time_s),
        "rise_time_0_90_s": st.and_then(|i| i.rise_time_0_s),
        "settling_time_s": st.and_then(|i| i.settling_time_s),
        "settling_pct": st.map(|i| i.settling_pct),
        "overshoot_pct": st.map(|i| i.overshoot_pct),
        "undershoot_pct": st.map(|i| i.undershoot_pct),
        "peak_um": st.map(|i| i.peak),
        "peak_time_s": st.map(|i| i.peak_time_s),
        "steady_state_error_um": m.steady_state_error_um,
        "u_max_v": m.u_max_v,
        "u_min_v": m.u_min_v,
        "saturation_fraction": m.saturation_fraction,
        "iae_um_s": m.iae_um_s,
        "ise_um2_s": m.ise_um2_s,
        "max_abs_error_um": m.max_abs_error_um,
    })
}

/// The converters the loop modelled (`null` where ideal).
fn converters_json(cfg: &LoopConfig) -> serde_json::Value {
    json!({
        "dac_step_v": cfg.dac.map(|q| q.lsb),
        "decoder_step_um": cfg.decoder.map(|q| q.lsb),
        "adc_step_um": cfg.adc.map(|q| q.lsb),
    })
}
