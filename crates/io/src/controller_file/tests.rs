use super::*;
use control::discrete::PidState;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

#[test]
fn embedded_controllers_load() {
    for (_, name, text) in CONTROLLERS {
        load_controller(&Source::embedded(name, text)).unwrap();
    }
}

fn pi_d() -> Pid {
    Pid {
        kp: 0.5,
        ki: 2000.0,
        kd: 1e-5,
        tf_s: 1e-4,
        derivative_on: DerivativeOn::Measurement,
        anti_windup: AntiWindup::Clamping,
    }
}

#[test]
fn written_controller_reads_back() {
    let f = ControllerFile::new(&pi_d(), "a \"test\"", "here", 2e-5).unwrap();
    let c = load_controller(&Source::embedded("t.toml", &f.to_toml())).unwrap();
    assert_eq!(c.pid, pi_d());
    assert_eq!(c.name, "a \"test\"");
    assert_eq!(c.discrete, f.discrete);
    // The schema serialises to TOML that reads back to the same file.
    let text = toml::to_string(&f).unwrap();
    let back: ControllerFile = parse_toml("serde.toml", &text).unwrap();
    assert_eq!(back, f);
}

#[test]
fn a_file_for_another_rate_is_refused() {
    let f = ControllerFile::new(&Pid::pi(0.864, 2894.0), "zn", "", 2e-5).unwrap();
    let c = load_controller(&Source::embedded("zn.toml", &f.to_toml())).unwrap();
    c.check_rate(1.0 / 50e3, "--rate").unwrap();
    let e = c.check_rate(1e-5, "--rate").unwrap_err().to_string();
    assert!(
        e.starts_with("zn.toml: ") && e.contains("50 kHz") && e.contains("100 kHz"),
        "{e}"
    );
    assert!(e.contains("--rate 50kHz"), "{e}");
}

/// The recorded `[discrete]` difference equations, run on `e` and `y` from rest
/// (`y` relative to its first sample, as the law starts its derivative there).
fn recorded_law(d: &DiscreteTable, e: &[f64], y: &[f64]) -> Vec<f64> {
    let run = |num: &[f64], den: &[f64], x: &[f64]| {
        control::discrete::ZPoly {
            num: num.to_vec(),
            den: den.to_vec(),
        }
        .filter(x)
    };
    let mut u = run(&d.num_z, &d.den_z, e);
    if let (Some(n), Some(m)) = (&d.measurement_num_z, &d.measurement_den_z) {
        let dy: Vec<f64> = y.iter().map(|v| v - y[0]).collect();
        for (a, b) in u.iter_mut().zip(run(n, m, &dy)) {
            *a -= b;
        }
    }
    u
}

#[test]
fn recorded_coefficients_are_what_the_loop_runs() {
    // Written, read back from the text, and run as difference equations: the same
    // numbers as the loop's law (DiscretePid::step) on the same inputs, to 1e-12.
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: 128,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[11u8; 32]),
    );
    let strategy = (
        (-5.0f64..5.0, -5e3f64..5e3, -1e-3f64..1e-3, 0.0f64..1e-3),
        (any::<bool>(), 1e-6f64..1e-3),
        proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 100),
    );
    runner
        .run(&strategy, |((kp, ki, kd, tf_s), (on_meas, ts), ey)| {
            let pid = Pid {
                kp,
                ki,
                kd,
                tf_s,
                derivative_on: if on_meas {
                    DerivativeOn::Measurement
                } else {
                    DerivativeOn::Error
                },
                anti_windup: AntiWindup::None,
            };
            let text = ControllerFile::new(&pid, "p", "", ts).unwrap().to_toml();
            let spec = load_controller(&Source::embedded("p.toml", &text)).unwrap();
            let d = spec.discrete.unwrap();
            prop_assert_eq!(d.ts_s, ts);
            let (e, y): (Vec<f64>, Vec<f64>) = ey.into_iter().unzip();
            let want = recorded_law(&d, &e, &y);
            let law = DiscretePid::new(&spec.pid, d.ts_s).unwrap();
            let mut st = PidState::default();
            let inf = f64::INFINITY;
            for k in 0..e.len() {
                let u = law.step(&mut st, k == 0, e[k], y[k], -inf, inf).0;
                let tol = 1e-12 * u.abs().max(want[k].abs()).max(1.0);
                prop_assert!(
                    (u - want[k]).abs() <= tol,
                    "{pid:?} at {ts}: {u} vs {}",
                    want[k]
                );
            }
            Ok(())
        })
        .unwrap();
}

fn notch_pi() -> control::controller::Controller {
    use control::controller::{Controller, Part, PartKind};
    Controller::series(vec![
        Part::new(
            "notch 1",
            PartKind::Notch {
                f_hz: 2440.0,
                zeta_zero: 0.015,
                zeta_pole: 1.0,
            },
        ),
        Part::new("PI", PartKind::Pid(Pid::pi(2.0, 3.0e4))),
    ])
}

#[test]
fn general_file_reads_back() {
    let f = GeneralFile::new(&notch_pi(), "notch-PI", "test", 2e-5).unwrap();
    let text = f.to_toml().unwrap();
    let c = load_any_controller(&Source::embedded("n.toml", &text)).unwrap();
    assert_eq!(c.law, ControllerLaw::General(notch_pi()));
    assert_eq!(c.ts_s, Some(2e-5));
    // The PI's integrator: its sections' pole at z = 1, said once in one sentence, not
    // as an unstable section.
    assert!(c.unstable_sections.is_empty(), "{:?}", c.unstable_sections);
    let note = c.integrator_note.as_deref().unwrap();
    assert!(
        note.contains("z = 1") && note.contains("cr section") && note.contains("cy section"),
        "{note}"
    );
    c.check_rate(2e-5, "--rate").unwrap();
    assert!(c.check_rate(1e-5, "--rate").is_err());
}

#[test]
fn pid_files_of_either_age_load_through_the_general_reader() {
    for (_, name, text) in CONTROLLERS {
        let c = load_any_controller(&Source::embedded(name, text)).unwrap();
        assert!(matches!(c.law, ControllerLaw::Pid(_)));
    }
    let f = ControllerFile::new(&pi_d(), "p", "", 2e-5).unwrap();
    let d = f.discrete.as_ref().unwrap();
    assert!(d.cr.is_some() && d.cy.is_some());
    let c = load_controller(&Source::embedded("p.toml", &f.to_toml())).unwrap();
    assert_eq!(c.discrete, f.discrete);
}

#[test]
fn sections_that_are_not_the_parts_are_refused_with_their_key() {
    let f = GeneralFile::new(&notch_pi(), "notch-PI", "test", 2e-5).unwrap();
    let text = f.to_toml().unwrap();
    let g = f.discrete.as_ref().unwrap().cr.gain;
    let bad = text.replacen(&format!("{g:?}"), &format!("{:?}", g * 1.01), 1);
    assert_ne!(bad, text);
    let e = load_any_controller(&Source::embedded("n.toml", &bad))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("n.toml") && e.contains("cr") && e.contains("not the law"),
        "{e}"
    );
    let nan = text.replacen(&format!("{g:?}"), "nan", 1);
    let e = load_any_controller(&Source::embedded("n.toml", &nan))
        .unwrap_err()
        .to_string();
    assert!(e.contains("n.toml") && e.contains("cr"), "{e}");
}
