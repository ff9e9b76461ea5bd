//! One channel's samples, accumulated message by message in file order, and its sample
//! rate and start time once every message is in.
//!
//! Layouts, one per channel:
//! - JSON blocks (piezoctl's, `io::mcap_out`): `{"t0_ns", "sample_rate_hz", "unit",
//!   "values"}`; each block must continue the previous one to half a sample.
//! - One sample per message: JSON `{"value": x}` (or the `--field` path), ROS 2
//!   `Float64` or `Float32`. The message log times give the start and, without a
//!   `sample_rate_hz` in the channel metadata, the rate.
//! - Arrays: ROS 2 `Float64MultiArray`, a block of samples per message, logged at its
//!   first sample. The rate is the metadata's or comes from the log times and the
//!   samples per message.
//!
//! Log times must increase and be uniform: every step, per sample, within 25 % of the
//! median step (a dropped message or a stalled clock is an error, jitter is not: the
//! stamps of per-sample messages are kept and `record::align` judges it). A
//! metadata rate must agree with the log times to 1 %.

use crate::error::DecodeError;

type Result<T, E = DecodeError> = std::result::Result<T, E>;

/// `return Err(DecodeError::new(format!(..)))`.
macro_rules! bail {
    ($($t:tt)*) => {
        return Err(DecodeError::new(format!($($t)*)))
    };
}

use super::cdr;
use super::times::rate_from_times;
use crate::record::{Channel, round_rate};

/// piezoctl's JSON block message (`io::mcap_out`); unknown fields are ignored.
#[derive(serde::Deserialize)]
struct JsonBlock<'a> {
    t0_ns: Option<u64>,
    sample_rate_hz: f64,
    #[serde(borrow)]
    unit: Option<std::borrow::Cow<'a, str>>,
    values: Vec<Option<f64>>,
}

/// A JSON message read ahead by [`super::fast_json`].
#[derive(Debug, Clone, Copy)]
pub enum Parsed<'a> {
    /// A block and its samples.
    Block(super::fast_json::Block<'a>, &'a [f64]),
    /// A per-sample message's number (NaN for null).
    Sample(f64),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Decoder {
    Json,
    Cdr(cdr::Kind),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    /// No numeric message yet.
    Unknown,
    JsonBlocks,
    PerSample,
    Arrays,
}

/// The samples of one channel as its messages are decoded.
pub struct Acc {
    topic: String,
    decoder: Decoder,
    field: String,
    unit: Option<String>,
    meta_rate: Option<String>,
    layout: Layout,
    block_rate: Option<f64>,
    t0_ns: Option<u64>,
    /// Log times: one per sample (per-sample layout) or per message (arrays).
    times: Vec<u64>,
    /// Samples in each message (arrays).
    counts: Vec<u32>,
    values: Vec<f64>,
    /// A block's samples while it is checked (reused).
    scratch: Vec<f64>,
    messages: u64,
    not_numeric: Option<String>,
}

impl Acc {
    /// An accumulator for `ch`, or why the channel cannot hold numbers. `field` is the
    /// JSON field path of per-sample messages.
    pub fn new(ch: &mcap::Channel<'_>, field: &str) -> Result<Acc, String> {
        let schema = ch.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
        let decoder = match ch.message_encoding.as_str() {
            "json" => Decoder::Json,
            "cdr" => match cdr::Kind::from_schema(schema) {
                Some(k) => Decoder::Cdr(k),
                None => {
                    return Err(format!(
                        "{schema}, not std_msgs/msg/Float64, Float32 or Float64MultiArray"
                    ));
                }
            },
            other => {
                return Err(format!(
                    "message encoding `{other}`: only json and cdr are read"
                ));
            }
        };
        Ok(Acc {
            topic: ch.topic.clone(),
            decoder,
            field: field.to_string(),
            unit: ch.metadata.get("unit").cloned(),
            meta_rate: ch.metadata.get("sample_rate_hz").cloned(),
            layout: Layout::Unknown,
            block_rate: None,
            t0_ns: None,
            times: Vec::new(),
            counts: Vec::new(),
            values: Vec::new(),
            scratch: Vec::new(),
            messages: 0,
            not_numeric: None,
        })
    }

    /// The channel's topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Why the channel turned out not to hold numbers (its first JSON message had no
    /// number at the field path), if it did not.
    pub fn not_numeric(&self) -> Option<&str> {
        self.not_numeric.as_deref()
    }

    /// Messages seen (decoded, or passed over once the channel is known not to be
    /// numeric).
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Log times kept (one per sample or per message): the work of [`Acc::finish`].
    pub fn stamps(&self) -> usize {
        self.times.len()
    }

    /// Whether the channel's messages are JSON (which [`super::fast_json`] may read
    /// ahead of [`Acc::push_parsed`]).
    pub fn is_json(&self) -> bool {
        self.decoder == Decoder::Json
    }

    /// One JSON message already read by [`super::fast_json`]: what [`Acc::push`] of
    /// its text does (the same samples, checks and errors), without reading it again.
    pub fn push_parsed(&mut self, log_time: u64, msg: Parsed<'_>) -> Result<()> {
        let k = self.messages;
        self.messages += 1;
        if self.not_numeric.is_some() {
            return Ok(());
        }
        let at = || format!("message {k} (log time {log_time} ns)");
        match msg {
            // push_json: a block goes to push_block in every layout (the general path
            // too, when the channel is per-sample: push_block refuses the mix).
            Parsed::Block(b, samples) => self
                .push_block(
                    b.t0_ns.unwrap_or(log_time),
                    b.rate,
                    b.unit,
                    samples.iter().copied(),
                )
                .map_err(|e| DecodeError::context(at(), e)),
            // push_json: the number at the field, then the per-sample layout.
            Parsed::Sample(x) => {
                self.set_layout(Layout::PerSample)
                    .map_err(|e| DecodeError::context(at(), e))?;
                self.times.push(log_time);
                self.values.push(x);
                Ok(())
            }
        }
    }

    /// Decode one message. Errors say which message; the caller names file and channel.
    pub fn push(&mut self, log_time: u64, data: &[u8]) -> Result<()> {
        let k = self.messages;
        self.messages += 1;
        if self.not_numeric.is_some() {
            return Ok(());
        }
        match self.decoder {
            Decoder::Json => self.push_json(log_time, data).map_err(|e| {
                DecodeError::context(format!("message {k} (log time {log_time} ns)"), e)
            })?,
            Decoder::Cdr(kind) => {
                let n = cdr::decode(kind, data, &mut self.values).map_err(|e| {
                    DecodeError::context(format!("message {k} (log time {log_time} ns)"), e)
                })?;
                let layout = if kind == cdr::Kind::Float64MultiArray {
                    if n == 0 {
                        bail!("message {k} (log time {log_time} ns): an empty array");
                    }
                    self.counts.push(u32::try_from(n).unwrap_or(u32::MAX));
                    Layout::Arrays
                } else {
                    Layout::PerSample
                };
                self.layout = layout;
                self.times.push(log_time);
            }
        }
        Ok(())
    }

    /// One block of samples starting at `t0` ns, which must continue the previous one.
    fn push_block(
        &mut self,
        t0: u64,
        rate: f64,
        unit: Option<&str>,
        samples: impl Iterator<Item = f64>,
    ) -> Result<()> {
        self.set_layout(Layout::JsonBlocks)?;
        check_rate(rate, "the block's sample_rate_hz")?;
        match self.t0_ns {
            None => {
                self.t0_ns = Some(t0);
                self.block_rate = Some(rate);
            }
            Some(first) => {
                // In differences: times since 1970 in ns are not exact in f64.
                let since = (i128::from(t0) - i128::from(first)) as f64;
                let expect = self.values.len() as f64 * 1e9 / rate;
                if (since - expect).abs() > 0.5e9 / rate {
                    bail!(
                        "block at t0 = {t0} ns does not continue the previous one (expected {:.0} ns): samples are missing",
                        first as f64 + expect
                    );
                }
            }
        }
        if let Some(u) = unit {
            self.unit.get_or_insert_with(|| u.to_string());
        }
        self.values.extend(samples);
        Ok(())
    }

    fn set_layout(&mut self, l: Layout) -> Result<()> {
        if self.layout != Layout::Unknown && self.layout != l {
            bail!("the channel mixes sample blocks and one-sample messages");
        }
        self.layout = l;
        Ok(())
    }

    fn push_json(&mut self, log_time: u64, data: &[u8]) -> Result<()> {
        // Fast path for the one-key per-sample message once the channel is known to be
        // per-sample: what the general path would read, without a JSON tree.
        if self.layout == Layout::PerSample {
            if let Some(x) = super::fast_json::sample(data, &self.field) {
                self.times.push(log_time);
                self.values.push(x);
                return Ok(());
            }
        }
        // Fast path for piezoctl's blocks: straight into typed fields, no JSON tree
        // (no tree of values per block); anything else, or anything
        // wrong, goes the general way below, which names the problem.
        if self.layout != Layout::PerSample {
            let mut samples = std::mem::take(&mut self.scratch);
            samples.clear();
            let block = super::fast_json::block(data, &mut samples);
            let done = block.map(|b| {
                self.push_block(
                    b.t0_ns.unwrap_or(log_time),
                    b.rate,
                    b.unit,
                    samples.iter().copied(),
                )
            });
            self.scratch = samples;
            if let Some(done) = done {
                return done;
            }
            if let Ok(b) = serde_json::from_slice::<JsonBlock<'_>>(data) {
                return self.push_block(
                    b.t0_ns.unwrap_or(log_time),
                    b.sample_rate_hz,
                    b.unit.as_deref(),
                    b.values.iter().map(|v| v.unwrap_or(f64::NAN)),
                );
            }
        }
        let v: serde_json::Value = match serde_json::from_slice(data) {
            Ok(v) => v,
            Err(e) => {
                let text = String::from_utf8_lossy(data);
                if ["NaN", "Infinity"].iter().any(|w| text.contains(w)) {
                    bail!(
                        "holds a NaN or Infinity, which JSON cannot represent (write null or a finite number): {}",
                        truncate(&text)
                    );
                }
                bail!("not valid JSON ({e}): {}", truncate(&text));
            }
        };
        if let (Some(vals), Some(rate)) = (
            v.get("values").and_then(|x| x.as_array()),
            v.get("sample_rate_hz").and_then(|x| x.as_f64()),
        ) {
            let t0 = v.get("t0_ns").and_then(|x| x.as_u64()).unwrap_or(log_time);
            let mut samples = Vec::with_capacity(vals.len());
            for (i, x) in vals.iter().enumerate() {
                // piezoctl writes a non-finite sample as null.
                match x.as_f64() {
                    Some(f) => samples.push(f),
                    None if x.is_null() => samples.push(f64::NAN),
                    None => bail!("values[{i}] is not a number: {}", truncate(&x.to_string())),
                }
            }
            let unit = v.get("unit").and_then(|x| x.as_str());
            self.push_block(t0, rate, unit, samples.into_iter())?;
            return Ok(());
        }
        let mut cur = &v;
        for part in self.field.split('.') {
            match cur.get(part) {
                Some(next) => cur = next,
                None => {
                    let what = format!(
                        "no field `{}` (give the field path with --field): {}",
                        self.field,
                        truncate(&v.to_string())
                    );
                    if self.layout == Layout::Unknown {
                        self.not_numeric = Some(format!("json, {what}"));
                        return Ok(());
                    }
                    bail!("{what}");
                }
            }
        }
        let x = match cur.as_f64() {
            Some(x) => x,
            None if cur.is_null() => f64::NAN,
            None => {
                let what = format!(
                    "field `{}` is not a number: {}",
                    self.field,
                    truncate(&cur.to_string())
                );
                if self.layout == Layout::Unknown {
                    self.not_numeric = Some(format!("json, {what}"));
                    return Ok(());
                }
                bail!("{what}");
            }
        };
        self.set_layout(Layout::PerSample)?;
        self.times.push(log_time);
        self.values.push(x);
        Ok(())
    }

    /// The finished channel: its rate and start time from the layout's timing.
    pub fn finish(self) -> Result<Channel> {
        let meta_rate = match &self.meta_rate {
            None => None,
            Some(s) => match s.trim().parse::<f64>() {
                Ok(r) if r.is_finite() && r > 0.0 => Some(r),
                _ => bail!("channel metadata sample_rate_hz = `{s}` is not a positive number"),
            },
        };
        let (rate, t0_ns) = match self.layout {
            Layout::Unknown => bail!("no samples"),
            Layout::JsonBlocks => (
                self.block_rate.or(meta_rate).unwrap_or(f64::NAN),
                self.t0_ns.unwrap_or(0),
            ),
            Layout::PerSample => (
                rate_from_times(&self.times, &[], meta_rate).map_err(DecodeError::new)?,
                self.times[0],
            ),
            Layout::Arrays => (
                rate_from_times(&self.times, &self.counts, meta_rate).map_err(DecodeError::new)?,
                self.times[0],
            ),
        };
        check_rate(rate, "the sample rate")?;
        // Per-sample messages are stamped one by one: record::align puts them on a grid.
        // The seconds take the log times' place (the same allocation: no second array).
        let stamps_s = (self.layout == Layout::PerSample).then(|| in_seconds(self.times, t0_ns));
        Ok(Channel {
            name: self.topic,
            unit: self.unit,
            sample_rate_hz: round_rate(rate),
            t0_s: t0_ns as f64 * 1e-9,
            t0_ns: Some(t0_ns),
            values: self.values,
            stamps_s,
        })
    }
}

/// Log times `t` in seconds after `t0_ns`, in `t`'s allocation (`u64` and `f64` have
/// the same size and alignment, so the standard library collects in place).
fn in_seconds(t: Vec<u64>, t0_ns: u64) -> Vec<f64> {
    t.into_iter().map(|t| (t - t0_ns) as f64 * 1e-9).collect()
}

/// A sample rate from the file, within [`crate::record::SAMPLE_RATE_RANGE_HZ`] (1 mHz to
/// 1 GHz): `sample_rate_hz = 1e-300` would make a model with `ts_s = 1e300`.
fn check_rate(rate: f64, what: &str) -> Result<()> {
    let (lo, hi) = crate::record::SAMPLE_RATE_RANGE_HZ;
    if !(lo..=hi).contains(&rate) {
        bail!("{what} = {rate:e} Hz is outside the sample rates accepted, 1 mHz to 1 GHz");
    }
    Ok(())
}

/// At most 120 characters of `s`, for messages.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_in_seconds_take_the_log_times_place() {
        let t: Vec<u64> = (0..5000)
            .map(|k| 1_700_000_000_000_000_000 + 20_000 * k + k % 7)
            .collect();
        let want: Vec<f64> = t.iter().map(|&x| (x - t[0]) as f64 * 1e-9).collect();
        let (at, t0) = (t.as_ptr() as usize, t[0]);
        let s = in_seconds(t, t0);
        // The same allocation: no second array of the record's length.
        assert_eq!(s.as_ptr() as usize, at);
        assert_eq!(s, want);
    }

    fn channel(encoding: &str) -> mcap::Channel<'static> {
        mcap::Channel {
            id: 1,
            topic: "/y".into(),
            schema: None,
            message_encoding: encoding.into(),
            metadata: [("unit".to_string(), "um".to_string())].into(),
        }
    }

    #[test]
    fn json_per_sample_with_a_field_path_null_and_not_numeric_channels() {
        let mut a = Acc::new(&channel("json"), "data.pos").unwrap();
        a.push(0, br#"{"data": {"pos": 1.5}}"#).unwrap();
        a.push(20_000, br#"{"data": {"pos": null}}"#).unwrap();
        a.push(40_000, br#"{"data": {"pos": -2}}"#).unwrap();
        let e = a.push(60_000, br#"{"data": {}}"#).unwrap_err();
        assert!(format!("{e:#}").contains("message 3"), "{e:#}");
        let c = a.finish().unwrap();
        assert_eq!(c.values.len(), 3);
        assert!(c.values[1].is_nan());
        assert_eq!(
            (c.sample_rate_hz, c.unit.as_deref()),
            (50_000.0, Some("um"))
        );
        // A channel whose first message has no number at the path is not numeric.
        let mut s = Acc::new(&channel("json"), "value").unwrap();
        s.push(0, br#"{"state": "ok"}"#).unwrap();
        s.push(1, b"not even json").unwrap();
        assert!(s.not_numeric().unwrap().contains("no field `value`"));
        // NaN written by Python's json module gets its own message.
        let mut n = Acc::new(&channel("json"), "value").unwrap();
        let e = n.push(0, br#"{"value": NaN}"#).unwrap_err();
        assert!(format!("{e:#}").contains("NaN or Infinity"), "{e:#}");
        assert!(Acc::new(&channel("protobuf"), "value").is_err());
        assert!(Acc::new(&channel("cdr"), "value").is_err());
    }
}
