use super::*;
use crate::signal::Rng;

/// A random walk with decaying swings, to leave the plays in every kind of memory.
fn wander(seed: u64, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    let mut v = 0.0_f64;
    let mut dir = 1.0;
    (0..n)
        .map(|_| {
            if rng.uniform() < 0.01 {
                dir = -dir;
            }
            v = (v + dir * (hi - lo) * 0.004 * rng.uniform()).clamp(lo, hi);
            v
        })
        .collect()
}

fn random_pi(rng: &mut Rng, n: usize, span: f64) -> PrandtlIshlinskii {
    let r = PrandtlIshlinskii::uniform_thresholds(span, n);
    let a = (0..n)
        .map(|i| {
            if i == 0 {
                0.3 + rng.uniform()
            } else {
                0.2 * rng.uniform()
            }
        })
        .collect();
    PrandtlIshlinskii::new(r, a).unwrap()
}

#[test]
fn a_play_follows_the_input_at_most_its_threshold_behind() {
    let v = [0.0, 1.0, 3.0, 2.5, 1.0, -2.0, -1.5];
    let mut z = 0.0;
    let out: Vec<f64> = v
        .iter()
        .map(|&x| {
            z = play(1.0, z, x);
            z
        })
        .collect();
    // Up to 3 (out = v - 1), back within the dead band (out stays 2), down (v + 1).
    assert_eq!(out, vec![0.0, 0.0, 2.0, 2.0, 2.0, -1.0, -1.0]);
}

#[test]
fn the_closed_form_inverse_undoes_the_model_to_1e_9_of_the_range() {
    let mut rng = Rng::new(14);
    let (lo, hi) = (-50.0, 500.0);
    for n in [1, 2, 5, 10, 20] {
        let pi = random_pi(&mut rng, n, hi - lo);
        let inv = pi.inverse();
        let v = wander(n as u64, 20_000, lo, hi);
        let w = pi.apply(&v);
        let back = inv.apply(&w);
        let worst = v
            .iter()
            .zip(&back)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9 * (hi - lo), "n = {n}: {worst}");
        // And the other way round: the model undoes its inverse.
        let v2 = pi.apply(&inv.apply(&v));
        let worst2 = v
            .iter()
            .zip(&v2)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst2 < 1e-9 * (hi - lo), "n = {n}: {worst2}");
    }
}

#[test]
fn the_inverse_of_the_inverse_is_the_model() {
    let mut rng = Rng::new(3);
    let pi = random_pi(&mut rng, 8, 550.0);
    let back = pi.inverse().inverse();
    for (a, b) in pi.thresholds().iter().zip(back.thresholds()) {
        assert!((a - b).abs() < 1e-12 * 550.0);
    }
    for (a, b) in pi.weights().iter().zip(back.weights()) {
        assert!((a - b).abs() < 1e-12);
    }
}

#[test]
fn the_inverse_state_maps_memory_to_memory() {
    let mut rng = Rng::new(5);
    let pi = random_pi(&mut rng, 6, 100.0);
    let v = wander(9, 3000, -20.0, 80.0);
    let mut z = vec![0.0; pi.len()];
    let mut w_last = 0.0;
    for &x in &v {
        w_last = pi.step(&mut z, x);
    }
    // The inverse started from the mapped memory continues where the model is.
    let inv = pi.inverse();
    let mut zi = pi.inverse_state(&z);
    let cont = wander(10, 2000, -20.0, 80.0);
    let mut zm = z.clone();
    for &x in &cont {
        let w = pi.step(&mut zm, x);
        let back = inv.step(&mut zi, w);
        assert!((back - x).abs() < 1e-9 * 100.0, "{back} vs {x}");
    }
    assert!(w_last.is_finite());
}

#[test]
fn the_sample_by_sample_inverse_agrees_with_the_closed_form() {
    let mut rng = Rng::new(21);
    let pi = random_pi(&mut rng, 12, 550.0);
    let h = Hysteresis::classical(pi.clone());
    let w = pi.apply(&wander(2, 10_000, -50.0, 500.0));
    let by_solve = h.inverse(-1e4, 1e4).unwrap().apply(&w);
    let closed = pi.inverse().apply(&w);
    let worst = by_solve
        .iter()
        .zip(&closed)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9 * 550.0, "{worst}");
}

#[test]
fn the_generalised_model_with_creep_is_inverted_exactly() {
    let mut rng = Rng::new(8);
    let h = Hysteresis {
        pi: random_pi(&mut rng, 10, 550.0),
        poly: vec![0.1, 4e-4, -4e-7],
        offset: 2.0,
        creep: Some(Creep::new(vec![0.01, 0.1, 1.0], vec![0.02, 0.02, 0.03], 20e-6).unwrap()),
    };
    h.check_invertible(-50.0, 500.0).unwrap();
    let v = wander(4, 50_000, -50.0, 500.0);
    let w = h.apply(&v);
    let mut inv = h.inverse(-50.0, 500.0).unwrap();
    let back = inv.apply(&w);
    let worst = v
        .iter()
        .zip(&back)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9 * 550.0, "{worst}");
    assert_eq!(inv.saturated(), 0);
}

#[test]
fn an_output_out_of_reach_saturates_at_the_limits_and_is_counted() {
    let pi = PrandtlIshlinskii::new(vec![0.0], vec![1.0]).unwrap();
    let h = Hysteresis::classical(pi);
    let mut inv = h.inverse(-50.0, 500.0).unwrap();
    assert_eq!(inv.step(100.0), 100.0);
    assert_eq!(inv.step(900.0), 500.0);
    assert_eq!(inv.step(-80.0), -50.0);
    assert_eq!(inv.saturated(), 2);
}

#[test]
fn loop_width_of_plays_is_twice_their_weighted_thresholds() {
    // Plays of thresholds below a quarter of the span are all moving at mid-range on
    // both branches: the width there is sum 2 a_i r_i.
    let pi = PrandtlIshlinskii::new(vec![0.0, 10.0, 30.0], vec![1.0, 0.5, 0.25]).unwrap();
    let h = Hysteresis::classical(pi);
    let (width, span) = loop_width(&h, -50.0, 500.0, 2000);
    let expected = 2.0 * (0.5 * 10.0 + 0.25 * 30.0);
    assert!((width - expected).abs() < 1e-9, "{width} vs {expected}");
    // From sum a_i (lo + r_i) at the bottom to sum a_i (hi - r_i) at the top.
    let expected_span = 1.75 * 550.0 - 2.0 * (0.5 * 10.0 + 0.25 * 30.0);
    assert!((span - expected_span).abs() < 1e-9, "{span}");
}

#[test]
fn a_falling_output_map_is_refused_as_not_invertible() {
    let pi = PrandtlIshlinskii::new(vec![0.0, 5.0], vec![0.1, 0.5]).unwrap();
    let h = Hysteresis {
        poly: vec![0.0, -1e-3],
        ..Hysteresis::classical(pi)
    };
    // a0 + p'(v) = 0.1 - 2e-3 v < 0 for v > 50 V.
    let err = h.check_invertible(-50.0, 500.0).unwrap_err().to_string();
    assert!(err.contains("not invertible"), "{err}");
    assert!(h.check_invertible(-10.0, 40.0).is_ok());
    let bad = PrandtlIshlinskii::new(vec![0.0, 1.0], vec![1.0, -2.0]);
    assert!(bad.unwrap_err().to_string().contains("partial sum"));
}

#[test]
fn a_scaled_model_scales_the_output_and_refuses_a_bad_factor() {
    let h = Hysteresis {
        pi: PrandtlIshlinskii::new(vec![0.0, 20.0, 40.0], vec![0.6, 0.1, 0.05]).unwrap(),
        poly: vec![0.01, 1e-5],
        offset: 1.5,
        creep: Some(Creep::new(vec![0.05, 0.5], vec![0.02, 0.03], 20e-6).unwrap()),
    };
    let v = wander(7, 5000, -50.0, 500.0);
    let (a, b) = (h.apply(&v), h.scaled(0.04).unwrap().apply(&v));
    for (x, y) in a.iter().zip(&b) {
        assert!((0.04 * x - y).abs() < 1e-12 * 550.0, "{x} {y}");
    }
    for c in [0.0, -1.0, f64::NAN] {
        assert!(h.scaled(c).is_err(), "{c}");
    }
}
