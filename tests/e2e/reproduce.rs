//! End-to-end test of `piezoctl reproduce` (issue 4, thesis reproduction). Golden
//! figures: docs/golden.md 2 (python-control 0.10.2 on the thesis's coefficients).

use std::process::Command;

use crate::common::rel;

fn reproduce(args: &[&str]) -> serde_json::Value {
    let out = crate::common::ok(&crate::common::with("reproduce", args));
    // Progress goes to stderr only on a terminal.
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn values(j: &serde_json::Value, key: &str, column: &str) -> Vec<f64> {
    let row = j["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["key"] == key)
        .unwrap_or_else(|| panic!("no row {key}"));
    row[column]["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap_or(f64::NAN))
        .collect()
}

#[test]
fn reproduces_spec_section_3_on_a_short_experiment() {
    let j = reproduce(&["--samples", "65536", "--seed", "3", "--json"]);
    assert_eq!(j["rows"].as_array().unwrap().len(), 19);
    // Eq 3.15 from the matched d2c of Eq 3.12: -307.4 ... -3.108e16 (within 0.2 %).
    let num = values(&j, "eq315_num", "piezoctl");
    assert!(
        rel(num[0], -307.4) < 2e-3 && rel(num[3], -3.108e16) < 2e-3,
        "{num:?}"
    );
    // DC gain -26.24 dB (Eq 3.15).
    assert!((values(&j, "dc_gain", "piezoctl")[0] + 26.24).abs() < 0.01);
    // P control on G H: PM 73.44 deg at 2450.7 Hz and a second crossing at 2419.6 Hz.
    let p = values(&j, "p_margins", "piezoctl");
    assert_eq!(p.len(), 4, "two gain crossovers, no phase crossover: {p:?}");
    assert!(
        p.chunks(2)
            .any(|c| (c[0] - 73.44).abs() < 0.1 && rel(c[1], 2450.7) < 1e-3)
    );
    assert!(p.chunks(2).any(|c| rel(c[1], 2419.6) < 1e-3));
    // ZN: Kcr 1.9218 at 2497.8 Hz, second crossing 2.682 at 8284 Hz (0.1 %).
    let zn = values(&j, "zn_critical", "piezoctl");
    assert!(
        rel(zn[0], 1.9218) < 1e-3 && rel(zn[1], 2497.8) < 1e-3,
        "{zn:?}"
    );
    assert!(
        rel(zn[3], 2.682) < 1e-3 && rel(zn[4], 8284.0) < 1e-3,
        "{zn:?}"
    );
    // ZN-PI 0.864 + 2894/s: PM 92.14 deg at 22.47 Hz, GM 4.13 dB at 2476 Hz.
    let m = values(&j, "zn_margins", "piezoctl");
    assert!(
        (m[0] - 92.14).abs() < 0.1 && rel(m[1], 22.47) < 5e-3,
        "{m:?}"
    );
    assert!(
        (m[2] - 4.13).abs() < 0.02 && rel(m[3], 2476.0) < 5e-3,
        "{m:?}"
    );
    // Bandwidth 21.63 Hz, peak 7.98 dB; settling 29.33 ms (0.5 %).
    let cl = values(&j, "zn_closed_loop", "piezoctl");
    assert!(
        rel(cl[0], 21.63) < 5e-3 && (cl[1] - 7.98).abs() < 0.02,
        "{cl:?}"
    );
    assert!(rel(values(&j, "zn_step", "piezoctl")[1], 29.33) < 5e-3);
    // The 50 kHz sampled loop settles as `piezoctl simulate --controller zn-pi` (29.79 ms).
    let st = values(&j, "zn_step_sampled", "piezoctl");
    assert!(st[0] < 0.1 && rel(st[1], 29.79) < 5e-3, "{st:?}");
    // ISE-PI with the -50..500 V limits: overshoot 77 %, settling 0.048 ms.
    let sat = values(&j, "ise_pi_sat", "piezoctl");
    assert!(
        (sat[0] - 77.0).abs() < 1.0 && rel(sat[1], 0.048) < 0.02,
        "{sat:?}"
    );
    // ISE-optimal PI: Kp -3.312, Ki +31317.
    let ise = values(&j, "ise_optimum", "piezoctl");
    assert!(
        rel(ise[0], -3.312) < 5e-3 && rel(ise[1], 31317.0) < 5e-3,
        "{ise:?}"
    );
    // The identified model validates within a point of the true model (~82 %).
    let (truth, id) = (
        values(&j, "bj_fit", "piezoctl")[0],
        values(&j, "bj_fit", "identified")[0],
    );
    assert!((75.0..90.0).contains(&truth), "true model fit {truth}");
    assert!((truth - id).abs() < 1.0, "true {truth} vs identified {id}");
    // ZN on the identified loop lands on the true model's (Eq 3.12 as printed: Kcr 2.008
    // at 2507.9 Hz, `tune --method zn --plant thesis-bj`), not on Eq 3.15's.
    let zn_bj = values(&j, "zn_critical", "true_bj");
    assert!(
        rel(zn_bj[0], 2.00832) < 1e-3 && rel(zn_bj[1], 2507.89) < 1e-3,
        "{zn_bj:?}"
    );
    let zn_id = values(&j, "zn_critical", "identified");
    assert!(
        rel(zn_id[0], zn_bj[0]) < 0.03 && rel(zn_id[1], zn_bj[1]) < 2e-3,
        "{zn_id:?}"
    );
}

#[test]
fn rejects_a_record_too_short_for_the_workflow() {
    let out = Command::new(env!("CARGO_BIN_EXE_piezoctl"))
        .args(["reproduce", "--samples", "100"])
        .output()
        .expect("run piezoctl");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--samples"));
}
