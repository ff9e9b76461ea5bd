use super::*;

fn file(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn header_units_in_their_usual_spelling() {
    let u = |h: &str| name_unit(h);
    assert_eq!(u("voltage_v"), ("voltage_v".into(), Some("V".into())));
    assert_eq!(u("output_um"), ("output_um".into(), Some("um".into())));
    assert_eq!(u("f_HZ"), ("f_HZ".into(), Some("Hz".into())));
    assert_eq!(u("position [um]"), ("position".into(), Some("um".into())));
    assert_eq!(u("drive (mV)"), ("drive".into(), Some("mV".into())));
    assert_eq!(u("sample_index"), ("sample_index".into(), None));
}

#[test]
fn time_column_units() {
    assert_eq!(time_scale_s(None), Some(1.0));
    assert_eq!(time_scale_s(Some("ms")), Some(1e-3));
    assert_eq!(time_scale_s(Some("µs")), Some(1e-6));
    assert_eq!(time_scale_s(Some("ns")), Some(1e-9));
    assert_eq!(time_scale_s(Some("min")), None);
}

#[test]
fn signal_columns_hold_between_increasing_times_in_their_unit() {
    let dir = tempfile::tempdir().unwrap();
    // Breakpoints, not uniform; time in ms; the column with its unit in brackets;
    // a comment line before the header.
    let p = file(
        &dir,
        "r.csv",
        "# a step profile\ntime [ms],reference [um]\n0,0\n1,0.5\n10,0.5\n",
    );
    let c = read_column(&p, &["reference_um"]).unwrap();
    assert_eq!(c.t_s, [0.0, 1e-3, 1e-2]);
    assert_eq!(c.values, [0.0, 0.5, 0.5]);
    assert_eq!(
        hold_resample(&c, 0.5e-3, 5).unwrap(),
        [0.0, 0.0, 0.5, 0.5, 0.5],
        "held from t = 1 ms"
    );
    let e = |text: &str| {
        read_column(&file(&dir, "e.csv", text), &["voltage_v"])
            .unwrap_err()
            .to_string()
    };
    let msg = e("time_s,voltage_v\n0,0\n0.001,nan\n");
    assert!(
        msg.ends_with("e.csv, line 3: NaN in column voltage_v is not finite"),
        "{msg}"
    );
    let msg = e("time_s,volts\n0,0\n0.001,1\n");
    assert!(
        msg.contains("no column named voltage_v (found: time_s, volts)"),
        "{msg}"
    );
    let msg = e("time_s,voltage_v\n0,0\n0,1\n");
    assert!(
        msg.contains("line 3: time 0 s in column time_s does not increase"),
        "{msg}"
    );
    let msg = e("voltage_v\n0\n1\n");
    assert!(msg.contains("no time column"), "{msg}");
    let msg = e("time_s,voltage_v\n0,0\n# note\n0.001,1,2\n");
    assert!(
        msg.contains("e.csv, line 4: 3 fields, the header has 2"),
        "{msg}"
    );
    let msg = e("time_s,voltage_v\n0,0\n   \n0.001,one\n");
    assert!(
        msg.contains("line 4: `one` in column voltage_v is not a number"),
        "{msg}"
    );
    let msg = e("time_s,voltage_v\n0,0\n");
    assert!(msg.contains("needs at least two samples, found 1"), "{msg}");
}
