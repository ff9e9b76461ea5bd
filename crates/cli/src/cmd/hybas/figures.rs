//! Figures: the displacement profile, the trade study (the paper's Figs 3-7) and the
//! Table 2 comparison.

use std::path::Path;

use anyhow::{Result, anyhow};
use hybas::{Active, Drive, Hybas, Solution, TradeStudy};

use super::Inputs;
use super::study::Table2Line;
use crate::plot::{Legend, Panel, draw};

/// Profile points drawn per line.
const N: usize = 101;

fn xy(sol: &Solution) -> (Vec<f64>, Vec<f64>) {
    sol.profile(N)
        .into_iter()
        .map(|(x, w)| (x * 1e3, w * 1e6))
        .unzip()
}

/// One profile.
pub fn profile(path: &Path, h: &Hybas<'_>, drive: &Drive, sol: &Solution) -> Result<()> {
    let (x, y) = xy(sol);
    let title = format!(
        "HYBAS profile: {} + {}, {} active, {} V_RMS (w_max = {:.3} um)",
        h.negative.id,
        h.positive.id,
        drive.active.label(),
        drive.v_rms,
        sol.w_max_m * 1e6
    );
    let panel = Panel::new(title, "x (mm)", "w (um)").line(
        format!("c = {:.4e} 1/m^3", sol.c_per_m3),
        &x,
        &y,
        0,
    );
    draw(path, &[panel])
}

struct Line {
    label: String,
    x: Vec<f64>,
    y: Vec<f64>,
    color: usize,
    dashed: bool,
}

fn panel<'a>(title: String, x_label: &str, y_label: &str, lines: &'a [Line]) -> Panel<'a> {
    let mut p = Panel::new(title, x_label, y_label);
    for l in lines {
        p = if l.dashed {
            p.dashed(l.label.clone(), &l.x, &l.y, l.color)
        } else {
            p.line(l.label.clone(), &l.x, &l.y, l.color)
        };
    }
    p
}

fn profile_line(label: String, sol: &Solution, color: usize, dashed: bool) -> Line {
    let (x, y) = xy(sol);
    Line {
        label,
        x,
        y,
        color,
        dashed,
    }
}

/// The trade study: Figs 3 and 4 (both active at the lowest and highest voltage),
/// 5 (ESC only), 6 (EAP only) and 7 (w_max against V_RMS).
pub fn trade(path: &Path, inputs: &Inputs, study: &TradeStudy) -> Result<()> {
    let (ilo, vlo) = extreme(&study.voltages_v_rms, false);
    let (ihi, vhi) = extreme(&study.voltages_v_rms, true);
    let label = |n: &str, p: &str| format!("{n} + {p}");
    let both = |i: usize| -> Vec<Line> {
        study
            .rows
            .iter()
            .enumerate()
            .map(|(k, r)| {
                profile_line(label(&r.negative, &r.positive), &r.points[i].both, k, false)
            })
            .collect()
    };
    let fig3 = both(ilo);
    let fig4 = both(ihi);
    // One line per material and voltage; dashed at the lowest voltage.
    let mut fig5 = Vec::new();
    let mut fig6 = Vec::new();
    let mut negs: Vec<&str> = Vec::new();
    let mut poss: Vec<&str> = Vec::new();
    for r in &study.rows {
        if !negs.contains(&r.negative.as_str()) {
            negs.push(&r.negative);
            for (i, p) in r.points.iter().enumerate() {
                let dashed = i == ilo && study.voltages_v_rms.len() > 1;
                fig5.push(profile_line(
                    format!(
                        "{} @ {} V_RMS{}",
                        r.negative,
                        p.v_rms,
                        if dashed { " (dashed)" } else { "" }
                    ),
                    &p.esc_only,
                    negs.len() - 1,
                    dashed,
                ));
            }
        }
        if !poss.contains(&r.positive.as_str()) {
            poss.push(&r.positive);
            for (i, p) in r.points.iter().enumerate() {
                let dashed = i == ilo && study.voltages_v_rms.len() > 1;
                fig6.push(profile_line(
                    format!(
                        "{} @ {} V_RMS{}",
                        r.positive,
                        p.v_rms,
                        if dashed { " (dashed)" } else { "" }
                    ),
                    &p.eap_only,
                    poss.len() - 1,
                    dashed,
                ));
            }
        }
    }
    let mut fig7 = Vec::new();
    let steps = 40;
    let mut v_limit = f64::INFINITY;
    for (k, r) in study.rows.iter().enumerate() {
        let h = Hybas::new(
            &inputs.geometry,
            inputs.db.get(&r.negative)?,
            inputs.db.get(&r.positive)?,
        )?;
        v_limit = v_limit.min(h.max_v_rms());
        let mut x = Vec::with_capacity(steps + 1);
        let mut y = Vec::with_capacity(steps + 1);
        for j in 0..=steps {
            // Denser near zero, where w_max ~ sqrt(V) is steep.
            let v_rms = vhi * (j as f64 / steps as f64).powi(2);
            let d = Drive {
                v_rms,
                active: Active::Both,
                convention: inputs.convention,
            };
            let s = h
                .solve(&d, &inputs.settings)
                .map_err(|e| anyhow!("Fig 7 at {v_rms} V_RMS: {e}"))?;
            x.push(v_rms);
            y.push(s.w_max_m * 1e6);
        }
        fig7.push(Line {
            label: label(&r.negative, &r.positive),
            x,
            y,
            color: k,
            dashed: false,
        });
    }
    let limit_note = if v_limit.is_finite() {
        format!(" (field limit of the weakest material: {v_limit:.0} V_RMS)")
    } else {
        String::new()
    };
    let panels = [
        panel(
            format!("Fig 3: both components active, {vlo} V_RMS"),
            "x (mm)",
            "w (um)",
            &fig3,
        ),
        panel(
            format!("Fig 4: both components active, {vhi} V_RMS"),
            "x (mm)",
            "w (um)",
            &fig4,
        ),
        panel(
            "Fig 5: ESC only (dashed: lowest voltage)".into(),
            "x (mm)",
            "w (um)",
            &fig5,
        ),
        panel(
            "Fig 6: EAP only (dashed: lowest voltage)".into(),
            "x (mm)",
            "w (um)",
            &fig6,
        ),
        panel(
            format!("Fig 7: centre deflection, both components active{limit_note}"),
            "drive (V_RMS)",
            "w_max (um)",
            &fig7,
        )
        .legend_at(Legend::UpperLeft),
    ];
    draw(path, &panels)
}

fn extreme(v: &[f64], max: bool) -> (usize, f64) {
    let mut best = (0, v[0]);
    for (i, &x) in v.iter().enumerate() {
        if (max && x > best.1) || (!max && x < best.1) {
            best = (i, x);
        }
    }
    best
}

/// Table 2: c against V_RMS for EAP, ESC and both, piezoctl next to the paper.
pub fn table2(path: &Path, lines: &[Table2Line]) -> Result<()> {
    let mut sets = Vec::new();
    for active in Active::ALL {
        let rows: Vec<&Table2Line> = lines.iter().filter(|l| l.active == active).collect();
        let x: Vec<f64> = rows.iter().map(|l| l.v_rms).collect();
        let col = |f: fn(&Table2Line) -> f64| rows.iter().map(|l| f(l)).collect::<Vec<f64>>();
        sets.push((
            active,
            vec![
                Line {
                    label: "piezoctl, peak voltage".into(),
                    x: x.clone(),
                    y: col(|l| l.c_peak_1e6_per_m3),
                    color: 0,
                    dashed: false,
                },
                Line {
                    label: "piezoctl, RMS voltage".into(),
                    x: x.clone(),
                    y: col(|l| l.c_rms_1e6_per_m3),
                    color: 2,
                    dashed: false,
                },
                Line {
                    label: "paper, computational".into(),
                    x: x.clone(),
                    y: col(|l| l.c_paper_computational_1e6_per_m3),
                    color: 1,
                    dashed: true,
                },
                Line {
                    label: "paper, theoretical".into(),
                    x,
                    y: col(|l| l.c_paper_theory_1e6_per_m3),
                    color: 3,
                    dashed: true,
                },
            ],
        ));
    }
    let panels: Vec<Panel<'_>> = sets
        .iter()
        .map(|(a, ls)| {
            panel(
                format!("Table 2: c, {} active", a.label()),
                "drive (V_RMS)",
                "c (1e6 / m^3)",
                ls,
            )
            .legend_at(Legend::UpperLeft)
        })
        .collect();
    draw(path, &panels)
}
