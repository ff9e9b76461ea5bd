//! The thesis actuator at its real magnitudes.
//!
//! Golden values: the thesis (Eq 3.12, Eq 3.15, Table 4.2, the -26.2 dB DC gain of 4.3.1)
//! and docs/golden.md 2, whose "reproduced" column was computed independently with
//! python-control 0.10.2, scipy 1.17 and Octave 7.3 on the thesis's coefficients.

use num_complex::Complex64;
use plant::discretize::{self, InfiniteZeros, Method};
use plant::{Tf, Timebase, Zpk, poly};

const TS: f64 = 20e-6;
// Thesis Eq 3.12 (q^-1 polynomials, nk = 1).
const B: [f64; 5] = [0.0, -0.0199, 0.03581, -0.02098, 0.0006357];
const F: [f64; 5] = [1.0, -2.895, 3.862, -2.845, 0.9694];
// Thesis Eq 3.15.
const NUM_3_15: [f64; 4] = [-307.4, -5.294e7, -1.867e11, -3.105e16];
const DEN_3_15: [f64; 5] = [1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17];

fn bj() -> Tf {
    Tf::from_q_inverse(&B, &F, TS).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn near(roots: &[Complex64], want: Complex64) -> Complex64 {
    *roots
        .iter()
        .min_by(|a, b| (*a - want).norm().partial_cmp(&(*b - want).norm()).unwrap())
        .unwrap()
}

#[test]
fn matched_d2c_of_eq_3_12_reproduces_eq_3_15() {
    let gc = discretize::d2c_matched(&bj().to_zpk().unwrap())
        .unwrap()
        .to_tf();
    let gc = gc.normalized();
    assert_eq!(gc.num.len(), 4, "three finite zeros survive: {:?}", gc.num);
    assert_eq!(gc.den.len(), 5);
    // Independent reproduction (docs/golden.md 2): numerator -307.4, -5.294e7,
    // -1.868e11, -3.108e16; denominator 1, 1554, 2.953e9, 1.536e12, 6.407e17.
    let num_rep = [-307.4, -5.294e7, -1.868e11, -3.108e16];
    let den_rep = [1.0, 1554.0, 2.953e9, 1.536e12, 6.407e17];
    for (a, b) in gc.num.iter().zip(num_rep) {
        assert!(rel(*a, b) < 1e-3, "numerator {a} vs reproduced {b}");
    }
    for (a, b) in gc.den.iter().zip(den_rep) {
        assert!(rel(*a, b) < 1e-3, "denominator {a} vs reproduced {b}");
    }
    // Against the printed Eq 3.15: the numerator within 0.2 %; the denominator's s^1
    // term is 3.3 % off because F is printed to 4 digits (docs/golden.md), the rest within 0.6 %.
    for (a, b) in gc.num.iter().zip(NUM_3_15) {
        assert!(rel(*a, b) < 2e-3, "numerator {a} vs Eq 3.15 {b}");
    }
    for (k, (a, b)) in gc.den.iter().zip(DEN_3_15).enumerate() {
        let tol = if k == 3 { 0.035 } else { 6e-3 };
        assert!(
            rel(*a, b) < tol,
            "denominator s^{} {a} vs Eq 3.15 {b}",
            4 - k
        );
    }
}

#[test]
fn table_4_2_poles_and_zeros() {
    // From the printed Eq 3.15 (Table 4.2): -226 +- 15300i (2435 Hz, 0.015),
    // -550 +- 52100i (8292 Hz, 0.011), zeros -60 +- 24230i (3856 Hz) and -172070.
    let g = Tf::new(NUM_3_15.to_vec(), DEN_3_15.to_vec(), Timebase::Continuous).unwrap();
    let z = g.to_zpk().unwrap();
    let p1 = near(&z.poles, Complex64::new(-226.0, 15300.0));
    let p2 = near(&z.poles, Complex64::new(-550.0, 52100.0));
    // docs/golden.md reproduced: -226.1 +- 15307i; -549.9 +- 52133i; zeros -59.4 +- 24226i; -172100.
    assert!((p1 - Complex64::new(-226.1, 15307.0)).norm() < 1.0, "{p1}");
    assert!((p2 - Complex64::new(-549.9, 52133.0)).norm() < 1.0, "{p2}");
    let z1 = near(&z.zeros, Complex64::new(-60.0, 24230.0));
    let z2 = near(&z.zeros, Complex64::new(-172070.0, 0.0));
    assert!((z1 - Complex64::new(-59.4, 24226.0)).norm() < 1.0, "{z1}");
    assert!(rel(z2.re, -172100.0) < 1e-3, "{z2}");
    let modes = z.pole_modes();
    let m1 = modes.iter().find(|m| (m.s - p1).norm() < 1e-9).unwrap();
    let m2 = modes.iter().find(|m| (m.s - p2).norm() < 1e-9).unwrap();
    assert!(
        (m1.f_hz - 2435.0).abs() < 2.0 && (m1.damping - 0.015).abs() < 5e-4,
        "{m1:?}"
    );
    assert!(
        (m2.f_hz - 8292.0).abs() < 6.0 && (m2.damping - 0.011).abs() < 5e-4,
        "{m2:?}"
    );
    // From the printed F instead (docs/golden.md): -235.7 +- 15356i, -541.3 +- 52117i.
    let gc = discretize::d2c_matched(&bj().to_zpk().unwrap()).unwrap();
    let q1 = near(&gc.poles, Complex64::new(-235.7, 15356.0));
    let q2 = near(&gc.poles, Complex64::new(-541.3, 52117.0));
    assert!((q1 - Complex64::new(-235.7, 15356.0)).norm() < 1.0, "{q1}");
    assert!((q2 - Complex64::new(-541.3, 52117.0)).norm() < 1.0, "{q2}");
}

#[test]
fn dc_gain_is_minus_26_2_db() {
    // Thesis 4.3.1: -26.2 dB; docs/golden.md: -26.24 dB (Eq 3.15), -26.28 dB (BJ).
    let g315 = Tf::new(NUM_3_15.to_vec(), DEN_3_15.to_vec(), Timebase::Continuous).unwrap();
    let db = |g: f64| 20.0 * g.abs().log10();
    assert!((db(g315.dcgain().unwrap()) - (-26.24)).abs() < 0.005);
    assert!((db(bj().dcgain().unwrap()) - (-26.28)).abs() < 0.005);
    let gc = discretize::d2c_matched(&bj().to_zpk().unwrap()).unwrap();
    assert!((db(gc.dcgain().unwrap()) - (-26.28)).abs() < 0.005);
    assert!(
        g315.dcgain().unwrap() < 0.0,
        "positive volts give negative displacement"
    );
    // The state-space form agrees.
    assert!(
        rel(
            g315.to_ss().unwrap().dcgain().unwrap(),
            g315.dcgain().unwrap()
        ) < 1e-12
    );
}

#[test]
fn zoh_d2c_puts_the_anti_resonance_in_the_rhp_and_tustin_adds_a_zero() {
    // docs/golden.md: ZOH d2c puts the 3856 Hz zero pair in the RHP; Tustin adds a zero at +2/Ts.
    let ss = bj().to_ss().unwrap();
    let zoh = discretize::d2c(&ss, Method::Zoh).unwrap().to_zpk().unwrap();
    let pair = near(&zoh.zeros, Complex64::new(0.0, 24230.0));
    assert!(pair.re > 0.0, "ZOH zero pair {pair}");
    let tus = discretize::d2c(&ss, Method::Tustin { prewarp_hz: None })
        .unwrap()
        .to_zpk()
        .unwrap();
    let z2t = near(&tus.zeros, Complex64::new(2.0 / TS, 0.0));
    assert!(rel(z2t.re, 2.0 / TS) < 1e-6, "Tustin zero {z2t}");
    // Both share the poles of the matched conversion (ZOH: exactly ln z / Ts).
    let m = discretize::d2c_matched(&bj().to_zpk().unwrap()).unwrap();
    for p in &m.poles {
        assert!((near(&zoh.poles, *p) - p).norm() < 1e-6 * p.norm());
    }
}

#[test]
fn complete_plant_eq_5_3_and_table_5_1() {
    // L = A G H, A = Eq 5.2, G = Eq 3.15, H = -1 (thesis 5.2.1).
    let a = Tf::new(
        vec![1.374e9],
        vec![1.0, 51900.0, 1.374e9],
        Timebase::Continuous,
    )
    .unwrap();
    let g = Tf::new(NUM_3_15.to_vec(), DEN_3_15.to_vec(), Timebase::Continuous).unwrap();
    let l = a
        .to_zpk()
        .unwrap()
        .series(&g.to_zpk().unwrap())
        .unwrap()
        .scaled(-1.0);
    assert_eq!(l.poles.len(), 6);
    // Table 5.1: amplifier pair -25900 +- 26500i at 5900 Hz, damping 0.7.
    let pa = near(&l.poles, Complex64::new(-25950.0, 26475.0));
    let m = plant::Mode::of(pa, Timebase::Continuous);
    assert!(
        (m.f_hz - 5900.0).abs() < 5.0 && (m.damping - 0.7).abs() < 1e-3,
        "{m:?}"
    );
    // Eq 5.3 leading coefficients: 4.2e11 s^3 ... + 4.3e25 over s^6 + 5.3e4 s^5 ...
    let tf = l.to_tf();
    assert!(rel(tf.num[0], 4.2e11) < 0.01, "{:?}", tf.num);
    assert!(rel(tf.num[3], 4.3e25) < 0.01);
    assert!(rel(tf.den[1], 5.3e4) < 0.01);
    // Its state-space form has the same response over 10 Hz..100 kHz.
    let ss = l.to_ss().unwrap();
    let w: Vec<f64> = plant::freq::logspace(10.0, 1e5, 400)
        .iter()
        .map(|f| 2.0 * std::f64::consts::PI * f)
        .collect();
    for (x, y) in ss.freqresp(&w).iter().zip(l.freqresp(&w)) {
        assert!((x - y).norm() < 1e-9 * y.norm(), "{x} vs {y}");
    }
}

#[test]
fn c2d_zoh_then_matched_poles_agree() {
    let g = Tf::new(NUM_3_15.to_vec(), DEN_3_15.to_vec(), Timebase::Continuous).unwrap();
    let z = g.to_zpk().unwrap();
    let d = discretize::c2d(&z.to_ss().unwrap(), TS, Method::Zoh).unwrap();
    let dm = discretize::c2d_matched(&z, TS, InfiniteZeros::MinusOneKeepDelay).unwrap();
    let dp = d.poles().unwrap();
    for p in &dm.poles {
        assert!((near(&dp, *p) - p).norm() < 1e-12);
    }
    assert!(rel(d.dcgain().unwrap(), g.dcgain().unwrap()) < 1e-9);
    assert!(rel(dm.dcgain().unwrap(), g.dcgain().unwrap()) < 1e-12);
    let back = discretize::d2c(&d, Method::Zoh).unwrap();
    let w: Vec<f64> = plant::freq::logspace(10.0, 2e4, 100)
        .iter()
        .map(|f| 2.0 * std::f64::consts::PI * f)
        .collect();
    for (x, y) in back.freqresp(&w).iter().zip(z.freqresp(&w)) {
        assert!((x - y).norm() < 1e-7 * y.norm(), "{x} vs {y}");
    }
    let _ = poly::degree(&g.num);
    let _ = Zpk::gain(1.0, Timebase::Continuous);
}

#[test]
fn an_extra_input_delay_is_split_off_before_the_matched_map() {
    // Eq 3.12 with two more samples of delay: z^-2 G(z). The matched map cannot take
    // poles at z = 0; split off they are the delay, and the rest maps to Eq 3.15's
    // model exactly as without them.
    let mut b = vec![0.0, 0.0];
    b.extend_from_slice(&B);
    let delayed = Tf::from_q_inverse(&b, &F, TS).unwrap().to_zpk().unwrap();
    assert!(discretize::d2c_matched(&delayed).is_err());
    let (c, d) = discretize::d2c_matched_delay(&delayed).unwrap();
    assert_eq!(d, 2);
    let plain = discretize::d2c_matched(&bj().to_zpk().unwrap()).unwrap();
    for w in [10.0, 1e3, 1.5e4, 5e4] {
        let (x, y) = (c.freqresp(&[w])[0], plain.freqresp(&[w])[0]);
        assert!((x - y).norm() <= 1e-9 * y.norm(), "{w} rad/s: {x} vs {y}");
    }
    // The delay's (2,2) Pade approximant: unit magnitude, phase -w T within a degree
    // up to w T = 1.7, two at w T = 2.
    let t = 2.0 * TS;
    let p = Zpk::pade_delay(t).unwrap();
    for (wt, deg) in [(0.1, 1.0), (0.5, 1.0), (1.0, 1.0), (1.7, 1.0), (2.0, 2.0)] {
        let h = p.freqresp(&[wt / t])[0];
        assert!((h.norm() - 1.0).abs() < 1e-12);
        assert!(
            (h.arg() + wt).abs().to_degrees() < deg,
            "w T {wt}: {}",
            h.arg()
        );
    }
}
