//! The loop report as a figure: Bode diagram with the margins written on it (as MATLAB's
//! `margin` and python-control's `bode_plot(display_margins=True)` do), Nyquist plot with
//! equal axes and the critical point, step and control voltage.

use std::f64::consts::PI;
use std::path::Path;

use anyhow::{Result, bail};
use control::freqgrid::GridOptions;
use control::report::LoopAnalysis;
use num_complex::Complex64;
use plant::Timebase;

use crate::plot::{self, Mark, Panel, Scale};

/// Plot the Bode diagram with the margins marked, the Nyquist plot and the step.
pub fn plot_report(path: &Path, b: &LoopAnalysis) -> Result<()> {
    with_panels(b, |panels| plot::draw(path, panels))
}

/// A frequency in Hz with three significant digits: "512 Hz", "8.31 kHz".
pub fn hz(f: f64) -> String {
    let (v, unit) = match f.abs() {
        a if a >= 1e6 => (f / 1e6, "MHz"),
        a if a >= 1e3 => (f / 1e3, "kHz"),
        _ => (f, "Hz"),
    };
    let d = if v.abs() >= 100.0 {
        0
    } else if v.abs() >= 10.0 {
        1
    } else {
        2
    };
    format!("{v:.d$} {unit}")
}

/// The loop's frequency response to plot: on a model, up to the Nyquist frequency when
/// the loop is sampled (a discrete `L`, or a step run at a controller period).
fn response(b: &LoopAnalysis) -> Result<(Vec<f64>, Vec<Complex64>, Option<f64>)> {
    let ts = match (&b.l, &b.report.step) {
        (Some(z), _) if matches!(z.timebase, Timebase::Discrete { .. }) => match z.timebase {
            Timebase::Discrete { ts_s } => Some(ts_s),
            Timebase::Continuous => None,
        },
        (_, Some(st)) => Some(st.ts_s),
        _ => None,
    };
    let w_nyq = ts.map(|t| PI / t);
    match (&b.l, &b.l_frf) {
        (Some(z), _) => {
            let g: Vec<f64> = if matches!(z.timebase, Timebase::Discrete { .. }) {
                let hi = w_nyq.unwrap_or(PI);
                let n = 2000;
                (0..=n)
                    .map(|k| hi * 10f64.powf(-5.0 * (1.0 - k as f64 / n as f64)))
                    .collect()
            } else {
                let all = control::freqgrid::model_grid(z, &GridOptions::default());
                match w_nyq {
                    Some(wn) if all.last().is_some_and(|w| *w > wn) => {
                        let mut g: Vec<f64> = all.into_iter().filter(|w| *w < wn).collect();
                        g.push(wn);
                        g
                    }
                    _ => all,
                }
            };
            let f = g.iter().map(|w| w / (2.0 * PI)).collect();
            Ok((f, z.freqresp(&g), w_nyq.map(|w| w / (2.0 * PI))))
        }
        (None, Some(m)) => Ok((m.f_hz.clone(), m.h.clone(), None)),
        _ => bail!("nothing to plot"),
    }
}

/// Build the figure's panels and hand them to `sink` (the file, or a figure test).
pub fn with_panels<R>(b: &LoopAnalysis, sink: impl FnOnce(&[Panel<'_>]) -> Result<R>) -> Result<R> {
    let (f, l, f_nyq) = response(b)?;
    let mag: Vec<f64> = l.iter().map(|v| 20.0 * v.norm().log10()).collect();
    let ph = plant::freq::unwrap_deg(&l.iter().map(|v| v.arg().to_degrees()).collect::<Vec<_>>());
    let m = &b.report.margins;
    let finite = mag.iter().copied().filter(|x| x.is_finite());
    let lo = finite.clone().fold(f64::INFINITY, f64::min).max(-200.0);
    let hi = finite.fold(f64::NEG_INFINITY, f64::max).min(200.0);
    // The unwrapped phase at f (linear interpolation on the grid).
    let at = |v: &[f64], x: f64| -> f64 {
        let k = f.partition_point(|q| *q < x).clamp(1, f.len().max(2) - 1);
        if f.len() < 2 {
            return v.first().copied().unwrap_or(f64::NAN);
        }
        let t = (x - f[k - 1]) / (f[k] - f[k - 1]);
        v[k - 1] + t.clamp(0.0, 1.0) * (v[k] - v[k - 1])
    };
    let gm_text = match &m.gain {
        Some(g) => format!("GM {:.2} dB at {}", g.gain_margin_db, hz(g.f_hz)),
        None => "GM infinite".to_string(),
    };
    let pm_text = match &m.phase {
        Some(p) => format!("PM {:.1} deg at {}", p.phase_margin_deg, hz(p.f_hz)),
        None => "PM: no gain crossover".to_string(),
    };
    let gm_seg = m.gain.map(|g| ([g.f_hz; 2], [0.0, -g.gain_margin_db]));
    let pm_seg = m.phase.map(|p| {
        let y = at(&ph, p.f_hz);
        ([p.f_hz; 2], [y - p.phase_margin_deg, y])
    });
    let pm_ref = pm_seg.map_or(-180.0, |s| s.1[0]);
    let upto = f_nyq.map_or(String::new(), |fq| {
        format!(", to the Nyquist frequency {}", hz(fq))
    });
    let mut bode_mag = Panel::new(
        format!("Open loop |L|: {gm_text}, {pm_text}{upto}"),
        "frequency (Hz)",
        "magnitude (dB)",
    )
    .line("|L|", &f, &mag, 0);
    bode_mag.x_scale = Scale::Log;
    bode_mag.y_range = (lo < hi).then(|| {
        let pad = 0.05 * (hi.max(0.0) - lo.min(0.0));
        (lo.min(0.0) - pad, hi.max(0.0) + pad)
    });
    bode_mag.hlines.push((0.0, "0 dB".into()));
    if let Some((x, y)) = &gm_seg {
        bode_mag = bode_mag.line(gm_text.clone(), x, y, 1);
    }
    for g in &m.gain_crossovers {
        bode_mag.marks.push(Mark {
            label: String::new(),
            at: (g.f_hz, 0.0),
            color: 2,
        });
    }
    let mut bode_ph =
        Panel::new("Open loop phase", "frequency (Hz)", "phase (deg)").line("arg L", &f, &ph, 0);
    bode_ph.x_scale = Scale::Log;
    bode_ph.hlines.push((pm_ref, format!("{pm_ref:.0} deg")));
    if let Some((x, y)) = &pm_seg {
        bode_ph = bode_ph.line(pm_text.clone(), x, y, 2);
    }
    // Nyquist, |L| <= 4 around the critical point, both signs of the frequency.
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
    let im_neg: Vec<f64> = im.iter().map(|v| -v).collect();
    let (cx, cy): (Vec<f64>, Vec<f64>) = (0..=200)
        .map(|k| {
            let t = k as f64 / 200.0 * 2.0 * PI;
            (t.cos(), t.sin())
        })
        .unzip();
    let mut nyq = Panel::new(
        "Nyquist (|L| <= 4, |Im L| <= 2), equal axes",
        "Re L",
        "Im L",
    )
    .line("L(jw), w > 0", &re, &im, 0)
    .dashed("w < 0", &re, &im_neg, 0)
    .dashed("unit circle", &cx, &cy, 5);
    nyq.equal_aspect = true;
    // A wide panel: the imaginary axis sets the scale, kept to the unit circle's region.
    let im_max = im
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(1.0f64, |a, v| a.max(v.abs()));
    nyq.y_range = Some((-im_max.min(2.0) * 1.05, im_max.min(2.0) * 1.05));
    nyq.marks.push(Mark {
        label: "-1".into(),
        at: (-1.0, 0.0),
        color: 1,
    });
    let mut panels = vec![bode_mag, bode_ph, nyq];
    panels.extend(step_panels(b));
    sink(&panels)
}

/// The step response and the control voltage (on the signal's scale, the limits dashed
/// where the signal comes near them).
fn step_panels(b: &LoopAnalysis) -> Vec<Panel<'_>> {
    let Some(tr) = &b.trace else {
        return Vec::new();
    };
    let step = Panel::new("Step response", "time", "position (um)")
        .time_axis()
        .line("position", &tr.t_s, &tr.position_um, 0)
        .dashed("reference", &tr.t_s, &tr.reference_um, 5);
    let mut pu = Panel::new("Control voltage", "time", "voltage (V)")
        .time_axis()
        .line("u", &tr.t_s, &tr.voltage_v, 3);
    if let Some(st) = &b.report.step {
        let (lo, hi) = st.u_limits_v;
        pu.title = format!("Control voltage (limits {lo} .. {hi} V)");
        pu.limits = vec![(lo, "limit".into()), (hi, "limit".into())];
    }
    vec![step, pu]
}

#[cfg(test)]
#[path = "loop_figure_tests.rs"]
mod tests;
