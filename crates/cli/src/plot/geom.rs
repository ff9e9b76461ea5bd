//! The pure geometry of a figure, in pixels (y grows downwards): axes that map data to
//! pixels, tick positions and their labels, min/max decimation of long polylines,
//! clipping to the plot area, dashes, equal aspect and the legend's place. Nothing here
//! draws; [`super::draw`] does, and the tests check these functions on their own.

/// An axis-aligned rectangle in pixels, `x0 <= x1`, `y0 <= y1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    /// Whether the point lies inside or on the border.
    pub fn contains(&self, (x, y): (f64, f64)) -> bool {
        x >= self.x0 && x <= self.x1 && y >= self.y0 && y <= self.y1
    }

    /// The rectangle grown by `d` pixels on every side (shrunk for `d < 0`).
    pub fn inflate(&self, d: f64) -> Rect {
        Rect {
            x0: self.x0 - d,
            y0: self.y0 - d,
            x1: self.x1 + d,
            y1: self.y1 + d,
        }
    }
}

/// A data axis mapped onto a pixel interval: `lo` goes to `px_lo`, `hi` to `px_hi`
/// (for a y axis `px_lo` is the bottom, so `px_lo > px_hi`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
    pub px_lo: f64,
    pub px_hi: f64,
}

impl Axis {
    /// Pixel coordinate of the data value `v` (may lie outside the pixel interval).
    pub fn px(&self, v: f64) -> f64 {
        let (a, b, v) = if self.log {
            (self.lo.log10(), self.hi.log10(), v.log10())
        } else {
            (self.lo, self.hi, v)
        };
        self.px_lo + (v - a) / (b - a) * (self.px_hi - self.px_lo)
    }

    /// Data units per pixel (linear axes).
    #[cfg_attr(not(test), allow(dead_code))]
    pub fn units_per_px(&self) -> f64 {
        (self.hi - self.lo) / (self.px_hi - self.px_lo).abs()
    }
}

/// The range of the finite values (positive ones only for a log axis), padded by `pad`
/// of its span on each side for a linear axis; a single value gets a range around it.
pub fn data_range(vals: impl Iterator<Item = f64>, log: bool, pad: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return None;
    }
    if log {
        return Some(if hi > lo {
            (lo, hi)
        } else {
            (lo / 10.0, lo * 10.0)
        });
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        pad * span
    } else {
        lo.abs().max(1.0) * 0.1
    };
    Some((lo - pad, hi + pad))
}

/// Grow one of the two ranges about its centre so that a data unit is as long in x as
/// in y on a `w` x `h` pixel area (a circle stays a circle).
pub fn equal_aspect(x: (f64, f64), y: (f64, f64), w: f64, h: f64) -> ((f64, f64), (f64, f64)) {
    let (sx, sy) = ((x.1 - x.0) / w, (y.1 - y.0) / h);
    let grow = |r: (f64, f64), half: f64| {
        let c = 0.5 * (r.0 + r.1);
        (c - half, c + half)
    };
    if sx > sy {
        (x, grow(y, 0.5 * sx * h))
    } else {
        (grow(x, 0.5 * sy * w), y)
    }
}

/// Ticks of a linear axis: multiples of 1, 2 or 5 times a power of ten, at most
/// `max_n` of them inside `[lo, hi]`; the step is returned with them.
pub fn linear_ticks(lo: f64, hi: f64, max_n: usize) -> (Vec<f64>, f64) {
    let span = hi - lo;
    if !(span > 0.0) || !span.is_finite() {
        return (vec![lo], 1.0);
    }
    let raw = span / max_n.max(2) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= max_n as f64)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let ticks = (first..=last).map(|k| k as f64 * step).collect();
    (ticks, step)
}

/// Labelled ticks of a log axis: the decades inside `[lo, hi]`, and 2 and 5 times them
/// when fewer than three decades fall inside; with the minor grid (2..9 per decade).
pub fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let inside = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
    let decades: Vec<f64> = (d0..=d1).map(|d| 10f64.powi(d)).filter(inside).collect();
    let mults: &[f64] = if decades.len() >= 3 {
        &[1.0]
    } else {
        &[1.0, 2.0, 5.0]
    };
    let major = (d0..=d1)
        .flat_map(|d| mults.iter().map(move |m| m * 10f64.powi(d)))
        .filter(inside)
        .collect();
    let minor = (d0..=d1)
        .flat_map(|d| (2..10).map(move |m| m as f64 * 10f64.powi(d)))
        .filter(inside)
        .collect();
    (major, minor)
}

/// Label of a log tick: 10, 100, 1k, 10k, 2.5M; below 1 as a decimal (0.1, 0.02).
pub fn log_label(v: f64) -> String {
    let short = |x: f64| {
        let s = format!("{:.3}", x);
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    };
    match v.abs() {
        a if a >= 1e9 => format!("{}G", short(v / 1e9)),
        a if a >= 1e6 => format!("{}M", short(v / 1e6)),
        a if a >= 1e3 => format!("{}k", short(v / 1e3)),
        a if a >= 1.0 => short(v),
        _ => {
            let s = format!("{:.12}", v);
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        }
    }
}

/// Label of a linear tick at `v` for ticks `step` apart: as many decimals as the step
/// needs, never "-0".
pub fn linear_label(v: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let s = format!("{:.*}", decimals, v);
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// The unit in which a time axis reads best, for times up to `t_max_s` seconds:
/// (name, factor from seconds): s from 1 s, ms from 1 ms, us below.
pub fn time_unit(t_max_s: f64) -> (&'static str, f64) {
    match t_max_s.abs() {
        t if t >= 1.0 => ("s", 1.0),
        t if t >= 1e-3 => ("ms", 1e3),
        _ => ("us", 1e6),
    }
}

/// Min/max decimation of a polyline in pixels: consecutive points that fall in the same
/// pixel column are replaced by the first, the lowest, the highest and the last of them
/// (in their order), so that the line drawn is the same at this resolution while at most
/// four points per column are kept.
pub fn decimate(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(pts.len().min(4096));
    let mut i = 0;
    while i < pts.len() {
        let col = pts[i].0.floor();
        let mut j = i;
        let (mut kmin, mut kmax) = (i, i);
        while j + 1 < pts.len() && pts[j + 1].0.floor() == col {
            j += 1;
            if pts[j].1 < pts[kmin].1 {
                kmin = j;
            }
            if pts[j].1 > pts[kmax].1 {
                kmax = j;
            }
        }
        let mut keep = [i, kmin, kmax, j];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for k in keep {
            if k != last {
                out.push(pts[k]);
                last = k;
            }
        }
        i = j + 1;
    }
    out
}

/// The part of the segment `a`-`b` inside `r` (Liang-Barsky), if any.
pub fn clip_segment(a: (f64, f64), b: (f64, f64), r: &Rect) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - r.x0),
        (dx, r.x1 - a.0),
        (-dy, a.1 - r.y0),
        (dy, r.y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then(|| {
        let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
        (at(t0), at(t1))
    })
}

/// A polyline cut to the parts inside `r` (each part a polyline of its own).
pub fn clip_polyline(pts: &[(f64, f64)], r: &Rect) -> Vec<Vec<(f64, f64)>> {
    let mut parts: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    if pts.len() == 1 && r.contains(pts[0]) {
        return vec![pts.to_vec()];
    }
    for w in pts.windows(2) {
        match clip_segment(w[0], w[1], r) {
            Some((p, q)) => {
                if cur.last() != Some(&p) {
                    if cur.len() > 1 {
                        parts.push(std::mem::take(&mut cur));
                    }
                    cur.clear();
                    cur.push(p);
                }
                cur.push(q);
            }
            None => {
                if cur.len() > 1 {
                    parts.push(std::mem::take(&mut cur));
                }
                cur.clear();
            }
        }
    }
    if cur.len() > 1 {
        parts.push(cur);
    }
    parts
}

/// A polyline cut into dashes `on` pixels long with gaps `off` pixels long.
pub fn dashes(pts: &[(f64, f64)], on: f64, off: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let (mut drawing, mut left) = (true, on);
    if let Some(&p) = pts.first() {
        cur.push(p);
    }
    for w in pts.windows(2) {
        let (mut a, b) = (w[0], w[1]);
        let mut len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        while len > left {
            let t = left / len;
            let p = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            if drawing {
                cur.push(p);
                out.push(std::mem::take(&mut cur));
            } else {
                cur = vec![p];
            }
            drawing = !drawing;
            len -= left;
            left = if drawing { on } else { off };
            a = p;
        }
        left -= len;
        if drawing {
            cur.push(b);
        }
    }
    if drawing && cur.len() > 1 {
        out.push(cur);
    }
    out
}

/// Where the legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// The corner of the plot area that covers the fewest data (the default).
    #[default]
    Auto,
    /// Top right corner.
    UpperRight,
    /// Top left corner.
    UpperLeft,
    /// Bottom right corner.
    LowerRight,
    /// Bottom left corner.
    LowerLeft,
}

/// How many of the `lines`' segments cross `r`.
pub fn segments_in(r: &Rect, lines: &[Vec<(f64, f64)>]) -> usize {
    lines
        .iter()
        .map(|l| {
            if l.len() == 1 {
                return usize::from(r.contains(l[0]));
            }
            l.windows(2)
                .filter(|w| clip_segment(w[0], w[1], r).is_some())
                .count()
        })
        .sum()
}

/// The legend box (`w` x `h` pixels) in the corner of `plot` that `pos` names or, for
/// [`Legend::Auto`], in the corner that the fewest of the `lines` (pixels) cross; with
/// that count.
pub fn place_legend(
    plot: &Rect,
    w: f64,
    h: f64,
    pos: Legend,
    lines: &[Vec<(f64, f64)>],
) -> (Rect, usize) {
    let inset = 8.0;
    let corner = |p: Legend| {
        let right = matches!(p, Legend::UpperRight | Legend::LowerRight | Legend::Auto);
        let top = matches!(p, Legend::UpperRight | Legend::UpperLeft | Legend::Auto);
        let x0 = if right {
            plot.x1 - inset - w
        } else {
            plot.x0 + inset
        };
        let y0 = if top {
            plot.y0 + inset
        } else {
            plot.y1 - inset - h
        };
        Rect {
            x0,
            y0,
            x1: x0 + w,
            y1: y0 + h,
        }
    };
    let candidates: &[Legend] = match pos {
        Legend::Auto => &[
            Legend::UpperRight,
            Legend::UpperLeft,
            Legend::LowerRight,
            Legend::LowerLeft,
        ],
        _ => std::slice::from_ref(&pos),
    };
    candidates
        .iter()
        .map(|&p| {
            let r = corner(p);
            // A margin of a few pixels around the box: a line along its border is covered too.
            (r, segments_in(&r.inflate(3.0), lines))
        })
        .min_by_key(|(_, n)| *n)
        .expect("one candidate")
}
