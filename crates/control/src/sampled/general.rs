//! The sampled loop under a general controller ([`crate::controller`]): the z-domain
//! figures of [`super::margins`] for the two-degree-of-freedom law `u = Cr r - Cy y`,
//! and the closed-loop bandwidth.
//!
//! With the ZOH plant `H P_d` of [`super::margins::zoh_plant`] (no feedthrough), cut at
//! the plant input `L = Cy H P_d`; cut at the error (`r = e + y`, so
//! `u = Cr e - (Cy - Cr) y`) `L = Cr H P_d / (1 + (Cy - Cr) H P_d)`, as the PID's
//! `C1 H P_d / (1 + C2 H P_d)`. Both realisations hold the plant's and the law's states
//! once. The closed loop `r -> y` is `T_ry = H P_d Cr / (1 + H P_d Cy)`; its bandwidth
//! is the lowest frequency where `|T_ry|` falls below `|T_ry(1)| / sqrt 2` (-3 dB of the
//! DC gain, as python-control's `bandwidth`).

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use plant::Ss;

use super::margins::{
    SampledClosedLoop, SampledMargins, closed_loop_of, closed_poles, figures, zoh_plant,
};
use crate::controller::{Controller, StateSpace2};
use crate::error::{ControlError, Result};
use crate::freqgrid::{self, GridOptions, bisect};
use crate::loops::Cut;

/// The realisation the loop steps.
pub(super) fn realise(c: &Controller, ts_s: f64) -> Result<StateSpace2> {
    c.realise(ts_s)
}

/// The sampled loop of a continuous plant under a general law.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneralLoop {
    /// `H P_d(z)`.
    pub hp: Ss,
    /// The law.
    pub law: StateSpace2,
}

impl GeneralLoop {
    /// The loop of `p` (V -> um, continuous), sensor gain `H` and the law `law`.
    pub fn new(p: &Ss, sensor_gain: f64, law: &StateSpace2) -> Result<GeneralLoop> {
        if !p.timebase.is_continuous() {
            return Err(ControlError::BadModel(format!(
                "the sampled loop needs a continuous plant, got a {} one",
                p.timebase
            )));
        }
        Ok(GeneralLoop {
            hp: zoh_plant(p, sensor_gain, law.ts_s)?,
            law: law.clone(),
        })
    }

    /// `L(z)` cut at `cut`.
    pub fn eval(&self, z: Complex64, cut: Cut) -> Complex64 {
        let hp = self.hp.eval(z);
        let (cr, cy) = self.law.eval(z);
        match cut {
            Cut::PlantInput => cy * hp,
            Cut::Error => cr * hp / (1.0 + (cy - cr) * hp),
        }
    }

    /// `T_ry(z) = H P_d Cr / (1 + H P_d Cy)`.
    pub fn t_ry(&self, z: Complex64) -> Complex64 {
        let hp = self.hp.eval(z);
        let (cr, cy) = self.law.eval(z);
        hp * cr / (1.0 + hp * cy)
    }

    /// The closed-loop poles and the verdict.
    pub fn closed_loop(&self) -> Result<SampledClosedLoop> {
        let lu = self.l_ss(Cut::PlantInput)?;
        Ok(closed_loop_of(&closed_poles(&lu, 1.0)?, self.law.ts_s))
    }

    /// A realisation of `L` cut at `cut` (plant states first, then the law's).
    pub fn l_ss(&self, cut: Cut) -> Result<Ss> {
        let (p, k) = (&self.hp, &self.law);
        let (np, nc) = (p.order(), k.order());
        let n = np + nc;
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut b = DVector::<f64>::zeros(n);
        let mut c = DVector::<f64>::zeros(n);
        a.view_mut((np, np), (nc, nc)).copy_from(&k.a);
        match cut {
            Cut::PlantInput => {
                // w -> plant -> y; output Cy y = -(c x_c + d_y y).
                a.view_mut((0, 0), (np, np)).copy_from(&p.a);
                a.view_mut((np, 0), (nc, np))
                    .copy_from(&(&k.b_y * p.c.transpose()));
                b.rows_mut(0, np).copy_from(&p.b);
                c.rows_mut(0, np).copy_from(&(&p.c * -k.d_y));
                c.rows_mut(np, nc).copy_from(&(-&k.c));
            }
            Cut::Error => {
                // e -> u = c x_c + d_r e + (d_r + d_y) y, x_c+ = A x_c + b_r e + (b_r + b_y) y.
                let by = &k.b_r + &k.b_y;
                a.view_mut((0, 0), (np, np))
                    .copy_from(&(&p.a + &p.b * p.c.transpose() * (k.d_r + k.d_y)));
                a.view_mut((0, np), (np, nc))
                    .copy_from(&(&p.b * k.c.transpose()));
                a.view_mut((np, 0), (nc, np))
                    .copy_from(&(&by * p.c.transpose()));
                b.rows_mut(0, np).copy_from(&(&p.b * k.d_r));
                b.rows_mut(np, nc).copy_from(&k.b_r);
                c.rows_mut(0, np).copy_from(&p.c);
            }
        }
        Ok(Ss::new(a, b, c, 0.0, p.timebase)?)
    }
}

/// The grid of the sampled loop (rad/s, in `(0, pi / Ts)`): the plant's mode-resolving
/// grid, the law's (its poles and zeros mapped by `ln(z) / Ts`), a linear grid of 2000
/// points and a logarithmic one of 1200 from `1e-6` of Nyquist.
fn grid(p: &Ss, law: &StateSpace2, opts: &GridOptions) -> Vec<f64> {
    let ts = law.ts_s;
    let wn = std::f64::consts::PI / ts;
    let top = wn * (1.0 - 1e-9);
    let o = GridOptions {
        omega_max: Some(top),
        ..*opts
    };
    let mut g: Vec<f64> = p
        .to_zpk()
        .map(|z| freqgrid::model_grid(&z, &o))
        .unwrap_or_default();
    let to_s = |v: Vec<Complex64>| -> Vec<Complex64> {
        v.into_iter()
            .filter(|z| z.norm() > 1e-12)
            .map(|z| z.ln() / ts)
            .filter(|s| s.re.is_finite() && s.im.is_finite())
            .collect()
    };
    for sys in [law.cr_ss(), law.cy_ss()].into_iter().flatten() {
        if let Ok(z) = sys.to_zpk() {
            let eq = plant::Zpk {
                zeros: plant::poly::conjugate_clean(to_s(z.zeros)),
                poles: plant::poly::conjugate_clean(to_s(z.poles)),
                gain: 1.0,
                timebase: plant::Timebase::Continuous,
            };
            g.extend(freqgrid::model_grid(&eq, &o));
        }
    }
    g.extend((1..=2000).map(|i| top * i as f64 / 2000.0));
    g.extend(plant::freq::logspace(wn * 1e-6, top, 1200));
    g.retain(|w| *w > 0.0 && *w <= top);
    g.sort_by(|a, b| a.total_cmp(b));
    g.dedup_by(|a, b| (*a - *b).abs() <= 1e-13 * b.abs());
    g
}

/// The z-domain figures of the sampled loop of `p`, `H` and the law `law` (its period
/// the loop's), cut at `cut`: the same [`SampledMargins`] as a PID's.
pub fn sampled_margins_general(
    p: &Ss,
    sensor_gain: f64,
    law: &StateSpace2,
    cut: Cut,
    opts: &GridOptions,
) -> Result<SampledMargins> {
    let gl = GeneralLoop::new(p, sensor_gain, law)?;
    let g = grid(p, law, opts);
    let l_ss = gl.l_ss(cut)?;
    let lu = gl.l_ss(Cut::PlantInput)?;
    figures(law.ts_s, &gl.hp, &|z| gl.eval(z, cut), &l_ss, &lu, &g)
}

/// The closed-loop bandwidth of the sampled loop (Hz): the lowest frequency where
/// `|T_ry(e^{j w Ts})|` falls below `1 / sqrt 2` of its DC value, found on the grid of
/// [`sampled_margins_general`] and refined by bisection; `None` when it stays above up
/// to Nyquist (or the DC gain is zero).
pub fn bandwidth_hz(p: &Ss, sensor_gain: f64, law: &StateSpace2) -> Result<Option<f64>> {
    let gl = GeneralLoop::new(p, sensor_gain, law)?;
    let ts = law.ts_s;
    let g = grid(p, law, &GridOptions::default());
    let at = |w: f64| gl.t_ry(Complex64::from_polar(1.0, w * ts)).norm();
    // DC: at z = 1 the law may have a pole (an integrator); take the limit from the
    // lowest grid point when T(1) is not finite.
    let t1 = gl.t_ry(Complex64::new(1.0, 0.0)).norm();
    let dc = if t1.is_finite() { t1 } else { at(g[0] * 1e-3) };
    if !(dc > 0.0 && dc.is_finite()) {
        return Ok(None);
    }
    let level = dc / std::f64::consts::SQRT_2;
    let mut prev = 0.0;
    for &w in &g {
        if at(w) < level {
            let lo = if prev > 0.0 { prev } else { w * 1e-3 };
            let wb = bisect(|x| at(x) - level, lo, w);
            return Ok(Some(wb / std::f64::consts::TAU));
        }
        prev = w;
    }
    Ok(None)
}

#[cfg(test)]
mod tests;
