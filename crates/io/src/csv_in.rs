//! The one CSV reader: every CSV input (records, `simulate --reference` and `--input`,
//! frequency responses) is read by [`read_table`] with the same rules.
//!
//! - A header line of names, each with its unit where it has one: `position_um`,
//!   `position [um]` or `position (um)` ([`name_unit`]); quoted or not. A file whose
//!   first line is all numbers has no header (MATLAB `writematrix`, LabVIEW "Write To
//!   Spreadsheet File"): its columns are called `col1`, `col2`, ...
//! - Separators: `;` or a tab when the first line has them (and no more commas than
//!   one a field, as decimal commas), else `,`; or the one an Excel `sep=;` first line
//!   names. With `;` or tab separators a comma
//!   inside a number is a decimal comma (`0,5` is 0.5, as Excel writes CSV in locales
//!   that use one); with `,` separators there are no decimal commas.
//! - A UTF-8 byte-order mark is skipped; UTF-16 files are refused with a message.
//! - Lines starting with `#` and lines of blanks are skipped; cells are trimmed; empty
//!   cells after the last column (a separator ending every line) are dropped. A first
//!   column with no name holding 0, 1, 2, ... is a row index (pandas `to_csv`) and is
//!   dropped, with a note.
//! - Every row has as many fields as the header, and every cell is a number.
//! - A time column is `time`, `t` or `timestamp` (any case), in its header's unit
//!   (`time_s`, `t_s`, `time_ms`, `t [s]`, `Time (us)`: s, ms, us or ns; seconds without
//!   one), or with the unit in each cell (`0.001 sec`, as MATLAB `writetable` writes a
//!   timetable's durations). It is returned in seconds and must be finite and strictly
//!   increasing.
//! - At most [`MAX_COLUMNS`] columns, checked on the header before anything per column
//!   is allocated; messages list at most [`LIST_MAX`] column names.
//!
//! Errors name the file, the line (the file's own line number, comments counted) and
//! the column. What a caller then asks of the table differs by use: a record needs
//! uniform time stamps ([`crate::record::read_csv`]), a reference or input signal
//! only increasing ones, since it is held between its samples ([`read_column`]).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The most columns a CSV file may have (a record has a handful; a header of millions
/// of cells is a damaged or wrong file).
pub const MAX_COLUMNS: usize = 1024;

/// The most names a message lists (the rest are counted).
pub const LIST_MAX: usize = 8;

/// The most samples a held signal ([`hold_resample`]) may have: 2^26, 22 minutes at
/// 50 kHz, 512 MiB of f64.
pub const MAX_HELD_SAMPLES: usize = 1 << 26;

/// Names for a message: the first [`LIST_MAX`], then how many more.
pub fn list_names<S: AsRef<str>>(names: &[S]) -> String {
    let mut s = names
        .iter()
        .take(LIST_MAX)
        .map(|n| n.as_ref())
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > LIST_MAX {
        s.push_str(&format!(" and {} more", names.len() - LIST_MAX));
    }
    s
}

/// A CSV file, read: its header, and its columns as numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The file.
    pub path: PathBuf,
    /// The header's cells, as written (trimmed, unquoted), or `col1`, `col2`, ... for a
    /// file without a header.
    pub headers: Vec<String>,
    /// One vector per header cell; a time column is in seconds.
    pub columns: Vec<Vec<f64>>,
    /// The file's line number of each row.
    pub lines: Vec<u64>,
    /// Index of the time column, if there is one.
    pub time: Option<usize>,
    /// What was done to read the file that a report should say (a dropped index
    /// column, decimal commas, no header).
    pub notes: Vec<String>,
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
        const UNITS: [&str; 14] = [
            "s", "ms", "us", "ns", "um", "nm", "mm", "m", "V", "mV", "kV", "Hz", "A", "mA",
        ];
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
        None | Some("s" | "sec" | "secs") => Some(1.0),
        Some("ms" | "msec") => Some(1e-3),
        Some("us" | "µs" | "μs" | "usec") => Some(1e-6),
        Some("ns" | "nsec") => Some(1e-9),
        Some(_) => None,
    }
}

/// Seconds per unit of time column `h`'s header unit, or the message saying it is none
/// of s, ms, us or ns.
fn header_time_scale(h: &str) -> std::result::Result<f64, String> {
    let unit = name_unit(h).1;
    time_scale_s(unit.as_deref()).ok_or_else(|| {
        format!(
            "time column {h} is in `{}`: expected s, ms, us or ns (seconds when it has no unit)",
            unit.unwrap_or_default()
        )
    })
}

/// Whether header cell `h` is a time column: `time`, `t` or `timestamp`, any case, with
/// a unit or not (`t_s`, `time_ms`, `Time [s]`).
fn is_time(h: &str) -> bool {
    let (name, unit) = name_unit(h);
    let mut n = name.to_ascii_lowercase();
    if let Some(u) = unit {
        if let Some(base) = n.strip_suffix(&format!("_{}", u.to_ascii_lowercase())) {
            n = base.to_string();
        }
    }
    n == "time" || n == "t" || n == "timestamp"
}

/// A cell as a number: trimmed, with a decimal comma when `decimal_comma`.
fn number(cell: &str, decimal_comma: bool) -> Option<f64> {
    let c = cell.trim();
    if decimal_comma && c.contains(',') {
        c.replacen(',', ".", 1).parse().ok()
    } else {
        c.parse().ok()
    }
}

/// The value of a cell of a row (in seconds in the time column, whose header unit has
/// `scale` seconds, or whose cells carry their unit), or what is wrong with it.
fn cell_value(
    raw: &[u8],
    is_time: bool,
    scale: Option<f64>,
    decimal_comma: bool,
) -> std::result::Result<f64, (String, &'static str)> {
    let cell = std::str::from_utf8(raw).unwrap_or("");
    match number(cell, decimal_comma) {
        Some(v) if is_time => Ok(v * scale.unwrap_or(1.0)),
        Some(v) => Ok(v),
        None if is_time => time_with_unit(cell, decimal_comma)
            .ok_or_else(|| (cell.chars().take(40).collect(), "time")),
        None => {
            let shown: String = String::from_utf8_lossy(raw).chars().take(40).collect();
            Err((shown, "number"))
        }
    }
}

/// A time cell with its unit (`0.001 sec`, `2 ms`), in seconds.
fn time_with_unit(cell: &str, decimal_comma: bool) -> Option<f64> {
    let c = cell.trim();
    let split = c.find(|ch: char| ch.is_alphabetic() && ch != 'e' && ch != 'E')?;
    let scale = time_scale_s(Some(c[split..].trim()))?;
    Some(number(&c[..split], decimal_comma)? * scale)
}

/// The separator: an Excel `sep=X` first line names it; else `;` or tab when the first
/// line has them outside quotes and at most one comma a field, else `,`. With whether the first
/// line is that `sep=` line, and how many separators the first line has.
fn separator(first: &[u8]) -> (u8, bool, usize) {
    if let Some([d, ..]) = first.strip_prefix(b"sep=") {
        return (*d, true, 0);
    }
    let mut count = [0usize; 3];
    let mut quoted = false;
    for &b in first {
        match b {
            b'"' => quoted = !quoted,
            b',' if !quoted => count[0] += 1,
            b';' if !quoted => count[1] += 1,
            b'\t' if !quoted => count[2] += 1,
            _ => {}
        }
    }
    // With `;` or tab separators each number may hold one decimal comma.
    match count {
        [c, s, t] if s > 0 && s >= t && c <= s + 1 => (b';', false, s),
        [c, _, t] if t > 0 && c <= t + 1 => (b'\t', false, t),
        [c, _, _] => (b',', false, c),
    }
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
    parse_table(path, &bytes, min_rows)
}

/// [`read_table_rows`] on the file's bytes.
fn parse_table(path: &Path, bytes: &[u8], min_rows: usize) -> Result<Table> {
    let file_err = |message: String| Error::Csv {
        path: path.to_path_buf(),
        row: None,
        message,
    };
    if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
        return Err(file_err(
            "UTF-16 text (Excel's \"Unicode text\"): save it as CSV UTF-8 or plain CSV".into(),
        ));
    }
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let syntax = |what: String| {
        move |source| Error::CsvSyntax {
            path: path.to_path_buf(),
            what,
            source,
        }
    };
    // The file's own line numbers of the lines that are neither blank nor comments (the
    // CSV parser's positions leave comments out); a number cannot span lines, so row k
    // is the k-th such line.
    let mut file_lines = bytes
        .split(|&b| b == b'\n')
        .enumerate()
        .filter(|(_, l)| !l.trim_ascii().is_empty() && !l.starts_with(b"#"))
        .map(|(i, l)| (i as u64 + 1, l));
    let first = file_lines.clone().next().map_or(&b""[..], |(_, l)| l);
    let (delim, sep_line, seps) = separator(first.trim_ascii());
    // Counted on the line's bytes, before the CSV parser allocates per field (a trailing
    // separator may leave one more, empty, cell: allowed for).
    if seps > MAX_COLUMNS {
        return Err(file_err(format!(
            "the header has {} columns, more than the {MAX_COLUMNS} a record may have",
            seps + 1
        )));
    }
    let body = if sep_line {
        file_lines.next();
        let at = first.as_ptr() as usize - bytes.as_ptr() as usize + first.len();
        &bytes[(at + 1).min(bytes.len())..]
    } else {
        bytes
    };
    let decimal_comma = delim != b',';
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .delimiter(delim)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(body);
    let mut records = rdr.byte_records();
    let mut notes = Vec::new();
    let Some(first_rec) = records.next() else {
        return Err(file_err(format!("needs at least {min_rows} rows, found 0")));
    };
    let first_rec = first_rec.map_err(syntax("cannot read the header line".into()))?;
    let mut width = first_rec.len();
    while width > 1 && first_rec[width - 1].is_empty() {
        width -= 1; // a separator ending the line
    }
    if width > MAX_COLUMNS {
        return Err(file_err(format!(
            "the header has {} columns, more than the {MAX_COLUMNS} a record may have",
            first_rec.len()
        )));
    }
    let text = |b: &[u8]| String::from_utf8_lossy(b).trim().to_string();
    let headerless = (0..width).all(|j| {
        std::str::from_utf8(&first_rec[j]).is_ok_and(|c| number(c, decimal_comma).is_some())
    });
    let (headers, mut pending) = if headerless {
        notes.push(format!(
            "no header line: the columns are called col1 .. col{width}"
        ));
        (
            (1..=width).map(|j| format!("col{j}")).collect(),
            Some(first_rec),
        )
    } else {
        file_lines.next();
        (
            (0..width)
                .map(|j| text(&first_rec[j]))
                .collect::<Vec<String>>(),
            None,
        )
    };
    let time = headers.iter().position(|h| is_time(h));
    let scale = match time {
        Some(tc) => Some(header_time_scale(&headers[tc]).map_err(file_err)?),
        None => None,
    };
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); width];
    let mut lines = Vec::new();
    let mut comma_seen = false;
    let mut i = 0usize;
    loop {
        let rec = match pending.take() {
            Some(r) => r,
            None => match records.next() {
                Some(r) => r.map_err(syntax(format!("malformed line {}", i + 2)))?,
                None => break,
            },
        };
        i += 1;
        if rec.len() == 1 && rec[0].is_empty() {
            continue; // a line of blanks
        }
        let line = file_lines.next().map_or_else(
            || rec.position().map_or(i as u64 + 1, |p| p.line()),
            |l| l.0,
        );
        let row_err = |message: String| Error::Csv {
            path: path.to_path_buf(),
            row: Some(line),
            message,
        };
        let mut n = rec.len();
        while n > width && rec[n - 1].is_empty() {
            n -= 1;
        }
        if n != width {
            return Err(row_err(format!("{n} fields, the header has {width}")));
        }
        for (j, column) in columns.iter_mut().enumerate() {
            let is_time = Some(j) == time;
            let v = cell_value(&rec[j], is_time, scale, decimal_comma).map_err(|(c, what)| {
                row_err(format!("`{c}` in column {} is not a {what}", headers[j]))
            })?;
            comma_seen |= decimal_comma && rec[j].contains(&b',');
            column.push(v);
        }
        lines.push(line);
    }
    if comma_seen {
        notes.push("read `,` in numbers as the decimal comma (`;`- or tab-separated file)".into());
    }
    Table {
        path: path.to_path_buf(),
        headers,
        columns,
        lines,
        time,
        notes,
    }
    .checked(min_rows)
}

impl Table {
    /// The checks on a table read: an unnamed row index dropped, at least `min_rows`
    /// rows, times finite and increasing.
    fn checked(mut self, min_rows: usize) -> Result<Table> {
        self.drop_index_column()?;
        let n = self.lines.len();
        if n < min_rows {
            return Err(self.err(
                None,
                match min_rows {
                    2 => format!("needs at least two samples, found {n}"),
                    _ => format!("needs at least {min_rows} rows, found {n}"),
                },
            ));
        }
        if let Some(tc) = self.time {
            self.finite(tc)?;
            let t = &self.columns[tc];
            if let Some(k) = (1..t.len()).find(|&k| !(t[k] > t[k - 1])) {
                return Err(self.err(
                    Some(k),
                    format!(
                        "time {} s in column {} does not increase (previous {} s)",
                        t[k],
                        self.headers[tc],
                        t[k - 1]
                    ),
                ));
            }
        }
        Ok(self)
    }

    /// A first column with no name holding 0, 1, 2, ...: the row index pandas writes.
    fn drop_index_column(&mut self) -> Result<()> {
        for (j, h) in self.headers.iter().enumerate() {
            if !h.is_empty() {
                continue;
            }
            let index = j == 0
                && self.headers.len() > 1
                && self.columns[0]
                    .iter()
                    .enumerate()
                    .all(|(k, &v)| v == k as f64);
            if !index {
                return Err(self.err(None, format!("column {} has no name in the header", j + 1)));
            }
        }
        if self.headers.first().is_some_and(|h| h.is_empty()) {
            self.headers.remove(0);
            self.columns.remove(0);
            self.time = self.time.map(|t| t - 1);
            self.notes
                .push("dropped the unnamed first column 0, 1, 2, ... (a row index)".into());
        }
        Ok(())
    }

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
                        list_names(&self.headers)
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
                list_names(&table.headers)
            ),
        )
    })?;
    let v_col = table.column(wanted)?;
    table.finite(v_col)?;
    let mut table = table;
    Ok(Column {
        t_s: std::mem::take(&mut table.columns[t_col]),
        values: std::mem::take(&mut table.columns[v_col]),
    })
}

/// How many samples of period `ts_s` a held signal covering `col` has (its span over
/// the period, plus one), checked against [`MAX_HELD_SAMPLES`] before anything is
/// allocated; the error names `path`.
pub fn held_samples(path: &Path, col: &Column, ts_s: f64) -> Result<usize> {
    let span = col.t_s[col.t_s.len() - 1] - col.t_s[0];
    // A span printed in decimal misses a whole number of periods by an ulp.
    let q = span / ts_s;
    let n = if (q - q.round()).abs() < 1e-6 {
        q.round()
    } else {
        q.floor()
    } + 1.0;
    check_held(n, ts_s).map_err(|message| Error::Csv {
        path: path.to_path_buf(),
        row: None,
        message: format!("its time span of {span:e} s: {message}"),
    })
}

/// `n` samples of `ts_s` within [`MAX_HELD_SAMPLES`], or why not.
fn check_held(n: f64, ts_s: f64) -> std::result::Result<usize, String> {
    if n.is_finite() && n >= 0.0 && n <= MAX_HELD_SAMPLES as f64 {
        Ok(n as usize)
    } else {
        Err(format!(
            "{n:e} samples of {ts_s:e} s, more than the {MAX_HELD_SAMPLES} a held signal may \
             have"
        ))
    }
}

/// Resample a column at `n` instants `k * ts_s` by holding the last sample (ZOH); `n`
/// must be at most [`MAX_HELD_SAMPLES`] (checked before allocating).
pub fn hold_resample(col: &Column, ts_s: f64, n: usize) -> Result<Vec<f64>> {
    check_held(n as f64, ts_s).map_err(Error::TooManySamples)?;
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for k in 0..n {
        let t = col.t_s[0] + k as f64 * ts_s;
        while j + 1 < col.t_s.len() && col.t_s[j + 1] <= t + 1e-12 * ts_s.max(1e-30) {
            j += 1;
        }
        out.push(col.values[j]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
