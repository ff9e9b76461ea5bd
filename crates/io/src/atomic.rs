//! Atomic output files: write to a temporary file beside the target, then rename.
//!
//! A reader never sees a partly written file, and a failed write leaves no file behind
//! (the temporary file is removed when it is dropped).

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::{BoxError, Error, Result};

/// Write `path` atomically: `fill` writes the whole content into a buffered writer;
/// only if it succeeds is the temporary file renamed over `path`.
///
/// Refuses to write over any of `inputs` (the files the command read).
///
/// `fill` may fail with any error ([`BoxError`]: the binary's `anyhow` errors, I/O and
/// CSV errors convert with `?`); it becomes the cause of [`Error::Write`].
pub fn write_atomic<F>(path: &Path, inputs: &[&Path], fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<(), BoxError>,
{
    let dir = target_dir(path, inputs, &format!("output file {}", path.display()))?;
    let tmp = tempfile::Builder::new()
        .prefix(".piezoctl-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|source| not_writable(format!("cannot write {}", path.display()), dir, source))?;
    {
        let mut w = BufWriter::new(tmp.as_file());
        let written = fill(&mut w).and_then(|()| w.flush().map_err(BoxError::from));
        written.map_err(|source| Error::Write {
            path: path.to_path_buf(),
            source,
        })?;
    }
    set_mode(tmp.path(), path);
    tmp.persist(path).map_err(|source| Error::Persist {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(())
}

/// Temporary files are created private (0600); give the output the mode of the file it
/// replaces, or the usual 0644 for a new file.
fn set_mode(tmp: &Path, target: &Path) {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(target)
            .map(|m| m.permissions().mode() & 0o7777)
            .unwrap_or(0o644);
        let _ = std::fs::set_permissions(tmp, std::fs::Permissions::from_mode(mode));
    }
    #[cfg(not(unix))]
    let _ = (tmp, target);
}

/// Check, before any work is done, that `path` can be written as the output of `flag`:
/// its extension is one of `exts`, it is none of `inputs`, and its directory exists and
/// takes a new file. A command that checks all its outputs first never fails half-way
/// through writing them for a reason it could have seen at the start.
pub fn check_output(path: &Path, flag: &str, exts: &[&str], inputs: &[&Path]) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if !exts.contains(&ext.as_str()) {
        let want: Vec<String> = exts.iter().map(|e| format!(".{e}")).collect();
        return Err(Error::OutputExtension {
            output: format!("{flag} {}", path.display()),
            ext,
            expected: want.join(" or "),
        });
    }
    let dir = target_dir(path, inputs, &format!("{flag} {}", path.display()))?;
    tempfile::Builder::new()
        .prefix(".piezoctl-")
        .tempfile_in(dir)
        .map_err(|source| not_writable(format!("{flag} {}", path.display()), dir, source))?;
    Ok(())
}

fn not_writable(what: String, dir: &Path, source: std::io::Error) -> Error {
    Error::NotWritable {
        what,
        dir: dir.to_path_buf(),
        source,
    }
}

/// The directory `path` goes into, checked to exist, with `path` checked to be none of
/// `inputs`; `what` names the output in the messages.
fn target_dir<'a>(path: &'a Path, inputs: &[&Path], what: &str) -> Result<&'a Path> {
    for input in inputs {
        if same_file(path, input) {
            return Err(Error::OutputIsInput {
                output: what.to_string(),
            });
        }
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::NoDirectory {
            output: what.to_string(),
            dir: dir.to_path_buf(),
        });
    }
    Ok(dir)
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Write `path` atomically from a closure that renders into a temporary *path*
/// (for libraries such as plotters that want a file name, not a writer).
/// The temporary path keeps the extension of `path` so that format detection works.
pub fn write_atomic_via_path<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&Path) -> Result<(), BoxError>,
{
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::NoDirectory {
            output: path.display().to_string(),
            dir: dir.to_path_buf(),
        });
    }
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = tempfile::Builder::new()
        .prefix(".piezoctl-")
        .suffix(&ext)
        .tempfile_in(dir)
        .map_err(|source| not_writable(format!("cannot write {}", path.display()), dir, source))?;
    let tmp_path = tmp.path().to_path_buf();
    fill(&tmp_path).map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })?;
    set_mode(&tmp_path, path);
    tmp.persist(path).map_err(|source| Error::Persist {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_fill_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        let r = write_atomic(&target, &[], |w| {
            w.write_all(b"partial")?;
            Err("boom".into())
        });
        assert!(r.is_err());
        assert!(!target.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn a_failed_fill_is_the_cause_of_while_writing() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.toml");
        let inner = Error::NoModel;
        let e = write_atomic(&target, &[], |_| Err(inner.into())).unwrap_err();
        assert!(matches!(e, Error::Write { .. }), "{e:?}");
        assert_eq!(e.to_string(), format!("while writing {}", target.display()));
        let cause = std::error::Error::source(&e).expect("the fill's error");
        assert_eq!(cause.to_string(), "no model to write");
    }

    #[test]
    fn refuses_to_overwrite_an_input() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.csv");
        std::fs::write(&input, "x").unwrap();
        let err = write_atomic(&input, &[&input], |_| Ok(())).unwrap_err();
        assert!(err.to_string().contains("also an input"));
        assert_eq!(std::fs::read_to_string(&input).unwrap(), "x");
    }

    #[cfg(unix)]
    #[test]
    fn new_outputs_are_readable_by_others() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        write_atomic(&target, &[], |w| Ok(w.write_all(b"x")?)).unwrap();
        let mode = std::fs::metadata(&target).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o644);
    }

    #[test]
    fn missing_directory_is_named() {
        let err = write_atomic(Path::new("/nonexistent-dir/x.csv"), &[], |_| Ok(())).unwrap_err();
        assert!(err.to_string().contains("/nonexistent-dir"));
    }
}
