//! Fuzz target of the unit parser (issue 11): every public parser of [`super`] on
//! mutated quantities must return `Ok` or `Err`, never panic; an `Ok` is finite. The
//! mutations and `PIEZO_FUZZ_CASES` are those of the `piezo-io` fuzz targets
//! (crates/io/tests/fuzz/mutate.rs).

#[path = "../../io/tests/fuzz/mutate.rs"]
mod mutate;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

use super::*;

const SEEDS: [&str; 24] = [
    "1um",
    "0.25 um",
    "250nm",
    "20us",
    "50kHz",
    "-50V",
    "1e-6m",
    "2.5e-1um",
    "1",
    "1furlong",
    "1kHz",
    "0s",
    "-5Hz",
    "1ms",
    "30us",
    "650Vrms",
    "650 V_RMS",
    "0.65kV",
    "5Vpk",
    "10 µm",
    "3min",
    "1MHz",
    "100mV",
    "1e300um",
];

/// One of the clap value parsers.
type Parser = fn(&str) -> Result<f64, String>;

#[test]
fn fuzz_unit_parser() {
    let n = mutate::cases(2000);
    let config = Config {
        cases: n,
        failure_persistence: None,
        max_shrink_iters: 64,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let parsers: [Parser; 7] = [
        length_um,
        time_s,
        positive_time_s,
        positive_frequency_hz,
        loop_rate_hz,
        voltage_v,
        voltage_rms_v,
    ];
    let accepted = std::sync::atomic::AtomicU64::new(0);
    let started = std::time::Instant::now();
    let result = runner.run(&(0..SEEDS.len(), any::<u64>()), |(i, case)| {
        let mut rng = mutate::Rng::new(case);
        let m = mutate::mutate(SEEDS[i].as_bytes(), mutate::Kind::Text, &mut rng);
        let text = String::from_utf8_lossy(&m);
        for p in parsers {
            if let Ok(v) = p(&text) {
                prop_assert!(v.is_finite(), "{text:?} parsed to {v}");
                accepted.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        }
        Ok(())
    });
    println!(
        "fuzz unit_parser: {n} executions (x {} parsers) in {:.1} s, {} parses accepted, 0 panics",
        parsers.len(),
        started.elapsed().as_secs_f64(),
        accepted.load(std::sync::atomic::Ordering::Relaxed)
    );
    if let Err(e) = result {
        panic!("unit_parser: {e}");
    }
}
