//! A decimal number's digits and exponent, `w * 10^q`, to the nearest f64 (ties to even,
//! as the standard library's parser and `serde_json` with `float_roundtrip` round),
//! by exact arithmetic where it is cheap: `w` below 10^19 and `q` in -19..=19, which
//! covers every shortest round-trip decimal of a double from 1e-19 to 1e19 with at most
//! 19 digits. Elsewhere the caller uses the standard parser.
//!
//! - `q` in -19..=-1 (the samples writers print, `0.15080903823843764`): one 64 x 128-bit
//!   product with a reciprocal of `5^-q` rounded up ([`lemire`], the step of Eisel and
//!   Lemire's algorithm, which the standard library's parser takes too), which decides
//!   the rounding unless the product lies within its own error of a rounding boundary:
//!   then (values a double holds exactly, ties, about one other number in 2^64)
//!   Clinger's fast path when `w < 2^53`, else the exact quotient below.
//! - `w < 2^53`, `q` in -22..=22: Clinger's fast path, `w` and `10^|q|` are exact
//!   doubles and one multiplication or division rounds correctly.
//! - `q >= 0`: `w * 10^q` is an exact `u128`; the cast to f64 rounds it correctly.
//! - The exact quotient: with `d = 10^-q` and `n = w * 2^s` (`s` chosen so that the
//!   quotient has at least 56 bits), `floor(n / d)` with its lowest bit set when the
//!   division has a remainder (round to odd) casts to the correctly rounded f64 of
//!   `n / d`: at least three bits lie below the rounding point, so the sticky bit
//!   decides only ties, and only in the right direction. Scaling by `2^-s` is exact
//!   (the result lies in 1e-19 .. 2^64, far from overflow and the subnormals).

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

/// `(T_k, b_k)` for k in 1..=19 (index 0 unused): `T_k = floor(2^b_k / 5^k) + 1` with
/// `b_k = z_k + 127`, `z_k` the bit length of `5^k`: `2^127 < T_k < 2^128`, and `T_k`
/// exceeds the exact `2^b_k / 5^k` (that is, `5^-k 2^b_k`) by more than 0, at most 1.
const RECIP5: [(u128, u32); 20] = {
    let mut t = [(0u128, 0u32); 20];
    let mut k = 1;
    let mut d = 1u64;
    while k < 20 {
        d *= 5;
        let b = (64 - d.leading_zeros()) + 127;
        // Long division of 2^b (three 64-bit limbs) by d < 2^64.
        let mut limbs = [0u64; 3];
        limbs[(b / 64) as usize] = 1 << (b % 64);
        let mut q = [0u64; 3];
        let mut rem = 0u128;
        let mut i = 3;
        while i > 0 {
            i -= 1;
            let cur = (rem << 64) | limbs[i] as u128;
            q[i] = (cur / d as u128) as u64;
            rem = cur % d as u128;
        }
        assert!(q[2] == 0 && rem != 0);
        let v = ((q[1] as u128) << 64) | q[0] as u128;
        assert!(v >> 127 == 1 && v != u128::MAX);
        t[k] = (v + 1, b);
        k += 1;
    }
    t
};

/// The f64 nearest `w * 10^-k` for `w > 0`, `k` in 1..=19, when one product decides it
/// (`None` otherwise: the caller takes the exact quotient).
///
/// `P = (w 2^lz) T_k` (192 bits, `lz` normalising `w` to 64 bits) exceeds the exact
/// `P* = (w 2^lz) 2^b_k / 5^k` by less than `2^64`, and `w 10^-k = P* 2^-(lz + k + b_k)`.
/// Rounding to 53 bits looks at `P*` in units of `2^(128 + sh)` (`sh` = 9 or 10, the 54
/// bits above them being the mantissa and its rounding bit). Unless the bits of `P`
/// from 64 up to that unit are all zero, `P*` and `P` lie strictly inside the same unit,
/// so the rounding bit of `P` says on which side of the halfway point `P*` lies (never
/// on it: an exact tie leaves those bits zero and is sent back).
fn lemire(w: u64, k: usize) -> Option<f64> {
    let (t, b) = RECIP5[k];
    let lz = w.leading_zeros();
    let wn = u128::from(w << lz);
    // H = floor(P / 2^64), P = wn * T: hi and lo words of H.
    let h = wn * (t >> 64) + ((wn * (t & u128::from(u64::MAX))) >> 64);
    let (hi, lo) = ((h >> 64) as u64, h as u64);
    let sh = (hi >> 63) as u32 + 9;
    if lo == 0 && hi & ((1 << sh) - 1) == 0 {
        return None;
    }
    // 54 bits: the mantissa and the rounding bit; round half up (no ties here).
    let mut m = ((hi >> sh) + 1) >> 1;
    // w 10^-k = m 2^(129 + sh - lz - k - b) with m in [2^52, 2^53]: exponent 52 above.
    let mut e = 181 + sh as i32 - lz as i32 - k as i32 - b as i32;
    if m == 1 << 53 {
        m = 1 << 52;
        e += 1;
    }
    let biased = e + 1023;
    if !(1..=2046).contains(&biased) {
        return None;
    }
    Some(f64::from_bits(
        ((biased as u64) << 52) | (m & ((1 << 52) - 1)),
    ))
}

/// The f64 nearest `w * 10^q`, `q` in -19..=-1, by the exact quotient (module doc).
fn exact_quotient(w: u64, q: i64) -> f64 {
    let d = POW10[(-q) as usize];
    let (lw, ld) = (64 - w.leading_zeros(), 64 - d.leading_zeros());
    // n / d > 2^(lw - 1 + s - ld) >= 2^55; n < 2^(lw + s) <= 2^120.
    let s = (56 + ld).saturating_sub(lw);
    let n = u128::from(w) << s;
    let (quot, rem) = (n / u128::from(d), n % u128::from(d));
    // quot < 2^57 (or w / d < 2^64 when s is 0): a u64.
    let odd = quot as u64 | u64::from(rem != 0);
    odd as f64 * f64::from_bits(u64::from(1023 - s) << 52)
}

/// The f64 nearest `(-1)^neg * w * 10^q`, or `None` where this method does not apply
/// (`q` outside -19..=19 with `w` non-zero, or outside -22..=22 when `w < 2^53`).
pub(super) fn from_parts(neg: bool, w: u64, q: i64) -> Option<f64> {
    let x = if w == 0 {
        0.0
    } else if (-19..0).contains(&q) {
        let k = (-q) as usize;
        match lemire(w, k) {
            Some(x) => x,
            // Values a double holds exactly (0.5, 0.125) and ties land here.
            None if w < 1 << 53 => w as f64 / POW10_F64[k],
            None => exact_quotient(w, q),
        }
    } else if w < 1 << 53 && (-22..=22).contains(&q) {
        // Clinger's fast path: both operands exact, one correctly rounded operation.
        if q >= 0 {
            w as f64 * POW10_F64[q as usize]
        } else {
            w as f64 / POW10_F64[(-q) as usize]
        }
    } else if (0..=19).contains(&q) {
        (u128::from(w) * u128::from(POW10[q as usize])) as f64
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

    #[test]
    fn the_one_product_rounds_as_the_exact_quotient_or_declines() {
        let mut s = 0x1234_5678_9abc_def1_u64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut declined = 0;
        // 16 to 19 digits (the 17-digit samples writers print), every negative exponent.
        for i in 0..400_000u64 {
            let w = (next() % 10u64.pow((i % 4) as u32 + 16)) | 1;
            let k = (next() % 19) as usize + 1;
            let exact = super::exact_quotient(w, -(k as i64));
            match super::lemire(w, k) {
                Some(x) => assert_eq!(x.to_bits(), exact.to_bits(), "{w}e-{k}"),
                None => declined += 1,
            }
            assert_eq!(exact.to_bits(), std_parse(false, w, -(k as i64)).to_bits());
        }
        // Declined: the values a double holds exactly (w a multiple of 5^k, short
        // enough), about 0.5 % of these.
        assert!(declined < 4_000, "{declined}");
        // Exact ties (an odd 54-bit multiple of a power of two) and values a double
        // holds exactly: declined, and read right by the fallbacks.
        for m in [(1u64 << 53) + 1, (1 << 53) + 3, (1 << 54) - 1, 12345] {
            for j in 1..=19u32 {
                let Some(w) = m.checked_mul(5u64.pow(j)).filter(|&w| w < 10u64.pow(19)) else {
                    continue;
                };
                assert!(super::lemire(w, j as usize).is_none(), "{w}e-{j}");
                let got = from_parts(false, w, -i64::from(j)).unwrap();
                assert_eq!(got.to_bits(), std_parse(false, w, -i64::from(j)).to_bits());
            }
        }
    }
}
