//! The one CSV reader: every CSV input (records, `simulate --reference` and `--input`)
//! is read by [`read_table`] with the same rules.
//!
//! - A header line of names, each with its unit where it has one: `position_um`,
//!   `position [um]` or `position (um)` ([`name_unit`]).
//! - Lines starting with `#` and lines of blanks are skipped; cells are trimmed.
//! - Every row has as many fields as the header, and every cell is a number.
//! - A time column is `time_s`, `time` or `t`, in its header's unit (s, ms, us or ns;
//!   seconds without one); it is returned in seconds.
//!
//! Errors name the file, the line (the file's own line number, comments counted) and
//! the column. What a caller then asks of the table differs by use: a record needs
//! uniform time stamps ([`crate::record::read_csv`]), a reference or input signal
//! only increasing ones, since it is held between its samples ([`read_column`]).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// A CSV file, read: its header, and its columns as numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The file.
    pub path: PathBuf,
    /// The header's cells, as written (trimmed).
    pub headers: Vec<String>,
    /// One vector per header cell; a time column is in seconds.
    pub columns: Vec<Vec<f64>>,
    /// The file's line number of each row.
    pub lines: Vec<u64>,
    /// Index of the time column, if there is one.
    pub time: Option<usize>,
}

/// Split a header like `position_um`, `position [um]` or `position (um)` into name and
/// unit; a bare name has no unit. The `_unit` form keeps its suffix in the name.
pub fn name_unit(h: &str) -> (String, Option<String>) {
    let h = h.trim();
    for (open, close) in [('[', ']'), ('(', ')')] {
        if let (Some(a), true) = (h.find(open), h.ends_with(close)) {
            return (
                h[..a].trim().to_string(),
                Some(h[a + 1..h.len() - 1].trim().to_string()),
            );
        }
    }
    if let Some((_, u)) = h.rsplit_once('_') {
        // A lower-case suffix (`voltage_v`) names the unit in its usual spelling.
        const UNITS: [&str; 11] = ["s", "um", "nm", "mm", "m", "V", "mV", "kV", "Hz", "A", "mA"];
        if let Some(unit) = UNITS.iter().find(|c| c.eq_ignore_ascii_case(u)) {
            return (h.to_string(), Some(unit.to_string()));
        }
    }
    (h.to_string(), None)
}

/// Seconds per unit of a time column's header unit (`time_s`, `time [ms]`, `t (us)`);
/// a bare `time` or `t` is in seconds.
pub fn time_scale_s(unit: Option<&str>) -> Option<f64> {
    match unit {
        None | Some("s" | "sec") => Some(1.0),
        Some("ms") => Some(1e-3),
        Some("us" | "µs" | "μs") => Some(1e-6),
        Some("ns") => Some(1e-9),
        Some(_) => None,
    }
}

/// Whether header cell `h` is a time column.
fn is_time(h: &str) -> bool {
    let n = name_unit(h).0.to_ascii_lowercase();
    n == "time_s" || n == "time" || n == "t"
}

/// Read a CSV file by the rules above. It needs at least two rows.
pub fn read_table(path: &Path) -> Result<Table> {
    read_table_rows(path, 2)
}

/// [`read_table`] with at least `min_rows` rows (a table of frequencies may have one).
pub fn read_table_rows(path: &Path, min_rows: usize) -> Result<Table> {
    let bytes = std::fs::read(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let syntax = |what: String| {
        move |source| Error::CsvSyntax {
            path: path.to_path_buf(),
            what,
            source,
        }
    };
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(&bytes[..]);
    let headers: Vec<String> = rdr
        .headers()
        .map_err(syntax("cannot read the header line".into()))?
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); headers.len()];
    let mut lines = Vec::new();
    // The file's own line numbers, comment and blank lines counted (the CSV parser's
    // positions leave comments out); a number cannot span lines, so row k is the k-th
    // line after the header that is neither.
    let mut file_lines = bytes
        .split(|&b| b == b'\n')
        .enumerate()
        .filter(|(_, l)| !l.trim_ascii().is_empty() && !l.starts_with(b"#"))
        .map(|(i, _)| i as u64 + 1)
        .skip(1);
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(syntax(format!("malformed line {}", i + 2)))?;
        if rec.len() == 1 && rec[0].is_empty() {
            continue; // a line of blanks
        }
        let line = file_lines
            .next()
            .unwrap_or_else(|| rec.position().map_or(i as u64 + 2, |p| p.line()));
        let row_err = |message: String| Error::Csv {
            path: path.to_path_buf(),
            row: Some(line),
            message,
        };
        if rec.len() != headers.len() {
            return Err(row_err(format!(
                "{} fields, the header has {}",
                rec.len(),
                headers.len()
            )));
        }
        for (j, cell) in rec.iter().enumerate() {
            let v: f64 = cell.parse().map_err(|_| {
                row_err(format!("`{cell}` in column {} is not a number", headers[j]))
            })?;
            columns[j].push(v);
        }
        lines.push(line);
    }
    let n = lines.len();
    if n < min_rows {
        return Err(Error::Csv {
            path: path.to_path_buf(),
            row: None,
            message: match min_rows {
                2 => format!("needs at least two samples, found {n}"),
                _ => format!("needs at least {min_rows} rows, found {n}"),
            },
        });
    }
    let time = headers.iter().position(|h| is_time(h));
    if let Some(tc) = time {
        let unit = name_unit(&headers[tc]).1;
        let Some(scale) = time_scale_s(unit.as_deref()) else {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                row: None,
                message: format!(
                    "time column {} is in `{}`: expected s, ms, us or ns (seconds when it \
                     has no unit)",
                    headers[tc],
                    unit.unwrap_or_default()
                ),
            });
        };
        if scale != 1.0 {
            for v in columns[tc].iter_mut() {
                *v *= scale;
            }
        }
    }
    Ok(Table {
        path: path.to_path_buf(),
        headers,
        columns,
        lines,
        time,
    })
}

impl Table {
    fn err(&self, row: Option<usize>, message: String) -> Error {
        Error::Csv {
            path: self.path.clone(),
            row: row.map(|k| self.lines[k]),
            message,
        }
    }

    /// The column `wanted` names, as `{name}_{unit}` (`reference_um`): written so, or
    /// as `{name} [{unit}]` / `{name} ({unit})`.
    pub fn column(&self, wanted: &[&str]) -> Result<usize> {
        let matches = |h: &str, w: &str| {
            if h == w {
                return true;
            }
            let (name, unit) = name_unit(h);
            match (w.rsplit_once('_'), unit) {
                (Some((base, wu)), Some(u)) => name == base && u.eq_ignore_ascii_case(wu),
                _ => false,
            }
        };
        self.headers
            .iter()
            .position(|h| wanted.iter().any(|w| matches(h, w)))
            .ok_or_else(|| {
                self.err(
                    None,
                    format!(
                        "no column named {} (found: {})",
                        wanted.join(" or "),
                        self.headers.join(", ")
                    ),
                )
            })
    }

    /// Check that every value of column `j` is finite.
    fn finite(&self, j: usize) -> Result<()> {
        match self.columns[j].iter().position(|v| !v.is_finite()) {
            Some(k) => Err(self.err(
                Some(k),
                format!(
                    "{} in column {} is not finite",
                    self.columns[j][k], self.headers[j]
                ),
            )),
            None => Ok(()),
        }
    }
}

/// A sampled signal read from a file: times that increase, not necessarily uniformly.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Sample times (s).
    pub t_s: Vec<f64>,
    /// Values.
    pub values: Vec<f64>,
}

/// Read the time column and the column `wanted` names (see [`Table::column`]) from
/// `path`. Times must be finite and strictly increasing, values finite.
pub fn read_column(path: &Path, wanted: &[&str]) -> Result<Column> {
    let table = read_table(path)?;
    let t_col = table.time.ok_or_else(|| {
        table.err(
            None,
            format!(
                "no time column (time_s) in the header (found: {})",
                table.headers.join(", ")
            ),
        )
    })?;
    let v_col = table.column(wanted)?;
    table.finite(t_col)?;
    table.finite(v_col)?;
    let t = &table.columns[t_col];
    if let Some(k) = (1..t.len()).find(|&k| !(t[k] > t[k - 1])) {
        return Err(table.err(
            Some(k),
            format!(
                "time {} s does not increase (previous {} s)",
                t[k],
                t[k - 1]
            ),
        ));
    }
    let mut table = table;
    Ok(Column {
        t_s: std::mem::take(&mut table.columns[t_col]),
        values: std::mem::take(&mut table.columns[v_col]),
    })
}

/// Resample a column at `n` instants `k * ts_s` by holding the last sample (ZOH), after
/// checking the record covers them.
pub fn hold_resample(col: &Column, ts_s: f64, n: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for k in 0..n {
        let t = col.t_s[0] + k as f64 * ts_s;
        while j + 1 < col.t_s.len() && col.t_s[j + 1] <= t + 1e-12 * ts_s.max(1e-30) {
            j += 1;
        }
        out.push(col.values[j]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn header_units_in_their_usual_spelling() {
        let u = |h: &str| name_unit(h);
        assert_eq!(u("voltage_v"), ("voltage_v".into(), Some("V".into())));
        assert_eq!(u("output_um"), ("output_um".into(), Some("um".into())));
        assert_eq!(u("f_HZ"), ("f_HZ".into(), Some("Hz".into())));
        assert_eq!(u("position [um]"), ("position".into(), Some("um".into())));
        assert_eq!(u("drive (mV)"), ("drive".into(), Some("mV".into())));
        assert_eq!(u("sample_index"), ("sample_index".into(), None));
    }

    #[test]
    fn time_column_units() {
        assert_eq!(time_scale_s(None), Some(1.0));
        assert_eq!(time_scale_s(Some("ms")), Some(1e-3));
        assert_eq!(time_scale_s(Some("µs")), Some(1e-6));
        assert_eq!(time_scale_s(Some("ns")), Some(1e-9));
        assert_eq!(time_scale_s(Some("min")), None);
    }

    #[test]
    fn signal_columns_hold_between_increasing_times_in_their_unit() {
        let dir = tempfile::tempdir().unwrap();
        // Breakpoints, not uniform; time in ms; the column with its unit in brackets;
        // a comment line before the header.
        let p = file(
            &dir,
            "r.csv",
            "# a step profile\ntime [ms],reference [um]\n0,0\n1,0.5\n10,0.5\n",
        );
        let c = read_column(&p, &["reference_um"]).unwrap();
        assert_eq!(c.t_s, [0.0, 1e-3, 1e-2]);
        assert_eq!(c.values, [0.0, 0.5, 0.5]);
        assert_eq!(
            hold_resample(&c, 0.5e-3, 5),
            [0.0, 0.0, 0.5, 0.5, 0.5],
            "held from t = 1 ms"
        );
        let e = |text: &str| {
            read_column(&file(&dir, "e.csv", text), &["voltage_v"])
                .unwrap_err()
                .to_string()
        };
        let msg = e("time_s,voltage_v\n0,0\n0.001,nan\n");
        assert!(
            msg.ends_with("e.csv, line 3: NaN in column voltage_v is not finite"),
            "{msg}"
        );
        let msg = e("time_s,volts\n0,0\n0.001,1\n");
        assert!(
            msg.contains("no column named voltage_v (found: time_s, volts)"),
            "{msg}"
        );
        let msg = e("time_s,voltage_v\n0,0\n0,1\n");
        assert!(msg.contains("line 3: time 0 s does not increase"), "{msg}");
        let msg = e("voltage_v\n0\n1\n");
        assert!(msg.contains("no time column"), "{msg}");
        let msg = e("time_s,voltage_v\n0,0\n# note\n0.001,1,2\n");
        assert!(
            msg.contains("e.csv, line 4: 3 fields, the header has 2"),
            "{msg}"
        );
        let msg = e("time_s,voltage_v\n0,0\n   \n0.001,one\n");
        assert!(
            msg.contains("line 4: `one` in column voltage_v is not a number"),
            "{msg}"
        );
        let msg = e("time_s,voltage_v\n0,0\n");
        assert!(msg.contains("needs at least two samples, found 1"), "{msg}");
    }
}
