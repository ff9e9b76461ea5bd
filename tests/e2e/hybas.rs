//! End-to-end tests of `piezoctl hybas` (thesis Appendix A).

use std::path::Path;
use std::process::Output;

use crate::common;

fn piezoctl(args: &[&str]) -> Output {
    common::run(&common::with("hybas", args))
}

fn ok_json(args: &[&str]) -> serde_json::Value {
    common::ok_json(&common::with("hybas", args))
}

fn fails(args: &[&str]) -> String {
    common::fails(&common::with("hybas", args))
}

fn data(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/hybas")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

#[test]
fn table2_eap_200_vrms_within_one_percent_of_the_paper() {
    let v = ok_json(&["--table2", "--json"]);
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 12);
    let r = &rows[0];
    assert_eq!(r["v_rms"], 200.0);
    assert_eq!(r["active"], "eap");
    // Table 2, computational model: 0.5591e6 / m^3; Table 1 + Table 3: 0.55849e6.
    let c = r["c_peak_1e6_per_m3"].as_f64().unwrap();
    assert!((c / 0.5591 - 1.0).abs() < 0.01, "{c}");
    assert!((c - 0.558_487).abs() < 1e-5, "{c}");
    // The paper's value satisfies piezoctl's Eq 5 within its own 0.001 % rule.
    assert!(r["paper_computational_percent_error"].as_f64().unwrap() < 0.001);
    // ESC only at 200 V_RMS with the RMS voltage: 1.2533 vs the paper's 1.2579.
    let esc = &rows[1];
    assert_eq!(esc["active"], "esc");
    assert!((esc["c_rms_1e6_per_m3"].as_f64().unwrap() - 1.2533).abs() < 1e-3);
    assert_eq!(esc["c_paper_computational_1e6_per_m3"], 1.2579);
}

#[test]
fn table2_text_report_has_all_rows() {
    let out = piezoctl(&["--table2"]);
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("limits not enforced"), "{s}");
    for needle in [
        "0.5585", "0.5591", "1.4914", "1.2579", "4.5787", "3.9138", "6.5876",
    ] {
        assert!(s.contains(needle), "missing {needle} in\n{s}");
    }
}

#[test]
fn trade_study_ranks_pzn_pt_with_uniaxial_pvdf_first() {
    let v = ok_json(&["--trade-study", "--json"]);
    assert_eq!(v["voltages_v_rms"], serde_json::json!([100.0, 650.0]));
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6, "3 negative x 2 positive materials");
    assert_eq!(rows[0]["negative"], "pzn-pt");
    assert_eq!(rows[0]["positive"], "pvdf-uni");
    assert_eq!(rows[5]["negative"], "hard-pzt");
    assert_eq!(rows[5]["positive"], "pvdf-bi");
    let w = |i: usize| rows[i]["points"][1]["both"]["w_max_m"].as_f64().unwrap();
    for i in 1..6 {
        assert!(w(i - 1) > w(i));
    }
    // 163.85 um at 650 V_RMS (scipy quad + brentq: 163.846 um).
    assert!((w(0) * 1e6 - 163.846).abs() < 0.01, "{}", w(0));
    assert!(v["skipped"].as_array().unwrap().is_empty());
}

#[test]
fn trade_study_skips_pairs_beyond_a_limit() {
    let out = piezoctl(&["--trade-study", "--study-voltages", "100V,700V"]);
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("no pair of materials"), "{e}");
    assert!(e.contains("positive depoling field"), "{e}");
}

#[test]
fn single_run_prints_c_and_writes_profile_csv_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("profile.csv");
    let png = dir.path().join("profile.png");
    let out = piezoctl(&[
        "--active",
        "eap",
        "--voltage",
        "200Vrms",
        "--points",
        "11",
        "-o",
        csv.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("c                      5.584869e5 1/m^3"), "{s}");
    assert!(s.contains("clamping ratio k       3.3000"), "{s}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "x_mm,w_um");
    assert_eq!(lines.len(), 12);
    let mid: Vec<f64> = lines[6].split(',').map(|x| x.parse().unwrap()).collect();
    assert!(mid[0].abs() < 1e-9);
    assert!((mid[1] - 31.9406).abs() < 1e-3, "{mid:?}");
    assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
}

#[test]
fn trade_study_plot_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("figs.svg");
    let csv = dir.path().join("study.csv");
    let out = piezoctl(&[
        "--trade-study",
        "--plot",
        svg.to_str().unwrap(),
        "-o",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let svg = std::fs::read_to_string(&svg).unwrap();
    for t in ["Fig 3", "Fig 4", "Fig 5", "Fig 6", "Fig 7"] {
        assert!(svg.contains(t), "{t}");
    }
    let csv = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6 * 2 * 3);
    assert!(
        csv.lines()
            .nth(1)
            .unwrap()
            .starts_with("1,pzn-pt,pvdf-uni,100,HYBAS,")
    );
}

#[test]
fn unknown_material_lists_the_known_ones() {
    let e = fails(&["--negative", "quartz"]);
    assert!(e.contains("--negative: unknown material 'quartz'"), "{e}");
    assert!(
        e.contains("hard-pzt, soft-pzt, pzn-pt, pvdf-uni, pvdf-bi"),
        "{e}"
    );
}

#[test]
fn material_in_the_wrong_position_is_refused() {
    let e = fails(&["--negative", "pvdf-uni"]);
    assert!(
        e.contains("cannot be the negative strain (ESC) component"),
        "{e}"
    );
}

#[test]
fn voltage_beyond_depoling_field_names_the_limit() {
    let e = fails(&["--voltage", "700V"]);
    assert!(
        e.contains("beyond the positive depoling field of PZN-4.5%PT single crystal (20 kV/cm)"),
        "{e}"
    );
    assert!(e.contains("664.7 V_RMS"), "{e}");
    // With --allow-over-limit it computes.
    assert!(
        piezoctl(&["--voltage", "700V", "--allow-over-limit"])
            .status
            .success()
    );
    // ESC not driven: only the polymer's dielectric strength (1600 kV/cm) counts.
    assert!(
        piezoctl(&["--voltage", "700V", "--active", "eap"])
            .status
            .success()
    );
    let e = fails(&["--voltage", "2kV", "--active", "eap"]);
    assert!(
        e.contains("dielectric strength of Uni-axial PVDF (1600 kV/cm)"),
        "{e}"
    );
}

#[test]
fn voltage_needs_a_unit() {
    let e = fails(&["--voltage", "650"]);
    assert!(e.contains("has no unit"), "{e}");
    let e = fails(&["--voltage=-5V"]);
    assert!(e.contains("zero or positive"), "{e}");
}

#[test]
fn negative_thickness_in_geometry_file_names_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("geom.toml");
    let text = std::fs::read_to_string(data("geometry.toml"))
        .unwrap()
        .replacen("thickness_um = 16.0", "thickness_um = -16.0", 1);
    let line = text.lines().position(|l| l.contains("-16.0")).unwrap() + 1;
    std::fs::write(&path, text).unwrap();
    let e = fails(&["--geometry", path.to_str().unwrap()]);
    assert!(
        e.contains(&format!("geom.toml line {line} (key `thickness_um`)")),
        "{e}"
    );
    assert!(
        e.contains("active_eap thickness_um must be positive and finite, got -16"),
        "{e}"
    );
}

#[test]
fn negative_modulus_and_bad_toml_in_materials_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mat.toml");
    let base = std::fs::read_to_string(data("materials.toml")).unwrap();
    let text = base.replacen("modulus_gpa = 12.0", "modulus_gpa = -12.0", 1);
    let line = text.lines().position(|l| l.contains("-12.0")).unwrap() + 1;
    std::fs::write(&path, &text).unwrap();
    let e = fails(&["--materials", path.to_str().unwrap()]);
    assert!(
        e.contains(&format!("mat.toml line {line} (key `modulus_gpa`)")),
        "{e}"
    );
    assert!(
        e.contains("material 'pzn-pt' modulus_gpa must be positive"),
        "{e}"
    );

    let text = base.replacen("d31_pc_per_n = 20.0", "d31_pc_per_n = twenty", 1);
    let line = text.lines().position(|l| l.contains("twenty")).unwrap() + 1;
    std::fs::write(&path, &text).unwrap();
    let e = fails(&["--materials", path.to_str().unwrap()]);
    assert!(e.contains(&format!("mat.toml line {line}, column")), "{e}");

    let text = base.replacen("modulus_gpa = 79.0", "modulus_gpa = \"79 GPa\"", 1);
    let line = text.lines().position(|l| l.contains("79 GPa")).unwrap() + 1;
    std::fs::write(&path, &text).unwrap();
    let e = fails(&["--materials", path.to_str().unwrap()]);
    assert!(
        e.contains(&format!("mat.toml line {line}, column"))
            && e.contains("key `modulus_gpa` in [[material]] #1"),
        "{e}"
    );
}

#[test]
fn user_material_file_is_used() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mine.toml");
    let mut text = std::fs::read_to_string(data("materials.toml")).unwrap();
    text.push_str(
        "\n[[material]]\nid = \"pmn-pt\"\nname = \"PMN-PT\"\nrole = \"negative\"\n\
         d31_pc_per_n = -1300.0\nmax_field_kv_cm = 20.0\nlimit = \"depoling-field\"\n\
         modulus_gpa = 10.0\n",
    );
    std::fs::write(&path, text).unwrap();
    let v = ok_json(&[
        "--materials",
        path.to_str().unwrap(),
        "--trade-study",
        "--json",
    ]);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 8);
    assert_eq!(rows[0]["negative"], "pmn-pt");
    let e = fails(&["--materials", path.to_str().unwrap(), "--negative", "pzt-x"]);
    assert!(e.contains("pmn-pt"), "{e}");
}

#[test]
fn output_never_overwrites_an_input() {
    let p = data("materials.toml");
    let before = std::fs::read_to_string(&p).unwrap();
    let e = fails(&["--materials", &p, "-o", &p]);
    assert!(e.contains("also an input"), "{e}");
    assert_eq!(std::fs::read_to_string(&p).unwrap(), before);
}
