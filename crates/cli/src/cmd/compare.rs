//! `piezoctl compare MODEL DATA`: an identified model (the TOML `identify -o` writes)
//! simulated on any record (chirp, step, doublet) and scored by fit % (thesis Eq 3.13),
//! with the initial state estimated (MATLAB compare's default) or zero, plus k-step
//! prediction fits and residual tests.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Deserialize;

use sysid::model::PolyModel;
use sysid::validate::{InitialState, compare, prediction_fit, residual_tests};

use crate::io::record::Record;
use crate::units;

/// Arguments of `piezoctl compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Model file written by `piezoctl identify -o` (its `[discrete]` table).
    pub model: PathBuf,
    /// Record (.mcap or .csv) with input and output.
    pub data: PathBuf,
    /// Input channel.
    #[arg(long)]
    pub input: Option<String>,
    /// Output channel.
    #[arg(long)]
    pub output: Option<String>,
    /// JSON field path of per-sample MCAP messages (default `value`).
    #[arg(long)]
    pub field: Option<String>,
    /// Sample rate with unit for CSV files without `time_s`.
    #[arg(long, value_parser = units::positive_frequency_hz)]
    pub sample_rate: Option<f64>,
    /// Prediction horizons in samples for k-step fits (default 1, 5, 20).
    #[arg(long, value_delimiter = ',', default_value = "1,5,20")]
    pub horizons: Vec<usize>,
}

#[derive(Deserialize)]
struct ModelFile {
    discrete: Option<PolyModel>,
}

/// Run `piezoctl compare`.
pub fn run(a: &CompareArgs) -> Result<()> {
    let text = std::fs::read_to_string(&a.model)
        .with_context(|| format!("cannot read {}", a.model.display()))?;
    let mf: ModelFile = toml::from_str(&text).with_context(|| {
        format!(
            "{}: not a model file written by `piezoctl identify -o`",
            a.model.display()
        )
    })?;
    let m = mf.discrete.with_context(|| {
        format!(
            "{}: no [discrete] table (a continuous-only tf fit cannot be simulated here)",
            a.model.display()
        )
    })?;
    let rec = Record::read(&a.data, a.field.as_deref(), a.sample_rate)?;
    let p = rec.select(a.input.as_deref(), a.output.as_deref())?;
    if (p.ts_s - m.ts_s).abs() > 1e-9 * m.ts_s {
        bail!(
            "{}: sample rate {} Hz differs from the model's {} Hz ({})",
            a.data.display(),
            1.0 / p.ts_s,
            1.0 / m.ts_s,
            a.model.display()
        );
    }
    let ctx = || format!("{}", a.data.display());
    let est = compare(&m, &p.u, &p.y, InitialState::Estimate).with_context(ctx)?;
    let zero = compare(&m, &p.u, &p.y, InitialState::Zero).with_context(ctx)?;
    println!(
        "{} on {}: {} samples; input {}, output {}",
        a.model.display(),
        a.data.display(),
        p.u.len(),
        p.input.0,
        p.output.0
    );
    for n in &p.notes {
        println!("  note: {n}");
    }
    println!(
        "fit % (Eq 3.13), simulation: {:.2} % (initial state estimated), {:.2} % (zero)",
        est.fit_percent, zero.fit_percent
    );
    for &k in &a.horizons {
        let f = prediction_fit(&m, &p.u, &p.y, k).with_context(|| format!("--horizons {k}"))?;
        println!("fit % of the {k}-step predictor: {f:.2} %");
    }
    let r = residual_tests(&m, &p.u, &p.y, 25).with_context(ctx)?;
    println!(
        "residuals: {} of 25 autocorrelation lags and {} of 51 input cross-correlation lags outside the 99 % bound {:.2e}",
        r.auto_outside, r.cross_outside, r.bound_99
    );
    Ok(())
}
