//! Reference trajectories for the closed loop, in micrometres.

use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};

/// The largest reference magnitude accepted (um): 1 m, far beyond the stroke of any
/// piezo actuator (the thesis's: a few um), well below where squared errors overflow.
pub const MAX_REFERENCE_UM: f64 = 1e6;

/// The most samples a sampled reference or a recorded voltage may hold once resampled
/// to the controller rate (400 s at 50 kHz, 160 MB): the limit is checked before the
/// samples are allocated.
pub const MAX_HELD_SAMPLES: usize = 20_000_000;

/// Whether `v` um is a reference value the loop accepts: finite, at most
/// [`MAX_REFERENCE_UM`] in magnitude.
pub fn reference_in_range(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_REFERENCE_UM
}

/// A reference signal `r(t)` in micrometres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reference {
    /// A step of `amplitude_um` at `t0_s`.
    Step {
        /// Step height (um).
        amplitude_um: f64,
        /// Step instant (s).
        t0_s: f64,
    },
    /// `steps` equal steps of `step_um` up, each held `dwell_s`, then (if `back`) the
    /// same steps down to zero (thesis Fig 5.14: four 0.25 um steps up and back).
    Staircase {
        /// Height of one step (um).
        step_um: f64,
        /// Number of steps up.
        steps: usize,
        /// Time each level is held (s).
        dwell_s: f64,
        /// Come back down the same way.
        back: bool,
    },
    /// Triangle scan between 0 and `amplitude_um` with period `period_s` (Fig 1.4 b).
    Triangle {
        /// Peak of the scan (um).
        amplitude_um: f64,
        /// Period of one up-and-down scan (s).
        period_s: f64,
    },
    /// `offset_um + amplitude_um sin(2 pi f t)`.
    Sine {
        /// Amplitude (um).
        amplitude_um: f64,
        /// Frequency (Hz).
        freq_hz: f64,
        /// Offset (um).
        offset_um: f64,
    },
    /// A doublet: `+amplitude_um` from `t0_s` for `width_s`, then `-amplitude_um` for
    /// `width_s`, then zero (thesis 3.3 validation input).
    Doublet {
        /// Height (um).
        amplitude_um: f64,
        /// Start (s).
        t0_s: f64,
        /// Width of each half (s).
        width_s: f64,
    },
    /// Samples at the controller rate, held between samples (e.g. read from a file).
    Samples {
        /// Values (um), one per controller period.
        values_um: Vec<f64>,
    },
    /// A triangle scan between 0 and `amplitude_um` whose turn-arounds are rounded:
    /// `rounding` is the fraction of each half period spent turning around, with a
    /// raised-cosine velocity (see [`crate::scan::profile::rounded_triangle`]).
    ScanTriangle {
        /// Peak of the scan (um).
        amplitude_um: f64,
        /// Period of one up-and-down scan (s).
        period_s: f64,
        /// Fraction of each half period spent turning around, in [0, 1).
        rounding: f64,
    },
    /// One axis of a raster frame of `lines` lines, each line a rounded triangle (trace
    /// and retrace) of `line_um` over `line_period_s`: the fast axis, or (`slow`) the
    /// slow axis, which steps over by `step_um` at the start of each line and returns
    /// at the start of the next frame.
    Raster {
        /// Fast-axis amplitude (um).
        line_um: f64,
        /// Period of one line, trace and retrace (s).
        line_period_s: f64,
        /// Lines per frame.
        lines: usize,
        /// Slow-axis step between lines (um).
        step_um: f64,
        /// Turn-around fraction (of each half line for the fast axis, of each line for
        /// the slow axis's step).
        rounding: f64,
        /// The slow axis instead of the fast one.
        slow: bool,
    },
    /// One period of a user profile at the controller rate, repeated.
    Periodic {
        /// Values (um) of one period, one per controller period.
        values_um: Vec<f64>,
    },
}

impl Reference {
    /// Check the parameters.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, reason: String| {
            Err(ControlError::InvalidParameter { name, reason })
        };
        let finite = |v: f64| reference_in_range(v);
        match self {
            Reference::Step { amplitude_um, t0_s } => {
                if !finite(*amplitude_um) || !finite(*t0_s) || *t0_s < 0.0 {
                    return bad("step", format!("amplitude {amplitude_um} um at {t0_s} s"));
                }
            }
            Reference::Staircase {
                step_um,
                steps,
                dwell_s,
                ..
            } => {
                if !finite(*step_um * *steps as f64)
                    || *steps == 0
                    || !(*dwell_s > 0.0 && dwell_s.is_finite())
                {
                    return bad(
                        "staircase",
                        format!("{steps} steps of {step_um} um held {dwell_s} s"),
                    );
                }
            }
            Reference::Triangle {
                amplitude_um,
                period_s,
            } => {
                if !(finite(*amplitude_um) && *period_s > 0.0 && period_s.is_finite()) {
                    return bad(
                        "triangle",
                        format!("amplitude {amplitude_um} um, period {period_s} s"),
                    );
                }
            }
            Reference::Sine {
                amplitude_um,
                freq_hz,
                offset_um,
            } => {
                if !(finite(amplitude_um.abs() + offset_um.abs())
                    && *freq_hz > 0.0
                    && freq_hz.is_finite())
                {
                    return bad(
                        "sine",
                        format!("amplitude {amplitude_um} um at {freq_hz} Hz"),
                    );
                }
            }
            Reference::Doublet {
                amplitude_um,
                t0_s,
                width_s,
            } => {
                if !(finite(*amplitude_um) && *t0_s >= 0.0 && *width_s > 0.0 && width_s.is_finite())
                {
                    return bad(
                        "doublet",
                        format!("amplitude {amplitude_um} um, width {width_s} s"),
                    );
                }
            }
            Reference::ScanTriangle {
                amplitude_um,
                period_s,
                rounding,
            } => {
                if !(finite(*amplitude_um)
                    && *period_s > 0.0
                    && period_s.is_finite()
                    && (0.0..1.0).contains(rounding))
                {
                    return bad(
                        "triangle",
                        format!(
                            "amplitude {amplitude_um} um, period {period_s} s, rounding {rounding} (in [0, 1))"
                        ),
                    );
                }
            }
            Reference::Raster {
                line_um,
                line_period_s,
                lines,
                step_um,
                rounding,
                ..
            } => {
                if !(finite(*line_um)
                    && finite(*step_um * *lines as f64)
                    && *lines >= 1
                    && *line_period_s > 0.0
                    && line_period_s.is_finite()
                    && (0.0..1.0).contains(rounding))
                {
                    return bad(
                        "raster",
                        format!(
                            "{lines} lines of {line_um} um over {line_period_s} s, step {step_um} um, rounding {rounding}"
                        ),
                    );
                }
            }
            Reference::Samples { values_um } | Reference::Periodic { values_um } => {
                if values_um.is_empty() {
                    return bad("reference samples", "no samples".into());
                }
                if values_um.len() > MAX_HELD_SAMPLES {
                    return bad(
                        "reference samples",
                        format!("{} samples, more than {MAX_HELD_SAMPLES}", values_um.len()),
                    );
                }
                if let Some(i) = values_um.iter().position(|v| !reference_in_range(*v)) {
                    return bad(
                        "reference samples",
                        format!("sample {i} is {}", values_um[i]),
                    );
                }
            }
        }
        Ok(())
    }

    /// The natural duration of the signal (s), where it has one.
    pub fn natural_duration_s(&self, ts_s: f64) -> Option<f64> {
        match self {
            Reference::Staircase {
                steps,
                dwell_s,
                back,
                ..
            } => {
                // In floating point: a huge step count must not overflow.
                let n = *steps as f64;
                let levels = if *back { 2.0 * n + 1.0 } else { n + 1.0 };
                Some(levels * dwell_s)
            }
            Reference::Doublet { t0_s, width_s, .. } => Some(t0_s + 4.0 * width_s),
            Reference::Samples { values_um } => Some(values_um.len() as f64 * ts_s),
            Reference::Triangle { period_s, .. } => Some(2.0 * period_s),
            Reference::ScanTriangle { period_s, .. } => Some(2.0 * period_s),
            Reference::Raster {
                line_period_s,
                lines,
                ..
            } => Some(*lines as f64 * line_period_s),
            Reference::Periodic { values_um } => Some(values_um.len() as f64 * ts_s),
            _ => None,
        }
    }

    /// Value at time `t` (s); `k` is the sample index for [`Reference::Samples`].
    pub fn at(&self, t: f64, k: usize) -> f64 {
        match self {
            Reference::Step { amplitude_um, t0_s } => {
                if t >= *t0_s {
                    *amplitude_um
                } else {
                    0.0
                }
            }
            Reference::Staircase {
                step_um,
                steps,
                dwell_s,
                back,
            } => {
                // Level 0 for the first dwell, then up one step per dwell.
                let i = (t / dwell_s).floor().max(0.0) as usize;
                let n = *steps;
                let level = if i <= n {
                    i
                } else if *back && i <= 2 * n {
                    2 * n - i
                } else if *back {
                    0
                } else {
                    n
                };
                level as f64 * step_um
            }
            Reference::Triangle {
                amplitude_um,
                period_s,
            } => {
                let ph = (t / period_s).fract();
                amplitude_um * if ph < 0.5 { 2.0 * ph } else { 2.0 - 2.0 * ph }
            }
            Reference::Sine {
                amplitude_um,
                freq_hz,
                offset_um,
            } => offset_um + amplitude_um * (2.0 * std::f64::consts::PI * freq_hz * t).sin(),
            Reference::Doublet {
                amplitude_um,
                t0_s,
                width_s,
            } => {
                if t < *t0_s {
                    0.0
                } else if t < t0_s + width_s {
                    *amplitude_um
                } else if t < t0_s + 2.0 * width_s {
                    -amplitude_um
                } else {
                    0.0
                }
            }
            Reference::Samples { values_um } => {
                *values_um.get(k).or(values_um.last()).unwrap_or(&0.0)
            }
            Reference::ScanTriangle {
                amplitude_um,
                period_s,
                rounding,
            } => amplitude_um * crate::scan::profile::rounded_triangle(t / period_s, *rounding),
            Reference::Raster {
                line_um,
                line_period_s,
                lines,
                step_um,
                rounding,
                slow,
            } => {
                if *slow {
                    step_um
                        * crate::scan::profile::raster_slow(
                            t / (line_period_s * *lines as f64),
                            *lines,
                            *rounding,
                        )
                } else {
                    line_um * crate::scan::profile::rounded_triangle(t / line_period_s, *rounding)
                }
            }
            Reference::Periodic { values_um } => {
                if values_um.is_empty() {
                    0.0
                } else {
                    values_um[k % values_um.len()]
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn staircase_of_fig_5_14() {
        let r = Reference::Staircase {
            step_um: 0.25,
            steps: 4,
            dwell_s: 0.1,
            back: true,
        };
        let levels: Vec<f64> = (0..10).map(|i| r.at(0.05 + 0.1 * i as f64, 0)).collect();
        assert_eq!(
            levels,
            vec![0.0, 0.25, 0.5, 0.75, 1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
        );
        assert!((r.natural_duration_s(2e-5).unwrap() - 0.9).abs() < 1e-12);
    }

    #[test]
    fn triangle_and_doublet() {
        let r = Reference::Triangle {
            amplitude_um: 2.0,
            period_s: 1.0,
        };
        assert!((r.at(0.25, 0) - 1.0).abs() < 1e-12);
        assert!((r.at(0.5, 0) - 2.0).abs() < 1e-12);
        assert!((r.at(0.75, 0) - 1.0).abs() < 1e-12);
        let d = Reference::Doublet {
            amplitude_um: 1.0,
            t0_s: 0.1,
            width_s: 0.2,
        };
        assert_eq!(
            (d.at(0.05, 0), d.at(0.2, 0), d.at(0.4, 0), d.at(0.6, 0)),
            (0.0, 1.0, -1.0, 0.0)
        );
    }

    #[test]
    fn invalid_parameters() {
        assert!(
            Reference::Staircase {
                step_um: 0.25,
                steps: 0,
                dwell_s: 0.1,
                back: true
            }
            .validate()
            .is_err()
        );
        assert!(
            Reference::Sine {
                amplitude_um: 1.0,
                freq_hz: 0.0,
                offset_um: 0.0
            }
            .validate()
            .is_err()
        );
        assert!(
            Reference::Samples {
                values_um: vec![0.0, f64::NAN]
            }
            .validate()
            .is_err()
        );
    }
}
