//! End-to-end tests of the not-minimal candidates (issue 18): a fit whose extra
//! pole-zero pair cancels is said to be so, stops there inside the procedure (at its
//! start when the start has the pair), and is passed over by the choice; a pair the
//! output needs, or a poor start's pair that harms the fit, is never taken for one.

use std::path::Path;

use crate::common::{mode, noisy_records, num, ok_json, ok_text, root};

fn shipped(args: &[&str]) -> Vec<String> {
    let r = root();
    let mut v = vec![
        "identify".to_string(),
        r.join("data/records/ident.mcap").display().to_string(),
        "--validate".to_string(),
        r.join("data/records/valid.mcap").display().to_string(),
    ];
    v.extend(args.iter().map(|s| s.to_string()));
    v
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn candidate<'a>(r: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    r["candidates"]
        .as_array()
        .expect("candidates")
        .iter()
        .find(|c| c["name"] == name)
        .unwrap_or_else(|| panic!("no candidate {name}: {}", r["candidates"]))
}

#[test]
fn the_shipped_records_order_6_fits_are_not_minimal_and_passed_over() {
    // The shipped records are the thesis's 4th-order Box-Jenkins model (Eq 3.12,
    // data/records/README.md); the ARX scan's AIC order 6 gives OE and BJ an extra pole
    // pair, which the fits place on a zero (near 7.08 kHz, |p - z| ~ 3e-4).
    let r = ok_json(&strs(&shipped(&["--json"])));
    for name in ["OE [6 6 1]", "BJ [6 1 1 6 1]"] {
        let c = candidate(&r, name);
        assert_eq!(c["status"], "not_minimal", "{c}");
        let p = &c["cancelling_pair"];
        let f = num(p, "frequency_hz");
        assert!((7000.0..7150.0).contains(&f), "{name}: {p}");
        assert!(num(p, "distance") < 0.01, "{name}: {p}");
        assert!(num(p, "fit_drop_points") < 0.01, "{name}: {p}");
    }
    for name in ["OE [4 4 1]", "BJ [4 1 1 4 1]"] {
        let c = candidate(&r, name);
        assert_eq!(c["status"], "converged_cost", "{c}");
        assert!(c.get("cancelling_pair").is_none(), "{c}");
    }
    assert_eq!(r["chosen"], "BJ [4 1 1 4 1]");
    // The tie note compares the minimal candidates only.
    let notes = r["notes"].to_string();
    assert!(
        notes.contains("BJ [4 1 1 4 1] fits within 0.01 points of OE [4 4 1]"),
        "{notes}"
    );
    let text = ok_text(&strs(&shipped(&[])));
    // Their IV start has the pair already: they are not minimised at all.
    assert!(
        text.contains("82.21 %  (not minimised: its start is not minimal), from the IV start"),
        "{text}"
    );
    for name in ["OE [6 6 1]", "BJ [6 1 1 6 1]"] {
        assert_eq!(candidate(&r, name)["iterations"], 0);
    }
    assert!(
        text.contains("note: not minimal: its pole-zero pair at 7075"),
        "{text}"
    );
    assert!(!text.contains("did not converge"), "{text}");
}

#[test]
fn an_order_asked_for_alone_runs_to_its_end_and_is_said_not_minimal() {
    let r = ok_json(&strs(&shipped(&[
        "--structure",
        "oe",
        "--nb",
        "6",
        "--nf",
        "6",
        "--json",
    ])));
    let c = &r["candidates"][0];
    assert_eq!(c["name"], "OE [6 6 1]");
    assert!(
        c["status"]
            .as_str()
            .is_some_and(|s| s.starts_with("converged")),
        "{c}"
    );
    assert!(num(&c["cancelling_pair"], "fit_drop_points") < 0.01, "{c}");
    // It is the only candidate: it is reported as chosen, with its note.
    assert_eq!(r["chosen"], "OE [6 6 1]");
}

#[test]
fn a_third_mode_the_output_needs_is_not_taken_for_a_cancelling_pair() {
    // Three lightly damped modes (2.4, 8.3 and 15 kHz), white input, output noise sd
    // 0.02 um: the order-6 fits are the true order, and no pair of theirs cancels.
    use sysid::model::{PolyModel, Structure};
    let ts = 20e-6;
    let f = sysid::filt::conv(
        &sysid::filt::conv(&mode(2400.0, 0.998, ts), &mode(8300.0, 0.997, ts)),
        &mode(15000.0, 0.995, ts),
    );
    let b = sysid::filt::conv(&[-0.0199, 0.03581, -0.02098, 0.0006357], &[1.0, 0.2, 0.3]);
    let truth = PolyModel::new(Structure::Oe, &[], &b, &[], &[], &f[1..], 1, ts);
    let dir = tempfile::tempdir().expect("temporary directory");
    let recs = noisy_records(dir.path(), &truth, 8000, 0.02, [11, 12]);
    let s = |p: &Path| p.to_str().expect("UTF-8 path").to_string();
    let r = ok_json(&[
        "identify",
        &s(&recs[0]),
        "--validate",
        &s(&recs[1]),
        "--json",
    ]);
    eprintln!("{}", r["candidates"]);
    let six: Vec<&serde_json::Value> = r["candidates"]
        .as_array()
        .expect("candidates")
        .iter()
        .filter(|c| {
            let n = c["name"].as_str().unwrap_or_default();
            !n.starts_with("ARX") && nf(n) == 6
        })
        .collect();
    assert_eq!(six.len(), 2, "{}", r["candidates"]);
    for c in six {
        assert!(c.get("cancelling_pair").is_none(), "{c}");
        assert_ne!(c["status"], "not_minimal", "{c}");
    }
    // The true order wins by far (the delay check may take nk 0 here: b1 is small).
    let chosen = r["chosen"].as_str().expect("chosen");
    assert_eq!(nf(chosen), 6, "{chosen}");
    assert!(
        num(candidate(&r, chosen), "fit_percent") > 80.0,
        "{}",
        r["candidates"]
    );
}

/// The order of F in a candidate's name (`OE [nb nf nk]`, `BJ [nb nc nd nf nk]`).
fn nf(name: &str) -> usize {
    let inner = name
        .split('[')
        .nth(1)
        .unwrap_or_default()
        .trim_end_matches(']');
    let v: Vec<usize> = inner.split(' ').filter_map(|x| x.parse().ok()).collect();
    v.len().checked_sub(2).map_or(0, |i| v[i])
}

#[test]
fn a_poor_starts_harmful_pair_is_minimised_not_taken_for_a_cancellation() {
    // data/plant/two_mode_stage.toml (modes at 1.2 and 4.5 kHz behind a 10 kHz
    // amplifier): `excite`'s chirps through `simulate --noise`. The IV start of OE
    // [6 6 2] fits -30874 %, with a pole-zero pair near Nyquist whose removal raises
    // the fit by 140 points: that pair harms, it does not cancel, so the start is
    // minimised (to 99.72 %) before its other pair (3.47 kHz) is found to cancel.
    let dir = tempfile::tempdir().expect("temporary directory");
    let d = |n: &str| dir.path().join(n).display().to_string();
    let plant = root()
        .join("data/plant/two_mode_stage.toml")
        .display()
        .to_string();
    for (name, f0, f1, seed) in [("e", "100Hz", "10kHz", "1"), ("v", "10kHz", "100Hz", "2")] {
        ok_text(&[
            "excite",
            "--signal",
            "chirp",
            "--f0",
            f0,
            "--f1",
            f1,
            "--amplitude",
            "6V",
            "--samples",
            "65536",
            "-o",
            &d(&format!("{name}.in.mcap")),
        ]);
        ok_text(&[
            "simulate",
            "--input",
            &d(&format!("{name}.in.mcap")),
            "--plant",
            &plant,
            "--noise",
            "--seed",
            seed,
            "-o",
            &d(&format!("{name}.mcap")),
        ]);
    }
    let r = ok_json(&[
        "identify",
        &d("e.mcap"),
        "--validate",
        &d("v.mcap"),
        "--input-channel",
        "/command",
        "--output-channel",
        "/measured",
        "--json",
    ]);
    eprintln!("{}", r["candidates"]);
    for c in r["candidates"].as_array().expect("candidates") {
        if c["status"] == "not_minimal" {
            // Whatever stopped on a pair, stopped on one that moves the fit by < 0.01.
            assert!(
                num(&c["cancelling_pair"], "fit_drop_points").abs() < 0.01,
                "{c}"
            );
            assert!(num(c, "fit_percent") > 90.0, "{c}");
        }
    }
    let chosen = r["chosen"].as_str().expect("chosen");
    assert!(
        num(candidate(&r, chosen), "fit_percent") > 95.0,
        "{}",
        r["candidates"]
    );
}
