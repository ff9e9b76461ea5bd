//! Wall and process CPU per call of the Welch estimate and the tf fit on the bench's
//! 2^19-sample record (CPU time is what to compare on a shared machine).
//! `cargo run --release -p sysid --example welch_cpu [-- welch|tf|fft|fftparts|nodetrend|digest [iterations]]`
//! (`digest` prints hashes of the bits of the spectra and fits, to compare two builds;
//! `fftparts`: rustfft's 8192-point FFT against its 1024-point rows alone; the record
//! is `2^WELCH_CPU_LOG2N` samples, default 2^19).

use std::time::Instant;

use plant::Timebase;
use sysid::IoData;
use sysid::model::PolyModel;
use sysid::signals::{Sweep, chirp, white_noise};
use sysid::spectra::{Welch, WelchOptions};
use sysid::tffit::{TfFitOptions, tffit};

/// Process CPU (user + system, all threads) in seconds, from /proc/self/stat.
fn cpu_s() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = s.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = after.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // Fields 14 and 15 (utime, stime) are the 12th and 13th after the command name.
    (tick(11) + tick(12)) / 100.0
}

fn time(what: &str, iters: usize, mut f: impl FnMut()) {
    f();
    let (w0, c0) = (Instant::now(), cpu_s());
    for _ in 0..iters {
        f();
    }
    let (w, c) = (w0.elapsed().as_secs_f64(), cpu_s() - c0);
    println!(
        "{what}: {iters} calls, wall {:.3} ms/call, CPU {:.3} ms/call",
        1e3 * w / iters as f64,
        1e3 * c / iters as f64
    );
}

/// FNV-1a over the bits of `v` (to compare results bit for bit before and after).
fn digest(v: impl IntoIterator<Item = f64>) -> u64 {
    v.into_iter().fold(0xcbf2_9ce4_8422_2325u64, |h, x| {
        (h ^ x.to_bits()).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn c(v: &[num_complex::Complex64]) -> impl Iterator<Item = f64> + '_ {
    v.iter().flat_map(|z| [z.re, z.im])
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map_or("all", |s| s.as_str());
    let iters: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(400);
    let truth = PolyModel::thesis_eq_3_12();
    // `WELCH_CPU_LOG2N` (default 19): the record length, as a power of two.
    let log2n = std::env::var("WELCH_CPU_LOG2N")
        .ok()
        .and_then(|v| v.parse().ok());
    let n = 1usize << log2n.unwrap_or(19);
    let u = chirp(n, 20e-6, 100.0, 10e3, 6.0, Sweep::Linear).unwrap();
    let y = truth.simulate_with_noise(&u, &white_noise(n, 0.098, 11));
    let data = IoData::new(u, y, Timebase::discrete(20e-6).unwrap()).unwrap();
    let mut welch = Welch::new(WelchOptions::default());
    if which == "all" || which == "welch" {
        time("welch", iters, || {
            std::hint::black_box(welch.estimate(&data).unwrap());
        });
    }
    if which == "digest" {
        for opts in [
            WelchOptions::default(),
            WelchOptions {
                nperseg: 1000,
                noverlap: Some(300),
                window: sysid::spectra::Window::Hamming,
                detrend: sysid::spectra::Detrend::Linear,
                ..Default::default()
            },
            WelchOptions {
                nperseg: 4096,
                detrend: sysid::spectra::Detrend::None,
                window: sysid::spectra::Window::Rectangular,
                ..Default::default()
            },
        ] {
            let s = Welch::new(opts).estimate(&data).unwrap();
            let peaks = s.resonances.iter().chain(&s.antiresonances);
            println!(
                "welch digest {:016x} peaks {:016x} segments {}",
                digest(
                    s.puu
                        .iter()
                        .chain(&s.pyy)
                        .copied()
                        .chain(c(&s.pyu))
                        .chain(c(&s.h2))
                        .chain(c(&s.frf.h))
                        .chain(s.frf.coherence.clone().unwrap())
                        .chain(s.low_coherence.iter().map(|&b| b as u8 as f64))
                ),
                digest(peaks.flat_map(|p| [
                    p.bin as f64,
                    p.f_hz,
                    p.mag_db,
                    p.prominence_db,
                    p.coherence
                ])),
                s.segments
            );
        }
        let frf = welch.estimate(&data).unwrap().frf;
        for (np, nz, fmax) in [(4, 3, 10e3), (2, 0, 3e3), (6, 4, 12e3)] {
            let fit = tffit(
                &frf,
                &TfFitOptions {
                    n_poles: np,
                    n_zeros: nz,
                    f_min_hz: 100.0,
                    f_max_hz: Some(fmax),
                    ..Default::default()
                },
            )
            .unwrap();
            println!(
                "tf {np}/{nz} digest {:016x} iterations {} status {:?} fit {}",
                digest(
                    c(&fit.zpk.poles)
                        .chain(c(&fit.zpk.zeros))
                        .chain([fit.zpk.gain, fit.fit_percent])
                        .chain(fit.cost_history.iter().copied())
                ),
                fit.iterations,
                fit.status,
                fit.fit_percent
            );
        }
    }
    if which == "nodetrend" {
        let mut w2 = Welch::new(WelchOptions {
            detrend: sysid::spectra::Detrend::None,
            ..Default::default()
        });
        time("welch, no detrend", iters, || {
            std::hint::black_box(w2.estimate(&data).unwrap());
        });
    }
    if which == "all" || which == "fft" {
        let fft = rustfft::FftPlanner::<f64>::new().plan_fft_forward(8192);
        let mut buf = vec![num_complex::Complex64::new(1.0, 0.5); 8192];
        let mut scratch =
            vec![num_complex::Complex64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        time("127 in-place FFTs of 8192", iters, || {
            for _ in 0..127 {
                fft.process_with_scratch(&mut buf, &mut scratch);
                buf[0] = num_complex::Complex64::new(1.0, 0.5);
            }
        });
        let inp = vec![num_complex::Complex64::new(1.0, 0.5); 8192];
        let mut input = inp.clone();
        let mut scratch =
            vec![num_complex::Complex64::new(0.0, 0.0); fft.get_outofplace_scratch_len()];
        time("127 out-of-place FFTs of 8192", iters, || {
            for _ in 0..127 {
                input.copy_from_slice(&inp);
                fft.process_outofplace_with_scratch(&mut input, &mut buf, &mut scratch);
            }
        });
    }
    if which == "fftparts" {
        let mut planner = rustfft::FftPlanner::<f64>::new();
        let big = planner.plan_fft_forward(8192);
        let small = planner.plan_fft_forward(1024);
        let z = num_complex::Complex64::new(0.0, 0.0);
        let mut buf = vec![num_complex::Complex64::new(1.0, 0.5); 8192];
        let mut out = vec![z; 8192];
        let mut scratch = vec![
            z;
            big.get_inplace_scratch_len()
                .max(small.get_outofplace_scratch_len())
        ];
        time("127 FFTs of 8192 in place", iters, || {
            for _ in 0..127 {
                big.process_with_scratch(&mut buf, &mut scratch);
                buf[0] = num_complex::Complex64::new(1.0, 0.5);
            }
        });
        time("127 x 8 FFTs of 1024 out of place", iters, || {
            for _ in 0..127 {
                small.process_outofplace_with_scratch(&mut buf, &mut out, &mut scratch);
                buf[0] = num_complex::Complex64::new(1.0, 0.5);
            }
        });
    }
    if which == "all" || which == "tf" {
        let frf = welch.estimate(&data).unwrap().frf;
        let topts = TfFitOptions {
            f_min_hz: 100.0,
            f_max_hz: Some(10e3),
            ..Default::default()
        };
        time("tf fit", iters, || {
            std::hint::black_box(tffit(&frf, &topts).unwrap());
        });
    }
}
