//! Quantities with units on the command line: `1um`, `0.25 um`, `20us`, `50kHz`, `500V`.
//!
//! A bare number is rejected wherever a unit is needed (`--step 1`: one what?). Each
//! quantity kind converts to the unit the libraries use internally: micrometres for
//! position, seconds for time, hertz for frequency, volts for voltage.

use std::fmt;

/// What a quantity measures; decides which units are accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Displacement; canonical unit micrometre.
    Length,
    /// Duration; canonical unit second.
    Time,
    /// Frequency; canonical unit hertz.
    Frequency,
    /// Voltage; canonical unit volt.
    Voltage,
}

impl Kind {
    fn units(self) -> &'static [(&'static str, f64)] {
        match self {
            Kind::Length => &[
                ("nm", 1e-3),
                ("um", 1.0),
                ("µm", 1.0),
                ("μm", 1.0),
                ("mm", 1e3),
                ("m", 1e6),
            ],
            Kind::Time => &[
                ("ns", 1e-9),
                ("us", 1e-6),
                ("µs", 1e-6),
                ("μs", 1e-6),
                ("ms", 1e-3),
                ("s", 1.0),
                ("min", 60.0),
            ],
            Kind::Frequency => &[("Hz", 1.0), ("kHz", 1e3), ("MHz", 1e6)],
            Kind::Voltage => &[("mV", 1e-3), ("V", 1.0), ("kV", 1e3)],
        }
    }

    fn canonical(self) -> &'static str {
        match self {
            Kind::Length => "um",
            Kind::Time => "s",
            Kind::Frequency => "Hz",
            Kind::Voltage => "V",
        }
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = self.units().iter().map(|(u, _)| *u).collect();
        write!(f, "{}", names.join(", "))
    }
}

/// Parse `text` as a quantity of `kind`, returned in the canonical unit of the kind.
pub fn parse(text: &str, kind: Kind) -> Result<f64, String> {
    let t = text.trim();
    let split = t
        .char_indices()
        .find(|&(i, c)| {
            !(c.is_ascii_digit()
                || c == '.'
                || c == '+'
                || c == '-'
                || ((c == 'e' || c == 'E')
                    && t[i + c.len_utf8()..]
                        .chars()
                        .next()
                        .is_some_and(|n| n.is_ascii_digit() || n == '-' || n == '+')))
        })
        .map(|(i, _)| i)
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let unit = unit.trim();
    let value: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("'{text}' is not a number followed by a unit ({kind})"))?;
    if !value.is_finite() {
        return Err(format!("'{text}' is not finite"));
    }
    if unit.is_empty() {
        return Err(format!(
            "'{text}' has no unit: write it with one of {kind} (e.g. {value}{})",
            kind.canonical()
        ));
    }
    let v = kind
        .units()
        .iter()
        .find(|(u, _)| *u == unit)
        .map(|(_, scale)| value * scale)
        .ok_or_else(|| format!("unknown unit '{unit}' in '{text}': expected one of {kind}"))?;
    // `1e308kHz` is finite as written but not in hertz (found by the fuzz target).
    if !v.is_finite() {
        return Err(format!(
            "'{text}' is too large: it overflows in {}",
            kind.canonical()
        ));
    }
    Ok(v)
}

/// clap value parser for a length in micrometres.
pub fn length_um(s: &str) -> Result<f64, String> {
    parse(s, Kind::Length)
}

/// clap value parser for a duration in seconds.
pub fn time_s(s: &str) -> Result<f64, String> {
    parse(s, Kind::Time)
}

/// clap value parser for a strictly positive duration in seconds.
pub fn positive_time_s(s: &str) -> Result<f64, String> {
    let v = parse(s, Kind::Time)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("'{s}' must be a positive duration"))
    }
}

/// clap value parser for a strictly positive frequency in hertz.
pub fn positive_frequency_hz(s: &str) -> Result<f64, String> {
    let v = parse(s, Kind::Frequency)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("'{s}' must be a positive frequency"))
    }
}

/// clap value parser for a loop or controller rate in hertz (`--rate`): a frequency
/// with unit (`50kHz`), or a period with unit (`20us`, the spelling of the old `--ts`),
/// taken as its rate. A rate within 1e-9 of a whole number of hertz is that number, so
/// `20us` and `50kHz` are the same loop.
pub fn loop_rate_hz(s: &str) -> Result<f64, String> {
    let hz = match parse(s, Kind::Frequency) {
        Ok(v) => v,
        Err(freq_err) => match parse(s, Kind::Time) {
            Ok(t) => 1.0 / t,
            Err(_) => return Err(freq_err),
        },
    };
    if !(hz > 0.0 && hz.is_finite()) {
        return Err(format!(
            "'{s}' must be a positive rate (e.g. 50kHz) or period (e.g. 20us)"
        ));
    }
    let whole = hz.round();
    Ok(if (hz - whole).abs() <= 1e-9 * hz {
        whole
    } else {
        hz
    })
}

/// clap value parser for a voltage in volts.
pub fn voltage_v(s: &str) -> Result<f64, String> {
    parse(s, Kind::Voltage)
}

/// clap value parser for a drive amplitude in volts RMS (>= 0): `650V`, `650Vrms`,
/// `650 V_RMS`, `0.65kV`. A bare number is rejected.
pub fn voltage_rms_v(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let lower = t.to_ascii_lowercase();
    let core = if lower.ends_with("rms") {
        t[..t.len() - 3].trim_end_matches(['_', ' '])
    } else {
        t
    };
    let v = parse(core, Kind::Voltage)
        .map_err(|e| e.replace(&format!("'{core}'"), &format!("'{s}'")))?;
    if v < 0.0 {
        return Err(format!("'{s}' must be zero or positive (an RMS amplitude)"));
    }
    Ok(v)
}

/// clap value parser for a start time in UTC (RFC 3339, `2026-12-16T17:00:00Z`), as
/// nanoseconds since the Unix epoch.
pub fn start_time_ns(s: &str) -> Result<u64, String> {
    piezo_io::mcap_out::utc_ns(s).ok_or_else(|| {
        format!("'{s}' is not a UTC time like 2026-12-16T17:00:00Z (RFC 3339, from 1970 on)")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_values_with_units() {
        assert_eq!(parse("1um", Kind::Length).unwrap(), 1.0);
        assert_eq!(parse("0.25 um", Kind::Length).unwrap(), 0.25);
        assert!((parse("250nm", Kind::Length).unwrap() - 0.25).abs() < 1e-15);
        assert!((parse("20us", Kind::Time).unwrap() - 20e-6).abs() < 1e-18);
        assert_eq!(parse("50kHz", Kind::Frequency).unwrap(), 50e3);
        assert_eq!(parse("-50V", Kind::Voltage).unwrap(), -50.0);
        assert!((parse("1e-6m", Kind::Length).unwrap() - 1.0).abs() < 1e-12);
        assert!((parse("2.5e-1um", Kind::Length).unwrap() - 0.25).abs() < 1e-15);
    }

    #[test]
    fn rejects_bare_numbers_and_unknown_units() {
        let e = parse("1", Kind::Length).unwrap_err();
        assert!(e.contains("no unit"), "{e}");
        let e = parse("1furlong", Kind::Length).unwrap_err();
        assert!(e.contains("unknown unit 'furlong'"), "{e}");
        let e = parse("1kHz", Kind::Length).unwrap_err();
        assert!(e.contains("unknown unit"), "{e}");
        assert!(parse("abc", Kind::Time).is_err());
        assert!(positive_time_s("0s").is_err());
        assert!(positive_frequency_hz("-5Hz").is_err());
    }

    #[test]
    fn a_loop_rate_is_a_rate_or_its_period() {
        assert_eq!(loop_rate_hz("50kHz").unwrap(), 50e3);
        // 20 * 1e-6 is one ulp below 2e-5: the rate is still exactly 50 kHz.
        assert_eq!(loop_rate_hz("20us").unwrap(), 50e3);
        assert_eq!(loop_rate_hz("1ms").unwrap(), 1e3);
        assert!((loop_rate_hz("30us").unwrap() - 1e6 / 30.0).abs() < 1e-9);
        assert!(loop_rate_hz("50").unwrap_err().contains("no unit"));
        assert!(loop_rate_hz("0Hz").is_err());
        assert!(loop_rate_hz("-20us").is_err());
        assert!(loop_rate_hz("5V").is_err());
    }

    #[test]
    fn parses_rms_voltages() {
        assert_eq!(voltage_rms_v("650V").unwrap(), 650.0);
        assert_eq!(voltage_rms_v("650Vrms").unwrap(), 650.0);
        assert_eq!(voltage_rms_v("650 V_RMS").unwrap(), 650.0);
        assert!((voltage_rms_v("0.65kV").unwrap() - 650.0).abs() < 1e-9);
        assert!(voltage_rms_v("650").unwrap_err().contains("no unit"));
        assert!(
            voltage_rms_v("-5V")
                .unwrap_err()
                .contains("zero or positive")
        );
        assert!(voltage_rms_v("5Vpk").unwrap_err().contains("unknown unit"));
    }
}

#[cfg(test)]
#[path = "units_fuzz.rs"]
mod fuzz;
