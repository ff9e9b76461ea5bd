//! MCAP recordings: piezoctl's block layout, one JSON message per sample, and ROS 2
//! `std_msgs/msg/Float64`, `Float32` and `Float64MultiArray` in CDR.
//!
//! - Block layout (`io::mcap_out`): `{"t0_ns", "sample_rate_hz", "unit", "values"}`;
//!   consecutive blocks must continue each other without gaps.
//! - JSON per sample: `{"value": x}`, or the field path given by `--field a.b`; the
//!   sample rate is the channel's `sample_rate_hz` metadata or comes from the log
//!   times, which must then be uniform (every step within 10 % of the median).
//! - CDR: a 4-byte encapsulation header (little or big endian), then the message;
//!   every length is checked against the bytes that remain.
//!
//! Corrupt files: before any message is decoded, every chunk's declared uncompressed
//! size is checked (at most 64 times the file size and 4 GiB), so a damaged header
//! cannot make the reader allocate without bound; any record error names the file.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};

use super::record::Channel;

struct Acc {
    unit: Option<String>,
    meta_rate: Option<f64>,
    block_rate: Option<f64>,
    t0_ns: Option<u64>,
    times: Vec<u64>,
    values: Vec<f64>,
    blocks: bool,
}

/// Read the numeric channels of an MCAP file.
pub fn read(path: &Path, field: Option<&str>) -> Result<Vec<Channel>> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let limit = (bytes.len() as u64).saturating_mul(64).min(4 << 30);
    for rec in mcap::read::LinearReader::new(&bytes)
        .with_context(|| format!("{}: not an MCAP file", path.display()))?
    {
        let rec =
            rec.with_context(|| format!("{}: corrupt or truncated MCAP file", path.display()))?;
        if let mcap::records::Record::Chunk { header, .. } = rec {
            if header.uncompressed_size > limit {
                bail!(
                    "{}: a chunk claims {} uncompressed bytes, more than 64 times the file size: the file is corrupt",
                    path.display(),
                    header.uncompressed_size
                );
            }
        }
    }
    let mut accs: BTreeMap<String, Acc> = BTreeMap::new();
    let stream = mcap::MessageStream::new(&bytes)
        .with_context(|| format!("{}: not an MCAP file", path.display()))?;
    for msg in stream {
        let msg =
            msg.with_context(|| format!("{}: corrupt or truncated MCAP file", path.display()))?;
        let ch = &msg.channel;
        let topic = ch.topic.clone();
        let schema = ch
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        let acc = accs.entry(topic.clone()).or_insert_with(|| Acc {
            unit: ch.metadata.get("unit").cloned(),
            meta_rate: ch
                .metadata
                .get("sample_rate_hz")
                .and_then(|s| s.parse().ok()),
            block_rate: None,
            t0_ns: None,
            times: Vec::new(),
            values: Vec::new(),
            blocks: false,
        });
        match ch.message_encoding.as_str() {
            "json" => {
                let v: serde_json::Value =
                    serde_json::from_slice(&msg.data).with_context(|| {
                        format!(
                            "{}: channel {topic}: message {} is not valid JSON",
                            path.display(),
                            msg.sequence
                        )
                    })?;
                if let (Some(vals), Some(rate)) = (
                    v.get("values").and_then(|x| x.as_array()),
                    v.get("sample_rate_hz").and_then(|x| x.as_f64()),
                ) {
                    let t0 = v
                        .get("t0_ns")
                        .and_then(|x| x.as_u64())
                        .unwrap_or(msg.log_time);
                    acc.blocks = true;
                    if acc.t0_ns.is_none() {
                        acc.t0_ns = Some(t0);
                        acc.block_rate = Some(rate);
                    } else {
                        let expect =
                            acc.t0_ns.unwrap_or(0) as f64 + acc.values.len() as f64 * 1e9 / rate;
                        if (t0 as f64 - expect).abs() > 0.5e9 / rate {
                            bail!(
                                "{}: channel {topic}: block at t0 = {t0} ns does not continue the previous one (expected {expect:.0} ns): samples are missing",
                                path.display()
                            );
                        }
                    }
                    if let Some(u) = v.get("unit").and_then(|x| x.as_str()) {
                        acc.unit.get_or_insert_with(|| u.to_string());
                    }
                    for x in vals {
                        acc.values.push(x.as_f64().unwrap_or(f64::NAN));
                    }
                } else {
                    let mut cur = &v;
                    let path_s = field.unwrap_or("value");
                    for part in path_s.split('.') {
                        cur = cur.get(part).with_context(|| {
                            format!(
                                "{}: channel {topic}: message has no field `{path_s}` (give the field path with --field); found: {}",
                                path.display(),
                                truncate(&v.to_string())
                            )
                        })?;
                    }
                    let x = cur.as_f64().with_context(|| {
                        format!(
                            "{}: channel {topic}: field `{path_s}` is not a number: {}",
                            path.display(),
                            truncate(&cur.to_string())
                        )
                    })?;
                    acc.times.push(msg.log_time);
                    acc.values.push(x);
                }
            }
            "cdr" => {
                let vals = decode_cdr(&schema, &msg.data).with_context(|| {
                    format!(
                        "{}: channel {topic} ({schema}): message {}",
                        path.display(),
                        msg.sequence
                    )
                })?;
                if vals.len() == 1 {
                    acc.times.push(msg.log_time);
                } else {
                    acc.blocks = true;
                    acc.t0_ns.get_or_insert(msg.log_time);
                    acc.block_rate = acc.meta_rate;
                }
                acc.values.extend(vals);
            }
            other => bail!(
                "{}: channel {topic}: message encoding `{other}` is not supported (expected json or cdr)",
                path.display()
            ),
        }
    }
    let mut out = Vec::new();
    for (name, acc) in accs {
        let (rate, t0_ns) = if acc.blocks {
            let rate = acc.block_rate.or(acc.meta_rate).with_context(|| {
                format!("{}: channel {name}: array messages without a sample_rate_hz in the channel metadata", path.display())
            })?;
            (rate, acc.t0_ns.unwrap_or(0))
        } else {
            let t = &acc.times;
            let rate = match acc.meta_rate {
                Some(r) => r,
                None => rate_from_times(t)
                    .map_err(|e| anyhow::anyhow!("{}: channel {name}: {e}", path.display()))?,
            };
            (rate, t.first().copied().unwrap_or(0))
        };
        if !(rate.is_finite() && rate > 0.0) {
            bail!(
                "{}: channel {name}: sample rate {rate} Hz is not positive",
                path.display()
            );
        }
        out.push(Channel {
            name,
            unit: acc.unit,
            sample_rate_hz: super::record::round_rate(rate),
            t0_s: t0_ns as f64 * 1e-9,
            values: acc.values,
        });
    }
    Ok(out)
}

fn truncate(s: &str) -> String {
    if s.len() > 120 {
        format!(
            "{}...",
            &s[..s.char_indices().nth(117).map_or(s.len(), |c| c.0)]
        )
    } else {
        s.to_string()
    }
}

/// Sample rate from per-message log times, which must be uniform to 10 %.
fn rate_from_times(t: &[u64]) -> Result<f64, String> {
    if t.len() < 2 {
        return Err(format!(
            "only {} message(s): cannot tell the sample rate",
            t.len()
        ));
    }
    let mut d: Vec<f64> = t.windows(2).map(|w| w[1] as f64 - w[0] as f64).collect();
    if let Some(k) = d.iter().position(|&x| x <= 0.0) {
        return Err(format!("log times do not increase at message {}", k + 1));
    }
    let mut s = d.clone();
    s.sort_by(f64::total_cmp);
    let med = s[s.len() / 2];
    if let Some(k) = d.iter().position(|&x| (x - med).abs() > 0.1 * med) {
        return Err(format!(
            "non-uniform time stamps: step {} ns after message {k}, the median step is {med} ns",
            d[k]
        ));
    }
    d.clear();
    Ok(1e9 * (t.len() - 1) as f64 / (t[t.len() - 1] - t[0]) as f64)
}

/// Decode a ROS 2 std_msgs number message in CDR.
fn decode_cdr(schema: &str, data: &[u8]) -> Result<Vec<f64>> {
    if data.len() < 4 {
        bail!("{} bytes: too short for a CDR header", data.len());
    }
    let le = match data[1] {
        0x01 | 0x03 => true,
        0x00 | 0x02 => false,
        x => bail!("unknown CDR encapsulation kind {x:#04x}"),
    };
    let body = &data[4..];
    let mut pos = 0usize;
    let take = |pos: &mut usize, n: usize, align: usize| -> Result<&[u8]> {
        *pos = pos.div_ceil(align) * align;
        if *pos + n > body.len() {
            bail!(
                "truncated: needs {} bytes at offset {}, message has {}",
                n,
                *pos,
                body.len()
            );
        }
        let s = &body[*pos..*pos + n];
        *pos += n;
        Ok(s)
    };
    let u32_at = |b: &[u8]| {
        let a = [b[0], b[1], b[2], b[3]];
        if le {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        }
    };
    let f64_at = |b: &[u8]| {
        let a: [u8; 8] = b.try_into().expect("8 bytes");
        if le {
            f64::from_le_bytes(a)
        } else {
            f64::from_be_bytes(a)
        }
    };
    let short = schema.rsplit('/').next().unwrap_or(schema);
    match short {
        "Float64" => Ok(vec![f64_at(take(&mut pos, 8, 8)?)]),
        "Float32" => {
            let b = take(&mut pos, 4, 4)?;
            let a = [b[0], b[1], b[2], b[3]];
            Ok(vec![if le {
                f32::from_le_bytes(a)
            } else {
                f32::from_be_bytes(a)
            } as f64])
        }
        "Float64MultiArray" => {
            let ndim = u32_at(take(&mut pos, 4, 4)?) as usize;
            if ndim > body.len() / 12 {
                bail!(
                    "layout claims {ndim} dimensions in a {}-byte message",
                    body.len()
                );
            }
            for _ in 0..ndim {
                let len = u32_at(take(&mut pos, 4, 4)?) as usize;
                take(&mut pos, len, 1)?;
                take(&mut pos, 8, 4)?;
            }
            take(&mut pos, 4, 4)?; // data_offset
            let n = u32_at(take(&mut pos, 4, 4)?) as usize;
            if n > body.len() / 8 {
                bail!("claims {n} values in a {}-byte message", body.len());
            }
            let raw = take(&mut pos, 8 * n, 8)?;
            Ok(raw.chunks_exact(8).map(f64_at).collect())
        }
        other => bail!(
            "schema `{other}` is not supported (expected std_msgs/msg/Float64, Float32 or Float64MultiArray)"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_numbers_decode_and_truncation_is_an_error() {
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&2.5f64.to_le_bytes());
        assert_eq!(decode_cdr("std_msgs/msg/Float64", &m).unwrap(), vec![2.5]);
        assert!(decode_cdr("std_msgs/msg/Float64", &m[..9]).is_err());
        // Float64MultiArray: no dims, offset 0, 2 values.
        let mut a = vec![0, 1, 0, 0];
        a.extend_from_slice(&0u32.to_le_bytes());
        a.extend_from_slice(&0u32.to_le_bytes());
        a.extend_from_slice(&2u32.to_le_bytes());
        a.extend_from_slice(&[0; 4]); // align to 8
        a.extend_from_slice(&1.0f64.to_le_bytes());
        a.extend_from_slice(&(-3.0f64).to_le_bytes());
        assert_eq!(
            decode_cdr("std_msgs/msg/Float64MultiArray", &a).unwrap(),
            vec![1.0, -3.0]
        );
        let mut huge = a.clone();
        huge[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode_cdr("std_msgs/msg/Float64MultiArray", &huge).is_err());
    }

    #[test]
    fn block_layout_round_trip_with_the_writer() {
        let u: Vec<f64> = (0..3000).map(|k| (k as f64 * 0.01).sin()).collect();
        let y: Vec<f64> = u.iter().map(|v| 2.0 * v).collect();
        let sig = [
            super::super::mcap_out::Signal {
                topic: "/u",
                unit: "V",
                quantity: "u",
                values: &u,
            },
            super::super::mcap_out::Signal {
                topic: "/y",
                unit: "um",
                quantity: "y",
                values: &y,
            },
        ];
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.mcap");
        std::fs::write(
            &p,
            super::super::mcap_out::encode(&sig, 50e3, super::super::mcap_out::Layout::Block(1000))
                .unwrap(),
        )
        .unwrap();
        let ch = read(&p, None).unwrap();
        assert_eq!(ch.len(), 2);
        assert_eq!(ch[0].values, u);
        assert_eq!(ch[1].unit.as_deref(), Some("um"));
        assert_eq!(ch[1].sample_rate_hz, 50e3);
        // Truncated file: an error naming the file, no panic.
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        let e = read(&p, None).unwrap_err();
        assert!(format!("{e:#}").contains("r.mcap"), "{e:#}");
    }
}
