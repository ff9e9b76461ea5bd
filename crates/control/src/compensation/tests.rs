//! Tests of the compensation: the feedforward, the comparison, the refusals.

use super::*;
use crate::Pid;
use crate::controller::Controller;
use plant::hysteresis::PrandtlIshlinskii;
use plant::{Ss, Tf, Timebase};

fn first_order() -> LoopConfig {
    // 2 um/V, 1 kHz pole.
    let w = 2.0 * std::f64::consts::PI * 1e3;
    let tf = Tf::new(vec![2.0 * w], vec![1.0, w], Timebase::Continuous).unwrap();
    let mut cfg = LoopConfig::ideal(
        Ss::from_zpk(&tf.to_zpk().unwrap()).unwrap(),
        1.0,
        20e-6,
        Some((-50.0, 500.0)),
    );
    cfg.hysteresis = Some(model());
    cfg
}

/// A lightly damped mode: 2 um/V, 2 kHz, damping 0.02, sensor gain -1 (thesis-like).
fn resonant() -> LoopConfig {
    let w = 2.0 * std::f64::consts::PI * 2e3;
    let tf = Tf::new(
        vec![2.0 * w * w],
        vec![1.0, 2.0 * 0.02 * w, w * w],
        Timebase::Continuous,
    )
    .unwrap();
    let mut cfg = LoopConfig::ideal(
        Ss::from_zpk(&tf.to_zpk().unwrap()).unwrap(),
        -1.0,
        20e-6,
        Some((-50.0, 500.0)),
    );
    cfg.hysteresis = Some(model());
    cfg
}

fn model() -> Hysteresis {
    Hysteresis::classical(
        PrandtlIshlinskii::new(vec![0.0, 30.0, 60.0], vec![0.6, 0.25, 0.15]).unwrap(),
    )
}

fn comp(linear: LinearInverse) -> Compensator {
    Compensator {
        linear,
        ..Compensator::new(model(), (-50.0, 500.0))
    }
}

#[test]
fn the_feedforward_is_the_inverse_of_the_reference_over_the_dc_gain() {
    let cfg = first_order();
    let r = Reference::Sine {
        amplitude_um: 100.0,
        freq_hz: 10.0,
        offset_um: 300.0,
    };
    let ff = feedforward(&cfg, &comp(LinearInverse::DcGain), (-50.0, 500.0), &r, 5000).unwrap();
    assert!((ff.dc_gain_um_per_v - 2.0).abs() < 1e-9);
    // Through the model, the voltage gives r / 2 one period ahead.
    let w = model().apply(&ff.voltage_v);
    for (k, wk) in w.iter().enumerate() {
        let want = r.at((k + 1) as f64 * 20e-6, k + 1) / 2.0;
        assert!((wk - want).abs() < 1e-9 * 550.0, "{k}: {wk} against {want}");
    }
    assert_eq!(ff.saturated, 0);
}

#[test]
fn the_zpetc_feedforward_through_the_sampled_plant_is_the_reference() {
    // A first-order ZOH plant has no uncancelled zero: H P_d F = 1 exactly, so the
    // feedforward through the chain and the plant gives the reference one sample on.
    let cfg = first_order();
    let r = Reference::Triangle {
        amplitude_um: 600.0,
        period_s: 0.01,
    };
    let n = 2000;
    let ff = feedforward(&cfg, &comp(LinearInverse::Zpetc), (-50.0, 500.0), &r, n).unwrap();
    assert_eq!(ff.preview_samples, 1);
    let w = model().apply(&ff.voltage_v);
    let pd = crate::sampled::margins::zoh_plant(&cfg.plant, 1.0, cfg.ts_s).unwrap();
    let y = pd.lsim(&w, None).unwrap();
    for k in 0..n - 1 {
        let want = r.at((k + 1) as f64 * 20e-6, k + 1);
        assert!(
            (y[k + 1] - want).abs() < 1e-9 * 600.0,
            "{k}: {} against {want}",
            y[k + 1]
        );
    }
    // The filter's frequency response is the ZPETC's (crate::scan::Zpetc::eval) on the
    // resonant plant, whose sampling zero near -1 is left uncancelled: a sine's
    // periodic steady state against F(e^{jw}).
    let cfg = resonant();
    let f = linear::zpetc(&cfg.plant, cfg.sensor_gain, cfg.ts_s).unwrap();
    let (f_hz, n) = (1000.0, 5000);
    let sine = Reference::Sine {
        amplitude_um: 1.0,
        freq_hz: f_hz,
        offset_um: 0.0,
    };
    let x = linear::filter(&f, &sine, cfg.ts_s, n);
    let want = f.eval(num_complex::Complex64::from_polar(
        1.0,
        2.0 * std::f64::consts::PI * f_hz * cfg.ts_s,
    ));
    for (k, xk) in x.iter().enumerate().skip(n - 200) {
        let t = k as f64 * cfg.ts_s;
        let ph = 2.0 * std::f64::consts::PI * f_hz * t;
        let y = want.norm() * (ph + want.arg()).sin();
        assert!((xk - y).abs() < 1e-6 * want.norm(), "{k}: {xk} against {y}");
    }
}

#[test]
fn the_exact_inverse_tracks_and_the_uncompensated_loop_does_not() {
    let cfg = first_order();
    let r = Reference::Triangle {
        amplitude_um: 600.0,
        period_s: 0.1,
    };
    let dc = comp(LinearInverse::DcGain);
    let c = compare(&cfg, &Drive::OpenFeedforward, &dc, &r, 0.3, 0.1).unwrap();
    assert!(
        c.without.peak_error_um > 20.0,
        "{}",
        c.without.peak_error_um
    );
    // What is left is the 1 kHz pole's lag, 600 um / 50 ms x 0.16 ms = 1.9 um.
    assert!(c.with.peak_error_um < 2.0, "{}", c.with.peak_error_um);
    assert!(c.with.peak_error_um < 0.1 * c.without.peak_error_um);
    // The ZPETC inverts the pole too: nothing is left.
    let z = compare(
        &cfg,
        &Drive::OpenFeedforward,
        &comp(LinearInverse::Zpetc),
        &r,
        0.3,
        0.1,
    )
    .unwrap();
    assert!(z.with.peak_error_um < 1e-6, "{}", z.with.peak_error_um);
    let pi = Drive::Closed(Pid::pi(0.05, 500.0));
    let c = compare(&cfg, &pi, &dc, &r, 0.3, 0.1).unwrap();
    assert!(c.with.peak_error_um < 0.2 * c.without.peak_error_um);
}

#[test]
fn a_general_controller_keeps_its_loop_with_the_feedforward() {
    // The same PI as a general controller: the run with the feedforward is the closed
    // loop plus the feedforward (as with Drive::Closed), not the open-loop feedforward.
    let cfg = resonant();
    let r = Reference::Triangle {
        amplitude_um: 15.0,
        period_s: 0.01,
    };
    let pid = Pid::pi(-0.02, -200.0);
    let general = Drive::General(Box::new(Controller::from_pid(&pid)));
    let dc = comp(LinearInverse::DcGain);
    let g = compare(&cfg, &general, &dc, &r, 0.03, 0.01).unwrap();
    let open = compare(&cfg, &Drive::OpenFeedforward, &dc, &r, 0.03, 0.01).unwrap();
    assert_ne!(g.with.trace.position_um, open.with.trace.position_um);
    assert!(
        g.with
            .trace
            .command_v
            .iter()
            .zip(&g.feedforward.voltage_v)
            .any(|(c, f)| (c - f).abs() > 1e-3),
        "the controller added nothing to the feedforward"
    );
    let closed = compare(&cfg, &Drive::Closed(pid), &dc, &r, 0.03, 0.01).unwrap();
    assert!(
        (g.with.peak_error_um - closed.with.peak_error_um).abs() < 1e-6 * closed.with.peak_error_um,
        "general {} against closed {}",
        g.with.peak_error_um,
        closed.with.peak_error_um
    );
}

#[test]
fn a_recorded_voltage_or_a_second_feedforward_is_refused() {
    let cfg = first_order();
    let r = Reference::Triangle {
        amplitude_um: 1.0,
        period_s: 0.1,
    };
    let c = comp(LinearInverse::DcGain);
    let e = compare(&cfg, &Drive::OpenVoltage(vec![0.0; 10]), &c, &r, 0.1, 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("recorded voltage"), "{e}");
    let mut twice = cfg.clone();
    twice.feedforward_v = Some(vec![0.0; 10]);
    let e = compare(&twice, &Drive::OpenFeedforward, &c, &r, 0.1, 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("feedforward already"), "{e}");
}
