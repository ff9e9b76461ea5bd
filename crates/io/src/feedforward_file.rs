//! Feedforward files: a voltage per controller sample with its rate, as `scan -o ..
//! --feedforward-out` writes them and `simulate --feedforward` reads them.
//!
//! ```text
//! # piezoctl feedforward
//! # rate_hz = 50000
//! # periodic = true
//! time_s,feedforward_v,reference_um
//! 0,1.25,0
//! 2e-5,1.31,0.0001
//! ```
//!
//! `rate_hz` is the controller rate the samples were computed for (a loop at another
//! rate is refused); `periodic = true` says the samples are one period, repeated over
//! a run longer than it (else the last sample is held). `time_s` is `k / rate_hz`,
//! checked. The optional `reference_um` column is the reference the feedforward was
//! computed for: `simulate --feedforward` replays it when no other reference is given. Lines starting with `#` are comments; pandas reads the file with
//! `comment="#"`.

use std::io::Write;
use std::path::Path;

use control::reference::MAX_HELD_SAMPLES;

use crate::atomic::write_atomic;
use crate::error::{Error, Result};

/// A feedforward voltage at the controller rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Feedforward {
    /// Controller rate (Hz).
    pub rate_hz: f64,
    /// Whether the samples are one period of a periodic input.
    pub periodic: bool,
    /// Volts, one per controller period.
    pub voltage_v: Vec<f64>,
    /// The reference it was computed for (um), one per controller period.
    pub reference_um: Option<Vec<f64>>,
}

impl Feedforward {
    /// The samples over a run of `n` controller periods: repeated when periodic, else
    /// as they are (the loop holds the last).
    pub fn over(&self, n: usize) -> Vec<f64> {
        if self.periodic {
            let m = self.voltage_v.len();
            (0..n).map(|k| self.voltage_v[k % m]).collect()
        } else {
            self.voltage_v.clone()
        }
    }
}

fn bad(path: &Path, row: Option<usize>, message: String) -> Error {
    Error::Csv {
        path: path.to_path_buf(),
        row: row.map(|r| r as u64),
        message,
    }
}

/// Read a feedforward file.
pub fn read_feedforward(path: &Path) -> Result<Feedforward> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let (mut rate, mut periodic, mut header) = (None, None, None);
    let mut v = Vec::new();
    let mut refs = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let ln = Some(i + 1);
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        if let Some(c) = line.strip_prefix('#') {
            if let Some((k, val)) = c.split_once('=') {
                match k.trim() {
                    "rate_hz" => {
                        let r: f64 = val.trim().parse().map_err(|_| {
                            bad(
                                path,
                                ln,
                                format!("rate_hz '{}' is not a number", val.trim()),
                            )
                        })?;
                        if !(r > 0.0 && r <= 1e9) {
                            return Err(bad(path, ln, format!("rate_hz {r} must be in (0, 1e9]")));
                        }
                        rate = Some(r);
                    }
                    "periodic" => {
                        periodic = Some(match val.trim() {
                            "true" => true,
                            "false" => false,
                            o => {
                                return Err(bad(
                                    path,
                                    ln,
                                    format!("periodic '{o}': expected true or false"),
                                ));
                            }
                        })
                    }
                    _ => {}
                }
            }
            continue;
        }
        let Some(with_ref) = header else {
            header = Some(match line {
                "time_s,feedforward_v" => false,
                "time_s,feedforward_v,reference_um" => true,
                _ => {
                    return Err(bad(
                        path,
                        ln,
                        format!("header '{line}': expected time_s,feedforward_v[,reference_um]"),
                    ));
                }
            });
            continue;
        };
        let r = rate.ok_or_else(|| {
            bad(
                path,
                ln,
                "no '# rate_hz = ...' line before the samples".into(),
            )
        })?;
        if v.len() >= MAX_HELD_SAMPLES {
            return Err(bad(
                path,
                ln,
                format!("more than {MAX_HELD_SAMPLES} samples"),
            ));
        }
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() != 2 + usize::from(with_ref) {
            return Err(bad(
                path,
                ln,
                format!("'{line}': expected {} columns", 2 + usize::from(with_ref)),
            ));
        }
        let (t, u) = (cols[0], cols[1]);
        if with_ref {
            let r: f64 = cols[2].trim().parse().map_err(|_| {
                bad(
                    path,
                    ln,
                    format!("reference_um '{}' is not a number", cols[2].trim()),
                )
            })?;
            if !control::reference::reference_in_range(r) {
                return Err(bad(
                    path,
                    ln,
                    format!("reference_um {r}: expected a finite value of at most 1e6 um"),
                ));
            }
            refs.push(r);
        }
        let t: f64 = t
            .trim()
            .parse()
            .map_err(|_| bad(path, ln, format!("time_s '{}' is not a number", t.trim())))?;
        let u: f64 = u.trim().parse().map_err(|_| {
            bad(
                path,
                ln,
                format!("feedforward_v '{}' is not a number", u.trim()),
            )
        })?;
        if !u.is_finite() || u.abs() > 1e6 {
            return Err(bad(
                path,
                ln,
                format!("feedforward_v {u} V: expected a finite voltage of at most 1 MV"),
            ));
        }
        let k = v.len() as f64;
        if !((t * r - k).abs() <= 1e-6 * (1.0 + k)) {
            return Err(bad(
                path,
                ln,
                format!("time_s {t} is not sample {k} at {r} Hz ({} s)", k / r),
            ));
        }
        v.push(u);
    }
    let rate_hz = rate.ok_or_else(|| bad(path, None, "no '# rate_hz = ...' line".into()))?;
    if v.is_empty() {
        return Err(bad(path, None, "no samples".into()));
    }
    Ok(Feedforward {
        rate_hz,
        periodic: periodic.unwrap_or(false),
        voltage_v: v,
        reference_um: (header == Some(true)).then_some(refs),
    })
}

/// Write `ff` to `w`, with `note` as a comment line.
pub fn write_feedforward_to(
    w: &mut dyn Write,
    ff: &Feedforward,
    note: &str,
) -> std::io::Result<()> {
    writeln!(w, "# piezoctl feedforward")?;
    for l in note.lines() {
        writeln!(w, "# {l}")?;
    }
    writeln!(w, "# rate_hz = {}", ff.rate_hz)?;
    writeln!(w, "# periodic = {}", ff.periodic)?;
    match &ff.reference_um {
        Some(r) => {
            writeln!(w, "time_s,feedforward_v,reference_um")?;
            for (k, (u, r)) in ff.voltage_v.iter().zip(r).enumerate() {
                writeln!(w, "{},{u},{r}", k as f64 / ff.rate_hz)?;
            }
        }
        None => {
            writeln!(w, "time_s,feedforward_v")?;
            for (k, u) in ff.voltage_v.iter().enumerate() {
                writeln!(w, "{},{u}", k as f64 / ff.rate_hz)?;
            }
        }
    }
    Ok(())
}

/// Write `ff` to `path` atomically, refusing to overwrite any of `inputs`.
pub fn write_feedforward(
    path: &Path,
    inputs: &[&Path],
    ff: &Feedforward,
    note: &str,
) -> Result<()> {
    write_atomic(path, inputs, |w| Ok(write_feedforward_to(w, ff, note)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_feedforward_reads_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ff.csv");
        let ff = Feedforward {
            rate_hz: 50_000.0,
            periodic: true,
            voltage_v: vec![0.0, 1.0 / 3.0, -2.5e-7, 499.9],
            reference_um: None,
        };
        write_feedforward(&p, &[], &ff, "learnt by scan\nsecond line").unwrap();
        assert_eq!(read_feedforward(&p).unwrap(), ff);
        let with = Feedforward {
            reference_um: Some(vec![0.0, 0.5, 1.0, 0.5]),
            ..ff.clone()
        };
        write_feedforward(&p, &[], &with, "").unwrap();
        assert_eq!(read_feedforward(&p).unwrap(), with);
        assert_eq!(
            ff.over(6),
            vec![0.0, 1.0 / 3.0, -2.5e-7, 499.9, 0.0, 1.0 / 3.0]
        );
    }

    #[test]
    fn bad_files_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ff.csv");
        for (text, want) in [
            ("time_s,feedforward_v\n0,1\n", "rate_hz"),
            ("# rate_hz = 50000\ntime_s,volts\n0,1\n", "line 2: header"),
            (
                "# rate_hz = 50000\ntime_s,feedforward_v\n0,1\n1,2\n",
                "line 4: time_s 1 is not sample 1",
            ),
            (
                "# rate_hz = 50000\ntime_s,feedforward_v\n0,nan\n",
                "line 3: feedforward_v NaN",
            ),
            ("# rate_hz = -1\n", "line 1: rate_hz -1"),
            ("# rate_hz = 5\n# periodic = yes\n", "periodic 'yes'"),
            ("# rate_hz = 5\ntime_s,feedforward_v\n", "no samples"),
            (
                "# rate_hz = 5\ntime_s,feedforward_v,reference_um\n0,1\n",
                "line 3: '0,1': expected 3 columns",
            ),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = read_feedforward(&p).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }
}
