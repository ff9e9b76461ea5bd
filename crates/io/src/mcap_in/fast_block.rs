//! piezoctl's JSON block message (`io::mcap_out`), `{"t0_ns": 0, "sample_rate_hz":
//! 50000, "unit": "V", "values": [0, 0.0754, ...]}`, read without serde: the keys in
//! any order, each at most once, `sample_rate_hz` and `values` present; `t0_ns` a plain
//! unsigned integer, `unit` a string without escapes (or null), each value a number or
//! null (NaN). The numbers are read by the standard library's correctly rounded parser
//! ([`super::fast_json`]), which gives the bits `serde_json` with `float_roundtrip`
//! gives.
//!
//! [`block`] answers only for that shape; for anything else (another key, an escape, a
//! number out of range, bad JSON) it answers `None` and the caller takes the serde path,
//! so results and error messages are that path's.

use super::fast_json::Cursor;

/// A block's fields; its samples were appended to the caller's buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block<'a> {
    pub t0_ns: Option<u64>,
    pub sample_rate_hz: f64,
    pub unit: Option<&'a str>,
}

/// Read `data` as a block, its samples appended to `values` (cleared first); `None`
/// when it is not exactly that shape (then `values` holds nothing to use).
pub fn block<'a>(data: &'a [u8], values: &mut Vec<f64>) -> Option<Block<'a>> {
    values.clear();
    let mut p = Cursor { b: data, i: 0 };
    let (mut t0, mut rate, mut unit, mut seen_values, mut seen_t0, mut seen_unit) =
        (None, None, None, false, false, false);
    p.ws();
    p.eat(b'{')?;
    loop {
        p.ws();
        p.eat(b'"')?;
        let start = p.i;
        while p.b.get(p.i).is_some_and(|&c| c != b'"' && c != b'\\') {
            p.i += 1;
        }
        let key = &p.b[start..p.i];
        p.eat(b'"')?;
        p.ws();
        p.eat(b':')?;
        p.ws();
        match key {
            b"t0_ns" if !seen_t0 => {
                seen_t0 = true;
                t0 = if p.null() { None } else { Some(p.unsigned()?) };
            }
            b"sample_rate_hz" if rate.is_none() => rate = Some(p.number()?),
            b"unit" if !seen_unit => {
                seen_unit = true;
                unit = if p.null() { None } else { Some(p.plain_string()?) };
            }
            b"values" if !seen_values => {
                seen_values = true;
                p.values(values)?;
            }
            _ => return None,
        }
        p.ws();
        if p.eat(b'}').is_some() {
            break;
        }
        p.eat(b',')?;
    }
    p.ws();
    (p.i == data.len() && seen_values).then_some(Block {
        t0_ns: t0,
        sample_rate_hz: rate?,
        unit,
    })
}

impl<'a> Cursor<'a> {
    /// `null`, eaten.
    fn null(&mut self) -> bool {
        let is = self.b.get(self.i..self.i + 4) == Some(b"null");
        if is {
            self.i += 4;
        }
        is
    }

    /// Digits without a leading zero (but `0`), that fit a u64.
    fn unsigned(&mut self) -> Option<u64> {
        let start = self.i;
        let n = self.digits();
        if n == 0 || (n > 1 && self.b[start] == b'0') {
            return None;
        }
        if matches!(self.b.get(self.i), Some(b'.' | b'e' | b'E')) {
            return None;
        }
        std::str::from_utf8(&self.b[start..self.i])
            .ok()?
            .parse()
            .ok()
    }

    /// A string of printable ASCII without escapes.
    fn plain_string(&mut self) -> Option<&'a str> {
        self.eat(b'"')?;
        let start = self.i;
        while self
            .b
            .get(self.i)
            .is_some_and(|&c| (0x20..0x7f).contains(&c) && c != b'"' && c != b'\\')
        {
            self.i += 1;
        }
        let s = std::str::from_utf8(&self.b[start..self.i]).ok()?;
        self.eat(b'"')?;
        Some(s)
    }

    /// `[` numbers or nulls `]` into `out`.
    fn values(&mut self, out: &mut Vec<f64>) -> Option<()> {
        self.eat(b'[')?;
        self.ws();
        if self.eat(b']').is_some() {
            return Some(());
        }
        loop {
            self.ws();
            out.push(if self.null() { f64::NAN } else { self.number()? });
            self.ws();
            if self.eat(b']').is_some() {
                return Some(());
            }
            self.eat(b',')?;
        }
    }
}

#[cfg(test)]
mod tests;
