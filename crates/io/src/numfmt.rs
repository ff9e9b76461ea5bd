//! Numbers as files write them: the value the user meant, not the rounding noise of the
//! arithmetic that produced it. `1 / (1 / 33e-6)` is `3.2999999999999996e-5` and
//! `3 * 2e-5` is `6.000000000000001e-5`; both are within two units in the last place of
//! a decimal of at most 12 significant digits (`3.3e-5`, `6e-5`), and [`tidy`] gives
//! that decimal's `f64`, which Rust then prints in its shortest round-trip form. Twelve
//! digits, so that a value with real digits is hardly ever within two ulps of one (about
//! once in a thousand), while that of one product or reciprocal of short decimals is. A value
//! no short decimal is that close to (`1 / 30000 = 3.3333333333333335e-5`) is kept.

/// `v`, or the nearest `f64` of the decimal of at most 12 significant digits within two
/// units in the last place of `v` (see the module's doc). Not finite or zero: `v`.
pub fn tidy(v: f64) -> f64 {
    if !v.is_finite() || v == 0.0 {
        return v;
    }
    let Ok(p) = format!("{v:.11e}").parse::<f64>() else {
        return v;
    };
    let a = v.abs();
    let ulp = f64::from_bits(a.to_bits() + 1) - a;
    if (p - v).abs() <= 2.0 * ulp { p } else { v }
}

/// [`tidy`] in Rust's shortest round-trip Display form (`0.00006`), as CSV cells; TOML
/// writers print `tidy(v)` with `{:?}` (`6e-5`).
pub fn tidy_display(v: f64) -> String {
    let t = tidy(v);
    // A negative zero reads as a sign error in a table: 0.
    if t == 0.0 { "0".into() } else { format!("{t}") }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_noise_goes_real_digits_stay() {
        assert_eq!(format!("{:?}", tidy(1.0 / (1.0 / 33e-6))), "3.3e-5");
        assert_eq!(format!("{}", tidy(3.0 * 2e-5)), "0.00006");
        assert_eq!(format!("{:?}", tidy(20.0 * 1e-6)), "2e-5");
        // No short decimal within two ulps: kept, to the last digit.
        assert_eq!(tidy(1.0 / 30000.0), 1.0 / 30000.0);
        assert_eq!(tidy(0.13462838577482963), 0.13462838577482963);
        assert_eq!(tidy(0.8648178957036186), 0.8648178957036186);
        assert!(tidy(f64::NAN).is_nan());
        assert_eq!(tidy_display(-0.0), "0");
        assert_eq!(tidy_display(-0.0 * 1.0), "0");
    }
}
