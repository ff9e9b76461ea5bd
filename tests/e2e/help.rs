//! `--help` of every command shows examples (issue 12 item 6) that are real: each one is
//! run here, in the order of a workflow, and the README gives the same ones; the exit
//! status is documented (item 10); completions and man pages come from the definitions
//! (item 7).

use std::process::Command;

use crate::common::{ok, root, run};

/// The commands in the order their examples build on each other.
const WORKFLOW: [&str; 16] = [
    "excite",
    "simulate",
    "identify",
    "compare",
    "hysteresis",
    "compensate",
    "tune",
    "analyze",
    "noise",
    "hybas",
    "budget",
    "scan",
    "export",
    "reproduce",
    "completions",
    "man",
];

/// The example invocations of `piezoctl CMD --help`.
fn examples(cmd: &str) -> Vec<String> {
    let help = String::from_utf8(ok(&[cmd, "--help"]).stdout).unwrap();
    let ex = help
        .split("Examples:")
        .nth(1)
        .unwrap_or_else(|| panic!("{cmd}: no examples in --help"));
    assert!(
        help.contains("Exit status: 0 success, 2 bad input or usage, 3"),
        "{cmd}: {help}"
    );
    ex.lines()
        .map(str::trim)
        .filter(|l| l.starts_with("piezoctl "))
        .map(String::from)
        .collect()
}

#[test]
fn every_command_has_examples_and_the_readme_gives_them() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    for cmd in WORKFLOW {
        let ex = examples(cmd);
        assert!(ex.len() >= 2, "{cmd}: {ex:?}");
        for e in &ex {
            let own = *e == format!("piezoctl {cmd}") || e.starts_with(&format!("piezoctl {cmd} "));
            // noise's first example makes its record with simulate.
            assert!(own || cmd == "noise", "{cmd}: {e}");
            assert!(
                readme.contains(e.as_str()),
                "README lacks the example `{e}`"
            );
        }
    }
    let top = String::from_utf8(ok(&["--help"]).stdout).unwrap();
    for code in [
        "0  success",
        "2  bad input or usage",
        "3  the work ran but its result failed",
    ] {
        assert!(top.contains(code), "{top}");
        assert!(
            readme.contains(&format!("| {} |", &code[..1])),
            "README lacks exit code {code}"
        );
    }
    assert!(readme.contains("cargo install --path crates/cli"));
}

/// Every example runs and succeeds, in a fresh directory that holds `data/`, one after
/// the other (the later ones read what the earlier ones wrote), through `sh` for the
/// redirections, with $HOME in that directory. `reproduce` is left to its own tests
/// (tests/e2e/reproduce.rs): its full run is minutes long.
#[cfg(unix)]
#[test]
fn every_example_runs() {
    let dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(root().join("data"), dir.path().join("data")).unwrap();
    for d in [
        ".local/share/bash-completion/completions",
        ".zfunc",
        ".config/fish/completions",
        ".local/share/man/man1",
    ] {
        std::fs::create_dir_all(dir.path().join(d)).unwrap();
    }
    let bin = std::path::Path::new(env!("CARGO_BIN_EXE_piezoctl"))
        .parent()
        .unwrap()
        .to_path_buf();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    for cmd in WORKFLOW.iter().filter(|c| **c != "reproduce") {
        for e in examples(cmd) {
            let out = Command::new("sh")
                .args(["-c", &e])
                .current_dir(dir.path())
                .env("PATH", &path)
                .env("HOME", dir.path())
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "`{e}` failed: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
    for f in [
        "chirp.mcap",
        "rec.mcap",
        "model.toml",
        "bode.png",
        "zn.toml",
        "loop.png",
        "study.svg",
    ] {
        assert!(dir.path().join(f).is_file(), "{f} not written");
    }
    let bash = std::fs::read_to_string(
        dir.path()
            .join(".local/share/bash-completion/completions/piezoctl"),
    )
    .unwrap();
    assert!(
        bash.contains("_piezoctl()") && bash.contains("--thesis-variant"),
        "bash completion"
    );
    let man = std::fs::read_to_string(dir.path().join("piezoctl.1")).unwrap();
    assert!(
        man.starts_with(".ie") && man.contains(".TH piezoctl 1"),
        "{}",
        &man[..200]
    );
    let tune =
        std::fs::read_to_string(dir.path().join(".local/share/man/man1/piezoctl-tune.1")).unwrap();
    assert!(
        tune.contains("thesis\\-variant"),
        "piezoctl-tune.1 documents the flags"
    );
}

#[test]
fn completions_and_man_refuse_what_they_cannot_do() {
    let out = run(&["completions", "tcsh"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("tcsh"));
    let out = run(&["man", "--dir", "/nonexistent/man1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("--dir /nonexistent/man1: not an existing directory")
    );
}
