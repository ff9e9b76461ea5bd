//! MCAP output of time series.
//!
//! Layout (documented in the README): one channel per signal, JSON messages with a
//! jsonschema schema, zstd-compressed chunks with chunk and message indexes, `log_time`
//! in nanoseconds from the start of the run, messages in time order.
//!
//! - Block layout (`--mcap-layout block`): each message carries a block of consecutive samples:
//!   `{"t0_ns": 0, "sample_rate_hz": 50000.0, "unit": "um", "values": [..]}`; its
//!   `log_time` is `t0_ns`.
//! - Sample layout (the commands' default): one message per sample, `{"value": ..}`, with
//!   `log_time` at the sample's time, which Foxglove's plot panel draws directly.
//!
//! Channel metadata: `unit`, `sample_rate_hz`, `quantity`, `layout` ("block" or "sample").
//!
//! The file is written as it is made: each chunk (zstd, about 768 KiB of messages before
//! compression) goes to the output when it is full, so the memory a write takes is one
//! chunk and the indexes (a few dozen bytes per chunk and per channel), not the file.
//!
//! Times start at 0 (1 January 1970 for a viewer) unless a start time is given
//! ([`encode_from`], [`utc_ns`]: `--start-time 2026-12-16T17:00:00Z`); then `log_time`
//! and `t0_ns` are nanoseconds since the Unix epoch, so Foxglove shows the real date.

use std::collections::BTreeMap;
use std::io::Write;

use mcap::write::NoSeek;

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
fn send<W: Write>(
    w: &mut mcap::Writer<NoSeek<W>>,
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

/// The JSON of one block message into `buf`.
fn block_json(buf: &mut String, t0: u64, rate: f64, unit: &str, vals: &[f64]) {
    buf.clear();
    buf.push('{');
    buf.push_str(&format!(
        "\"t0_ns\":{t0},\"sample_rate_hz\":{rate},\"unit\":\"{unit}\",\"values\":["
    ));
    for (k, v) in vals.iter().enumerate() {
        if k > 0 {
            buf.push(',');
        }
        buf.push_str(&num(*v));
    }
    buf.push_str("]}");
}

/// Encode `signals` (all of the same length and rate) as an MCAP file in memory, times
/// from 0.
pub fn encode(signals: &[Signal<'_>], sample_rate_hz: f64, layout: Layout) -> Result<Vec<u8>> {
    encode_from(signals, sample_rate_hz, layout, 0)
}

/// Nanoseconds since the Unix epoch of an RFC 3339 time in UTC,
/// `YYYY-MM-DDTHH:MM:SS[.fraction](Z|+00:00)` (a space for the `T` too); `None` when it
/// is not one, or before 1970.
pub fn utc_ns(text: &str) -> Option<u64> {
    let t = text.trim();
    let body = t.strip_suffix('Z').or_else(|| t.strip_suffix("+00:00"))?;
    let (date, time) = body.split_once(['T', 't', ' '])?;
    let num = |s: &str| {
        (!s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
            .then(|| s.parse::<i64>().ok())
            .flatten()
    };
    let mut d = date.splitn(3, '-').map(num);
    let (y, mo, day) = (d.next()??, d.next()??, d.next()??);
    let (hms, frac) = time.split_once('.').unwrap_or((time, ""));
    let mut h = hms.splitn(3, ':').map(num);
    let (hh, mm, ss) = (h.next()??, h.next()??, h.next()??);
    let days_in = [
        31,
        if y % 4 == 0 && (y % 100 != 0 || y % 400 == 0) {
            29
        } else {
            28
        },
        31,
        30,
        31,
        30,
        31,
        31,
        30,
        31,
        30,
        31,
    ];
    if !(1..=12).contains(&mo)
        || day < 1
        || day > days_in[mo as usize - 1]
        || hh > 23
        || mm > 59
        || ss > 60
    {
        return None;
    }
    if !frac.is_empty() && (frac.len() > 9 || num(frac).is_none()) {
        return None;
    }
    let frac_ns = if frac.is_empty() {
        0
    } else {
        num(frac)? * 10i64.pow(9 - frac.len() as u32)
    };
    // Days from the civil date (H. Hinnant's algorithm).
    let (yy, m) = if mo <= 2 {
        (y - 1, mo + 9)
    } else {
        (y, mo - 3)
    };
    let era = yy.div_euclid(400);
    let yoe = yy - era * 400;
    let doy = (153 * m + 2) / 5 + day - 1;
    let days = era * 146_097 + yoe * 365 + yoe / 4 - yoe / 100 + doy - 719_468;
    let secs = days * 86_400 + hh * 3600 + mm * 60 + ss;
    u64::try_from(secs)
        .ok()?
        .checked_mul(1_000_000_000)?
        .checked_add(frac_ns as u64)
}

/// [`encode`] with the first sample at `start_ns` (nanoseconds since the Unix epoch).
pub fn encode_from(
    signals: &[Signal<'_>],
    sample_rate_hz: f64,
    layout: Layout,
    start_ns: u64,
) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    stream(&mut bytes, signals, sample_rate_hz, layout, start_ns)?;
    Ok(bytes)
}

/// Write the MCAP file of `signals` into `out` chunk by chunk (no seeking: a full chunk
/// is compressed in memory, then written, with its length known).
fn stream<W: Write>(
    out: W,
    signals: &[Signal<'_>],
    sample_rate_hz: f64,
    layout: Layout,
    start_ns: u64,
) -> Result<()> {
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .library(concat!("piezoctl ", env!("CARGO_PKG_VERSION")))
        .disable_seeking(true)
        .create(NoSeek::new(out))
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
                let t0 = start_ns + (start as f64 * dt_ns).round() as u64;
                for (i, s) in signals.iter().enumerate() {
                    let vals = &s.values[start.min(s.values.len())..end.min(s.values.len())];
                    block_json(&mut buf, t0, sample_rate_hz, s.unit, vals);
                    send(&mut w, ids[i], &mut seq[i], t0, &buf)?;
                }
                start = end;
            }
        }
        Layout::PerSample => {
            for k in 0..n {
                let t = start_ns + (k as f64 * dt_ns).round() as u64;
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
    Ok(())
}

/// Write `signals` as MCAP into `out`.
pub fn write(
    out: &mut dyn Write,
    signals: &[Signal<'_>],
    sample_rate_hz: f64,
    layout: Layout,
) -> Result<()> {
    write_from(out, signals, sample_rate_hz, layout, 0)
}

/// [`write`] with the first sample at `start_ns` (nanoseconds since the Unix epoch).
pub fn write_from(
    out: &mut dyn Write,
    signals: &[Signal<'_>],
    sample_rate_hz: f64,
    layout: Layout,
    start_ns: u64,
) -> Result<()> {
    stream(out, signals, sample_rate_hz, layout, start_ns)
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
        // From a start time: log_time and t0_ns since the epoch.
        let t0 = utc_ns("2026-12-16T17:00:00Z").unwrap();
        let late = encode_from(&sig[..1], 50_000.0, Layout::Block(1000), t0).unwrap();
        let m: Vec<_> = mcap::MessageStream::new(&late)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!((m[0].log_time, m[1].log_time), (t0, t0 + 20_000_000));
        let v: serde_json::Value = serde_json::from_slice(&m[1].data).unwrap();
        assert_eq!(v["t0_ns"].as_u64(), Some(t0 + 20_000_000));
    }

    /// A sink that keeps only the size of the largest single write.
    struct Largest(usize, usize);

    impl Write for Largest {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0 = self.0.max(b.len());
            self.1 += b.len();
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn the_file_goes_out_chunk_by_chunk() {
        // Noise does not compress: 2^19 samples make a file of several MB, and no
        // write may be more than about one chunk (the whole file in one write is what
        // an encoder that builds the file in memory does).
        let mut g = plant::signal::Rng::new(7);
        let x: Vec<f64> = (0..1 << 19).map(|_| g.normal()).collect();
        let sig = [Signal {
            topic: "/x",
            unit: "V",
            quantity: "noise",
            values: &x,
        }];
        let mut sink = Largest(0, 0);
        write(&mut sink, &sig, 50_000.0, Layout::Block(1000)).unwrap();
        assert!(sink.1 > 4 << 20, "a file of {} bytes", sink.1);
        assert!(sink.0 < 2 << 20, "a write of {} bytes", sink.0);
        // The same bytes as the encoder into memory.
        assert_eq!(
            encode(&sig, 50_000.0, Layout::Block(1000)).unwrap().len(),
            sink.1
        );
    }

    #[test]
    fn utc_times_since_the_epoch() {
        // `date -u -d 2026-12-16T17:00:00Z +%s` = 1797440400; 2000-02-29 = 951782400.
        assert_eq!(
            utc_ns("2026-12-16T17:00:00Z"),
            Some(1_797_440_400_000_000_000)
        );
        assert_eq!(
            utc_ns("2000-02-29 00:00:00.5+00:00"),
            Some(951_782_400_500_000_000)
        );
        assert_eq!(utc_ns("1970-01-01T00:00:00Z"), Some(0));
        for bad in [
            "2026-12-16",
            "2026-12-16T17:00:00",
            "2026-02-30T00:00:00Z",
            "1969-12-31T23:59:59Z",
            "2026-12-16T17:00:00+01:00",
            "2026-13-01T00:00:00Z",
            "2026-12-16T17:00:00.1234567890Z",
        ] {
            assert_eq!(utc_ns(bad), None, "{bad}");
        }
    }
}
