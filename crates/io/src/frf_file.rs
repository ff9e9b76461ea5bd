//! Frequency-response CSV files: a header `f_hz,re,im` (optionally `,coherence`), one
//! row per frequency, `#` comments allowed. `piezoctl identify --frf-out` writes them
//! and `piezoctl analyze --frf` / `tune --method ms --frf` read them.

use std::io::Write;
use std::path::Path;

use num_complex::Complex64;
use plant::Frf;

use crate::atomic::write_atomic;
use crate::csv_in::read_table_rows;
use crate::error::{Error, Result};

/// Read a frequency response CSV (`f_hz,re,im[,coherence]`, columns in any order) by
/// the one CSV reader's rules ([`crate::csv_in`]).
pub fn read_frf(path: &Path) -> Result<Frf> {
    let table = read_table_rows(path, 1)?;
    let header = |_| Error::Csv {
        path: path.to_path_buf(),
        row: None,
        message: format!(
            "expected a header with columns f_hz, re, im (and optionally coherence), found {}",
            table.headers.join(", ")
        ),
    };
    let cf = table.column(&["f_hz"]).map_err(header)?;
    let cr = table.column(&["re"]).map_err(header)?;
    let ci = table.column(&["im"]).map_err(header)?;
    let cc = table.column(&["coherence"]).ok();
    check_values(&table, path, [cf, cr, ci], cc)?;
    let col = |j: usize| table.columns[j].clone();
    let h = col(cr)
        .into_iter()
        .zip(col(ci))
        .map(|(re, im)| Complex64::new(re, im))
        .collect();
    Frf::new(col(cf), h, cc.map(col)).map_err(|e| Error::Csv {
        path: path.to_path_buf(),
        row: None,
        message: e.to_string(),
    })
}

/// The largest response magnitude accepted, 1e12 (in the model's units).
pub const MAX_FRF_MAGNITUDE: f64 = 1e12;

/// Every number of the table where it is read: frequencies finite, positive and at most
/// 1 GHz, responses finite and at most [`MAX_FRF_MAGNITUDE`], coherences in [0, 1];
/// the message names the line and the column.
/// A column, what its numbers must be, and the test.
type Check = (usize, &'static str, fn(f64) -> bool);

fn check_values(
    table: &crate::csv_in::Table,
    path: &Path,
    [cf, cr, ci]: [usize; 3],
    cc: Option<usize>,
) -> Result<()> {
    let checks: [Check; 3] = [
        (cf, "a frequency above 0 and at most 1 GHz", |v| {
            v > 0.0 && v <= 1e9
        }),
        (cr, "a finite number of magnitude at most 1e12", |v| {
            v.abs() <= MAX_FRF_MAGNITUDE
        }),
        (ci, "a finite number of magnitude at most 1e12", |v| {
            v.abs() <= MAX_FRF_MAGNITUDE
        }),
    ];
    let coh = cc.map(|j| {
        (
            j,
            "a coherence from 0 to 1",
            (|v| (0.0..=1.0).contains(&v)) as fn(f64) -> bool,
        )
    });
    for (j, want, ok) in checks.into_iter().chain(coh) {
        if let Some(i) = table.columns[j].iter().position(|&v| !ok(v)) {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                row: table.lines.get(i).copied(),
                message: format!(
                    "column {}: {} is not {want}",
                    table.headers[j], table.columns[j][i]
                ),
            });
        }
    }
    Ok(())
}

/// Write `frf` as CSV to `w` (numbers in Rust's shortest round-trip form).
pub fn write_frf_to(w: &mut dyn Write, frf: &Frf) -> std::io::Result<()> {
    let coh = frf.coherence.as_deref();
    writeln!(
        w,
        "f_hz,re,im{}",
        if coh.is_some() { ",coherence" } else { "" }
    )?;
    for (i, (f, h)) in frf.f_hz.iter().zip(&frf.h).enumerate() {
        match coh {
            Some(c) => writeln!(w, "{f},{},{},{}", h.re, h.im, c[i])?,
            None => writeln!(w, "{f},{},{}", h.re, h.im)?,
        }
    }
    Ok(())
}

/// Write `frf` to `path` atomically, refusing to overwrite any of `inputs`.
pub fn write_frf(path: &Path, inputs: &[&Path], frf: &Frf) -> Result<()> {
    write_atomic(path, inputs, |w| Ok(write_frf_to(w, frf)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_frf_reads_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("frf.csv");
        let frf = Frf::new(
            vec![10.0, 20.5, 1e4 / 3.0],
            vec![
                Complex64::new(-0.1, 0.2),
                Complex64::new(1e-9, -3.0),
                Complex64::new(0.1 + 0.2, -1.0 / 7.0),
            ],
            Some(vec![0.9, 0.99, 1.0 / 3.0]),
        )
        .unwrap();
        write_frf(&p, &[], &frf).unwrap();
        assert_eq!(read_frf(&p).unwrap(), frf);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(
            text.starts_with("f_hz,re,im,coherence\n10,-0.1,0.2,0.9\n"),
            "{text}"
        );
    }

    #[test]
    fn numbers_out_of_range_are_refused_with_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("frf.csv");
        for (row, want) in [
            ("1e400,1,0", "line 3: column f_hz: inf is not a frequency"),
            ("-5,1,0", "line 3: column f_hz: -5 is not a frequency"),
            ("20,NaN,0", "line 3: column re: NaN is not a finite number"),
            (
                "20,1,1e13",
                "line 3: column im: 10000000000000 is not a finite",
            ),
        ] {
            std::fs::write(&p, format!("f_hz,re,im\n10,1,0\n{row}\n")).unwrap();
            let e = read_frf(&p).unwrap_err().to_string();
            assert!(e.contains(want), "{row}: {e}");
        }
        std::fs::write(&p, "f_hz,re,im,coherence\n10,1,0,1.5\n").unwrap();
        let e = read_frf(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 2: column coherence: 1.5 is not a coherence"),
            "{e}"
        );
    }

    #[test]
    fn a_missing_column_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("frf.csv");
        std::fs::write(&p, "f_hz,re\n1,2\n").unwrap();
        let e = read_frf(&p).unwrap_err().to_string();
        assert!(
            e.contains("expected a header with columns f_hz, re, im")
                && e.contains("found f_hz, re"),
            "{e}"
        );
    }
}
