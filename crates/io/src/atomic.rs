//! Atomic output files: write to a temporary file beside the target, then rename.
//!
//! A reader never sees a partly written file, and a failed write leaves no file behind
//! (the temporary file is removed when it is dropped).
//!
//! # Several outputs, all or nothing
//!
//! Inside a [`Batch`] (the binary opens one around every command), a finished output is
//! not renamed into place at once: it waits, complete, in its temporary file, and
//! [`Batch::commit`] renames them all once the command has succeeded. A command that
//! fails half-way (its plot cannot be written after its trace was) leaves none of its
//! outputs; dropping the batch removes the waiting temporaries.
//!
//! # Temporaries and signals
//!
//! Temporaries are named `.piezoctl-<pid>-XXXXXX.tmp` (or with the output's extension)
//! in the output's directory, and every live one is listed here: on SIGINT or SIGTERM
//! the binary calls [`remove_temporaries`] before it exits. A run killed by SIGKILL
//! cannot clean up: its temporary stays, and the next run that writes into the same
//! directory removes the temporaries of processes that no longer exist (by the pid in
//! the name, on systems with `/proc`; elsewhere, those more than a day old).

use std::collections::BTreeSet;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::thread::ThreadId;

use crate::error::{BoxError, Error, Result};

/// The live temporaries, the finished outputs waiting for their batch, and the
/// directories already swept of stale temporaries.
struct State {
    live: BTreeSet<PathBuf>,
    /// The open batch: the thread that opened it, and its waiting outputs.
    batch: Option<(ThreadId, Vec<(tempfile::TempPath, PathBuf)>)>,
    swept: BTreeSet<PathBuf>,
}

static STATE: Mutex<State> = Mutex::new(State {
    live: BTreeSet::new(),
    batch: None,
    swept: BTreeSet::new(),
});

fn state() -> std::sync::MutexGuard<'static, State> {
    STATE.lock().unwrap_or_else(|p| p.into_inner())
}

/// Remove every temporary this process has open or waiting (for a signal handler that
/// runs in an ordinary thread, before the process exits).
pub fn remove_temporaries() {
    let mut st = state();
    for p in std::mem::take(&mut st.live) {
        let _ = std::fs::remove_file(p);
    }
    if let Some((_, waiting)) = st.batch.as_mut() {
        waiting.clear();
    }
}

/// The temporaries of this process that exist now (live or waiting), for tests.
pub fn temporaries() -> Vec<PathBuf> {
    let st = state();
    let waiting = st
        .batch
        .iter()
        .flat_map(|(_, w)| w)
        .map(|(t, _)| t.to_path_buf());
    st.live.iter().cloned().chain(waiting).collect()
}

/// Several outputs, renamed into place together by [`Batch::commit`] (see the module
/// documentation). One batch at a time per process; it holds the outputs written by
/// the thread that opened it.
#[derive(Debug)]
#[must_use = "a batch that is dropped removes its outputs"]
pub struct Batch(());

impl Batch {
    /// Open the batch: from now on, finished outputs wait for [`Batch::commit`].
    pub fn begin() -> Batch {
        state().batch = Some((std::thread::current().id(), Vec::new()));
        Batch(())
    }

    /// Rename every waiting output into place, in the order they were written.
    pub fn commit(self) -> Result<()> {
        let waiting = state().batch.take().map(|(_, w)| w).unwrap_or_default();
        for (tmp, target) in waiting {
            tmp.persist(&target).map_err(|e| Error::PersistPath {
                path: target.clone(),
                source: e.error,
            })?;
        }
        Ok(())
    }
}

impl Drop for Batch {
    fn drop(&mut self) {
        // Outside the lock: removing the files may take a moment.
        let waiting = state().batch.take();
        drop(waiting);
    }
}

/// A temporary file being written, listed as live until it is finished or dropped.
struct Live(Option<tempfile::NamedTempFile>);

impl Live {
    fn file(&self) -> &tempfile::NamedTempFile {
        self.0.as_ref().expect("a live temporary until finished")
    }

    fn path(&self) -> &Path {
        self.file().path()
    }

    /// Rename to `target` now, or keep for the open batch.
    fn finish(mut self, target: &Path) -> Result<()> {
        let tmp = self.0.take().expect("finished once");
        set_mode(tmp.path(), target);
        let mut st = state();
        st.live.remove(tmp.path());
        let me = std::thread::current().id();
        match st.batch.as_mut().filter(|(owner, _)| *owner == me) {
            Some((_, waiting)) => {
                waiting.push((tmp.into_temp_path(), target.to_path_buf()));
                Ok(())
            }
            None => {
                drop(st);
                tmp.persist(target)
                    .map(|_| ())
                    .map_err(|source| Error::Persist {
                        path: target.to_path_buf(),
                        source,
                    })
            }
        }
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        if let Some(t) = &self.0 {
            state().live.remove(t.path());
        }
    }
}

/// A new live temporary in `dir` with `suffix`, for the output `path`; first, once per
/// directory, the stale temporaries of killed runs are removed.
fn temporary(dir: &Path, suffix: &str, path: &Path) -> Result<Live> {
    sweep(dir);
    let mut st = state();
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".piezoctl-{}-", std::process::id()))
        .suffix(suffix)
        .tempfile_in(dir)
        .map_err(|source| not_writable(format!("cannot write {}", path.display()), dir, source))?;
    st.live.insert(tmp.path().to_path_buf());
    Ok(Live(Some(tmp)))
}

/// Remove from `dir` the temporaries that runs killed before they could clean up left:
/// `.piezoctl-<pid>-*` of a pid that no process has (with `/proc`), or any
/// `.piezoctl-*` temporary more than a day old (without).
fn sweep(dir: &Path) {
    let key = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    if !state().swept.insert(key) {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let proc = Path::new("/proc/self").exists();
    let me = std::process::id();
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(".piezoctl-")) else {
            continue;
        };
        let pid = rest.split('-').next().and_then(|p| p.parse::<u32>().ok());
        let stale = match pid {
            Some(p) if proc => p != me && !Path::new("/proc").join(p.to_string()).exists(),
            _ => e
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age.as_secs() > 24 * 3600),
        };
        if stale && e.file_type().is_ok_and(|t| t.is_file()) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Write `path` atomically: `fill` writes the whole content into a buffered writer;
/// only if it succeeds is the temporary file renamed over `path` (at once, or when the
/// open [`Batch`] is committed).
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
    let tmp = temporary(dir, ".tmp", path)?;
    {
        let mut w = BufWriter::new(tmp.file().as_file());
        let written = fill(&mut w).and_then(|()| w.flush().map_err(BoxError::from));
        written.map_err(|source| Error::Write {
            path: path.to_path_buf(),
            source,
        })?;
    }
    tmp.finish(path)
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
    if path.is_dir() {
        return Err(Error::OutputIsDirectory {
            output: what.to_string(),
        });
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
    let dir = target_dir(path, &[], &path.display().to_string())?;
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = temporary(dir, &ext, path)?;
    fill(tmp.path()).map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })?;
    tmp.finish(path)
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

    #[test]
    fn a_directory_named_as_the_output_is_refused_before_any_work() {
        let dir = tempfile::tempdir().unwrap();
        let e = check_output(dir.path(), "-o", &[""], &[]).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("is a directory: name a file to write"),
            "{e}"
        );
        let sub = dir.path().join("out.csv");
        std::fs::create_dir(&sub).unwrap();
        let e = check_output(&sub, "-o", &["csv"], &[]).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("-o {} is a directory: name a file to write", sub.display())
        );
    }

    // Issue 11, item 6: several outputs are all or nothing.
    #[test]
    fn a_batch_renames_all_outputs_or_none_and_sweeps_stale_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.png"));
        {
            let batch = Batch::begin();
            write_atomic(&a, &[], |w| Ok(w.write_all(b"a")?)).unwrap();
            assert!(!a.exists(), "renamed only at the commit");
            let e = write_atomic_via_path(&b, |_| Err("the plot failed".into()));
            assert!(e.is_err());
            drop(batch);
        }
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "nothing left"
        );
        let batch = Batch::begin();
        write_atomic(&a, &[], |w| Ok(w.write_all(b"a")?)).unwrap();
        write_atomic_via_path(&b, |p| Ok(std::fs::write(p, b"b")?)).unwrap();
        let mine = || {
            temporaries()
                .into_iter()
                .filter(|p| p.starts_with(dir.path()))
                .count()
        };
        assert_eq!(mine(), 2);
        batch.commit().unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"a");
        assert_eq!(std::fs::read(&b).unwrap(), b"b");
        assert_eq!(mine(), 0);

        // A temporary left by a killed run (a pid no process has) is removed by the
        // next write into its directory; one of a live process is kept.
        let other = tempfile::tempdir().unwrap();
        let dead = other.path().join(".piezoctl-4194305-abcdef.tmp");
        let alive = other
            .path()
            .join(format!(".piezoctl-{}-abcdef.tmp", std::process::id()));
        std::fs::write(&dead, "x").unwrap();
        std::fs::write(&alive, "x").unwrap();
        write_atomic(&other.path().join("c.csv"), &[], |w| Ok(w.write_all(b"c")?)).unwrap();
        if Path::new("/proc/self").exists() {
            assert!(!dead.exists(), "stale temporary removed");
        }
        assert!(alive.exists(), "this process's own kept");
    }

    #[test]
    fn temporaries_are_listed_while_written_and_removed_on_request() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("slow.csv");
        let r = write_atomic(&target, &[], |w| {
            w.write_all(b"partial")?;
            let live: Vec<PathBuf> = temporaries()
                .into_iter()
                .filter(|p| p.starts_with(dir.path()))
                .collect();
            assert_eq!(live.len(), 1);
            let name = live[0].file_name().unwrap().to_string_lossy().to_string();
            assert!(
                name.starts_with(&format!(".piezoctl-{}-", std::process::id())),
                "{name}"
            );
            assert!(live[0].exists());
            Err("interrupted".into())
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
