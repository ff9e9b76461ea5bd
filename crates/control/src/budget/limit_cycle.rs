//! The position noise when the loop hunts between two DAC levels (a limit cycle), by
//! quasi-static averaging over the slow floor disturbance.
//!
//! With a DAC whose input moves by a small fraction of a step (the thesis rig's 16-bit
//! DAC: 0.305 V, 14.9 nm static at the stage, against a command that moves by 0.03-0.1
//! of it), the white model of [`super::Spectrum::Quantization`] fails: the integral
//! action holds the mean voltage at the one the stage needs, which lies between two
//! levels, so the DAC toggles between them and every toggle rings the plant. A Gaussian
//! statistical linearisation does not describe it (the quantiser's local gain at the
//! hunting point exceeds the loop's gain margin), so the orbit is taken from the loop
//! itself:
//!
//! 1. the required DAC level `L` has a fractional part `d` in `[0, 1)`; for `d` on a grid
//!    of `[0, 1/2]` the ONE sampled loop ([`crate::sampled::simulate`]) runs at rest with
//!    a constant reference of `d` steps, its converters and its sensor noise as drawn
//!    (so the noise dithers the quantiser as in a run, and the transition from hunting
//!    to white quantisation error is in the table), without the floor disturbance; the
//!    mean square `a^2(d)` of the position about its mean after the loop has settled is
//!    what the loop does at that level (by symmetry `a(1 - d) = a(d)`);
//! 2. the floor disturbance `A sin(w t + phi)` is slow against the loop, so at each
//!    instant the loop sits at `L(t) = A sin(w t + phi) / step`: over whole periods (or
//!    over the phase) the position's mean square is the mean of `a^2(frac L)` over the
//!    sine's phase, then over the drawn peak `A ~ max(0, N(m, s^2))` (thesis 2.7);
//! 3. what the constant-level runs do not draw (the floor sine's residual through `S`,
//!    and the amplifier noise) adds in variance.
//!
//! Validity ([`Hunting::quasi_static`]): the level must move slowly against the time
//! the hunting takes to build up: the expected number of level crossings in one
//! build-up time (`4 A f` crossings per second, at the band's middle frequency and the
//! peak's RMS; the build-up time measured at `d = 1/2`, at least [`MIN_BUILD_UP_S`]) at
//! most [`MAX_CROSSINGS_PER_BUILD_UP`], and the table's own estimate
//! converged (the two halves of each window agree to [`MAX_TABLE_ERROR`]).

use std::f64::consts::TAU;

use super::{Budget, BudgetLoop, ClosedLoop, Path, Prediction, Source, SourceShare, Spectrum};
use crate::error::{ControlError, Result};
use crate::reference::Reference;
use crate::sampled::{Disturbance, Drive, LoopConfig, simulate};

/// Largest expected number of level crossings per build-up time of the hunting
/// (floored at [`MIN_BUILD_UP_S`]) for which the quasi-static average is a prediction.
/// Calibrated, not a bound (docs/noise.md): on the thesis rig every loop accepted is
/// within 4 % of 10 seeded runs and every 17-20 bit DAC is flagged (conservatively for
/// the damped loop, within 1.4 % there); on a second rig with a slow, large hunting a
/// 10-bit DAC is accepted at 0.044 and 6.5 % off. The quasi-static figure was high in
/// every case measured (the moving level keeps the hunting from building up fully).
pub const MAX_CROSSINGS_PER_BUILD_UP: f64 = 0.07;

/// The shortest build-up time the criterion uses (s): the longest measured (the
/// ZN-PI's, 20 ms). A quick build-up alone did not make a loop immune to the sweep
/// (the Ms PI's 7 ms, 6 % off at 17 bits).
pub const MIN_BUILD_UP_S: f64 = 0.02;

/// Largest relative standard error of the table's mean square for a prediction.
pub const MAX_TABLE_ERROR: f64 = 0.02;

/// How the table is computed.
#[derive(Debug, Clone, PartialEq)]
pub struct HuntingOptions {
    /// Grid points on `d` in `[0, 1/2]` (both ends included).
    pub levels: usize,
    /// Averaging window after the settling (s).
    pub window_s: f64,
    /// Seed of the sensor noise the constant-level runs draw (grid point `i` uses
    /// `seed + i`).
    pub seed: u64,
}

impl Default for HuntingOptions {
    fn default() -> Self {
        HuntingOptions {
            levels: 21,
            window_s: 0.2,
            seed: 1,
        }
    }
}

/// The loop's position mean square at each constant fractional DAC level.
#[derive(Debug, Clone, PartialEq)]
pub struct Hunting {
    /// One DAC step at the stage, static, in the sensor's frame (um).
    pub step_um: f64,
    /// The fractional levels `d` (in steps), `0 ..= 1/2`.
    pub levels: Vec<f64>,
    /// `a^2(d)`: mean square of the position about its mean (um^2), all that the loop
    /// draws (converters, sensor noise).
    pub mean_square_um2: Vec<f64>,
    /// DAC level changes per second at each `d`.
    pub toggles_per_s: Vec<f64>,
    /// Settling time allowed before each window (s): eight of the closed loop's
    /// slowest time constants.
    pub settle_s: f64,
    /// Relative standard error of the table's mean (from the halves of each window).
    pub table_error: f64,
    /// Build-up time of the hunting (s): from rest, the first millisecond block in
    /// which the position's RMS at `d = 1/2` reaches 63 % of its settled value.
    pub build_up_s: f64,
}

impl Hunting {
    /// `a^2(d)` for any real level (periodic, symmetric, linear between grid points).
    pub fn at(&self, level: f64) -> f64 {
        let f = level - level.floor();
        let d = f.min(1.0 - f);
        let n = self.levels.len() - 1;
        let x = (d / 0.5 * n as f64).clamp(0.0, n as f64);
        let i = (x.floor() as usize).min(n - 1);
        let t = x - i as f64;
        self.mean_square_um2[i] * (1.0 - t) + self.mean_square_um2[i + 1] * t
    }

    /// Mean of `a^2` over a sine of peak `amp_um` at the stage, over its phase.
    pub fn over_sine(&self, amp_um: f64) -> f64 {
        let steps = amp_um / self.step_um;
        // Enough phase points for the finest structure: a grid cell of d is crossed
        // 4 n steps times a period.
        let m = (64.0 * (1.0 + steps)).ceil().min(20_000.0) as usize;
        (0..m)
            .map(|j| self.at(steps * (TAU * (j as f64 + 0.5) / m as f64).sin()))
            .sum::<f64>()
            / m as f64
    }

    /// Mean of `a^2` over the disturbance as the loop draws it: a sine of peak
    /// `max(0, N(m, s^2))`, its phase uniform.
    pub fn over_draw(&self, d: &Disturbance) -> f64 {
        let (m, s) = (d.amplitude_mean_um, d.amplitude_sd_um);
        if s == 0.0 {
            return self.over_sine(m.max(0.0));
        }
        // The normal on +-6 sd (midpoints, 240 cells); the clipped mass at A = 0.
        let cells = 240;
        let h = 12.0 / cells as f64;
        let (mut acc, mut wsum) = (0.0, 0.0);
        for i in 0..cells {
            let z = -6.0 + (i as f64 + 0.5) * h;
            let w = (-0.5 * z * z).exp();
            acc += w * self.over_sine((m + s * z).max(0.0));
            wsum += w;
        }
        acc / wsum
    }

    /// The level's mean speed (steps per second): `4 A f` for a sine, at the band's
    /// middle frequency and the drawn peak's RMS.
    pub fn level_speed(&self, d: &Disturbance) -> f64 {
        let a = super::clipped_normal_second_moment(d.amplitude_mean_um, d.amplitude_sd_um);
        let f = 0.5 * (d.freq_hz.0 + d.freq_hz.1);
        4.0 * a.sqrt() / self.step_um * f
    }

    /// Expected level crossings per build-up time of the hunting (at least
    /// [`MIN_BUILD_UP_S`]).
    pub fn crossings_per_build_up(&self, d: &Disturbance) -> f64 {
        self.level_speed(d) * self.build_up_s.max(MIN_BUILD_UP_S)
    }

    /// Whether the quasi-static average is a prediction for `d`: slow enough and the
    /// table converged. `Err` says why not.
    pub fn quasi_static(&self, d: &Disturbance) -> std::result::Result<(), String> {
        let c = self.crossings_per_build_up(d);
        if c > MAX_CROSSINGS_PER_BUILD_UP {
            return Err(format!(
                "the floor disturbance moves the DAC level by {c:.3} steps per build-up time of the hunting (at most {MAX_CROSSINGS_PER_BUILD_UP}): not quasi-static"
            ));
        }
        if self.table_error > MAX_TABLE_ERROR {
            return Err(format!(
                "the hunting table's estimate is {:.1} % uncertain (at most {:.0} %): lengthen the window",
                100.0 * self.table_error,
                100.0 * MAX_TABLE_ERROR
            ));
        }
        Ok(())
    }

    /// The frequency of the position's oscillation, weighted by `a^2` (Hz): half the
    /// toggle rate (one cycle toggles twice).
    pub fn frequency_hz(&self) -> f64 {
        let w: f64 = self.mean_square_um2.iter().sum();
        if w <= 0.0 {
            return 0.0;
        }
        self.toggles_per_s
            .iter()
            .zip(&self.mean_square_um2)
            .map(|(t, a)| 0.5 * t * a)
            .sum::<f64>()
            / w
    }
}

/// The table of `cfg`'s loop under `drive` (the disturbance of `cfg` is left out; its
/// DAC is required). `lp` is the same loop for the budget (its slowest pole sets the
/// settling time).
pub fn hunting(
    cfg: &LoopConfig,
    drive: &Drive,
    lp: &BudgetLoop,
    opts: &HuntingOptions,
) -> Result<Hunting> {
    let bad = |name: &'static str, reason: String| ControlError::InvalidParameter { name, reason };
    let q = cfg
        .dac
        .ok_or_else(|| bad("dac", "the hunting table needs a DAC".into()))?;
    if opts.levels < 2 || opts.levels > 1000 {
        return Err(bad(
            "levels",
            format!("{} must be in 2..=1000", opts.levels),
        ));
    }
    if !(opts.window_s > 0.0 && opts.window_s <= 100.0) {
        return Err(bad(
            "window_s",
            format!("{} s must be in (0, 100]", opts.window_s),
        ));
    }
    let g0 = cfg
        .plant
        .dcgain()
        .filter(|g| g.is_finite() && *g != 0.0)
        .ok_or_else(|| {
            bad(
                "plant",
                "the hunting table needs a finite, nonzero DC gain".into(),
            )
        })?;
    let step_um = g0 * cfg.sensor_gain * q.lsb;
    let settle_s = settling_s(lp)?;
    // The level at rest nearest 0 V with room for the hunting inside the limits.
    let (lo, hi) = cfg.u_limits_v.unwrap_or((q.min, q.max));
    let (b_lo, b_hi) = (
        (lo.max(q.min) / q.lsb).ceil() + 8.0,
        (hi.min(q.max) / q.lsb).floor() - 8.0,
    );
    let base = if b_lo <= b_hi {
        0.0f64.clamp(b_lo, b_hi)
    } else {
        (0.5 * (b_lo + b_hi)).round()
    };
    let mut run_cfg = cfg.clone();
    run_cfg.disturbance = None;
    run_cfg.feedforward_v = None;
    run_cfg.oversample = 1;
    let n = opts.levels - 1;
    let k0 = (settle_s / cfg.ts_s).round() as usize;
    let (mut levels, mut ms, mut toggles) = (Vec::new(), Vec::new(), Vec::new());
    let (mut err2, mut total, mut build_up_s) = (0.0, 0.0, 0.0);
    for i in 0..=n {
        let d = 0.5 * i as f64 / n as f64;
        run_cfg.seed = opts.seed.wrapping_add(i as u64);
        let r = Reference::Step {
            amplitude_um: (base + d) * step_um,
            t0_s: 0.0,
        };
        let (tr, m) = simulate(&run_cfg, drive, &r, settle_s + opts.window_s)?;
        if let Err(e) = m.status.check() {
            return Err(bad(
                "loop",
                format!("the constant-level run at {d:.3} steps: {e}"),
            ));
        }
        let p = &tr.position_um[k0.min(tr.position_um.len() - 2)..];
        let half = p.len() / 2;
        let (m1, m2) = (centred_ms(&p[..half]), centred_ms(&p[half..]));
        let all = centred_ms(p);
        let t = tr.voltage_v[k0.min(tr.voltage_v.len() - 1)..]
            .windows(2)
            .filter(|w| w[0] != w[1])
            .count();
        if i == n {
            build_up_s = build_up(&tr.position_um, all, cfg.ts_s);
        }
        err2 += 0.25 * (m1 - m2).powi(2);
        total += all;
        levels.push(d);
        ms.push(all);
        toggles.push(t as f64 / opts.window_s);
    }
    Ok(Hunting {
        step_um: step_um.abs(),
        levels,
        mean_square_um2: ms,
        toggles_per_s: toggles,
        settle_s,
        table_error: if total > 0.0 {
            err2.sqrt() / total
        } else {
            0.0
        },
        build_up_s,
    })
}

/// The end of the first millisecond block of `p` (from rest) whose mean square about
/// its mean reaches `0.63^2` of the settled `settled_ms` (s).
fn build_up(p: &[f64], settled_ms: f64, ts_s: f64) -> f64 {
    let blk = ((1e-3 / ts_s).round() as usize).max(4);
    p.chunks(blk)
        .position(|c| centred_ms(c) >= 0.63f64.powi(2) * settled_ms)
        .map_or(p.len() as f64 * ts_s, |i| {
            (i + 1) as f64 * blk as f64 * ts_s
        })
}

/// Mean square about the mean.
fn centred_ms(p: &[f64]) -> f64 {
    let m = p.iter().sum::<f64>() / p.len() as f64;
    p.iter().map(|x| (x - m).powi(2)).sum::<f64>() / p.len() as f64
}

/// Eight of the closed loop's slowest time constants (s), within 2 ms .. 1 s.
fn settling_s(lp: &BudgetLoop) -> Result<f64> {
    let cl = ClosedLoop::new(lp)?;
    let r =
        cl.a.clone()
            .complex_eigenvalues()
            .iter()
            .map(|p| p.norm())
            .fold(0.0, f64::max);
    let tau = if r > 0.0 { -lp.ts_s / r.ln() } else { lp.ts_s };
    Ok((8.0 * tau).clamp(2e-3, 1.0))
}

/// Whether the sampled loop draws the source in the constant-level runs: the sensor
/// side (sensor noise, decoder, ADC), the DAC, and the amplifier's noise (the stage's
/// shaped source) when `cfg` draws it. The floor disturbance is not (it is the slow
/// level).
fn drawn(s: &Source, cfg: &LoopConfig) -> bool {
    match (s.path, &s.spectrum) {
        (Path::Sensor, _) | (Path::Actuator, Spectrum::Quantization { .. }) => true,
        (Path::Stage, Spectrum::Shaped { .. }) => cfg.amplifier_v_per_rthz.is_some(),
        _ => false,
    }
}

/// The DAC's source among `sources` (the one quantiser on the actuator path).
fn is_dac(s: &Source) -> bool {
    s.path == Path::Actuator && matches!(s.spectrum, Spectrum::Quantization { .. })
}

/// The hunting's share: the variance the DAC adds (um^2), the total (um^2), and the
/// validity.
struct Combined {
    dac_var: f64,
    total_var: f64,
    valid: std::result::Result<(), String>,
}

fn combine(h: &Hunting, sources: &[Source], vars: &[f64], cfg: &LoopConfig) -> Combined {
    let dist = cfg.disturbance.as_ref();
    let ms = match dist {
        Some(d) => h.over_draw(d),
        None => h.at(0.0),
    };
    let drawn_white: f64 = sources
        .iter()
        .zip(vars)
        .filter(|(s, _)| drawn(s, cfg) && !is_dac(s))
        .map(|(_, v)| v)
        .sum();
    let rest: f64 = sources
        .iter()
        .zip(vars)
        .filter(|(s, _)| !drawn(s, cfg))
        .map(|(_, v)| v)
        .sum();
    let valid = match dist {
        Some(d) => h.quasi_static(d),
        None => Ok(()),
    };
    Combined {
        dac_var: (ms - drawn_white).max(0.0),
        total_var: ms + rest,
        valid,
    }
}

/// What the hunting prediction found, when the white model flagged the DAC.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitCycle {
    /// The table.
    pub table: Hunting,
    /// RMS the DAC's hunting adds to the position (um).
    pub dac_rms_um: f64,
    /// Why the quasi-static average is no prediction here (`None`: it is one).
    pub not_valid: Option<String>,
}

/// [`super::predict`] with the DAC's white share replaced by the hunting's, when the
/// white model flags the DAC: the total is the quasi-static mean, and the quantisers
/// leave [`Prediction::doubtful`] where the method holds (the constant-level runs draw
/// them all); where it does not they stay flagged. A DAC the white model holds for
/// leaves the white prediction as it is.
pub fn predict(
    lp: &BudgetLoop,
    sources: &[Source],
    cfg: &LoopConfig,
    drive: &Drive,
    opts: &HuntingOptions,
) -> Result<(Prediction, Option<LimitCycle>)> {
    let b = super::budget(lp, sources)?;
    let (b, h) = budget(lp, sources, b, cfg, drive, opts)?;
    Ok((
        Prediction {
            total_rms_um: b.total_rms_um,
            command_rms_v: b.command_rms_v,
            doubtful: b.doubtful,
        },
        h,
    ))
}

/// The budget `white` (of `sources` on `lp`) with a "DAC limit cycle" share in place of
/// the DAC's white one when the white model flags the DAC; its cumulative curve is a
/// step at the hunting's frequency ([`Hunting::frequency_hz`]). What was found is
/// returned when the table was computed.
pub fn budget(
    lp: &BudgetLoop,
    sources: &[Source],
    white: Budget,
    cfg: &LoopConfig,
    drive: &Drive,
    opts: &HuntingOptions,
) -> Result<(Budget, Option<LimitCycle>)> {
    let Some(i_dac) = sources.iter().position(is_dac) else {
        return Ok((white, None));
    };
    if !white
        .doubtful
        .iter()
        .any(|(n, _)| *n == sources[i_dac].name)
        || cfg.dac.is_none()
    {
        return Ok((white, None));
    }
    let h = hunting(cfg, drive, lp, opts)?;
    let vars: Vec<f64> = white.sources.iter().map(|s| s.rms_um.powi(2)).collect();
    let c = combine(&h, sources, &vars, cfg);
    let mut b = white;
    let f_lc = h.frequency_hz();
    let dac_rms = c.dac_var.sqrt();
    b.sources[i_dac] = SourceShare {
        name: format!(
            "DAC limit cycle ({:.1} nm steps, ~{:.0} Hz)",
            h.step_um * 1e3,
            f_lc
        ),
        path: Path::Actuator,
        rms_um: dac_rms,
        cumulative_um: b
            .freqs_hz
            .iter()
            .map(|f| if *f >= f_lc { dac_rms } else { 0.0 })
            .collect(),
    };
    b.cumulative_um = (0..b.freqs_hz.len())
        .map(|k| {
            b.sources
                .iter()
                .map(|s| s.cumulative_um[k].powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    b.total_rms_um = c.total_var.sqrt();
    if c.valid.is_ok() {
        b.doubtful.clear();
    }
    let lc = LimitCycle {
        table: h,
        dac_rms_um: dac_rms,
        not_valid: c.valid.err(),
    };
    Ok((b, Some(lc)))
}
