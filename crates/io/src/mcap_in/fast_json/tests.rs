use super::{Block, block, sample};

/// What the general path reads: `serde_json` (with `float_roundtrip`, as the workspace
/// builds it), the field's `as_f64`, NaN for null.
fn by_serde(text: &str, field: &str) -> Option<f64> {
    let v: serde_json::Value = serde_json::from_str(text).ok()?;
    let x = v.get(field)?;
    if x.is_null() {
        Some(f64::NAN)
    } else {
        x.as_f64()
    }
}

/// Where the fast path answers, it answers what serde_json does, bit for bit; whether it
/// answered.
fn agrees(text: &str) -> bool {
    let Some(x) = sample(text.as_bytes(), "value") else {
        return false;
    };
    let s = by_serde(text, "value").unwrap_or_else(|| panic!("serde rejects {text}"));
    assert_eq!(x.to_bits(), s.to_bits(), "{text}: {x:e} vs {s:e}");
    true
}

fn number(n: &str) -> String {
    format!("{{\"value\":{n}}}")
}

#[test]
fn edge_case_numbers_read_as_serde_json_reads_them() {
    let cases = [
        "0",
        "-0",
        "-0.0",
        "0.0",
        "-0e0",
        "0e-5",
        "1",
        "-1",
        "1.5",
        "1e0",
        "1E+2",
        "1e-2",
        "2.2250738585072014e-308",
        "2.2250738585072011e-308",
        "4.9406564584124654e-324",
        "5e-324",
        "2.4703282292062327e-324",
        "2.4703282292062328e-324",
        "1e-400",
        "-1e-400",
        "1.7976931348623157e308",
        "1.7976931348623158e308",
        "1.7976931348623159e308",
        "1e308",
        "1e309",
        "-1e309",
        "9007199254740993",
        "9007199254740993.0",
        "18446744073709551615",
        "18446744073709551616",
        "-9223372036854775808",
        "-9223372036854775809",
        "123456789012345678901234567890",
        "0.1000000000000000055511151231257827",
        "0.30000000000000004",
        "3.141592653589793238462643383279",
        "1.00000000000000011102230246251565404236316680908203125",
        "1.00000000000000011102230246251565404236316680908203124",
        "1.00000000000000011102230246251565404236316680908203126",
        "0.000000000000000000000000000000000000001",
        "1e00000000000000000010",
        "00",
        "01",
        "1.",
        ".5",
        "-",
        "+1",
        "1e",
        "1e+",
        "0x10",
        "1_0",
        "- 1",
        "NaN",
        "Infinity",
        "-Infinity",
        "null",
        "true",
        "\"1\"",
    ];
    let taken = cases.iter().filter(|c| agrees(&number(c))).count();
    assert_eq!(taken, 39, "the valid, finite, non-integer-zero numbers");
    // The integer -0 is -0.0 for serde_json too.
    assert_eq!(
        sample(b"{\"value\":-0}", "value").map(f64::to_bits),
        Some((-0.0f64).to_bits())
    );
    assert_eq!(
        sample(b"{\"value\":-0.0}", "value").map(f64::to_bits),
        Some((-0.0f64).to_bits())
    );
    assert!(sample(b"{\"value\":1e309}", "value").is_none());
}

#[test]
fn random_numbers_read_as_serde_json_reads_them() {
    let mut s = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let mut taken = 0;
    for k in 0..200_000 {
        let bits = next();
        let text = match k % 4 {
            // Any finite double, shortest and with 17 and 25 digits.
            0 => format!("{}", f64::from_bits(bits)),
            1 => format!("{:.16e}", f64::from_bits(bits)),
            2 => format!("{:.24e}", f64::from_bits(bits)),
            // Random digit strings, exponents and signs.
            _ => {
                let digits = (bits % 40 + 1) as usize;
                let mut t = String::new();
                if bits & (1 << 50) != 0 {
                    t.push('-');
                }
                let mut d = next();
                for i in 0..digits {
                    if i == 0 && digits > 1 {
                        t.push(char::from(b'1' + (d % 9) as u8));
                    } else {
                        t.push(char::from(b'0' + (d % 10) as u8));
                    }
                    d /= 10;
                    if d < 10 {
                        d = next();
                    }
                }
                if bits & (1 << 51) != 0 {
                    t.insert(usize::from(t.starts_with('-')) + 1, '.');
                }
                if bits & (1 << 52) != 0 {
                    t.push_str(&format!("e{}", (next() % 700) as i64 - 350));
                }
                t
            }
        };
        if text.contains("inf") || text.contains("NaN") {
            continue;
        }
        taken += usize::from(agrees(&number(&text)));
    }
    assert!(taken > 180_000, "{taken} of 200000 taken by the fast path");
}

#[test]
fn only_the_one_key_shape_is_taken() {
    let take = [
        r#"{"value":1.5}"#,
        " {\n\t\"value\" : 1.5 } \r\n",
        r#"{"value":null}"#,
    ];
    for t in take {
        assert!(sample(t.as_bytes(), "value").is_some(), "{t}");
        agrees(t);
    }
    let leave = [
        r#"{"value":1.5,"t":2}"#,
        r#"{"t":2,"value":1.5}"#,
        r#"{"valu\u0065":1.5}"#,
        r#"{"values":1.5}"#,
        r#"{"valu":1.5}"#,
        r#"{"value":1.5}}"#,
        r#"{"value":1.5"#,
        r#"{"value":[1.5]}"#,
        r#"{"value":{"x":1}}"#,
        r#"{"value":"1.5"}"#,
        r#"{"value":nul}"#,
        r#"{"value":NaN}"#,
        r#"[{"value":1.5}]"#,
        r#"{"value":1.5} x"#,
        "",
        "{",
    ];
    for t in leave {
        assert!(sample(t.as_bytes(), "value").is_none(), "{t}");
    }
    // A dotted path is nesting: the general path reads it.
    assert!(sample(br#"{"data.pos":1}"#, "data.pos").is_none());
}

/// Through the reader: a per-sample file of awkward doubles reads back bit for bit as
/// the general path reads each message (the writer's shortest round-trip text;
/// non-finite values are written null).
#[test]
fn a_per_sample_file_reads_back_bit_for_bit() {
    let mut s = 0x2545_f491_4f6c_dd1d_u64;
    let mut u: Vec<f64> = [
        0.0,
        -0.0,
        5e-324,
        -5e-324,
        2.2250738585072014e-308,
        1.7976931348623157e308,
        f64::NAN,
        f64::INFINITY,
        1.0,
        -1.0,
        0.1,
        1e22,
        1e23,
        123456789.0,
        9007199254740993.0,
    ]
    .to_vec();
    for _ in 0..5000 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let x = f64::from_bits(s);
        u.push(if x.is_finite() {
            x
        } else {
            (s >> 12) as f64 * 1e-300
        });
    }
    let y: Vec<f64> = u.iter().map(|v| v * 3.0).collect();
    let sig = [
        crate::mcap_out::Signal {
            topic: "/u",
            unit: "V",
            quantity: "u",
            values: &u,
        },
        crate::mcap_out::Signal {
            topic: "/y",
            unit: "um",
            quantity: "y",
            values: &y,
        },
    ];
    let bytes =
        crate::mcap_out::encode(&sig, 50_000.0, crate::mcap_out::Layout::PerSample).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.mcap");
    std::fs::write(&p, bytes).unwrap();
    let (ch, _) = crate::mcap_in::read(&p, None, None).unwrap();
    for (c, want) in ch.iter().zip([&u, &y]) {
        assert_eq!(c.values.len(), want.len());
        for (got, w) in c.values.iter().zip(want.iter()) {
            let text = if w.is_finite() {
                format!("{w}")
            } else {
                "null".into()
            };
            let expect = by_serde(&number(&text), "value").unwrap();
            assert_eq!(got.to_bits(), expect.to_bits(), "{text}");
        }
    }
}

/// Messages the fast path leaves alone, after the channel is known to be per-sample,
/// are read (or refused) by the general path as before.
#[test]
fn odd_messages_go_the_general_way() {
    let ch = mcap::Channel {
        id: 1,
        topic: "/y".into(),
        schema: None,
        message_encoding: "json".into(),
        metadata: Default::default(),
    };
    let mut a = super::super::decode::Acc::new(&ch, "value").unwrap();
    let msgs = [
        r#"{"value": 1.5}"#,
        r#"{"value": -0}"#,
        r#"{"t": 3, "value": 2.5}"#,
        r#"{"valu\u0065": 4}"#,
        r#"{"value": 1.5, "value": 7}"#,
        " {\"value\" :null } ",
    ];
    for (k, m) in msgs.iter().enumerate() {
        a.push(k as u64 * 1000, m.as_bytes()).unwrap();
    }
    let e = a.push(9000, br#"{"value": 1e999}"#).unwrap_err();
    assert!(format!("{e:#}").contains("not valid JSON"), "{e:#}");
    let e = a.push(10_000, br#"{"value": "x"}"#).unwrap_err();
    assert!(format!("{e:#}").contains("is not a number"), "{e:#}");
    let c = a.finish().unwrap();
    let want = [1.5, -0.0, 2.5, 4.0, 7.0];
    for (got, w) in c.values.iter().zip(want) {
        assert_eq!(got.to_bits(), f64::to_bits(w));
    }
    assert!(c.values[5].is_nan());
}

/// What the general path reads of a block: serde_json into the same fields.
#[derive(serde::Deserialize)]
struct BySerde {
    t0_ns: Option<u64>,
    sample_rate_hz: f64,
    unit: Option<String>,
    values: Vec<Option<f64>>,
}

#[test]
fn blocks_read_as_serde_json_reads_them_or_not_at_all() {
    let mut s = 0x2545_f491_4f6c_dd1d_u64;
    let mut vals = Vec::new();
    for k in 0..3000 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let x = f64::from_bits(s);
        vals.push(match k % 3 {
            0 if x.is_finite() => format!("{x}"),
            1 => format!("{}", (s >> 11) as f64 / (1u64 << 53) as f64 * 12.0 - 6.0),
            _ => "null".to_string(),
        });
    }
    let list = vals.join(",");
    let take = [
        format!(r#"{{"t0_ns":0,"sample_rate_hz":50000,"unit":"V","values":[{list}]}}"#),
        format!(" {{ \"values\" : [ {list} ] ,\n\"sample_rate_hz\":5e4, \"unit\":null}} "),
        r#"{"t0_ns":18446744073709551615,"sample_rate_hz":1.5,"values":[]}"#.to_string(),
        r#"{"t0_ns":null,"sample_rate_hz":-0,"unit":"µm","values":[-0,0,1e-400]}"#.to_string(),
    ];
    for t in &take {
        let mut got = vec![7.0];
        let b = block(t.as_bytes(), &mut got).unwrap_or_else(|| panic!("{t:.80}"));
        let want: BySerde = serde_json::from_str(t).unwrap();
        assert_eq!(
            b,
            Block {
                t0_ns: want.t0_ns,
                rate: want.sample_rate_hz,
                unit: want.unit.as_deref()
            }
        );
        assert_eq!(got.len(), want.values.len() + 1);
        for (g, w) in got[1..].iter().zip(&want.values) {
            assert_eq!(g.to_bits(), w.unwrap_or(f64::NAN).to_bits(), "{t:.80}");
        }
    }
    let leave = [
        r#"{"sample_rate_hz":1,"values":[1],"x":2}"#,
        r#"{"sample_rate_hz":1,"values":[1],"values":[2]}"#,
        r#"{"sample_rate_hz":1}"#,
        r#"{"values":[1]}"#,
        r#"{"sample_rate_hz":null,"values":[1]}"#,
        r#"{"sample_rate_hz":1,"values":[1,]}"#,
        r#"{"sample_rate_hz":1,"values":[1 2]}"#,
        r#"{"sample_rate_hz":1,"values":[1e999]}"#,
        r#"{"sample_rate_hz":1,"values":[NaN]}"#,
        r#"{"sample_rate_hz":1,"values":["1"]}"#,
        r#"{"t0_ns":1.0,"sample_rate_hz":1,"values":[1]}"#,
        r#"{"t0_ns":-1,"sample_rate_hz":1,"values":[1]}"#,
        r#"{"t0_ns":18446744073709551616,"sample_rate_hz":1,"values":[1]}"#,
        r#"{"t0_ns":01,"sample_rate_hz":1,"values":[1]}"#,
        r#"{"unit":"\u0056","sample_rate_hz":1,"values":[1]}"#,
        r#"{"unit":"V","unit":"V","sample_rate_hz":1,"values":[1]}"#,
        r#"{"sample_rate_hz":1,"values":[1]} x"#,
        r#"{"sample_rate_hz":1,"values":[1]"#,
        r#"{"sample_rate_hz":1,"values":[1],}"#,
    ];
    for t in leave {
        let mut got = vec![7.0];
        assert!(block(t.as_bytes(), &mut got).is_none(), "{t}");
        assert_eq!(got, [7.0], "{t}");
    }
}
