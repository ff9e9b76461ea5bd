//! Drawing a stack of panels: every line mapped to pixels, decimated, clipped to its
//! plot area and only then handed to plotters, as paths of stroke width 1 (the bitmap
//! backend mis-draws wider strokes, plotters issue #549: a bolder PNG line is three
//! one-pixel paths side by side).

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::geom::{self, Axis, Rect};
use super::{Panel, Scale, color};

/// What was drawn of one panel, in pixels (for the figure tests).
#[derive(Debug, Clone)]
#[cfg_attr(not(test), allow(dead_code))]
pub struct DrawnPanel {
    /// The plot area: every line is inside it.
    pub plot: Rect,
    /// The legend box, if there is one.
    pub legend: Option<Rect>,
    /// The axes.
    pub x: Axis,
    pub y: Axis,
    /// Palette indices of the lines and marks.
    pub colors: Vec<usize>,
    /// The highest and lowest point of each line, and the marks, where inside the area.
    pub extremes: Vec<(f64, f64)>,
}

type Lines = Vec<(Vec<(f64, f64)>, usize, bool)>;

const GRID: RGBColor = RGBColor(222, 222, 222);
const MINOR: RGBColor = RGBColor(240, 240, 240);

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("cannot draw the plot: {e}")
}

/// Draw `panels` on `root`; `bitmap` draws bold lines as parallel one-pixel paths.
pub fn render<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel<'_>],
    bitmap: bool,
) -> Result<Vec<DrawnPanel>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (w, h) = root.dim_in_pixel();
    let ph = h as f64 / panels.len() as f64;
    let mut drawn = Vec::new();
    for (i, p) in panels.iter().enumerate() {
        let top = i as f64 * ph;
        let plot = Rect {
            x0: 90.0,
            y0: top + 40.0,
            x1: w as f64 - 24.0,
            y1: top + ph - 54.0,
        };
        drawn.push(panel(root, p, plot, bitmap)?);
    }
    Ok(drawn)
}

/// The panel's axes on `plot`, its lines in pixels (clipped) and their extreme points.
fn layout(p: &Panel<'_>, plot: &Rect, y_top_extra: f64) -> (Axis, Axis, Lines, Vec<(f64, f64)>) {
    let log_x = p.x_scale == Scale::Log;
    let x_pad = if p.equal_aspect { 0.05 } else { 0.0 };
    // Marks count too: a design marked beside a curve may lie beyond it.
    let xs = p
        .series
        .iter()
        .flat_map(|s| s.x.iter().copied())
        .chain(p.marks.iter().map(|m| m.at.0));
    let xr = geom::data_range(xs, log_x, x_pad).unwrap_or((0.0, 1.0));
    let log_y = p.y_scale == Scale::Log;
    let ys = p.series.iter().flat_map(|s| {
        s.x.iter()
            .zip(s.y)
            .filter(move |(x, _)| !log_x || **x > 0.0)
            .map(|(_, y)| *y)
    });
    let ys = ys
        .chain(p.hlines.iter().map(|h| h.0))
        .chain(p.marks.iter().map(|m| m.at.1));
    let mut yr = p
        .y_range
        .or_else(|| geom::data_range(ys, log_y, 0.05))
        .unwrap_or(if log_y { (1.0, 10.0) } else { (0.0, 1.0) });
    if log_y {
        yr.1 *= (yr.1 / yr.0).powf(y_top_extra);
    } else {
        yr.1 += y_top_extra * (yr.1 - yr.0);
    }
    let (xr, yr) = if p.equal_aspect {
        geom::equal_aspect(xr, yr, plot.x1 - plot.x0, plot.y1 - plot.y0)
    } else {
        (xr, yr)
    };
    let x = Axis {
        lo: xr.0,
        hi: xr.1,
        log: log_x,
        px_lo: plot.x0,
        px_hi: plot.x1,
    };
    let y = Axis {
        lo: yr.0,
        hi: yr.1,
        log: log_y,
        px_lo: plot.y1,
        px_hi: plot.y0,
    };
    let mut lines: Lines = Vec::new();
    let mut extremes = Vec::new();
    let mut add = |pts: &[(f64, f64)], c: usize, dashed: bool| {
        for part in geom::clip_polyline(&geom::decimate(pts), plot) {
            lines.push((part, c, dashed));
        }
    };
    for s in &p.series {
        let mut run: Vec<(f64, f64)> = Vec::new();
        let (mut lo, mut hi) = ((0.0, f64::NEG_INFINITY), (0.0, f64::INFINITY));
        for (a, b) in s.x.iter().zip(s.y) {
            if a.is_finite() && b.is_finite() && (!log_x || *a > 0.0) && (!log_y || *b > 0.0) {
                let q = (x.px(*a), y.px(*b));
                run.push(q);
                if q.1 > lo.1 {
                    lo = q;
                }
                if q.1 < hi.1 {
                    hi = q;
                }
            } else if !run.is_empty() {
                add(&run, s.color, s.dashed);
                run.clear();
            }
        }
        add(&run, s.color, s.dashed);
        extremes.extend([lo, hi].into_iter().filter(|q| plot.contains(*q)));
    }
    let hl = p.hlines.iter().chain(p.limits.iter());
    for (v, _) in hl.filter(|(v, _)| *v >= yr.0 && *v <= yr.1) {
        lines.push((vec![(plot.x0, y.px(*v)), (plot.x1, y.px(*v))], 5, true));
    }
    for m in &p.marks {
        let q = (x.px(m.at.0), y.px(m.at.1));
        if plot.contains(q) {
            lines.push((vec![q], m.color, false));
            extremes.push(q);
        }
    }
    (x, y, lines, extremes)
}

fn font(size: f64) -> TextStyle<'static> {
    ("sans-serif", size).into_font().color(&BLACK)
}

fn panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    p: &Panel<'_>,
    plot: Rect,
    bitmap: bool,
) -> Result<DrawnPanel>
where
    DB::ErrorType: 'static,
{
    let (mut x, mut y, mut lines, mut extremes) = layout(p, &plot, 0.0);
    // The legend's entries: (label, colour, dashed, is a mark), each once.
    let mut entries: Vec<(&str, usize, bool, bool)> = Vec::new();
    for s in p.series.iter().filter(|s| !s.label.is_empty()) {
        entries.push((&s.label, s.color, s.dashed, false));
    }
    let shown = |v: f64| v >= y.lo && v <= y.hi;
    let hl = p
        .hlines
        .iter()
        .chain(p.limits.iter().filter(|l| shown(l.0)));
    for (_, l) in hl.filter(|h| !h.1.is_empty()) {
        entries.push((l, 5, true, false));
    }
    for m in p.marks.iter().filter(|m| !m.label.is_empty()) {
        entries.push((&m.label, m.color, false, true));
    }
    let mut once = Vec::new();
    entries.retain(|e| {
        let new = !once.contains(e);
        once.push(*e);
        new
    });
    let f14 = font(14.0);
    let mut text_w = 0.0f64;
    for e in &entries {
        text_w = text_w.max(root.estimate_text_size(e.0, &f14).map_err(err)?.0 as f64);
    }
    let (lw, lh) = (text_w + 48.0, 20.0 * entries.len() as f64 + 8.0);
    let mut legend = None;
    if !entries.is_empty() {
        let segs: Vec<Vec<(f64, f64)>> = lines.iter().map(|l| l.0.clone()).collect();
        let (mut r, hits) = geom::place_legend(&plot, lw, lh, p.legend, &segs);
        // No free corner: give the data head room below the legend (when the range is free).
        if hits > 0 && p.y_range.is_none() && !p.equal_aspect {
            let extra = (lh + 16.0) / (plot.y1 - plot.y0 - lh - 16.0);
            (x, y, lines, extremes) = layout(p, &plot, extra.min(1.0));
            let segs: Vec<Vec<(f64, f64)>> = lines.iter().map(|l| l.0.clone()).collect();
            r = geom::place_legend(&plot, lw, lh, p.legend, &segs).0;
        }
        legend = Some(r);
    }
    axes(root, p, &plot, &x, &y)?;
    draw_lines(root, &lines, &plot, bitmap)?;
    // The frame again, over the lines that run along it.
    let frame = [ipt((plot.x0, plot.y0)), ipt((plot.x1, plot.y1))];
    root.draw(&Rectangle::new(frame, BLACK)).map_err(err)?;
    if let Some(r) = legend {
        draw_legend(root, &r, &entries)?;
    }
    let mut colors: Vec<usize> = p.series.iter().map(|s| s.color).collect();
    colors.extend(p.marks.iter().map(|m| m.color));
    colors.push(5);
    Ok(DrawnPanel {
        plot,
        legend,
        x,
        y,
        colors,
        extremes,
    })
}

fn ipt(q: (f64, f64)) -> (i32, i32) {
    (q.0.round() as i32, q.1.round() as i32)
}

/// A "+" marker at `at` (pixels).
fn plus<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, at: (f64, f64), c: usize) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (a, b) = ipt(at);
    let st = ShapeStyle::from(&color(c)).stroke_width(2);
    for seg in [[(a - 6, b), (a + 6, b)], [(a, b - 6), (a, b + 6)]] {
        root.draw(&PathElement::new(seg.to_vec(), st))
            .map_err(err)?;
    }
    Ok(())
}

/// The lines (pixels, already clipped to `plot`): solid ones bold (on a bitmap three
/// one-pixel paths side by side, each clipped again), dashed ones thin; a single point
/// is a marker.
fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    lines: &Lines,
    plot: &Rect,
    bitmap: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for (pts, c, dashed) in lines {
        let style = ShapeStyle::from(&color(*c)).stroke_width(1);
        if pts.len() == 1 {
            plus(root, pts[0], *c)?;
            continue;
        }
        let parts = if *dashed {
            geom::dashes(pts, 8.0, 5.0)
        } else {
            vec![pts.clone()]
        };
        // Solid lines are bold (on a bitmap: three one-pixel paths side by side), dashed
        // ones (references, limits, a model over its data) thin.
        let bold = !*dashed;
        let offsets: &[(f64, f64)] = if bold && bitmap {
            &[(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]
        } else {
            &[(0.0, 0.0)]
        };
        let width = if bold && !bitmap { 2 } else { 1 };
        for part in &parts {
            for (dx, dy) in offsets {
                let inner = Rect {
                    x1: plot.x1 - dx,
                    y1: plot.y1 - dy,
                    ..*plot
                };
                for q in geom::clip_polyline(part, &inner) {
                    let v: Vec<(i32, i32)> =
                        q.iter().map(|&(a, b)| ipt((a + dx, b + dy))).collect();
                    root.draw(&PathElement::new(v, style.stroke_width(width)))
                        .map_err(err)?;
                }
            }
        }
    }
    Ok(())
}

/// The legend box `r` with its entries (label, colour, dashed, is a mark).
fn draw_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    r: &Rect,
    entries: &[(&str, usize, bool, bool)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let f14 = font(14.0);
    root.draw(&Rectangle::new(
        [ipt((r.x0, r.y0)), ipt((r.x1, r.y1))],
        WHITE.filled(),
    ))
    .map_err(err)?;
    root.draw(&Rectangle::new(
        [ipt((r.x0, r.y0)), ipt((r.x1, r.y1))],
        BLACK,
    ))
    .map_err(err)?;
    for (k, (label, c, dashed, mark)) in entries.iter().enumerate() {
        let yk = r.y0 + 14.0 + 20.0 * k as f64;
        let style = ShapeStyle::from(&color(*c)).stroke_width(2);
        if *mark {
            plus(root, (r.x0 + 20.0, yk), *c)?;
        } else {
            let seg = vec![(r.x0 + 8.0, yk), (r.x0 + 34.0, yk)];
            let parts = if *dashed {
                geom::dashes(&seg, 8.0, 5.0)
            } else {
                vec![seg]
            };
            for q in parts {
                let v: Vec<(i32, i32)> = q.into_iter().map(ipt).collect();
                root.draw(&PathElement::new(
                    v,
                    style.stroke_width(1 + u32::from(!dashed)),
                ))
                .map_err(err)?;
            }
        }
        let pos = Pos::new(HPos::Left, VPos::Center);
        root.draw(&Text::new(
            (*label).to_string(),
            ipt((r.x0 + 40.0, yk)),
            f14.pos(pos),
        ))
        .map_err(err)?;
    }
    Ok(())
}

/// Grid, frame, tick labels, axis labels and title.
fn axes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    p: &Panel<'_>,
    plot: &Rect,
    x: &Axis,
    y: &Axis,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let line = |a: (f64, f64), b: (f64, f64), c: RGBColor| {
        root.draw(&PathElement::new(vec![ipt(a), ipt(b)], c))
            .map_err(err)
    };
    let f14 = font(14.0);
    // x ticks: (position in data units, label).
    let mut x_label = p.x_label.clone();
    let xt: Vec<(f64, String)> = match p.x_scale {
        Scale::Log => {
            let (major, minor) = geom::log_ticks(x.lo, x.hi);
            for v in minor {
                line((x.px(v), plot.y0), (x.px(v), plot.y1), MINOR)?;
            }
            major.into_iter().map(|v| (v, geom::log_label(v))).collect()
        }
        Scale::Linear => {
            let (t, step) = geom::linear_ticks(x.lo, x.hi, 10);
            t.into_iter()
                .map(|v| (v, geom::linear_label(v, step)))
                .collect()
        }
        Scale::Time => {
            let (unit, k) = geom::time_unit(x.lo.abs().max(x.hi.abs()));
            x_label = format!("{} ({unit})", p.x_label);
            let (t, step) = geom::linear_ticks(x.lo * k, x.hi * k, 10);
            t.into_iter()
                .map(|v| (v / k, geom::linear_label(v, step)))
                .collect()
        }
    };
    let yt: Vec<(f64, String)> = if y.log {
        let (major, minor) = geom::log_ticks(y.lo, y.hi);
        for v in minor {
            line((plot.x0, y.px(v)), (plot.x1, y.px(v)), MINOR)?;
        }
        major.into_iter().map(|v| (v, geom::log_label(v))).collect()
    } else {
        let (t, step) = geom::linear_ticks(y.lo, y.hi, 8);
        t.into_iter()
            .map(|v| (v, geom::linear_label(v, step)))
            .collect()
    };
    for (v, _) in &xt {
        line((x.px(*v), plot.y0), (x.px(*v), plot.y1), GRID)?;
    }
    for (v, _) in &yt {
        line((plot.x0, y.px(*v)), (plot.x1, y.px(*v)), GRID)?;
    }
    for (v, l) in &xt {
        let at = ipt((x.px(*v), plot.y1 + 6.0));
        line((x.px(*v), plot.y1), (x.px(*v), plot.y1 + 4.0), BLACK)?;
        root.draw(&Text::new(
            l.clone(),
            at,
            f14.pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(err)?;
    }
    for (v, l) in &yt {
        let at = ipt((plot.x0 - 7.0, y.px(*v)));
        line((plot.x0 - 4.0, y.px(*v)), (plot.x0, y.px(*v)), BLACK)?;
        root.draw(&Text::new(
            l.clone(),
            at,
            f14.pos(Pos::new(HPos::Right, VPos::Center)),
        ))
        .map_err(err)?;
    }
    let f15 = font(15.0);
    let cx = 0.5 * (plot.x0 + plot.x1);
    let at = ipt((cx, plot.y1 + 28.0));
    root.draw(&Text::new(
        x_label,
        at,
        f15.pos(Pos::new(HPos::Center, VPos::Top)),
    ))
    .map_err(err)?;
    let rot = f15
        .transform(FontTransform::Rotate270)
        .pos(Pos::new(HPos::Center, VPos::Top));
    let at = ipt((14.0, 0.5 * (plot.y0 + plot.y1)));
    root.draw(&Text::new(p.y_label.clone(), at, rot))
        .map_err(err)?;
    let at = ipt((cx, plot.y0 - 30.0));
    let title = font(19.0).pos(Pos::new(HPos::Center, VPos::Top));
    root.draw(&Text::new(p.title.clone(), at, title))
        .map_err(err)?;
    Ok(())
}
