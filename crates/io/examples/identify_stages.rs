//! Where `identify` spends its time on the shipped records: each stage's start and end
//! (wall, ms since the start), the reading of the two records included.
//!
//! ```sh
//! cargo run --release -p piezo-io --example identify_stages [EST.mcap [VALID.mcap]]
//! ```

use std::path::{Path, PathBuf};
use std::time::Instant;

use piezo_io::record::Record;
use sysid::procedure::{Options, Progress, identify};

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let (est_p, val_p) = match args.as_slice() {
        [a, b] => (a.clone(), Some(b.clone())),
        [a] => (a.clone(), None),
        _ => (
            root.join("data/records/ident.mcap"),
            Some(root.join("data/records/valid.mcap")),
        ),
    };
    let t0 = Instant::now();
    let ms = |t: Instant| t.duration_since(t0).as_secs_f64() * 1e3;
    let cpu0 = cpu_ms();
    let read = |p: &Path| {
        Record::read(p, None, None)
            .and_then(|r| r.into_selected(None, None))
            .expect("a readable record")
    };
    let (est, val) = std::thread::scope(|s| {
        let v = s.spawn(|| val_p.as_deref().map(read));
        (read(&est_p), v.join().expect("reading"))
    });
    println!(
        "{:8.1} ms  cpu {:7.1} ms  records read",
        ms(Instant::now()),
        cpu_ms() - cpu0
    );
    let mut last_cpu = cpu_ms();
    let opts = Options::default();
    let mut last = Instant::now();
    let rep = identify(&est.data, val.as_ref().map(|v| &v.data), &opts, &mut |p| {
        let now = Instant::now();
        let what = match p {
            Progress::Started(s) => format!("start  {s:?}"),
            Progress::Finished(s) => format!("finish {s:?}"),
        };
        let cpu = cpu_ms();
        println!(
            "{:8.1} ms  (+{:6.1})  cpu +{:6.1} ms  {what}",
            ms(now),
            now.duration_since(last).as_secs_f64() * 1e3,
            cpu - last_cpu
        );
        last = now;
        last_cpu = cpu;
    })
    .expect("identify");
    println!(
        "{:8.1} ms  cpu {:7.1} ms  done: {}",
        ms(Instant::now()),
        cpu_ms() - cpu0,
        rep.chosen
    );
}

/// CPU time of the process so far (every thread, those ended included), in ms.
fn cpu_ms() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec to write into.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6
}
