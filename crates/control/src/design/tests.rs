use num_complex::Complex64;
use plant::{Tf, Timebase, Zpk};

use super::evaluate::FastLaw;
use super::responses::from_model;
use super::structures::{Scales, controller, start};
use super::*;

fn tf(num: &[f64], den: &[f64]) -> Zpk {
    Tf::new(num.to_vec(), den.to_vec(), Timebase::Continuous)
        .unwrap()
        .to_zpk()
        .unwrap()
}

/// Thesis Eq 3.15 and Eq 5.2.
fn thesis() -> (Zpk, Zpk) {
    (
        tf(
            &[-307.4, -5.294e7, -1.867e11, -3.105e16],
            &[1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17],
        ),
        tf(&[1.374e9], &[1.0, 51900.0, 1.374e9]),
    )
}

fn scales() -> Scales {
    Scales {
        g0: 0.048744,
        s0: 1.0,
        modes: vec![ModeTarget {
            f_hz: 2436.4,
            damping: 0.0148,
        }],
    }
}

#[test]
fn fast_law_matches_the_realisation() {
    let sc = scales();
    for m in [Method::NotchPi, Method::IrcPi, Method::PpfPi] {
        let x = start(m, &sc);
        let c = controller(m, &sc, &x);
        let fast = FastLaw::new(&c, 20e-6).unwrap();
        let d = c.discretize(20e-6).unwrap();
        for f in [3.0, 400.0, 2436.0, 9000.0, 24000.0] {
            let z = Complex64::from_polar(1.0, 2.0 * std::f64::consts::PI * f * 20e-6);
            let (a, b) = fast.eval(z);
            let (p, q) = d.ss.eval(z);
            assert!(
                (a - p).norm() <= 1e-9 * p.norm().max(1e-3),
                "{m:?} {f} Cr {a} {p}"
            );
            assert!(
                (b - q).norm() <= 1e-9 * q.norm().max(1e-3),
                "{m:?} {f} Cy {b} {q}"
            );
        }
    }
}

#[test]
fn notch_pi_beats_the_hand_search_on_the_thesis_rig() {
    let (g, a) = thesis();
    let ts = 20e-6;
    let mk = |alpha: f64, b: Bounds, dense: bool| {
        from_model(&g, Some(&a), -1.0, ts, alpha, b, dense).unwrap()
    };
    let coarse = vec![
        mk(1.0, Bounds::NOMINAL, false),
        mk(0.85, Bounds::PERTURBED, false),
        mk(1.15, Bounds::PERTURBED, false),
    ];
    let dense = vec![
        mk(1.0, Bounds::NOMINAL, true),
        mk(0.85, Bounds::PERTURBED, true),
        mk(1.15, Bounds::PERTURBED, true),
    ];
    let r = design(
        Method::NotchPi,
        &scales(),
        &coarse,
        &dense,
        &DesignOptions::default(),
    )
    .unwrap();
    assert_eq!(r.status, DesignStatus::Met, "{r:#?}");
    let bw = r.figures[0].bandwidth_hz.unwrap();
    // The hand search of issue 13 reaches 1.06 kHz.
    assert!(bw > 1100.0, "{bw} {r:#?}");
}

/// The optimiser's one-pass objective agrees with the reported figures and their
/// shortfall on every structure's start and on every response.
#[test]
fn objective_matches_the_figures() {
    let (g, a) = thesis();
    let sc = scales();
    for (alpha, b) in [
        (1.0, Bounds::NOMINAL),
        (0.85, Bounds::PERTURBED),
        (1.15, Bounds::PERTURBED),
    ] {
        let r = from_model(&g, Some(&a), -1.0, 20e-6, alpha, b, false).unwrap();
        for m in [Method::NotchPi, Method::IrcPi, Method::PpfPi] {
            for gain in [0.5, 1.0, 3.0] {
                let mut x = start(m, &sc);
                x[0] += f64::ln(gain);
                let law = FastLaw::new(&controller(m, &sc, &x), 20e-6).unwrap();
                let fg = evaluate::figures_of(&r, &law, None);
                let (bw, short) = evaluate::objective_of(&r, &law);
                let want = evaluate::shortfall(&fg, &r.bounds);
                match (bw, fg.bandwidth_hz) {
                    (Some(p), Some(q)) => assert!((p - q).abs() <= 1e-9 * q, "{m:?} {p} {q}"),
                    (p, q) => assert_eq!(p, q, "{m:?}"),
                }
                assert!(
                    (short - want).abs() <= 1e-9 * want.max(1e-6),
                    "{m:?} {alpha} {gain}: {short} {want}"
                );
            }
        }
    }
}

#[test]
fn spectral_radius_matches_the_general_eigenvalues() {
    use nalgebra::DMatrix;
    // Seeded matrices of the optimiser's sizes, scaled over decades as a closed loop's
    // states are, and the thesis closed loops of the three starts.
    let mut g = plant::signal::Rng::new(7);
    for n in 1..=18 {
        for _ in 0..20 {
            let s: Vec<f64> = (0..n)
                .map(|_| 10f64.powf(3.0 * g.uniform() - 1.5))
                .collect();
            let a = DMatrix::from_fn(n, n, |i, j| g.normal() * s[i] / s[j]);
            let exact = plant::linalg::eigenvalues(&a)
                .unwrap()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max);
            let fast = super::spectral::spectral_radius(&a).unwrap();
            assert!(
                (fast - exact).abs() <= 1e-9 * exact.max(1.0),
                "{n}: {fast} {exact}"
            );
            let ev = super::spectral::eigenvalues_hqr(&a).unwrap();
            assert_eq!(ev.len(), n);
        }
    }
    // The optimiser's test (Schur-Cohn away from the circle): the same answer as the
    // eigenvalues, at radii on both sides of the threshold, down to 1e-8 from it.
    let rho = 1.0 - 1e-9;
    for n in 1..=18 {
        for _ in 0..10 {
            let a = DMatrix::from_fn(n, n, |_, _| g.normal());
            let r0 = super::spectral::spectral_radius(&a).unwrap();
            for target in [
                0.3,
                0.99,
                1.0 - 1e-6,
                rho - 1e-8,
                rho + 1e-8,
                1.0 + 1e-6,
                1.2,
            ] {
                let b = &a * (target / r0);
                let exact = plant::linalg::eigenvalues(&b)
                    .unwrap()
                    .iter()
                    .map(|z| z.norm())
                    .fold(0.0, f64::max);
                assert_eq!(
                    super::spectral::inside(&b, rho).unwrap(),
                    exact < rho,
                    "{n}: radius {exact}"
                );
            }
        }
    }
    let (act, amp) = thesis();
    let sc = scales();
    let r = from_model(&act, Some(&amp), -1.0, 20e-6, 1.0, Bounds::NOMINAL, false).unwrap();
    for m in [Method::NotchPi, Method::IrcPi, Method::PpfPi] {
        let c = controller(m, &sc, &start(m, &sc));
        let d = c.realise(20e-6).unwrap();
        let hp = r.model.as_ref().unwrap();
        let exact = super::evaluate::closed_loop_max_abs(hp, &d).unwrap();
        let fast = super::evaluate::closed_loop_radius(hp, &d).unwrap();
        assert!((fast - exact).abs() <= 1e-12, "{m:?}: {fast} {exact}");
        for (rho, want) in [(exact * (1.0 - 1e-7), false), (exact * (1.0 + 1e-7), true)] {
            let k = super::evaluate::closed_loop_inside(hp, &d, rho).unwrap();
            assert_eq!(k, want, "{m:?}: radius {exact}, rho {rho}");
        }
    }
}

#[test]
fn the_batch_law_is_the_pointwise_law_bit_for_bit() {
    let mut sc = scales();
    sc.modes.push(ModeTarget {
        f_hz: 8297.7,
        damping: 0.0105,
    });
    let z: Vec<Complex64> = (1..300)
        .map(|k| Complex64::from_polar(1.0, std::f64::consts::PI * k as f64 / 300.0))
        .collect();
    let mut pts = super::batch::Points::new(&z);
    for n in [1, 2] {
        let s = Scales {
            modes: sc.modes[..n].to_vec(),
            ..sc.clone()
        };
        for m in [Method::NotchPi, Method::IrcPi, Method::PpfPi] {
            let x: Vec<f64> = start(m, &s).iter().map(|v| v + 0.1).collect();
            let law = FastLaw::new(&controller(m, &s, &x), 20e-6).unwrap();
            let mut out = vec![Default::default(); z.len()];
            pts.eval(&law, &mut out);
            for (o, z) in out.iter().zip(&z) {
                assert_eq!(*o, law.eval(*z), "{m:?} {n} at {z}");
            }
        }
    }
}
