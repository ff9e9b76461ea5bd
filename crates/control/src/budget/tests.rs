use nalgebra::{DMatrix, DVector};
use plant::signal::{Iir, Rng};
use plant::{Ss, Timebase};

use super::*;

const TS: f64 = 20e-6;

fn ss(a: &[&[f64]], b: &[f64], c: &[f64], d: f64) -> Ss {
    let n = b.len();
    let am = DMatrix::from_fn(n, n, |i, j| a[i][j]);
    Ss::new(
        am,
        DVector::from_column_slice(b),
        DVector::from_column_slice(c),
        d,
        Timebase::discrete(TS).unwrap(),
    )
    .unwrap()
}

/// A lightly damped second-order ZOH-like plant (poles at radius 0.995, 2.4 kHz at 50
/// kHz) with one sample of delay, and a PI controller `kp + ki T z / (z - 1)`.
fn resonant_loop() -> BudgetLoop {
    let r: f64 = 0.995;
    let th = 2.0 * std::f64::consts::PI * 2400.0 * TS;
    let (a1, a2) = (2.0 * r * th.cos(), -r * r);
    // G(z) = g (z^-1 + 0.5 z^-2) / (1 - a1 z^-1 - a2 z^-2), DC gain ~0.05 um/V.
    let g0 = 0.05 * (1.0 - a1 - a2) / 1.5;
    let g = ss(&[&[a1, a2], &[1.0, 0.0]], &[1.0, 0.0], &[g0, 0.5 * g0], 0.0);
    // PI: x+ = x + e, u = ki T x + (kp + ki T) e.
    let (kp, ki) = (0.2, 1500.0);
    let c = ss(&[&[1.0]], &[1.0], &[ki * TS], kp + ki * TS);
    BudgetLoop { g, c, ts_s: TS }
}

/// The loop of [`resonant_loop`] run sample by sample, with white `n` shaped by
/// `cq/dq` on the measurement: the position samples.
fn run(lp: &BudgetLoop, sd: f64, cq: &[f64], dq: &[f64], n: usize, seed: u64) -> Vec<f64> {
    let (g, c) = (&lp.g, &lp.c);
    let dense = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| m.row(i).iter().copied().collect())
            .collect()
    };
    let (ga, ca) = (dense(&g.a), dense(&c.a));
    let mv = |a: &[Vec<f64>], x: &[f64]| -> Vec<f64> {
        a.iter()
            .map(|r| r.iter().zip(x).map(|(p, q)| p * q).sum())
            .collect()
    };
    let dot = |a: &DVector<f64>, x: &[f64]| -> f64 { a.iter().zip(x).map(|(p, q)| p * q).sum() };
    let mut xg = vec![0.0; g.order()];
    let mut xc = vec![0.0; c.order()];
    let mut rng = Rng::new(seed);
    let mut shape = Iir::new(cq, dq);
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let p = dot(&g.c, &xg);
        let meas = p + shape.step(sd * rng.normal());
        let e = -meas;
        let u = dot(&c.c, &xc) + c.d * e;
        xc = mv(&ca, &xc)
            .iter()
            .zip(c.b.iter())
            .map(|(a, b)| a + b * e)
            .collect();
        xg = mv(&ga, &xg)
            .iter()
            .zip(g.b.iter())
            .map(|(a, b)| a + b * u)
            .collect();
        out.push(p);
    }
    out
}

#[test]
fn a_first_order_loop_has_its_closed_form_variance() {
    // G = b z^-1 / (1 - a z^-1), C = k: x+ = (a - k b) x - k n, p = b x,
    // var p = b^2 k^2 sd^2 / (1 - (a - k b)^2).
    let (a, b, k, sd) = (0.9, 0.3, 1.5, 0.01);
    let lp = BudgetLoop {
        g: ss(&[&[a]], &[1.0], &[b], 0.0),
        c: Ss::gain(k, Timebase::discrete(TS).unwrap()),
        ts_s: TS,
    };
    let src = Source {
        name: "white".into(),
        path: Path::Sensor,
        spectrum: Spectrum::Shaped {
            sd,
            c: vec![1.0],
            d: vec![1.0],
        },
    };
    let bud = budget(&lp, &[src]).unwrap();
    let acl: f64 = a - k * b;
    let exact = (b * b * k * k * sd * sd / (1.0 - acl * acl)).sqrt();
    assert!(
        (bud.total_rms_um - exact).abs() < 1e-12 * exact,
        "{} vs {exact}",
        bud.total_rms_um
    );
    // On the stage: p = S d, S = (1 - a z^-1) / (1 - acl z^-1): var = sd^2 (1 + (acl - a)^2 / (1 - acl^2)).
    let stage = Source {
        name: "floor".into(),
        path: Path::Stage,
        spectrum: Spectrum::Shaped {
            sd,
            c: vec![1.0],
            d: vec![1.0],
        },
    };
    let bud = budget(&lp, &[stage]).unwrap();
    let exact = sd * (1.0 + (acl - a).powi(2) / (1.0 - acl * acl)).sqrt();
    assert!((bud.total_rms_um - exact).abs() < 1e-12 * exact);
}

#[test]
fn shaped_sensor_noise_agrees_with_the_loop_run_sample_by_sample() {
    let lp = resonant_loop();
    let (sd, cq, dq) = (0.002, vec![1.0, 0.5793], vec![1.0, -0.4078]);
    let src = Source {
        name: "sensor".into(),
        path: Path::Sensor,
        spectrum: Spectrum::Shaped {
            sd,
            c: cq.clone(),
            d: dq.clone(),
        },
    };
    let predicted = budget(&lp, &[src]).unwrap().total_rms_um;
    // Four seeded runs of 250,000 samples (5 s): the RMS of all of them after a settling
    // second.
    let mut acc = 0.0;
    let mut count = 0usize;
    for seed in 1..=4 {
        let p = run(&lp, sd, &cq, &dq, 250_000, seed);
        acc += p[50_000..].iter().map(|x| x * x).sum::<f64>();
        count += 200_000;
    }
    let measured = (acc / count as f64).sqrt();
    assert!(
        (measured / predicted - 1.0).abs() < 0.02,
        "measured {measured:.4e}, predicted {predicted:.4e}"
    );
}

#[test]
fn the_cumulative_curve_ends_on_the_exact_variance() {
    let lp = resonant_loop();
    let sources = [
        Source {
            name: "sensor".into(),
            path: Path::Sensor,
            spectrum: Spectrum::Shaped {
                sd: 0.002,
                c: vec![1.0, 0.5793],
                d: vec![1.0, -0.4078],
            },
        },
        Source {
            name: "DAC".into(),
            path: Path::Actuator,
            spectrum: Spectrum::Quantization {
                lsb: 550.0 / 65536.0,
            },
        },
        Source {
            name: "floor".into(),
            path: Path::Stage,
            spectrum: Spectrum::RandomSine {
                band_hz: (0.1, 0.5),
                amplitude_mean: 0.0348,
                amplitude_sd: 0.0185,
            },
        },
    ];
    let b = budget(&lp, &sources).unwrap();
    for s in &b.sources {
        let end = *s.cumulative_um.last().unwrap();
        assert!(
            (end / s.rms_um - 1.0).abs() < 5e-3,
            "{}: cumulative {end:.4e}, exact {:.4e}",
            s.name,
            s.rms_um
        );
        assert!(s.cumulative_um.windows(2).all(|w| w[1] >= w[0]));
    }
    let sum2: f64 = b.sources.iter().map(|s| s.rms_um * s.rms_um).sum();
    assert!((b.total_rms_um - sum2.sqrt()).abs() < 1e-15);
    assert!((b.resolution_6sigma_um() - 6.0 * b.total_rms_um).abs() < 1e-15);
    assert!((b.freqs_hz.last().unwrap() - 25_000.0).abs() < 1e-9);
}

#[test]
fn the_clipped_normal_moment_matches_quadrature() {
    // Independent: trapezoids of x^2 phi((x - m) / s) / s over x >= 0.
    for (m, s) in [
        (0.0348_f64, 0.0185_f64),
        (0.0, 1.0),
        (-1.0, 0.5),
        (2.0, 0.1),
    ] {
        let n = 200_000;
        let hi = m + 12.0 * s;
        let h = hi.max(1e-9) / n as f64;
        let dens = |x: f64| {
            (-0.5 * ((x - m) / s).powi(2)).exp() / (s * (2.0 * std::f64::consts::PI).sqrt())
        };
        let q: f64 = (0..=n)
            .map(|i| {
                let x = i as f64 * h;
                let w = if i == 0 || i == n { 0.5 } else { 1.0 };
                w * x * x * dens(x)
            })
            .sum::<f64>()
            * h;
        let c = clipped_normal_second_moment(m, s);
        // The two terms cancel for m < 0 (20 times at m / s = -2), amplifying erfc's
        // 1.2e-7 relative error.
        assert!((c / q - 1.0).abs() < 1e-5, "m {m} s {s}: {c} vs {q}");
    }
    // Tabulated: Phi(1) = 0.8413447461, Phi(-2) = 0.0227501319.
    assert!((normal_cdf(1.0) - 0.841_344_746_1).abs() < 2e-7);
    assert!((normal_cdf(-2.0) - 0.022_750_131_9).abs() < 2e-8);
}

#[test]
fn an_unstable_loop_has_no_budget() {
    let lp = BudgetLoop {
        g: ss(&[&[0.9]], &[1.0], &[0.3], 0.0),
        c: Ss::gain(-5.0, Timebase::discrete(TS).unwrap()),
        ts_s: TS,
    };
    let src = Source {
        name: "q".into(),
        path: Path::Actuator,
        spectrum: Spectrum::Quantization { lsb: 1e-3 },
    };
    let err = budget(&lp, &[src]).unwrap_err().to_string();
    assert!(err.contains("unstable"), "{err}");
    let bad = Source {
        name: "q".into(),
        path: Path::Actuator,
        spectrum: Spectrum::Quantization { lsb: f64::NAN },
    };
    assert!(
        budget(&resonant_loop(), &[bad])
            .unwrap_err()
            .to_string()
            .contains("quantisation step")
    );
}

#[test]
fn a_quantiser_the_signal_barely_moves_is_flagged_as_not_white() {
    let lp = resonant_loop();
    let sensor = Source {
        name: "sensor".into(),
        path: Path::Sensor,
        spectrum: Spectrum::Shaped {
            sd: 0.002,
            c: vec![1.0],
            d: vec![1.0],
        },
    };
    let coarse = Source {
        name: "DAC".into(),
        path: Path::Actuator,
        spectrum: Spectrum::Quantization { lsb: 0.3 },
    };
    let b = budget(&lp, &[sensor.clone(), coarse]).unwrap();
    assert_eq!(b.doubtful.len(), 1, "{:?}", b.doubtful);
    assert_eq!(b.doubtful[0].0, "DAC");
    // A fine DAC under a command that moves by many of its steps is taken as white.
    let fine = Source {
        name: "DAC".into(),
        path: Path::Actuator,
        spectrum: Spectrum::Quantization { lsb: 1e-7 },
    };
    let b = budget(&lp, &[sensor, fine]).unwrap();
    assert!(
        b.doubtful.is_empty(),
        "{:?} (command {:.3e} V RMS)",
        b.doubtful,
        b.command_rms_v
    );
}

#[test]
fn a_sine_of_one_frequency_is_a_line_and_predict_gives_the_budgets_total() {
    let lp = resonant_loop();
    let sources = [
        Source {
            name: "sensor".into(),
            path: Path::Sensor,
            spectrum: Spectrum::Shaped {
                sd: 0.002,
                c: vec![1.0, 0.5793],
                d: vec![1.0, -0.4078],
            },
        },
        Source {
            name: "drawn sine".into(),
            path: Path::Stage,
            spectrum: Spectrum::RandomSine {
                band_hz: (0.3, 0.3),
                amplitude_mean: 0.04,
                amplitude_sd: 0.0,
            },
        },
    ];
    let b = budget(&lp, &sources).unwrap();
    let line = &b.sources[1];
    // All of its power at 0.3 Hz: the cumulative curve steps there to its RMS.
    let end = *line.cumulative_um.last().unwrap();
    assert!(
        (end / line.rms_um - 1.0).abs() < 1e-12,
        "{end} vs {}",
        line.rms_um
    );
    let below = b.freqs_hz.iter().position(|f| *f >= 0.3).unwrap();
    assert_eq!(line.cumulative_um[below - 1], 0.0);
    let p = predict(&lp, &sources).unwrap();
    assert!((p.total_rms_um - b.total_rms_um).abs() < 1e-15);
    assert!((p.command_rms_v - b.command_rms_v).abs() < 1e-15);
    assert_eq!(p.doubtful, b.doubtful);
}
