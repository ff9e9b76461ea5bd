use plant::Timebase;
use plant::hysteresis::{Creep, Hysteresis, PrandtlIshlinskii, loop_width};
use plant::signal::white_noise;

use super::*;

const TS: f64 = 20e-6;
const LO: f64 = -50.0;
const HI: f64 = 500.0;

/// A triangle of `freq_hz` between `center - amp` and `center + amp`, `n` samples.
fn triangle(n: usize, freq_hz: f64, center: f64, amp: &dyn Fn(f64) -> f64) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let t = k as f64 * TS;
            let phase = (t * freq_hz).fract();
            // 0 -> +1 -> -1 -> 0 over one period.
            let tri = if phase < 0.25 {
                4.0 * phase
            } else if phase < 0.75 {
                2.0 - 4.0 * phase
            } else {
                4.0 * phase - 4.0
            };
            center + amp(t) * tri
        })
        .collect()
}

/// A Prandtl-Ishlinskii model on another grid than the fit's (20 plays), with `a_0`
/// set by bisection so that its major loop over the range is `percent` of its span.
fn truth_with_width(percent: f64) -> Hysteresis {
    let r = PrandtlIshlinskii::uniform_thresholds(HI - LO, 20);
    let tail: Vec<f64> = (1..20).map(|i| 0.08 * (-(i as f64) / 6.0).exp()).collect();
    let make = |a0: f64| {
        let mut a = vec![a0];
        a.extend(&tail);
        Hysteresis::classical(PrandtlIshlinskii::new(r.clone(), a).unwrap())
    };
    let width = |a0: f64| {
        let (w, s) = loop_width(&make(a0), LO, HI, 2048);
        100.0 * w / s
    };
    let (mut lo, mut hi) = (1e-3_f64, 100.0_f64);
    for _ in 0..80 {
        let mid = (lo * hi).sqrt();
        if width(mid) > percent {
            lo = mid
        } else {
            hi = mid
        }
    }
    make(lo)
}

/// The synthetic actuator of issue 14: hysteresis and creep in front of the thesis
/// dynamics (Box-Jenkins B/F of Eq 3.12), output noise of 0.1 % of the stroke.
fn actuator(h: &Hysteresis) -> (PolyModel, impl Fn(&[f64], u64) -> Vec<f64> + '_) {
    let g = PolyModel::thesis_eq_3_12();
    let g2 = g.clone();
    let run = move |v: &[f64], seed: u64| {
        let y = g2.simulate(&h.apply(v));
        let span = 550.0 * 0.0466;
        y.iter()
            .zip(white_noise(y.len(), 1e-3 * span, seed))
            .map(|(a, e)| a + e)
            .collect()
    };
    (g, run)
}

/// 2 s at 50 kHz: a 5 Hz triangle decaying from the whole range to a fifth of it.
fn excitation() -> Vec<f64> {
    let center = 0.5 * (LO + HI);
    triangle(100_000, 5.0, center, &|t| 0.5 * (HI - LO) * (1.0 - 0.4 * t))
}

#[test]
fn the_loop_width_of_a_synthetic_actuator_is_recovered_within_1_percent_of_range() {
    let mut truth = truth_with_width(15.0);
    truth.creep = Some(Creep::new(vec![0.05, 0.5], vec![0.02, 0.03], TS).unwrap());
    let (true_w, true_s) = loop_width(&truth, LO, HI, 4096);
    let true_percent = 100.0 * true_w / true_s;
    assert!((true_percent - 15.0).abs() < 0.01, "{true_percent}");
    let (g, run) = actuator(&truth);
    let v = excitation();
    let y = run(&v, 7);
    let data = IoData::new(v, y, Timebase::discrete(TS).unwrap()).unwrap();
    let opts = HysteresisOptions {
        creep_taus_s: vec![0.05, 0.5],
        range_v: Some((LO, HI)),
        ..Default::default()
    };
    let fit = identify(&data, Some(&g), &opts).unwrap();
    assert!(
        (fit.loop_width_percent - true_percent).abs() < 1.0,
        "identified {:.3} % against {true_percent:.3} %",
        fit.loop_width_percent
    );
    assert!(fit.fit_percent > 99.0, "{}", fit.fit_percent);
    fit.model.check_invertible(LO, HI).unwrap();
}

/// The DC gain of the thesis BJ model (um/V).
fn dc(g: &PolyModel) -> f64 {
    let b: f64 = g.b.iter().sum();
    let f: f64 = g.f.iter().sum();
    b / f
}

/// Peak tracking error (in % of the output range) of a 10 Hz triangle over 80 % of
/// the actuator's output range, driven open loop by `drive` (desired position ->
/// voltage).
fn triangle_error(
    truth: &dyn Fn(&[f64]) -> Vec<f64>,
    g: &PolyModel,
    drive: &mut dyn FnMut(&[f64]) -> Vec<f64>,
) -> f64 {
    let k = dc(g);
    // The output range: the effective voltage over a full-range triangle, through G(1).
    let w = truth(&excitation());
    let (wmin, wmax) = w
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let range = (k * (wmax - wmin)).abs();
    let center = 0.5 * k * (wmin + wmax);
    let desired = triangle(25_000, 10.0, center, &|_| 0.4 * range);
    let v = drive(&desired);
    let y = g.simulate(&truth(&v));
    // Score the second half (one full period after the first).
    let worst = desired[12_500..]
        .iter()
        .zip(&y[12_500..])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    100.0 * worst / range
}

#[test]
fn the_identified_inverse_tracks_a_10hz_triangle_open_loop_within_1_percent() {
    let truth = truth_with_width(15.0);
    let (g, run) = actuator(&truth);
    let v = excitation();
    let y = run(&v, 11);
    let data = IoData::new(v.clone(), y.clone(), Timebase::discrete(TS).unwrap()).unwrap();
    let fit = identify(
        &data,
        Some(&g),
        &HysteresisOptions {
            range_v: Some((LO, HI)),
            ..Default::default()
        },
    )
    .unwrap();
    let k = dc(&g);
    let mut inverse = fit.model.inverse(LO, HI).unwrap();
    let with = triangle_error(&|v| truth.apply(v), &g, &mut |d| {
        inverse.apply(&d.iter().map(|x| x / k).collect::<Vec<_>>())
    });
    assert_eq!(inverse.saturated(), 0);
    // Without: the best affine voltage-to-position map of the same record.
    let (slope, icpt) = affine(&v, &y);
    let without = triangle_error(&|v| truth.apply(v), &g, &mut |d| {
        d.iter().map(|x| (x - icpt) / slope).collect()
    });
    assert!(with < 1.0, "with the inverse: {with:.3} % of range");
    assert!(
        without > 5.0 * with,
        "without {without:.3} %, with {with:.3} %"
    );
    eprintln!("10 Hz triangle, peak error: {without:.2} % without, {with:.3} % with the inverse");
}

/// Bouc-Wen hysteresis (another family than the plays): `w = v - h`,
/// `dh = alpha dv - beta |dv| h - gamma dv |h|`, integrated per sample.
fn bouc_wen(v: &[f64]) -> Vec<f64> {
    let (alpha, beta, gamma) = (0.6, 0.012, 0.004);
    let mut h = 0.0;
    let mut prev = 0.0;
    v.iter()
        .map(|&x| {
            let dv = x - prev;
            h += alpha * dv - beta * dv.abs() * h - gamma * dv * h.abs();
            prev = x;
            x - h
        })
        .collect()
}

#[test]
fn a_plays_inverse_identified_on_bouc_wen_hysteresis_cuts_the_triangle_error_5_times() {
    let g = PolyModel::thesis_eq_3_12();
    let v = excitation();
    let w = bouc_wen(&v);
    let (bw, bs) = {
        let full = triangle(100_000, 5.0, 225.0, &|_| 275.0);
        let out = bouc_wen(&full);
        // Width of the last period's loop at mid-range, as a figure for the note.
        let n = full.len();
        let mid = |up: bool| {
            (n - 20_000..n)
                .filter(|&k| (full[k] - 225.0).abs() < 1.0 && ((full[k] > full[k - 1]) == up))
                .map(|k| out[k])
                .next()
                .unwrap()
        };
        (
            mid(false) - mid(true),
            out.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                - out.iter().cloned().fold(f64::INFINITY, f64::min),
        )
    };
    let y: Vec<f64> = g
        .simulate(&w)
        .iter()
        .zip(white_noise(v.len(), 1e-3 * 550.0 * 0.0466, 5))
        .map(|(a, e)| a + e)
        .collect();
    let data = IoData::new(v.clone(), y.clone(), Timebase::discrete(TS).unwrap()).unwrap();
    let opts = HysteresisOptions {
        poly_degree: 3,
        range_v: Some((LO, HI)),
        ..Default::default()
    };
    let fit = identify(&data, Some(&g), &opts).unwrap();
    let k = dc(&g);
    let mut inverse = fit.model.inverse(LO, HI).unwrap();
    let with = triangle_error(&bouc_wen, &g, &mut |d| {
        inverse.apply(&d.iter().map(|x| x / k).collect::<Vec<_>>())
    });
    let (slope, icpt) = affine(&v, &y);
    let without = triangle_error(&bouc_wen, &g, &mut |d| {
        d.iter().map(|x| (x - icpt) / slope).collect()
    });
    eprintln!(
        "Bouc-Wen (loop {:.1} % of span at mid-range): peak error {without:.2} % without, {with:.3} % with the plays' inverse",
        100.0 * bw / bs
    );
    assert!(
        without > 5.0 * with,
        "without {without:.3} %, with {with:.3} %"
    );
}

/// Least-squares `y = slope v + icpt`.
fn affine(v: &[f64], y: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let (mv, my) = (v.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = v.iter().zip(y).map(|(a, b)| (a - mv) * (b - my)).sum();
    let sxx: f64 = v.iter().map(|a| (a - mv) * (a - mv)).sum();
    (sxy / sxx, my - sxy / sxx * mv)
}

#[test]
fn impossible_options_are_refused_with_their_name() {
    let v: Vec<f64> = (0..1000).map(|k| (k as f64 * 0.01).sin()).collect();
    let data = IoData::new(v.clone(), v, Timebase::discrete(TS).unwrap()).unwrap();
    let err = |o: HysteresisOptions| identify(&data, None, &o).unwrap_err().to_string();
    assert!(
        err(HysteresisOptions {
            plays: 0,
            ..Default::default()
        })
        .contains("plays")
    );
    assert!(
        err(HysteresisOptions {
            poly_degree: 4,
            ..Default::default()
        })
        .contains("poly_degree")
    );
    assert!(
        err(HysteresisOptions {
            plays: 150,
            ..Default::default()
        })
        .contains("too short")
    );
    let flat = IoData::new(
        vec![1.0; 1000],
        vec![0.0; 1000],
        Timebase::discrete(TS).unwrap(),
    )
    .unwrap();
    let e = identify(&flat, None, &HysteresisOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("range"), "{e}");
}

#[test]
fn the_weights_meet_the_optimality_conditions_of_non_negative_least_squares() {
    // KKT of min |Phi a - y|^2, a >= 0 (a_0 >= eps): the gradient Phi^T (Phi a - y)
    // vanishes on the free weights and is non-negative on those held at their bound.
    let truth = truth_with_width(12.0);
    let v = excitation();
    let w = truth.apply(&v);
    let y: Vec<f64> = w
        .iter()
        .zip(white_noise(w.len(), 0.5, 3))
        .map(|(a, e)| a + e)
        .collect();
    let data = IoData::new(v.clone(), y.clone(), Timebase::discrete(TS).unwrap()).unwrap();
    let opts = HysteresisOptions {
        range_v: Some((LO, HI)),
        ..Default::default()
    };
    let fit = identify(&data, None, &opts).unwrap();
    let thresholds = fit.model.pi.thresholds().to_vec();
    let cols = regressors(&v, &thresholds, 0, None, &|x| x);
    let mut theta = fit.model.pi.weights().to_vec();
    theta.push(fit.model.offset);
    let resid: Vec<f64> = (0..y.len())
        .map(|k| cols.iter().zip(&theta).map(|(c, t)| c[k] * t).sum::<f64>() - y[k])
        .collect();
    let n = y.len() as f64;
    for (i, c) in cols.iter().enumerate() {
        let norm = (c.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        let rnorm = (resid.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        // The gradient, scaled to a correlation between the regressor and the residual.
        let grad = c.iter().zip(&resid).map(|(a, b)| a * b).sum::<f64>() / n / (norm * rnorm);
        let at_bound = i < thresholds.len() && theta[i] < 1e-6;
        if at_bound {
            assert!(
                grad > -1e-5,
                "weight {i} at its bound with gradient {grad:.3e}"
            );
        } else {
            assert!(grad.abs() < 1e-5, "free parameter {i}: gradient {grad:.3e}");
        }
    }
}
