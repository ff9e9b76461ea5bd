//! From a MAT-file's variables to groups of signals, for the layouts labs save:
//!
//! - plain variables: numeric vectors `u`, `y`, ... with a time vector (`t`, `time`,
//!   `time_s`), a sample time (`Ts`) or a rate (`fs`) beside them;
//! - a struct of signals (`rec.time`, `rec.voltage`, ...), with units as char fields
//!   `<name>_unit` or in a struct field `units` (`rec.units.voltage = 'V'`);
//! - dSPACE ControlDesk's recorder layout: a struct whose `X` holds the time axis
//!   (`X(k).Data`) and whose struct array `Y` holds the signals (`Y(j).Name`,
//!   `Y(j).Data`, `Y(j).Unit`, `Y(j).XIndex` for recordings with several rasters);
//! - MATLAB `iddata` saved as a struct: `InputData`, `OutputData` (one column per
//!   channel), `Ts`, `Tstart`, `InputName`, `OutputName`, `InputUnit`, `OutputUnit`.
//!
//! Signals of a struct are named by their field when the file holds that one struct
//! and nothing else to read, and `struct.field` otherwise. Matrices with a few columns
//! give one signal per column, `name(:,j)`. What is not read (text, cells, complex,
//! scalars) is listed with the reason.

use std::path::Path;

use super::mat::{Value, Var, parse};
use super::{FS_NAMES, Group, Signal, TIME_NAMES, TS_NAMES, Timebase, bad, read_all};
use crate::error::Result;
use crate::record::Skipped;

/// A matrix with at most this many columns (and more rows) gives one signal per column.
const MAX_COLUMNS: usize = 16;

/// Read a MAT-file's groups and the variables not read.
pub(super) fn read(path: &Path) -> Result<(Vec<Group>, Vec<Skipped>)> {
    let bytes = read_all(path)?;
    let vars = parse(path, &bytes)?;
    drop(bytes);
    let mut out = Out {
        path,
        groups: Vec::new(),
        skipped: Vec::new(),
    };
    // One struct and nothing else to read: its fields are the channel names.
    let readable = |v: &Var| {
        !matches!(v.value, Value::Char(_) | Value::Other(_))
            && v.value.scalar().is_none()
            && !is_time(&v.name)
    };
    let alone = vars.iter().filter(|v| readable(v)).count() == 1
        && vars
            .iter()
            .any(|v| matches!(v.value, Value::Struct { .. }) && readable(v));
    let items: Vec<(&str, &Value)> = vars.iter().map(|v| (v.name.as_str(), &v.value)).collect();
    out.container("the file's variables", "", &items, alone)?;
    if out.groups.iter().all(|g| g.signals.is_empty()) && out.skipped.is_empty() && vars.is_empty()
    {
        return Err(bad(path, "", "the MAT-file holds no variables"));
    }
    Ok((out.groups, out.skipped))
}

fn is_time(name: &str) -> bool {
    TIME_NAMES.contains(&name) || TS_NAMES.contains(&name) || FS_NAMES.contains(&name)
}

/// The groups and skipped variables found so far.
struct Out<'p> {
    path: &'p Path,
    groups: Vec<Group>,
    skipped: Vec<Skipped>,
}

/// `prefix` + `name` (`rec.` + `voltage`).
fn join(prefix: &str, name: &str) -> String {
    format!("{prefix}{name}")
}

/// The struct's field names, when it has all of `names`.
fn has_fields(v: &Value, names: &[&str]) -> bool {
    names.iter().all(|n| v.field(n).is_some())
}

impl Out<'_> {
    fn skip(&mut self, name: String, why: impl Into<String>) {
        self.skipped.push(Skipped {
            name,
            why: why.into(),
        });
    }

    /// The signals of one container (the top level or a 1x1 struct) as a group, and its
    /// structs as their own groups. `bare`: name a struct's fields without its name.
    fn container(
        &mut self,
        place: &str,
        prefix: &str,
        items: &[(&str, &Value)],
        bare: bool,
    ) -> Result<()> {
        let find = |names: &[&str]| {
            names
                .iter()
                .find_map(|n| items.iter().find(|(k, _)| k == n).map(|(k, v)| (*k, *v)))
        };
        let mut time = Timebase::None;
        if let Some((k, v)) = find(&TIME_NAMES) {
            match v.vector() {
                Some(t) => {
                    time = Timebase::Vector(format!("{place}: {}", join(prefix, k)), t.to_vec())
                }
                None => {
                    return Err(bad(
                        self.path,
                        join(prefix, k),
                        format!("the time vector is a {}", v.kind()),
                    ));
                }
            }
        } else if let Some((k, v)) = find(&TS_NAMES) {
            let ts = v.scalar().ok_or_else(|| {
                bad(
                    self.path,
                    join(prefix, k),
                    "the sample time is not a number",
                )
            })?;
            time = Timebase::Period(join(prefix, k), ts, 0.0);
        } else if let Some((k, v)) = find(&FS_NAMES) {
            let fs = v.scalar().ok_or_else(|| {
                bad(
                    self.path,
                    join(prefix, k),
                    "the sample rate is not a number",
                )
            })?;
            time = Timebase::Period(join(prefix, k), 1.0 / fs, 0.0);
        }
        let units = find(&["units", "unit", "Units"]).map(|(_, v)| v);
        let unit_of = |name: &str| {
            let own = [format!("{name}_unit"), format!("{name}_units")];
            own.iter()
                .find_map(|u| {
                    items
                        .iter()
                        .find(|(k, _)| *k == u.as_str())
                        .and_then(|(_, v)| v.text())
                })
                .or_else(|| units.and_then(|u| u.field(name)).and_then(|v| v.text()))
                .filter(|u| !u.is_empty())
                .map(String::from)
        };
        let mut signals = Vec::new();
        for &(name, v) in items {
            let full = join(prefix, name);
            let is_unit = name.ends_with("_unit")
                || name.ends_with("_units")
                || units.is_some_and(|u| std::ptr::eq(u, v));
            if is_time(name) || is_unit {
                continue;
            }
            match v {
                Value::Numeric { dims, re } => {
                    if let Some(vals) = v.vector() {
                        if vals.len() < 2 {
                            self.skip(full, format!("a {} numeric, not a signal", dims_text(dims)));
                            continue;
                        }
                        signals.push(Signal {
                            name: full.clone(),
                            place: format!("variable {full}"),
                            unit: unit_of(name),
                            values: vals.to_vec(),
                        });
                    } else if dims.len() == 2 && dims[1] <= MAX_COLUMNS && dims[0] > dims[1] {
                        for (j, col) in re.chunks_exact(dims[0]).enumerate() {
                            let n = format!("{full}(:,{})", j + 1);
                            signals.push(Signal {
                                name: n.clone(),
                                place: format!("variable {n}"),
                                unit: None,
                                values: col.to_vec(),
                            });
                        }
                    } else {
                        self.skip(full, format!("a {} matrix, not a signal", dims_text(dims)));
                    }
                }
                Value::Struct {
                    dims,
                    fields,
                    elems,
                } => {
                    let p = if bare && prefix.is_empty() {
                        String::new()
                    } else {
                        format!("{full}.")
                    };
                    if has_fields(v, &["InputData", "OutputData"]) {
                        self.iddata(&full, &p, v)?;
                    } else if has_fields(v, &["X", "Y"]) && is_controldesk(v) {
                        self.controldesk(&full, &p, v)?;
                    } else if elems.len() == 1 {
                        let sub: Vec<(&str, &Value)> = fields
                            .iter()
                            .map(String::as_str)
                            .zip(elems[0].iter())
                            .collect();
                        self.container(&format!("struct {full}"), &p, &sub, false)?;
                    } else {
                        self.skip(full, format!("a {} struct array", dims_text(dims)));
                    }
                }
                other => self.skip(full, format!("not numeric ({})", other.kind())),
            }
        }
        self.groups.push(Group {
            place: place.to_string(),
            signals,
            time,
            t0_ns: None,
        });
        Ok(())
    }

    /// MATLAB `iddata` saved as a struct.
    fn iddata(&mut self, full: &str, prefix: &str, v: &Value) -> Result<()> {
        let place = format!("iddata struct {full}");
        let ts_v = v.field("Ts").or_else(|| v.field("ts"));
        let ts = ts_v.and_then(Value::scalar).ok_or_else(|| {
            bad(
                self.path,
                format!("{full}.Ts"),
                "an iddata struct needs a scalar Ts (one experiment)",
            )
        })?;
        let t0 = v.field("Tstart").and_then(Value::scalar).unwrap_or(0.0);
        let mut signals = Vec::new();
        for (data, names, units, dflt) in [
            ("InputData", "InputName", "InputUnit", "u"),
            ("OutputData", "OutputName", "OutputUnit", "y"),
        ] {
            let field = format!("{full}.{data}");
            let Some(Value::Numeric { dims, re }) = v.field(data) else {
                return Err(bad(
                    self.path,
                    &field,
                    format!(
                        "not a numeric matrix ({})",
                        v.field(data).map(Value::kind).unwrap_or_default()
                    ),
                ));
            };
            let names = v.field(names).and_then(Value::texts).unwrap_or_default();
            let units = v.field(units).and_then(Value::texts).unwrap_or_default();
            let rows = match dims.as_slice() {
                [1, n] if names.len() <= 1 => *n,
                [n, _] => *n,
                _ => {
                    return Err(bad(
                        self.path,
                        &field,
                        format!("a {} array, expected samples x channels", dims_text(dims)),
                    ));
                }
            };
            if rows == 0 {
                continue;
            }
            for (j, col) in re.chunks_exact(rows).enumerate() {
                let name = names
                    .get(j)
                    .filter(|n| !n.is_empty())
                    .cloned()
                    .unwrap_or_else(|| format!("{dflt}{}", j + 1));
                signals.push(Signal {
                    name: join(prefix, &name),
                    place: format!("{field}(:,{})", j + 1),
                    unit: units.get(j).filter(|u| !u.is_empty()).cloned(),
                    values: col.to_vec(),
                });
            }
        }
        self.groups.push(Group {
            place,
            signals,
            time: Timebase::Period(format!("{full}.Ts"), ts, t0),
            t0_ns: None,
        });
        Ok(())
    }

    /// dSPACE ControlDesk's recorder struct: `X` (time axes) and `Y` (signals).
    fn controldesk(&mut self, full: &str, prefix: &str, v: &Value) -> Result<()> {
        let (
            Some(Value::Struct {
                fields: xf,
                elems: xs,
                ..
            }),
            Some(Value::Struct {
                fields: yf,
                elems: ys,
                ..
            }),
        ) = (v.field("X"), v.field("Y"))
        else {
            return Ok(());
        };
        let get = |fields: &[String], e: &[Value], n: &str| {
            fields.iter().position(|f| f == n).map(|i| e[i].clone())
        };
        for (k, x) in xs.iter().enumerate() {
            let xplace = format!("{full}.X({})", k + 1);
            let t = get(xf, x, "Data")
                .and_then(|d| d.vector().map(<[f64]>::to_vec))
                .ok_or_else(|| {
                    bad(
                        self.path,
                        format!("{xplace}.Data"),
                        "the time axis is not a numeric vector",
                    )
                })?;
            let mut signals = Vec::new();
            for (j, y) in ys.iter().enumerate() {
                let xi = get(yf, y, "XIndex").and_then(|v| v.scalar()).unwrap_or(1.0);
                if xi as usize != k + 1 {
                    continue;
                }
                let yplace = format!("{full}.Y({})", j + 1);
                let name = get(yf, y, "Name")
                    .and_then(|v| v.text().map(String::from))
                    .unwrap_or_else(|| format!("Y{}", j + 1));
                let Some(data) = get(yf, y, "Data") else {
                    continue;
                };
                let Some(vals) = data.vector() else {
                    self.skip(
                        join(prefix, &name),
                        format!("{yplace}.Data is not a numeric vector ({})", data.kind()),
                    );
                    continue;
                };
                signals.push(Signal {
                    name: join(prefix, &name),
                    place: format!("{yplace}.Data ({name})"),
                    unit: get(yf, y, "Unit")
                        .and_then(|u| u.text().map(String::from))
                        .filter(|u| !u.is_empty()),
                    values: vals.to_vec(),
                });
            }
            self.groups.push(Group {
                place: xplace.clone(),
                signals,
                time: Timebase::Vector(format!("{xplace}.Data"), t),
                t0_ns: None,
            });
        }
        Ok(())
    }
}

/// ControlDesk's layout: `Y` is a struct (array) with `Name` and `Data`.
fn is_controldesk(v: &Value) -> bool {
    matches!(v.field("Y"), Some(Value::Struct { fields, .. }) if fields.iter().any(|f| f == "Name") && fields.iter().any(|f| f == "Data"))
        && matches!(v.field("X"), Some(Value::Struct { .. }))
}

fn dims_text(dims: &[usize]) -> String {
    dims.iter()
        .map(|d| d.to_string())
        .collect::<Vec<_>>()
        .join("x")
}
