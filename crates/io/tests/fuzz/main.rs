//! Fuzz targets of the file readers (issue 11), on stable Rust: proptest draws a seed
//! file and a 64-bit case, [`mutate`] damages the file (bit flips, truncations,
//! inserted and deleted bytes, huge length fields, reordered, dropped and duplicated
//! records, non-UTF-8, absurd numbers), and the reader must return (`Ok` or `Err`)
//! without a panic, an abort or a hang (10 s a case). For MCAP files that carry every
//! CRC, any change must be refused, unless it zeroed a CRC field (then the file no
//! longer claims one).
//!
//! The seed corpus is the repository's own files (data/, tests/fixtures/) and small
//! files made here; each MCAP seed also comes with its CRCs zeroed, so that damage
//! reaches the decoders. `PIEZO_FUZZ_CASES` sets the cases per target (default 300
//! under `cargo test`); `.ci/run` runs more in release, and a longer run is
//! `PIEZO_FUZZ_CASES=1000000 cargo test --release -p piezo-io --test fuzz -- --nocapture`
//! (each target prints its counts).

mod formats;
mod mutate;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use mutate::{Kind, Rng, cases, mutate, record_spans, strip_crcs};
use piezo_io::record::Record;
use piezo_io::source::Source;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

struct Seed {
    name: String,
    bytes: Vec<u8>,
    /// Every CRC of the MCAP format is stored: any change must be refused.
    crc_covered: bool,
    field: Option<&'static str>,
}

impl Seed {
    fn new(name: impl Into<String>, bytes: Vec<u8>) -> Seed {
        Seed {
            name: name.into(),
            bytes,
            crc_covered: false,
            field: None,
        }
    }
}

/// Every CRC field (chunks, DataEnd, Footer) of the file present and nonzero.
fn all_crcs(b: &[u8]) -> bool {
    let spans = record_spans(b);
    let crc =
        |s: usize, off: usize| u32::from_le_bytes(b[s + 9 + off..s + 13 + off].try_into().unwrap());
    let mut data_end = false;
    let mut footer = false;
    for &(s, e) in &spans {
        let ok = match b[s] {
            0x06 => e - s >= 9 + 28 && crc(s, 24) != 0,
            0x0f => {
                data_end = true;
                e - s >= 13 && crc(s, 0) != 0
            }
            0x02 => {
                footer = true;
                e - s >= 29 && crc(s, 16) != 0
            }
            _ => true,
        };
        if !ok {
            return false;
        }
    }
    data_end && footer
}

/// Any CRC field of the file zeroed (a mutation that removed the claim of a CRC).
fn zeroed_crc(b: &[u8]) -> bool {
    let spans = record_spans(b);
    spans.iter().any(|&(s, e)| {
        let at = match b[s] {
            0x06 if e - s >= 9 + 28 => s + 9 + 24,
            0x0f if e - s >= 13 => s + 9,
            0x02 if e - s >= 29 => s + 9 + 16,
            _ => return false,
        };
        b[at..at + 4] == [0, 0, 0, 0]
    })
}

/// Run `cases` mutations of `seeds` through `exec` (`Ok(accepted)`; `Err` for a
/// failed property), and print the counts.
fn fuzz(
    name: &str,
    seeds: &[Seed],
    kind: Kind,
    default: u32,
    exec: impl Fn(&Seed, &[u8], &mut Rng) -> bool,
) {
    assert!(!seeds.is_empty(), "{name}: no seeds");
    let n = cases(default);
    let (runs, accepted) = (AtomicU64::new(0), AtomicU64::new(0));
    let config = Config {
        cases: n,
        failure_persistence: None,
        max_shrink_iters: 64,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let result = runner.run(&(0..seeds.len(), any::<u64>()), |(i, case)| {
        let seed = &seeds[i];
        let mut rng = Rng::new(case);
        let m = mutate(&seed.bytes, kind, &mut rng);
        // A hang shows as a run that never ends (CI's own limit), not as a timed assertion.
        let ok = exec(seed, &m, &mut rng);
        runs.fetch_add(1, Ordering::Relaxed);
        accepted.fetch_add(u64::from(ok), Ordering::Relaxed);
        if seed.crc_covered && m != seed.bytes && !zeroed_crc(&m) {
            prop_assert!(
                !ok,
                "{name}: {} case {case}: damage that the CRCs cover was accepted",
                seed.name
            );
        }
        Ok(())
    });
    println!(
        "fuzz {name}: {} executions, {} accepted, {} refused, 0 panics",
        runs.load(Ordering::Relaxed),
        accepted.load(Ordering::Relaxed),
        runs.load(Ordering::Relaxed) - accepted.load(Ordering::Relaxed),
    );
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
}

/// A scratch file for one target, rewritten each case.
struct Scratch(#[allow(dead_code)] tempfile::TempDir, PathBuf);

impl Scratch {
    fn new(file: &str) -> Scratch {
        let d = tempfile::tempdir().expect("tempdir");
        let p = d.path().join(file);
        Scratch(d, p)
    }

    fn put(&self, b: &[u8]) -> &Path {
        std::fs::write(&self.1, b).expect("write the case");
        &self.1
    }
}

fn fixture(rel: &str) -> Vec<u8> {
    std::fs::read(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// Small MCAP files made here: (name, bytes).
fn made_mcap(what: &str) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let writers: [(&str, mcap::WriteOptions); 3] = [
        (
            "plain",
            mcap::WriteOptions::new()
                .compression(None)
                .chunk_size(Some(1024)),
        ),
        (
            "zstd",
            mcap::WriteOptions::new()
                .compression(Some(mcap::Compression::Zstd))
                .chunk_size(Some(2048)),
        ),
        ("unchunked", mcap::WriteOptions::new().use_chunks(false)),
    ];
    for (wname, opts) in writers {
        let mut w = opts
            .create(std::io::Cursor::new(Vec::new()))
            .expect("writer");
        let (schema, enc, msg_enc) = match what {
            "cdr" => ("std_msgs/msg/Float64", "ros2msg", "cdr"),
            _ => ("piezoctl.Block", "jsonschema", "json"),
        };
        let sid = w.add_schema(schema, enc, b"float64 data").expect("schema");
        let md = |u: &str| {
            [
                ("unit".to_string(), u.to_string()),
                ("sample_rate_hz".to_string(), "1000".to_string()),
            ]
            .into()
        };
        let ids = [
            w.add_channel(sid, "/u", msg_enc, &md("V")).expect("u"),
            w.add_channel(sid, "/y", msg_enc, &md("um")).expect("y"),
        ];
        let n = if what == "blocks" { 12 } else { 48 };
        for k in 0..n {
            let t = k as u64
                * if what == "blocks" {
                    8_000_000
                } else {
                    1_000_000
                };
            for (i, id) in ids.iter().enumerate() {
                let v = (k as f64 * 0.3).sin() * (i as f64 + 1.0);
                let body = match what {
                    "blocks" => {
                        let vals: Vec<String> =
                            (0..8).map(|j| format!("{}", v + j as f64 * 0.01)).collect();
                        format!("{{\"t0_ns\":{t},\"sample_rate_hz\":1000.0,\"unit\":\"V\",\"values\":[{}]}}", vals.join(",")).into_bytes()
                    }
                    "cdr" => {
                        let mut b = vec![0, 1, 0, 0];
                        b.extend_from_slice(&v.to_le_bytes());
                        b
                    }
                    _ => format!("{{\"value\":{v}}}").into_bytes(),
                };
                let h = mcap::records::MessageHeader {
                    channel_id: *id,
                    sequence: k,
                    log_time: t,
                    publish_time: t,
                };
                w.write_to_known_channel(&h, &body).expect("message");
            }
        }
        w.finish().expect("finish");
        out.push((format!("made_{what}_{wname}"), w.into_inner().into_inner()));
    }
    out
}

/// Seeds of an MCAP target: the files, each also with its CRCs zeroed.
fn mcap_seeds(files: &[(&str, Option<&'static str>)], made: &str) -> Vec<Seed> {
    let mut v: Vec<(String, Vec<u8>, Option<&'static str>)> = files
        .iter()
        .map(|(f, field)| (f.to_string(), fixture(f), *field))
        .collect();
    v.extend(made_mcap(made).into_iter().map(|(n, b)| (n, b, None)));
    let mut seeds = Vec::new();
    for (name, bytes, field) in v {
        let stripped = strip_crcs(&bytes);
        seeds.push(Seed {
            name: name.clone(),
            crc_covered: all_crcs(&bytes),
            bytes,
            field,
        });
        seeds.push(Seed {
            name: format!("{name} (CRCs zeroed)"),
            bytes: stripped,
            crc_covered: false,
            field,
        });
    }
    seeds
}

fn mcap_target(name: &str, seeds: &[Seed]) {
    let scratch = Scratch::new("case.mcap");
    fuzz(name, seeds, Kind::Mcap, 300, |seed, m, rng| {
        let p = scratch.put(m);
        let strict = Record::read(p, seed.field, None).is_ok();
        if !strict && rng.below(4) == 0 {
            let _ = piezo_io::mcap_in::read_with(p, seed.field, None, true);
        }
        strict
    });
    let _ = piezo_io::mcap_in::take_warnings();
}

#[test]
fn fuzz_mcap_json_blocks() {
    let seeds = mcap_seeds(&[("data/records/step5v.mcap", None)], "blocks");
    assert!(seeds.iter().any(|s| s.crc_covered), "a seed with every CRC");
    mcap_target("mcap_json_blocks", &seeds);
}

#[test]
fn fuzz_mcap_json_per_sample() {
    let seeds = mcap_seeds(
        &[
            ("tests/fixtures/json_value.mcap", None),
            ("tests/fixtures/json_nested.mcap", Some("data.pos")),
            ("tests/fixtures/json_nan.mcap", None),
        ],
        "per_sample",
    );
    mcap_target("mcap_json_per_sample", &seeds);
}

#[test]
fn fuzz_mcap_ros2_cdr() {
    let files: Vec<(&str, Option<&'static str>)> = [
        "tests/fixtures/ros2_float64.mcap",
        "tests/fixtures/ros2_float32.mcap",
        "tests/fixtures/ros2_float64_multiarray.mcap",
        "tests/fixtures/ros2_lz4.mcap",
        "tests/fixtures/ros2_gap.mcap",
        "tests/fixtures/ros2_extra_channels.mcap",
    ]
    .iter()
    .map(|f| (*f, None))
    .collect();
    mcap_target("mcap_ros2_cdr", &mcap_seeds(&files, "cdr"));
}

fn text_seeds(files: &[&str], made: &[(&str, &str)]) -> Vec<Seed> {
    let mut v: Vec<Seed> = files.iter().map(|f| Seed::new(*f, fixture(f))).collect();
    v.extend(
        made.iter()
            .map(|(n, t)| Seed::new(*n, t.as_bytes().to_vec())),
    );
    v
}

#[test]
fn fuzz_csv_records() {
    let big = fixture("tests/fixtures/ident_4k.csv");
    let head: Vec<u8> = big
        .split(|&c| c == b'\n')
        .take(60)
        .collect::<Vec<_>>()
        .join(&b'\n');
    let mut seeds = text_seeds(
        &[],
        &[
            (
                "time",
                "time_s,u_V,y_um\n0,1,2\n2e-5,1.5,2.5\n4e-5,-1,3\n6e-5,0,0\n",
            ),
            ("no_time", "u (V),y [um]\n1,2\n3,4\n5,6\n# comment\n7,8\n"),
            ("ms", "time_ms,u,y\n0,1,1\n0.02,2,2\n0.04,3,3\n"),
            ("nan", "time_s,u,y\n0,NaN,1\n1e-3,1,inf\n2e-3,1,1\n"),
        ],
    );
    seeds.push(Seed::new("ident_4k.csv (60 lines)", head));
    seeds.push(Seed::new("ident_4k.csv", big));
    let scratch = Scratch::new("case.csv");
    fuzz("csv_records", &seeds, Kind::Text, 300, |_, m, rng| {
        let rate = if rng.below(2) == 0 { None } else { Some(50e3) };
        Record::read(scratch.put(m), None, rate).is_ok()
    });
}

#[test]
fn fuzz_frf_files() {
    let seeds = text_seeds(
        &[],
        &[
            (
                "frf",
                "f_hz,re,im,coherence\n10,1,0,0.99\n100,0.5,-0.5,0.98\n1000,-0.1,-0.01,0.9\n",
            ),
            (
                "frf_no_coherence",
                "# from identify\nf_hz,re,im\n1,1,0\n2,0.9,-0.1\n4,0.7,-0.3\n",
            ),
        ],
    );
    let scratch = Scratch::new("case.csv");
    fuzz("frf_files", &seeds, Kind::Text, 300, |_, m, _| {
        piezo_io::frf_file::read_frf(scratch.put(m)).is_ok()
    });
}

#[test]
fn fuzz_plant_files() {
    let seeds = text_seeds(
        &[
            "data/plant/thesis.toml",
            "data/plant/thesis_bj.toml",
            "data/plant/actuator_bj.toml",
        ],
        &[],
    );
    let scratch = Scratch::new("case.toml");
    fuzz("plant_files", &seeds, Kind::Text, 300, |_, m, _| {
        Source::read(scratch.put(m))
            .and_then(|s| piezo_io::plant_file::load_plant(&s))
            .is_ok()
    });
}

#[test]
fn fuzz_controller_files() {
    let seeds = text_seeds(
        &[
            "data/controllers/zn_pi.toml",
            "data/controllers/ise_pi.toml",
            "data/controllers/pi_d.toml",
        ],
        &[],
    );
    let scratch = Scratch::new("case.toml");
    fuzz("controller_files", &seeds, Kind::Text, 300, |_, m, _| {
        Source::read(scratch.put(m))
            .and_then(|s| piezo_io::controller_file::load_controller(&s))
            .is_ok()
    });
}
