//! Reading a per-sample JSON MCAP of 2 x 2^19 messages (one `{"value": x}` message per
//! sample, as other writers make them; the shipped record's length), issue 18.2:
//!
//! ```sh
//! cargo bench -p piezo-io --bench per_sample -- --quick
//! ```
//!
//! The file is written once by `io::mcap_out` (zstd chunks, 17-digit values) into a
//! temporary directory; only the read is timed.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use piezo_io::mcap_out::{Layout, Signal, encode};
use piezo_io::record::Record;

/// A noise-like input and its low-passed output, `n` samples each.
fn signals(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut s = 0x2545_f491_4f6c_dd1d_u64;
    let (mut u, mut y, mut acc) = (Vec::with_capacity(n), Vec::with_capacity(n), 0.0);
    for _ in 0..n {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let x = (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
        acc = 0.95 * acc + 0.05 * x;
        u.push(x);
        y.push(acc * 12.5);
    }
    (u, y)
}

fn benches(c: &mut Criterion) {
    let (u, y) = signals(1 << 19);
    let sig = [
        Signal {
            topic: "/u",
            unit: "V",
            quantity: "input",
            values: &u,
        },
        Signal {
            topic: "/y",
            unit: "um",
            quantity: "output",
            values: &y,
        },
    ];
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("per_sample.mcap");
    std::fs::write(&path, encode(&sig, 50_000.0, Layout::PerSample).unwrap()).unwrap();
    let mut g = c.benchmark_group("read 2 x 2^19 per-sample JSON messages");
    g.sample_size(10);
    g.bench_function("mcap (one message per sample)", |b| {
        b.iter(|| Record::read(black_box(&path), None, None).unwrap())
    });
    g.finish();
}

criterion_group!(group, benches);
criterion_main!(group);
