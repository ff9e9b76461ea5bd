//! Scan profiles: the rounded triangle, the raster's two axes, and where their lines lie.
//!
//! A triangle scan's turn-arounds are where a model inverse asks for the largest voltage
//! (the second derivative of a sharp triangle is a train of impulses). The rounded
//! triangle keeps the linear part at constant speed and turns around with a
//! raised-cosine velocity: over the turn-around time `tau = rounding T / 2` the velocity
//! goes from `+v0` to `-v0` as `v0 cos(pi s / tau)`, so that position, velocity and
//! acceleration are continuous. The extremes stay exactly 0 and the amplitude: the
//! linear speed is `v0 = A / (T/2 - tau + 2 tau / pi)`.

use std::f64::consts::PI;

/// The rounded triangle of peak 1 at phase `ph` in `[0, 1)` of its period, rising from 0
/// at phase 0 to 1 at phase 1/2: `rounding` is the fraction of each half period spent
/// turning around (0: the sharp triangle).
pub fn rounded_triangle(ph: f64, rounding: f64) -> f64 {
    let ph = ph - ph.floor();
    // The distance in phase from the minimum at 0 (mod 1), on the half period [0, 1/2].
    let s = if ph <= 0.5 { ph } else { 1.0 - ph };
    let half = 0.5;
    let tau = rounding * half;
    if tau <= 0.0 {
        return 2.0 * s;
    }
    let v0 = 1.0 / (half - tau + 2.0 * tau / PI);
    let bend = v0 * tau / PI;
    if s < 0.5 * tau {
        bend * (1.0 - (PI * s / tau).cos())
    } else if s > half - 0.5 * tau {
        1.0 - bend * (1.0 - (PI * (half - s) / tau).cos())
    } else {
        bend + v0 * (s - 0.5 * tau)
    }
}

/// A raised-cosine step from 0 to 1 over `x` in `[0, 1]` (0 before, 1 after).
pub fn smooth_step(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        0.5 * (1.0 - (PI * x).cos())
    }
}

/// The slow axis of a raster frame at phase `ph` of the frame: level `i step` on line
/// `i` of `lines`, each step taken at the start of its line over the fraction
/// `turn` of the line (while the fast axis turns around at 0); the return from the
/// last level to 0 is taken the same way at the start of the next frame.
pub fn raster_slow(ph: f64, lines: usize, turn: f64) -> f64 {
    let ph = ph - ph.floor();
    let x = ph * lines as f64;
    let i = (x.floor() as usize).min(lines - 1);
    let within = x - i as f64;
    let from = if i == 0 {
        (lines - 1) as f64
    } else {
        (i - 1) as f64
    };
    let to = i as f64;
    let blend = if turn > 0.0 {
        // The step is centred on the line's start: its second half here.
        smooth_step(0.5 + within / turn)
    } else {
        1.0
    };
    let level = from + (to - from) * blend;
    // The first half of the next line's step, at the end of this line.
    let next_from = to;
    let next_to = if i + 1 == lines { 0.0 } else { to + 1.0 };
    let tail = if turn > 0.0 {
        smooth_step((within - (1.0 - 0.5 * turn)) / turn)
    } else {
        0.0
    };
    if within > 1.0 - 0.5 * turn {
        next_from + (next_to - next_from) * tail
    } else {
        level
    }
}

/// Where the scan lines of one period lie, in controller samples from the period's
/// start: `(start, len)`, a line possibly running past the period's end into the next.
#[derive(Debug, Clone, PartialEq)]
pub struct Lines {
    /// Samples per period.
    pub period: usize,
    /// The lines of one period.
    pub lines: Vec<(usize, usize)>,
}

impl Lines {
    /// The two lines of a profile that goes from its minimum to its maximum and back:
    /// split at the first minimum and the first maximum of one period (a triangle's or a
    /// sine's two half periods; any user profile's rise and fall).
    pub fn between_extremes(one_period: &[f64]) -> Lines {
        let n = one_period.len();
        let arg = |better: fn(f64, f64) -> bool| {
            (0..n).fold(0, |b, i| {
                if better(one_period[i], one_period[b]) {
                    i
                } else {
                    b
                }
            })
        };
        let lo = arg(|a, b| a < b);
        let hi = arg(|a, b| a > b);
        if lo == hi {
            return Lines {
                period: n,
                lines: vec![(0, n)],
            };
        }
        let (a, b) = (lo.min(hi), lo.max(hi));
        Lines {
            period: n,
            lines: vec![(a, b - a), (b, n - (b - a))],
        }
    }

    /// Each of `count` equal lines of a period of `period` samples (a raster's slow axis:
    /// one line per plateau).
    pub fn equal(period: usize, count: usize) -> Lines {
        let count = count.max(1);
        let lines = (0..count)
            .map(|i| {
                let a = i * period / count;
                let b = (i + 1) * period / count;
                (a, b - a)
            })
            .collect();
        Lines { period, lines }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounded_triangle_keeps_extremes_and_is_smooth() {
        for &rho in &[0.0, 0.1, 0.3] {
            assert!(rounded_triangle(0.0, rho).abs() < 1e-15);
            assert!((rounded_triangle(0.5, rho) - 1.0).abs() < 1e-15);
            // Continuity of position and slope on a fine grid.
            let n = 20000;
            let x: Vec<f64> = (0..=n)
                .map(|i| rounded_triangle(i as f64 / n as f64, rho))
                .collect();
            let max_jump = x
                .windows(2)
                .map(|w| (w[1] - w[0]).abs())
                .fold(0.0, f64::max);
            assert!(max_jump < 3.0 / n as f64, "rho {rho}: jump {max_jump}");
            assert!(x.iter().all(|v| (-1e-12..=1.0 + 1e-12).contains(v)));
        }
        // The linear part's speed is above the sharp triangle's 2 per period.
        let v = (rounded_triangle(0.26, 0.1) - rounded_triangle(0.24, 0.1)) / 0.02;
        assert!((v - 1.0 / (0.5 - 0.05 + 0.1 / PI)).abs() < 1e-9);
        assert!((rounded_triangle(0.25, 0.1) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn raster_slow_axis_levels() {
        // Four lines, 10 % turns: the middle of line i is at level i.
        for i in 0..4 {
            let ph = (i as f64 + 0.5) / 4.0;
            assert!((raster_slow(ph, 4, 0.1) - i as f64).abs() < 1e-12);
        }
        // Continuous across each line start, including the frame's return.
        let n = 40000;
        let x: Vec<f64> = (0..=n)
            .map(|i| raster_slow(i as f64 / n as f64, 4, 0.1))
            .collect();
        let max_jump = x
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(max_jump < 0.01, "jump {max_jump}");
    }

    #[test]
    fn lines_of_triangle_and_sine() {
        let tri: Vec<f64> = (0..100)
            .map(|i| rounded_triangle(i as f64 / 100.0, 0.0))
            .collect();
        assert_eq!(Lines::between_extremes(&tri).lines, vec![(0, 50), (50, 50)]);
        let sine: Vec<f64> = (0..100)
            .map(|i| (2.0 * PI * i as f64 / 100.0).sin())
            .collect();
        assert_eq!(
            Lines::between_extremes(&sine).lines,
            vec![(25, 50), (75, 50)]
        );
        assert_eq!(Lines::equal(10, 3).lines, vec![(0, 3), (3, 3), (6, 4)]);
    }
}
