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

/// One loop response on the figure.
struct Curve {
    label: &'static str,
    f: Vec<f64>,
    l: Vec<Complex64>,
    mag: Vec<f64>,
    ph: Vec<f64>,
}

impl Curve {
    fn new(label: &'static str, f: Vec<f64>, l: Vec<Complex64>) -> Curve {
        let mag = l.iter().map(|v| 20.0 * v.norm().log10()).collect();
        let ph =
            plant::freq::unwrap_deg(&l.iter().map(|v| v.arg().to_degrees()).collect::<Vec<_>>());
        Curve {
            label,
            f,
            l,
            mag,
            ph,
        }
    }

    /// The unwrapped phase at `x` (linear interpolation on the grid).
    fn phase_at(&self, x: f64) -> f64 {
        let (f, v) = (&self.f, &self.ph);
        if f.len() < 2 {
            return v.first().copied().unwrap_or(f64::NAN);
        }
        let k = f.partition_point(|q| *q < x).clamp(1, f.len() - 1);
        let t = (x - f[k - 1]) / (f[k] - f[k - 1]);
        v[k - 1] + t.clamp(0.0, 1.0) * (v[k] - v[k - 1])
    }
}

/// The margins drawn: (GM dB, its Hz), (PM deg, its Hz), the gain crossovers (Hz).
struct Drawn {
    gm: Option<(f64, f64)>,
    pm: Option<(f64, f64)>,
    crossovers: Vec<f64>,
}

/// The curves to draw, the first the one the margins are of: on a model with a sampled
/// loop, the sampled loop's `L(e^{jwTs})` up to Nyquist (the loop that runs, the margins
/// the report gives) and the continuous `L(jw)` beside it; else the one response.
fn curves(b: &LoopAnalysis) -> Result<(Vec<Curve>, Drawn, Option<f64>)> {
    let (f, l, f_nyq) = response(b)?;
    let m = &b.report.margins;
    let continuous = Drawn {
        gm: m.gain.map(|g| (g.gain_margin_db, g.f_hz)),
        pm: m.phase.map(|p| (p.phase_margin_deg, p.f_hz)),
        crossovers: m.gain_crossovers.iter().map(|g| g.f_hz).collect(),
    };
    let (Some(sl), Some(sm)) = (&b.sampled_loop, &b.report.sampled) else {
        return Ok((vec![Curve::new("L", f, l)], continuous, f_nyq));
    };
    let wn = PI / sl.ts_s;
    let n = 2000;
    let g: Vec<f64> = (0..=n)
        .map(|k| wn * 10f64.powf(-5.0 * (1.0 - k as f64 / n as f64)))
        .collect();
    let ls: Vec<Complex64> = g.iter().map(|w| sl.eval_w(*w)).collect();
    let fs: Vec<f64> = g.iter().map(|w| w / (2.0 * PI)).collect();
    let sampled = Drawn {
        gm: sm.gain_margin_db.zip(sm.gain_margin_f_hz),
        pm: sm.phase_margin_deg.zip(sm.phase_margin_f_hz),
        crossovers: sm
            .gain_crossovers
            .iter()
            .map(|g| g.crossover.f_hz)
            .collect(),
    };
    let both = vec![
        Curve::new("sampled L(e^jwTs)", fs, ls),
        Curve::new("continuous L(jw)", f, l),
    ];
    Ok((both, sampled, Some(sm.nyquist_hz)))
}

fn gm_pm_text(d: &Drawn) -> (String, String) {
    let gm = match d.gm {
        Some((db, f)) => format!("GM {db:.2} dB at {}", hz(f)),
        None => "GM infinite".to_string(),
    };
    let pm = match d.pm {
        Some((deg, f)) => format!("PM {deg:.1} deg at {}", hz(f)),
        None => "PM: no gain crossover".to_string(),
    };
    (gm, pm)
}

/// Build the figure's panels and hand them to `sink` (the file, or a figure test).
pub fn with_panels<R>(b: &LoopAnalysis, sink: impl FnOnce(&[Panel<'_>]) -> Result<R>) -> Result<R> {
    let (cs, d, f_nyq) = curves(b)?;
    let main = &cs[0];
    let finite = cs
        .iter()
        .flat_map(|c| c.mag.iter().copied())
        .filter(|x| x.is_finite());
    let lo = finite.clone().fold(f64::INFINITY, f64::min).max(-200.0);
    let hi = finite.fold(f64::NEG_INFINITY, f64::max).min(200.0);
    let (gm_text, pm_text) = gm_pm_text(&d);
    let gm_seg = d.gm.map(|(db, f)| ([f; 2], [0.0, -db]));
    let pm_seg = d.pm.map(|(deg, f)| {
        let y = main.phase_at(f);
        ([f; 2], [y - deg, y])
    });
    let pm_ref = pm_seg.map_or(-180.0, |s| s.1[0]);
    let x_label = f_nyq.map_or("frequency (Hz)".to_string(), |fq| {
        format!("frequency (Hz), up to the Nyquist frequency {}", hz(fq))
    });
    let (what, also) = if cs.len() > 1 {
        let cont = match &b.report.margins.gain {
            Some(g) => format!("GM {:.2} dB", g.gain_margin_db),
            None => "GM infinite".into(),
        };
        ("Sampled loop |L|", format!(" (continuous L: {cont})"))
    } else {
        ("Open loop |L|", String::new())
    };
    let mut bode_mag = Panel::new(
        format!("{what}: {gm_text}, {pm_text}{also}"),
        x_label.clone(),
        "magnitude (dB)",
    );
    let mut bode_ph = Panel::new("Open loop phase", x_label, "phase (deg)");
    for (i, c) in cs.iter().enumerate() {
        let label = if cs.len() > 1 { c.label } else { "|L|" };
        if i == 0 {
            bode_mag = bode_mag.line(label, &c.f, &c.mag, 0);
            bode_ph = bode_ph.line(if cs.len() > 1 { c.label } else { "arg L" }, &c.f, &c.ph, 0);
        } else {
            bode_mag = bode_mag.dashed(label, &c.f, &c.mag, 4);
            bode_ph = bode_ph.dashed(c.label, &c.f, &c.ph, 4);
        }
    }
    bode_mag.x_scale = Scale::Log;
    bode_mag.y_range = (lo < hi).then(|| {
        let pad = 0.05 * (hi.max(0.0) - lo.min(0.0));
        (lo.min(0.0) - pad, hi.max(0.0) + pad)
    });
    bode_mag.hlines.push((0.0, "0 dB".into()));
    if let Some((x, y)) = &gm_seg {
        bode_mag = bode_mag.line(gm_text.clone(), x, y, 1);
    }
    for f in &d.crossovers {
        bode_mag.marks.push(Mark {
            label: String::new(),
            at: (*f, 0.0),
            color: 2,
        });
    }
    bode_ph.x_scale = Scale::Log;
    bode_ph.hlines.push((pm_ref, format!("{pm_ref:.0} deg")));
    if let Some((x, y)) = &pm_seg {
        bode_ph = bode_ph.line(pm_text.clone(), x, y, 2);
    }
    let ny = nyquist_data(&cs);
    let mut panels = vec![bode_mag, bode_ph, nyquist_panel(&ny, cs.len() > 1)];
    panels.extend(step_panels(b));
    sink(&panels)
}

/// The Nyquist curves: (re, im, -im) of each curve, cut to |L| <= 4; the unit circle.
struct NyquistData {
    curves: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    circle: (Vec<f64>, Vec<f64>),
}

fn nyquist_data(cs: &[Curve]) -> NyquistData {
    let curves = cs
        .iter()
        .map(|c| {
            let (re, im): (Vec<f64>, Vec<f64>) =
                c.l.iter()
                    .map(|v| {
                        if v.norm() > 4.0 {
                            (f64::NAN, f64::NAN)
                        } else {
                            (v.re, v.im)
                        }
                    })
                    .unzip();
            let im_neg = im.iter().map(|v| -v).collect();
            (re, im, im_neg)
        })
        .collect();
    let circle = (0..=200)
        .map(|k| {
            let t = k as f64 / 200.0 * 2.0 * PI;
            (t.cos(), t.sin())
        })
        .unzip();
    NyquistData { curves, circle }
}

/// Nyquist, |L| <= 4 around the critical point, both signs of the frequency (of the
/// first curve; the second, when there is one, for w > 0 only).
fn nyquist_panel(ny: &NyquistData, two: bool) -> Panel<'_> {
    let (re, im, im_neg) = &ny.curves[0];
    let mut nyq = Panel::new(
        "Nyquist (|L| <= 4, |Im L| <= 2), equal axes",
        "Re L",
        "Im L",
    )
    .line(
        if two {
            "sampled L, w > 0"
        } else {
            "L(jw), w > 0"
        },
        re,
        im,
        0,
    )
    .dashed("w < 0", re, im_neg, 0);
    if let Some((re2, im2, _)) = ny.curves.get(1) {
        nyq = nyq.dashed("continuous L, w > 0", re2, im2, 4);
    }
    nyq = nyq.dashed("unit circle", &ny.circle.0, &ny.circle.1, 5);
    nyq.equal_aspect = true;
    // A wide panel: the imaginary axis sets the scale, kept to the unit circle's region.
    let im_max = ny
        .curves
        .iter()
        .flat_map(|c| c.1.iter().copied())
        .filter(|v| v.is_finite())
        .fold(1.0f64, |a, v| a.max(v.abs()));
    nyq.y_range = Some((-im_max.min(2.0) * 1.05, im_max.min(2.0) * 1.05));
    nyq.marks.push(Mark {
        label: "-1".into(),
        at: (-1.0, 0.0),
        color: 1,
    });
    nyq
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
