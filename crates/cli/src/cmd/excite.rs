//! `piezoctl excite`: excitation signals for identification experiments (thesis 3.1),
//! written to CSV (`time_s,voltage_v`, the input of `simulate --input`) or MCAP
//! (one message per sample by default, or blocks: `--mcap-layout`).

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};

use sysid::signals::{self, Sweep};

use crate::units;
use piezo_io::atomic::write_atomic;
use piezo_io::{csv_out, mcap_out};

/// Signal shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Shape {
    /// Linear chirp from --f0 to --f1 (the thesis's).
    Chirp,
    /// Logarithmic chirp from --f0 to --f1.
    LogChirp,
    /// Maximum-length PRBS of --bits register bits, each value held --hold samples.
    Prbs,
    /// Multisine of --tones tones between --f0 and --f1, Schroeder phases.
    Multisine,
    /// Sine at --freq (thesis 2.7: 210 Hz).
    Sine,
    /// Step at --t-step.
    Step,
    /// Doublet: +amplitude for --width from --t-step, then -amplitude for --width.
    Doublet,
    /// Triangle at --freq over --range, in --levels amplitude steps down from the whole
    /// range (hysteresis identification).
    Triangle,
    /// Sine at --freq over --range, in --levels amplitude steps down from the whole
    /// range (hysteresis identification).
    DecayingSine,
}

/// Arguments of `piezoctl excite`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::EXCITE)]
pub struct ExciteArgs {
    /// Signal shape.
    #[arg(long, value_enum, default_value = "chirp")]
    pub signal: Shape,
    /// Output file, .csv or .mcap.
    #[arg(short = 'o', long = "out", alias = "output", value_name = "FILE")]
    pub output: PathBuf,
    /// Number of samples (default 2^19 = 524288, the thesis's record; at most 2^24 =
    /// 16777216).
    #[arg(long, default_value_t = 1 << 19)]
    pub samples: usize,
    /// Sample rate with unit (default 50kHz, the thesis's).
    #[arg(long, default_value = "50kHz", value_parser = units::positive_frequency_hz)]
    pub sample_rate: f64,
    /// Peak amplitude with unit (default 6V).
    #[arg(long, default_value = "6V", value_parser = units::voltage_v)]
    pub amplitude: f64,
    /// Start frequency of chirps and multisines (default 100Hz). Every frequency must be
    /// at most the Nyquist frequency, half the sample rate (a sine's below it): a tone
    /// above it would alias, and is refused.
    #[arg(long, default_value = "100Hz", value_parser = units::positive_frequency_hz)]
    pub f0: f64,
    /// End frequency of chirps and multisines (default 10kHz).
    #[arg(long, default_value = "10kHz", value_parser = units::positive_frequency_hz)]
    pub f1: f64,
    /// Sine frequency (default 210Hz; also the triangle's and decaying sine's).
    #[arg(long, default_value = "210Hz", value_parser = units::positive_frequency_hz)]
    pub freq: f64,
    /// Step or doublet start time with unit (default 0.1s).
    #[arg(long, default_value = "0.1s", value_parser = units::time_s)]
    pub t_step: f64,
    /// Doublet half-width with unit (default 0.1s).
    #[arg(long, default_value = "0.1s", value_parser = units::positive_time_s)]
    pub width: f64,
    /// PRBS register length in bits, 2..=31 (default 15).
    #[arg(long, default_value_t = 15)]
    pub bits: u32,
    /// PRBS samples per value (default 1).
    #[arg(long, default_value_t = 1)]
    pub hold: usize,
    /// PRBS seed (nonzero register start, default 1).
    #[arg(long, default_value_t = 1)]
    pub seed: u32,
    /// Multisine tone count (default 100; at most the DFT lines of the record between
    /// --f0 and --f1).
    #[arg(long, default_value_t = 100)]
    pub tones: usize,
    /// MCAP topic (CSV files always name the column `voltage_v`, as `simulate --input` reads).
    #[arg(long, default_value = "/u")]
    pub topic: String,
    #[command(flatten)]
    pub mcap: crate::args::mcap::McapOutArgs,
    /// Voltage range of the triangle and decaying-sine signals, `LOW,HIGH` with units
    /// (default the thesis's operating range -50V,500V); their first level spans it.
    #[arg(
        long,
        value_name = "LOW,HIGH",
        allow_hyphen_values = true,
        default_value = "-50V,500V"
    )]
    pub range: String,
    /// Amplitude levels of the triangle and decaying-sine signals, each 1/levels of
    /// --samples (give each a whole number of periods of --freq).
    #[arg(long, default_value_t = 5)]
    pub levels: usize,
    /// Print the summary as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `--range LOW,HIGH` in volts.
fn volt_range(text: &str) -> Result<(f64, f64)> {
    let (a, b) = text.split_once(',').ok_or_else(|| {
        anyhow::anyhow!("--range '{text}': expected LOW,HIGH with units, e.g. -50V,500V")
    })?;
    let lo = units::voltage_v(a).map_err(|e| anyhow::anyhow!("--range: {e}"))?;
    let hi = units::voltage_v(b).map_err(|e| anyhow::anyhow!("--range: {e}"))?;
    if !(lo < hi) {
        bail!("--range {text}: the lower end {lo} V must be below the upper end {hi} V");
    }
    Ok((lo, hi))
}

/// Run `piezoctl excite`.
pub fn run(a: &ExciteArgs) -> Result<()> {
    let ts = 1.0 / a.sample_rate;
    let n = a.samples;
    if n == 0 {
        bail!("--samples must be at least 1");
    }
    if n > signals::MAX_SAMPLES {
        bail!(
            "--samples {n}: more than the limit of {} (2^24, {:.1} s at this rate)",
            signals::MAX_SAMPLES,
            signals::MAX_SAMPLES as f64 * ts
        );
    }
    // The output's format before the work.
    let ext = a
        .output
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext != "csv" && ext != "mcap" {
        bail!(
            "-o {}: unknown format `.{ext}`: expected .csv or .mcap",
            a.output.display()
        );
    }
    let shape = signal_name(a.signal);
    let x = match a.signal {
        Shape::Chirp => signals::chirp(n, ts, a.f0, a.f1, a.amplitude, Sweep::Linear),
        Shape::LogChirp => signals::chirp(n, ts, a.f0, a.f1, a.amplitude, Sweep::Logarithmic),
        Shape::Prbs => signals::prbs(n, a.bits, a.hold, a.amplitude, a.seed),
        Shape::Multisine => signals::multisine(n, ts, a.f0, a.f1, a.tones, a.amplitude),
        Shape::Sine => signals::sine(n, ts, a.freq, a.amplitude),
        Shape::Step => signals::step(n, ts, a.t_step, a.amplitude),
        Shape::Doublet => signals::doublet(n, ts, a.t_step, a.width, a.amplitude),
        Shape::Triangle | Shape::DecayingSine => {
            let wave = if a.signal == Shape::Triangle {
                signals::Wave::Triangle
            } else {
                signals::Wave::Sine
            };
            signals::stepped(n, ts, a.freq, volt_range(&a.range)?, a.levels, wave)
        }
    }
    .map_err(|e| flag_error(&shape, e))?;
    match ext.as_str() {
        "csv" => {
            let t: Vec<f64> = (0..n).map(|k| k as f64 * ts).collect();
            // `voltage_v`: the column `piezoctl simulate --input` reads.
            write_atomic(&a.output, &[], |w| {
                Ok(csv_out::write(w, &[("time_s", &t), ("voltage_v", &x)])?)
            })?;
        }
        "mcap" => {
            let sig = [mcap_out::Signal {
                topic: &a.topic,
                unit: "V",
                quantity: "excitation voltage",
                values: &x,
            }];
            let (layout, t0) = (a.mcap.layout(), a.mcap.start_ns());
            write_atomic(&a.output, &[], |w| {
                Ok(mcap_out::write_from(w, &sig, a.sample_rate, layout, t0)?)
            })?;
        }
        _ => bail!(
            "-o {}: unknown format `.{ext}`: expected .csv or .mcap",
            a.output.display()
        ),
    }
    let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    if a.json {
        let v = serde_json::json!({
            "file": a.output.display().to_string(),
            "signal": signal_name(a.signal),
            "samples": n,
            "sample_rate_hz": a.sample_rate,
            "duration_s": n as f64 * ts,
            "peak_v": peak,
            "rms_v": rms,
        });
        return crate::render::emit(&format!("{}\n", serde_json::to_string_pretty(&v)?));
    }
    println!(
        "{}: {shape}, {n} samples at {} Hz ({:.4} s), peak {peak:.4} V, rms {rms:.4} V",
        a.output.display(),
        a.sample_rate,
        n as f64 * ts
    );
    Ok(())
}

/// The signal's name as the user types it (`log-chirp`, `prbs`), not its Rust name.
fn signal_name(s: Shape) -> String {
    s.to_possible_value()
        .map_or_else(String::new, |v| v.get_name().to_string())
}

/// A signal's error with the flag that set the value it names.
fn flag_error(shape: &str, e: sysid::SysidError) -> anyhow::Error {
    let flag = match &e {
        sysid::SysidError::BadOption { name, .. } => match *name {
            "samples" => "--samples",
            "sample period" => "--sample-rate",
            "chirp start frequency" | "multisine start frequency" => "--f0",
            "chirp end frequency" | "multisine end frequency" => "--f1",
            "sine frequency" => "--freq",
            "multisine tones" => "--tones",
            "wave frequency" => "--freq",
            "range" => "--range",
            "levels" => "--levels",
            "multisine" => "--f0/--f1",
            "prbs" => "--bits/--hold",
            _ => "--signal",
        },
        _ => "--signal",
    };
    anyhow::anyhow!("{flag} (--signal {shape}): {e}")
}
