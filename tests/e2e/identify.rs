//! End-to-end tests of `piezoctl identify` on the shipped records (data/records): the
//! acceptance of issue 3 against the true model, thesis Eq 3.12, that generated them,
//! and `--frf-out` feeding `piezoctl tune --method ms --frf`.

use std::f64::consts::PI;
use std::path::Path;
use std::process::{Command, Output};

use num_complex::Complex64;
use sysid::model::{PolyModel, Structure};
use sysid::validate::{InitialState, compare};

use crate::common::{ok_json, root};

const TS_S: f64 = 20e-6;

/// `piezoctl ARGS...` from the repository root, asserting success.
fn piezoctl(args: &[&str]) -> Output {
    crate::common::ok_at_root(args)
}

fn json(args: &[&str]) -> serde_json::Value {
    let mut a = args.to_vec();
    a.push("--json");
    serde_json::from_slice(&piezoctl(&a).stdout).expect("JSON on stdout")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temporary path")
}

/// Eq 3.12 as a polynomial model `y = B/F u + C/D e`, from `plant::thesis::bj_eq_3_12()`
/// (G in z: B(q^-1) = num z^-(deg den - deg num)) and the printed C, D.
fn true_model() -> PolyModel {
    let g = plant::thesis::bj_eq_3_12();
    let (num, den) = (&g.num, &g.den);
    let nk = den.len() - num.len();
    let b: Vec<f64> = num.iter().map(|x| x / den[0]).collect();
    let f: Vec<f64> = den[1..].iter().map(|x| x / den[0]).collect();
    PolyModel::new(Structure::Bj, &[], &b, &[0.5793], &[-0.4078], &f, nk, TS_S)
}

/// Read the `voltage_v` and `output_um` columns of `simulate -o x.csv`.
fn read_io_csv(path: &Path) -> (Vec<f64>, Vec<f64>) {
    let mut rdr = csv::Reader::from_path(path).expect("open the CSV");
    let h = rdr.headers().expect("header").clone();
    let col = |n: &str| h.iter().position(|x| x == n).expect("column");
    let (cu, cy) = (col("voltage_v"), col("output_um"));
    let (mut u, mut y) = (Vec::new(), Vec::new());
    for r in rdr.records() {
        let r = r.expect("row");
        u.push(r[cu].parse::<f64>().expect("number"));
        y.push(r[cy].parse::<f64>().expect("number"));
    }
    (u, y)
}

/// Frequencies of the local maxima of |G(e^{j w Ts})| of the true model between
/// 100 Hz and 10 kHz (the chirp's band), on a 0.05 Hz grid.
fn true_resonances_hz() -> Vec<f64> {
    let g = plant::thesis::bj_eq_3_12().to_zpk().expect("zpk");
    let f: Vec<f64> = (0..=198_000).map(|k| 100.0 + 0.05 * k as f64).collect();
    let w: Vec<f64> = f.iter().map(|x| 2.0 * PI * x).collect();
    let mag: Vec<f64> = g.freqresp(&w).iter().map(|h| h.norm()).collect();
    (1..f.len() - 1)
        .filter(|&i| mag[i] > mag[i - 1] && mag[i] >= mag[i + 1])
        .map(|i| f[i])
        .collect()
}

#[test]
fn shipped_records_meet_the_acceptance() {
    // The validation record is reproducible from data/records/README.md's commands.
    let dir = tempfile::tempdir().expect("temporary directory");
    let chirp = dir.path().join("chirp_down.mcap");
    let valid_mcap = dir.path().join("valid.mcap");
    let valid_csv = dir.path().join("valid.csv");
    piezoctl(&[
        "excite",
        "--signal",
        "chirp",
        "--f0",
        "10kHz",
        "--f1",
        "100Hz",
        "--amplitude",
        "6V",
        "--samples",
        "524288",
        "-o",
        s(&chirp),
    ]);
    for out in [&valid_mcap, &valid_csv] {
        piezoctl(&[
            "simulate",
            "--input",
            s(&chirp),
            "--plant",
            "data/plant/actuator_bj.toml",
            "--noise",
            "--seed",
            "2",
            "--mcap-layout",
            "block",
            "-o",
            s(out),
        ]);
    }
    let shipped = std::fs::read(root().join("data/records/valid.mcap")).expect("shipped record");
    assert!(
        std::fs::read(&valid_mcap).expect("regenerated record") == shipped,
        "data/records/valid.mcap differs from what its documented command makes"
    );

    // The true model's fit on the validation record, from Eq 3.12 (estimated initial
    // state, as identify's default).
    let (u, y) = read_io_csv(&valid_csv);
    assert_eq!(u.len(), 1 << 19);
    let truth = true_model();
    let data = sysid::IoData::new(u, y, truth.timebase()).expect("a valid record");
    let true_fit = compare(&truth, &data, InitialState::Estimate)
        .expect("true model's fit")
        .fit_percent;
    assert!(
        (true_fit - 82.2).abs() < 0.3,
        "true model's fit {true_fit:.3} %"
    );

    let r = json(&[
        "identify",
        "data/records/ident.mcap",
        "--validate",
        "data/records/valid.mcap",
        "--structure",
        "bj",
    ]);
    assert_eq!(r["chosen"], "BJ [4 1 1 4 1]", "{}", r["chosen"]);
    let fit = r["candidates"][0]["fit_percent"].as_f64().expect("fit");
    eprintln!("validation fit: identified {fit:.4} %, true model {true_fit:.4} %");
    assert!(
        (fit - true_fit).abs() <= 0.1,
        "fit {fit} vs true {true_fit}"
    );

    // Poles within 0.5 % of the true ones, in the z-plane and as s = ln(z) / Ts.
    let true_poles = plant::thesis::bj_eq_3_12().to_zpk().expect("zpk").poles;
    let est: Vec<Complex64> = r["poles"]
        .as_array()
        .expect("poles")
        .iter()
        .map(|p| Complex64::new(p["re"].as_f64().unwrap(), p["im"].as_f64().unwrap()))
        .collect();
    assert_eq!(est.len(), true_poles.len());
    for p in &true_poles {
        let q = est
            .iter()
            .min_by(|a, b| (*a - p).norm().total_cmp(&(*b - p).norm()))
            .expect("a pole");
        let ez = (q - p).norm() / p.norm();
        let (sp, sq) = (p.ln() / TS_S, q.ln() / TS_S);
        let es = (sq - sp).norm() / sp.norm();
        eprintln!(
            "pole {p:.6}: estimate {q:.6}, error {:.4} % (z), {:.4} % (s), f {:.2} vs {:.2} Hz",
            100.0 * ez,
            100.0 * es,
            sq.norm() / (2.0 * PI),
            sp.norm() / (2.0 * PI)
        );
        assert!(ez < 0.005 && es < 0.005, "pole {p} estimated as {q}");
    }

    // FRF peaks within one bin of the true resonances: the estimate's bin index
    // (fs / nperseg apart) against the bin nearest the true peak.
    let bin_hz = 50_000.0 / 8192.0;
    let truth_hz = true_resonances_hz();
    let peaks: Vec<f64> = r["resonances_hz"]
        .as_array()
        .expect("resonances")
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(peaks.len(), truth_hz.len(), "{peaks:?} vs {truth_hz:?}");
    for (p, t) in peaks.iter().zip(&truth_hz) {
        let (bp, bt) = ((p / bin_hz).round(), (t / bin_hz).round());
        eprintln!("FRF peak {p:.2} Hz (bin {bp}), true resonance {t:.2} Hz (bin {bt})");
        assert!((bp - bt).abs() <= 1.0, "peak {p} Hz vs true {t} Hz");
    }
}

/// `dir/rec.mcap`: the default chirp (100 Hz - 10 kHz, 6 V) of `samples` samples
/// through the thesis's BJ actuator with its noise model, seeded.
fn chirp_record(dir: &Path, samples: usize, seed: u64) -> std::path::PathBuf {
    let chirp = dir.join("chirp.mcap");
    let rec = dir.join("rec.mcap");
    let (n, seed) = (samples.to_string(), seed.to_string());
    piezoctl(&[
        "excite",
        "--signal",
        "chirp",
        "--samples",
        &n,
        "-o",
        s(&chirp),
    ]);
    piezoctl(&[
        "simulate",
        "--input",
        s(&chirp),
        "--plant",
        "data/plant/actuator_bj.toml",
        "--noise",
        "--seed",
        &seed,
        "-o",
        s(&rec),
    ]);
    rec
}

#[test]
fn frf_out_feeds_the_ms_design() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let rec = chirp_record(dir.path(), 65536, 5);
    let frf = dir.path().join("frf.csv");
    piezoctl(&[
        "identify",
        s(&rec),
        "--structure",
        "arx",
        "--nk",
        "1",
        "--frf-out",
        s(&frf),
    ]);
    let text = std::fs::read_to_string(&frf).expect("FRF file");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("f_hz,re,im,coherence"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().expect("number")).collect())
        .collect();
    assert!(rows.len() > 100, "{} rows", rows.len());
    // Only well-excited bins (default --frf-min-coherence 0.6), inside the chirp's band.
    for r in &rows {
        assert!(r[3] >= 0.6 && r[0] > 50.0 && r[0] < 12_000.0, "{r:?}");
    }
    // The measured response is Eq 3.12's times the sensor sign of the -o plant file
    // (-1: Eq 3.12's DC gain is negative), i.e. H P as tune --frf reads it: median
    // relative error under 10 % (65536 samples).
    let g = plant::thesis::bj_eq_3_12()
        .to_zpk()
        .expect("zpk")
        .scaled(-1.0);
    let w: Vec<f64> = rows.iter().map(|r| 2.0 * PI * r[0]).collect();
    let mut err: Vec<f64> = g
        .freqresp(&w)
        .iter()
        .zip(&rows)
        .map(|(gt, r)| (Complex64::new(r[1], r[2]) - gt).norm() / gt.norm())
        .collect();
    err.sort_by(f64::total_cmp);
    let median = err[err.len() / 2];
    assert!(median < 0.1, "median relative error {median}");

    // Designed on the data with the plant file whose sensor sign matches (Eq 3.12
    // with the sensor reversal, as identify -o writes it): a stable loop with
    // right-signed gains.
    let plant = dir.path().join("reversed.toml");
    let text = std::fs::read_to_string(root().join("data/plant/actuator_bj.toml"))
        .expect("plant file")
        .replace("gain = 1.0", "gain = -1.0");
    std::fs::write(&plant, text).expect("write plant");
    let t = json(&[
        "tune",
        "--method",
        "ms",
        "--frf",
        s(&frf),
        "--plant",
        s(&plant),
    ]);
    let rep = &t["report"];
    assert_eq!(rep["margins"]["closed_loop"]["stable"], true, "{rep}");
    let ki = t["controller"]["ki"].as_f64().expect("ki");
    assert!(ki > 0.0, "ki {ki}: H P has a positive DC gain");
    let settle = rep["step"]["metrics"]["step"]["settling_time_s"]
        .as_f64()
        .expect("the step settles");
    assert!(settle < 0.1, "settling {settle} s");
}

#[test]
fn simulate_drives_the_discrete_bj_model_from_mcap() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let chirp = dir.path().join("chirp.mcap");
    piezoctl(&[
        "excite",
        "--signal",
        "chirp",
        "--samples",
        "8192",
        "-o",
        s(&chirp),
    ]);
    // Without noise the output is B/F u exactly: the true model's fit is 100 %.
    let v = json(&[
        "simulate",
        "--input",
        s(&chirp),
        "--plant",
        "data/plant/actuator_bj.toml",
    ]);
    assert_eq!(v["mode"], "discrete box-jenkins");
    assert_eq!(v["samples"], 8192);
    let fit = v["true_fit_zero_pct"].as_f64().expect("fit");
    assert!((fit - 100.0).abs() < 1e-9, "{fit}");
    // --noise needs the innovation sd in the plant file.
    let plant = dir.path().join("no_sd.toml");
    let text = std::fs::read_to_string(root().join("data/plant/actuator_bj.toml"))
        .expect("plant file")
        .replace("noise_sd_um = 0.097\n", "");
    std::fs::write(&plant, text).expect("write plant");
    let out = Command::new(env!("CARGO_BIN_EXE_piezoctl"))
        .args([
            "simulate",
            "--input",
            s(&chirp),
            "--plant",
            s(&plant),
            "--noise",
        ])
        .output()
        .expect("run piezoctl");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("noise_sd_um"), "{err}");
    // A missing MCAP channel lists what the file has.
    let out = Command::new(env!("CARGO_BIN_EXE_piezoctl"))
        .args(["simulate", "--input", s(&chirp), "--input-channel", "/v"])
        .output()
        .expect("run piezoctl");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/u"), "{err}");
}

#[test]
fn identified_model_file_is_a_plant_file_for_the_other_commands() {
    // A short noisy record of the thesis's BJ actuator (2^16 samples, seed 5).
    let dir = tempfile::tempdir().expect("temporary directory");
    let rec = chirp_record(dir.path(), 65536, 5);
    for structure in ["arx", "armax", "oe", "bj"] {
        let model = dir.path().join(format!("{structure}.toml"));
        let r = json(&[
            "identify",
            s(&rec),
            "--structure",
            structure,
            "--nk",
            "1",
            "--rig",
            "none",
            "-o",
            s(&model),
        ]);
        let fit = r["candidates"][0]["fit_percent"].as_f64().expect("fit");
        // Discrete zeros the matched map cannot take (ARX puts one near -3.5 here) are
        // said to be left out of the continuous form, exactly when some are.
        let n_z = r["zeros"].as_array().map_or(0, Vec::len);
        let n_c = r["continuous_zeros"].as_array().map_or(0, Vec::len);
        let said = r["notes"].as_array().expect("notes").iter().any(|n| {
            n.as_str()
                .is_some_and(|n| n.contains("no matched continuous equivalent"))
        });
        assert_eq!(
            said,
            n_z > n_c,
            "{structure}: {n_z} vs {n_c} zeros, {}",
            r["notes"]
        );
        if structure == "arx" {
            assert!(
                n_z > n_c,
                "ARX's zero on the negative real axis: {}",
                r["zeros"]
            );
        }
        // compare reads the file back through the plant loader (ARX/ARMAX rewritten
        // in Box-Jenkins form): the same fit on the same record, to print precision
        // of the model coefficients (17 digits).
        let c = json(&["compare", s(&model), s(&rec)]);
        let back = c["fit_estimated_initial_state_pct"].as_f64().expect("fit");
        eprintln!("{structure}: identify {fit:.6} %, compare {back:.6} %");
        assert!((fit - back).abs() < 1e-6, "{structure}: {fit} vs {back}");
        let text = std::fs::read_to_string(&model).expect("model file");
        assert!(text.contains("form = \"bj\""), "{text}");
        assert!(text.contains("[identification]"), "{text}");
        // Negative DC gain (as Eq 3.12): the sensor sign makes the feedback negative.
        assert!(text.contains("gain = -1.0"), "{text}");
    }
    // The BJ model drives the closed-loop step of simulate (ZN-PI, 50 kHz): it must
    // settle like the true actuator without amplifier (Eq 3.12 with the sensor
    // reversal, within 5 % of its time).
    let bj = dir.path().join("bj.toml");
    let v = json(&["simulate", "--step", "1um", "--plant", s(&bj)]);
    let settle = v["settling_time_s"].as_f64().expect("settling time");
    let truth = dir.path().join("truth.toml");
    let text = std::fs::read_to_string(root().join("data/plant/actuator_bj.toml"))
        .expect("plant file")
        .replace("gain = 1.0", "gain = -1.0");
    std::fs::write(&truth, text).expect("write plant");
    let t = json(&["simulate", "--step", "1um", "--plant", s(&truth)]);
    let settle_true = t["settling_time_s"].as_f64().expect("settling time");
    eprintln!("settling: identified {settle:.6} s, true {settle_true:.6} s");
    assert!((settle - settle_true).abs() < 0.05 * settle_true);
    // A continuous tf fit is written as form = "zpk": simulate loads it, compare
    // holds it behind a zero-order hold at the record's rate.
    let tf = dir.path().join("tf.toml");
    piezoctl(&["identify", s(&rec), "--structure", "tf", "-o", s(&tf)]);
    assert!(
        std::fs::read_to_string(&tf)
            .expect("tf file")
            .contains("form = \"zpk\"")
    );
    piezoctl(&["simulate", "--step", "1um", "--plant", s(&tf)]);
    let c = json(&["compare", s(&tf), s(&rec)]);
    assert!(
        c["fit_estimated_initial_state_pct"].as_f64().is_some(),
        "{c}"
    );
}

/// Write a CSV record `time_s,u_V,y_um` with `n` samples at 50 kHz.
fn write_csv(path: &Path, u: &[f64], y: &[f64]) {
    let mut text = String::from("time_s,u_V,y_um\n");
    for (i, (a, b)) in u.iter().zip(y).enumerate() {
        text.push_str(&format!("{},{a},{b}\n", i as f64 * TS_S));
    }
    std::fs::write(path, text).expect("write CSV");
}

/// `piezoctl identify ARGS...` must exit 2 with a message containing every one of
/// `needles`, and leave no `-o` model file behind.
fn identify_refuses(args: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let model = dir.path().join("model.toml");
    let mut all = vec!["identify"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["-o", s(&model)]);
    let err = crate::common::fails(&all);
    for n in needles {
        assert!(err.contains(n), "{args:?}: expected '{n}' in: {err}");
    }
    assert!(!model.exists(), "{args:?} left {}", model.display());
}

#[test]
fn identify_bad_input_gets_a_message_and_exit_code_2() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let truth = true_model();
    let n = 20_000;
    let u = sysid::signals::white_noise(n, 1.0, 41);
    let y = truth.simulate(&u);

    // A constant input is not persistently exciting.
    let constant = dir.path().join("constant.csv");
    write_csv(&constant, &vec![2.0; n], &y);
    identify_refuses(&[s(&constant)], &["constant", "persistently exciting"]);

    // A record shorter than the Welch segment asked for; without --nperseg the
    // segment shrinks to the record and the report says so.
    let short = dir.path().join("short.csv");
    write_csv(&short, &u[..4000], &y[..4000]);
    identify_refuses(&[s(&short), "--nperseg", "8192"], &["8192"]);
    let r = ok_json(&[
        "identify",
        s(&short),
        "--structure",
        "arx",
        "--nk",
        "1",
        "--json",
    ]);
    assert!(
        r["notes"].as_array().expect("notes").iter().any(|n| n
            .as_str()
            .is_some_and(|n| n.contains("segments of 128 samples"))),
        "{}",
        r["notes"]
    );
    // ... and one too short for the model orders asked for.
    identify_refuses(
        &[
            s(&short),
            "--nperseg",
            "1024",
            "--structure",
            "arx",
            "--na",
            "1500",
            "--nb",
            "1500",
            "--nk",
            "1",
        ],
        &["ARX"],
    );

    // NaN and Inf samples are named with their position.
    for bad in ["NaN", "inf"] {
        let p = dir.path().join(format!("{bad}.csv"));
        let mut yb = y.clone();
        yb[123] = if bad == "NaN" {
            f64::NAN
        } else {
            f64::INFINITY
        };
        write_csv(&p, &u, &yb);
        identify_refuses(&[s(&p)], &["y_um"]);
    }

    // Channels that do not exist: the message lists the ones the file has.
    let good = dir.path().join("good.csv");
    write_csv(&good, &u, &y);
    identify_refuses(&[s(&good), "--input", "/volts"], &["/volts", "u_V", "y_um"]);

    // A missing file and an unknown extension.
    identify_refuses(&["/nonexistent/rec.mcap"], &["/nonexistent/rec.mcap"]);
    let txt = dir.path().join("rec.txt");
    std::fs::write(&txt, "1,2\n").expect("write");
    identify_refuses(&[s(&txt)], &["rec.txt"]);

    // An MCAP file cut short.
    let cut = dir.path().join("cut.mcap");
    let bytes = std::fs::read(root().join("data/records/step5v.mcap")).expect("record");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    identify_refuses(&[s(&cut)], &["cut.mcap"]);

    // The good record identifies (the checks above are not refusing everything).
    ok_json(&[
        "identify",
        s(&good),
        "--nperseg",
        "2048",
        "--structure",
        "arx",
        "--nk",
        "1",
        "--json",
    ]);
    // A fit stopped by --max-iter keeps its best iterate and says so: OE on the 5 V
    // step record needs ~20 iterations from its IV start.
    let text = String::from_utf8_lossy(
        &piezoctl(&[
            "identify",
            "data/records/step5v.mcap",
            "--nperseg",
            "2048",
            "--structure",
            "oe",
            "--nk",
            "1",
            "--max-iter",
            "1",
        ])
        .stdout,
    )
    .into_owned();
    assert!(
        text.contains("stopped at --max-iter") && text.contains("the best iterate is reported"),
        "{text}"
    );
}

#[test]
fn delays_tf_validation_and_outputs_checked_first() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let rec = chirp_record(dir.path(), 65536, 9);
    // A delay of two samples: one sample of it is a pure delay (a pole at z = 0),
    // reported as the delay, not listed as a pole, and the written plant file loads
    // (the delay as its Pade approximant in the loop) in simulate and compare.
    let nk2 = dir.path().join("nk2.toml");
    let r = json(&[
        "identify",
        s(&rec),
        "--structure",
        "oe",
        "--nk",
        "2",
        "-o",
        s(&nk2),
    ]);
    assert_eq!(r["input_delay_samples"], 2);
    assert_eq!(r["extra_delay_samples"], 1);
    let poles = r["poles"].as_array().expect("poles");
    assert_eq!(poles.len(), 4, "{poles:?}");
    assert!(
        poles
            .iter()
            .all(|p| p["f_hz"].as_f64().is_some_and(f64::is_finite))
    );
    assert_eq!(r["continuous_poles"].as_array().map(Vec::len), Some(4));
    piezoctl(&["simulate", "--step", "1um", "--plant", s(&nk2)]);
    let c = json(&["compare", s(&nk2), s(&rec)]);
    let fit = r["candidates"][0]["fit_percent"].as_f64().expect("fit");
    let back = c["fit_estimated_initial_state_pct"].as_f64().expect("fit");
    assert!((fit - back).abs() < 1e-6, "{fit} vs {back}");
    // A large delay stays cheap (the delay is a shift, not a longer recursion).
    let r = json(&["identify", s(&rec), "--structure", "arx", "--nk", "300"]);
    assert_eq!(r["extra_delay_samples"], 299);

    // The continuous fit is validated like the others (behind a zero-order hold).
    let r = json(&[
        "identify",
        s(&rec),
        "--structure",
        "tf",
        "--validate",
        "data/records/valid.mcap",
    ]);
    let c = &r["candidates"][0];
    assert!(
        c["name"]
            .as_str()
            .is_some_and(|n| n.starts_with("continuous tf")),
        "{c}"
    );
    let fit = c["fit_percent"].as_f64().expect("fit");
    assert!(fit > 75.0, "tf fit {fit} % on the validation record");
    assert_eq!(r["continuous_fit"], true);

    // Outputs are checked before any work: nothing is written when one is bad.
    let model = dir.path().join("m.toml");
    let csv = dir.path().join("f.csv");
    for bad in [
        vec!["--frf-out", s(&csv), "--plot", "/nonexistent/dir/b.png"],
        vec!["--frf-out", s(&csv), "--plot", "b.jpg"],
        vec!["--frf-out", "f.txt"],
    ] {
        let mut args = vec!["identify", s(&rec), "--structure", "arx", "--nk", "1"];
        args.extend_from_slice(&["-o", s(&model)]);
        args.extend_from_slice(&bad);
        let named = bad[bad.len() - 1];
        let err = crate::common::fails(&args);
        assert!(err.contains(named), "{err}");
        assert!(!model.exists() && !csv.exists(), "{bad:?} left an output");
    }
}

#[test]
fn delay_check_corrects_the_arx_scan_on_a_multisine_record() {
    // A Schroeder multisine (200 tones, 2^17 samples) through the thesis's BJ actuator
    // (seed 13; validation record seed 14): the ARX delay scan at order 4, biased by
    // the coloured noise, picks 2 samples; the IV delay check picks the true 1.
    let dir = tempfile::tempdir().expect("temporary directory");
    let ms = dir.path().join("ms.mcap");
    piezoctl(&[
        "excite",
        "--signal",
        "multisine",
        "--tones",
        "200",
        "--samples",
        "131072",
        "-o",
        s(&ms),
    ]);
    let mut recs = Vec::new();
    for seed in ["13", "14"] {
        let rec = dir.path().join(format!("rec{seed}.mcap"));
        piezoctl(&[
            "simulate",
            "--input",
            s(&ms),
            "--plant",
            "data/plant/actuator_bj.toml",
            "--noise",
            "--seed",
            seed,
            "-o",
            s(&rec),
        ]);
        recs.push(rec);
    }
    let r = json(&["identify", s(&recs[0]), "--validate", s(&recs[1])]);
    assert_eq!(
        r["arx_delay"], 2,
        "the scan's choice changed: {}",
        r["arx_delay"]
    );
    assert_eq!(r["input_delay_samples"], 1, "{}", r["delay_check"]);
    let check: Vec<(u64, f64)> = r["delay_check"]
        .as_array()
        .expect("delay check")
        .iter()
        .map(|e| (e[0].as_u64().unwrap(), e[1].as_f64().unwrap()))
        .collect();
    eprintln!("delay check: {check:?}");
    assert_eq!(check.iter().map(|c| c.0).collect::<Vec<_>>(), [1, 2, 3]);
    assert!(check[0].1 > check[1].1 + 10.0, "{check:?}");
}

/// The progress bar: hidden when stderr is not a terminal (here, a pipe), written as
/// plain lines with `--progress`; stdout (the report) is the same either way.
#[test]
fn progress_bar_only_on_a_terminal_or_when_asked() {
    let args = ["identify", "data/records/ident.mcap", "--structure", "arx"];
    let quiet = piezoctl(&args);
    let quiet_err = String::from_utf8_lossy(&quiet.stderr);
    assert!(!quiet_err.contains("identify ["), "stderr: {quiet_err}");
    let mut with = args.to_vec();
    with.push("--progress");
    let shown = piezoctl(&with);
    let err = String::from_utf8_lossy(&shown.stderr);
    assert!(err.contains("identify ["), "stderr: {err}");
    assert_eq!(shown.stdout, quiet.stdout);
}
