//! Writes a thesis-like record and this crate's estimates for `crosscheck.py`
//! (scipy / numpy comparison). `cargo run --release -p sysid --example crosscheck DIR`
use std::io::Write;
use std::time::Instant;

use plant::Timebase;
use sysid::IoData;
use sysid::model::PolyModel;
use sysid::pem::{PemOptions, bj, oe};
use sysid::signals::{Sweep, chirp, white_noise};
use sysid::spectra::{WelchOptions, welch};
use sysid::validate::{InitialState, compare};

/// A record of copies of `u` and `y` sampled every `ts_s` seconds.
fn rec(u: &[f64], y: &[f64], ts_s: f64) -> IoData {
    IoData::new(u.to_vec(), y.to_vec(), Timebase::Discrete { ts_s }).expect("a valid record")
}
fn dump(path: &std::path::Path, x: &[f64]) {
    let mut f = std::fs::File::create(path).unwrap();
    for v in x {
        f.write_all(&v.to_le_bytes()).unwrap();
    }
}

fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or("/tmp/sysid_xc".into()));
    std::fs::create_dir_all(&dir).unwrap();
    let truth = PolyModel::thesis_eq_3_12();
    let n = 1 << 19;
    let u = chirp(n, 20e-6, 100.0, 10e3, 6.0, Sweep::Linear).unwrap();
    let e = white_noise(n, 0.098, 11);
    let y = truth.simulate_with_noise(&u, &e);
    let yv = truth.simulate_with_noise(&u, &white_noise(n, 0.098, 12));
    dump(&dir.join("u.f64"), &u);
    dump(&dir.join("y.f64"), &y);
    dump(&dir.join("yv.f64"), &yv);
    let mut out = std::fs::File::create(dir.join("rust.txt")).unwrap();
    let t = Instant::now();
    let s = welch(&rec(&u, &y, 20e-6), &WelchOptions::default()).unwrap();
    writeln!(out, "welch_s {}", t.elapsed().as_secs_f64()).unwrap();
    dump(
        &dir.join("h_re.f64"),
        &s.frf.h.iter().map(|z| z.re).collect::<Vec<_>>(),
    );
    dump(
        &dir.join("h_im.f64"),
        &s.frf.h.iter().map(|z| z.im).collect::<Vec<_>>(),
    );
    dump(&dir.join("coh.f64"), s.frf.coherence.as_ref().unwrap());
    dump(&dir.join("puu.f64"), &s.puu);
    for p in &s.resonances {
        writeln!(
            out,
            "resonance {} {} {} {}",
            p.f_hz, p.mag_db, p.prominence_db, p.coherence
        )
        .unwrap();
    }
    for p in &s.antiresonances {
        writeln!(
            out,
            "antiresonance {} {} {} {}",
            p.f_hz, p.mag_db, p.prominence_db, p.coherence
        )
        .unwrap();
    }
    let t = Instant::now();
    let a = sysid::arx::arx(&rec(&u, &y, 20e-6), 4, 4, 1).unwrap();
    writeln!(out, "arx_s {}", t.elapsed().as_secs_f64()).unwrap();
    writeln!(
        out,
        "arx {}",
        a.model
            .params()
            .iter()
            .map(|v| format!("{v:.15e}"))
            .collect::<Vec<_>>()
            .join(" ")
    )
    .unwrap();
    writeln!(
        out,
        "arx_fit {}",
        compare(&a.model, &rec(&u, &yv, 20e-6), InitialState::Zero)
            .unwrap()
            .fit_percent
    )
    .unwrap();
    let t = Instant::now();
    let r = bj(&rec(&u, &y, 20e-6), 4, 1, 1, 4, 1, &PemOptions::default()).unwrap();
    writeln!(out, "bj_s {}", t.elapsed().as_secs_f64()).unwrap();
    writeln!(
        out,
        "bj {}",
        r.params
            .iter()
            .map(|v| format!("{v:.15e}"))
            .collect::<Vec<_>>()
            .join(" ")
    )
    .unwrap();
    writeln!(out, "bj_cost {:.15e}", r.loss).unwrap();
    writeln!(
        out,
        "bj_fit {}",
        compare(&r.model, &rec(&u, &yv, 20e-6), InitialState::Zero)
            .unwrap()
            .fit_percent
    )
    .unwrap();
    writeln!(
        out,
        "bj_fit_est {}",
        compare(&r.model, &rec(&u, &yv, 20e-6), InitialState::Estimate)
            .unwrap()
            .fit_percent
    )
    .unwrap();
    writeln!(
        out,
        "true_fit {}",
        compare(&truth, &rec(&u, &yv, 20e-6), InitialState::Zero)
            .unwrap()
            .fit_percent
    )
    .unwrap();
    writeln!(out, "bj_status {:?} {}", r.status, r.iterations).unwrap();
    let t = Instant::now();
    let o = oe(&rec(&u, &y, 20e-6), 4, 4, 1, &PemOptions::default()).unwrap();
    writeln!(out, "oe_s {}", t.elapsed().as_secs_f64()).unwrap();
    writeln!(
        out,
        "oe_fit {}",
        compare(&o.model, &rec(&u, &yv, 20e-6), InitialState::Zero)
            .unwrap()
            .fit_percent
    )
    .unwrap();
    let t = Instant::now();
    let tf = sysid::tffit::tffit(
        &s.frf,
        &sysid::tffit::TfFitOptions {
            f_min_hz: 100.0,
            f_max_hz: Some(10e3),
            ..Default::default()
        },
    )
    .unwrap();
    writeln!(out, "tffit_s {}", t.elapsed().as_secs_f64()).unwrap();
    for m in &tf.modes {
        writeln!(out, "tf_mode {} {}", m.f_hz, m.damping).unwrap();
    }
    writeln!(
        out,
        "tf_status {:?} {} fit {}",
        tf.status, tf.iterations, tf.fit_percent
    )
    .unwrap();
    for m in truth.g_continuous().unwrap().pole_modes() {
        writeln!(out, "true_mode {} {}", m.f_hz, m.damping).unwrap();
    }
}
