//! One BJ [4 1 1 4 1] and one OE [4 4 1] fit on the benchmark's 2^19-sample record
//! (crates/sysid/benches/sysid.rs), for `perf stat` / `perf record` on a shared machine
//! where criterion's wall times are noisy. Prints the fits' parameters as hex bits, so
//! that two builds can be compared bit for bit.
//!
//! `cargo run --release -p sysid --example pem_fit [bj|oe|both] [log2 samples]`

use plant::Timebase;
use sysid::IoData;
use sysid::model::PolyModel;
use sysid::pem::{FitReport, PemOptions, bj, oe};
use sysid::signals::{Sweep, chirp, white_noise};

fn record(n: usize) -> IoData {
    let truth = PolyModel::thesis_eq_3_12();
    let u = chirp(n, 20e-6, 100.0, 10e3, 6.0, Sweep::Linear).unwrap();
    let y = truth.simulate_with_noise(&u, &white_noise(n, 0.098, 11));
    IoData::new(u, y, Timebase::discrete(20e-6).unwrap()).unwrap()
}

fn show(name: &str, f: &FitReport) {
    let bits: Vec<String> = f
        .params
        .iter()
        .map(|p| format!("{:016x}", p.to_bits()))
        .collect();
    let sd: Vec<String> =
        f.sd.iter()
            .flatten()
            .map(|p| format!("{:016x}", p.to_bits()))
            .collect();
    println!(
        "{name}: {:?} after {} iterations, loss {:016x}\n  params {}\n  sd {}",
        f.status,
        f.iterations,
        f.loss.to_bits(),
        bits.join(" "),
        sd.join(" ")
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map_or("both", |s| s.as_str());
    let log2: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(19);
    let data = record(1 << log2);
    let opts = PemOptions::default();
    if which != "oe" {
        show("BJ", &bj(&data, 4, 1, 1, 4, 1, &opts).unwrap());
    }
    if which != "bj" {
        show("OE", &oe(&data, 4, 4, 1, &opts).unwrap());
    }
}
