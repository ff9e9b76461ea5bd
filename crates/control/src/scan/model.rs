//! The loop as the feedforward sees it: the sampled plant `H P_d(z)` and the controller
//! `C(z)`, and the process sensitivity from the feedforward voltage to the position.
//!
//! The controller acts on the measurement `y` as the sampled loop runs it,
//! `u = C1 (r - y) - C2 y + u_ff`, so with `y = H P_d u`
//!
//! ```text
//! y = H P_d (C1 r + u_ff) / (1 + (C1 + C2) H P_d),   T_ff = H P_d / (1 + (C1 + C2) H P_d)
//! ```
//!
//! `T_ff` is the map that learning inverts; with an integrating controller it is zero
//! at z = 1 (the integrator removes what a constant feedforward would add).

use num_complex::Complex64;
use plant::{Ss, Zpk};

use crate::discrete::{DiscretePid, ZPoly};
use crate::error::Result;
use crate::pid::Pid;
use crate::sampled::margins::{eval_zpoly, zoh_plant};

/// The sampled loop's pieces that feedforward design needs.
#[derive(Debug, Clone)]
pub struct LoopModel {
    /// Controller period (s).
    pub ts_s: f64,
    /// `H P_d(z)`: the ZOH plant in the sensor frame, volts in, um out.
    pub hp: Ss,
    c1: ZPoly,
    c2: Option<ZPoly>,
}

impl LoopModel {
    /// The loop of the continuous plant `p` (V -> um, actuator frame), sensor gain `h`
    /// and controller `pid` at period `ts_s`.
    pub fn new(p: &Ss, h: f64, pid: &Pid, ts_s: f64) -> Result<LoopModel> {
        let law = DiscretePid::new(pid, ts_s)?.coefficients();
        Ok(LoopModel {
            ts_s,
            hp: zoh_plant(p, h, ts_s)?,
            c1: law.error,
            c2: law.measurement,
        })
    }

    /// The point `e^{j 2 pi f Ts}` of the unit circle.
    pub fn z_of(&self, f_hz: f64) -> Complex64 {
        Complex64::from_polar(1.0, 2.0 * std::f64::consts::PI * f_hz * self.ts_s)
    }

    /// `H P_d` at frequency `f_hz`.
    pub fn hp_at(&self, f_hz: f64) -> Complex64 {
        self.hp.eval(self.z_of(f_hz))
    }

    /// The controller on the measurement, `C1 + C2`, at frequency `f_hz` (infinite at
    /// DC for an integrating controller).
    pub fn c_at(&self, f_hz: f64) -> Complex64 {
        let z = self.z_of(f_hz);
        eval_zpoly(&self.c1, z)
            + self
                .c2
                .as_ref()
                .map_or(Complex64::new(0.0, 0.0), |c| eval_zpoly(c, z))
    }

    /// The controller on the error alone, `C1`, at frequency `f_hz`.
    pub fn c_error_at(&self, f_hz: f64) -> Complex64 {
        eval_zpoly(&self.c1, self.z_of(f_hz))
    }

    /// The process sensitivity `T_ff` for a given `H P` and `C` at one frequency.
    pub fn t_ff(hp: Complex64, c: Complex64) -> Complex64 {
        if !c.is_finite() {
            return Complex64::new(0.0, 0.0);
        }
        hp / (1.0 + c * hp)
    }

    /// `H P_d` as zeros, poles and gain (for the inverse).
    pub fn hp_zpk(&self) -> Result<Zpk> {
        Ok(self.hp.to_zpk()?)
    }
}

/// The continuous plant `p` with its gain scaled by `k` (a plant off by -20 %: 0.8).
pub fn scaled_plant(p: &Ss, k: f64) -> Ss {
    let mut q = p.clone();
    q.c *= k;
    q.d *= k;
    q
}
