//! Tests of the Welch estimate.

use super::*;
use crate::iddata::io;
use crate::signals::white_noise;

#[test]
fn identity_system_has_unit_response_and_coherence() {
    let u = white_noise(1 << 14, 1.0, 5);
    let s = welch(
        &io(&u, &u, 1e-3),
        &WelchOptions {
            nperseg: 512,
            ..Default::default()
        },
    )
    .unwrap();
    for k in 1..s.frf.h.len() {
        assert!((s.frf.h[k] - 1.0).norm() < 1e-12);
        assert!((s.h2[k] - 1.0).norm() < 1e-12);
        assert!((s.frf.coherence.as_ref().unwrap()[k] - 1.0).abs() < 1e-12);
    }
    assert_eq!(s.segments, (16384 - 512) / 256 + 1);
}

#[test]
fn spectra_equal_a_direct_dft_of_each_segment() {
    // Brute force: each Hann-windowed, mean-removed segment transformed by the DFT
    // sum of its own, U and Y separately; the packed-FFT sums must agree for every
    // bin (both parities of the paired bins, Nyquist included).
    let (n, nseg) = (64usize, 9usize);
    let len = n / 2 * (nseg + 1);
    let u = white_noise(len, 1.0, 7);
    let e = white_noise(len, 0.3, 8);
    let y: Vec<f64> = (0..len)
        .map(|t| 0.5 * u[t] + if t > 0 { 0.3 * u[t - 1] } else { 0.0 } + e[t] + 2.0)
        .collect();
    let fs = 1000.0;
    let s = welch(
        &io(&u, &y, 1.0 / fs),
        &WelchOptions {
            nperseg: n,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(s.segments, nseg);
    let w = Window::Hann.coefficients(n);
    let nf = n / 2 + 1;
    let (mut puu, mut pyy) = (vec![0.0; nf], vec![0.0; nf]);
    let mut pyu = vec![Complex64::new(0.0, 0.0); nf];
    for g in 0..nseg {
        let seg = |x: &[f64]| {
            let x = &x[g * n / 2..g * n / 2 + n];
            let m = x.iter().sum::<f64>() / n as f64;
            (0..nf)
                .map(|k| {
                    (0..n)
                        .map(|t| {
                            let ph = -2.0 * PI * (k * t) as f64 / n as f64;
                            Complex64::from_polar((x[t] - m) * w[t], ph)
                        })
                        .sum::<Complex64>()
                })
                .collect::<Vec<_>>()
        };
        let (uk, yk) = (seg(&u), seg(&y));
        for k in 0..nf {
            puu[k] += uk[k].norm_sqr();
            pyy[k] += yk[k].norm_sqr();
            pyu[k] += uk[k].conj() * yk[k];
        }
    }
    let s2: f64 = w.iter().map(|v| v * v).sum();
    for k in 0..nf {
        let c = if k == 0 || k == n / 2 { 1.0 } else { 2.0 } / (fs * s2 * nseg as f64);
        let tol = 1e-12 * puu[k].max(pyy[k]).max(1.0) * c;
        assert!((s.puu[k] - c * puu[k]).abs() < tol, "Puu bin {k}");
        assert!((s.pyy[k] - c * pyy[k]).abs() < tol, "Pyy bin {k}");
        assert!((s.pyu[k] - c * pyu[k]).norm() < tol, "Pyu bin {k}");
    }
}

#[test]
fn non_finite_samples_are_refused_with_their_index() {
    // 1000 samples, segments of 256 overlapping by 128: samples 896.. are in no
    // segment (the finiteness check there is separate from the segment pass).
    let u = white_noise(1000, 1.0, 3);
    let opts = WelchOptions {
        nperseg: 256,
        ..Default::default()
    };
    for detrend in [Detrend::Mean, Detrend::Linear, Detrend::None] {
        let opts = WelchOptions {
            detrend,
            ..opts.clone()
        };
        for (at, bad) in [
            (5, f64::NAN),
            (500, f64::INFINITY),
            (990, f64::NEG_INFINITY),
        ] {
            let mut y = u.clone();
            y[at] = bad;
            match Welch::new(opts.clone())
                .estimate_slices(&u, &y, 1.0)
                .unwrap_err()
            {
                SysidError::NonFinite { what, index } => {
                    assert_eq!((what, index), ("output", at), "{detrend:?}")
                }
                e => panic!("{detrend:?}, {at}: {e}"),
            }
            match Welch::new(opts.clone())
                .estimate_slices(&y, &u, 1.0)
                .unwrap_err()
            {
                SysidError::NonFinite { what, index } => {
                    assert_eq!((what, index), ("input", at), "{detrend:?}")
                }
                e => panic!("{detrend:?}, {at}: {e}"),
            }
        }
    }
}

#[test]
fn record_shorter_than_a_segment_is_refused() {
    let u = vec![1.0; 100];
    let e = welch(&io(&u, &u, 1.0), &WelchOptions::default()).unwrap_err();
    assert!(matches!(e, SysidError::TooShort { .. }), "{e}");
}

/// The bits of every spectrum and of the peaks' prominences.
fn bits(s: &Spectra) -> Vec<u64> {
    let c = |v: &[Complex64]| v.iter().flat_map(|z| [z.re, z.im]).collect::<Vec<f64>>();
    s.puu
        .iter()
        .chain(&s.pyy)
        .chain(&c(&s.pyu))
        .chain(&c(&s.h2))
        .chain(&c(&s.frf.h))
        .chain(s.frf.coherence.as_ref().unwrap())
        .chain(
            s.resonances
                .iter()
                .chain(&s.antiresonances)
                .map(|p| &p.prominence_db),
        )
        .map(|v| v.to_bits())
        .collect()
}

#[test]
fn the_split_fft_gives_the_bits_of_the_plain_one() {
    // split.rs (the FFT's last radix-8 step fused with the window, bins paired in row
    // order) against rustfft's whole FFT and the natural order, for every detrend and
    // window, on one thread and on several (stolen segments included).
    // 1024: one level of the split; 8192: two.
    for (n, segments) in [(1024usize, 40usize), (8192, 19)] {
        split_gives_the_plain_bits(n, segments);
    }
}

fn split_gives_the_plain_bits(n: usize, segments: usize) {
    let len = n / 2 * segments + 33;
    let u = white_noise(len, 1.0, 41);
    let y: Vec<f64> = white_noise(len, 0.3, 42)
        .iter()
        .zip(&u)
        .map(|(e, u)| 0.6 * u + e + 40.0)
        .collect();
    for (window, detrend, noverlap) in [
        (Window::Hann, Detrend::Mean, None),
        (Window::Hann, Detrend::Mean, Some(3 * n / 4)),
        (Window::Hamming, Detrend::Linear, None),
        (Window::Rectangular, Detrend::None, Some(n / 10)),
    ] {
        let opts = WelchOptions {
            nperseg: n,
            noverlap,
            window,
            detrend,
            ..Default::default()
        };
        let mut w = Welch::new(opts.clone());
        if w.split.is_none() {
            return; // no AVX + FMA: the split is never used
        }
        let mut plain = Welch::new(opts);
        plain.split = None;
        let want = plain
            .estimate_on(&u, &y, 1e3, |_| crate::par::Team::alone())
            .unwrap();
        for threads in [1, 2, 3, 5] {
            let s = w
                .estimate_on(&u, &y, 1e3, |_| crate::par::Team::scoped(threads))
                .unwrap();
            assert!(
                bits(&s) == bits(&want),
                "n {n}, {window:?} {detrend:?} {noverlap:?}, {threads} threads"
            );
            assert_eq!(s.low_coherence, want.low_coherence);
        }
    }
}

#[test]
fn spectra_do_not_depend_on_the_thread_count() {
    // 61 segments: 8 groups, the last of 5; any split between the front and the back
    // threads, and bin ranges of every size, give the same bits.
    let (n, nseg) = (256usize, 61usize);
    let len = n / 2 * (nseg + 1) + 77;
    let u = white_noise(len, 1.0, 21);
    let e = white_noise(len, 0.2, 22);
    let y: Vec<f64> = (0..len)
        .map(|t| 0.7 * u[t] - if t > 1 { 0.4 * u[t - 2] } else { 0.0 } + e[t] + 0.5)
        .collect();
    let opts = WelchOptions {
        nperseg: n,
        ..Default::default()
    };
    let mut w = Welch::new(opts);
    let one = w
        .estimate_on(&u, &y, 1e3, |_| crate::par::Team::alone())
        .unwrap();
    assert_eq!(one.segments, nseg);
    // Scoped teams of any size, and the pool's own.
    let pool = w.estimate_on(&u, &y, 1e3, crate::par::team).unwrap();
    assert_eq!(bits(&pool), bits(&one), "the pool's team");
    for threads in [2, 3, 4, 7, 64] {
        let s = w
            .estimate_on(&u, &y, 1e3, |_| crate::par::Team::scoped(threads))
            .unwrap();
        assert_eq!(bits(&s), bits(&one), "{threads} threads");
        assert_eq!(s.low_coherence, one.low_coherence);
    }
}
