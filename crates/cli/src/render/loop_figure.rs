//! The loop report as a figure: Bode diagram with the margins, Nyquist plot, step.

use std::path::Path;

use anyhow::{Result, bail};
use control::freqgrid::GridOptions;
use control::report::LoopAnalysis;
use num_complex::Complex64;

use crate::plot::{self, Legend, Panel, Scale};

/// Plot the Bode diagram with the margins marked, the Nyquist plot and the step.
pub fn plot_report(path: &Path, b: &LoopAnalysis) -> Result<()> {
    let (f, l): (Vec<f64>, Vec<Complex64>) = match (&b.l, &b.l_frf) {
        (Some(z), _) => {
            let g = control::freqgrid::model_grid(z, &GridOptions::default());
            let f: Vec<f64> = g.iter().map(|w| w / (2.0 * std::f64::consts::PI)).collect();
            let l = g
                .iter()
                .map(|&w| control::freqgrid::eval_jw(z, w))
                .collect();
            (f, l)
        }
        (None, Some(m)) => (m.f_hz.clone(), m.h.clone()),
        _ => bail!("nothing to plot"),
    };
    let mag: Vec<f64> = l.iter().map(|v| 20.0 * v.norm().log10()).collect();
    let ph = plant::freq::unwrap_deg(&l.iter().map(|v| v.arg().to_degrees()).collect::<Vec<_>>());
    let m = &b.report.margins;
    let (mag_lo, mag_hi) = (
        mag.iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .max(-200.0),
        mag.iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
            .min(200.0),
    );
    let (ph_lo, ph_hi) = (
        ph.iter().copied().fold(f64::INFINITY, f64::min),
        ph.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let marks_gc: Vec<[f64; 2]> = m.gain_crossovers.iter().map(|g| [g.f_hz; 2]).collect();
    let marks_pc: Vec<[f64; 2]> = m.phase_crossovers.iter().map(|g| [g.f_hz; 2]).collect();
    let mag_span = [mag_lo, mag_hi];
    let ph_span = [ph_lo, ph_hi];
    let mut bode_mag =
        Panel::new("Open loop |L|", "frequency (Hz)", "magnitude (dB)").line("|L|", &f, &mag, 0);
    bode_mag.x_scale = Scale::Log;
    bode_mag.hlines.push((0.0, "0 dB".into()));
    for (i, x) in marks_gc.iter().enumerate() {
        let label = if i == 0 { "gain crossovers" } else { "" };
        bode_mag = bode_mag.dashed(label, x, &mag_span, 2);
    }
    for (i, x) in marks_pc.iter().enumerate() {
        let label = if i == 0 { "phase crossovers" } else { "" };
        bode_mag = bode_mag.dashed(label, x, &mag_span, 1);
    }
    let mut bode_ph =
        Panel::new("Open loop phase", "frequency (Hz)", "phase (deg)").line("arg L", &f, &ph, 0);
    bode_ph.x_scale = Scale::Log;
    bode_ph.hlines.push((-180.0, "-180 deg".into()));
    for x in &marks_gc {
        bode_ph = bode_ph.dashed("", x, &ph_span, 2);
    }
    for x in &marks_pc {
        bode_ph = bode_ph.dashed("", x, &ph_span, 1);
    }
    // Nyquist, clipped to |L| <= 4 around the critical point.
    let (re, im): (Vec<f64>, Vec<f64>) = l
        .iter()
        .map(|v| {
            if v.norm() > 4.0 {
                (f64::NAN, f64::NAN)
            } else {
                (v.re, v.im)
            }
        })
        .unzip();
    let circle: Vec<(f64, f64)> = (0..=100)
        .map(|k| {
            let t = k as f64 / 100.0 * 2.0 * std::f64::consts::PI;
            (t.cos(), t.sin())
        })
        .collect();
    let (cx, cy): (Vec<f64>, Vec<f64>) = circle.into_iter().unzip();
    let crit_x = [-1.0, -1.0];
    let crit_y = [-0.05, 0.05];
    let nyq = Panel::new("Nyquist (|L| <= 4)", "Re L", "Im L")
        .line("L(jw)", &re, &im, 0)
        .dashed("unit circle", &cx, &cy, 5)
        .line("-1", &crit_x, &crit_y, 1)
        .legend_at(Legend::UpperLeft);
    let mut panels = vec![bode_mag, bode_ph, nyq];
    let (tr_t, tr_y, tr_r, tr_u): (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) = match &b.trace {
        Some(tr) => (
            tr.t_s.iter().map(|t| t * 1e3).collect(),
            tr.position_um.clone(),
            tr.reference_um.clone(),
            tr.voltage_v.clone(),
        ),
        None => Default::default(),
    };
    if b.trace.is_some() {
        panels.push(
            Panel::new("Step response", "time (ms)", "position (um)")
                .line("position", &tr_t, &tr_y, 0)
                .dashed("reference", &tr_t, &tr_r, 5),
        );
        let mut pu =
            Panel::new("Control voltage", "time (ms)", "voltage (V)").line("u", &tr_t, &tr_u, 3);
        if let Some(st) = &b.report.step {
            pu.hlines.push((st.u_limits_v.0, "limits".into()));
            pu.hlines.push((st.u_limits_v.1, String::new()));
        }
        panels.push(pu);
    }
    plot::draw(path, &panels)
}
