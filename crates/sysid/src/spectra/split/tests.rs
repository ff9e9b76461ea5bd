//! Tests of the split FFT.

use super::*;
use crate::signals::white_noise;
use crate::spectra::Window;

/// The split's output in row order is rustfft's FFT of the detrended, windowed
/// segment bit for bit (the sizes the split takes, the constant and linear trend).
#[test]
fn split_fft_is_rustfft_bit_for_bit() {
    for n in [1024usize, 2048, 4096, 8192, 16384] {
        let mut planner = rustfft::FftPlanner::new();
        let w = Window::Hann.coefficients(n);
        let Some(split) = Split8::new(n, &w, &mut planner) else {
            return; // no AVX + FMA here: the split is never used
        };
        let fft = planner.plan_fft_forward(n);
        let u = white_noise(n, 1.0, 3);
        let y: Vec<f64> = white_noise(n, 0.2, 4).iter().map(|e| e + 5.0).collect();
        let c = (n as f64 - 1.0) / 2.0;
        for t in [
            Trend {
                mu: 0.013,
                su: 0.0,
                my: 5.002,
                sy: 0.0,
            },
            Trend {
                mu: 0.013,
                su: 1e-4,
                my: 5.002,
                sy: -3e-5,
            },
        ] {
            let mut want: Vec<Complex64> = (0..n)
                .map(|k| {
                    let tk = k as f64 - c;
                    if t.su == 0.0 && t.sy == 0.0 {
                        Complex64::new((u[k] - t.mu) * w[k], (y[k] - t.my) * w[k])
                    } else {
                        Complex64::new(
                            (u[k] - t.mu - t.su * tk) * w[k],
                            (y[k] - t.my - t.sy * tk) * w[k],
                        )
                    }
                })
                .collect();
            fft.process(&mut want);
            let zero = Complex64::new(0.0, 0.0);
            let (mut buf, mut out) = (vec![zero; split.buf_len()], vec![zero; n]);
            let mut scratch = vec![zero; split.scratch_len()];
            split.transform((&u, &y), t, &mut buf, &mut out, &mut scratch);
            for k in 0..n {
                let got = out[k];
                assert!(
                    got.re.to_bits() == want[k].re.to_bits()
                        && got.im.to_bits() == want[k].im.to_bits(),
                    "n {n}, bin {k}: {got} vs {}",
                    want[k]
                );
            }
        }
    }
}

/// [`Order::Runs`] places the bins `0 ..= n/2` on `0 ..= n/2`, one each, for both
/// levels of the split.
#[test]
fn run_order_is_a_permutation() {
    for (n, shift) in [(1024usize, 3u32), (8192, 6)] {
        let order = Order::Runs {
            shift,
            half: n >> shift >> 1,
        };
        let mut seen = vec![false; n / 2 + 1];
        for k in 0..=n / 2 {
            let p = order.pos(k);
            assert!(!seen[p], "n {n}, bin {k}");
            seen[p] = true;
        }
        assert_eq!(order.pos(0), 0);
    }
}
