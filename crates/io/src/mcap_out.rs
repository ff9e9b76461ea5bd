//! MCAP output of time series.
//!
//! Layout (documented in the README): one channel per signal, JSON messages with a
//! jsonschema schema, zstd-compressed chunks with chunk and message indexes, `log_time`
//! in nanoseconds from the start of the run, messages in time order.
//!
//! - Block layout (default): each message carries a block of consecutive samples:
//!   `{"t0_ns": 0, "sample_rate_hz": 50000.0, "unit": "um", "values": [..]}`; its
//!   `log_time` is `t0_ns`.
//! - Sample layout (`--mcap-per-sample`): one message per sample, `{"value": ..}`, with
//!   `log_time` at the sample's time, which Foxglove's plot panel draws directly.
//!
//! Channel metadata: `unit`, `sample_rate_hz`, `quantity`, `layout` ("block" or "sample").

use std::collections::BTreeMap;
use std::io::{Cursor, Write};

use crate::error::{Error, Result};

/// One signal to write.
pub struct Signal<'a> {
    /// Topic, e.g. `/position`.
    pub topic: &'a str,
    /// Unit of the values, e.g. `um`.
    pub unit: &'a str,
    /// What it is, e.g. "true position (sensor frame)".
    pub quantity: &'a str,
    /// Samples at `sample_rate_hz` starting at t = 0.
    pub values: &'a [f64],
}

/// Message layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Blocks of `n` samples per message.
    Block(usize),
    /// One message per sample.
    PerSample,
}

const BLOCK_SCHEMA: &str = r#"{"type":"object","title":"piezoctl.Block","properties":{"t0_ns":{"type":"integer","description":"time of the first sample, ns"},"sample_rate_hz":{"type":"number"},"unit":{"type":"string"},"values":{"type":"array","items":{"type":"number"}}},"required":["t0_ns","sample_rate_hz","unit","values"]}"#;
const SAMPLE_SCHEMA: &str = r#"{"type":"object","title":"piezoctl.Sample","properties":{"value":{"type":"number"}},"required":["value"]}"#;

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        "null".into()
    }
}

fn encoding(source: mcap::McapError) -> Error {
    Error::McapWrite {
        what: "cannot encode the MCAP records",
        source,
    }
}

/// Write one message of channel `id` at log time `t` ns, numbering it with `seq`.
fn send(
    w: &mut mcap::Writer<Cursor<Vec<u8>>>,
    id: u16,
    seq: &mut u32,
    t: u64,
    data: &str,
) -> Result<()> {
    let header = mcap::records::MessageHeader {
        channel_id: id,
        sequence: *seq,
        log_time: t,
        publish_time: t,
    };
    *seq += 1;
    w.write_to_known_channel(&header, data.as_bytes())
        .map_err(encoding)
}

/// Encode `signals` (all of the same length and rate) as an MCAP file in memory.
pub fn encode(signals: &[Signal<'_>], sample_rate_hz: f64, layout: Layout) -> Result<Vec<u8>> {
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .library(concat!("piezoctl ", env!("CARGO_PKG_VERSION")))
        .create(Cursor::new(Vec::new()))
        .map_err(|source| Error::McapWrite {
            what: "cannot start the MCAP writer",
            source,
        })?;
    let (schema_name, schema, layout_name) = match layout {
        Layout::Block(_) => ("piezoctl.Block", BLOCK_SCHEMA, "block"),
        Layout::PerSample => ("piezoctl.Sample", SAMPLE_SCHEMA, "sample"),
    };
    let schema_id = w
        .add_schema(schema_name, "jsonschema", schema.as_bytes())
        .map_err(encoding)?;
    let mut ids = Vec::new();
    for s in signals {
        let mut md = BTreeMap::new();
        md.insert("unit".to_string(), s.unit.to_string());
        md.insert("sample_rate_hz".to_string(), format!("{sample_rate_hz}"));
        md.insert("quantity".to_string(), s.quantity.to_string());
        md.insert("layout".to_string(), layout_name.to_string());
        ids.push(
            w.add_channel(schema_id, s.topic, "json", &md)
                .map_err(encoding)?,
        );
    }
    let n = signals.iter().map(|s| s.values.len()).max().unwrap_or(0);
    let dt_ns = 1e9 / sample_rate_hz;
    let mut seq = vec![0u32; signals.len()];
    let mut buf = String::new();
    match layout {
        Layout::Block(size) => {
            let size = size.max(1);
            let mut start = 0;
            while start < n {
                let end = (start + size).min(n);
                let t0 = (start as f64 * dt_ns).round() as u64;
                for (i, s) in signals.iter().enumerate() {
                    let vals = &s.values[start.min(s.values.len())..end.min(s.values.len())];
                    buf.clear();
                    buf.push_str(&format!("{{\"t0_ns\":{t0},\"sample_rate_hz\":{sample_rate_hz},\"unit\":\"{}\",\"values\":[", s.unit));
                    for (k, v) in vals.iter().enumerate() {
                        if k > 0 {
                            buf.push(',');
                        }
                        buf.push_str(&num(*v));
                    }
                    buf.push_str("]}");
                    send(&mut w, ids[i], &mut seq[i], t0, &buf)?;
                }
                start = end;
            }
        }
        Layout::PerSample => {
            for k in 0..n {
                let t = (k as f64 * dt_ns).round() as u64;
                for (i, s) in signals.iter().enumerate() {
                    if let Some(v) = s.values.get(k) {
                        buf.clear();
                        buf.push_str("{\"value\":");
                        buf.push_str(&num(*v));
                        buf.push('}');
                        send(&mut w, ids[i], &mut seq[i], t, &buf)?;
                    }
                }
            }
        }
    }
    w.finish().map_err(|source| Error::McapWrite {
        what: "cannot finish the MCAP file",
        source,
    })?;
    Ok(w.into_inner().into_inner())
}

/// Write `signals` as MCAP into `out`.
pub fn write(
    out: &mut dyn Write,
    signals: &[Signal<'_>],
    sample_rate_hz: f64,
    layout: Layout,
) -> Result<()> {
    let bytes = encode(signals, sample_rate_hz, layout)?;
    out.write_all(&bytes)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_with_the_mcap_reader() {
        let a: Vec<f64> = (0..2500).map(|k| k as f64 * 0.5).collect();
        let b: Vec<f64> = (0..2500).map(|k| -(k as f64)).collect();
        let sig = [
            Signal {
                topic: "/a",
                unit: "um",
                quantity: "a",
                values: &a,
            },
            Signal {
                topic: "/b",
                unit: "V",
                quantity: "b",
                values: &b,
            },
        ];
        let bytes = encode(&sig, 50_000.0, Layout::Block(1000)).unwrap();
        let mut got_a = Vec::new();
        let mut last_t = 0;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            assert!(m.log_time >= last_t, "messages in time order");
            last_t = m.log_time;
            assert_eq!(m.channel.metadata["sample_rate_hz"], "50000");
            if m.channel.topic == "/a" {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                assert_eq!(v["unit"], "um");
                got_a.extend(
                    v["values"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap()),
                );
            }
        }
        assert_eq!(got_a, a);
        let per = encode(&sig[..1], 50_000.0, Layout::PerSample).unwrap();
        let msgs: Vec<_> = mcap::MessageStream::new(&per)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(msgs.len(), 2500);
        assert_eq!(msgs[3].log_time, 60_000);
    }
}
