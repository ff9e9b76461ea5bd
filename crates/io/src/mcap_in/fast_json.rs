//! The two JSON message shapes read most, without building a JSON tree: the per-sample
//! message as other writers make it, `{"value": 1.25}` (one key, the field asked for, a
//! number or null), and piezoctl's block (`{"t0_ns", "sample_rate_hz", "unit",
//! "values"}`, `io::mcap_out`).
//!
//! [`sample`] and [`block`] answer only for those shapes and numbers they read the way
//! `serde_json` does (bit for bit: `float` rounds the digits exactly, the standard
//! parser takes what it does not cover); for anything else (other keys, nesting,
//! escapes, a number out of range, bad JSON) they answer `None` and the caller takes the
//! general `serde_json` path, so results and error messages are those of that path.

mod float;

/// The number (NaN for `null`) of a message that is exactly one object with one key
/// `field` (no `.` path), or `None` when the message is anything else.
pub fn sample(data: &[u8], field: &str) -> Option<f64> {
    if field.contains('.') {
        return None;
    }
    let mut p = Cursor { b: data, i: 0 };
    p.ws();
    p.eat(b'{')?;
    p.ws();
    p.eat(b'"')?;
    let key = p.b.get(p.i..p.i + field.len())?;
    if key != field.as_bytes() {
        return None;
    }
    p.i += field.len();
    p.eat(b'"')?;
    p.ws();
    p.eat(b':')?;
    p.ws();
    let x = if p.b.get(p.i..p.i + 4) == Some(b"null") {
        p.i += 4;
        f64::NAN
    } else {
        p.number()?
    };
    p.ws();
    p.eat(b'}')?;
    p.ws();
    (p.i == data.len()).then_some(x)
}

struct Cursor<'a> {
    b: &'a [u8],
    i: usize,
}

impl<'a> Cursor<'a> {
    fn ws(&mut self) {
        while matches!(self.b.get(self.i), Some(b' ' | b'\n' | b'\r' | b'\t')) {
            self.i += 1;
        }
    }

    fn eat(&mut self, c: u8) -> Option<()> {
        (self.b.get(self.i) == Some(&c)).then(|| self.i += 1)
    }

    /// Digits from here, accumulated into `w` (exact while at most 19 in all): how many.
    fn digits_into(&mut self, w: &mut u64) -> usize {
        let start = self.i;
        while let Some(chunk) = self.b.get(self.i..self.i + 8) {
            let mut a = [0u8; 8];
            a.copy_from_slice(chunk);
            let v = u64::from_le_bytes(a);
            // Eight ASCII digits at once (as fast_float does): each byte in b'0'..=b'9'.
            if (v.wrapping_add(0x4646_4646_4646_4646) | v.wrapping_sub(0x3030_3030_3030_3030))
                & 0x8080_8080_8080_8080
                != 0
            {
                break;
            }
            let v = v.wrapping_sub(0x3030_3030_3030_3030);
            let v = v.wrapping_mul(10).wrapping_add(v >> 8);
            let v = ((v & 0x0000_00ff_0000_00ff)
                .wrapping_mul(100 + (1_000_000 << 32))
                .wrapping_add(
                    ((v >> 16) & 0x0000_00ff_0000_00ff).wrapping_mul(1 + (10_000 << 32)),
                ))
                >> 32;
            *w = w.wrapping_mul(100_000_000).wrapping_add(v & 0xffff_ffff);
            self.i += 8;
        }
        while let Some(&c) = self.b.get(self.i) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            *w = w.wrapping_mul(10).wrapping_add(u64::from(d));
            self.i += 1;
        }
        self.i - start
    }

    /// A JSON number (RFC 8259 grammar), read as `serde_json` with `float_roundtrip`
    /// reads it, correctly rounded (an integer too: serde_json's u64/i64 converted to
    /// f64 rounds to nearest as the parser does; `-0` is -0.0 there as here): exactly by
    /// [`float::from_parts`] when it applies, else by the standard library's parser.
    /// `None` out of range, where serde_json fails.
    fn number(&mut self) -> Option<f64> {
        let start = self.i;
        let neg = self.eat(b'-').is_some();
        let int_start = self.i;
        let mut w = 0u64;
        let int = self.digits_into(&mut w);
        match int {
            0 => return None,
            n if n > 1 && self.b[int_start] == b'0' => return None,
            _ => {}
        }
        let mut frac = 0;
        if self.eat(b'.').is_some() {
            frac = self.digits_into(&mut w);
            if frac == 0 {
                return None;
            }
        }
        let mut exp: i64 = 0;
        if matches!(self.b.get(self.i), Some(b'e' | b'E')) {
            self.i += 1;
            let minus = self.b.get(self.i) == Some(&b'-');
            if matches!(self.b.get(self.i), Some(b'+' | b'-')) {
                self.i += 1;
            }
            let e0 = self.i;
            while let Some(&c) = self.b.get(self.i).filter(|c| c.is_ascii_digit()) {
                exp = (exp * 10 + i64::from(c - b'0')).min(1 << 24);
                self.i += 1;
            }
            if self.i == e0 {
                return None;
            }
            if minus {
                exp = -exp;
            }
        }
        if int + frac <= 19 {
            if let Some(x) = float::from_parts(neg, w, exp - frac as i64) {
                return Some(x);
            }
        }
        // ASCII by construction.
        let text = std::str::from_utf8(&self.b[start..self.i]).ok()?;
        let x: f64 = text.parse().ok()?;
        x.is_finite().then_some(x)
    }

    /// A string without escapes or control characters (which `serde_json` would
    /// decode or refuse): its bytes between the quotes.
    fn plain_string(&mut self) -> Option<&'a [u8]> {
        self.eat(b'"')?;
        let start = self.i;
        let len = self.b[start..].iter().position(|&c| c == b'"')?;
        let s = &self.b[start..start + len];
        if s.iter().any(|&c| c == b'\\' || c < 0x20) {
            return None;
        }
        self.i += len + 1;
        Some(s)
    }

    /// A JSON integer that fits a u64 (no sign, fraction or exponent), as serde_json
    /// reads a `u64` field.
    fn unsigned(&mut self) -> Option<u64> {
        let start = self.i;
        let mut v = 0u64;
        while let Some(&c) = self.b.get(self.i).filter(|c| c.is_ascii_digit()) {
            v = v.checked_mul(10)?.checked_add(u64::from(c - b'0'))?;
            self.i += 1;
        }
        let n = self.i - start;
        let next = self.b.get(self.i);
        if n == 0 || (n > 1 && self.b[start] == b'0') || matches!(next, Some(b'.' | b'e' | b'E')) {
            return None;
        }
        Some(v)
    }

    /// `[number or null, ...]`, null read as NaN, appended to `out`.
    fn values(&mut self, out: &mut Vec<f64>) -> Option<()> {
        self.eat(b'[')?;
        self.ws();
        if self.eat(b']').is_some() {
            return Some(());
        }
        loop {
            self.ws();
            if self.b.get(self.i..self.i + 4) == Some(b"null") {
                self.i += 4;
                out.push(f64::NAN);
            } else {
                out.push(self.number()?);
            }
            self.ws();
            match self.b.get(self.i) {
                Some(b',') => self.i += 1,
                Some(b']') => {
                    self.i += 1;
                    return Some(());
                }
                _ => return None,
            }
        }
    }
}

/// A piezoctl block message's fields (its samples went to the caller's buffer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block<'a> {
    /// `t0_ns`, when given.
    pub t0_ns: Option<u64>,
    /// `sample_rate_hz`.
    pub rate: f64,
    /// `unit`, when given.
    pub unit: Option<&'a str>,
}

/// A block message `{"t0_ns": u64, "sample_rate_hz": number, "unit": "..", "values":
/// [number or null, ..]}` (keys in any order, `t0_ns` and `unit` optional, no other
/// keys), its samples appended to `values` (null as NaN); `None` (and `values` as it
/// was) for anything else.
pub fn block<'a>(data: &'a [u8], values: &mut Vec<f64>) -> Option<Block<'a>> {
    let had = values.len();
    let got = block_into(data, values);
    if got.is_none() {
        values.truncate(had);
    }
    got
}

fn block_into<'a>(data: &'a [u8], values: &mut Vec<f64>) -> Option<Block<'a>> {
    let mut p = Cursor { b: data, i: 0 };
    let (mut t0_ns, mut rate, mut unit, mut seen_values) = (None, None, None, false);
    let mut t0_seen = false;
    p.ws();
    p.eat(b'{')?;
    loop {
        p.ws();
        let key = p.plain_string()?;
        p.ws();
        p.eat(b':')?;
        p.ws();
        match key {
            b"t0_ns" if !t0_seen => {
                t0_seen = true;
                if p.b.get(p.i..p.i + 4) == Some(b"null") {
                    p.i += 4;
                } else {
                    t0_ns = Some(p.unsigned()?);
                }
            }
            b"sample_rate_hz" if rate.is_none() => rate = Some(p.number()?),
            b"unit" if unit.is_none() => {
                if p.b.get(p.i..p.i + 4) == Some(b"null") {
                    p.i += 4;
                    unit = Some(None);
                } else {
                    unit = Some(Some(std::str::from_utf8(p.plain_string()?).ok()?));
                }
            }
            b"values" if !seen_values => {
                seen_values = true;
                p.values(values)?;
            }
            _ => return None,
        }
        p.ws();
        match p.b.get(p.i) {
            Some(b',') => p.i += 1,
            Some(b'}') => {
                p.i += 1;
                break;
            }
            _ => return None,
        }
    }
    p.ws();
    (p.i == data.len() && seen_values).then_some(())?;
    Some(Block {
        t0_ns,
        rate: rate?,
        unit: unit.flatten(),
    })
}

#[cfg(test)]
mod tests;
