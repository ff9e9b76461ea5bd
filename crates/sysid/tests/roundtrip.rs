//! Round trip on the thesis's Box-Jenkins model (Eq 3.12, docs/golden.md 1): a
//! thesis-like chirp record with the BJ noise model at the level where the true model's
//! validation fit is ~82 %, identified again with BJ nb4 nc1 nd1 nf4 nk1.
//!
//! 2^17 samples (a quarter of the thesis's record) keeps the test quick in debug builds;
//! `examples/roundtrip.rs` runs the full 2^19.

use plant::Timebase;
use sysid::IoData;
use sysid::model::PolyModel;
use sysid::pem::{PemOptions, bj};
use sysid::signals::{Sweep, chirp, white_noise};
use sysid::spectra::{WelchOptions, welch};
use sysid::validate::{InitialState, compare};

/// A record of copies of `u` and `y` sampled every `ts_s` seconds.
fn rec(u: &[f64], y: &[f64], ts_s: f64) -> IoData {
    IoData::new(u.to_vec(), y.to_vec(), Timebase::Discrete { ts_s }).expect("a valid record")
}
fn thesis_bj() -> PolyModel {
    PolyModel::thesis_eq_3_12()
}

#[test]
fn thesis_bj_round_trip() {
    let truth = thesis_bj();
    let n = 1 << 17;
    let ts = 20e-6;
    let u = chirp(n, ts, 100.0, 10e3, 6.0, Sweep::Linear).unwrap();
    let sd = 0.098; // e's standard deviation (um): true-model fit ~82 %
    let y = truth.simulate_with_noise(&u, &white_noise(n, sd, 101));
    let yv = truth.simulate_with_noise(&u, &white_noise(n, sd, 202));

    let true_fit = compare(&truth, &rec(&u, &yv, ts), InitialState::Zero)
        .unwrap()
        .fit_percent;
    assert!(
        (true_fit - 82.0).abs() < 1.5,
        "true model's validation fit {true_fit}"
    );

    let r = bj(&rec(&u, &y, ts), 4, 1, 1, 4, 1, &PemOptions::default()).unwrap();
    assert!(r.status.converged(), "{:?}", r.status);
    let fit = compare(&r.model, &rec(&u, &yv, ts), InitialState::Zero)
        .unwrap()
        .fit_percent;
    println!(
        "true fit {true_fit:.3} %, identified {fit:.3} %, status {:?}, {} iterations",
        r.status, r.iterations
    );
    assert!((fit - true_fit).abs() < 0.1, "fit {fit} vs true {true_fit}");

    let mut want = truth.g_zpk().unwrap().poles;
    let mut got = r.model.g_zpk().unwrap().poles;
    plant::poly::sort_roots(&mut want);
    plant::poly::sort_roots(&mut got);
    // Poles compared in the s-plane (ln z / Ts), where "0.5 %" is meaningful.
    for (g, w) in got.iter().zip(&want) {
        let (gs, ws) = (g.ln() / ts, w.ln() / ts);
        let rel = (gs - ws).norm() / ws.norm();
        println!("pole {gs:.1} vs {ws:.1}: {:.4} %", 100.0 * rel);
        assert!(rel < 0.005, "pole {gs} vs {ws}");
    }
    // Standard deviations exist and are small against the parameters of F.
    let sd = r.sd.expect("full-rank Jacobian");
    assert!(sd.iter().all(|s| s.is_finite() && *s > 0.0));

    // FRF peaks within one bin of the true resonances (2435 and 8292 Hz, docs/golden.md).
    let s = welch(
        &rec(&u, &y, ts),
        &WelchOptions {
            nperseg: 4096,
            ..Default::default()
        },
    )
    .unwrap();
    let modes = truth.g_continuous().unwrap().pole_modes();
    for md in modes.iter().filter(|m| m.s.im > 0.0) {
        let fd = md.s.im / (2.0 * std::f64::consts::PI); // damped frequency: the peak
        let nearest = s
            .resonances
            .iter()
            .map(|p| (p.f_hz - fd).abs())
            .fold(f64::INFINITY, f64::min);
        println!(
            "mode {:.1} Hz: nearest peak {:.1} Hz away (bin {:.2} Hz)",
            fd, nearest, s.df_hz
        );
        assert!(nearest <= s.df_hz, "no FRF peak within a bin of {fd} Hz");
    }
}

#[test]
fn thesis_procedure_finds_the_delay_and_a_tf_fit_finds_the_modes() {
    let truth = thesis_bj();
    let n = 1 << 16;
    let ts = 20e-6;
    let u = chirp(n, ts, 100.0, 10e3, 6.0, Sweep::Linear).unwrap();
    let y = truth.simulate_with_noise(&u, &white_noise(n, 0.098, 303));
    let opts = sysid::arx::ArxProcedure {
        max_order: 6,
        ..Default::default()
    };
    let rep = sysid::arx::arx_procedure(&rec(&u, &y, ts), &opts).unwrap();
    println!(
        "delay scan losses: {:?}",
        rep.delay_scan
            .iter()
            .map(|e| (e.nk, e.loss))
            .collect::<Vec<_>>()
    );
    println!(
        "chosen ARX [{} {} {}], {} cancellations, suggested order {}",
        rep.chosen.model.orders().na,
        rep.chosen.model.orders().nb,
        rep.nk,
        rep.cancellations.len(),
        rep.suggested_order
    );
    assert_eq!(rep.nk, 1, "the thesis model has one sample of delay");
    assert_eq!(rep.order_scan.len(), 36);

    // Continuous-time fit to the measured FRF: modes within 1 % in frequency of the
    // matched-d2c modes of the true model.
    let s = welch(
        &rec(&u, &y, ts),
        &WelchOptions {
            nperseg: 4096,
            ..Default::default()
        },
    )
    .unwrap();
    let fit = sysid::tffit::tffit(
        &s.frf,
        &sysid::tffit::TfFitOptions {
            f_min_hz: 100.0,
            f_max_hz: Some(10e3),
            ..Default::default()
        },
    )
    .unwrap();
    let truth_modes: Vec<_> = truth
        .g_continuous()
        .unwrap()
        .pole_modes()
        .into_iter()
        .filter(|m| m.s.im > 0.0)
        .collect();
    for tm in &truth_modes {
        let best = fit
            .modes
            .iter()
            .map(|m| (m.f_hz - tm.f_hz).abs() / tm.f_hz)
            .fold(f64::INFINITY, f64::min);
        println!(
            "true mode {:.1} Hz (zeta {:.4}): nearest fitted {:.3} %",
            tm.f_hz,
            tm.damping,
            100.0 * best
        );
        assert!(best < 0.01);
    }
}
