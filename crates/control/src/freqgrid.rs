//! Frequency grids that resolve lightly damped modes, and root refinement on them.
//!
//! A model's grid is logarithmic (`points_per_decade`) from three decades below its
//! slowest nonzero root (and two below the low-frequency crossing `Kv^(1/k)` of a loop
//! with `k` integrators) to three decades above its fastest, plus, around every pole and
//! zero with damping below 0.5, a band `|Im r| + |Re r| t` for `t` in `[-40, 40]` with
//! step 0.2: the phase of a mode with damping `zeta` turns by 180 deg over about
//! `2 zeta omega_n`, so the band resolves it whatever the damping (the thesis's
//! 2435 Hz mode has `zeta = 0.015`, a half-power width of 73 Hz). A sign change of a
//! smooth function between two grid points is then refined by bisection on the model
//! itself, to machine precision in `omega`.

use plant::Zpk;

/// Options of the model grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridOptions {
    /// Logarithmic density (default 200 points per decade).
    pub points_per_decade: usize,
    /// Lowest frequency (rad/s); `None`: three decades below the slowest nonzero root.
    pub omega_min: Option<f64>,
    /// Highest frequency (rad/s); `None`: three decades above the fastest root.
    pub omega_max: Option<f64>,
    /// Add the bands around lightly damped roots (default true).
    pub mode_bands: bool,
}

impl Default for GridOptions {
    fn default() -> Self {
        GridOptions {
            points_per_decade: 200,
            omega_min: None,
            omega_max: None,
            mode_bands: true,
        }
    }
}

/// Lowest frequency of any grid (rad/s).
const OMEGA_MIN: f64 = 1e-300;
/// Highest frequency of any grid (rad/s).
const OMEGA_MAX: f64 = 1e300;
/// Most points of a grid's logarithmic part.
pub const MAX_LOG_POINTS: usize = 200_000;

/// The grid of a model (rad/s, increasing).
pub fn model_grid(z: &Zpk, opts: &GridOptions) -> Vec<f64> {
    let mags: Vec<f64> = z
        .zeros
        .iter()
        .chain(&z.poles)
        .map(|r| r.norm())
        .filter(|m| *m > 0.0 && m.is_finite())
        .collect();
    let (rlo, rhi) = if mags.is_empty() {
        (1.0, 1.0)
    } else {
        (
            mags.iter().copied().fold(f64::INFINITY, f64::min),
            mags.iter().copied().fold(0.0, f64::max),
        )
    };
    // Poles (zeros) at the origin: |L| ~ Kv / w^k at low frequency crosses 1 near
    // w = Kv^(1/k), which may lie far below the slowest nonzero root.
    let k = z.poles.iter().filter(|p| p.norm() == 0.0).count() as i32
        - z.zeros.iter().filter(|q| q.norm() == 0.0).count() as i32;
    let mut auto_lo = rlo * 1e-3;
    if k != 0 && z.gain != 0.0 {
        let kv = z.gain.abs()
            * z.zeros
                .iter()
                .filter(|q| q.norm() > 0.0)
                .map(|q| q.norm())
                .product::<f64>()
            / z.poles
                .iter()
                .filter(|p| p.norm() > 0.0)
                .map(|p| p.norm())
                .product::<f64>();
        let w_est = kv.powf(1.0 / k as f64);
        if w_est.is_finite() && w_est > 0.0 {
            auto_lo = auto_lo.min(w_est * 1e-2);
        }
    }
    // Roots and gains at the ends of the f64 range (a gain of 1e308, a filter of 1e-308 s)
    // must not ask for an unbounded grid: the range is kept inside [1e-300, 1e300] rad/s
    // and the logarithmic part to MAX_LOG_POINTS points (the density falls instead).
    let lo = opts
        .omega_min
        .unwrap_or(auto_lo)
        .clamp(OMEGA_MIN, OMEGA_MAX);
    let hi = opts
        .omega_max
        .unwrap_or(rhi * 1e3)
        .clamp(OMEGA_MIN, OMEGA_MAX)
        .max(lo * 10.0);
    let decades = (hi.log10() - lo.log10()).max(0.1);
    let n = (decades * opts.points_per_decade.max(2) as f64)
        .ceil()
        .clamp(2.0, MAX_LOG_POINTS as f64) as usize;
    let mut w: Vec<f64> = (0..=n)
        .map(|i| 10f64.powf(lo.log10() + decades * i as f64 / n as f64))
        .collect();
    if opts.mode_bands {
        for r in z.zeros.iter().chain(&z.poles) {
            let wn = r.norm();
            if wn == 0.0 || r.im < 0.0 {
                continue;
            }
            let zeta = -r.re / wn;
            if zeta.abs() >= 0.5 || r.im == 0.0 {
                continue;
            }
            let width = r.re.abs().max(1e-7 * wn);
            for k in -200..=200 {
                let x = r.im + width * 0.2 * k as f64;
                if x > lo && x < hi {
                    w.push(x);
                }
            }
        }
    }
    w.sort_by(|a, b| a.total_cmp(b));
    w.dedup_by(|a, b| (*a - *b).abs() <= 1e-13 * b.abs());
    w
}

/// Extend `grid` (rad/s, increasing) a decade at a time, at `points_per_decade`, while
/// `|L|` at its upper end is not below 1 (at most 30 decades, never above 1e300 rad/s):
/// a loop of positive relative degree then has its last gain crossover on the grid.
/// Returns the number of decades added.
pub fn extend_until_below_one(
    grid: &mut Vec<f64>,
    points_per_decade: usize,
    ev: &dyn Fn(f64) -> num_complex::Complex64,
) -> usize {
    let Some(&last) = grid.last() else {
        return 0;
    };
    let per = points_per_decade.clamp(2, 10_000);
    let mut hi = last;
    let mut added = 0;
    while added < 30 && hi * 10.0 <= OMEGA_MAX && !(ev(hi).norm() < 1.0) {
        for i in 1..=per {
            grid.push(hi * 10f64.powf(i as f64 / per as f64));
        }
        hi *= 10.0;
        added += 1;
    }
    added
}

/// `L(j omega)` of a zero-pole-gain model with one complex division (the products of
/// the factors cannot overflow for the few dozen roots of a loop).
#[inline]
pub fn eval_jw(z: &Zpk, omega: f64) -> num_complex::Complex64 {
    let s = num_complex::Complex64::new(0.0, omega);
    let mut num = num_complex::Complex64::new(z.gain, 0.0);
    for q in &z.zeros {
        num *= s - q;
    }
    let mut den = num_complex::Complex64::new(1.0, 0.0);
    for p in &z.poles {
        den *= s - p;
    }
    num / den
}

/// Bisect `f` on `[a, b]` (with `f(a)`, `f(b)` of opposite signs) in `ln omega`.
pub fn bisect(mut f: impl FnMut(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let mut fa = f(a);
    for _ in 0..200 {
        let m = (a * b).sqrt();
        if m <= a || m >= b {
            break;
        }
        let fm = f(m);
        if fm == 0.0 {
            return m;
        }
        if (fm > 0.0) == (fa > 0.0) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
        if (b - a) <= 4.0 * f64::EPSILON * b {
            break;
        }
    }
    (a * b).sqrt()
}

/// Golden-section minimisation of `f` on `[a, b]` in `ln omega`.
pub fn golden_min(mut f: impl FnMut(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x0, mut x3) = (a.ln(), b.ln());
    let mut x1 = x3 - g * (x3 - x0);
    let mut x2 = x0 + g * (x3 - x0);
    let mut f1 = f(x1.exp());
    let mut f2 = f(x2.exp());
    for _ in 0..200 {
        if (x3 - x0).abs() <= 1e-15 * x3.abs().max(1.0) {
            break;
        }
        if f1 < f2 {
            x3 = x2;
            x2 = x1;
            f2 = f1;
            x1 = x3 - g * (x3 - x0);
            f1 = f(x1.exp());
        } else {
            x0 = x1;
            x1 = x2;
            f1 = f2;
            x2 = x0 + g * (x3 - x0);
            f2 = f(x2.exp());
        }
    }
    if f1 < f2 {
        (x1.exp(), f1)
    } else {
        (x2.exp(), f2)
    }
}

/// Refined roots of `f` on the grid: every sign change between neighbours, bisected.
pub fn sign_changes(grid: &[f64], vals: &[f64], mut f: impl FnMut(f64) -> f64) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 1..grid.len() {
        let (a, b) = (vals[i - 1], vals[i]);
        if !(a.is_finite() && b.is_finite()) {
            continue;
        }
        if a == 0.0 {
            out.push(grid[i - 1]);
        } else if (a > 0.0) != (b > 0.0) && b != 0.0 {
            out.push(bisect(&mut f, grid[i - 1], grid[i]));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;
    use plant::Timebase;

    #[test]
    fn bands_cover_lightly_damped_modes() {
        let p = Complex64::new(-226.0, 15300.0);
        let z = Zpk::new(vec![], vec![p, p.conj()], 1.0, Timebase::Continuous).unwrap();
        let g = model_grid(&z, &GridOptions::default());
        let near: Vec<&f64> = g.iter().filter(|w| (**w - 15300.0).abs() < 226.0).collect();
        assert!(near.len() >= 10, "{}", near.len());
        assert!(g.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn extreme_roots_give_a_bounded_grid() {
        // issue 11 item 3: a derivative filter of 1e-308 s (a pole at -1e308 rad/s) and an
        // integral gain of 1e-308 (a zero at -1e-308) asked for usize::MAX points.
        let z = Zpk::new(
            vec![Complex64::new(-1e-308, 0.0)],
            vec![Complex64::new(-1e308, 0.0), Complex64::new(0.0, 0.0)],
            1e308,
            Timebase::Continuous,
        )
        .unwrap();
        let g = model_grid(&z, &GridOptions::default());
        assert!(g.len() <= MAX_LOG_POINTS + 1 && g.len() > 2, "{}", g.len());
        assert!(g.iter().all(|w| w.is_finite() && *w > 0.0));
    }

    #[test]
    fn extension_reaches_below_one() {
        // 1e6 / (s + 1): |L| = 1 near 1e6 rad/s; a grid ending at 1e3 is extended past it.
        let z = Zpk::new(
            vec![],
            vec![Complex64::new(-1.0, 0.0)],
            1e6,
            Timebase::Continuous,
        )
        .unwrap();
        let mut g = vec![1.0, 10.0, 1e3];
        let added = extend_until_below_one(&mut g, 10, &|w| eval_jw(&z, w));
        assert_eq!(added, 3);
        assert!(eval_jw(&z, *g.last().unwrap()).norm() < 1.0);
        assert!(g.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn bisection_and_golden_section() {
        let r = bisect(|w| w * w - 2.0, 1.0, 2.0);
        assert!((r - 2f64.sqrt()).abs() < 1e-15);
        let (x, _) = golden_min(|w| (w - 3.0).powi(2), 1.0, 10.0);
        assert!((x - 3.0).abs() < 1e-7);
    }
}
