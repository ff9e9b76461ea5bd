//! The one discrete law of the PID family: what the sampled-data loop runs at its
//! controller period and what a controller file's `[discrete]` table records.
//!
//! At period `Ts`, with the error `e_k = r_k - y_k` and the derivative's signal `s_k`
//! (`e_k` for the derivative on the error, `-y_k` on the measurement, thesis Fig 4.16):
//!
//! ```text
//! u_k      = Kp e_k + x_k + d_k
//! x_{k+1}  = x_k + Ki Ts e_k                              (forward Euler: Ki Ts z^-1 / (1 - z^-1))
//! d_k      = Tf / (Tf + Ts) d_{k-1} + Kd / (Tf + Ts) (s_k - s_{k-1})
//!                                                         (backward Euler: Kd (1 - z^-1) / ((Tf + Ts) - Tf z^-1))
//! ```
//!
//! with anti-windup acting on `x` only. On the measurement the first sample sets
//! `s_{-1} = s_0` (no kick from the initial position); on the error `s_{-1} = 0`.
//! Without saturation the law is linear: `u = C1(z) e - C2(z) y`, the coefficients
//! [`DiscretePid::coefficients`] returns (and a property test checks equal to the loop's
//! arithmetic).

use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};
use crate::pid::{AntiWindup, DerivativeOn, Pid};

/// A PID-family controller discretised at `ts_s`: the constants of the law, computed
/// once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscretePid {
    /// The continuous controller.
    pub pid: Pid,
    /// The controller period (s).
    pub ts_s: f64,
    /// `Ki Ts`.
    ki_ts: f64,
    /// `Tf / (Tf + Ts)`.
    da: f64,
    /// `Kd / (Tf + Ts)`.
    db: f64,
    on_meas: bool,
}

/// The state of the law: integrator, filtered derivative and the derivative's previous
/// input.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PidState {
    /// Integrator `x_k` (V).
    pub xi: f64,
    /// Filtered derivative `d_k` (V).
    pub d: f64,
    /// The derivative's previous input `s_{k-1}`.
    pub sig_prev: f64,
}

/// A transfer function in powers of `z^-1`: numerator and denominator, `den[0] = 1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZPoly {
    /// Coefficients of `z^0, z^-1, ...`.
    pub num: Vec<f64>,
    /// Coefficients of `z^0, z^-1, ...` (`den[0] = 1`).
    pub den: Vec<f64>,
}

/// The law as difference equations, without saturation: `u = C1(z) e - C2(z) y`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coefficients {
    /// The error path `C1(z)`.
    pub error: ZPoly,
    /// The derivative on the measurement `C2(z)`, subtracted from `u` (`None` unless
    /// the derivative acts on the measurement with `Kd != 0`).
    pub measurement: Option<ZPoly>,
}

impl DiscretePid {
    /// Discretise `pid` at the period `ts_s` (checked: finite gains, positive period).
    pub fn new(pid: &Pid, ts_s: f64) -> Result<DiscretePid> {
        pid.validate()?;
        if !(ts_s > 0.0 && ts_s.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: "ts_s",
                reason: format!("controller period {ts_s} s must be positive"),
            });
        }
        let denom = pid.tf_s + ts_s;
        Ok(DiscretePid {
            pid: *pid,
            ts_s,
            ki_ts: pid.ki * ts_s,
            da: pid.tf_s / denom,
            db: pid.kd / denom,
            on_meas: pid.derivative_on == DerivativeOn::Measurement,
        })
    }

    /// One controller sample: the command `u_k` before saturation and the command
    /// saturated to `[lo, hi]`, from the error `e` and the measurement `y`; the state
    /// advances to `k + 1` with the anti-windup judged against the limits. `first` marks
    /// sample 0.
    #[inline(always)]
    pub fn step(
        &self,
        st: &mut PidState,
        first: bool,
        e: f64,
        y: f64,
        lo: f64,
        hi: f64,
    ) -> (f64, f64) {
        let c = &self.pid;
        if c.kd != 0.0 {
            let sig = if self.on_meas { -y } else { e };
            if first && self.on_meas {
                st.sig_prev = sig;
            }
            st.d = self.da * st.d + self.db * (sig - st.sig_prev);
            st.sig_prev = sig;
        }
        let u = c.kp * e + st.xi + st.d;
        let usat = crate::sampled::clamp(u, lo, hi);
        match c.anti_windup {
            AntiWindup::None => st.xi += self.ki_ts * e,
            AntiWindup::Clamping => {
                let push = c.ki * e;
                if !((u > hi && push > 0.0) || (u < lo && push < 0.0)) {
                    st.xi += self.ki_ts * e;
                }
            }
            AntiWindup::BackCalculation { tt_s } => {
                st.xi += self.ts_s * (c.ki * e + (usat - u) / tt_s);
            }
        }
        (u, usat)
    }

    /// The law's difference equations, normalised to `den[0] = 1`.
    pub fn coefficients(&self) -> Coefficients {
        let (c, ts) = (&self.pid, self.ts_s);
        let diff = [1.0, -1.0];
        let dden = [c.tf_s + ts, -c.tf_s];
        let d_num = mul(&[c.kd], &diff);
        let (mut num, mut den) = if c.ki != 0.0 {
            (add(&mul(&[c.kp], &diff), &[0.0, self.ki_ts]), diff.to_vec())
        } else {
            (vec![c.kp], vec![1.0])
        };
        if c.kd != 0.0 && !self.on_meas {
            num = add(&mul(&num, &dden), &mul(&d_num, &den));
            den = mul(&den, &dden);
        }
        Coefficients {
            error: ZPoly::normalised(num, den),
            measurement: (c.kd != 0.0 && self.on_meas)
                .then(|| ZPoly::normalised(d_num, dden.to_vec())),
        }
    }
}

impl ZPoly {
    fn normalised(num: Vec<f64>, den: Vec<f64>) -> ZPoly {
        let a = den[0];
        ZPoly {
            num: num.iter().map(|x| x / a).collect(),
            den: den.iter().map(|x| x / a).collect(),
        }
    }

    /// Run the difference equation `den(z^-1) y = num(z^-1) x` on `x` from rest.
    pub fn filter(&self, x: &[f64]) -> Vec<f64> {
        let mut y = Vec::with_capacity(x.len());
        for k in 0..x.len() {
            let mut acc = 0.0;
            for (i, b) in self.num.iter().enumerate() {
                if let Some(j) = k.checked_sub(i) {
                    acc += b * x[j];
                }
            }
            for (i, a) in self.den.iter().enumerate().skip(1) {
                if let Some(j) = k.checked_sub(i) {
                    acc -= a * y[j];
                }
            }
            y.push(acc / self.den[0]);
        }
        y
    }
}

fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut o = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            o[i + j] += x * y;
        }
    }
    o
}

fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut o = vec![0.0; a.len().max(b.len())];
    for (i, x) in a.iter().enumerate() {
        o[i] += x;
    }
    for (i, x) in b.iter().enumerate() {
        o[i] += x;
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

    #[test]
    fn discrete_pi_coefficients() {
        // Kp + Ki Ts z^-1 / (1 - z^-1) = (Kp + (Ki Ts - Kp) z^-1) / (1 - z^-1).
        let c = DiscretePid::new(&Pid::pi(0.864, 2894.0), 2e-5)
            .unwrap()
            .coefficients();
        assert_eq!(c.error.den, vec![1.0, -1.0]);
        assert_eq!(c.error.num, vec![0.864, 2894.0 * 2e-5 - 0.864]);
        assert!(c.measurement.is_none());
    }

    /// Run the law without limits and the recorded difference equations on the same
    /// inputs and compare them sample by sample.
    fn law_equals_coefficients(pid: Pid, ts: f64, e: &[f64], y: &[f64]) -> f64 {
        let law = DiscretePid::new(&pid, ts).unwrap();
        let mut st = PidState::default();
        let (lo, hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let u: Vec<f64> = (0..e.len())
            .map(|k| law.step(&mut st, k == 0, e[k], y[k], lo, hi).0)
            .collect();
        let c = law.coefficients();
        let mut want = c.error.filter(e);
        if let Some(m) = &c.measurement {
            // The law starts the derivative's memory at y_0: feed y - y_0 (the derivative
            // of a constant is zero, so the difference equation sees the same increments).
            let dy: Vec<f64> = y.iter().map(|v| v - y[0]).collect();
            for (w, v) in want.iter_mut().zip(m.filter(&dy)) {
                *w -= v;
            }
        }
        let scale = u.iter().chain(&want).fold(1.0f64, |a, v| a.max(v.abs()));
        u.iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs() / scale)
            .fold(0.0, f64::max)
    }

    #[test]
    fn recorded_coefficients_are_the_loop_arithmetic() {
        let mut runner = TestRunner::new_with_rng(
            Config {
                cases: 256,
                ..Config::default()
            },
            TestRng::from_seed(RngAlgorithm::ChaCha, &[7u8; 32]),
        );
        let gains = (
            -5.0f64..5.0,
            -5e3f64..5e3,
            prop_oneof![Just(0.0), -1e-3f64..1e-3],
            prop_oneof![Just(0.0), 1e-6f64..1e-3],
            any::<bool>(),
            prop_oneof![Just(2e-5), 1e-6f64..1e-3],
        );
        let inputs = (
            proptest::collection::vec(-1.0f64..1.0, 200),
            proptest::collection::vec(-1.0f64..1.0, 200),
        );
        runner
            .run(
                &(gains, inputs),
                |((kp, ki, kd, tf, on_meas, ts), (e, y))| {
                    let pid = Pid {
                        kp,
                        ki,
                        kd,
                        tf_s: tf,
                        derivative_on: if on_meas {
                            DerivativeOn::Measurement
                        } else {
                            DerivativeOn::Error
                        },
                        anti_windup: AntiWindup::None,
                    };
                    let err = law_equals_coefficients(pid, ts, &e, &y);
                    prop_assert!(err <= 1e-12, "{pid:?} at {ts} s: relative error {err:e}");
                    Ok(())
                },
            )
            .unwrap();
    }

    #[test]
    fn anti_windup_only_touches_the_integrator() {
        // Saturated from the first sample with a positive error: clamping stops the
        // integrator, no protection keeps integrating.
        let ts = 1e-3;
        for (aw, want_xi) in [(AntiWindup::Clamping, 0.0), (AntiWindup::None, 2.0 * ts)] {
            let law = DiscretePid::new(
                &Pid {
                    anti_windup: aw,
                    ..Pid::pi(10.0, 1.0)
                },
                ts,
            )
            .unwrap();
            let mut st = PidState::default();
            for k in 0..2 {
                law.step(&mut st, k == 0, 1.0, 0.0, -1.0, 1.0);
            }
            assert_eq!(st.xi, want_xi, "{aw:?}");
        }
    }
}
