//! One flag spelling per quantity across commands (issue 9): the loop rate is `--rate`,
//! a record's rate `--sample-rate`, output files `-o/--out`, channels
//! `--input-channel/--output-channel`; the old spellings are hidden aliases.

use crate::common::{ok_json, ok_text};

/// The long flags a command's `--help` lists.
fn longs(cmd: &str) -> Vec<String> {
    let help = ok_text(&[cmd, "--help"]);
    help.split_whitespace()
        .filter_map(|w| w.strip_prefix("--"))
        .map(|w| {
            w.trim_end_matches(|c: char| !c.is_ascii_alphanumeric() && c != '-')
                .to_string()
        })
        .filter(|w| !w.is_empty())
        .collect()
}

#[test]
fn help_shows_one_spelling_per_quantity() {
    for (cmd, want, gone) in [
        ("simulate", &["rate", "out"][..], &["ts", "output"][..]),
        ("analyze", &["rate"], &["ts"]),
        ("tune", &["rate", "out"], &["ts", "output"]),
        (
            "identify",
            &["input-channel", "output-channel", "sample-rate", "out"],
            &["input", "output", "output-model"],
        ),
        (
            "compare",
            &["input-channel", "output-channel", "sample-rate"],
            &["input", "output"],
        ),
        ("noise", &["output-channel", "sample-rate"], &["output"]),
        ("excite", &["sample-rate", "out"], &["output"]),
        ("hybas", &["out"], &["output"]),
    ] {
        let l = longs(cmd);
        for w in want {
            assert!(l.iter().any(|x| x == w), "{cmd} --help lacks --{w}: {l:?}");
        }
        for g in gone {
            assert!(
                !l.iter().any(|x| x == g),
                "{cmd} --help still lists --{g}: {l:?}"
            );
        }
    }
}

#[test]
fn old_spellings_are_hidden_aliases() {
    // `--ts 20us` is the loop of `--rate 50kHz`: the same report, to the bit.
    let a = ok_json(&[
        "analyze",
        "--controller",
        "zn-pi",
        "--rate",
        "50kHz",
        "--json",
    ]);
    let b = ok_json(&["analyze", "--controller", "zn-pi", "--ts", "20us", "--json"]);
    assert_eq!(a, b);
    let c = ok_json(&[
        "analyze",
        "--controller",
        "zn-pi",
        "--rate",
        "25kHz",
        "--json",
    ]);
    assert_ne!(a, c, "--rate must change the sampled loop");
    // simulate takes --rate as before, and a period for it too.
    let s1 = ok_json(&["simulate", "--step", "1um", "--rate", "50kHz", "--json"]);
    let s2 = ok_json(&["simulate", "--step", "1um", "--rate", "20us", "--json"]);
    assert_eq!(s1, s2);
}
