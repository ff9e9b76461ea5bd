//! End-to-end tests of the noise model as spectra (issue 16, item 3): `noise REC --fit`
//! and `noise REC -o plant.toml` on a seeded record at rest, the written table read by
//! `budget` and `simulate --noise`, the `[noise]` table's refusals; and `budget` of a
//! general (notch-PI) controller file. The estimate against scipy.signal.welch:
//! tests/crosscheck/noise_spectrum.py.

use std::path::Path;

use crate::common::{fails, num, ok, ok_json, rel, root};

const FS: f64 = 500.0;
/// White level (um/sqrt(Hz)) and the floor sine's peak (um) of the record.
const W: f64 = 3e-5;
const PEAK: f64 = 0.02;

/// 200 s at 500 Hz: white noise of level `W` and a 0.3 Hz sine of peak `PEAK` (the
/// thesis's floor, 2.7), as CSV.
fn record(path: &Path) {
    let n = (200.0 * FS) as usize;
    let white = plant::signal::white_noise(n, W * (FS / 2.0).sqrt(), 11);
    let mut s = String::from("time_s,position_um\n");
    for (k, e) in white.iter().enumerate() {
        let t = k as f64 / FS;
        let y = e + PEAK * (std::f64::consts::TAU * 0.3 * t).sin();
        s += &format!("{t},{y}\n");
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn noise_fit_recovers_the_record_and_its_table_is_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rest.csv");
    record(&rec);
    let r = rec.to_str().unwrap();
    let j = ok_json(&["noise", r, "--fit", "--no-corner", "--json"]);
    assert!(rel(num(&j, "white_um_per_rthz"), W) < 0.03, "{j}");
    let band = &j["bands"][0];
    // The sine's RMS, PEAK / sqrt 2 = 14.14 nm.
    assert!(
        rel(num(band, "rms_nm"), PEAK / 2f64.sqrt() * 1e3) < 0.02,
        "{j}"
    );
    // The round trip: the model integrates to the record's RMS.
    assert!(
        rel(num(&j, "model_rms_nm"), num(&j, "record_rms_nm")) < 0.02,
        "{j}"
    );

    let plant = dir.path().join("plant.toml");
    let p = plant.to_str().unwrap();
    ok(&["noise", r, "--no-corner", "-o", p]);
    let text = std::fs::read_to_string(&plant).unwrap();
    assert!(
        text.contains("white_um_per_rthz") && text.contains("[[noise.band]]"),
        "{text}"
    );
    assert!(
        !text.contains("\n[disturbance]\n"),
        "the band replaces it: {text}"
    );
    // Written again into the same file: the table is replaced, not added twice.
    ok(&["noise", r, "--no-corner", "-o", p]);
    let again = std::fs::read_to_string(&plant).unwrap();
    assert_eq!(again.matches("\n[noise]\n").count(), 1, "{again}");

    let b = ok_json(&["budget", p, "--json"]);
    let names: Vec<&str> = b["sources"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert!(names.iter().any(|n| n.contains("pm/rtHz")), "{names:?}");
    assert!(
        names.iter().any(|n| n.contains("floor disturbance")),
        "{names:?}"
    );
    ok(&[
        "simulate",
        "--plant",
        p,
        "--noise",
        "--duration",
        "0.05s",
        "--json",
    ]);
}

#[test]
fn noise_o_keeps_the_files_amplifier_noise() {
    // The fit cannot see the amplifier's noise in a position record: the level the
    // file gives survives the table's replacement (it was dropped with the old table).
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rest.csv");
    record(&rec);
    let plant = dir.path().join("plant.toml");
    let thesis = std::fs::read_to_string(root().join("data/plant/thesis.toml")).unwrap();
    let with_amp = thesis.replace("[noise]\n", "[noise]\namplifier_v_per_rthz = 3e-5\n");
    assert_ne!(with_amp, thesis);
    std::fs::write(&plant, with_amp).unwrap();
    let p = plant.to_str().unwrap();
    ok(&["noise", rec.to_str().unwrap(), "--no-corner", "-o", p]);
    let text = std::fs::read_to_string(&plant).unwrap();
    let level = text
        .lines()
        .find_map(|l| l.strip_prefix("amplifier_v_per_rthz = "))
        .map(|v| v.trim().parse::<f64>().unwrap());
    assert!(text.contains("white_um_per_rthz"), "{text}");
    assert_eq!(level, Some(3e-5), "{text}");
    let b = ok_json(&["budget", p, "--json"]);
    let amp = b["sources"].as_array().unwrap().iter().any(|s| {
        s["name"]
            .as_str()
            .unwrap()
            .contains("amplifier noise (30.000 uV/rtHz")
    });
    assert!(amp, "{b}");
}

#[test]
fn a_noise_table_with_both_forms_or_two_bands_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let base = include_str!("../../data/plant/thesis.toml");
    let cut = base.find("\n[disturbance]\n").unwrap() + 1;
    let both = format!(
        "{}[noise]\nsd_um = 0.002\nc = [1.0]\nd = [1.0]\nwhite_um_per_rthz = 1e-5\n",
        &base[..cut]
    );
    let f = dir.path().join("both.toml");
    std::fs::write(&f, both).unwrap();
    let err = fails(&["budget", f.to_str().unwrap()]);
    assert!(
        err.contains("noise.sd_um") && err.contains("not both"),
        "{err}"
    );
    let two = format!(
        "{}[noise]\nwhite_um_per_rthz = 1e-5\n[[noise.band]]\nlo_hz = 0.1\nhi_hz = 0.5\nrms_um = 0.01\n[[noise.band]]\nlo_hz = 1.0\nhi_hz = 2.0\nrms_um = 0.01\n",
        &base[..cut]
    );
    std::fs::write(&f, two).unwrap();
    let err = fails(&["budget", f.to_str().unwrap()]);
    assert!(
        err.contains("noise.band") && err.contains("one disturbance band"),
        "{err}"
    );
}

#[test]
fn a_record_too_short_for_the_resolution_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("short.csv");
    let mut s = String::from("time_s,position_um\n");
    for k in 0..5000 {
        s += &format!("{},{}\n", k as f64 / FS, (k % 7) as f64 * 1e-4);
    }
    std::fs::write(&rec, s).unwrap();
    let err = fails(&["noise", rec.to_str().unwrap(), "--fit"]);
    assert!(err.contains("--resolution"), "{err}");
}

/// A general controller file (the notch-PI of `tune --method notch-pi`) is budgeted
/// through its Cy; under the thesis's converters the white model flags the DAC and the
/// hunting is predicted instead.
#[test]
fn budget_of_a_notch_pi_controller_file() {
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("notch.toml");
    let cs = c.to_str().unwrap();
    ok(&["tune", "--method", "notch-pi", "-o", cs]);
    let j = ok_json(&["budget", "--controller", cs, "--json"]);
    assert_eq!(j["controller"]["kind"], "general", "{j}");
    assert_eq!(j["prediction"], true, "{j}");
    assert_eq!(j["limit_cycle"]["quasi_static"], true, "{j}");
    let sensor = j["sources"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"].as_str().unwrap().starts_with("sensor noise"))
        .unwrap();
    // crates/control/tests/budget_vs_simulate.rs: 1.208 nm, and 10 seeded runs agree.
    assert!(rel(num(sensor, "rms_nm"), 1.208) < 0.01, "{j}");
}
