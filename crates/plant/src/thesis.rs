//! The thesis's published models, exactly as printed, for tests, benchmarks and
//! cross-checks. (The binary's defaults are the TOML files in `data/`; a test in the cli
//! checks that they load to these same models.)
//!
//! Source: *Dynamic modeling and position control of a piezoelectric flextensional
//! actuator*, Eqs 3.12, 3.15 and 5.2 (input volts, output micrometres).

use crate::{Tf, Timebase, Zpk};

/// Sampling period of the identification, 20 us.
pub const TS_S: f64 = 20e-6;

/// Sensor coordinate reversal H (thesis 2.6.1, 4.3.2).
pub const SENSOR_GAIN: f64 = -1.0;

/// Eq 3.12, `B(q) = b1 q^-1 + ... + b4 q^-4` (one sample of delay): b1..b4.
pub const BJ_B: [f64; 4] = [-0.0199, 0.03581, -0.02098, 0.0006357];
/// Eq 3.12, `F(q) = 1 + f1 q^-1 + ... + f4 q^-4`: f1..f4.
pub const BJ_F: [f64; 4] = [-2.895, 3.862, -2.845, 0.9694];
/// Eq 3.12, `C(q) = 1 + c1 q^-1`: c1.
pub const BJ_C: [f64; 1] = [0.5793];
/// Eq 3.12, `D(q) = 1 + d1 q^-1`: d1.
pub const BJ_D: [f64; 1] = [-0.4078];

/// Eq 3.12, B(q)/F(q) of the Box-Jenkins model, in q^-1 with one sample of delay.
pub fn bj_eq_3_12() -> Tf {
    let b = [&[0.0][..], &BJ_B[..]].concat();
    let f = [&[1.0][..], &BJ_F[..]].concat();
    Tf::from_q_inverse(&b, &f, TS_S).expect("the printed coefficients are valid")
}

/// Eq 3.15, the continuous actuator model as printed.
pub fn actuator_eq_3_15() -> Tf {
    Tf::new(
        vec![-307.4, -5.294e7, -1.867e11, -3.105e16],
        vec![1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17],
        Timebase::Continuous,
    )
    .expect("the printed coefficients are valid")
}

/// Eq 5.2, the amplifier loaded by the actuator (unity DC gain).
pub fn amplifier_eq_5_2() -> Tf {
    Tf::new(
        vec![1.374e9],
        vec![1.0, 51900.0, 1.374e9],
        Timebase::Continuous,
    )
    .expect("the printed coefficients are valid")
}

/// A(s) G(s) of Eq 5.3 without the sensor gain: volts in, actuator-frame micrometres out.
pub fn plant_eq_5_3() -> Zpk {
    let a = amplifier_eq_5_2().to_zpk().expect("roots of a quadratic");
    let g = actuator_eq_3_15().to_zpk().expect("roots of a quartic");
    a.series(&g).expect("both continuous")
}
