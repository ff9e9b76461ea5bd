//! Tests of the figure geometry, and the figure check that every figure test uses: render
//! to an RGB buffer and look at it as a person would.

use super::geom::{
    Rect, clip_polyline, clip_segment, dashes, decimate, equal_aspect, linear_label, linear_ticks,
    log_label, log_ticks, place_legend, time_unit,
};
use super::render::{DrawnPanel, render};
use super::*;

/// Render `panels` into an RGB buffer as the PNG would be: (pixels, width, what was drawn).
pub(crate) fn render_rgb(panels: &[Panel<'_>]) -> (Vec<u8>, u32, Vec<DrawnPanel>) {
    register_font();
    let (w, h) = figure_size(panels.len());
    let mut buf = vec![0u8; (w * h * 3) as usize];
    let drawn = {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let d = render(&root, panels, true).expect("render");
        root.present().expect("present");
        d
    };
    (buf, w, drawn)
}

/// What a person checks at a glance, asserted: every pixel in the colour of a line lies
/// inside the plot area of a panel that draws that colour (nothing strays over titles,
/// labels or other panels); every panel with lines shows some; no legend box covers the
/// highest or lowest point of a line or a marked point. Returns what was drawn.
pub(crate) fn check_figure(panels: &[Panel<'_>]) -> Vec<DrawnPanel> {
    let (buf, w, drawn) = render_rgb(panels);
    let mut seen = vec![0usize; drawn.len()];
    for (k, px) in buf.chunks_exact(3).enumerate() {
        let Some(c) = PALETTE
            .iter()
            .position(|p| (p.0, p.1, p.2) == (px[0], px[1], px[2]))
        else {
            continue;
        };
        let at = ((k as u32 % w) as f64, (k as u32 / w) as f64);
        let owner = drawn
            .iter()
            .position(|d| d.colors.contains(&c) && d.plot.contains(at));
        assert!(
            owner.is_some(),
            "a pixel of colour {c} at {at:?} is outside its panel"
        );
        seen[owner.unwrap_or(0)] += 1;
    }
    for (i, (p, d)) in panels.iter().zip(&drawn).enumerate() {
        let has_data = p.series.iter().any(|s| s.y.iter().any(|v| v.is_finite()));
        assert!(
            !has_data || seen[i] > 0,
            "panel {i} ({}) shows no line",
            p.title
        );
        if let Some(l) = d.legend {
            for e in &d.extremes {
                assert!(
                    !l.contains(*e),
                    "panel {i}: the legend {l:?} covers the point {e:?}"
                );
            }
        }
    }
    drawn
}

#[test]
fn log_ticks_read_10_100_1k_10k() {
    let (major, minor) = log_ticks(3.0, 40e3);
    let labels: Vec<String> = major.iter().map(|v| log_label(*v)).collect();
    assert_eq!(labels, ["10", "100", "1k", "10k"]);
    assert!(minor.contains(&20.0) && minor.contains(&30e3) && !minor.contains(&50e3));
    // Fewer than three decades: 2 and 5 times them too.
    let (major, _) = log_ticks(15.0, 600.0);
    let labels: Vec<String> = major.iter().map(|v| log_label(*v)).collect();
    assert_eq!(labels, ["20", "50", "100", "200", "500"]);
    assert_eq!(log_label(0.1), "0.1");
    assert_eq!(log_label(2.5e6), "2.5M");
}

#[test]
fn linear_ticks_are_1_2_5_steps_with_their_decimals() {
    let (t, step) = linear_ticks(-0.3, 1.7, 6);
    assert_eq!(step, 0.5);
    let labels: Vec<String> = t.iter().map(|v| linear_label(*v, step)).collect();
    assert_eq!(labels, ["0.0", "0.5", "1.0", "1.5"]);
    let (t, step) = linear_ticks(0.0, 10.0, 10);
    assert_eq!((t.len(), step), (11, 1.0));
    assert_eq!(linear_label(-0.0001, 0.5), "0.0");
}

#[test]
fn time_axis_of_a_10_s_record_is_in_seconds() {
    assert_eq!(time_unit(10.0), ("s", 1.0));
    assert_eq!(time_unit(0.02), ("ms", 1e3));
    assert_eq!(time_unit(2e-4), ("us", 1e6));
}

#[test]
fn decimation_keeps_each_columns_extremes_and_order() {
    // 1000 points in 10 columns: a sine with a spike; at most 4 points per column remain,
    // with each column's min and max.
    let pts: Vec<(f64, f64)> = (0..1000)
        .map(|k| {
            let y = (k as f64 * 0.05).sin() + if k == 517 { 9.0 } else { 0.0 };
            (k as f64 / 100.0, y)
        })
        .collect();
    let d = decimate(&pts);
    assert!(d.len() <= 40, "{} points", d.len());
    for col in 0..10 {
        let orig: Vec<f64> = pts
            .iter()
            .filter(|p| p.0.floor() == col as f64)
            .map(|p| p.1)
            .collect();
        let kept: Vec<f64> = d
            .iter()
            .filter(|p| p.0.floor() == col as f64)
            .map(|p| p.1)
            .collect();
        let mx = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mn = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!((mx(&orig), mn(&orig)), (mx(&kept), mn(&kept)));
    }
    assert!(d.windows(2).all(|w| w[0].0 <= w[1].0), "order kept");
}

#[test]
fn clipping_keeps_only_what_is_inside() {
    let r = Rect {
        x0: 0.0,
        y0: 0.0,
        x1: 10.0,
        y1: 10.0,
    };
    // In, out above, back in: two parts, each inside.
    let parts = clip_polyline(&[(1.0, 5.0), (5.0, -20.0), (9.0, 5.0)], &r);
    assert_eq!(parts.len(), 2);
    for q in parts.iter().flatten() {
        assert!(r.inflate(1e-9).contains(*q), "{q:?}");
    }
    assert!(clip_segment((-5.0, -5.0), (-1.0, 20.0), &r).is_none());
    let (a, b) = clip_segment((-10.0, 5.0), (20.0, 5.0), &r).expect("crosses");
    assert_eq!((a, b), ((0.0, 5.0), (10.0, 5.0)));
}

#[test]
fn dashes_alternate_on_and_off() {
    let d = dashes(&[(0.0, 0.0), (100.0, 0.0)], 8.0, 5.0);
    assert_eq!(d.len(), 8); // 13 px a period: 7 whole dashes and a part of the 8th.
    assert_eq!(d[0], vec![(0.0, 0.0), (8.0, 0.0)]);
    assert_eq!(d[1][0], (13.0, 0.0));
}

#[test]
fn equal_aspect_makes_a_circle_round() {
    let (x, y) = equal_aspect((-2.0, 2.0), (-1.0, 1.0), 800.0, 200.0);
    assert!(((x.1 - x.0) / 800.0 - (y.1 - y.0) / 200.0).abs() < 1e-12);
    assert_eq!(x, (-4.0, 4.0));
    assert_eq!(y, (-1.0, 1.0));
}

#[test]
fn legend_goes_to_the_free_corner() {
    let plot = Rect {
        x0: 0.0,
        y0: 0.0,
        x1: 400.0,
        y1: 200.0,
    };
    // A line rising to the right through the upper right corner: upper left is free.
    let line = vec![vec![(0.0, 200.0), (200.0, 150.0), (400.0, 0.0)]];
    let (r, hits) = place_legend(&plot, 100.0, 40.0, Legend::Auto, &line);
    assert_eq!(hits, 0);
    assert_eq!((r.x0, r.y0), (8.0, 8.0));
    // Told where: there, even over data.
    let (_, hits) = place_legend(&plot, 100.0, 40.0, Legend::UpperRight, &line);
    assert!(hits > 0);
}

#[test]
fn a_long_record_stays_in_its_panel() {
    // The case of issue 12 item 1: 2^19 samples of a chirp-like voltage beside a position
    // with spikes, drawn bold on the bitmap backend.
    let n = 1 << 19;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 2e-5).collect();
    let u: Vec<f64> = t
        .iter()
        .map(|t| 10.0 + 9.0 * (40.0 * t * t).sin())
        .collect();
    let y: Vec<f64> = (0..n)
        .map(|k| {
            if k % 50_000 == 7 {
                30.0
            } else {
                (k as f64 * 1e-4).sin()
            }
        })
        .collect();
    let panels = [
        Panel::new("Position", "time", "position (um)")
            .time_axis()
            .line("y", &t, &y, 2),
        Panel::new("Input voltage", "time", "voltage (V)")
            .time_axis()
            .line("u", &t, &u, 3),
    ];
    let d = check_figure(&panels);
    assert_eq!(d.len(), 2);
}

#[test]
fn far_limits_do_not_flatten_the_signal() {
    let t: Vec<f64> = (0..200).map(|k| k as f64 * 1e-4).collect();
    let u: Vec<f64> = t
        .iter()
        .map(|t| 1.0 + 19.0 * (t * 300.0).sin().abs())
        .collect();
    let mut p = Panel::new("Control voltage", "time", "voltage (V)")
        .time_axis()
        .line("u", &t, &u, 3);
    p.limits = vec![(-50.0, "limit".into()), (500.0, String::new())];
    let d = check_figure(&[p]);
    assert!(d[0].y.lo > -5.0 && d[0].y.hi < 25.0, "{:?}", d[0].y);
}

#[test]
fn a_resonance_peak_is_never_under_the_legend() {
    // The identify Bode of issue 12 item 3: a flat response with a peak at 8.3 kHz, near
    // the upper right corner where the legend used to sit; log ticks 10 .. 10k.
    let f: Vec<f64> = (0..2000)
        .map(|k| 10.0 * 10f64.powf(3.4 * k as f64 / 1999.0))
        .collect();
    let mag: Vec<f64> = f
        .iter()
        .map(|f| {
            let r = f / 8300.0;
            -20.0 * (((1.0 - r * r).powi(2) + (0.02 * r).powi(2)).sqrt()).log10() - 26.0
        })
        .collect();
    let model: Vec<f64> = mag.iter().map(|m| m - 1.0).collect();
    let mut p = Panel::new("Bode", "frequency (Hz)", "magnitude (dB re 1 um/V)")
        .line("H1 estimate", &f, &mag, 0)
        .dashed("model", &f, &model, 1);
    p.x_scale = Scale::Log;
    let d = check_figure(&[p]);
    let (l, x) = (d[0].legend.expect("a legend"), d[0].x);
    assert!(l.x1 < x.px(3000.0), "legend {l:?} left of the peak");
    assert_eq!(log_ticks(x.lo, x.hi).0.len(), 4, "10, 100, 1k, 10k");
}

#[test]
fn a_log_y_axis_spans_the_decades_and_leaves_out_what_is_not_positive() {
    // The trade-off figure of issue 16: noise from 0.3 nm to 23 nm on a log axis, with a
    // zero that a log axis cannot place (left out, not drawn at the bottom).
    let bw: Vec<f64> = (0..40).map(|k| 2.0 * 1.1f64.powi(k)).collect();
    let rms: Vec<f64> = bw.iter().map(|b| 8.0 / b + 0.3).collect();
    let six: Vec<f64> = rms
        .iter()
        .enumerate()
        .map(|(k, r)| if k == 5 { 0.0 } else { 6.0 * r })
        .collect();
    let mut p = Panel::new("trade-off", "bandwidth (Hz)", "noise (nm)")
        .line("RMS", &bw, &rms, 0)
        .dashed("6 sigma", &bw, &six, 1);
    p.x_scale = Scale::Log;
    p.y_scale = Scale::Log;
    let d = check_figure(&[p]);
    let y = &d[0].y;
    assert!(y.log, "the y axis is logarithmic");
    let lo = rms.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(y.lo > 0.0 && y.lo <= lo, "{y:?} starts at or below {lo}");
    assert!(y.hi >= 6.0 * rms[0], "{y:?} reaches the 6 sigma line's top");
    // Equal ratios are equal distances: 1 -> 10 nm as long as 0.5 -> 5 nm.
    let (a, b) = (y.px(10.0) - y.px(1.0), y.px(5.0) - y.px(0.5));
    assert!((a - b).abs() < 1e-9, "{a} vs {b}");
}
