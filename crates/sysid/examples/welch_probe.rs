use std::time::Instant;
use sysid::model::PolyModel;
use sysid::signals::{Sweep, chirp, white_noise};
use sysid::spectra::{Welch, WelchOptions};
fn main() {
    let truth = PolyModel::thesis_eq_3_12();
    let n = 1 << 19;
    let u = chirp(n, 20e-6, 100.0, 10e3, 6.0, Sweep::Linear).unwrap();
    let y = truth.simulate_with_noise(&u, &white_noise(n, 0.098, 11));
    let mut w = Welch::new(WelchOptions::default());
    let mut best = f64::INFINITY;
    for _ in 0..60 {
        let t = Instant::now();
        std::hint::black_box(w.estimate(&u, &y, 50e3).unwrap());
        best = best.min(t.elapsed().as_secs_f64());
    }
    let fft = rustfft::FftPlanner::<f64>::new().plan_fft_forward(8192);
    let mut buf = vec![num_complex::Complex64::new(1.0, 0.5); 8192];
    let mut scratch = vec![num_complex::Complex64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut bf = f64::INFINITY;
    for _ in 0..60 {
        let t = Instant::now();
        for _ in 0..127 {
            fft.process_with_scratch(&mut buf, &mut scratch);
        }
        bf = bf.min(t.elapsed().as_secs_f64());
    }
    let mut ba = f64::INFINITY;
    for _ in 0..20 {
        let t = Instant::now();
        std::hint::black_box(sysid::arx::arx(&u, &y, 20e-6, 4, 4, 1).unwrap());
        ba = ba.min(t.elapsed().as_secs_f64());
    }
    println!(
        "welch best {:.3} ms; 127 FFTs of 8192 best {:.3} ms; arx best {:.3} ms",
        best * 1e3,
        bf * 1e3,
        ba * 1e3
    );
}
