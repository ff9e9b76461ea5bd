use super::*;
use crate::sampled::{Drive, LoopConfig, simulate};
use crate::{Pid, Reference};
use plant::{Tf, Timebase};

const TS: f64 = 20e-6;

/// `2000 / (s + 1000)`: white noise of two-sided intensity `1/2` through it has the
/// variance `k^2 / (4 p) = 4e6 / 4000 = 1000` (um^2 per (V/sqrt(Hz))^2), at any period.
fn first_order() -> Ss {
    Tf::new(vec![2.0e3], vec![1.0, 1.0e3], Timebase::Continuous)
        .unwrap()
        .to_ss()
        .unwrap()
}

fn thesis() -> Ss {
    plant::thesis::plant_eq_5_3().to_ss().unwrap()
}

#[test]
fn a_first_order_plant_has_the_closed_form_variance_and_an_ar1_factor() {
    for h in [TS, 1e-4, 1e-3] {
        let s = Sampled::new(&first_order(), h).unwrap();
        assert!(
            (s.variance() / 1000.0 - 1.0).abs() < 1e-10,
            "{}",
            s.variance()
        );
    }
    // Sampled, the process is AR(1): y+ = phi y + w, phi = e^{-p T}, var w = var (1 - phi^2).
    let n = sampled_position_noise(&first_order(), -1.0, 1e-3, 1e-4).unwrap();
    let phi = (-1e3f64 * 1e-4).exp();
    assert_eq!(n.d.len(), 2);
    assert!((n.d[1] + phi).abs() < 1e-12, "{:?}", n.d);
    assert!(n.c.iter().skip(1).all(|c| c.abs() < 1e-12), "{:?}", n.c);
    let want = (1000.0 * 1e-6 * (1.0 - phi * phi)).sqrt();
    assert!((n.sd_um / want - 1.0).abs() < 1e-9, "{} {want}", n.sd_um);
}

#[test]
fn the_discretisation_is_exact_and_composes_across_periods() {
    let p = thesis();
    let s = Sampled::new(&p, TS).unwrap();
    // The stationary covariance is the continuous one: A S + S A^T + b b^T / 2 = 0.
    let ss = realisation(&p).unwrap();
    let sc = crate::lyap::lyapunov(&ss.a.transpose(), &(&ss.b * ss.b.transpose() * 0.5)).unwrap();
    let vc = (ss.c.transpose() * &sc * &ss.c)[(0, 0)];
    assert!(
        (s.variance() / vc - 1.0).abs() < 1e-8,
        "{} {vc}",
        s.variance()
    );
    // Four steps of TS / 4 are one step of TS: Ad^4 and sum Ad^j Qd Ad^jT.
    let q = Sampled::new(&p, TS / 4.0).unwrap();
    let (mut a4, mut q4) = (DMatrix::<f64>::identity(6, 6), DMatrix::<f64>::zeros(6, 6));
    for _ in 0..4 {
        q4 = &q.ad * &q4 * q.ad.transpose() + &q.qd;
        a4 = &q.ad * a4;
    }
    assert!((&a4 - &s.ad).amax() < 1e-12 * s.ad.amax());
    assert!((&q4 - &s.qd).amax() < 1e-9 * s.qd.amax());
}

#[test]
fn the_spectral_factor_holds_the_process_autocovariance() {
    let p = thesis();
    let s = Sampled::new(&p, TS).unwrap();
    let n = sampled_position_noise(&p, -1.0, 1e-6, TS).unwrap();
    assert_eq!((n.c.len(), n.d.len()), (7, 7));
    // The factor's impulse response h: autocovariance sd^2 sum h_k h_{k+l} against the
    // process's c Ad^l Sigma c, lags 0..200.
    let mut f = Iir::new(&n.c, &n.d);
    let h: Vec<f64> = (0..60_000)
        .map(|k| f.step(if k == 0 { 1.0 } else { 0.0 }))
        .collect();
    let mut ak = DMatrix::<f64>::identity(6, 6);
    let r0 = s.variance() * 1e-12;
    for lag in 0..200 {
        let want = (s.c.transpose() * &ak * &s.sigma * &s.c)[(0, 0)] * 1e-12;
        let got: f64 = n.sd_um.powi(2) * h.iter().zip(&h[lag..]).map(|(a, b)| a * b).sum::<f64>();
        assert!((got - want).abs() < 1e-7 * r0, "lag {lag}: {got} {want}");
        ak = &s.ad * ak;
    }
}

#[test]
fn the_draw_has_the_model_variance_and_its_own_stream() {
    let mut cfg = LoopConfig::ideal(thesis(), -1.0, TS, None);
    cfg.amplifier_v_per_rthz = Some(1e-5);
    let want = Sampled::new(&thesis(), TS).unwrap().variance() * 1e-10;
    // 20 independent seeds of 1 s each (stationary from the start).
    let mut vars = Vec::new();
    for seed in 1..=20 {
        cfg.seed = seed;
        let mut d = AmplifierDraw::of(&cfg, TS).unwrap().unwrap();
        let v: f64 = (0..50_000).map(|_| d.next().powi(2)).sum::<f64>() / 50_000.0;
        vars.push(v / want);
    }
    let m = vars.iter().sum::<f64>() / 20.0;
    let sd = (vars.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 19.0).sqrt() / 20f64.sqrt();
    assert!(
        (m - 1.0).abs() < 3.0 * sd && sd < 0.05,
        "mean {m}, s.e. {sd}"
    );
    // Level zero or none draws nothing; a level leaves the sensor noise's stream alone.
    cfg.amplifier_v_per_rthz = Some(0.0);
    assert!(AmplifierDraw::of(&cfg, TS).unwrap().is_none());
}

#[test]
fn a_run_with_amplifier_noise_keeps_the_other_streams_and_moves_the_stage() {
    let mut cfg = LoopConfig::ideal(thesis(), -1.0, TS, Some((-50.0, 500.0)));
    cfg.noise = Some(SensorNoise {
        sd_um: 0.002,
        c: vec![1.0],
        d: vec![1.0],
    });
    let drive = Drive::Closed(Pid::pi(0.864, 2894.0));
    let r = Reference::Step {
        amplitude_um: 0.0,
        t0_s: 0.0,
    };
    let (quiet, _) = simulate(&cfg, &drive, &r, 0.05).unwrap();
    cfg.amplifier_v_per_rthz = Some(1e-4);
    let (loud, _) = simulate(&cfg, &drive, &r, 0.05).unwrap();
    // The measurement minus the position is the sensor noise alone: the same draws.
    let sensor = |t: &crate::sampled::Trace| -> Vec<f64> {
        t.measured_um
            .iter()
            .zip(&t.position_um)
            .map(|(m, p)| m - p)
            .collect()
    };
    let (a, b) = (sensor(&quiet), sensor(&loud));
    assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-12));
    let rms = |t: &crate::sampled::Trace| {
        (t.position_um.iter().map(|x| x * x).sum::<f64>() / t.position_um.len() as f64).sqrt()
    };
    assert!(
        rms(&loud) > 2.0 * rms(&quiet),
        "{} {}",
        rms(&loud),
        rms(&quiet)
    );
    // The oversampled trace draws the same model at the finer period.
    cfg.oversample = 4;
    let (fine, m) = simulate(&cfg, &drive, &r, 0.05).unwrap();
    m.status.check().unwrap();
    assert_eq!(fine.position_um.len(), 4 * loud.position_um.len());
}

#[test]
fn bad_levels_and_plants_are_refused_naming_the_key() {
    for a in [-1e-6, f64::NAN, f64::INFINITY, 0.5] {
        let e = check_level(a).unwrap_err();
        assert!(
            matches!(&e, ControlError::InvalidParameter { name, .. } if *name == "amplifier_v_per_rthz"),
            "{e}"
        );
        let mut cfg = LoopConfig::ideal(thesis(), -1.0, TS, None);
        cfg.amplifier_v_per_rthz = Some(a);
        assert!(cfg.validate().is_err());
    }
    let biproper = Tf::new(vec![1.0, 2.0], vec![1.0, 1.0e3], Timebase::Continuous)
        .unwrap()
        .to_ss()
        .unwrap();
    let e = sampled_position_noise(&biproper, 1.0, 1e-6, TS).unwrap_err();
    assert!(e.to_string().contains("direct term"), "{e}");
    let unstable = Tf::new(vec![1.0], vec![1.0, -10.0], Timebase::Continuous)
        .unwrap()
        .to_ss()
        .unwrap();
    let e = sampled_position_noise(&unstable, 1.0, 1e-6, TS).unwrap_err();
    assert!(e.to_string().contains("left half plane"), "{e}");
}
