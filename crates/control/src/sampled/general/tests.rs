use super::*;
use crate::controller::{Controller, Part, PartKind};
use crate::pid::{AntiWindup, DerivativeOn, Pid};
use crate::reference::Reference;
use crate::sampled::margins::sampled_margins;
use crate::sampled::{Drive, LoopConfig, simulate};

const TS: f64 = 20e-6;

fn rig() -> Ss {
    plant::thesis::plant_eq_5_3().to_ss().unwrap()
}

fn no_aw(p: Pid) -> Pid {
    Pid {
        anti_windup: AntiWindup::None,
        ..p
    }
}

fn pids() -> Vec<Pid> {
    vec![
        no_aw(Pid::pi(0.864, 2894.0)),
        no_aw(Pid {
            kd: 2e-5,
            tf_s: 2e-5,
            derivative_on: DerivativeOn::Measurement,
            ..Pid::pi(0.6, 2000.0)
        }),
        no_aw(Pid {
            kd: 2e-5,
            tf_s: 2e-5,
            ..Pid::pi(0.6, 2000.0)
        }),
    ]
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// A PID through the general law gives the PID's trace, sample by sample, limits
/// included (no anti-windup on either side).
#[test]
fn pid_as_general_runs_the_pid_loop() {
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    for pid in pids() {
        for limits in [None, Some((-50.0, 5.0))] {
            let cfg = LoopConfig::ideal(rig(), -1.0, TS, limits);
            let (a, ma) = simulate(&cfg, &Drive::Closed(pid), &step, 0.03).unwrap();
            let g = Drive::General(Box::new(Controller::from_pid(&pid)));
            let (b, mb) = simulate(&cfg, &g, &step, 0.03).unwrap();
            let scale = a.position_um.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let err = a
                .position_um
                .iter()
                .zip(&b.position_um)
                .map(|(x, y)| (x - y).abs() / scale)
                .fold(0.0, f64::max);
            assert!(err < 1e-12, "{pid:?} {limits:?}: {err:e}");
            let du = a
                .voltage_v
                .iter()
                .zip(&b.voltage_v)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(du < 1e-10, "{pid:?} {limits:?}: voltage {du:e}");
            assert_eq!(ma.saturation_fraction, mb.saturation_fraction);
            assert!(limits.is_none() || ma.saturation_fraction > 0.0);
        }
    }
}

/// The general figures of a PID are the PID's (margins.rs, checked against
/// tests/crosscheck/sampled_margins.py).
#[test]
fn pid_as_general_has_the_pid_margins() {
    let opts = GridOptions::default();
    for pid in pids() {
        for cut in [Cut::Error, Cut::PlantInput] {
            let a = sampled_margins(&rig(), -1.0, &pid, cut, TS, &opts).unwrap();
            let law = Controller::from_pid(&pid).realise(TS).unwrap();
            let b = sampled_margins_general(&rig(), -1.0, &law, cut, &opts).unwrap();
            let what = format!("{pid:?} {cut:?}");
            assert_eq!(a.closed_loop.stable, b.closed_loop.stable, "{what}");
            assert!(
                rel(b.closed_loop.max_abs, a.closed_loop.max_abs) < 1e-12,
                "{what}"
            );
            for (x, y) in [
                (a.gain_margin_db, b.gain_margin_db),
                (a.phase_margin_deg, b.phase_margin_deg),
                (a.gain_margin_f_hz, b.gain_margin_f_hz),
                (a.phase_margin_f_hz, b.phase_margin_f_hz),
            ] {
                let (x, y) = (x.unwrap(), y.unwrap());
                assert!(rel(y, x) < 1e-9, "{what}: {x} {y}");
            }
            assert!(
                rel(b.ms.value, a.ms.value) < 1e-6,
                "{what}: Ms {} {}",
                a.ms.value,
                b.ms.value
            );
            assert!(rel(b.mt.value, a.mt.value) < 1e-6, "{what}: Mt");
            assert_eq!(a.gain_crossovers.len(), b.gain_crossovers.len(), "{what}");
            assert_eq!(a.phase_crossovers.len(), b.phase_crossovers.len(), "{what}");
        }
    }
}

#[test]
fn zn_pi_bandwidth() {
    // Issue 13 quotes 21.6 Hz; scipy (cont2discrete ZOH of Eq 5.3 from tf2ss, T_ry
    // evaluated directly, brentq; tests/crosscheck/sos_loop.py --bandwidth) gives
    // 21.7329308 Hz.
    let law = Controller::from_pid(&Pid::pi(0.864, 2894.0))
        .realise(TS)
        .unwrap();
    let bw = bandwidth_hz(&rig(), -1.0, &law).unwrap().unwrap();
    assert!(rel(bw, 21.7329308) < 1e-7, "{bw}");
    let gl = GeneralLoop::new(&rig(), -1.0, &law).unwrap();
    let at = gl.t_ry(Complex64::from_polar(1.0, std::f64::consts::TAU * bw * TS));
    assert!((at.norm() - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9);
}

#[test]
fn notch_pi_runs_and_is_analysed() {
    // A notch on the first mode (2.44 kHz) in series with a faster PI: the general law
    // in the loop and its figures; the step settles on the reference.
    let c = Controller::series(vec![
        Part::new(
            "notch 1",
            PartKind::Notch {
                f_hz: 2440.0,
                zeta_zero: 0.015,
                zeta_pole: 1.0,
            },
        ),
        Part::new("PI", PartKind::Pid(Pid::pi(2.0, 3.0e4))),
    ]);
    let law = c.realise(TS).unwrap();
    let m =
        sampled_margins_general(&rig(), -1.0, &law, Cut::Error, &GridOptions::default()).unwrap();
    assert!(m.closed_loop.stable);
    let bw = bandwidth_hz(&rig(), -1.0, &law).unwrap().unwrap();
    assert!(bw > 100.0, "{bw}");
    let cfg = LoopConfig::ideal(rig(), -1.0, TS, Some((-50.0, 500.0)));
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    let (tr, _) = simulate(&cfg, &Drive::General(Box::new(c)), &step, 0.02).unwrap();
    let last = *tr.position_um.last().unwrap();
    assert!((last - 1.0).abs() < 1e-3, "{last}");
}
