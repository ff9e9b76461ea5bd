//! Where a loop is cut, and the closed loop in state space.
//!
//! The thesis loop (Fig 4.9 a, Fig 4.16): `e = r - y_m`, `u = C1 e - C2 y_m`,
//! `y_m = H P u`, with `C1` the part of the PID acting on the error and `C2` the
//! derivative on the measurement (zero for a classic PID).
//!
//! - [`Cut::Error`] breaks the loop at the error signal (the outer loop, thesis Eq 4.11):
//!   `L = C1 H P / (1 + C2 H P)`.
//! - [`Cut::PlantInput`] breaks it at the plant input `u`: `L = (C1 + C2) H P`.
//!
//! The two agree when the derivative acts on the error. They give the same closed-loop
//! poles but different margins: the thesis's PI-D has 48.90 deg cut at the error and
//! 55.5 deg cut at the plant input (docs/golden.md).
//!
//! [`closed_loop_ss`] assembles the whole loop `r -> (e, u)` in state space from the
//! plant's realisation and the controller's parameters, with no duplicated states, for
//! exact integrals ([`crate::lyap`]) and closed-loop poles.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use plant::{Ss, Timebase, Zpk};
use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};
use crate::pid::{DerivativeOn, Pid};

/// Where the loop is broken to compute the open-loop transfer function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cut {
    /// At the error signal (outer loop): `L = C1 H P / (1 + C2 H P)`.
    #[default]
    Error,
    /// At the plant input: `L = (C1 + C2) H P`.
    PlantInput,
}

impl Cut {
    /// A sentence saying where the loop is cut.
    pub fn describe(&self) -> &'static str {
        match self {
            Cut::Error => "loop cut at the error signal: L = C1 H P / (1 + C2 H P)",
            Cut::PlantInput => "loop cut at the plant input: L = (C1 + C2) H P",
        }
    }
}

/// An open loop and where it was cut.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OpenLoop {
    /// The loop transfer function.
    pub l: Zpk,
    /// Where it was cut.
    pub cut: Cut,
}

/// Remove zero/pole pairs that coincide to `rel_tol` (relative to the root's size).
pub fn cancel(z: &Zpk, rel_tol: f64) -> Zpk {
    let mut zeros = z.zeros.clone();
    let mut poles = Vec::with_capacity(z.poles.len());
    for &p in &z.poles {
        let tol = rel_tol * p.norm().max(1e-300);
        match zeros.iter().position(|q| (q - p).norm() <= tol) {
            Some(i) => {
                zeros.swap_remove(i);
            }
            None => poles.push(p),
        }
    }
    Zpk {
        zeros: plant::poly::conjugate_clean(zeros),
        poles: plant::poly::conjugate_clean(poles),
        gain: z.gain,
        timebase: z.timebase,
    }
}

/// Zeros of `1 + Q` as a zero-pole-gain model `(1 + Q)`, from the eigenvalues of the
/// closed-loop state matrix of a realisation of `Q` (no polynomial is formed).
pub fn one_plus(q: &Zpk) -> Result<Zpk> {
    let ss = q.to_ss()?;
    let den = 1.0 + ss.d;
    if den.abs() <= 1e-14 {
        return Err(ControlError::BadModel(
            "1 + Q vanishes at infinite frequency: the feedback interconnection is ill-posed"
                .into(),
        ));
    }
    let a = &ss.a - (&ss.b * ss.c.transpose()) / den;
    let zeros = plant::linalg::eigenvalues(&a)?;
    Ok(Zpk {
        zeros: plant::poly::conjugate_clean(zeros),
        poles: q.poles.clone(),
        gain: den,
        timebase: q.timebase,
    })
}

/// The open loop of plant `P` (V -> um), sensor gain `H` and controller `pid`, cut at `cut`.
pub fn open_loop(plant: &Zpk, sensor_gain: f64, pid: &Pid, cut: Cut) -> Result<OpenLoop> {
    pid.validate()?;
    if !plant.timebase.is_continuous() {
        return Err(ControlError::BadModel(format!(
            "loop analysis needs a continuous plant, got a {} one",
            plant.timebase
        )));
    }
    let ph = plant.scaled(sensor_gain);
    let on_meas = pid.derivative_on == DerivativeOn::Measurement && pid.kd != 0.0;
    let l = match (cut, on_meas) {
        (Cut::PlantInput, _) | (Cut::Error, false) => pid.to_zpk().series(&ph)?,
        (Cut::Error, true) => {
            let q = pid.measurement_path().series(&ph)?;
            if !q.is_proper() {
                return Err(ControlError::BadModel(
                    "the derivative on the measurement times the plant is improper: \
                     give the derivative a filter (tf_s > 0)"
                        .into(),
                ));
            }
            let inner = one_plus(&q)?;
            let inv = Zpk {
                zeros: inner.poles.clone(),
                poles: inner.zeros.clone(),
                gain: 1.0 / inner.gain,
                timebase: Timebase::Continuous,
            };
            cancel(&pid.error_path().series(&ph)?.series(&inv)?, 1e-9)
        }
    };
    if !l.is_proper() {
        return Err(ControlError::BadModel(format!(
            "the loop transfer function is improper ({} zeros, {} poles): \
             filter the derivative (tf_s > 0)",
            l.zeros.len(),
            l.poles.len()
        )));
    }
    Ok(OpenLoop { l, cut })
}

/// The closed loop `r -> (e, u)` in state space: `x' = A x + B r`, `e = C_e x + D_e r`,
/// `u = C_u x + D_u r`. States: the plant's, then the integrator, then the derivative
/// filter (when `tf_s > 0`).
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopSs {
    /// State matrix.
    pub a: DMatrix<f64>,
    /// Input (reference) matrix.
    pub b: DVector<f64>,
    /// Error output row.
    pub c_e: DVector<f64>,
    /// Error feedthrough.
    pub d_e: f64,
    /// Control output row.
    pub c_u: DVector<f64>,
    /// Control feedthrough.
    pub d_u: f64,
}

impl ClosedLoopSs {
    /// Closed-loop poles.
    pub fn poles(&self) -> Result<Vec<Complex64>> {
        Ok(plant::poly::conjugate_clean(plant::linalg::eigenvalues(
            &self.a,
        )?))
    }

    /// Whether all closed-loop poles are in the open left half plane.
    pub fn is_stable(&self) -> Result<bool> {
        Ok(self.poles()?.iter().all(|p| p.re < 0.0))
    }
}

/// Assemble the closed loop of a continuous plant `P` (V -> um), sensor gain `H` and `pid`.
///
/// An unfiltered derivative on the measurement needs a strictly proper plant (the
/// derivative of `y_m` is then `H C (A x + B u)`, solved for `u`); an unfiltered
/// derivative on the error of a step is an impulse and is refused.
pub fn closed_loop_ss(p: &Ss, sensor_gain: f64, pid: &Pid) -> Result<ClosedLoopSs> {
    pid.validate()?;
    if !p.timebase.is_continuous() {
        return Err(ControlError::BadModel(format!(
            "the closed loop needs a continuous plant, got a {} one",
            p.timebase
        )));
    }
    let np = p.order();
    let has_i = pid.ki != 0.0;
    let has_filter = pid.kd != 0.0 && pid.tf_s > 0.0;
    let unfiltered = pid.kd != 0.0 && pid.tf_s == 0.0;
    if unfiltered && pid.derivative_on == DerivativeOn::Error {
        return Err(ControlError::BadModel(
            "an unfiltered derivative on the error turns a step into an impulse: \
             give it a filter (tf_s > 0) or put it on the measurement"
                .into(),
        ));
    }
    if unfiltered && p.d != 0.0 {
        return Err(ControlError::BadModel(
            "an unfiltered derivative needs a strictly proper plant".into(),
        ));
    }
    let ii = np;
    let id = np + usize::from(has_i);
    let n = id + usize::from(has_filter);
    let h = sensor_gain;
    // y_m = h (Cp x_p + Dp u). Write u = gx . x + gr r + gu u.
    let mut cy = DVector::<f64>::zeros(n); // y_m without the u term
    cy.rows_mut(0, np).copy_from(&(&p.c * h));
    let dy = h * p.d;
    let mut gx = -&cy * pid.kp;
    let mut gr = pid.kp;
    let mut gu = -pid.kp * dy;
    if has_i {
        gx[ii] += pid.ki;
    }
    if has_filter {
        let k = pid.kd / pid.tf_s;
        gx[id] -= k;
        match pid.derivative_on {
            DerivativeOn::Error => {
                gx -= &cy * k;
                gr += k;
                gu -= k * dy;
            }
            DerivativeOn::Measurement => {
                gx -= &cy * k;
                gu -= k * dy;
            }
        }
    }
    if unfiltered {
        // -Kd y_m' = -Kd h Cp (Ap x_p + Bp u).
        let cpa = p.a.transpose() * &p.c * (h * pid.kd);
        for i in 0..np {
            gx[i] -= cpa[i];
        }
        gu -= pid.kd * h * p.c.dot(&p.b);
    }
    let den = 1.0 - gu;
    if den.abs() <= 1e-12 {
        return Err(ControlError::BadModel(
            "algebraic loop: the controller and plant feedthrough make the loop ill-posed".into(),
        ));
    }
    let c_u = gx / den;
    let d_u = gr / den;
    // e = r - y_m = r - cy.x - dy u.
    let c_e = -&cy - &c_u * dy;
    let d_e = 1.0 - dy * d_u;
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut b = DVector::<f64>::zeros(n);
    a.view_mut((0, 0), (np, np)).copy_from(&p.a);
    for i in 0..np {
        for j in 0..n {
            a[(i, j)] += p.b[i] * c_u[j];
        }
        b[i] = p.b[i] * d_u;
    }
    if has_i {
        for j in 0..n {
            a[(ii, j)] = c_e[j];
        }
        b[ii] = d_e;
    }
    if has_filter {
        let tf = pid.tf_s;
        // x_d' = (sigma - x_d) / Tf.
        let (cs, ds) = match pid.derivative_on {
            DerivativeOn::Error => (c_e.clone(), d_e),
            DerivativeOn::Measurement => (-(&cy + &c_u * dy), -dy * d_u),
        };
        for j in 0..n {
            a[(id, j)] = cs[j] / tf;
        }
        a[(id, id)] -= 1.0 / tf;
        b[id] = ds / tf;
    }
    Ok(ClosedLoopSs {
        a,
        b,
        c_e,
        d_e,
        c_u,
        d_u,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant::Tf;

    fn tf(num: &[f64], den: &[f64]) -> Zpk {
        Tf::new(num.to_vec(), den.to_vec(), Timebase::Continuous)
            .unwrap()
            .to_zpk()
            .unwrap()
    }

    #[test]
    fn cuts_agree_without_measurement_derivative() {
        let p = tf(&[2.0], &[1.0, 3.0, 2.0]);
        let c = Pid::pi(1.5, 0.7);
        let a = open_loop(&p, -1.0, &c, Cut::Error).unwrap();
        let b = open_loop(&p, -1.0, &c, Cut::PlantInput).unwrap();
        let s = Complex64::new(0.0, 1.3);
        assert!((a.l.eval(s) - b.l.eval(s)).norm() < 1e-12);
    }

    #[test]
    fn outer_cut_matches_the_formula() {
        let p = tf(&[2.0], &[1.0, 3.0, 2.0]);
        let c = Pid {
            kp: 1.5,
            ki: 0.7,
            kd: 0.2,
            tf_s: 0.05,
            derivative_on: DerivativeOn::Measurement,
            ..Pid::pi(0.0, 0.0)
        };
        let l = open_loop(&p, 1.0, &c, Cut::Error).unwrap().l;
        for w in [0.1, 1.0, 10.0] {
            let s = Complex64::new(0.0, w);
            let (pv, c1, c2) = (p.eval(s), 1.5 + 0.7 / s, 0.2 * s / (0.05 * s + 1.0));
            let want = c1 * pv / (1.0 + c2 * pv);
            assert!((l.eval(s) - want).norm() < 1e-10 * want.norm());
        }
    }

    #[test]
    fn closed_loop_ss_matches_the_transfer_functions() {
        let p = tf(&[2.0], &[1.0, 3.0, 2.0]);
        let pss = p.to_ss().unwrap();
        for on in [DerivativeOn::Error, DerivativeOn::Measurement] {
            for tf_s in [0.05, 0.0] {
                if on == DerivativeOn::Error && tf_s == 0.0 {
                    continue;
                }
                let c = Pid {
                    kp: 1.5,
                    ki: 0.7,
                    kd: 0.2,
                    tf_s,
                    derivative_on: on,
                    ..Pid::pi(0.0, 0.0)
                };
                let cl = closed_loop_ss(&pss, -1.0, &c).unwrap();
                let e_ss = Ss::new(
                    cl.a.clone(),
                    cl.b.clone(),
                    cl.c_e.clone(),
                    cl.d_e,
                    Timebase::Continuous,
                )
                .unwrap();
                let s = Complex64::new(0.0, 2.1);
                let ph = -p.eval(s);
                let c1 = c.error_path().eval(s);
                let ctot = c.to_zpk().eval(s);
                let t = c1 * ph / (1.0 + ctot * ph);
                let want = 1.0 - t;
                assert!((e_ss.eval(s) - want).norm() < 1e-10, "{on:?} {tf_s}");
            }
        }
    }
}
