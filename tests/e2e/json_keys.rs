//! docs/json.md is the schema of every command's `--json` (issue 12 item 9): each section
//! names the runs its table was taken from; the keys those runs print must be the
//! table's, both ways, and no value may be a Rust Debug name.

use std::collections::BTreeSet;

use crate::common::{ok_at_root, root};
use serde_json::Value;

/// A section of docs/json.md: the command, its runs, its keys and which of them hold a
/// loop report.
struct Section {
    name: String,
    /// Invocations that make the runs' input files (their output is not looked at).
    setup: Vec<String>,
    runs: Vec<String>,
    keys: BTreeSet<String>,
    reports: Vec<String>,
}

fn sections(text: &str) -> Vec<Section> {
    let mut out: Vec<Section> = Vec::new();
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("## `") {
            out.push(Section {
                name: h.trim_end_matches('`').to_string(),
                setup: Vec::new(),
                runs: Vec::new(),
                keys: BTreeSet::new(),
                reports: Vec::new(),
            });
            continue;
        }
        let Some(s) = out.last_mut() else { continue };
        if let Some(r) = line.strip_prefix("Setup: `piezoctl ") {
            s.setup.push(r.trim_end_matches('`').to_string());
        } else if let Some(r) = line.strip_prefix("Runs: `piezoctl ") {
            s.runs.push(r.trim_end_matches('`').to_string());
        } else if let Some(row) = line.strip_prefix("| `") {
            let (key, rest) = row.split_once('`').expect("a key in backticks");
            if rest
                .trim_start_matches(" |")
                .trim_start()
                .starts_with("loop report")
            {
                s.reports.push(key.to_string());
            } else {
                s.keys.insert(key.to_string());
            }
        }
    }
    out
}

/// The keys of `v` as the tables write them: `a.b`, `a[].b` for objects in arrays; a
/// null, an array of non-objects or an empty array is a key itself.
fn keys(v: &Value, path: &str, out: &mut BTreeSet<String>, leaves: &mut BTreeSet<String>) {
    let join = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                keys(x, &join(k), out, leaves);
            }
        }
        Value::Array(a) if a.iter().any(Value::is_object) => {
            for x in a {
                keys(x, &format!("{path}[]"), out, leaves);
            }
        }
        _ => {
            if v.is_null() || v.as_array().is_some_and(|a| a.is_empty()) {
                leaves.insert(path.to_string());
            }
            out.insert(path.to_string());
        }
    }
}

/// Every string value that looks like a Rust Debug name (`ConvergedCost`, `Some(..)`).
fn debug_names(v: &Value, path: &str, found: &mut Vec<String>) {
    match v {
        Value::Object(m) => m
            .iter()
            .for_each(|(k, x)| debug_names(x, &format!("{path}.{k}"), found)),
        Value::Array(a) => a.iter().for_each(|x| debug_names(x, path, found)),
        Value::String(s) => {
            let camel = s.len() > 3
                && s.chars().all(|c| c.is_ascii_alphanumeric())
                && s.starts_with(|c: char| c.is_ascii_uppercase())
                && s.chars().skip(1).any(|c| c.is_ascii_uppercase())
                && s.chars().any(|c| c.is_ascii_lowercase());
            if camel || s.contains("Some(") || s.starts_with("None") {
                found.push(format!("{path} = {s}"));
            }
        }
        _ => {}
    }
}

/// Whether `a` lies below `b` (`b.x` or `b[].x`).
fn below(a: &str, b: &str) -> bool {
    a.strip_prefix(b)
        .is_some_and(|r| r.starts_with('.') || r.starts_with("[]"))
}

/// Whether the documented `key` is present: printed; below a printed null or empty array
/// (an optional object or a list these runs leave empty); or above printed keys (a list
/// documented as empty in one run and full in another).
fn covered(key: &str, printed: &BTreeSet<String>, empty: &BTreeSet<String>) -> bool {
    printed.contains(key)
        || empty.iter().any(|e| below(key, e))
        || printed.iter().any(|p| below(p, key))
}

#[test]
fn every_command_prints_the_keys_docs_json_md_lists() {
    let text = std::fs::read_to_string(root().join("docs/json.md")).unwrap();
    let all = sections(&text);
    let report = all
        .iter()
        .find(|s| s.name == "analyze")
        .expect("the analyze section (the loop report)")
        .keys
        .clone();
    let dir = tempfile::tempdir().unwrap();
    let mut commands = BTreeSet::new();
    for s in &all {
        assert!(!s.runs.is_empty(), "section {}: no Runs: line", s.name);
        commands.insert(s.name.split_whitespace().next().unwrap().to_string());
        let mut documented = s.keys.clone();
        for r in &s.reports {
            documented.extend(report.iter().map(|k| format!("{r}.{k}")));
        }
        let (mut printed, mut empty) = (BTreeSet::new(), BTreeSet::new());
        for run in &s.setup {
            let run = run.replace("{dir}", dir.path().to_str().unwrap());
            ok_at_root(&run.split_whitespace().collect::<Vec<_>>());
        }
        for run in &s.runs {
            let run = run.replace("{dir}", dir.path().to_str().unwrap());
            let args: Vec<&str> = run.split_whitespace().collect();
            let out = ok_at_root(&args);
            let v: Value = serde_json::from_slice(&out.stdout)
                .unwrap_or_else(|e| panic!("piezoctl {run}: not one JSON value: {e}"));
            keys(&v, "", &mut printed, &mut empty);
            let mut found = Vec::new();
            debug_names(&v, "", &mut found);
            assert!(found.is_empty(), "piezoctl {run}: Rust names {found:?}");
        }
        let undocumented: Vec<&String> = printed
            .iter()
            .filter(|k| !documented.contains(*k) && !documented.iter().any(|d| below(d, k)))
            .collect();
        assert!(
            undocumented.is_empty(),
            "{}: keys printed but not in docs/json.md: {undocumented:?}",
            s.name
        );
        let missing: Vec<&String> = documented
            .iter()
            .filter(|k| !covered(k, &printed, &empty))
            .collect();
        assert!(
            missing.is_empty(),
            "{}: keys in docs/json.md that no run prints: {missing:?}",
            s.name
        );
    }
    // Every command has its section (completions and man too: their text in JSON).
    let help = String::from_utf8(ok_at_root(&["--help"]).stdout).unwrap();
    let listed: Vec<&str> = help
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.is_empty() || l.starts_with("  "))
        .filter(|l| l.len() > 2 && !l[2..].starts_with(' '))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .collect();
    for c in listed {
        assert!(
            commands.contains(c),
            "docs/json.md has no section for `{c}`"
        );
    }
}
