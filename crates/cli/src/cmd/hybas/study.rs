//! `--trade-study` and `--table2`.

use std::io::Write;

use anyhow::{Result, anyhow};
use hybas::paper::{STOPPING_TOL_PCT, TABLE2};
use hybas::{
    Active, Drive, Solution, VoltageConvention, percent_error, stopping_band, trade_study,
};
use serde::Serialize;

use super::{HybasArgs, Inputs, figures};
use piezo_io::atomic::write_atomic;

/// One row of the Table 2 comparison.
#[derive(Debug, Serialize)]
pub struct Table2Line {
    /// Drive, V_RMS.
    pub v_rms: f64,
    /// Active elements.
    pub active: Active,
    /// piezoctl, peak convention, 1e6 / m^3.
    pub c_peak_1e6_per_m3: f64,
    /// piezoctl, RMS convention, 1e6 / m^3.
    pub c_rms_1e6_per_m3: f64,
    /// The paper's theoretical model, 1e6 / m^3.
    pub c_paper_theory_1e6_per_m3: f64,
    /// The paper's percent error of the theoretical value.
    pub paper_theory_percent_error: f64,
    /// The paper's computational model, 1e6 / m^3.
    pub c_paper_computational_1e6_per_m3: f64,
    /// Percent error of the paper's computational c in piezoctl's Eq 5 (`--convention`).
    pub paper_computational_percent_error: f64,
    /// c interval accepted by the paper's 0.001 % stopping rule around piezoctl's
    /// Eq 5 (`--convention`), 1e6 / m^3.
    pub stopping_band_1e6_per_m3: (f64, f64),
}

pub fn table2(args: &HybasArgs, inputs: &Inputs) -> Result<()> {
    let h = inputs.hybas(args)?;
    let solve = |v_rms, active, convention| -> Result<Solution> {
        h.solve(
            &Drive {
                v_rms,
                active,
                convention,
            },
            &inputs.settings,
        )
        .map_err(|e| anyhow!("Table 2 at {v_rms} V_RMS: {e}"))
    };
    let mut lines = Vec::new();
    for r in TABLE2 {
        let peak = solve(r.v_rms, r.active, VoltageConvention::Peak)?;
        let rms = solve(r.v_rms, r.active, VoltageConvention::Rms)?;
        let chosen = match inputs.convention {
            VoltageConvention::Peak => &peak,
            VoltageConvention::Rms => &rms,
        };
        let pct = percent_error(
            chosen,
            r.c_computational_1e6_per_m3 * 1e6,
            inputs.settings.quadrature,
        )?;
        let band = stopping_band(chosen, STOPPING_TOL_PCT, &inputs.settings)?;
        lines.push(Table2Line {
            v_rms: r.v_rms,
            active: r.active,
            c_peak_1e6_per_m3: peak.c_per_m3 * 1e-6,
            c_rms_1e6_per_m3: rms.c_per_m3 * 1e-6,
            c_paper_theory_1e6_per_m3: r.c_theory_1e6_per_m3,
            paper_theory_percent_error: r.theory_percent_error,
            c_paper_computational_1e6_per_m3: r.c_computational_1e6_per_m3,
            paper_computational_percent_error: pct,
            stopping_band_1e6_per_m3: (band.0 * 1e-6, band.1 * 1e-6),
        });
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&lines)?);
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "Table 2 (thesis Appendix A), c in 1e6/m^3: piezoctl with {} + {}, k = {:.4}, limits not enforced",
            h.negative.id,
            h.positive.id,
            h.geometry.clamping_ratio()
        )?;
        writeln!(
            out,
            "paper comp. err % = |LHS - RHS| / RHS of the paper's c in piezoctl's Eq 5 ({} convention);",
            conv_name(inputs.convention)
        )?;
        writeln!(
            out,
            "band = c accepted by the paper's stopping rule (err < {STOPPING_TOL_PCT} %) around piezoctl's Eq 5"
        )?;
        writeln!(
            out,
            "{:>6} {:>6} {:>10} {:>10} {:>10} {:>8} {:>10} {:>9} {:>10} {:>17}",
            "V_RMS",
            "active",
            "peak",
            "RMS",
            "theory",
            "err %",
            "comp.",
            "comp/pk",
            "comp err %",
            "band"
        )?;
        for l in &lines {
            writeln!(
                out,
                "{:>6} {:>6} {:>10.4} {:>10.4} {:>10.4} {:>8.4} {:>10.4} {:>9.4} {:>10.5} {:>8.4}-{:<8.4}",
                l.v_rms,
                l.active.label(),
                l.c_peak_1e6_per_m3,
                l.c_rms_1e6_per_m3,
                l.c_paper_theory_1e6_per_m3,
                l.paper_theory_percent_error,
                l.c_paper_computational_1e6_per_m3,
                l.c_paper_computational_1e6_per_m3 / l.c_peak_1e6_per_m3,
                l.paper_computational_percent_error,
                l.stopping_band_1e6_per_m3.0,
                l.stopping_band_1e6_per_m3.1
            )?;
        }
    }
    if let Some(path) = &args.output {
        write_atomic(path, &inputs.input_paths(), |w| {
            let mut c = csv::Writer::from_writer(w);
            c.write_record([
                "v_rms",
                "active",
                "c_peak_1e6_per_m3",
                "c_rms_1e6_per_m3",
                "c_paper_theory_1e6_per_m3",
                "paper_theory_percent_error",
                "c_paper_computational_1e6_per_m3",
                "paper_computational_percent_error",
                "band_lo_1e6_per_m3",
                "band_hi_1e6_per_m3",
            ])?;
            for l in &lines {
                c.write_record([
                    l.v_rms.to_string(),
                    l.active.label().to_string(),
                    format!("{:.6}", l.c_peak_1e6_per_m3),
                    format!("{:.6}", l.c_rms_1e6_per_m3),
                    l.c_paper_theory_1e6_per_m3.to_string(),
                    l.paper_theory_percent_error.to_string(),
                    l.c_paper_computational_1e6_per_m3.to_string(),
                    format!("{:.6}", l.paper_computational_percent_error),
                    format!("{:.6}", l.stopping_band_1e6_per_m3.0),
                    format!("{:.6}", l.stopping_band_1e6_per_m3.1),
                ])?;
            }
            c.flush()?;
            Ok(())
        })?;
    }
    if let Some(path) = &args.plot {
        figures::table2(path, &lines)?;
    }
    Ok(())
}

pub fn conv_name(c: VoltageConvention) -> &'static str {
    match c {
        VoltageConvention::Peak => "peak",
        VoltageConvention::Rms => "RMS",
    }
}

pub fn trade(args: &HybasArgs, inputs: &Inputs) -> Result<()> {
    let study = trade_study(
        &inputs.db,
        &inputs.geometry,
        &args.study_voltages,
        inputs.convention,
        &inputs.settings,
    )
    .map_err(|e| anyhow!("--trade-study: {e}"))?;
    if study.rows.is_empty() {
        let why: Vec<String> = study.skipped.iter().map(|s| s.reason.clone()).collect();
        return Err(anyhow!(
            "--study-voltages: no pair of materials can be driven at every study voltage: {}",
            why.join("; ")
        ));
    }
    let name = |id: &str| {
        inputs
            .db
            .get(id)
            .map(|m| m.name.clone())
            .unwrap_or_else(|_| id.to_string())
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&study)?);
    } else {
        let mut out = std::io::stdout().lock();
        let vs: Vec<String> = study
            .voltages_v_rms
            .iter()
            .map(|v| format!("{v}"))
            .collect();
        writeln!(
            out,
            "HYBAS trade study at {} V_RMS ({} convention), ranked by w_max with both components active at the highest voltage",
            vs.join(", "),
            conv_name(inputs.convention)
        )?;
        write!(
            out,
            "{:>4}  {:<27} {:<16}",
            "rank", "negative (ESC)", "positive (EAP)"
        )?;
        for v in &study.voltages_v_rms {
            write!(out, " {:>13}", format!("w_max@{v}V"))?;
        }
        writeln!(
            out,
            " {:>12} {:>12} {:>14}",
            "ESC-only", "EAP-only", "c (1e6/m^3)"
        )?;
        for r in &study.rows {
            write!(
                out,
                "{:>4}  {:<27} {:<16}",
                r.rank,
                name(&r.negative),
                name(&r.positive)
            )?;
            for p in &r.points {
                write!(out, " {:>10.3} um", p.both.w_max_m * 1e6)?;
            }
            let last = r.points.last().expect("one point per voltage");
            writeln!(
                out,
                " {:>9.3} um {:>9.3} um {:>14.4}",
                last.esc_only.w_max_m * 1e6,
                last.eap_only.w_max_m * 1e6,
                last.both.c_per_m3 * 1e-6
            )?;
        }
        for s in &study.skipped {
            writeln!(
                out,
                "  skipped {} + {}: {}",
                s.negative, s.positive, s.reason
            )?;
        }
    }
    if let Some(path) = &args.output {
        write_atomic(path, &inputs.input_paths(), |w| {
            let mut c = csv::Writer::from_writer(w);
            c.write_record([
                "rank", "negative", "positive", "v_rms", "active", "c_per_m3", "w_max_um",
            ])?;
            for r in &study.rows {
                for p in &r.points {
                    for (active, s) in [
                        (Active::Both, &p.both),
                        (Active::Esc, &p.esc_only),
                        (Active::Eap, &p.eap_only),
                    ] {
                        c.write_record([
                            r.rank.to_string(),
                            r.negative.clone(),
                            r.positive.clone(),
                            p.v_rms.to_string(),
                            active.label().to_string(),
                            format!("{:.9e}", s.c_per_m3),
                            format!("{:.9}", s.w_max_m * 1e6),
                        ])?;
                    }
                }
            }
            c.flush()?;
            Ok(())
        })?;
    }
    if let Some(path) = &args.plot {
        figures::trade(path, inputs, &study)?;
    }
    Ok(())
}
