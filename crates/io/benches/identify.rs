//! `identify` end to end on the two shipped 2^19-sample records (issue 18.2): both
//! records read (at the same time, as the command reads them) and the automatic
//! procedure, validated on the second record; and the two reads alone.
//!
//! ```sh
//! cargo bench -p piezo-io --bench identify -- --warm-up-time 1 --measurement-time 5
//! ```

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{Criterion, criterion_group, criterion_main};
use piezo_io::record::{Record, Selected};
use sysid::procedure::{Options, identify};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(p: &Path) -> Selected {
    Record::read(p, None, None)
        .and_then(|r| r.into_selected(None, None))
        .expect("a shipped record")
}

/// The estimation and validation records, read at the same time.
fn read_both(est: &Path, val: &Path) -> (Selected, Selected) {
    std::thread::scope(|s| {
        let v = s.spawn(|| read(val));
        (read(est), v.join().expect("reading"))
    })
}

fn benches(c: &mut Criterion) {
    let (est, val) = (
        root().join("data/records/ident.mcap"),
        root().join("data/records/valid.mcap"),
    );
    let mut g = c.benchmark_group("identify, two 2^19-sample records");
    g.sample_size(10);
    g.bench_function("read both records", |b| {
        b.iter(|| read_both(black_box(&est), black_box(&val)))
    });
    g.bench_function("read + identify (auto, validated)", |b| {
        b.iter(|| {
            let (e, v) = read_both(black_box(&est), black_box(&val));
            identify(&e.data, Some(&v.data), &Options::default(), &mut |_| {}).unwrap()
        })
    });
    g.finish();
}

criterion_group!(group, benches);
criterion_main!(group);
