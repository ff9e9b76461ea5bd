//! `compare -o`: the simulated output beside the record it was simulated on, as CSV
//! (`time_s`, input, measured, simulated, one row per sample) or MCAP (topics `/input`,
//! `/measured`, `/simulated`), so another tool can draw or score it.

use std::path::Path;

use anyhow::Result;
use piezo_io::{atomic, csv_out, mcap_out};
use sysid::IoData;

/// A unit as a column-name suffix: `um` -> `_um`, `V` -> `_v`, `m/s` -> `_m_s`; none
/// when the record does not say.
fn suffix(unit: Option<&str>) -> String {
    match unit {
        Some(u) if !u.is_empty() => {
            let s: String = u
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() {
                        c.to_ascii_lowercase()
                    } else {
                        '_'
                    }
                })
                .collect();
            format!("_{}", s.trim_matches('_'))
        }
        _ => String::new(),
    }
}

/// The times of `n` samples at `rate_hz` from 0: `k / rate` (no accumulated rounding,
/// `6e-5` rather than `6.000000000000001e-5` at 50 kHz).
pub fn times(n: usize, rate_hz: f64) -> Vec<f64> {
    (0..n).map(|k| k as f64 / rate_hz).collect()
}

/// Write the record `d` and the simulated output `yhat` to `path` (.csv or .mcap).
pub fn write(
    path: &Path,
    inputs: &[&Path],
    d: &IoData,
    yhat: &[f64],
    mcap: &crate::args::mcap::McapOutArgs,
) -> Result<()> {
    let (ui, yo) = (d.input(), d.output());
    let (su, sy) = (suffix(ui.unit.as_deref()), suffix(yo.unit.as_deref()));
    let names = [
        format!("input{su}"),
        format!("measured{sy}"),
        format!("simulated{sy}"),
    ];
    let rate = d.sample_rate_hz();
    let csv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    atomic::write_atomic(path, inputs, |w| {
        if csv {
            let t = times(d.len(), rate);
            let cols: [(&str, &[f64]); 4] = [
                ("time_s", &t),
                (&names[0], d.u()),
                (&names[1], d.y()),
                (&names[2], yhat),
            ];
            Ok(csv_out::write(w, &cols)?)
        } else {
            let unit = |c: &sysid::iddata::Channel| c.unit.clone().unwrap_or_default();
            let (uu, yu) = (unit(ui), unit(yo));
            let signals = [
                mcap_out::Signal {
                    topic: "/input",
                    unit: &uu,
                    quantity: "the record's input",
                    values: d.u(),
                },
                mcap_out::Signal {
                    topic: "/measured",
                    unit: &yu,
                    quantity: "the record's output",
                    values: d.y(),
                },
                mcap_out::Signal {
                    topic: "/simulated",
                    unit: &yu,
                    quantity: "the model's simulated output (initial state estimated)",
                    values: yhat,
                },
            ];
            Ok(mcap_out::write_from(
                w,
                &signals,
                rate,
                mcap.layout(),
                mcap.start_ns(),
            )?)
        }
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_suffixes_and_times_read_as_typed() {
        assert_eq!(suffix(Some("um")), "_um");
        assert_eq!(suffix(Some("V")), "_v");
        assert_eq!(suffix(Some("m/s")), "_m_s");
        assert_eq!(suffix(None), "");
        let t = times(4, 50e3);
        assert_eq!(format!("{}", t[3]), "0.00006");
    }
}
