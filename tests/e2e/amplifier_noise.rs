//! End-to-end tests of the amplifier's voltage noise (issue 16, item 1): a plant file's
//! `[noise] amplifier_v_per_rthz` is listed by `budget` and drawn by `simulate --noise`,
//! whose position noise grows as the budget predicts; bad levels exit 2 naming the key.
//! The rig is the second rig of crates/control/tests/amplifier_noise.rs (two modes, a
//! first-order amplifier, H = +1) as a plant file; the budget's amplifier term against
//! an independent aliasing sum: tests/crosscheck/amplifier_noise.py.

use std::path::Path;

use crate::common::{fails, num, ok, ok_json, rel, root};

/// The rig: modes at 1.2 kHz (damping 0.02, 0.12 um/V) and 4.5 kHz (0.01, 0.03 um/V)
/// in parallel, a 10 kHz first-order amplifier, white sensor noise of 10 pm/sqrt(Hz);
/// `{amp}` is the `[noise]` table's amplifier line.
/// The shipped second rig, data/plant/two_mode_stage.toml, with `{amp}` in place of
/// its `[noise]` table's amplifier line.
fn rig() -> String {
    let text = std::fs::read_to_string(root().join("data/plant/two_mode_stage.toml")).unwrap();
    let line = "amplifier_v_per_rthz = 6e-6";
    assert!(text.contains(line), "{text}");
    text.replace(line, "{amp}")
}

fn write_rig(dir: &Path, name: &str, amp: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, rig().replace("{amp}", amp)).unwrap();
    p.to_str().unwrap().to_string()
}

/// RMS (nm) of the error column of a `simulate -o` CSV after `t0` s, its mean removed.
fn tail_rms_nm(csv: &Path, t0: f64) -> f64 {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (ti, ei) = (
        head.iter().position(|h| *h == "time_s").unwrap(),
        head.iter().position(|h| *h == "error_um").unwrap(),
    );
    let e: Vec<f64> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|v| v[ti].parse::<f64>().unwrap() > t0)
        .map(|v| v[ei].parse().unwrap())
        .collect();
    let m = e.iter().sum::<f64>() / e.len() as f64;
    (e.iter().map(|x| (x - m).powi(2)).sum::<f64>() / e.len() as f64).sqrt() * 1e3
}

#[test]
fn budget_lists_the_amplifier_noise_and_simulate_draws_it_as_predicted() {
    let dir = tempfile::tempdir().unwrap();
    let loud = write_rig(dir.path(), "loud.toml", "amplifier_v_per_rthz = 6e-6");
    let quiet = write_rig(dir.path(), "quiet.toml", "");
    let c = dir.path().join("ms.toml");
    let c = c.to_str().unwrap();
    ok(&["tune", "--plant", &loud, "--method", "ms", "-o", c]);

    let b = ok_json(&["budget", &loud, "--controller", c, "--json"]);
    let amp = b["sources"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"].as_str().unwrap().starts_with("amplifier noise"))
        .unwrap_or_else(|| panic!("no amplifier source: {b}"));
    assert_eq!(amp["path"], "S", "{b}");
    assert!(amp["name"].as_str().unwrap().contains("6.000 uV/rtHz"));
    // The library test's figures for this rig (crates/control/tests/amplifier_noise.rs).
    assert!(rel(num(amp, "rms_nm"), 0.2073) < 0.002, "{b}");
    let predicted = num(&b, "total_rms_nm");
    let b0 = ok_json(&["budget", &quiet, "--controller", c, "--json"]);
    assert_eq!(b0["sources"].as_array().unwrap().len(), 1, "{b0}");
    let predicted0 = num(&b0, "total_rms_nm");
    assert!(predicted > 3.0 * predicted0, "{predicted} {predicted0}");
    let text = String::from_utf8(ok(&["budget", &loud, "--controller", c]).stdout).unwrap();
    assert!(
        text.contains("amplifier noise (6.000 uV/rtHz through the plant)"),
        "{text}"
    );

    // One seeded 3 s run each: within 5 % of the budget (a run's RMS scatters ~1 %).
    let mut measured = Vec::new();
    for (plant, name) in [(&loud, "loud.csv"), (&quiet, "quiet.csv")] {
        let out = dir.path().join(name);
        ok(&[
            "simulate",
            "--plant",
            plant,
            "--controller",
            c,
            "--step",
            "1um",
            "--noise",
            "--duration",
            "3s",
            "-o",
            out.to_str().unwrap(),
        ]);
        measured.push(tail_rms_nm(&out, 0.2));
    }
    assert!(
        rel(measured[0], predicted) < 0.05,
        "{measured:?} {predicted}"
    );
    assert!(
        rel(measured[1], predicted0) < 0.05,
        "{measured:?} {predicted0}"
    );
    // Without --noise nothing is drawn.
    let json = ok_json(&[
        "simulate",
        "--plant",
        &loud,
        "--controller",
        c,
        "--step",
        "1um",
        "--duration",
        "50ms",
        "--json",
    ]);
    assert_eq!(json["noise"], false);
}

#[test]
fn bad_amplifier_levels_and_plants_exit_2_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    for (level, what) in [
        ("-1e-6", "expected 0"),
        ("nan", "expected 0"),
        ("inf", "expected 0"),
        ("0.5", "expected 0"),
    ] {
        let p = write_rig(
            dir.path(),
            "bad.toml",
            &format!("amplifier_v_per_rthz = {level}"),
        );
        for cmd in [
            vec!["budget", p.as_str()],
            vec![
                "simulate",
                "--plant",
                p.as_str(),
                "--noise",
                "--step",
                "1um",
            ],
        ] {
            let err = fails(&cmd);
            assert!(
                err.contains("noise.amplifier_v_per_rthz") && err.contains(what),
                "{level}: {err}"
            );
        }
    }
    // The Box-Jenkins form takes the key too; a plant with a direct term cannot carry it.
    let base = include_str!("../../data/plant/thesis.toml");
    let bj = base.replace(
        "d = [1.0, -0.4078]\n",
        "d = [1.0, -0.4078]\namplifier_v_per_rthz = 3e-5\n",
    );
    let p = dir.path().join("bj.toml");
    std::fs::write(&p, &bj).unwrap();
    let b = ok_json(&["budget", p.to_str().unwrap(), "--json"]);
    assert!(
        b["sources"]
            .as_array()
            .unwrap()
            .iter()
            .any(|s| s["name"].as_str().unwrap().starts_with("amplifier noise")),
        "{b}"
    );
    // The actuator made biproper and the amplifier (which would make the loop strictly
    // proper) left out.
    let rig = rig();
    let (cut0, cut1) = (
        rig.find("[amplifier]").unwrap(),
        rig.find("[sensor]").unwrap(),
    );
    let direct = format!("{}{}", &rig[..cut0], &rig[cut1..])
        .replace("{amp}", "amplifier_v_per_rthz = 1e-6")
        .replace("num = [30805009.2567,", "num = [0.01, 0.0, 30805009.2567,");
    let p = dir.path().join("direct.toml");
    std::fs::write(&p, direct).unwrap();
    let err = fails(&["budget", p.to_str().unwrap()]);
    assert!(
        err.contains("noise.amplifier_v_per_rthz") && err.contains("direct term"),
        "{err}"
    );
}
