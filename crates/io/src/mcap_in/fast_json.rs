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

struct Cursor<'a> {
    b: &'a [u8],
    i: usize,
}

impl Cursor<'_> {
    fn ws(&mut self) {
        while matches!(self.b.get(self.i), Some(b' ' | b'\n' | b'\r' | b'\t')) {
            self.i += 1;
        }
    }

    fn eat(&mut self, c: u8) -> Option<()> {
        (self.b.get(self.i) == Some(&c)).then(|| self.i += 1)
    }

    fn digits(&mut self) -> usize {
        let start = self.i;
        while self.b.get(self.i).is_some_and(u8::is_ascii_digit) {
            self.i += 1;
        }
        self.i - start
    }

    /// A JSON number (RFC 8259 grammar), parsed by the standard library's correctly
    /// rounded parser, as `serde_json` with `float_roundtrip` parses it (an integer too:
    /// serde_json's u64/i64 converted to f64 rounds to nearest as the parser does; `-0`
    /// is -0.0 there as here). `None` out of range, where serde_json fails.
    fn number(&mut self) -> Option<f64> {
        let start = self.i;
        self.eat(b'-');
        let int_start = self.i;
        match self.digits() {
            0 => return None,
            n if n > 1 && self.b[int_start] == b'0' => return None,
            _ => {}
        }
        if self.eat(b'.').is_some() && self.digits() == 0 {
            return None;
        }
        if matches!(self.b.get(self.i), Some(b'e' | b'E')) {
            self.i += 1;
            if matches!(self.b.get(self.i), Some(b'+' | b'-')) {
                self.i += 1;
            }
            if self.digits() == 0 {
                return None;
            }
        }
        // ASCII by construction.
        let text = std::str::from_utf8(&self.b[start..self.i]).ok()?;
        let x: f64 = text.parse().ok()?;
        x.is_finite().then_some(x)
    }
}

#[cfg(test)]
mod tests;
