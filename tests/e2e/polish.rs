//! What a person reads (issue 12 items 4, 9 and 11): `compare -o`, statuses in words, files
//! without float noise, messages that name the table of a missing key.

use crate::common::{fails, ok, ok_json, ok_text, root};

fn s(p: &std::path::Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn compare_writes_the_simulated_output_as_csv_and_mcap() {
    let d = tempfile::tempdir().unwrap();
    let model = root().join("data/plant/actuator_bj.toml");
    let rec = root().join("data/records/valid.mcap");
    let csv = d.path().join("sim.csv");
    let j = ok_json(&["compare", s(&model), s(&rec), "-o", s(&csv), "--json"]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("time_s,input_v,measured_um,simulated_um")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len() as u64, j["samples"].as_u64().unwrap());
    // Times as k / 50 kHz, without rounding noise: the fourth sample at 6e-5 s.
    assert_eq!(
        text.lines().nth(4).unwrap().split(',').next(),
        Some("0.00006")
    );
    // The simulated column scores the fit compare reports (thesis Eq 3.13).
    let (y, yh): (Vec<f64>, Vec<f64>) = rows.iter().map(|r| (r[2], r[3])).unzip();
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let num: f64 = y.iter().zip(&yh).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
    let den: f64 = y.iter().map(|a| (a - mean).powi(2)).sum::<f64>();
    let fit = 100.0 * (1.0 - (num / den).sqrt());
    let reported = j["fit_estimated_initial_state_pct"].as_f64().unwrap();
    assert!((fit - reported).abs() < 1e-6, "{fit} vs {reported}");
    // MCAP: the record's channels and the simulation, read back by piezoctl itself.
    let mcap = d.path().join("sim.mcap");
    ok(&["compare", s(&model), s(&rec), "-o", s(&mcap)]);
    let back = ok_json(&[
        "compare",
        s(&model),
        s(&mcap),
        "--input-channel",
        "/input",
        "--output-channel",
        "/simulated",
        "--json",
    ]);
    // The model's own simulation from the estimated initial state, compared again: the
    // initial state is estimated again from the same samples, so the fit is ~100 %.
    assert!(
        back["fit_estimated_initial_state_pct"].as_f64().unwrap() > 99.99,
        "{back}"
    );
    // A bad output is refused before the work, and nothing is written.
    let bad = d.path().join("sim.txt");
    let err = fails(&["compare", s(&model), s(&rec), "-o", s(&bad)]);
    assert!(err.contains("-o") && err.contains(".csv or .mcap"), "{err}");
    let err = fails(&["compare", s(&model), s(&rec), "--plot", s(&bad)]);
    assert!(err.contains("--plot"), "{err}");
    assert!(!bad.exists());
}

#[test]
fn statuses_are_words_not_rust_names() {
    // tune --method ise printed `(Converged, 57 iterations)`; reproduce's JSON
    // `"bj_status": "ConvergedCost"`; hybas `(Converged, ..)`.
    let t = ok_text(&["tune", "--method", "ise"]);
    let line = t.lines().find(|l| l.contains("exact ISE")).unwrap();
    assert!(line.contains("(converged, "), "{line}");
    let h = ok_text(&["hybas"]);
    let line = h.lines().find(|l| l.contains("Eq 5 residual")).unwrap();
    assert!(line.contains("(converged, "), "{line}");
    for out in [t, h] {
        for name in ["Converged", "MaxIterations", "Unbounded", "Infeasible"] {
            assert!(!out.contains(name), "{name} in {out}");
        }
    }
}

#[test]
fn written_files_carry_the_value_the_user_gave() {
    // --rate 33us: the loop runs at 1 / 33e-6 Hz, whose period is 3.2999999999999996e-5
    // in floating point; the controller file says 3.3e-5.
    let d = tempfile::tempdir().unwrap();
    let c = d.path().join("c.toml");
    ok(&["tune", "--method", "zn", "--rate", "33us", "-o", s(&c)]);
    let text = std::fs::read_to_string(&c).unwrap();
    assert!(text.contains("\nts_s = 3.3e-5\n"), "{text}");
    // ... and the loop at that rate takes it back.
    ok(&["analyze", "--controller", s(&c), "--rate", "33us"]);
    // A trace's times: k / rate, no 0.00006000000000000001; no -0.
    let csv = d.path().join("s.csv");
    ok(&[
        "simulate",
        "--step",
        "1um",
        "--duration",
        "1ms",
        "-o",
        s(&csv),
    ]);
    let text = std::fs::read_to_string(&csv).unwrap();
    for l in text.lines().skip(1) {
        let t = l.split(',').next().unwrap();
        assert!(t.len() <= 8, "time {t} in {l}");
        assert!(!l.split(',').any(|v| v == "-0"), "{l}");
    }
}

#[test]
fn a_missing_key_names_its_table() {
    let d = tempfile::tempdir().unwrap();
    let thesis = std::fs::read_to_string(root().join("data/plant/thesis.toml")).unwrap();
    // [sensor] without its gain.
    let mut in_sensor = false;
    let no_gain: Vec<&str> = thesis
        .lines()
        .filter(|l| {
            if l.starts_with('[') {
                in_sensor = *l == "[sensor]";
            }
            !(in_sensor && l.starts_with("gain"))
        })
        .collect();
    let p = d.path().join("no_gain.toml");
    std::fs::write(&p, no_gain.join("\n")).unwrap();
    let err = fails(&["analyze", s(&p)]);
    assert!(
        err.contains("[sensor] has no key `gain`, which the format requires"),
        "{err}"
    );
    let p = d.path().join("empty.toml");
    std::fs::write(&p, "version = 1\nname = \"x\"\n").unwrap();
    let err = fails(&["analyze", s(&p)]);
    assert!(
        err.contains("missing `actuator` (a top-level key or table of the format)"),
        "{err}"
    );
}
