//! Write, or read once, a per-sample JSON MCAP of 2 x 2^19 messages (the shipped
//! record's length, one `{"value": x}` message per sample), for profiling the reader:
//!
//! ```sh
//! cargo run --release -p piezo-io --example per_sample_read -- write /tmp/ps.mcap
//! valgrind --tool=callgrind target/release/examples/per_sample_read read /tmp/ps.mcap
//! ```

use std::path::Path;

use piezo_io::mcap_out::{self, Layout, Signal};
use piezo_io::record::Record;

/// Two signals of `n` samples like a lab record: a deterministic noise-like input and a
/// filtered output, with full 17-digit values.
pub fn signals(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut s = 0x2545_f491_4f6c_dd1d_u64;
    let mut u = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    let mut acc = 0.0;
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

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (what, path) = match args.as_slice() {
        [_, w, p] => (w.as_str(), Path::new(p)),
        _ => panic!("usage: per_sample_read write|read FILE"),
    };
    if what == "write" {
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
        let bytes = mcap_out::encode(&sig, 50_000.0, Layout::PerSample).unwrap();
        std::fs::write(path, bytes).unwrap();
    } else {
        let r = Record::read(path, None, None).unwrap();
        println!("{} channels", r.channels.len());
    }
}
