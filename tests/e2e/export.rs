//! Issue 13 item 4: `piezoctl export` writes the law as a C header that compiles and
//! runs the sections as piezoctl does (gcc, when the machine has it), and a controller
//! file whose [discrete] sections load back.

use std::process::Command;

use control::Pid;
use control::controller::{Controller, Part, PartKind};

use crate::common::{fails, ok_json};

fn notch_pi() -> Controller {
    Controller::series(vec![
        Part::new(
            "notch 1",
            PartKind::Notch {
                f_hz: 2440.0,
                zeta_zero: 0.015,
                zeta_pole: 1.0,
            },
        ),
        Part::new("PI", PartKind::Pid(Pid::pi(2.0, 3.0e4))),
    ])
}

const NOTCH_PI: &str = r#"version = 1
name = "notch-PI"
[[tracking]]
name = "notch 1"
kind = "notch"
f_hz = 2440.0
zeta_zero = 0.015
zeta_pole = 1.0
[[tracking]]
name = "PI"
kind = "pid"
kp = 2.0
ki = 30000.0
"#;

const MAIN_C: &str = r#"#include <math.h>
#include <stdio.h>
#include "ctrl.h"
int main(void) {
    pz_state s = {0};
    for (int k = 0; k < 2000; k++) {
        double r = sin(0.001 * k), y = 0.5 * cos(0.0013 * k);
        printf("%.17g\n", pz_step(&s, r, y));
    }
    return 0;
}
"#;

#[test]
fn the_c_header_runs_the_sections() {
    let d = tempfile::tempdir().unwrap();
    let ctrl = d.path().join("notch_pi.toml");
    std::fs::write(&ctrl, NOTCH_PI).unwrap();
    let h = d.path().join("ctrl.h");
    let rep = ok_json(&[
        "export",
        ctrl.to_str().unwrap(),
        "-o",
        h.to_str().unwrap(),
        "--json",
    ]);
    // Q2.29: half a step (2^-30) per coefficient, a full one where z = 1 is kept exact.
    let e = rep["cr"]["max_coefficient_error"].as_f64().unwrap();
    assert!(e > 0.0 && e <= 1.0 / f64::powi(2.0, 29), "{rep}");
    assert!(
        rep["cr"]["max_response_change"].as_f64().unwrap() < 1e-5,
        "{rep}"
    );
    if Command::new("gcc").arg("--version").output().is_err() {
        eprintln!("gcc not found: the header's compile check is skipped");
        return;
    }
    std::fs::write(d.path().join("main.c"), MAIN_C).unwrap();
    let exe = d.path().join("main");
    let cc = Command::new("gcc")
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O1", "-o"])
        .arg(&exe)
        .arg(d.path().join("main.c"))
        .arg("-lm")
        .output()
        .unwrap();
    assert!(
        cc.status.success(),
        "{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    let out = Command::new(&exe).output().unwrap();
    let got: Vec<f64> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| l.parse().unwrap())
        .collect();
    let law = notch_pi().discretize(20e-6).unwrap();
    let r: Vec<f64> = (0..2000).map(|k| (0.001 * k as f64).sin()).collect();
    let y: Vec<f64> = (0..2000).map(|k| 0.5 * (0.0013 * k as f64).cos()).collect();
    let want = law.filter_sections(&r, &y);
    let mut st = law.ss.rest();
    let ss: Vec<f64> = (0..2000)
        .map(|k| law.ss.step(&mut st, r[k], y[k]))
        .collect();
    let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    for k in 0..2000 {
        assert!(
            (got[k] - want[k]).abs() <= 1e-13 * scale,
            "sample {k}: {} {}",
            got[k],
            want[k]
        );
        assert!(
            (got[k] - ss[k]).abs() <= 1e-9 * scale,
            "sample {k}: {} {}",
            got[k],
            ss[k]
        );
    }
}

#[test]
fn export_refuses_an_unknown_output_type() {
    let e = fails(&["export", "zn-pi", "-o", "x.txt"]);
    assert!(e.contains("x.txt") && e.contains(".h"), "{e}");
}
