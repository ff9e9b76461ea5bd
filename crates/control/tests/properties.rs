//! Property tests (seeded): margins and root-locus crossings do not move when the grid
//! is refined, and every reported crossing satisfies its defining equation.

use control::freqgrid::GridOptions;
use control::margins::margins_with;
use control::rootlocus::axis_crossings;
use num_complex::Complex64;
use plant::{Timebase, Zpk};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// A loop with two lightly damped pole pairs, a zero pair between them, a real pole and
/// an integrator or not.
fn arb_loop() -> impl Strategy<Value = Zpk> {
    (
        1e2f64..1e4,
        1.5f64..6.0,
        0.002f64..0.05,
        0.002f64..0.05,
        0.1f64..20.0,
        any::<bool>(),
    )
        .prop_map(|(w1, ratio, z1, z2, k, integ)| {
            let w2 = w1 * ratio;
            let wz = w1 * ratio.sqrt();
            let pair = |w: f64, z: f64| {
                let p = Complex64::new(-z * w, w * (1.0 - z * z).sqrt());
                [p, p.conj()]
            };
            let mut poles: Vec<Complex64> = pair(w1, z1).into_iter().chain(pair(w2, z2)).collect();
            poles.push(Complex64::new(-10.0 * w2, 0.0));
            if integ {
                poles.push(Complex64::new(0.0, 0.0));
            }
            let zeros: Vec<Complex64> = pair(wz, 0.01).into_iter().collect();
            // Unit DC gain scaled by k (times w for the integrator).
            let dc: f64 = poles
                .iter()
                .filter(|p| p.norm() > 0.0)
                .map(|p| p.norm())
                .product::<f64>()
                / zeros.iter().map(|z| z.norm()).product::<f64>();
            Zpk::new(
                zeros,
                poles,
                k * dc * if integ { w1 * 0.01 } else { 1.0 },
                Timebase::Continuous,
            )
            .unwrap()
        })
}

#[test]
fn margins_do_not_move_when_the_grid_is_refined() {
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: 64,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    );
    runner
        .run(&arb_loop(), |l| {
            let a = margins_with(&l, &GridOptions::default()).unwrap();
            let b = margins_with(
                &l,
                &GridOptions {
                    points_per_decade: 1000,
                    ..Default::default()
                },
            )
            .unwrap();
            prop_assert_eq!(a.gain_crossovers.len(), b.gain_crossovers.len());
            prop_assert_eq!(a.phase_crossovers.len(), b.phase_crossovers.len());
            for (x, y) in a.gain_crossovers.iter().zip(&b.gain_crossovers) {
                prop_assert!((x.omega_rad_s / y.omega_rad_s - 1.0).abs() < 1e-10);
                let v = l.eval(Complex64::new(0.0, x.omega_rad_s));
                prop_assert!((v.norm() - 1.0).abs() < 1e-9);
            }
            for (x, y) in a.phase_crossovers.iter().zip(&b.phase_crossovers) {
                prop_assert!((x.omega_rad_s / y.omega_rad_s - 1.0).abs() < 1e-10);
                let v = l.eval(Complex64::new(0.0, x.omega_rad_s));
                prop_assert!(v.re < 0.0 && (v.im / v.norm()).abs() < 1e-9);
            }
            prop_assert!((a.ms.value / b.ms.value - 1.0).abs() < 1e-6);
            Ok(())
        })
        .unwrap();
}

#[test]
fn root_locus_crossings_put_a_pole_on_the_axis() {
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: 32,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[9; 32]),
    );
    runner
        .run(&arb_loop(), |l| {
            for c in axis_crossings(&l).unwrap() {
                prop_assert!(c.residual.unwrap() < 1e-6, "{:?}", c);
            }
            Ok(())
        })
        .unwrap();
}
