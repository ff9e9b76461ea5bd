//! Seeded property tests of the model vocabulary (proptest): conversions keep the
//! frequency response, and c2d followed by d2c returns the system, for random stable
//! systems at magnitudes like the thesis's (poles from 10 to 1e5 rad/s, light damping).

use num_complex::Complex64;
use plant::discretize::{self, InfiniteZeros, Method};
use plant::{Ss, Timebase, Zpk};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn runner() -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases: 200,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    )
}

/// Random continuous zpk: `pairs` lightly damped pole pairs, `reals` real poles, and up
/// to `n - 1` zeros (some complex), gain spanning many decades.
fn zpk_strategy() -> impl Strategy<Value = Zpk> {
    (
        prop::collection::vec((1.0f64..5.0, 0.005f64..0.9), 1..=3),
        prop::collection::vec(1.0f64..5.0, 0..=2),
        prop::collection::vec((1.0f64..5.0, 0.001f64..0.9, prop::bool::ANY), 0..=2),
        -3.0f64..20.0,
        prop::bool::ANY,
    )
        // Distinct poles (0.05 decade apart): repeated poles in a cascade form a Jordan
        // block whose eigenvalues are only sqrt(eps)-accurate in any method.
        .prop_filter("distinct poles", |(pairs, reals, _, _, _)| {
            let mut lw: Vec<f64> = pairs
                .iter()
                .map(|p| p.0)
                .chain(reals.iter().copied())
                .collect();
            lw.sort_by(|a, b| a.partial_cmp(b).unwrap());
            lw.windows(2).all(|w| w[1] - w[0] > 0.05)
        })
        .prop_map(|(pairs, reals, zpairs, log_gain, neg)| {
            let mut poles = Vec::new();
            for (lw, z) in &pairs {
                let w = 10f64.powf(*lw);
                let p = Complex64::new(-z * w, w * (1.0 - z * z).sqrt());
                poles.push(p);
                poles.push(p.conj());
            }
            for lw in &reals {
                poles.push(Complex64::new(-(10f64.powf(*lw)), 0.0));
            }
            let mut zeros = Vec::new();
            for (lw, z, rhp) in &zpairs {
                if zeros.len() + 2 < poles.len() {
                    // Damping 0.001..0.9, or -0.5..-0.001 for a right-half-plane pair.
                    let z = if *rhp { -z.min(0.5) } else { *z };
                    let w = 10f64.powf(*lw);
                    let q = Complex64::new(-z * w, w * (1.0 - z * z).abs().sqrt());
                    zeros.push(q);
                    zeros.push(q.conj());
                }
            }
            let g = 10f64.powf(log_gain) * if neg { -1.0 } else { 1.0 };
            Zpk::new(zeros, poles, g, Timebase::Continuous).unwrap()
        })
}

fn grid(z: &Zpk) -> Vec<f64> {
    // Frequencies around every pole and zero, plus decades between.
    let mut w: Vec<f64> = (0..=40)
        .map(|k| 10f64.powf(0.5 + 5.0 * k as f64 / 40.0))
        .collect();
    for r in &z.poles {
        for f in [0.97, 1.0, 1.03] {
            w.push(r.norm() * f);
        }
    }
    // Beside the zeros, not on them: relative error at a zero of the response means nothing.
    for r in &z.zeros {
        for f in [0.97, 1.03] {
            w.push(r.norm() * f);
        }
    }
    w
}

/// Relative agreement, measured against |y| but not below 1e-6 of the largest |y| on the
/// grid (near a lightly damped zero the response itself nearly vanishes).
fn close(a: &[Complex64], b: &[Complex64], tol: f64) -> Result<(), TestCaseError> {
    let peak = b.iter().map(|y| y.norm()).fold(0.0, f64::max);
    for (x, y) in a.iter().zip(b) {
        let scale = y.norm().max(1e-6 * peak).max(1e-300);
        prop_assert!((x - y).norm() <= tol * scale, "{x} vs {y}");
    }
    Ok(())
}

#[test]
fn zpk_to_ss_to_tf_keeps_the_frequency_response() {
    runner()
        .run(&zpk_strategy(), |z| {
            let w = grid(&z);
            let want = z.freqresp(&w);
            let ss = Ss::from_zpk(&z).unwrap();
            close(&ss.freqresp(&w), &want, 1e-9)?;
            let back = ss.to_zpk().unwrap();
            close(&back.freqresp(&w), &want, 1e-6)?;
            let tf = z.to_tf();
            let z2 = tf.to_zpk().unwrap();
            close(&z2.freqresp(&w), &want, 1e-6)?;
            let ss2 = tf.to_ss().unwrap();
            close(&ss2.freqresp(&w), &want, 1e-6)?;
            Ok(())
        })
        .unwrap();
}

#[test]
fn c2d_then_d2c_returns_the_system() {
    runner()
        .run(&(zpk_strategy(), 4.5f64..6.0), |(z, log_rate)| {
            let ts = 10f64.powf(-log_rate);
            // Keep poles below Nyquist so that ZOH and matched are invertible.
            prop_assume!(z.poles.iter().all(|p| p.im.abs() * ts < 2.5));
            let w: Vec<f64> = grid(&z).into_iter().filter(|w| w * ts < 2.5).collect();
            let want = z.freqresp(&w);
            let ss = Ss::from_zpk(&z).unwrap();
            for m in [
                Method::Zoh,
                Method::Tustin { prewarp_hz: None },
                Method::Tustin {
                    prewarp_hz: Some(0.05 / ts),
                },
            ] {
                let d = discretize::c2d(&ss, ts, m).unwrap();
                let c = discretize::d2c(&d, m).unwrap();
                close(&c.freqresp(&w), &want, 1e-5)?;
            }
            let dm = discretize::c2d_matched(&z, ts, InfiniteZeros::Drop).unwrap();
            let cm = discretize::d2c_matched(&dm).unwrap();
            close(&cm.freqresp(&w), &want, 1e-8)?;
            Ok(())
        })
        .unwrap();
}

#[test]
fn refuses_what_has_no_answer() {
    let ts = 1e-3;
    // A pole on the negative real axis has no continuous equivalent.
    let d = Zpk::new(
        vec![],
        vec![Complex64::new(-0.5, 0.0)],
        1.0,
        Timebase::discrete(ts).unwrap(),
    )
    .unwrap();
    assert!(discretize::d2c_matched(&d).is_err());
    assert!(discretize::d2c(&d.to_ss().unwrap(), Method::Zoh).is_err());
    // c2d of a discrete system, d2c of a continuous one.
    let c = Zpk::new(
        vec![],
        vec![Complex64::new(-1.0, 0.0)],
        1.0,
        Timebase::Continuous,
    )
    .unwrap();
    assert!(discretize::c2d(&d.to_ss().unwrap(), ts, Method::Zoh).is_err());
    assert!(discretize::d2c(&c.to_ss().unwrap(), Method::Zoh).is_err());
    assert!(discretize::c2d(&c.to_ss().unwrap(), -1.0, Method::Zoh).is_err());
    // Improper models have no state-space form.
    let imp = Zpk::new(
        vec![Complex64::new(-1.0, 0.0); 2],
        vec![Complex64::new(-2.0, 0.0)],
        1.0,
        Timebase::Continuous,
    )
    .unwrap();
    assert!(imp.to_ss().is_err());
}
