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

/// `text` read as a table from a file called `name`.
fn table(name: &str, text: &[u8]) -> Result<Table> {
    parse_table(Path::new(name), text, 2)
}

#[test]
fn dialects_of_other_writers() {
    let want = |t: &Table| {
        assert_eq!(t.columns[t.time.unwrap()], [0.0, 0.5e-3], "{t:?}");
        let u = t
            .headers
            .iter()
            .position(|h| name_unit(h).0 == "u")
            .unwrap();
        assert_eq!(t.columns[u], [1.5, -2.0], "{t:?}");
    };
    for (what, text) in [
        ("t_s", &b"t_s,u,y\n0,1.5,0\n0.0005,-2,1\n"[..]),
        ("time_ms", b"time_ms,u\n0,1.5\n0.5,-2\n"),
        ("t [s]", b"t [s],u\n0,1.5\n0.0005,-2\n"),
        ("Time", b"Time,u\n0,1.5\n0.0005,-2\n"),
        ("timestamp (us)", b"timestamp (us),u\n0,1.5\n500,-2\n"),
        ("quoted", b"\"time_s\",\"u\"\n0,\"1.5\"\n0.0005,-2\n"),
        ("trailing", b"t,u,\n0,1.5,\n0.0005,-2,\n"),
        ("BOM, CRLF", b"\xEF\xBB\xBFt,u\r\n0,1.5\r\n0.0005,-2\r\n"),
        ("; and decimal comma", b"t;u\n0;1,5\n0,0005;-2\n"),
        ("tab", b"t\tu\n0\t1,5\n0.0005\t-2\n"),
        ("sep= line", b"sep=;\nt;u\n0;1,5\n0,0005;-2\n"),
        ("pandas index", b",t,u\n0,0,1.5\n1,0.0005,-2\n"),
        ("durations", b"Time,u\n0 sec,1.5\n0.5 ms,-2\n"),
    ] {
        let t = table(what, text).unwrap_or_else(|e| panic!("{what}: {e}"));
        want(&t);
    }
    let t = table("i.csv", b",t,u\n0,0,1.5\n1,0.0005,-2\n").unwrap();
    assert_eq!(t.headers, ["t", "u"]);
    assert!(t.notes[0].contains("row index"), "{:?}", t.notes);
    let t = table("d.csv", b"t;u\n0;1,5\n0,0005;-2\n").unwrap();
    assert!(t.notes[0].contains("decimal comma"), "{:?}", t.notes);
    // No header: MATLAB writematrix, LabVIEW.
    let t = table("m.csv", b"1.5,0\n-2,1\n").unwrap();
    assert_eq!(
        (t.headers.clone(), t.time),
        (vec!["col1".into(), "col2".into()], None)
    );
    assert_eq!(t.columns[0], [1.5, -2.0]);
    // Excel in a decimal-comma locale, no header.
    let t = table("e.csv", b"0,5;1,25\r\n-2;1\r\n").unwrap();
    assert_eq!(
        (t.columns[0].clone(), t.columns[1].clone()),
        (vec![0.5, -2.0], vec![1.25, 1.0])
    );
    let t = table("e.txt", b"0,5\t1,25\n-2\t1\n").unwrap();
    assert_eq!(t.columns[1], [1.25, 1.0]);
    // With `,` separators a comma is a separator, never a decimal comma.
    let e = table("c.csv", b"t,u\n0,1,5\n1,2\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("c.csv, line 2: 3 fields, the header has 2"),
        "{e}"
    );
}

#[test]
fn refusals_name_the_file_and_stay_short() {
    let e = |name: &str, text: &[u8]| table(name, text).unwrap_err().to_string();
    let msg = e("w.csv", b"\xFF\xFEt\0,\0u\0");
    assert!(msg.contains("w.csv: UTF-16 text"), "{msg}");
    let msg = e("n.csv", b"t,,u\n0,1,2\n1,2,3\n");
    assert!(msg.contains("n.csv: column 2 has no name"), "{msg}");
    let msg = e("x.csv", b"t,u\n0,1\nNaN,2\n");
    assert!(
        msg.contains("x.csv, line 3: NaN in column t is not finite"),
        "{msg}"
    );
    let msg = e("x.csv", b"Time,u\n0 sec,1\n1 fortnight,2\n");
    assert!(
        msg.contains("line 3: `1 fortnight` in column Time is not a time"),
        "{msg}"
    );
    let wide = format!("{}\n", vec!["c"; MAX_COLUMNS + 1].join(","));
    let msg = e("wide.csv", wide.as_bytes());
    assert!(
        msg.contains("the header has 1025 columns, more than the 1024"),
        "{msg}"
    );
    let names: Vec<String> = (0..20).map(|k| format!("c{k}")).collect();
    assert_eq!(
        list_names(&names),
        "c0, c1, c2, c3, c4, c5, c6, c7 and 12 more"
    );
    // A held signal's length is checked before it is allocated.
    let c = Column {
        t_s: vec![0.0, 1e300],
        values: vec![0.0, 1.0],
    };
    let msg = held_samples(Path::new("h.csv"), &c, 2e-5)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("h.csv: its time span of 1e300 s"), "{msg}");
    assert!(hold_resample(&c, 2e-5, usize::MAX).is_err());
}
