//! Margins, root-locus crossings and tuning on the thesis's loops, against the figures of
//! docs/golden.md 2 (reproduced independently with python-control 0.10.2) and the
//! thesis (chapters 4 and 5.3).

use control::freqgrid::GridOptions;
use control::loops::{Cut, closed_loop_ss, open_loop};
use control::margins::{margins, margins_with};
use control::rootlocus::{axis_crossings, critical_gain};
use control::tuning::{ise, ms, zn};
use control::{DerivativeOn, Pid};
use plant::Zpk;

/// Thesis Eq 3.15, the actuator G (V -> um).
fn actuator() -> Zpk {
    plant::thesis::actuator_eq_3_15().to_zpk().unwrap()
}

/// Thesis Eq 5.3 without H: A(s) G(s).
fn complete() -> Zpk {
    plant::thesis::plant_eq_5_3()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn zn_critical_point_and_second_crossing() {
    // docs/golden.md: Kcr 1.9218 at 2497.8 Hz (Pcr 0.4004 ms); second pair 2.682 at 8284 Hz.
    let hp = complete().scaled(-1.0);
    let c = critical_gain(&hp).unwrap();
    assert!(rel(c.gain, 1.9218) < 1e-3, "{c:?}");
    assert!(rel(c.f_hz, 2497.8) < 1e-3, "{c:?}");
    assert!(rel(c.period_s.unwrap(), 0.4004e-3) < 1e-3);
    assert!(c.residual.unwrap() < 1e-6, "{c:?}");
    let pos: Vec<_> = axis_crossings(&hp)
        .unwrap()
        .into_iter()
        .filter(|x| x.gain > 0.0)
        .collect();
    assert!(pos.len() >= 2, "{pos:?}");
    assert!(rel(pos[1].gain, 2.682) < 1e-3, "{pos:?}");
    assert!(rel(pos[1].f_hz, 8284.0) < 1e-3, "{pos:?}");
}

#[test]
fn zn_table_and_thesis_pi() {
    let hp = complete().scaled(-1.0);
    let r = zn::zn(&hp, 0.0).unwrap();
    // docs/golden.md: textbook table with Kcr, Pcr: Kp 0.8648, Ti 3.323e-4.
    assert!(rel(r.pi.kp, 0.8648) < 1e-3);
    assert!(rel(r.pi.standard().unwrap().ti_s.unwrap(), 3.323e-4) < 1e-3);
    assert!((r.thesis_printed_standard.ki - 2497.1).abs() < 0.1);
    // ZN PI (0.864 + 2894/s): PM 92.14 deg at 22.47 Hz, GM 4.13 dB at 2476 Hz,
    // bandwidth 21.63 Hz, peak 7.98 dB at 2461 Hz (docs/golden.md).
    let l = open_loop(&complete(), -1.0, &r.thesis_printed, Cut::Error).unwrap();
    let m = margins(&l.l).unwrap();
    let pm = m.phase.unwrap();
    assert!((pm.phase_margin_deg - 92.14).abs() < 0.1, "{pm:?}");
    assert!(rel(pm.f_hz, 22.47) < 5e-3, "{pm:?}");
    let gm = m.gain.unwrap();
    assert!((gm.gain_margin_db - 4.13).abs() < 0.02, "{gm:?}");
    assert!(rel(gm.f_hz, 2476.0) < 5e-3, "{gm:?}");
    assert!(
        rel(m.bandwidth_hz.unwrap(), 21.63) < 5e-3,
        "{:?}",
        m.bandwidth_hz
    );
    assert!((m.mt.db - 7.98).abs() < 0.02, "{:?}", m.mt);
    assert!(rel(m.mt.f_hz, 2461.0) < 5e-3, "{:?}", m.mt);
    assert!(m.closed_loop.unwrap().stable);
}

#[test]
fn zn_on_the_actuator_alone_does_not_apply() {
    // Thesis 4.3.2: with H = -1 the 4th-order actuator never crosses for K > 0.
    let e = zn::zn(&actuator().scaled(-1.0), 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("gain margin is infinite"), "{e}");
}

#[test]
fn p_control_lists_both_gain_crossovers() {
    // docs/golden.md: P, K = 1 on G H: PM 73.44 deg at 2450.7 Hz; a second 0 dB crossing at
    // 2419.6 Hz (120 deg); GM infinite.
    let l = open_loop(&actuator(), -1.0, &Pid::pi(1.0, 0.0), Cut::Error).unwrap();
    let m = margins(&l.l).unwrap();
    assert!(m.gain.is_none(), "{:?}", m.phase_crossovers);
    let g = &m.gain_crossovers;
    assert_eq!(g.len(), 2, "{g:?}");
    assert!(rel(g[0].f_hz, 2419.6) < 5e-4, "{g:?}");
    assert!((g[0].phase_margin_deg - 120.0).abs() < 0.5, "{g:?}");
    assert!(rel(g[1].f_hz, 2450.7) < 5e-4, "{g:?}");
    assert!((g[1].phase_margin_deg - 73.44).abs() < 0.1, "{g:?}");
    assert_eq!(m.phase.unwrap(), g[1]);
}

#[test]
fn ise_pi_crossings() {
    // docs/golden.md: ISE-PI C = 3030.85 + 0.10/s on G H: 47.60 deg at 3843.9 Hz, further
    // crossings at 3867.8 Hz and 151 kHz; GM infinite.
    let c = Pid::pi(3030.85, 0.10);
    let l = open_loop(&actuator(), -1.0, &c, Cut::Error).unwrap();
    let m = margins(&l.l).unwrap();
    let g = &m.gain_crossovers;
    assert_eq!(g.len(), 3, "{g:?}");
    assert!(rel(g[0].f_hz, 3843.9) < 5e-4, "{g:?}");
    assert!((g[0].phase_margin_deg - 47.60).abs() < 0.1, "{g:?}");
    assert!(rel(g[1].f_hz, 3867.8) < 5e-4, "{g:?}");
    assert!(rel(g[2].f_hz, 151e3) < 5e-3, "{g:?}");
    assert!(m.gain.is_none());
}

#[test]
fn pi_d_margin_depends_on_the_cut() {
    // docs/golden.md: PI-D, C2 = 0.0165 s on the measurement: PM 48.90 deg cutting the outer
    // loop, 55.5 deg cutting at the plant input.
    let c = Pid {
        kp: 3030.85,
        ki: 0.10,
        kd: 0.0165,
        tf_s: 0.0,
        derivative_on: DerivativeOn::Measurement,
        ..Pid::pi(0.0, 0.0)
    };
    let outer = margins(&open_loop(&actuator(), -1.0, &c, Cut::Error).unwrap().l).unwrap();
    let input = margins(&open_loop(&actuator(), -1.0, &c, Cut::PlantInput).unwrap().l).unwrap();
    assert!(
        (outer.phase.unwrap().phase_margin_deg - 48.90).abs() < 0.1,
        "{outer:?}"
    );
    assert!(
        (input.phase.unwrap().phase_margin_deg - 55.5).abs() < 0.1,
        "{input:?}"
    );
}

#[test]
fn margins_do_not_move_when_the_grid_is_refined() {
    let l = open_loop(&complete(), -1.0, &Pid::pi(0.864, 2894.0), Cut::Error).unwrap();
    let a = margins(&l.l).unwrap();
    for ppd in [50, 400, 1600] {
        let b = margins_with(
            &l.l,
            &GridOptions {
                points_per_decade: ppd,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(a.gain_crossovers.len(), b.gain_crossovers.len());
        assert_eq!(a.phase_crossovers.len(), b.phase_crossovers.len());
        for (x, y) in a.gain_crossovers.iter().zip(&b.gain_crossovers) {
            assert!(rel(x.omega_rad_s, y.omega_rad_s) < 1e-12);
        }
        for (x, y) in a.phase_crossovers.iter().zip(&b.phase_crossovers) {
            assert!(rel(x.omega_rad_s, y.omega_rad_s) < 1e-12);
        }
        assert!(rel(a.ms.value, b.ms.value) < 1e-9);
        assert!(rel(a.mt.value, b.mt.value) < 1e-9);
    }
}

#[test]
fn ise_unconstrained_optimum_has_a_wrong_signed_kp() {
    // docs/golden.md: ISE-optimal PI on the 6th-order loop: Kp -3.312, Ki +31317, exact ISE
    // 4.79e-4 um^2 s via Lyapunov.
    let p = complete().to_ss().unwrap();
    let r = ise::ise(
        &p,
        -1.0,
        &ise::IseOptions {
            start: Some(Pid::pi(0.864, 2894.0)),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(rel(r.pid.kp, -3.312) < 2e-3, "{r:?}");
    assert!(rel(r.pid.ki, 31317.0) < 2e-3, "{r:?}");
    assert!(rel(r.ise_um2_s, 4.79e-4) < 5e-3, "{r:?}");
    assert_eq!(r.wrong_sign, vec!["kp".to_string()]);
    // The exact ISE of the thesis's ZN-PI is larger.
    let cl = closed_loop_ss(&p, -1.0, &Pid::pi(0.864, 2894.0)).unwrap();
    let j = control::lyap::step_ise(&cl, 1.0).unwrap().unwrap();
    assert!(j > r.ise_um2_s);
}

#[test]
fn ms_design_respects_the_bounds() {
    let hp = complete().scaled(-1.0);
    let r = ms::ms_design(&hp, &ms::MsOptions::default()).unwrap();
    assert_eq!(r.status, ms::MsStatus::Converged, "{r:?}");
    assert!(r.ms_achieved <= 1.4 * (1.0 + 1e-6), "{r:?}");
    assert!(r.mt_achieved <= 1.4 * (1.0 + 1e-6), "{r:?}");
    assert!(r.pid.ki > 0.0);
    let bad = ms::MsOptions {
        ms: 0.9,
        ..Default::default()
    };
    assert!(ms::ms_design(&hp, &bad).is_err());
}

#[test]
fn ise_constrained_optimum_is_right_signed_and_within_the_limits() {
    use control::sampled::LoopConfig;
    let p = complete().to_ss().unwrap();
    let cfg = LoopConfig::ideal(p.clone(), -1.0, 20e-6, Some((-50.0, 500.0)));
    let r = ise::ise(
        &p,
        -1.0,
        &ise::IseOptions {
            start: Some(Pid::pi(0.864, 2894.0)),
            sign_constraint: true,
            voltage: Some(ise::VoltageCheck {
                cfg,
                step_um: 1.0,
                duration_s: 0.05,
            }),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(r.wrong_sign.is_empty(), "{r:?}");
    assert!(r.pid.kp >= 0.0 && r.pid.ki > 0.0);
    // piezoctl's own figure (no independent reference): the optimum sits on the sign
    // boundary kp = 0 with ki ~ 15244 and ISE ~ 7.19e-4 um^2 s, 50 % above the
    // unconstrained 4.79e-4.
    assert!(r.pid.kp < 1e-6, "{r:?}");
    assert!(rel(r.pid.ki, 15244.0) < 1e-2, "{r:?}");
    assert!(r.ise_um2_s > 4.79e-4);
    let (lo, hi) = r.voltage_range_v.unwrap();
    assert!(lo >= -50.0 && hi <= 500.0);
}

#[test]
fn ms_design_from_a_frequency_response() {
    let hp = complete().scaled(-1.0);
    let f = plant::freq::logspace(5.0, 20e3, 4000);
    let frf = plant::Frf::from_fn(&f, |w| hp.eval(num_complex::Complex64::new(0.0, w)));
    let r = ms::ms_design_frf(&frf, &ms::MsOptions::default()).unwrap();
    assert_eq!(r.status, ms::MsStatus::Converged, "{r:?}");
    assert!(r.ms_achieved <= 1.4 * (1.0 + 1e-6) && r.mt_achieved <= 1.4 * (1.0 + 1e-6));
    // The same controller on the model: within 1 % of the bound (the data grid sees the
    // 2.4 kHz mode at 0.2 % spacing).
    let l = open_loop(&complete(), -1.0, &r.pid, Cut::Error).unwrap();
    let m = margins(&l.l).unwrap();
    assert!(m.ms.value < 1.4 * 1.01, "{:?}", m.ms);
    assert!(m.closed_loop.unwrap().stable);
}
