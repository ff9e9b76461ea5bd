//! The mutations of the fuzz targets (issue 11): bit flips, truncations, inserted and
//! deleted bytes, huge length fields, reordered, dropped and duplicated MCAP records
//! (chunks among them), non-UTF-8 bytes and absurd numbers in text. Deterministic: a
//! case is its 64-bit seed (proptest draws and reports it), so a failure reproduces.
//!
//! Shared by the `piezo-io` fuzz targets and the unit-parser target of the binary
//! (included there by `#[path]`).

#![allow(dead_code)]

/// SplitMix64: small, seeded, good enough to pick mutations.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    pub fn pick<'a, T>(&mut self, v: &'a [T]) -> &'a T {
        &v[self.below(v.len())]
    }
}

/// What the bytes are, for the structure-aware mutations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// An MCAP file: records may be dropped, duplicated, swapped, their lengths made huge.
    Mcap,
    /// Text (TOML, CSV, a unit): numbers may become absurd, lines duplicated or dropped.
    Text,
    /// A binary file without MCAP's records (MAT, NumPy, TDMS): besides the byte-level
    /// damage, absurd f64 values (NaN, inf, 1e308, subnormal) at 8-byte boundaries.
    Binary,
}

const HUGE: [u64; 7] = [
    1 << 62,
    u64::MAX,
    1 << 32,
    (1 << 31) - 1,
    1 << 40,
    u64::MAX - 8,
    0,
];

const ABSURD: [&str; 14] = [
    "1e308",
    "-1e308",
    "1e-320",
    "5e-324",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "-0",
    "99999999999999999999999999",
    "1e400",
    "0x10",
    "1_000",
    "18446744073709551616",
];

/// One to four mutations of `seed`.
pub fn mutate(seed: &[u8], kind: Kind, rng: &mut Rng) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let ops = match kind {
            Kind::Mcap => 9,
            Kind::Text => 10,
            Kind::Binary => 8,
        };
        match rng.below(ops) {
            0 | 1 => flip_bits(&mut b, rng),
            2 => {
                let at = rng.below(b.len() + 1);
                b.truncate(at);
            }
            3 => insert_bytes(&mut b, rng),
            4 => {
                if !b.is_empty() {
                    let at = rng.below(b.len());
                    let n = (1 + rng.below(64)).min(b.len() - at);
                    b.drain(at..at + n);
                }
            }
            5 => huge_field(&mut b, rng),
            6 => splice(&mut b, rng),
            7 | 8 if kind == Kind::Mcap => records(&mut b, rng),
            7 if kind == Kind::Binary => absurd_f64(&mut b, rng),
            7 => absurd_number(&mut b, rng),
            8 => lines(&mut b, rng),
            _ => absurd_number(&mut b, rng),
        }
    }
    b
}

fn flip_bits(b: &mut [u8], rng: &mut Rng) {
    if b.is_empty() {
        return;
    }
    for _ in 0..1 + rng.below(8) {
        let i = rng.below(b.len());
        b[i] ^= 1 << rng.below(8);
    }
}

fn insert_bytes(b: &mut Vec<u8>, rng: &mut Rng) {
    let at = rng.below(b.len() + 1);
    let n = 1 + rng.below(32);
    let bytes: Vec<u8> = (0..n)
        .map(|_| match rng.below(4) {
            // Not UTF-8: a lone continuation byte, an invalid lead, a surrogate half.
            0 => *rng.pick(&[0x80u8, 0xff, 0xc0, 0xed, 0xfe]),
            1 => *rng.pick(b"0123456789.,-e\n\"[]{}=#"),
            _ => rng.next() as u8,
        })
        .collect();
    b.splice(at..at, bytes);
}

/// A huge or zero u64 or u32, little-endian, at a random place (a length field, a count,
/// an offset, a size).
fn huge_field(b: &mut [u8], rng: &mut Rng) {
    let v = *rng.pick(&HUGE);
    let (bytes, n) = if rng.below(2) == 0 {
        (v.to_le_bytes().to_vec(), 8)
    } else {
        ((v as u32).to_le_bytes().to_vec(), 4)
    };
    if b.len() >= n {
        let at = rng.below(b.len() - n + 1);
        b[at..at + n].copy_from_slice(&bytes);
    }
}

/// A piece of the file copied over another place.
fn splice(b: &mut Vec<u8>, rng: &mut Rng) {
    if b.len() < 2 {
        return;
    }
    let from = rng.below(b.len());
    let n = (1 + rng.below(256)).min(b.len() - from);
    let piece = b[from..from + n].to_vec();
    let at = rng.below(b.len());
    b.splice(at..at, piece);
}

/// The top-level records of an MCAP file: `(start, end)` of each, after the magic.
pub fn record_spans(b: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut at = 8;
    while at + 9 <= b.len() {
        let len = u64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap());
        let Some(end) = (at as u64 + 9)
            .checked_add(len)
            .filter(|&e| e <= b.len() as u64)
        else {
            break;
        };
        spans.push((at, end as usize));
        at = end as usize;
    }
    spans
}

/// Drop, duplicate or swap whole records (chunks among them), or make one's length huge.
fn records(b: &mut Vec<u8>, rng: &mut Rng) {
    let spans = record_spans(b);
    if spans.len() < 2 {
        return flip_bits(b, rng);
    }
    let i = rng.below(spans.len());
    let j = rng.below(spans.len());
    let (s, e) = spans[i];
    match rng.below(4) {
        0 => {
            b.drain(s..e);
        }
        1 => {
            let r = b[s..e].to_vec();
            let at = spans[j].0;
            b.splice(at..at, r);
        }
        2 if i != j => {
            let (a, z) = if i < j {
                (spans[i], spans[j])
            } else {
                (spans[j], spans[i])
            };
            let mut out = b[..a.0].to_vec();
            out.extend_from_slice(&b[z.0..z.1]);
            out.extend_from_slice(&b[a.1..z.0]);
            out.extend_from_slice(&b[a.0..a.1]);
            out.extend_from_slice(&b[z.1..]);
            *b = out;
        }
        _ => {
            let v = *rng.pick(&HUGE);
            b[s + 1..s + 9].copy_from_slice(&v.to_le_bytes());
        }
    }
}

/// An absurd f64 (little- or big-endian) over 8 bytes at an 8-byte boundary, where
/// binary formats keep their samples.
fn absurd_f64(b: &mut [u8], rng: &mut Rng) {
    const V: [f64; 8] = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e308,
        -1e308,
        5e-324,
        0.0,
        1e300,
    ];
    if b.len() < 8 {
        return flip_bits(b, rng);
    }
    let at = rng.below(b.len() / 8) * 8;
    let v = *rng.pick(&V);
    let bytes = if rng.below(2) == 0 {
        v.to_le_bytes()
    } else {
        v.to_be_bytes()
    };
    b[at..at + 8].copy_from_slice(&bytes);
}

/// A run of digits (with sign, point and exponent) replaced by an absurd number.
fn absurd_number(b: &mut Vec<u8>, rng: &mut Rng) {
    let starts: Vec<usize> = (0..b.len())
        .filter(|&i| b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric()))
        .collect();
    if starts.is_empty() {
        return insert_bytes(b, rng);
    }
    let s = *rng.pick(&starts);
    let mut e = s;
    while e < b.len() && (b[e].is_ascii_digit() || b"+-.eE".contains(&b[e])) {
        e += 1;
    }
    let with = rng.pick(&ABSURD).as_bytes().to_vec();
    b.splice(s..e, with);
}

/// A line duplicated, dropped or moved.
fn lines(b: &mut Vec<u8>, rng: &mut Rng) {
    let mut ls: Vec<Vec<u8>> = b.split(|&c| c == b'\n').map(|l| l.to_vec()).collect();
    if ls.is_empty() {
        return;
    }
    let i = rng.below(ls.len());
    match rng.below(3) {
        0 => {
            let l = ls[i].clone();
            for _ in 0..1 + rng.below(3) {
                ls.insert(i, l.clone());
            }
        }
        1 => {
            ls.remove(i);
        }
        _ => {
            let l = ls.remove(i);
            let j = rng.below(ls.len() + 1);
            ls.insert(j, l);
        }
    }
    *b = ls.join(&b'\n');
}

/// The same MCAP file with every CRC zeroed (chunks, DataEnd, Footer): "not stored",
/// so that mutated messages reach the decoders instead of the CRC checks.
pub fn strip_crcs(b: &[u8]) -> Vec<u8> {
    let mut out = b.to_vec();
    for (s, e) in record_spans(b) {
        let body = s + 9;
        let zero = match b[s] {
            0x06 if e - body >= 28 => Some(body + 24),
            0x0f if e - body >= 4 => Some(body),
            0x02 if e - body >= 20 => Some(body + 16),
            _ => None,
        };
        if let Some(z) = zero {
            out[z..z + 4].fill(0);
        }
    }
    out
}

/// How many cases each target runs: `PIEZO_FUZZ_CASES`, or `default`.
pub fn cases(default: u32) -> u32 {
    std::env::var("PIEZO_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
