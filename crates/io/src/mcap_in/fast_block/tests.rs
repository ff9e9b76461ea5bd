use super::block;

/// What the serde path reads (the typed block of `decode`, with `float_roundtrip` as the
/// workspace builds serde_json).
#[derive(serde::Deserialize)]
struct Serde<'a> {
    t0_ns: Option<u64>,
    sample_rate_hz: f64,
    #[serde(borrow)]
    unit: Option<std::borrow::Cow<'a, str>>,
    values: Vec<Option<f64>>,
}

/// Where the fast path answers, it answers what serde does, bit for bit; whether it
/// answered.
fn agrees(text: &str) -> bool {
    let mut vals = Vec::new();
    let Some(b) = block(text.as_bytes(), &mut vals) else {
        return false;
    };
    let s: Serde<'_> = serde_json::from_str(text).unwrap_or_else(|e| panic!("serde: {e}: {text}"));
    assert_eq!(b.t0_ns, s.t0_ns, "{text}");
    assert_eq!(b.sample_rate_hz.to_bits(), s.sample_rate_hz.to_bits(), "{text}");
    assert_eq!(b.unit, s.unit.as_deref(), "{text}");
    let want: Vec<u64> = s
        .values
        .iter()
        .map(|v| v.unwrap_or(f64::NAN).to_bits())
        .collect();
    let got: Vec<u64> = vals.iter().map(|v| v.to_bits()).collect();
    assert_eq!(got, want, "{text}");
    true
}

#[test]
fn blocks_read_as_serde_reads_them() {
    for t in [
        r#"{"t0_ns":0,"sample_rate_hz":50000,"unit":"V","values":[0,0.07540335738117596,-1.5e-3,null,2E2]}"#,
        r#" { "values" : [ ] , "sample_rate_hz" : 1e3 , "t0_ns" : 18446744073709551615 } "#,
        r#"{"sample_rate_hz":50000.0,"unit":null,"t0_ns":null,"values":[-0,-0.0,1e-320,9007199254740993,123456789012345678901234567890]}"#,
        r#"{"t0_ns":1765904400000000000,"sample_rate_hz":12.5,"values":[0.1,0.2,0.30000000000000004,5e-324,1.7976931348623157e308]}"#,
    ] {
        assert!(agrees(t), "not taken: {t}");
    }
}

#[test]
fn random_values_read_as_serde_reads_them() {
    let mut s = 0x9e37_79b9_7f4a_7c15_u64;
    let mut text = String::from(r#"{"t0_ns":5,"sample_rate_hz":50000,"unit":"um","values":["#);
    for k in 0..20_000 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let x = f64::from_bits(s >> 2) * if k % 2 == 0 { 1.0 } else { -1e-300 };
        let v = if x.is_finite() { x } else { 1.0 };
        if k > 0 {
            text.push(',');
        }
        // Shortest round-trip digits, and 17 significant digits, as writers give them.
        text.push_str(&if k % 3 == 0 {
            format!("{v:.16e}")
        } else {
            format!("{v}")
        });
    }
    text.push_str("]}");
    assert!(agrees(&text));
}

#[test]
fn anything_else_goes_the_serde_way() {
    for t in [
        r#"{"t0_ns":0,"sample_rate_hz":50000,"values":[1],"extra":1}"#,
        r#"{"t0_ns":0,"t0_ns":1,"sample_rate_hz":50000,"values":[1]}"#,
        r#"{"t0_ns":-1,"sample_rate_hz":50000,"values":[1]}"#,
        r#"{"t0_ns":1.0,"sample_rate_hz":50000,"values":[1]}"#,
        r#"{"t0_ns":00,"sample_rate_hz":50000,"values":[1]}"#,
        r#"{"t0_ns":18446744073709551616,"sample_rate_hz":50000,"values":[1]}"#,
        r#"{"sample_rate_hz":50000,"unit":"\u00b5m","values":[1]}"#,
        r#"{"sample_rate_hz":50000,"unit":"µm","values":[1]}"#,
        r#"{"sample_rate_hz":50000,"values":[1e400]}"#,
        r#"{"sample_rate_hz":50000,"values":[NaN]}"#,
        r#"{"sample_rate_hz":50000,"values":[1,]}"#,
        r#"{"sample_rate_hz":50000,"values":[01]}"#,
        r#"{"sample_rate_hz":50000,"values":[1]} x"#,
        r#"{"sample_rate_hz":50000}"#,
        r#"{"values":[1]}"#,
        r#"{"sample_rate_hz":50000,"values":[1]"#,
        r#"{"value":1}"#,
        "",
    ] {
        let mut v = Vec::new();
        assert!(block(t.as_bytes(), &mut v).is_none(), "taken: {t}");
    }
}
