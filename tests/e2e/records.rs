//! End-to-end tests of reading users' recordings (issue 3) with `piezoctl identify` on
//! files written by other writers (tests/fixtures, made by
//! tests/crosscheck/make_ros2_fixtures.py): ROS 2 bags in CDR (Float64, Float32,
//! Float64MultiArray) and JSON per-sample MCAP. Each must give the model identified
//! from the CSV of the same samples; each bad input must exit 2 with a message naming
//! the problem and leave no output file; truncated or damaged copies must exit 2,
//! never panic. `--sample-rate` must agree with a file that has its own rate, and
//! `compare` says when coloured residuals void its cross-correlation bound.

use std::path::{Path, PathBuf};

use crate::common::{fails, num, ok_json, ok_text, root};

fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures").join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// `identify FILE --structure oe --nk 1 --nperseg N --json EXTRA...`.
fn identify(file: &Path, nperseg: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "identify",
        s(file),
        "--structure",
        "oe",
        "--nk",
        "1",
        "--nperseg",
        nperseg,
        "--json",
    ];
    args.extend_from_slice(extra);
    ok_json(&args)
}

/// The identified model's B and F coefficients, one vector.
fn coefficients(r: &serde_json::Value) -> Vec<f64> {
    let m = &r["model"];
    ["b", "f"]
        .iter()
        .flat_map(|k| {
            m[k].as_array()
                .unwrap_or_else(|| panic!("model.{k} in {r}"))
        })
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// |a - b| / |b| over the coefficient vectors (Euclidean norms).
fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let n: f64 = b.iter().map(|y| y * y).sum();
    (d / n).sqrt()
}

/// The rows `range` of tests/fixtures/ident_4k.csv, with each value mapped by `f`,
/// written to `out` with the original header and time column.
fn csv_rows(out: &Path, range: std::ops::Range<usize>, f: impl Fn(f64) -> f64) {
    let text = std::fs::read_to_string(fixture("ident_4k.csv")).expect("the CSV fixture");
    let mut lines = text.lines();
    let mut csv = format!("{}\n", lines.next().expect("header"));
    for line in lines.skip(range.start).take(range.len()) {
        let mut cells = line.split(',');
        let t = cells.next().expect("time");
        csv.push_str(t);
        for c in cells {
            csv.push_str(&format!(",{}", f(c.parse().expect("a number"))));
        }
        csv.push('\n');
    }
    std::fs::write(out, csv).expect("write the CSV");
}

#[test]
fn independent_writers_give_the_model_of_the_csv() {
    let csv = identify(&fixture("ident_4k.csv"), "1024", &[]);
    let want = coefficients(&csv);
    assert_eq!(csv["samples"], 4096);
    for (file, extra, input, output) in [
        ("ros2_float64.mcap", &[][..], "/u", "/y"),
        ("ros2_float64_multiarray.mcap", &[], "/u", "/y"),
        ("json_value.mcap", &[], "/u [V]", "/y [um]"),
        (
            "json_nested.mcap",
            &["--field", "data.pos"],
            "/u [V]",
            "/y [um]",
        ),
    ] {
        let r = identify(&fixture(file), "1024", extra);
        assert_eq!(r["samples"], 4096, "{file}");
        assert_eq!(r["sample_rate_hz"], 50_000.0, "{file}");
        assert_eq!(
            (r["input"].as_str(), r["output"].as_str()),
            (Some(input), Some(output)),
            "{file}"
        );
        assert!(
            r["notes"][0]
                .as_str()
                .is_some_and(|n| n.contains("took /u as the input and /y as the output")),
            "{file}: {}",
            r["notes"]
        );
        // The same samples: the same model, to rounding.
        let d = rel_diff(&coefficients(&r), &want);
        assert!(d <= 1e-9, "{file}: model differs from the CSV's by {d:e}");
    }
}

#[test]
fn lz4_compressed_bag_reads_like_the_csv() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let csv = dir.path().join("first_1024.csv");
    csv_rows(&csv, 0..1024, |v| v);
    let r = identify(&fixture("ros2_lz4.mcap"), "256", &[]);
    assert_eq!(r["samples"], 1024);
    let d = rel_diff(
        &coefficients(&r),
        &coefficients(&identify(&csv, "256", &[])),
    );
    assert!(d <= 1e-9, "model differs from the CSV's by {d:e}");
}

#[test]
fn float32_bag_is_the_record_rounded_to_single_precision() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let rounded = dir.path().join("f32.csv");
    csv_rows(&rounded, 0..4096, |v| v as f32 as f64);
    let bag = identify(&fixture("ros2_float32.mcap"), "1024", &[]);
    let got = coefficients(&bag);
    // Decoded exactly: the model of the f32-rounded samples.
    let d = rel_diff(&got, &coefficients(&identify(&rounded, "1024", &[])));
    assert!(d <= 1e-9, "differs from the rounded CSV's model by {d:e}");
    // And close to the double-precision model: rounding to f32 perturbs each sample by
    // at most 2^-24 = 6e-8 relative, which a fit on this well-excited chirp passes on
    // with a gain of order one (4e-9 observed); 1e-6 leaves a factor 16 over the
    // perturbation itself and is far below any difference that matters (fit % moves
    // by under 1e-4 points).
    let full = coefficients(&identify(&fixture("ident_4k.csv"), "1024", &[]));
    let d = rel_diff(&got, &full);
    assert!(d <= 1e-6, "differs from the f64 model by {d:e}");
}

#[test]
fn extra_channels_are_listed_and_only_the_named_ones_are_used() {
    let f = fixture("ros2_extra_channels.mcap");
    let dir = tempfile::tempdir().expect("temporary directory");
    let model = dir.path().join("model.toml");
    let base = ["identify", s(&f), "--nk", "1", "-o", s(&model)];
    let with = |extra: &[&'static str]| {
        let mut v = base.to_vec();
        v.extend_from_slice(extra);
        v
    };
    // Three numeric channels and the node log: the user must choose; all are listed.
    let e = fails(&with(&[]));
    for part in [
        "3 channels, so name them with --input-channel and --output-channel",
        "/u (1024 samples at 50000 Hz)",
        "/y_ref (1024 samples at 50000 Hz)",
        "/rosout (not numeric: rcl_interfaces/msg/Log",
    ] {
        assert!(e.contains(part), "missing `{part}` in: {e}");
    }
    let e = fails(&with(&["--input-channel", "/u"]));
    assert!(
        e.contains("name both --input-channel and --output-channel") && e.contains("/y_ref"),
        "{e}"
    );
    let e = fails(&with(&["--input-channel", "/u", "--output-channel", "/v"]));
    assert!(
        e.contains("no channel `/v` (from --output-channel); the file has: /u"),
        "{e}"
    );
    let e = fails(&with(&[
        "--input-channel",
        "/u",
        "--output-channel",
        "/rosout",
    ]));
    assert!(
        e.contains("channel `/rosout` (from --output-channel) is not numeric"),
        "{e}"
    );
    assert!(!model.exists(), "a failed run wrote {}", model.display());

    // Named: the model of the same 1024 samples from CSV (with the old spellings
    // `--input`/`--output`, hidden aliases of `--input-channel`/`--output-channel`).
    let csv = dir.path().join("first_1k.csv");
    csv_rows(&csv, 0..1024, |v| v);
    let r = identify(&f, "256", &["--input", "u", "--output", "/y"]);
    assert_eq!(
        (r["input"].as_str(), r["output"].as_str()),
        (Some("/u"), Some("/y"))
    );
    let d = rel_diff(
        &coefficients(&r),
        &coefficients(&identify(&csv, "256", &[])),
    );
    assert!(d <= 1e-9, "model differs from the CSV's by {d:e}");
}

#[test]
fn mismatched_starts_and_lengths_are_aligned_and_reported() {
    // /y starts 3 samples after /u and ends 5 samples before it.
    let r = identify(&fixture("ros2_offset.mcap"), "256", &[]);
    let notes: Vec<&str> = r["notes"]
        .as_array()
        .expect("notes")
        .iter()
        .map(|n| n.as_str().expect("a note"))
        .collect();
    assert!(
        notes.contains(&"/y starts 3 samples after /u: dropped the first 3 input samples"),
        "{notes:?}"
    );
    assert!(
        notes.contains(
            &"lengths differ (1021 input, 1016 output samples after alignment): kept the common 1016"
        ),
        "{notes:?}"
    );
    assert_eq!(r["samples"], 1016);
    // The pairs kept are samples 3..1019 of the record.
    let dir = tempfile::tempdir().expect("temporary directory");
    let csv = dir.path().join("aligned.csv");
    csv_rows(&csv, 3..1019, |v| v);
    let d = rel_diff(
        &coefficients(&r),
        &coefficients(&identify(&csv, "256", &[])),
    );
    assert!(d <= 1e-9, "model differs from the aligned CSV's by {d:e}");
}

#[test]
fn bad_timing_and_samples_exit_2_and_write_nothing() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let model = dir.path().join("model.toml");
    let frf = dir.path().join("frf.csv");
    for (file, parts) in [
        (
            "ros2_gap.mcap",
            &[
                "channel /u",
                "non-uniform time stamps: step 420000 ns after message 499",
                "the median step is 19500 ns",
            ][..],
        ),
        (
            "ros2_misaligned.mcap",
            &[
                "channels /u and /y start 0.500 samples apart",
                "not aligned",
            ],
        ),
        (
            "ros2_nan.mcap",
            &["channel /y has a non-finite sample (NaN) at index 700"],
        ),
        (
            "json_nan.mcap",
            &["channel /y", "message 100", "NaN or Infinity"],
        ),
    ] {
        let f = fixture(file);
        let e = fails(&[
            "identify",
            s(&f),
            "--nk",
            "1",
            "-o",
            s(&model),
            "--frf-out",
            s(&frf),
        ]);
        assert!(e.contains(file), "{file}: the message names the file: {e}");
        for p in parts {
            assert!(e.contains(p), "{file}: missing `{p}` in: {e}");
        }
        assert!(
            !model.exists() && !frf.exists(),
            "{file}: a failed run wrote output"
        );
    }
}

#[test]
fn csv_records_with_non_finite_samples_or_bad_times_exit_2() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let model = dir.path().join("model.toml");
    for (name, body, part) in [
        (
            "inf.csv",
            "time_s,voltage_v,output_um\n0,1,0\n0.00002,inf,0.1\n0.00004,1,0.2\n",
            "channel voltage_v has a non-finite sample (inf) at index 1 (t = 0.000020 s)",
        ),
        (
            "nan.csv",
            "time_s,voltage_v,output_um\n0,1,0\n0.00002,2,NaN\n0.00004,1,0.2\n",
            "channel output_um has a non-finite sample (NaN) at index 1",
        ),
        (
            "gap.csv",
            "time_s,voltage_v,output_um\n0,1,0\n0.00002,2,1\n0.00008,1,0.2\n0.0001,1,0.2\n",
            "non-uniform time stamps in column time_s",
        ),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, body).expect("write the CSV");
        let e = fails(&["identify", s(&p), "--nk", "1", "-o", s(&model)]);
        assert!(e.contains(name) && e.contains(part), "{name}: {e}");
        assert!(!model.exists(), "{name}: wrote a model");
    }
}

#[test]
fn truncated_and_damaged_copies_exit_2_and_never_panic() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let cut = dir.path().join("cut.mcap");
    let model = dir.path().join("model.toml");
    for file in [
        "ros2_float64_multiarray.mcap",
        "json_nested.mcap",
        "ros2_extra_channels.mcap",
    ] {
        let bytes = std::fs::read(fixture(file)).expect("fixture");
        let n = bytes.len();
        // Inside the magic, the header, chunks, the summary, the footer, the end magic.
        for at in [0, 5, 8, 100, n / 3, n / 2, n - 300, n - 30, n - 8, n - 1] {
            std::fs::write(&cut, &bytes[..at]).expect("write the copy");
            let e = fails(&[
                "identify",
                s(&cut),
                "--input",
                "/u",
                "--output",
                "/y",
                "--field",
                "data.pos",
                "--nk",
                "1",
                "-o",
                s(&model),
            ]);
            assert!(
                e.contains("cut.mcap: corrupt or truncated MCAP file"),
                "{file} cut at {at} of {n}: {e}"
            );
            assert!(!model.exists(), "{file} cut at {at}: wrote a model");
        }
    }

    // A chunk index that claims a huge uncompressed size: refused before allocating.
    let bytes = std::fs::read(fixture("ros2_float64.mcap")).expect("fixture");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("the fixture has a summary");
    let ci = &summary.chunk_indexes[0];
    let mut pattern = ci.compressed_size.to_le_bytes().to_vec();
    pattern.extend_from_slice(&ci.uncompressed_size.to_le_bytes());
    let at = bytes
        .windows(16)
        .rposition(|w| w == pattern.as_slice())
        .expect("the chunk index's sizes in the summary")
        + 8;
    let mut huge = bytes.clone();
    huge[at..at + 8].copy_from_slice(&(1u64 << 62).to_le_bytes());
    let bad = dir.path().join("huge.mcap");
    std::fs::write(&bad, &huge).expect("write the copy");
    let e = fails(&["identify", s(&bad), "--nk", "1"]);
    // The summary's CRC covers the chunk index, so it is what refuses it (issue 11).
    assert!(
        e.contains("summary CRC mismatch")
            || e.contains("a chunk claims 4611686018427387904 uncompressed bytes, more than 64 times the file size"),
        "{e}"
    );

    // A bit flipped in the middle of each chunk's compressed data, read through the
    // summary and, with the file's end cut off, by the linear scan: the decompressor or
    // the chunk's CRC catches it.
    for (k, ci) in summary.chunk_indexes.iter().enumerate() {
        let at = (ci.compressed_data_offset().expect("offset") + ci.compressed_size / 2) as usize;
        let mut damaged = bytes.clone();
        damaged[at] ^= 0x01;
        for (name, data) in [
            (format!("flip{k}.mcap"), &damaged[..]),
            (format!("flip{k}_cut.mcap"), &damaged[..bytes.len() - 40]),
        ] {
            let p = dir.path().join(&name);
            std::fs::write(&p, data).expect("write the copy");
            let e = fails(&["identify", s(&p), "--nk", "1"]);
            assert!(
                e.contains(&format!("{name}: corrupt or truncated MCAP file")),
                "bit {at}: {e}"
            );
        }
    }
}

/// tests/fixtures/ident_4k.csv with its time column rewritten by `time` (header and
/// values), or dropped with `None`.
fn csv_with_time(out: &Path, time: Option<(&str, f64)>) {
    let text = std::fs::read_to_string(fixture("ident_4k.csv")).expect("the CSV fixture");
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    let rest = header.split_once(',').expect("a time column").1;
    let mut csv = match time {
        Some((h, _)) => format!("{h},{rest}\n"),
        None => format!("{rest}\n"),
    };
    for line in lines {
        let (t, cells) = line.split_once(',').expect("time");
        match time {
            Some((_, scale)) => {
                let t: f64 = t.parse().expect("a time");
                csv.push_str(&format!("{:?},{cells}\n", t * scale));
            }
            None => csv.push_str(&format!("{cells}\n")),
        }
    }
    std::fs::write(out, csv).expect("write the CSV");
}

#[test]
fn sample_rate_flag_must_agree_with_the_file_and_lie_in_1_mhz_to_1_ghz() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let model = dir.path().join("model.toml");
    let csv = fixture("ident_4k.csv");
    // A rate that contradicts the time column is refused, naming both.
    let e = fails(&[
        "identify",
        s(&csv),
        "--nk",
        "1",
        "--sample-rate",
        "5Hz",
        "-o",
        s(&model),
    ]);
    assert!(
        e.contains("ident_4k.csv")
            && e.contains("--sample-rate 5 Hz disagrees with the time stamps in column time_s")
            && e.contains("(50000 Hz)"),
        "{e}"
    );
    assert!(!model.exists(), "a refused rate wrote a model");
    // One that agrees (within 1e-6 relative) is accepted.
    let want = coefficients(&identify(&csv, "1024", &[]));
    for rate in ["50kHz", "50.00001kHz"] {
        let r = identify(&csv, "1024", &["--sample-rate", rate]);
        assert_eq!(r["sample_rate_hz"], 50_000.0, "{rate}");
        assert_eq!(coefficients(&r), want, "{rate}");
    }
    let e = fails(&[
        "identify",
        s(&csv),
        "--nk",
        "1",
        "--sample-rate",
        "50.0001kHz",
    ]);
    assert!(e.contains("disagrees") && e.contains("50000.1"), "{e}");
    // Rates outside 1 mHz .. 1 GHz are refused, and not printed with 300 digits.
    let notime = dir.path().join("notime.csv");
    csv_with_time(&notime, None);
    for rate in ["1e300Hz", "0.0005Hz", "1001MHz"] {
        let e = fails(&["identify", s(&notime), "--nk", "1", "--sample-rate", rate]);
        assert!(
            e.contains("notime.csv: --sample-rate")
                && e.contains("outside the sample rates accepted, 1 mHz to 1 GHz"),
            "{rate}: {e}"
        );
        assert!(e.len() < 300 && !e.contains("00000000"), "{rate}: {e}");
    }
    let r = identify(&notime, "1024", &["--sample-rate", "50kHz"]);
    assert_eq!(coefficients(&r), want);
    // An MCAP file has its own rate too.
    let step = root().join("data/records/step5v.mcap");
    let bj = root().join("data/plant/actuator_bj.toml");
    let e = fails(&["compare", s(&bj), s(&step), "--sample-rate", "5Hz"]);
    assert!(
        e.contains("step5v.mcap: --sample-rate 5 Hz disagrees with the rate of channel /u"),
        "{e}"
    );
    ok_json(&[
        "compare",
        s(&bj),
        s(&step),
        "--sample-rate",
        "50kHz",
        "--json",
    ]);
}

#[test]
fn csv_time_columns_are_read_in_their_unit() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let want = coefficients(&identify(&fixture("ident_4k.csv"), "1024", &[]));
    // `time [ms]` used to be read as seconds: 50 Hz instead of 50 kHz.
    for (header, scale) in [("time [ms]", 1e3), ("t (us)", 1e6), ("time [s]", 1.0)] {
        let p = dir.path().join("t.csv");
        csv_with_time(&p, Some((header, scale)));
        let r = identify(&p, "1024", &[]);
        assert_eq!(r["sample_rate_hz"], 50_000.0, "{header}");
        let d = rel_diff(&coefficients(&r), &want);
        assert!(d < 1e-9, "{header}: model differs by {d:e}");
    }
    let p = dir.path().join("minutes.csv");
    csv_with_time(&p, Some(("time [min]", 1.0 / 60.0)));
    let e = fails(&["identify", s(&p), "--nk", "1"]);
    assert!(
        e.contains("minutes.csv: time column time [min] is in `min`: expected s, ms, us or ns"),
        "{e}"
    );
}

/// `compare MODEL data/records/step5v.mcap --json`.
fn compare_step(model: &Path) -> serde_json::Value {
    let step = root().join("data/records/step5v.mcap");
    ok_json(&["compare", s(model), s(&step), "--json"])
}

#[test]
fn compare_says_when_coloured_residuals_void_the_cross_correlation_bound() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let oe = dir.path().join("oe.toml");
    let ident = root().join("data/records/ident.mcap");
    ok_text(&[
        "identify",
        s(&ident),
        "--structure",
        "oe",
        "--nk",
        "1",
        "-o",
        s(&oe),
    ]);
    // The OE model's plant part is right, but its residuals are coloured (the records'
    // noise is C/D e, Eq 3.12): the plain test's 51 of 51 lags mean nothing.
    let v = compare_step(&oe);
    assert_eq!(v["residual_cross_outside"], 51, "{v}");
    assert_eq!(v["residual_auto_lags"], 25);
    assert_eq!(v["residual_cross_lags"], 51);
    assert_eq!(v["residual_auto_chance_limit"], 2);
    assert_eq!(v["residual_cross_chance_limit"], 3);
    assert!(v["residual_auto_outside"].as_u64().unwrap() > 2, "{v}");
    assert_eq!(v["residual_white"], false);
    let w = v["residual_warning"].as_str().expect("a warning");
    assert!(
        w.contains("residuals are not white")
            && w.contains("not valid for the input cross-correlation")
            && w.contains("overstates its significance")
            && w.contains("--structure bj or armax"),
        "{w}"
    );
    // Prewhitened by an AR model of the residuals, it passes, as the true model does.
    let pw = &v["prewhitened"];
    assert_eq!(pw["ar_order"], 30, "{v}");
    assert_eq!(pw["residual_auto_outside"], 0, "{v}");
    assert_eq!(pw["residual_cross_outside"], 0, "{v}");
    assert_eq!(pw["residual_white"], true);
    assert_eq!(pw["residual_cross_within_chance"], true);
    let step = root().join("data/records/step5v.mcap");
    let t = ok_text(&["compare", s(&oe), s(&step)]);
    assert!(
        t.contains("51 of 51 input cross-correlation lags outside the 99 % bound")
            && t.contains("warning: the residuals are not white")
            && t.contains("prewhitened by an AR(30) model of the residuals (Ljung 1999, 16.6)")
            && t.contains("0 of 51 input cross-correlation lags outside the bound: within chance"),
        "{t}"
    );
    // The true Box-Jenkins model: white residuals, 0 of 51, no warning.
    let bj = root().join("data/plant/actuator_bj.toml");
    let v = compare_step(&bj);
    assert_eq!(v["residual_white"], true, "{v}");
    assert_eq!(v["residual_cross_outside"], 0, "{v}");
    assert!(v["residual_warning"].is_null(), "{v}");
    assert_eq!(v["prewhitened"]["residual_cross_outside"], 0, "{v}");
    let t = ok_text(&["compare", s(&bj), s(&step)]);
    // (The step is poor validation data for any model, which compare also says.)
    assert!(
        !t.contains("warning: the residuals") && !t.contains("prewhitened"),
        "{t}"
    );
    // The prewhitened test still sees a wrong plant: the true B/F with 5 % less gain.
    let text = std::fs::read_to_string(&bj).expect("the BJ plant file");
    let low = text
        .replace(
            "b = [0.0, -0.0199, 0.03581, -0.02098, 0.0006357]",
            "b = [0.0, -0.018905, 0.0340195, -0.019931, 0.000603915]",
        )
        .replace("c = [1.0, 0.5793]", "c = [1.0]")
        .replace("d = [1.0, -0.4078]", "d = [1.0]");
    assert_ne!(low, text);
    let low_path = dir.path().join("oe_low_gain.toml");
    std::fs::write(&low_path, low).expect("write the plant file");
    let v = compare_step(&low_path);
    assert_eq!(v["residual_white"], false, "{v}");
    assert_eq!(v["prewhitened"]["residual_white"], true, "{v}");
    assert_eq!(v["prewhitened"]["residual_cross_outside"], 51, "{v}");
    assert_eq!(v["prewhitened"]["residual_cross_within_chance"], false);
}

// ---- issue 10 item 10: records as other tools write them (tests/fixtures/csv_*, made by
// tests/crosscheck/make_csv_fixtures.py from the first 1024 samples of ident_4k.csv).

/// The first 1024 rows of ident_4k.csv with each value mapped by `f`, identified.
fn first_1024(dir: &Path, f: impl Fn(f64) -> f64) -> Vec<f64> {
    let csv = dir.join("first_1024.csv");
    csv_rows(&csv, 0..1024, f);
    coefficients(&identify(&csv, "256", &[]))
}

/// The notes of a report, as strings.
fn notes(r: &serde_json::Value) -> Vec<String> {
    r["notes"]
        .as_array()
        .unwrap_or_else(|| panic!("notes in {r}"))
        .iter()
        .map(|n| n.as_str().expect("a note").to_string())
        .collect()
}

#[test]
fn csv_as_pandas_matlab_labview_and_excel_write_it_gives_the_model_of_the_samples() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let want = first_1024(dir.path(), |v| v);
    // LabVIEW's file has the samples printed with %.6f.
    let want_6 = first_1024(dir.path(), |v| format!("{v:.6}").parse().expect("a number"));
    for (file, extra, want, note) in [
        (
            "csv_pandas_index.csv",
            &[][..],
            &want,
            Some("dropped the unnamed first column"),
        ),
        ("csv_pandas_quoted_ms.csv", &[], &want, None),
        ("csv_matlab_timetable.csv", &[], &want, None),
        ("csv_excel_de.csv", &[], &want, Some("decimal comma")),
        ("csv_trailing_commas.csv", &[], &want, None),
        ("csv_labview.txt", &[], &want_6, None),
        (
            "csv_matlab_writematrix.csv",
            &["--sample-rate", "50kHz"],
            &want,
            Some("no header line: the columns are called col1 .. col2"),
        ),
    ] {
        let r = identify(&fixture(file), "256", extra);
        assert_eq!(r["samples"], 1024, "{file}");
        assert_eq!(r["sample_rate_hz"], 50_000.0, "{file}");
        // 15 significant digits (MATLAB, Excel) move the model by about 1e-13.
        let d = rel_diff(&coefficients(&r), want);
        assert!(d <= 1e-9, "{file}: model differs from the CSV's by {d:e}");
        if let Some(n) = note {
            assert!(
                notes(&r).iter().any(|x| x.contains(n)),
                "{file}: {:?}",
                notes(&r)
            );
        }
    }
    // Units from the headers, quoted or not.
    let r = identify(&fixture("csv_pandas_quoted_ms.csv"), "256", &[]);
    assert_eq!(
        (r["input"].as_str(), r["output"].as_str()),
        (Some("voltage_v [V]"), Some("output_um [um]"))
    );
}

#[test]
fn a_record_with_no_rate_is_reported_in_samples_and_cycles_per_sample() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let f = fixture("csv_matlab_writematrix.csv");
    let r = identify(&f, "256", &[]);
    assert!(r["sample_rate_hz"].is_null(), "{r}");
    assert_eq!(r["frequency_unit"], "cycles/sample");
    assert!(
        notes(&r)
            .iter()
            .any(|n| n.contains("no time column and no --sample-rate")),
        "{r}"
    );
    let t = ok_text(&[
        "identify",
        s(&f),
        "--structure",
        "oe",
        "--nk",
        "1",
        "--nperseg",
        "256",
    ]);
    assert!(
        t.contains("1024 samples at no stated sample rate (frequencies in cycles/sample)"),
        "{t}"
    );
    assert!(t.contains("cycles/sample  damping"), "{t}");
    assert!(!t.contains("Hz"), "a record with no rate printed Hz: {t}");
    // No model or FRF file with a made-up period; nothing written.
    let model = dir.path().join("m.toml");
    let e = fails(&["identify", s(&f), "--nk", "1", "-o", s(&model)]);
    assert!(
        e.contains("csv_matlab_writematrix.csv") && e.contains("give the rate with --sample-rate"),
        "{e}"
    );
    assert!(!model.exists());
    // compare takes it at the model's rate and says so.
    let bj = root().join("data/plant/actuator_bj.toml");
    let v = ok_json(&["compare", s(&bj), s(&f), "--json"]);
    assert!(
        notes(&v).iter().any(|n| n.contains("taken at the model's")),
        "{v}"
    );
}

/// `simulate --input FILE EXTRA... --json`.
fn simulate_input(file: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["simulate", "--input", s(file), "--json"];
    args.extend_from_slice(extra);
    ok_json(&args)
}

#[test]
fn simulate_input_picks_its_channel_as_identify_does() {
    // The same 1024 voltages, from five files with other channel names: the same run.
    let want = simulate_input(&fixture("csv_pandas_index.csv"), &[]);
    assert!((num(&want, "duration_s") - 0.02048).abs() < 1e-12, "{want}");
    for (file, extra) in [
        ("csv_pandas_quoted_ms.csv", &[][..]),
        ("csv_trailing_commas.csv", &[]),
        ("csv_matlab_writematrix.csv", &["--sample-rate", "50kHz"]),
        ("ros2_extra_channels.mcap", &[]),
        ("ros2_jitter5.mcap", &[]),
        ("ros2_extra_channels.mcap", &["--input-channel", "u"]),
    ] {
        let v = simulate_input(&fixture(file), extra);
        for k in [
            "duration_s",
            "u_max_v",
            "u_min_v",
            "max_abs_error_um",
            "ise_um2_s",
        ] {
            let (a, b) = (v[k].as_f64().unwrap(), want[k].as_f64().unwrap());
            assert!(
                (a - b).abs() <= 1e-9 * b.abs(),
                "{file} {extra:?}: {k} {a} vs {b}"
            );
        }
    }
    // Named by the identify flags; a column in another unit is refused.
    let f = fixture("csv_excel_de.csv");
    let e = fails(&["simulate", "--input", s(&f), "--input-channel", "y"]);
    assert!(
        e.contains("csv_excel_de.csv: channel y is in um, expected a voltage in V"),
        "{e}"
    );
    let e = fails(&[
        "simulate",
        "--input",
        s(&fixture("csv_matlab_writematrix.csv")),
    ]);
    assert!(e.contains("give the rate with --sample-rate"), "{e}");
    let e = fails(&[
        "simulate",
        "--input",
        s(&fixture("ros2_extra_channels.mcap")),
        "--input-channel",
        "/w",
    ]);
    assert!(
        e.contains("no numeric channel named /w") && e.contains("/y_ref"),
        "{e}"
    );
}

// ---- issue 10 item 12: ROS 2 bags as recorded (tests/fixtures/ros2_jitter*.mcap, made by
// tests/crosscheck/make_ros2_fixtures.py: /u and /y logged independently, +-1 % and +-5 %).

#[test]
fn independently_stamped_bags_are_put_on_one_grid_with_the_jitter_reported() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let want = first_1024(dir.path(), |v| v);
    for (file, max_u) in [("ros2_jitter1.mcap", "1.0"), ("ros2_jitter5.mcap", "5.0")] {
        let f = fixture(file);
        for extra in [&[][..], &["--sample-rate", "50kHz"]] {
            let r = identify(&f, "256", extra);
            assert_eq!(r["samples"], 1024, "{file}");
            assert_eq!(r["sample_rate_hz"], 50_000.0, "{file} {extra:?}");
            // Nearest sample: the recorded values, so the model of the CSV's samples.
            let d = rel_diff(&coefficients(&r), &want);
            assert!(d <= 1e-9, "{file}: model differs from the CSV's by {d:e}");
            let n = notes(&r);
            let grid = n
                .iter()
                .find(|x| x.contains("uniform grid"))
                .expect("a note");
            assert!(
                grid.contains("by nearest sample") && grid.contains(&format!("/u max {max_u}")),
                "{file}: {grid}"
            );
        }
        // A nominal rate 1 % off drifts 10 periods over the bag: refused, naming both.
        let e = fails(&["identify", s(&f), "--nk", "1", "--sample-rate", "50.5kHz"]);
        assert!(
            e.contains(file)
                && e.contains("uniform grid at 50500 Hz (--sample-rate; the stamps give 50000")
                && e.contains("at most 10.000 % is accepted"),
            "{e}"
        );
    }
    // compare validates on the aligned bag as on the CSV.
    let model = dir.path().join("m.toml");
    let csv = dir.path().join("first_1024.csv");
    ok_text(&[
        "identify",
        s(&csv),
        "--structure",
        "oe",
        "--nk",
        "1",
        "--nperseg",
        "256",
        "-o",
        s(&model),
    ]);
    let a = ok_json(&["compare", s(&model), s(&csv), "--json"]);
    let b = ok_json(&[
        "compare",
        s(&model),
        s(&fixture("ros2_jitter1.mcap")),
        "--json",
    ]);
    assert_eq!(a["fit_percent"], b["fit_percent"], "{a} {b}");
}

// ---- issue 11 (CSV parts): NaN times, huge headers, huge time steps.

#[test]
fn csv_nan_times_huge_headers_and_huge_steps_exit_2_without_panic() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let bj = root().join("data/plant/actuator_bj.toml");
    // A NaN time: NaN comparisons are false, so it used to pass identify and compare.
    let nan = dir.path().join("nan_t.csv");
    let mut text = String::from("time_s,voltage_v,output_um\n");
    for k in 0..300 {
        let t = if k == 100 {
            "NaN".to_string()
        } else {
            format!("{}", k as f64 * 2e-5)
        };
        text.push_str(&format!("{t},{},{}\n", (k % 7) as f64, (k % 5) as f64));
    }
    std::fs::write(&nan, text).expect("write");
    for args in [
        vec!["identify", s(&nan), "--nk", "1"],
        vec!["compare", s(&bj), s(&nan)],
        vec!["simulate", "--input", s(&nan)],
    ] {
        let e = fails(&args);
        assert!(
            e.contains("nan_t.csv, line 102: NaN in column time_s is not finite"),
            "{args:?}: {e}"
        );
    }
    // 10^7 columns: refused on the header, with a short message.
    let wide = dir.path().join("wide.csv");
    let mut header = "c,".repeat(10_000_000);
    header.push_str("c\n0\n");
    std::fs::write(&wide, header).expect("write");
    let e = fails(&["identify", s(&wide), "--nk", "1"]);
    assert!(
        e.contains(
            "wide.csv: the header has 10000001 columns, more than the 1024 a record may have"
        ),
        "{}",
        &e[..e.len().min(500)]
    );
    assert!(e.len() < 400, "a {} byte message", e.len());
    // Time steps of 1e300 s: a held signal of 1e300 samples is refused, not allocated.
    let big = dir.path().join("big.csv");
    std::fs::write(&big, "time_s,voltage_v,reference_um\n0,0,0\n1e300,1,1\n").expect("write");
    for args in [
        vec!["simulate", "--input", s(&big)],
        vec!["simulate", "--reference", s(&big)],
        vec!["simulate", "--input", s(&big), "--plant", s(&bj)],
    ] {
        let e = fails(&args);
        assert!(
            e.contains("big.csv: its time span of 1e300 s") && e.contains("more than the 67108864"),
            "{args:?}: {e}"
        );
    }
    // A record listing many channels names a handful and counts the rest.
    let many = dir.path().join("many.csv");
    let names: Vec<String> = (0..200).map(|k| format!("ch{k}")).collect();
    let row: Vec<&str> = vec!["1"; 200];
    std::fs::write(
        &many,
        format!(
            "t,{}\n0,{}\n1e-3,{}\n",
            names.join(","),
            row.join(","),
            row.join(",")
        ),
    )
    .expect("write");
    let e = fails(&["identify", s(&many), "--nk", "1"]);
    assert!(
        e.contains("200 channels") && e.contains("and 192 more"),
        "{e}"
    );
    assert!(e.len() < 600, "{e}");
}
