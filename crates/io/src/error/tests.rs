use super::*;

fn chain(e: &dyn std::error::Error) -> Vec<String> {
    let mut out = vec![e.to_string()];
    let mut cur = e.source();
    while let Some(c) = cur {
        out.push(c.to_string());
        cur = c.source();
    }
    out
}

#[test]
fn messages_name_the_place_and_causes_follow() {
    let e = Error::Key {
        file: "p.toml".into(),
        line: Some(12),
        key: "limits.operating_v".into(),
        message: "expected [min, max] with min < max, found [500, -50]".into(),
    };
    assert_eq!(
        e.to_string(),
        "p.toml, line 12, key limits.operating_v: expected [min, max] with min < max, found [500, -50]"
    );
    let e = Error::Decode {
        path: "r.mcap".into(),
        channel: "/u".into(),
        source: DecodeError::context(
            "message 3 (log time 60000 ns)",
            DecodeError::new("3 bytes: too short for a CDR header"),
        ),
    };
    assert_eq!(
        chain(&e),
        [
            "r.mcap: channel /u",
            "message 3 (log time 60000 ns)",
            "3 bytes: too short for a CDR header"
        ]
    );
    let e = Error::TomlAt {
        file: "m.toml".into(),
        line: 4,
        column: 16,
        key: Some("modulus_gpa".into()),
        table: Some("[[material]] #1".into()),
        message: "invalid type".into(),
    };
    assert_eq!(
        e.to_string(),
        "m.toml line 4, column 16 (key `modulus_gpa` in [[material]] #1): invalid type"
    );
}
