use num_complex::Complex64;

use super::*;
use crate::discrete::{DiscretePid, PidState};
use crate::pid::{AntiWindup, DerivativeOn};

const TS: f64 = 20e-6;

fn signals(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = plant::signal::Rng::new(11);
    let r = (0..n).map(|_| rng.normal()).collect();
    // From rest: y_0 = 0 (the PID law starts a derivative on the measurement at y_0).
    let y = (0..n)
        .map(|k| if k == 0 { 0.0 } else { rng.normal() })
        .collect();
    (r, y)
}

fn rel_max(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().chain(b).fold(1e-300f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / scale)
        .fold(0.0, f64::max)
}

fn pids() -> Vec<Pid> {
    vec![
        Pid::pi(0.864, 2894.0),
        Pid {
            kd: 1.2e-4,
            tf_s: 3e-5,
            ..Pid::pi(0.5, 1500.0)
        },
        Pid {
            kd: 1.2e-4,
            tf_s: 3e-5,
            derivative_on: DerivativeOn::Measurement,
            ..Pid::pi(0.5, 1500.0)
        },
        Pid::pi(2.0, 0.0),
    ]
    .into_iter()
    .map(|p| Pid {
        anti_windup: AntiWindup::None,
        ..p
    })
    .collect()
}

/// The PID as a general controller: its realisation and its sections give the law of
/// DiscretePid::step sample by sample (no limits), to rounding.
#[test]
fn pid_as_general_is_the_pid_law() {
    let (r, y) = signals(3000);
    for pid in pids() {
        let law = DiscretePid::new(&pid, TS).unwrap();
        let mut st = PidState::default();
        let inf = f64::INFINITY;
        let want: Vec<f64> = (0..r.len())
            .map(|k| law.step(&mut st, k == 0, r[k] - y[k], y[k], -inf, inf).0)
            .collect();
        let d = Controller::from_pid(&pid).discretize(TS).unwrap();
        let mut ls = d.ss.rest();
        let got: Vec<f64> = (0..r.len())
            .map(|k| d.ss.step(&mut ls, r[k], y[k]))
            .collect();
        let err = rel_max(&want, &got);
        assert!(err < 1e-12, "{pid:?}: state space {err:e}");
        let err = rel_max(&want, &d.filter_sections(&r, &y));
        assert!(err < 1e-11, "{pid:?}: sections {err:e}");
    }
}

#[test]
fn pid_sections_are_c1_and_c1_plus_c2() {
    for pid in pids() {
        let c = DiscretePid::new(&pid, TS).unwrap().coefficients();
        let d = Controller::from_pid(&pid).discretize(TS).unwrap();
        for w in [10.0, 1e3, 3e4, 1.5e5] {
            let z = Complex64::from_polar(1.0, w * TS);
            let c1 = crate::sampled::margins::eval_zpoly(&c.error, z);
            let c2 = c
                .measurement
                .as_ref()
                .map_or(Complex64::new(0.0, 0.0), |m| {
                    crate::sampled::margins::eval_zpoly(m, z)
                });
            let (cr, cy) = (d.cr.eval(z), d.cy.eval(z));
            // The sections hold the zeros as computed from the realisation (Newton-polished
            // transmission zeros): a few 1e-12 of the response near DC.
            assert!((cr - c1).norm() <= 1e-11 * c1.norm(), "{pid:?} Cr at {w}");
            assert!(
                (cy - c1 - c2).norm() <= 1e-11 * (c1 + c2).norm(),
                "{pid:?} Cy at {w}"
            );
            let (sr, sy) = d.ss.eval(z);
            assert!((sr - c1).norm() <= 1e-12 * c1.norm());
            assert!((sy - c1 - c2).norm() <= 1e-12 * (c1 + c2).norm());
        }
    }
}

#[test]
fn notch_depth_lands_on_its_frequency() {
    // Tustin prewarped at f: |N(e^{j 2 pi f Ts})| = zeta_zero / zeta_pole exactly.
    let f = 2440.0;
    let c = Controller::series(vec![Part::new(
        "notch",
        PartKind::Notch {
            f_hz: f,
            zeta_zero: 0.015,
            zeta_pole: 1.0,
        },
    )]);
    let d = c.discretize(TS).unwrap();
    let at = |f: f64| {
        d.cr.eval(Complex64::from_polar(1.0, std::f64::consts::TAU * f * TS))
    };
    assert!((at(f).norm() - 0.015).abs() < 1e-12);
    assert!((at(1e-3).norm() - 1.0).abs() < 1e-9);
    assert_eq!(d.cr.sections.len(), 1);
    assert!(d.cr.unstable_sections().is_empty());
}

fn at(w: f64) -> Complex64 {
    Complex64::from_polar(1.0, w * TS)
}

/// The parts' own discretisations, composed by hand, against the realisation.
fn part_response(p: &Part, z: Complex64) -> Complex64 {
    let c = Controller::series(vec![p.clone()]).discretize(TS).unwrap();
    c.cr.eval(z)
}

#[test]
fn ppf_parallel_positive_loop_is_v_plus_k() {
    let pi = Part::new("PI", PartKind::Pid(Pid::pi(0.3, 900.0)));
    let ppf = Part::new(
        "PPF mode 1",
        PartKind::SecondOrder {
            f_hz: 2400.0,
            zeta: 0.3,
            gain: 0.8,
        },
    );
    let c = Controller {
        reference: vec![],
        tracking: vec![pi.clone()],
        inner: Some(InnerLoop {
            name: "PPF".into(),
            parts: vec![ppf.clone()],
            feedthrough: 0.0,
            feedback: Feedback::Positive,
            placement: Placement::Parallel,
        }),
    };
    let d = c.discretize(TS).unwrap();
    for w in [30.0, 5e3, 1.5e4, 1e5] {
        let z = at(w);
        let (v, k) = (part_response(&pi, z), part_response(&ppf, z));
        // u = V (r - y) + K y.
        assert!((d.cr.eval(z) - v).norm() < 1e-9 * v.norm());
        assert!(
            (d.cy.eval(z) - (v - k)).norm() < 1e-9 * (v - k).norm(),
            "{w}: {} {} {:?}",
            d.cy.eval(z),
            v - k,
            d.cy
        );
        let (sr, sy) = d.ss.eval(z);
        assert!((sr - v).norm() < 1e-9 * v.norm());
        // (the parts' responses come through their own sections: 1e-10 near DC)
        assert!(
            (sy - (v - k)).norm() < 1e-9 * (v - k).norm(),
            "{w}: {sy} {}",
            v - k
        );
    }
    // The PPF's states are not seen from r: Cr keeps the PI's single pole.
    assert_eq!(d.cr.poles().len(), 1);
}

#[test]
fn irc_series_loop_with_feedthrough() {
    // u = K (v - y~), y~ = y + Df u, K = k / s (ZOH), v = Ki/s (r - y):
    // u = K/(1 + K Df) (v - y).
    let (k, df) = (2.0e4, -0.05);
    let kpart = Part::new("IRC integrator", PartKind::Integrator { k });
    let track = Part::new("tracking integrator", PartKind::Integrator { k: 3000.0 });
    let c = Controller {
        reference: vec![],
        tracking: vec![track.clone()],
        inner: Some(InnerLoop {
            name: "IRC".into(),
            parts: vec![kpart.clone()],
            feedthrough: df,
            feedback: Feedback::Negative,
            placement: Placement::Series,
        }),
    };
    let d = c.discretize(TS).unwrap();
    for w in [30.0, 5e3, 1.5e4, 1e5] {
        let z = at(w);
        let kz = part_response(&kpart, z);
        let t = part_response(&track, z);
        let kf = kz / (1.0 + kz * df);
        let (cr, cy) = (kf * t, kf * (t + 1.0));
        assert!((d.cr.eval(z) - cr).norm() < 1e-9 * cr.norm(), "Cr at {w}");
        assert!((d.cy.eval(z) - cy).norm() < 1e-9 * cy.norm(), "Cy at {w}");
    }
}

#[test]
fn lead_lag_and_zpk_parts() {
    let ll = Part::new(
        "lead",
        PartKind::LeadLag {
            f_zero_hz: 500.0,
            f_pole_hz: 5000.0,
            gain: 2.0,
        },
    );
    let d = Controller::series(vec![ll]).discretize(TS).unwrap();
    // DC gain 2, and the prewarped Tustin map is exact at sqrt(500 * 5000) Hz.
    assert!((d.cr.eval(Complex64::new(1.0, 0.0)).re - 2.0).abs() < 1e-12);
    let fm = (500.0f64 * 5000.0).sqrt();
    let s = Complex64::new(0.0, std::f64::consts::TAU * fm);
    let want = 2.0 * (s / (std::f64::consts::TAU * 500.0) + 1.0)
        / (s / (std::f64::consts::TAU * 5000.0) + 1.0);
    let got = d.cr.eval(at(std::f64::consts::TAU * fm));
    assert!((got - want).norm() < 1e-9 * want.norm());
    // A continuous low-pass by ZOH: its pole maps to e^{p Ts}.
    let zpk = plant::Zpk::new(
        vec![],
        vec![Complex64::new(-1e4, 0.0)],
        1e4,
        plant::Timebase::Continuous,
    )
    .unwrap();
    let p = Part::new(
        "low-pass",
        PartKind::Zpk {
            zpk,
            method: plant::discretize::Method::Zoh,
        },
    );
    let d = Controller::series(vec![p]).discretize(TS).unwrap();
    let poles = d.cr.poles();
    assert_eq!(poles.len(), 1);
    assert!((poles[0].re - (-1e4 * TS).exp()).abs() < 1e-12);
}

#[test]
fn bad_parts_are_refused_with_their_name() {
    let c = Controller::series(vec![Part::new(
        "notch 2",
        PartKind::Notch {
            f_hz: 30e3,
            zeta_zero: 0.01,
            zeta_pole: 1.0,
        },
    )]);
    let e = c.discretize(TS).unwrap_err().to_string();
    assert!(e.contains("notch 2") && e.contains("Nyquist"), "{e}");
    let s = Controller::series(vec![Part::new(
        "given",
        PartKind::Sos(Sos {
            ts_s: 1e-4,
            gain: 1.0,
            sections: vec![],
        }),
    )]);
    let e = s.discretize(TS).unwrap_err().to_string();
    assert!(e.contains("given") && e.contains("0.0001 s"), "{e}");
}

#[test]
fn sections_round_trip_as_a_part() {
    let c = Controller::series(vec![
        Part::new(
            "notch",
            PartKind::Notch {
                f_hz: 2440.0,
                zeta_zero: 0.015,
                zeta_pole: 1.0,
            },
        ),
        Part::new("PI", PartKind::Pid(Pid::pi(0.864, 2894.0))),
    ]);
    let d = c.discretize(TS).unwrap();
    let again = Controller::series(vec![Part::new("sections", PartKind::Sos(d.cr.clone()))])
        .discretize(TS)
        .unwrap();
    for w in [30.0, 1.5e4, 1e5] {
        let (a, b) = (d.cr.eval(at(w)), again.cr.eval(at(w)));
        assert!((a - b).norm() < 1e-10 * a.norm(), "{w}: {a} {b}");
    }
}

#[test]
fn second_order_section_keeps_its_double_zero() {
    // g w^2 / (s^2 + 2 zeta w s + w^2) by Tustin: numerator (1 + z^-1)^2 exactly.
    let ppf = Part::new(
        "PPF",
        PartKind::SecondOrder {
            f_hz: 2400.0,
            zeta: 0.3,
            gain: 0.8,
        },
    );
    let d = Controller::series(vec![ppf]).discretize(TS).unwrap();
    let b = d.cr.sections[0].b;
    assert!(
        (b[1] - 2.0).abs() < 1e-12 && (b[2] - 1.0).abs() < 1e-12,
        "{b:?}"
    );
    assert!((d.cr.eval(Complex64::new(1.0, 0.0)).re - 0.8).abs() < 1e-12);
}
