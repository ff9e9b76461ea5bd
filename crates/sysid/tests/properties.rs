//! Property tests with a fixed seed (STYLE.md: invariants at many sizes).

#![allow(clippy::needless_range_loop)]

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

use plant::Timebase;
use sysid::IoData;
use sysid::arx::arx;
use sysid::lsq::QrAccumulator;
use sysid::model::{PolyModel, Structure};
use sysid::pem::{PemOptions, oe};
use sysid::signals::white_noise;
use sysid::spectra::{Detrend, WelchOptions, Window, welch};

/// A record of copies of `u` and `y` sampled every `ts_s` seconds.
fn rec(u: &[f64], y: &[f64], ts_s: f64) -> IoData {
    IoData::new(u.to_vec(), y.to_vec(), Timebase::Discrete { ts_s }).expect("a valid record")
}
fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(0x5eed_2026),
        failure_persistence: None,
        ..Config::default()
    }
}

/// A stable monic polynomial from roots of magnitude < 0.95 (real or a pair).
fn stable_poly(order: usize, r: &[f64], ang: &[f64]) -> Vec<f64> {
    let mut roots = Vec::new();
    let mut i = 0;
    while roots.len() < order {
        let m = 0.2 + 0.75 * r[i];
        if order - roots.len() >= 2 {
            let z = num_complex::Complex64::from_polar(m, 0.2 + 2.5 * ang[i]);
            roots.push(z);
            roots.push(z.conj());
        } else {
            roots.push(num_complex::Complex64::new(
                m * (2.0 * ang[i] - 1.0).signum(),
                0.0,
            ));
        }
        i += 1;
    }
    plant::poly::from_roots(&roots)
}

proptest! {
    #![proptest_config(config(24))]

    #[test]
    fn y_equal_k_u_gives_h_k_and_unit_coherence(
        log2_seg in 5usize..10,
        overlap_frac in 0.0f64..0.9,
        window in prop_oneof![Just(Window::Hann), Just(Window::Hamming), Just(Window::Rectangular)],
        detrend in prop_oneof![Just(Detrend::None), Just(Detrend::Mean), Just(Detrend::Linear)],
        k in -5.0f64..5.0,
        seed in 0u64..1000,
    ) {
        prop_assume!(k.abs() > 1e-3);
        let nperseg = 1 << log2_seg;
        let u = white_noise(4 * nperseg + 7, 1.0, seed);
        let y: Vec<f64> = u.iter().map(|v| k * v).collect();
        let opts = WelchOptions {
            nperseg,
            noverlap: Some((overlap_frac * nperseg as f64) as usize),
            window,
            detrend,
            ..Default::default()
        };
        let s = welch(&rec(&u, &y, 0.01), &opts).unwrap();
        let coh = s.frf.coherence.as_ref().unwrap();
        for i in 0..s.frf.h.len() {
            // Bins without input power (DC after detrending) carry no estimate.
            if s.frf.h[i] == num_complex::Complex64::new(0.0, 0.0) && coh[i] == 0.0 { continue; }
            prop_assert!((s.frf.h[i] - k).norm() < 1e-9 * k.abs(), "bin {}: {}", i, s.frf.h[i]);
            prop_assert!((coh[i] - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn block_qr_keeps_the_gram_matrix(m in 1usize..700, n in 1usize..12, seed in 0u64..1000) {
        let a = white_noise(m * n, 1.0, seed);
        let mut acc = QrAccumulator::new(n);
        for i in 0..m {
            acc.push_row(&a[i * n..(i + 1) * n]);
        }
        let t = acc.finish();
        for i in 0..n {
            for j in 0..n {
                let g: f64 = (0..m).map(|k| a[k * n + i] * a[k * n + j]).sum();
                let rr: f64 = (0..n).map(|k| t.at(k, i) * t.at(k, j)).sum();
                prop_assert!((g - rr).abs() < 1e-9 * (1.0 + g.abs()));
            }
            for k in i + 1..n {
                prop_assert_eq!(t.at(k, i), 0.0);
            }
        }
    }

    #[test]
    fn noise_free_arx_is_recovered(
        na in 1usize..5, nb in 1usize..5, nk in 0usize..3,
        r in prop::collection::vec(0.0f64..1.0, 4),
        ang in prop::collection::vec(0.0f64..1.0, 4),
        b in prop::collection::vec(-1.0f64..1.0, 4),
        seed in 0u64..1000,
    ) {
        let a = stable_poly(na, &r, &ang);
        let mut bb = b[..nb].to_vec();
        bb[0] += 2.0_f64.copysign(bb[0]); // keep b1 away from zero
        let truth = PolyModel::new(Structure::Arx, &a[1..], &bb, &[], &[], &[], nk, 1.0);
        let u = white_noise(3000, 1.0, seed);
        let y = truth.simulate(&u);
        let fit = arx(&rec(&u, &y, 1.0), na, nb, nk).unwrap();
        let (p, q) = (fit.model.params(), truth.params());
        let err = p.iter().zip(&q).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
            / q.iter().map(|x| x * x).sum::<f64>().sqrt();
        prop_assert!(err < 1e-6, "relative error {}", err);
    }
}

proptest! {
    #![proptest_config(config(12))]

    #[test]
    fn noise_free_oe_is_recovered(
        nf in 1usize..5, nb in 1usize..4,
        r in prop::collection::vec(0.0f64..1.0, 4),
        ang in prop::collection::vec(0.0f64..1.0, 4),
        b in prop::collection::vec(-1.0f64..1.0, 4),
        seed in 0u64..1000,
    ) {
        let f = stable_poly(nf, &r, &ang);
        let mut bb = b[..nb].to_vec();
        bb[0] += 2.0_f64.copysign(bb[0]);
        let truth = PolyModel::new(Structure::Oe, &[], &bb, &[], &[], &f[1..], 1, 1.0);
        let u = white_noise(4000, 1.0, seed);
        let y = truth.simulate(&u);
        let fit = oe(&rec(&u, &y, 1.0), nb, nf, 1, &PemOptions::default()).unwrap();
        let (p, q) = (fit.model.params(), truth.params());
        let err = p.iter().zip(&q).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
            / q.iter().map(|x| x * x).sum::<f64>().sqrt();
        prop_assert!(err < 1e-6, "relative error {} status {:?}", err, fit.status);
    }
}
