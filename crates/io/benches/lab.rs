//! Reading a 2^19-sample record (data/records/ident.mcap, two channels at 50 kHz) from
//! piezoctl's MCAP and from the lab formats (issue 17: each at most twice the MCAP's
//! time). The lab files are the shipped record converted by the independent writers:
//!
//! ```sh
//! python3 tests/crosscheck/make_lab_fixtures.py --bench target/lab-bench
//! PIEZO_LAB_BENCH_DIR=target/lab-bench cargo bench -p piezo-io --bench lab -- --quick
//! ```
//!
//! Without the directory only the MCAP is measured (and the bench says so).

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{Criterion, criterion_group, criterion_main};
use piezo_io::record::Record;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("read 2^19 samples");
    g.sample_size(10);
    let mcap = root().join("data/records/ident.mcap");
    g.bench_function("mcap (piezoctl)", |b| {
        b.iter(|| Record::read(black_box(&mcap), None, None).unwrap())
    });
    let dir = std::env::var_os("PIEZO_LAB_BENCH_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target/lab-bench"));
    if !dir.join("ident.mat").exists() {
        eprintln!(
            "no lab files in {}: make them with tests/crosscheck/make_lab_fixtures.py --bench DIR",
            dir.display()
        );
        return;
    }
    for (name, rate) in [
        ("ident.mat", None),
        ("ident.npz", None),
        ("ident.npy", Some(50e3)),
        ("ident.tdms", None),
    ] {
        let p = dir.join(name);
        let rec = Record::read(&p, None, rate).unwrap();
        assert!(
            rec.channels.iter().all(|c| c.values.len() == 1 << 19),
            "{name}"
        );
        g.bench_function(name, |b| {
            b.iter(|| Record::read(black_box(&p), None, rate).unwrap())
        });
    }
    g.finish();
}

criterion_group!(lab, benches);
criterion_main!(lab);
