//! `piezoctl compare MODEL DATA`: a discrete model in a plant file (what `identify -o`
//! writes, or any plant file whose actuator is discrete: `form = "bj"`, or `tf`/`zpk`
//! with `ts_s`) simulated on any record (chirp, step, doublet) and scored by fit %
//! (thesis Eq 3.13), with the initial state estimated (MATLAB compare's default) and
//! zero, plus k-step prediction fits and residual tests.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use sysid::model::{PolyModel, Structure};
use sysid::validate::{InitialState, compare, prediction_fit, residual_tests};

use crate::cmd::channels::ChannelArgs;
use crate::io::model_file::{PlantSpec, Source, load_plant};

/// Arguments of `piezoctl compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Plant file with a discrete actuator model (as `piezoctl identify -o` writes).
    pub model: PathBuf,
    /// Record (.mcap or .csv) with input and output.
    pub data: PathBuf,
    #[command(flatten)]
    pub channels: ChannelArgs,
    /// Prediction horizons in samples for k-step fits (default 1, 5, 20).
    #[arg(long, value_delimiter = ',', default_value = "1,5,20")]
    pub horizons: Vec<usize>,
    /// Print the result as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The discrete actuator of a plant file as a polynomial model: the Box-Jenkins model
/// itself (`form = "bj"`), or `B/F` with no noise model (discrete `tf`/`zpk`).
fn discrete_model(spec: &PlantSpec, file: &std::path::Path) -> Result<PolyModel> {
    if let Some(bj) = &spec.actuator_bj {
        let nk = bj.b.iter().take_while(|v| **v == 0.0).count();
        return Ok(PolyModel::new(
            Structure::Bj,
            &[],
            &bj.b[nk.min(bj.b.len())..],
            &bj.c[1..],
            &bj.d[1..],
            &bj.f[1..],
            nk,
            bj.ts_s,
        ));
    }
    let tf = spec.actuator_discrete.as_ref().with_context(|| {
        format!(
            "{}: the actuator is continuous (no ts_s); compare needs a discrete model (form = \"bj\", or tf/zpk with ts_s)",
            file.display()
        )
    })?;
    let ts = match tf.timebase {
        plant::Timebase::Discrete { ts_s } => ts_s,
        plant::Timebase::Continuous => unreachable!("actuator_discrete is discrete"),
    };
    // z-domain coefficients (descending powers) to q^-1: divide by z^deg(den).
    let (m, n) = tf.degrees();
    let d0 = tf.den[0];
    let mut bq = vec![0.0; n - m];
    bq.extend(tf.num.iter().map(|v| v / d0));
    let nk = bq.iter().take_while(|v| **v == 0.0).count();
    let f: Vec<f64> = tf.den[1..].iter().map(|v| v / d0).collect();
    Ok(PolyModel::new(
        Structure::Oe,
        &[],
        &bq[nk.min(bq.len())..],
        &[],
        &[],
        &f,
        nk,
        ts,
    ))
}

/// A k-step prediction fit.
#[derive(Serialize)]
struct Prediction {
    horizon: usize,
    fit_percent: f64,
}

/// What `compare` found (text, or JSON with `--json`).
#[derive(Serialize)]
struct CompareOut {
    model: String,
    data: String,
    samples: usize,
    input: String,
    output: String,
    notes: Vec<String>,
    fit_estimated_initial_state_pct: f64,
    fit_zero_initial_state_pct: f64,
    predictions: Vec<Prediction>,
    residual_auto_outside: usize,
    residual_cross_outside: usize,
    residual_bound_99: f64,
}

/// Run `piezoctl compare`.
pub fn run(a: &CompareArgs) -> Result<()> {
    let spec = load_plant(&Source::read(&a.model)?)?;
    let m = discrete_model(&spec, &a.model)?;
    let p = a.channels.read_pair(&a.data)?;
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
    let mut predictions = Vec::new();
    for &k in &a.horizons {
        let f = prediction_fit(&m, &p.u, &p.y, k).with_context(|| format!("--horizons {k}"))?;
        predictions.push(Prediction {
            horizon: k,
            fit_percent: f,
        });
    }
    let r = residual_tests(&m, &p.u, &p.y, 25).with_context(ctx)?;
    let out = CompareOut {
        model: a.model.display().to_string(),
        data: a.data.display().to_string(),
        samples: p.u.len(),
        input: p.input.0.clone(),
        output: p.output.0.clone(),
        notes: p.notes.clone(),
        fit_estimated_initial_state_pct: est.fit_percent,
        fit_zero_initial_state_pct: zero.fit_percent,
        predictions,
        residual_auto_outside: r.auto_outside,
        residual_cross_outside: r.cross_outside,
        residual_bound_99: r.bound_99,
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "{} on {}: {} samples; input {}, output {}",
        out.model, out.data, out.samples, out.input, out.output
    );
    for n in &out.notes {
        println!("  note: {n}");
    }
    println!(
        "fit % (Eq 3.13), simulation: {:.2} % (initial state estimated), {:.2} % (zero)",
        out.fit_estimated_initial_state_pct, out.fit_zero_initial_state_pct
    );
    for p in &out.predictions {
        println!(
            "fit % of the {}-step predictor: {:.2} %",
            p.horizon, p.fit_percent
        );
    }
    println!(
        "residuals: {} of 25 autocorrelation lags and {} of 51 input cross-correlation lags outside the 99 % bound {:.2e}",
        out.residual_auto_outside, out.residual_cross_outside, out.residual_bound_99
    );
    Ok(())
}
