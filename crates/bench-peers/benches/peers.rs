//! piezoctl against dsmc 0.27 on the same 2^19-sample record in the same run (issue 18.1):
//! Welch H1, ARX [4 4 1], OE [4 4 1], a continuous fit of 4 poles and 3 zeros to the
//! Welch FRF (ours: Sanathanan-Koerner + LM; dsmc: vector fitting, relative error) and
//! the simulation of the thesis model (Eq 3.12). Before timing, each pair of results
//! is checked to agree (`agree`), so that like is compared with like.
//!
//! `cargo bench -p bench-peers -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use bench_peers::record;
use dsmc::system_identification::arx::Arx;
use dsmc::system_identification::frequency_response::vector_fitting::{
    self, VectorFittingOptions, VectorFittingResult,
};
use dsmc::system_identification::lsm::arx::LeastSquares;
use dsmc::system_identification::oe::{self, Initialization, OeOptions};
use dsmc::{DiscreteSystem, FrequencyResponse, Siso, TransferFunction};
use num_complex::Complex64;
use sysid::IoData;
use sysid::model::PolyModel;
use sysid::pem::{PemOptions, oe};
use sysid::spectra::{Welch, WelchOptions};
use sysid::tffit::{TfFitOptions, tffit};

const N: usize = 1 << 19;
/// dsmc's Welch takes a segment count: 2^19 / 64 = 8192 samples, our default.
const SEGMENTS: usize = N / 8192;
/// SRIV iterations of dsmc's OE start (its recommended initialisation).
const SRIV: usize = 5;

fn dsmc_welch(d: &IoData) -> Vec<dsmc::FrequencyResponseWithCoherence<f64>> {
    dsmc::fft::welch(d.u(), d.y(), d.ts_s(), SEGMENTS).to_vec()
}

/// dsmc's ARX [na = 4, nb = 3 (b_0..b_3), nk = 1]: our [4 4 1].
fn dsmc_arx(d: &IoData) -> Arx<f64> {
    let (u, y) = (d.u(), d.y());
    let mut ls = LeastSquares::new(4, 3).with_input_delay(1);
    for k in 0..u.len() {
        ls.add(u[k], if k > 0 { y[k - 1] } else { 0.0 }, y[k]);
    }
    ls.identify().expect("dsmc ARX: singular");
    ls.arx
}

fn dsmc_oe(d: &IoData) -> oe::OeResult<f64> {
    let structure = Arx::new(4, 3).with_input_delay(1);
    oe::identify(
        d.u(),
        d.y(),
        &structure,
        &Initialization::Sriv(SRIV),
        &OeOptions::default(),
    )
    .expect("dsmc OE")
}

/// The bins our fit uses (100 Hz..10 kHz, coherence >= 0.6), as dsmc samples.
fn fit_bins(frf: &plant::Frf) -> Vec<FrequencyResponse<f64>> {
    let coh = frf.coherence.as_ref().expect("Welch coherence");
    (0..frf.f_hz.len())
        .filter(|&i| (100.0..=10e3).contains(&frf.f_hz[i]) && coh[i] >= 0.6)
        .map(|i| FrequencyResponse {
            omega: 2.0 * std::f64::consts::PI * frf.f_hz[i],
            value: frf.h[i],
        })
        .collect()
}

fn dsmc_vf(bins: &[FrequencyResponse<f64>]) -> VectorFittingResult<f64> {
    vector_fitting::identify_relative(bins, 4, &VectorFittingOptions::default()).expect("dsmc VF")
}

/// dsmc's model `z^-nk B / F` as the simulated output of our filter (the same arithmetic
/// for both sides, so the comparison is of the parameters only).
fn arx_output(m: &Arx<f64>, u: &[f64]) -> Vec<f64> {
    let (na, nk) = (m.state_order(), m.input_delay());
    let p = m.parameter.as_slice();
    let mut b = vec![0.0; nk];
    b.extend_from_slice(&p[na..]);
    let mut a = vec![1.0];
    a.extend(p[..na].iter().map(|v| -v));
    plant::signal::filter(&b, &a, u)
}

/// Relative RMS of the difference of two outputs.
fn rel_rms(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let s: f64 = a.iter().map(|x| x * x).sum();
    (d / s).sqrt()
}

/// Tf with descending powers of z of the thesis G = z^-nk B / F (dsmc's layout).
fn thesis_dsmc(g: &PolyModel) -> DiscreteSystem<f64, Siso> {
    let (mut b, mut f) = (g.b_q(), g.af());
    let n = b.len().max(f.len());
    b.resize(n, 0.0);
    f.resize(n, 0.0);
    DiscreteSystem::try_from(&TransferFunction::discrete(&b, &f)).expect("dsmc state space")
}

fn dsmc_sim(sys: &mut DiscreteSystem<f64, Siso>, u: &[f64]) -> Vec<f64> {
    sys.reset();
    u.iter().map(|&v| sys.update(v)).collect()
}

fn vf_eval(r: &VectorFittingResult<f64>, w: f64) -> Complex64 {
    let s = Complex64::new(0.0, w);
    r.poles
        .iter()
        .zip(&r.residues)
        .map(|(p, c)| c / (s - p))
        .sum::<Complex64>()
        + r.d
        + r.e * s
}

/// The checks, outside the timed part: Welch H1 and coherence to 1e-9 relative over the
/// chirp's band (beyond it the input power falls to ~1e-12 of its peak and rounding
/// reaches ~1e-9 there); the ARX models to 1e-5 relative RMS of their simulated outputs
/// (dsmc also fits the first rows with a zero history and solves the normal equations
/// by an inverse, ours the rows t >= 4 by QR: 2.2e-6 measured); the OE models to 1e-6; the two tf fits to 1 %
/// of the response over the fitted band (different costs: ours weights by coherence,
/// dsmc's is the plain relative error); the simulations to 1e-9 relative RMS.
fn agree(data: &IoData) {
    let ours = Welch::new(WelchOptions::default())
        .estimate(data)
        .unwrap()
        .frf;
    let theirs = dsmc_welch(data);
    assert_eq!(ours.f_hz.len(), theirs.len(), "Welch grids differ");
    let coh = ours.coherence.as_ref().unwrap();
    // dsmc sets a bin to zero where the input power is below 1e-12 of its maximum
    // (above the chirp's 10 kHz): those bins are left out.
    let (mut dh, mut dc, mut all, mut compared) = (0.0f64, 0.0f64, 0.0f64, 0);
    for (i, t) in theirs.iter().enumerate().skip(1) {
        assert!(
            (t.omega / (2.0 * std::f64::consts::PI) - ours.f_hz[i]).abs() < 1e-9 * ours.f_hz[i]
        );
        if t.value.norm() == 0.0 {
            continue;
        }
        let (h, c) = (
            (t.value - ours.h[i]).norm() / t.value.norm(),
            (t.coherence - coh[i]).abs() / t.coherence,
        );
        all = all.max(h.max(c));
        if (100.0..=10e3).contains(&ours.f_hz[i]) {
            compared += 1;
            (dh, dc) = (dh.max(h), dc.max(c));
        }
    }
    println!(
        "agree: Welch H1 max rel diff {dh:.1e}, coherence {dc:.1e} over the {compared} bins \
         of the chirp's band (100 Hz..10 kHz); {all:.1e} over every bin dsmc keeps"
    );
    assert!(
        dh < 1e-9 && dc < 1e-9,
        "Welch differs: H1 {dh:e}, coherence {dc:e}"
    );

    let u = data.u();
    let ours = sysid::arx::arx(data, 4, 4, 1).unwrap().model.simulate(u);
    let d = rel_rms(&ours, &arx_output(&dsmc_arx(data), u));
    println!("agree: ARX simulated outputs rel RMS diff {d:.1e}");
    assert!(d < 1e-5, "ARX differs: {d:e}");

    let ours = oe(data, 4, 4, 1, &PemOptions::default()).unwrap();
    let theirs = dsmc_oe(data);
    let d = rel_rms(&ours.model.simulate(u), &arx_output(&theirs.model, u));
    println!(
        "agree: OE simulated outputs rel RMS diff {d:.1e} (loss {:.6e} vs {:.6e}, dsmc {:?} after {})",
        ours.loss, theirs.loss, theirs.termination, theirs.iterations
    );
    assert!(d < 1e-6, "OE differs: {d:e}");

    let frf = Welch::new(WelchOptions::default())
        .estimate(data)
        .unwrap()
        .frf;
    let fit = tffit(&frf, &tf_opts()).unwrap();
    let bins = fit_bins(&frf);
    let vf = dsmc_vf(&bins);
    let d = bins
        .iter()
        .map(|b| {
            let o = fit.zpk.eval(Complex64::new(0.0, b.omega));
            (o - vf_eval(&vf, b.omega)).norm() / o.norm()
        })
        .fold(0.0, f64::max);
    println!(
        "agree: tf fit responses max rel diff {d:.1e} over {} bins",
        bins.len()
    );
    assert!(d < 1e-2, "tf fits differ: {d:e}");

    let g = PolyModel::thesis_eq_3_12();
    let r = rel_rms(&g.simulate(u), &dsmc_sim(&mut thesis_dsmc(&g), u));
    println!("agree: simulation rel RMS diff {r:.1e}");
    assert!(r < 1e-9, "simulations differ: {r:e}");
}

fn tf_opts() -> TfFitOptions {
    TfFitOptions {
        f_min_hz: 100.0,
        f_max_hz: Some(10e3),
        ..Default::default()
    }
}

fn peers(c: &mut Criterion) {
    let data = record(N);
    agree(&data);
    let mut g = c.benchmark_group("peers, 2^19 samples");
    g.sample_size(10);
    let mut welch = Welch::new(WelchOptions::default());
    g.bench_function("welch: piezoctl (H1+H2+coherence)", |b| {
        b.iter(|| welch.estimate(black_box(&data)).unwrap())
    });
    g.bench_function("welch: dsmc (H1+coherence)", |b| {
        b.iter(|| dsmc_welch(black_box(&data)))
    });
    g.bench_function("ARX [4 4 1]: piezoctl", |b| {
        b.iter(|| sysid::arx::arx(black_box(&data), 4, 4, 1).unwrap())
    });
    g.bench_function("ARX [4 4 1]: dsmc", |b| {
        b.iter(|| dsmc_arx(black_box(&data)))
    });
    let opts = PemOptions::default();
    g.bench_function("OE [4 4 1]: piezoctl (IV start + LM)", |b| {
        b.iter(|| oe(black_box(&data), 4, 4, 1, &opts).unwrap())
    });
    g.bench_function("OE [4 4 1]: dsmc (SRIV start + LM)", |b| {
        b.iter(|| dsmc_oe(black_box(&data)))
    });
    let frf = welch.estimate(&data).unwrap().frf;
    let bins = fit_bins(&frf);
    let topts = tf_opts();
    g.bench_function("tf fit 4 poles 3 zeros: piezoctl (SK + LM)", |b| {
        b.iter(|| tffit(black_box(&frf), &topts).unwrap())
    });
    g.bench_function("tf fit 4 poles 3 zeros: dsmc (vector fitting)", |b| {
        b.iter(|| dsmc_vf(black_box(&bins)))
    });
    let model = PolyModel::thesis_eq_3_12();
    g.bench_function("simulate Eq 3.12: piezoctl", |b| {
        b.iter(|| model.simulate(black_box(data.u())))
    });
    let mut sys = thesis_dsmc(&model);
    g.bench_function("simulate Eq 3.12: dsmc (state space)", |b| {
        b.iter(|| dsmc_sim(&mut sys, black_box(data.u())))
    });
    g.finish();
}

criterion_group!(benches, peers);
criterion_main!(benches);
