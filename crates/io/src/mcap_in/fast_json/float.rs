//! A decimal number's digits and exponent, `w * 10^q`, to the nearest f64 (ties to even,
//! as the standard library's parser and `serde_json` with `float_roundtrip` round),
//! by exact arithmetic where it is cheap: `w` below 10^19 and `q` in -19..=19, which
//! covers every shortest round-trip decimal of a double from 1e-19 to 1e19 with at most
//! 19 digits. Elsewhere the caller uses the standard parser.
//!
//! - `w < 2^53`, `q` in -22..=22: Clinger's fast path, `w` and `10^|q|` are exact
//!   doubles and one multiplication or division rounds correctly.
//! - `q >= 0`: `w * 10^q` is an exact `u128`; the cast to f64 rounds it correctly.
//! - `q < 0`: with `d = 10^-q` and `n = w * 2^s` (`s` chosen so that the quotient has
//!   at least 56 bits), `floor(n / d)` with its lowest bit set when the division has a
//!   remainder (round to odd) casts to the correctly rounded f64 of `n / d`: at least
//!   three bits lie below the rounding point, so the sticky bit decides only ties,
//!   and only in the right direction. Scaling by `2^-s` is exact (the result lies in
//!   1e-19 .. 2^64, far from overflow and the subnormals).

/// 10^k for k in 0..=19 (10^19 < 2^64).
const POW10: [u64; 20] = {
    let mut p = [1u64; 20];
    let mut k = 1;
    while k < 20 {
        p[k] = p[k - 1] * 10;
        k += 1;
    }
    p
};

/// 10^k for k in 0..=22, exact in f64.
const POW10_F64: [f64; 23] = {
    let mut p = [1.0f64; 23];
    let mut k = 1;
    while k < 23 {
        p[k] = p[k - 1] * 10.0;
        k += 1;
    }
    p
};

/// The f64 nearest `(-1)^neg * w * 10^q`, or `None` where this method does not apply
/// (`q` outside -19..=19 with `w` non-zero, or outside -22..=22 when `w < 2^53`).
pub(super) fn from_parts(neg: bool, w: u64, q: i64) -> Option<f64> {
    let x = if w == 0 {
        0.0
    } else if w < 1 << 53 && (-22..=22).contains(&q) {
        // Clinger's fast path: both operands exact, one correctly rounded operation.
        if q >= 0 {
            w as f64 * POW10_F64[q as usize]
        } else {
            w as f64 / POW10_F64[(-q) as usize]
        }
    } else if (0..=19).contains(&q) {
        (u128::from(w) * u128::from(POW10[q as usize])) as f64
    } else if (-19..0).contains(&q) {
        let d = POW10[(-q) as usize];
        let (lw, ld) = (64 - w.leading_zeros(), 64 - d.leading_zeros());
        // n / d > 2^(lw - 1 + s - ld) >= 2^55; n < 2^(lw + s) <= 2^120.
        let s = (56 + ld).saturating_sub(lw);
        let n = u128::from(w) << s;
        let (quot, rem) = (n / u128::from(d), n % u128::from(d));
        // quot < 2^57 (or w / d < 2^64 when s is 0): a u64.
        let odd = quot as u64 | u64::from(rem != 0);
        odd as f64 * f64::from_bits(u64::from(1023 - s) << 52)
    } else {
        return None;
    };
    Some(if neg { -x } else { x })
}

#[cfg(test)]
mod tests {
    use super::from_parts;

    /// The standard library's correctly rounded parse of `w e q`.
    fn std_parse(neg: bool, w: u64, q: i64) -> f64 {
        let t = format!("{}{w}e{q}", if neg { "-" } else { "" });
        t.parse().unwrap()
    }

    #[test]
    fn exact_integer_arithmetic_rounds_as_the_standard_parser() {
        let mut s = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut n = 0;
        for k in 0..300_000u64 {
            let r = next();
            // Every digit count from 1 to 19, every exponent in range.
            let digits = (k % 19) as u32 + 1;
            let w = r % 10u64.pow(digits);
            let q = (next() % 45) as i64 - 22;
            let neg = r & 1 == 1;
            let Some(got) = from_parts(neg, w, q) else {
                assert!(q.abs() > 19 && w >= 1 << 53, "{w}e{q}");
                continue;
            };
            assert_eq!(got.to_bits(), std_parse(neg, w, q).to_bits(), "{w}e{q}");
            n += 1;
        }
        // Shortest round-trip text of random doubles, as writers print them.
        for _ in 0..300_000 {
            let scale = 10f64.powi((next() % 25) as i32 - 12);
            let sign = if next() & 1 == 1 { -1.0 } else { 1.0 };
            let x = sign * (next() >> 11) as f64 / (1u64 << 53) as f64 * scale;
            let t = format!("{x:e}");
            let (m, e) = t.split_once('e').unwrap();
            let (int, frac) = m.split_once('.').unwrap_or((m, ""));
            let w: u64 = format!("{int}{frac}")
                .trim_start_matches('-')
                .parse()
                .unwrap();
            let q = e.parse::<i64>().unwrap() - frac.len() as i64;
            if let Some(got) = from_parts(x < 0.0, w, q) {
                assert_eq!(got.to_bits(), x.to_bits(), "{t}");
                n += 1;
            }
        }
        assert!(n > 420_000, "{n}");
        // Halfway cases: 2^53 + 1 and its neighbours, and ties at every scale.
        for (w, q) in [
            (9007199254740993, 0),
            (9007199254740995, 0),
            (90071992547409930, -1),
            (90071992547409931, -1),
            (4503599627370497, -1),
            (1, -19),
            (9999999999999999999, -19),
            (9999999999999999999, 19),
            (18446744073709551615, -3),
            (2, 0),
            (17976931348623157, 19),
        ] {
            assert_eq!(
                from_parts(false, w, q).unwrap().to_bits(),
                std_parse(false, w, q).to_bits(),
                "{w}e{q}"
            );
        }
        assert_eq!(
            from_parts(true, 0, 400).unwrap().to_bits(),
            (-0.0f64).to_bits()
        );
        assert!(from_parts(false, 1 << 53, 20).is_none() && from_parts(false, 1, -23).is_none());
    }
}
