//! End-to-end tests of the lab record formats (issue 17): MAT-files v5 written by
//! scipy.io.savemat, NumPy .npy/.npz by numpy and LabVIEW TDMS by npTDMS (the fixtures
//! tests/fixtures/lab_*, made by tests/crosscheck/make_lab_fixtures.py from
//! tests/fixtures/lab_ident.mcap, a shortened record made as data/records/ident.mcap is).
//! Each must give the model identified from the MCAP original, to 1e-12; each hostile
//! file (truncated, a huge size claim, NaN, a wrong dtype, a non-numeric variable) must
//! exit 2 with a message naming the file and the variable, never panic.

use std::path::{Path, PathBuf};

use crate::common::{fails, ok_json, ok_text, root};

fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures").join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// `identify FILE --structure oe --nk 1 --nperseg 1024 --json EXTRA...`.
fn identify(file: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "identify",
        s(file),
        "--structure",
        "oe",
        "--nk",
        "1",
        "--nperseg",
        "1024",
        "--json",
    ];
    args.extend_from_slice(extra);
    ok_json(&args)
}

/// The identified model's B and F coefficients, one vector.
fn coefficients(r: &serde_json::Value) -> Vec<f64> {
    ["b", "f"]
        .iter()
        .flat_map(|k| {
            r["model"][k]
                .as_array()
                .unwrap_or_else(|| panic!("model.{k} in {r}"))
        })
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// The largest |a - b| / max|b| over the coefficients.
fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs() / scale))
}

/// A copy of fixture `name` in `dir` with `f` applied to its bytes.
fn patched(dir: &Path, name: &str, f: impl FnOnce(&mut Vec<u8>)) -> PathBuf {
    let mut b = std::fs::read(fixture(name)).expect("the fixture");
    f(&mut b);
    let p = dir.join(name);
    std::fs::write(&p, b).expect("write the copy");
    p
}

fn find(hay: &[u8], needle: &[u8]) -> usize {
    hay.windows(needle.len())
        .position(|w| w == needle)
        .expect("pattern in the fixture")
}

#[test]
fn every_lab_format_gives_the_model_of_the_mcap_original() {
    let want = coefficients(&identify(&fixture("lab_ident.mcap"), &[]));
    for (file, extra, units) in [
        ("lab_ident.mat", &[][..], true),
        (
            "lab_struct.mat",
            &["--input-channel", "voltage", "--output-channel", "position"][..],
            true,
        ),
        ("lab_controldesk.mat", &[][..], true),
        ("lab_iddata.mat", &[][..], true),
        ("lab_ident.npz", &[][..], true),
        ("lab_deflated.npz", &[][..], false),
        ("lab_ident.npy", &["--sample-rate", "50kHz"][..], false),
        ("lab_ident.tdms", &[][..], true),
    ] {
        let r = identify(&fixture(file), extra);
        let d = max_rel(&coefficients(&r), &want);
        assert!(
            d <= 1e-12,
            "{file}: coefficients differ by {d:e} from the MCAP original's"
        );
        assert_eq!(r["samples"], 4096, "{file}");
        assert_eq!(r["sample_rate_hz"], 50000.0, "{file}");
        if units {
            assert_eq!(
                (r["input_unit"].as_str(), r["output_unit"].as_str()),
                (Some("V"), Some("um")),
                "{file}"
            );
        }
    }
}

#[test]
fn a_struct_of_signals_is_identified_with_the_channel_flags_alone() {
    let out = ok_text(&[
        "identify",
        s(&fixture("lab_struct.mat")),
        "--input-channel",
        "voltage",
        "--output-channel",
        "position",
    ]);
    assert!(out.contains("voltage") && out.contains("position"), "{out}");
}

#[test]
fn float32_fortran_npy_gives_the_model_of_its_values_in_c_order_float64() {
    let dir = tempfile::tempdir().expect("temp dir");
    // The C-order float64 fixture with each value rounded to float32.
    let c = patched(dir.path(), "lab_ident.npy", |b| {
        let start = b.len() - 4096 * 2 * 8;
        for k in (start..b.len()).step_by(8) {
            let x = f64::from_le_bytes(b[k..k + 8].try_into().expect("8 bytes"));
            b[k..k + 8].copy_from_slice(&f64::from(x as f32).to_le_bytes());
        }
    });
    let fs = ["--sample-rate", "50kHz"];
    let want = coefficients(&identify(&c, &fs));
    let got = coefficients(&identify(&fixture("lab_f32_fortran.npy"), &fs));
    let d = max_rel(&got, &want);
    assert!(
        d <= 1e-12,
        "Fortran float32 vs C float64 of the same values: {d:e}"
    );
}

#[test]
fn simulate_input_reads_a_mat_file_as_it_reads_the_mcap() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut outs = Vec::new();
    for f in ["lab_ident.mcap", "lab_ident.mat", "lab_ident.tdms"] {
        let out = dir.path().join(format!("{f}.csv"));
        ok_text(&[
            "simulate",
            "--input",
            s(&fixture(f)),
            "--plant",
            s(&root().join("data/plant/actuator_bj.toml")),
            "-o",
            s(&out),
        ]);
        outs.push(std::fs::read(&out).expect("the output"));
    }
    assert!(
        outs[0] == outs[1] && outs[0] == outs[2],
        "simulate --input differs between formats"
    );
}

#[test]
fn truncated_files_exit_2_naming_the_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    for name in [
        "lab_ident.mat",
        "lab_struct.mat",
        "lab_ident.npz",
        "lab_deflated.npz",
        "lab_ident.npy",
        "lab_ident.tdms",
    ] {
        let len = std::fs::metadata(fixture(name)).expect("fixture").len() as usize;
        // (Not at len / 2: the TDMS fixture's two segments meet there, a valid file.)
        for cut in [0, 9, 100, len / 3, len / 2 + 7, len - 1] {
            let p = patched(dir.path(), name, |b| b.truncate(cut));
            let err = fails(&["identify", s(&p), "--sample-rate", "50kHz"]);
            assert!(err.contains(name), "{name} cut at {cut}: {err}");
        }
    }
}

#[test]
fn huge_size_claims_are_refused_before_allocation() {
    let dir = tempfile::tempdir().expect("temp dir");
    // MAT: the dimensions of u (4096 x 1, miINT32) claim 2^31-1 x 2^31-1 elements.
    let mat = patched(dir.path(), "lab_ident.mat", |b| {
        let at = find(b, &[5, 0, 0, 0, 8, 0, 0, 0, 0, 0x10, 0, 0, 1, 0, 0, 0]) + 8;
        b[at..at + 8].copy_from_slice(&[0xff, 0xff, 0xff, 0x7f, 0xff, 0xff, 0xff, 0x7f]);
    });
    let err = fails(&["identify", s(&mat)]);
    assert!(
        err.contains("lab_ident.mat") && err.contains("claim"),
        "{err}"
    );
    // .npy: the shape claims 10^15 rows (the header keeps its length).
    let npy = patched(dir.path(), "lab_ident.npy", |b| {
        let at = find(b, b"(4096, 2)");
        b.splice(at..at + 9, b"(1000000000000000, 2)".iter().copied());
        let nl = find(b, b"\n");
        b.drain(nl - 12..nl);
    });
    let err = fails(&["identify", s(&npy), "--sample-rate", "50kHz"]);
    assert!(
        err.contains("claims") && err.contains("1000000000000000"),
        "{err}"
    );
    // TDMS: channel u's raw data index claims 2^60 values per chunk.
    let tdms = patched(dir.path(), "lab_ident.tdms", |b| {
        let at = find(b, &[10, 0, 0, 0, 1, 0, 0, 0, 0, 8, 0, 0, 0, 0, 0, 0]) + 8;
        b[at..at + 8].copy_from_slice(&(1u64 << 60).to_le_bytes());
    });
    let err = fails(&["identify", s(&tdms)]);
    assert!(
        err.contains("lab_ident.tdms") && err.contains("claims more values"),
        "{err}"
    );
}

#[test]
fn nan_wrong_dtype_and_text_are_named() {
    let dir = tempfile::tempdir().expect("temp dir");
    let nan = patched(dir.path(), "lab_ident.npy", |b| {
        let at = b.len() - 4096 * 2 * 8 + (700 * 2 + 1) * 8;
        b[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    });
    let err = fails(&["identify", s(&nan), "--sample-rate", "50kHz"]);
    assert!(
        err.contains("channel 1") && err.contains("index 700"),
        "{err}"
    );
    let int = patched(dir.path(), "lab_ident.npy", |b| {
        let at = find(b, b"'<f8'");
        b[at + 2] = b'i';
    });
    let err = fails(&["identify", s(&int), "--sample-rate", "50kHz"]);
    assert!(
        err.contains("dtype <i8") && err.contains("float64 expected"),
        "{err}"
    );
    let err = fails(&[
        "identify",
        s(&fixture("lab_ident.mat")),
        "--input-channel",
        "note",
        "--output-channel",
        "y",
    ]);
    assert!(
        err.contains("`note`") && err.contains("not numeric (char)"),
        "{err}"
    );
    let err = fails(&[
        "identify",
        s(&fixture("lab_deflated.npz")),
        "--input-channel",
        "label",
        "--output-channel",
        "y",
    ]);
    assert!(err.contains("`label`") && err.contains("text"), "{err}");
}

#[test]
fn a_v73_mat_file_and_a_file_with_many_variables_get_clear_messages() {
    let dir = tempfile::tempdir().expect("temp dir");
    let v73 = dir.path().join("big.mat");
    let mut h = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Tue Dec 16 00:00:00 2025 HDF5 schema 1.00 .".to_vec();
    h.resize(124, b' ');
    h.extend_from_slice(&[0, 2, b'I', b'M']);
    h.resize(1024, 0);
    std::fs::write(&v73, h).expect("write");
    let err = fails(&["identify", s(&v73)]);
    assert!(err.contains("7.3") && err.contains("-v7"), "{err}");
    // Twelve columns: the message lists a handful and says how many more.
    let many = patched(dir.path(), "lab_ident.npy", |b| {
        let at = find(b, b"(4096, 2)");
        b.splice(at..at + 9, b"(682, 12)".iter().copied());
        b.truncate(b.len() - (4096 * 2 - 682 * 12) * 8);
    });
    let err = fails(&["identify", s(&many), "--sample-rate", "50kHz"]);
    assert!(
        err.contains("12 channels") && err.contains("and 4 more"),
        "{err}"
    );
}
