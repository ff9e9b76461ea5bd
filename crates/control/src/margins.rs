//! Stability margins with every crossing listed, on a model or on measured data.
//!
//! For a loop transfer function `L` (negative unity feedback, `S = 1 / (1 + L)`,
//! `T = L / (1 + L)`):
//! - a gain crossover is a frequency with `|L(j w)| = 1`; its phase margin is
//!   `arg L + 180 deg`, wrapped into `(-180, 180]`, and its delay margin the smallest
//!   positive delay that turns the point onto `-1`: `((PM mod 360) in rad) / w`;
//! - a phase crossover is a frequency with `arg L = -180 deg (mod 360)`, i.e. `L` real
//!   and negative; its gain margin is `1 / |L|` (in dB `-20 log10 |L|`), greater than
//!   one when the gain can rise and less than one when it can fall;
//! - `Ms = max |S| = 1 / min |1 + L|`, `Mt = max |T|` (the resonant peak of `T`);
//! - the closed-loop bandwidth is the first frequency where `|T|` falls from above
//!   through `|T(0)| 10^(-3/20)` (-3 dB, as python-control's `bandwidth`).
//!
//! On a model, crossings are the sign changes of `ln |L|` and of `Im L / |L|` on the grid
//! of [`crate::freqgrid`], bisected on the model: nothing next to a lightly damped mode is
//! missed, and refining the grid does not move them. `margins.gain` and `margins.phase`
//! are the crossings closest to instability (smallest |GM| in dB, smallest |PM|); all are
//! in `phase_crossovers` and `gain_crossovers`.

use num_complex::Complex64;
use plant::{Frf, Mode, Ss, Zpk};
use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};
use crate::freqgrid::{self, GridOptions, bisect, golden_min, sign_changes};

const TAU: f64 = 2.0 * std::f64::consts::PI;
/// -3 dB as a factor, `10^(-3/20)` (python-control's `bandwidth(dbdrop=-3)`).
const DB3: f64 = 0.707_945_784_384_137_9;

/// A frequency where `|L| = 1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GainCrossover {
    /// Frequency (rad/s).
    pub omega_rad_s: f64,
    /// Frequency (Hz).
    pub f_hz: f64,
    /// Phase of `L` there, in (-180, 180] deg.
    pub phase_deg: f64,
    /// Phase margin, `phase + 180` wrapped into (-180, 180] deg.
    pub phase_margin_deg: f64,
    /// Smallest positive delay that puts this point on -1 (s).
    pub delay_margin_s: f64,
}

/// A frequency where `L` is real and negative.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseCrossover {
    /// Frequency (rad/s).
    pub omega_rad_s: f64,
    /// Frequency (Hz).
    pub f_hz: f64,
    /// Gain margin `1 / |L|` (factor).
    pub gain_margin: f64,
    /// Gain margin in dB, `-20 log10 |L|`.
    pub gain_margin_db: f64,
}

/// A peak (or trough) of a frequency response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// Frequency (rad/s).
    pub omega_rad_s: f64,
    /// Frequency (Hz).
    pub f_hz: f64,
    /// Value (magnitude, factor).
    pub value: f64,
    /// Value in dB.
    pub db: f64,
}

impl Peak {
    /// The peak `value` at `omega_rad_s`.
    pub fn new(omega_rad_s: f64, value: f64) -> Peak {
        Peak {
            omega_rad_s,
            f_hz: omega_rad_s / TAU,
            value,
            db: 20.0 * value.log10(),
        }
    }
}

/// Closed-loop poles and stability (models only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoop {
    /// Poles of `1 / (1 + L)`, with frequency and damping.
    pub poles: Vec<Mode>,
    /// All poles in the open left half plane.
    pub stable: bool,
}

/// Everything the margins analysis finds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    /// Every gain crossover, increasing in frequency.
    pub gain_crossovers: Vec<GainCrossover>,
    /// Every phase crossover, increasing in frequency.
    pub phase_crossovers: Vec<PhaseCrossover>,
    /// The phase crossover with the smallest |GM| in dB (`None`: gain margin infinite).
    pub gain: Option<PhaseCrossover>,
    /// The gain crossover with the smallest |PM| (`None`: no gain crossover).
    pub phase: Option<GainCrossover>,
    /// Smallest delay margin over the gain crossovers (s), when the closed loop is stable.
    pub delay_margin_s: Option<f64>,
    /// `min |1 + L|`, the stability margin, and its frequency.
    pub stability_margin: Peak,
    /// `Ms = max |S| = 1 / min |1 + L|`.
    pub ms: Peak,
    /// `Mt = max |T|`, the resonant peak of the closed loop.
    pub mt: Peak,
    /// Closed-loop bandwidth: first -3 dB crossing of `|T|` from above (Hz).
    pub bandwidth_hz: Option<f64>,
    /// Closed-loop poles (models only).
    pub closed_loop: Option<ClosedLoop>,
    /// Warnings about the grid or the data (a crossing that may lie beyond the grid ...).
    pub warnings: Vec<String>,
}

impl Margins {
    /// The crossings found, every other figure still to be computed.
    pub(crate) fn with_crossovers(
        gain_crossovers: Vec<GainCrossover>,
        phase_crossovers: Vec<PhaseCrossover>,
    ) -> Margins {
        Margins {
            gain_crossovers,
            phase_crossovers,
            gain: None,
            phase: None,
            delay_margin_s: None,
            stability_margin: Peak::new(0.0, 0.0),
            ms: Peak::new(0.0, 0.0),
            mt: Peak::new(0.0, 0.0),
            bandwidth_hz: None,
            closed_loop: None,
            warnings: Vec::new(),
        }
    }
}

fn wrap_deg(x: f64) -> f64 {
    let mut y = x % 360.0;
    if y <= -180.0 {
        y += 360.0;
    } else if y > 180.0 {
        y -= 360.0;
    }
    y
}

pub(crate) fn gain_crossover(omega: f64, l: Complex64) -> GainCrossover {
    let phase_deg = l.arg().to_degrees();
    let pm = wrap_deg(phase_deg + 180.0);
    let pm_pos = pm.rem_euclid(360.0);
    GainCrossover {
        omega_rad_s: omega,
        f_hz: omega / TAU,
        phase_deg,
        phase_margin_deg: pm,
        delay_margin_s: pm_pos.to_radians() / omega,
    }
}

pub(crate) fn phase_crossover(omega: f64, l: Complex64) -> PhaseCrossover {
    let g = 1.0 / l.norm();
    PhaseCrossover {
        omega_rad_s: omega,
        f_hz: omega / TAU,
        gain_margin: g,
        gain_margin_db: 20.0 * g.log10(),
    }
}

pub(crate) fn pick(m: &mut Margins) {
    m.gain = m
        .phase_crossovers
        .iter()
        .copied()
        .min_by(|a, b| a.gain_margin_db.abs().total_cmp(&b.gain_margin_db.abs()));
    m.phase = m.gain_crossovers.iter().copied().min_by(|a, b| {
        a.phase_margin_deg
            .abs()
            .total_cmp(&b.phase_margin_deg.abs())
    });
}

/// Closed-loop poles of `1 / (1 + L)` from a realisation of `L`.
pub fn closed_loop_poles(l: &Zpk) -> Result<ClosedLoop> {
    let ss: Ss = l.to_ss()?;
    let den = 1.0 + ss.d;
    if den.abs() <= 1e-14 {
        return Err(ControlError::BadModel(
            "1 + L vanishes at infinite frequency: the closed loop is ill-posed".into(),
        ));
    }
    let a = &ss.a - (&ss.b * ss.c.transpose()) / den;
    let poles = plant::poly::conjugate_clean(plant::linalg::eigenvalues(&a)?);
    let stable = plant::zpk::is_stable(&poles, l.timebase);
    Ok(ClosedLoop {
        poles: poles.iter().map(|&p| Mode::of(p, l.timebase)).collect(),
        stable,
    })
}

fn check_model(l: &Zpk) -> Result<()> {
    if !l.timebase.is_continuous() {
        return Err(ControlError::BadModel(format!(
            "margins of a {} loop: convert it to continuous time first",
            l.timebase
        )));
    }
    if !l.is_proper() {
        return Err(ControlError::BadModel(format!(
            "the loop is improper ({} zeros, {} poles): margins need a proper loop",
            l.zeros.len(),
            l.poles.len()
        )));
    }
    if l.gain == 0.0 {
        return Err(ControlError::BadModel(
            "the loop transfer function is identically zero".into(),
        ));
    }
    Ok(())
}

/// Margins of a continuous loop model on the default grid.
pub fn margins(l: &Zpk) -> Result<Margins> {
    margins_with(l, &GridOptions::default())
}

/// Margins of a continuous loop model on a grid with the given options.
///
/// When the grid's upper end is automatic (`opts.omega_max` is `None`) and `|L|` is
/// still at or above 1 there, the grid is extended a decade at a time (up to 30) until
/// `|L| < 1`, so that no gain crossover lies beyond it; only a loop whose `|L|` never
/// falls below 1 (a biproper loop with `|L(inf)| >= 1`) or an explicit upper end that
/// cuts a crossing off is warned about.
pub fn margins_with(l: &Zpk, opts: &GridOptions) -> Result<Margins> {
    check_model(l)?;
    let ev = |w: f64| freqgrid::eval_jw(l, w);
    let mut grid = freqgrid::model_grid(l, opts);
    if opts.omega_max.is_none() {
        freqgrid::extend_until_below_one(&mut grid, opts.points_per_decade, &ev);
    }
    let l0 = l.eval(Complex64::new(0.0, 0.0));
    let t0 = if l0.norm().is_finite() {
        (l0 / (1.0 + l0)).norm()
    } else {
        1.0
    };
    let mut m = on_grid(&grid, &ev, t0);
    let cl = closed_loop_poles(l)?;
    if cl.stable {
        m.delay_margin_s = m
            .gain_crossovers
            .iter()
            .map(|g| g.delay_margin_s)
            .min_by(|a, b| a.total_cmp(b));
    }
    m.closed_loop = Some(cl);
    // Ends of the grid.
    let w_hi = grid[grid.len() - 1];
    let l_hi = ev(w_hi);
    if l_hi.norm() >= 1.0 {
        m.warnings.push(format!(
            "|L| = {:.3} is still not below 1 at the highest frequency {:.4e} Hz: \
             a gain crossover may lie beyond the grid{}",
            l_hi.norm(),
            w_hi / TAU,
            if opts.omega_max.is_some() {
                " (raise --f-max)"
            } else {
                ""
            }
        ));
    }
    Ok(m)
}

/// Every crossing, the stability margin, Ms, Mt and the bandwidth (against `|T(0)| =
/// t0`) of the response `ev` on `grid` (rad/s, increasing): sign changes of `ln |L|` and
/// of `Im L / |L|` between neighbours bisected on `ev`, extrema refined by golden
/// section. The closed loop, the delay margin and the warnings are left to the caller.
pub(crate) fn on_grid(grid: &[f64], ev: &dyn Fn(f64) -> Complex64, t0: f64) -> Margins {
    let vals: Vec<Complex64> = grid.iter().map(|&w| ev(w)).collect();
    let lnmag: Vec<f64> = vals.iter().map(|v| v.norm().ln()).collect();
    let gains = sign_changes(grid, &lnmag, |w| ev(w).norm().ln());
    let im: Vec<f64> = vals.iter().map(|v| v.im / v.norm()).collect();
    let reals = sign_changes(grid, &im, |w| {
        let v = ev(w);
        v.im / v.norm()
    });
    let mut m = Margins::with_crossovers(
        gains.iter().map(|&w| gain_crossover(w, ev(w))).collect(),
        reals
            .iter()
            .filter_map(|&w| {
                let v = ev(w);
                (v.re < 0.0 && v.norm().is_finite()).then(|| phase_crossover(w, v))
            })
            .collect(),
    );
    pick(&mut m);
    // min |1 + L| and max |T| on the grid, refined by golden section.
    let one_plus: Vec<f64> = vals.iter().map(|v| (1.0 + v).norm()).collect();
    let t_mag: Vec<f64> = vals.iter().map(|v| (v / (1.0 + v)).norm()).collect();
    let refine = |f: &dyn Fn(f64) -> f64, vals: &[f64]| -> (f64, f64) {
        let i = (0..vals.len())
            .min_by(|&a, &b| vals[a].total_cmp(&vals[b]))
            .unwrap_or(0);
        let a = grid[i.saturating_sub(1)];
        let b = grid[(i + 1).min(grid.len() - 1)];
        let (w, v) = golden_min(f, a, b);
        if v <= vals[i] {
            (w, v)
        } else {
            (grid[i], vals[i])
        }
    };
    let (w_s, v_s) = refine(&|w| (1.0 + ev(w)).norm(), &one_plus);
    m.stability_margin = Peak::new(w_s, v_s);
    m.ms = Peak::new(w_s, 1.0 / v_s);
    let neg_t: Vec<f64> = t_mag.iter().map(|v| -v).collect();
    let (w_t, v_t) = refine(
        &|w| {
            let v = ev(w);
            -(v / (1.0 + v)).norm()
        },
        &neg_t,
    );
    m.mt = Peak::new(w_t, -v_t);
    if t0 > 0.0 && t0.is_finite() {
        let level = t0 * DB3;
        let f = |w: f64| {
            let v = ev(w);
            (v / (1.0 + v)).norm() - level
        };
        m.bandwidth_hz = (1..grid.len())
            .find(|&i| t_mag[i - 1] >= level && t_mag[i] < level)
            .map(|i| bisect(f, grid[i - 1], grid[i]) / TAU);
    }
    m
}

/// Margins of a measured loop frequency response (no closed-loop poles).
///
/// Crossings are interpolated linearly in `ln omega` between neighbouring points (the
/// magnitude in dB, the phase unwrapped between the two points). A step of more than
/// 90 deg in phase between neighbours is reported as a warning: a crossing may be missed
/// there, measure more densely.
pub fn margins_frf(frf: &Frf) -> Result<Margins> {
    let n = frf.f_hz.len();
    if n < 2 {
        return Err(ControlError::BadSignal(format!(
            "a frequency response with {n} points: margins need at least two"
        )));
    }
    if frf.f_hz[0] <= 0.0 {
        return Err(ControlError::BadSignal(
            "the frequency grid must be positive (no 0 Hz point)".into(),
        ));
    }
    let w: Vec<f64> = frf.f_hz.iter().map(|f| f * TAU).collect();
    let h = &frf.h;
    let mut m = Margins::with_crossovers(Vec::new(), Vec::new());
    let lerp_w = |i: usize, t: f64| (w[i - 1].ln() + t * (w[i].ln() - w[i - 1].ln())).exp();
    for i in 1..n {
        let (a, b) = (h[i - 1], h[i]);
        let dphi = (b / a).arg();
        if dphi.abs() > std::f64::consts::FRAC_PI_2 {
            m.warnings.push(format!(
                "the phase turns by {:.0} deg between {:.4e} and {:.4e} Hz: \
                 the grid is too coarse there and crossings may be missed",
                dphi.to_degrees(),
                frf.f_hz[i - 1],
                frf.f_hz[i]
            ));
        }
        let interp = |t: f64| {
            let mag = (a.norm().ln() * (1.0 - t) + b.norm().ln() * t).exp();
            Complex64::from_polar(mag, a.arg() + dphi * t)
        };
        let (ga, gb) = (a.norm().ln(), b.norm().ln());
        if (ga > 0.0) != (gb > 0.0) {
            let t = ga / (ga - gb);
            m.gain_crossovers
                .push(gain_crossover(lerp_w(i, t), interp(t)));
        }
        // Phase reaching +-180: angle of -L crossing 0.
        let pa = (-a).arg();
        let pb = pa + dphi;
        if (pa > 0.0) != (pb > 0.0) && pa.abs() < std::f64::consts::FRAC_PI_2 {
            let t = pa / (pa - pb);
            m.phase_crossovers
                .push(phase_crossover(lerp_w(i, t), interp(t)));
        }
    }
    pick(&mut m);
    let one_plus: Vec<f64> = h.iter().map(|v| (1.0 + v).norm()).collect();
    let i = (0..n)
        .min_by(|&a, &b| one_plus[a].total_cmp(&one_plus[b]))
        .unwrap_or(0);
    m.stability_margin = Peak::new(w[i], one_plus[i]);
    m.ms = Peak::new(w[i], 1.0 / one_plus[i]);
    let t: Vec<f64> = h.iter().map(|v| (v / (1.0 + v)).norm()).collect();
    let j = (0..n).max_by(|&a, &b| t[a].total_cmp(&t[b])).unwrap_or(0);
    m.mt = Peak::new(w[j], t[j]);
    let level = t[0] * DB3;
    m.bandwidth_hz = (1..n)
        .find(|&k| t[k - 1] >= level && t[k] < level)
        .map(|k| {
            let (a, b) = (t[k - 1].ln(), t[k].ln());
            let u = (a - level.ln()) / (a - b);
            lerp_w(k, u) / TAU
        });
    if h[n - 1].norm() > 1.0 {
        m.warnings.push(format!(
            "|L| = {:.3} is still above 1 at the highest measured frequency {:.4e} Hz: \
             a gain crossover may lie beyond the data",
            h[n - 1].norm(),
            frf.f_hz[n - 1]
        ));
    }
    if h[0].norm() < 1.0 && m.gain_crossovers.is_empty() {
        m.warnings.push(format!(
            "|L| = {:.3} < 1 already at the lowest measured frequency {:.4e} Hz",
            h[0].norm(),
            frf.f_hz[0]
        ));
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant::{Tf, Timebase};

    #[test]
    fn python_control_golden_case() {
        // python-control margin_test.py / stability_margins: 1 / (s^3 + 2 s^2 + 3 s + 4):
        // gm 2.0, pm inf, sm 0.4170, wpc 1.7321 rad/s, wsm 1.6620 rad/s.
        let l = Tf::new(vec![1.0], vec![1.0, 2.0, 3.0, 4.0], Timebase::Continuous)
            .unwrap()
            .to_zpk()
            .unwrap();
        let m = margins(&l).unwrap();
        let g = m.gain.unwrap();
        assert!((g.gain_margin - 2.0).abs() < 1e-9, "{g:?}");
        assert!((g.omega_rad_s - 3f64.sqrt()).abs() < 1e-9);
        assert!(m.phase.is_none() && m.gain_crossovers.is_empty());
        assert!((m.stability_margin.value - 0.4170).abs() < 5e-5);
        assert!((m.stability_margin.omega_rad_s - 1.6620).abs() < 5e-4);
        assert!(m.closed_loop.unwrap().stable);
    }

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_deg(180.0), 180.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
        assert!((wrap_deg(-190.0) - 170.0).abs() < 1e-12);
        assert!((wrap_deg(370.0) - 10.0).abs() < 1e-12);
    }

    #[test]
    fn frf_margins_follow_the_model() {
        let l = Tf::new(vec![1.0], vec![1.0, 2.0, 3.0, 4.0], Timebase::Continuous)
            .unwrap()
            .to_zpk()
            .unwrap();
        let f = plant::freq::logspace(1e-3, 10.0, 2000);
        let frf = Frf::from_fn(&f, |w| l.eval(Complex64::new(0.0, w)));
        let m = margins_frf(&frf).unwrap();
        let g = m.gain.unwrap();
        assert!((g.gain_margin - 2.0).abs() < 1e-3, "{g:?}");
        assert!((m.stability_margin.value - 0.4170).abs() < 1e-3);
    }
}
