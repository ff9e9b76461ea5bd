//! The per-sample JSON message as other writers make it, `{"value": 1.25}` (one key,
//! the field asked for, a number or null), read without building a JSON tree.
//!
//! [`sample`] answers only for that exact shape and a number it reads the way
//! `serde_json` does; for anything else (more keys, nesting, escapes, a number out of
//! range, bad JSON) it answers `None` and the caller takes the general `serde_json` path,
//! so results and error messages are those of that path.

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

pub(super) struct Cursor<'a> {
    pub(super) b: &'a [u8],
    pub(super) i: usize,
}

impl Cursor<'_> {
    pub(super) fn ws(&mut self) {
        while matches!(self.b.get(self.i), Some(b' ' | b'\n' | b'\r' | b'\t')) {
            self.i += 1;
        }
    }

    pub(super) fn eat(&mut self, c: u8) -> Option<()> {
        (self.b.get(self.i) == Some(&c)).then(|| self.i += 1)
    }

    pub(super) fn digits(&mut self) -> usize {
        let start = self.i;
        while self.b.get(self.i).is_some_and(u8::is_ascii_digit) {
            self.i += 1;
        }
        self.i - start
    }

    /// A JSON number (RFC 8259 grammar), as `serde_json` with `float_roundtrip` parses it
    /// (an integer too: serde_json's u64/i64 converted to f64 rounds to nearest as the
    /// parser does; `-0` is -0.0 there as here): correctly rounded. A mantissa of at most
    /// 2^53 with a decimal exponent within 22 is exact in f64, as is the power of ten,
    /// so one multiplication or division rounds it correctly (Clinger's fast path);
    /// anything else goes to the standard library's correctly rounded parser. `None`
    /// out of range, where serde_json fails.
    pub(super) fn number(&mut self) -> Option<f64> {
        let start = self.i;
        let neg = self.eat(b'-').is_some();
        let int_start = self.i;
        let mut w: u64 = 0;
        let mut nd = 0usize;
        let mut take = |c: u8, w: &mut u64| {
            nd += 1;
            *w = w.wrapping_mul(10).wrapping_add(u64::from(c - b'0'));
        };
        while let Some(&c) = self.b.get(self.i).filter(|c| c.is_ascii_digit()) {
            take(c, &mut w);
            self.i += 1;
        }
        let int_digits = self.i - int_start;
        match int_digits {
            0 => return None,
            n if n > 1 && self.b[int_start] == b'0' => return None,
            _ => {}
        }
        let mut frac = 0i32;
        if self.eat(b'.').is_some() {
            let f0 = self.i;
            while let Some(&c) = self.b.get(self.i).filter(|c| c.is_ascii_digit()) {
                take(c, &mut w);
                self.i += 1;
            }
            if self.i == f0 {
                return None;
            }
            frac = i32::try_from(self.i - f0).unwrap_or(i32::MAX);
        }
        let mut exp = 0i32;
        let mut exp_ok = true;
        if matches!(self.b.get(self.i), Some(b'e' | b'E')) {
            self.i += 1;
            let eneg = match self.b.get(self.i) {
                Some(b'-') => {
                    self.i += 1;
                    true
                }
                Some(b'+') => {
                    self.i += 1;
                    false
                }
                _ => false,
            };
            let e0 = self.i;
            while let Some(&c) = self.b.get(self.i).filter(|c| c.is_ascii_digit()) {
                exp = exp.saturating_mul(10).saturating_add(i32::from(c - b'0'));
                self.i += 1;
            }
            if self.i == e0 {
                return None;
            }
            exp_ok = self.i - e0 <= 4;
            if eneg {
                exp = -exp;
            }
        }
        let e10 = exp - frac;
        if nd <= 19 && exp_ok && w <= 1 << 53 && (-22..=22).contains(&e10) {
            let m = w as f64;
            let x = if e10 < 0 {
                m / POW10[e10.unsigned_abs() as usize]
            } else {
                m * POW10[e10 as usize]
            };
            return Some(if neg { -x } else { x });
        }
        // ASCII by construction.
        let text = std::str::from_utf8(&self.b[start..self.i]).ok()?;
        let x: f64 = text.parse().ok()?;
        x.is_finite().then_some(x)
    }
}

/// The powers of ten that f64 holds exactly.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

#[cfg(test)]
mod tests;
