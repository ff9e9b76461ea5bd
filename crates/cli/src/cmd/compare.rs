//! `piezoctl compare MODEL DATA`: the actuator of a plant file (every model `identify
//! -o` writes, any plant file, or the embedded `thesis` / `thesis-bj`) simulated on any
//! record (chirp, step, doublet) and scored by fit % (thesis Eq 3.13) and RMS error in
//! the output's unit, with the initial state estimated (MATLAB compare's default) and
//! zero, plus k-step prediction fits and residual tests. A discrete actuator (`form =
//! "bj"`, or `tf`/`zpk` with `ts_s`) is simulated as it is; a continuous one (the
//! `tf` fit, the thesis's Eq 3.15) behind a zero-order hold at the record's rate. The
//! record can be cut (`--range`), detrended (`--detrend`) and its first samples left
//! out of the scores (`--skip`); the report says when the record is poor validation
//! data for the model ([`sysid::validate::assess`]).
//!
//! The residual tests count lags outside the 99 % bound `2.58 / sqrt(N)`, which holds
//! only for white residuals. When the autocorrelation has more lags outside than chance
//! allows (an OE model's residuals are coloured), the report says so, and adds the
//! cross-correlation of the residuals and the input both prewhitened by a high-order AR
//! model of the residuals (Ljung 1999, 16.6), for which the bound holds again.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use sysid::IoData;
use sysid::filt::filter;
use sysid::lsq::lagged_regression;
use sysid::model::PolyModel;
use sysid::validate::{
    CompareOptions, InitialState, ResidualTests, assess, compare_with, fit_percent, predict,
    residual_tests,
};

use crate::args::channels::ChannelArgs;
use crate::args::prep::{PrepArgs, prep_note};
use piezo_io::atomic::check_output;
use piezo_io::plant_file::{load_plant, plant_source};

mod figure;
mod output;

/// Arguments of `piezoctl compare`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::COMPARE)]
pub struct CompareArgs {
    /// Plant file (as `piezoctl identify -o` writes, or any other), or `thesis` /
    /// `thesis-bj` (the embedded thesis plants); its actuator is compared, a continuous
    /// one behind a zero-order hold at the record's rate.
    pub model: PathBuf,
    /// Record (.mcap or .csv) with input and output.
    pub data: PathBuf,
    #[command(flatten)]
    pub channels: ChannelArgs,
    #[command(flatten)]
    pub prep: PrepArgs,
    /// Prediction horizons in samples for k-step fits (default 1, 5, 20).
    #[arg(long, value_delimiter = ',', default_value = "1,5,20")]
    pub horizons: Vec<usize>,
    /// Print the result as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Draw measured and simulated output, the residual, its autocorrelation and its
    /// cross-correlation with the input, with their 99 % bounds (.svg or .png), as
    /// MATLAB's `compare` and `resid` do.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Write the simulated output (initial state estimated) beside the record's input and
    /// output: .csv (`time_s`, `input_v`, `measured_um`, `simulated_um`, the units the
    /// record's) or .mcap (`/input`, `/measured`, `/simulated`).
    #[arg(short = 'o', long = "out", value_name = "FILE")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub mcap: crate::args::mcap::McapOutArgs,
}

/// Lags of the residual autocorrelation (1..=25, MATLAB `resid`'s default); the input
/// cross-correlation has lags -25..=25.
const MAX_LAG: usize = 25;

/// Order of the AR model of the residuals that prewhitens them. The AR form of an
/// ARMA noise decays as its largest MA root: 30 lags leave 0.58^30 ~ 1e-7 of the
/// thesis's noise model C/D (Eq 3.12, root -0.5793).
const PREWHITEN_ORDER: usize = 30;

/// The most lags out of `lags` that may lie outside a 99 % bound by chance: the
/// smallest `k` with `P(X > k) < 1 %`, `X ~ Binomial(lags, 0.01)` (2 of 25, 3 of 51).
/// It takes the lags as independent, as they nearly are for white residuals; the
/// cross-correlation lags with a coloured input are not, so there it is a rough guide.
fn chance_limit(lags: usize) -> usize {
    let (p, n) = (0.01f64, lags as f64);
    let mut pmf = (1.0 - p).powf(n);
    let mut cdf = pmf;
    let mut k = 0;
    while cdf <= 0.99 && k < lags {
        pmf *= (n - k as f64) / (k as f64 + 1.0) * p / (1.0 - p);
        cdf += pmf;
        k += 1;
    }
    k
}

/// Residuals `e` and input `u` both filtered by `L(q) = 1 - a_1 q^-1 - .. - a_n q^-n`,
/// the least-squares AR(n) model of `e` (so that `L e` is close to white), then the
/// residual tests on them. Every model structure is a linear filter of `u` and `y`
/// from rest, so the model's residuals of `(L u, L y)` are `L e` exactly, and their
/// cross-correlation with `L u` keeps any dependence of `e` on `u`: `e = G~ u + v`
/// gives `L e = G~ (L u) + L v`. With `L e` white the bound `2.58 / sqrt(N)` holds
/// whatever the colour of `L u`. `None` when the AR model cannot be fitted: fewer than
/// 10 samples per AR coefficient, or residuals that no AR model fits (exactly zero).
fn prewhitened_tests(m: &PolyModel, u: &[f64], y: &[f64], order: usize) -> Option<ResidualTests> {
    let e = m.residuals(u, y);
    if e.len() < 10 * order {
        return None;
    }
    let ar = lagged_regression(&e, &[(&e, 1, order)]).ok()?;
    let mut l = Vec::with_capacity(order + 1);
    l.push(1.0);
    l.extend(ar.theta.iter().map(|a| -a));
    let uf = filter(&l, &[1.0], u);
    let yf = filter(&l, &[1.0], y);
    let filtered = IoData::new(uf, yf, m.timebase()).ok()?;
    residual_tests(m, &filtered, MAX_LAG).ok()
}

/// The residual tests on the prewhitened residuals and input.
#[derive(Serialize)]
struct Prewhitened {
    /// Order of the AR model of the residuals used as the prewhitening filter.
    ar_order: usize,
    /// Autocorrelation lags of the prewhitened residuals outside the bound.
    residual_auto_outside: usize,
    /// Cross-correlation lags of the prewhitened residuals and input outside the bound.
    residual_cross_outside: usize,
    /// Whether the prewhitened residuals pass the whiteness test (so the bound holds).
    residual_white: bool,
    /// Whether the cross-correlation is within chance (residuals independent of the
    /// input, the plant part not rejected).
    residual_cross_within_chance: bool,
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
    /// Samples at the start left out of the fits and RMS errors (`--skip`).
    skipped_samples: usize,
    fit_estimated_initial_state_pct: f64,
    fit_zero_initial_state_pct: f64,
    /// RMS of the simulation's error with the initial state estimated, in the output's
    /// unit.
    rms_error_estimated_initial_state: f64,
    /// The same from rest.
    rms_error_zero_initial_state: f64,
    /// The output's unit, when the record says.
    output_unit: Option<String>,
    /// Why the record is poor validation data for the model (empty: no reason found).
    poor_validation_data: Vec<String>,
    predictions: Vec<Prediction>,
    residual_auto_outside: usize,
    residual_cross_outside: usize,
    residual_bound_99: f64,
    /// Lags in the autocorrelation test (1..=25).
    residual_auto_lags: usize,
    /// Lags in the cross-correlation test (-25..=25).
    residual_cross_lags: usize,
    /// The most autocorrelation lags outside the bound by chance (1 % level).
    residual_auto_chance_limit: usize,
    /// The most cross-correlation lags outside the bound by chance (1 % level).
    residual_cross_chance_limit: usize,
    /// Whether the residuals pass the whiteness test; when not, the bound is not
    /// valid for the cross-correlation (it overstates its significance).
    residual_white: bool,
    /// Whether the cross-correlation is within chance (meaningful when the residuals are white).
    residual_cross_within_chance: bool,
    /// Why the cross-correlation test is not valid as it stands, when it is not.
    residual_warning: Option<String>,
    /// The same tests after prewhitening by an AR model of the residuals.
    prewhitened: Option<Prewhitened>,
}

/// Run `piezoctl compare`.
pub fn run(a: &CompareArgs) -> Result<()> {
    // Every output is checked before any work.
    let inputs = [a.model.as_path(), a.data.as_path()];
    if let Some(p) = &a.plot {
        check_output(p, "--plot", &["svg", "png"], &inputs)?;
    }
    if let Some(p) = &a.out {
        check_output(p, "-o", &["csv", "mcap"], &inputs)?;
    }
    let spec = load_plant(&plant_source(Some(&a.model))?)?;
    // A record without a time column is taken at a discrete model's own rate.
    let model_ts = spec.actuator_bj.as_ref().map(|b| b.ts_s).or_else(|| {
        spec.actuator_discrete
            .as_ref()
            .and_then(|t| t.timebase.ts_s())
    });
    let mut rec = match model_ts {
        Some(ts) => a.channels.read_at(&a.data, 1.0 / ts)?,
        None => a.channels.read(&a.data)?,
    };
    let (data, trend) = a
        .prep
        .prepare(rec.data, a.prep.range.as_ref(), "--range")
        .with_context(|| a.data.display().to_string())?;
    rec.data = data;
    if let Some(n) = prep_note(&rec.data, a.prep.range.as_ref(), trend.as_ref()) {
        rec.notes.push(n);
    }
    let d = &rec.data;
    let (m, hold_note) = piezo_io::plant_file::actuator_model(&spec, d.ts_s(), d.sample_rate_hz())
        .with_context(|| format!("{}", a.model.display()))?;
    rec.notes.extend(hold_note);
    if (d.ts_s() - m.ts_s).abs() > 1e-9 * m.ts_s {
        bail!(
            "{}: sample rate {} Hz differs from the model's {} Hz ({})",
            a.data.display(),
            1.0 / d.ts_s(),
            1.0 / m.ts_s,
            a.model.display()
        );
    }
    let ctx = || format!("{}", a.data.display());
    let skip = a.prep.skip;
    let score = |initial_state| CompareOptions {
        initial_state,
        skip,
    };
    let est = compare_with(&m, d, &score(InitialState::Estimate))
        .with_context(|| format!("{} (--skip {skip})", a.data.display()))?;
    let zero = compare_with(&m, d, &score(InitialState::Zero)).with_context(ctx)?;
    let mut predictions = Vec::new();
    for &k in &a.horizons {
        let p = predict(&m, d, k).with_context(|| format!("--horizons {k}"))?;
        let f = fit_percent(&d.y()[skip..], &p[skip..])
            .with_context(|| format!("--horizons {k}: no fit % of the {k}-step predictor"))?;
        predictions.push(Prediction {
            horizon: k,
            fit_percent: f,
        });
    }
    let poor: Vec<String> = assess(&m, d, &est).iter().map(|w| w.to_string()).collect();
    let r = residual_tests(&m, d, MAX_LAG).with_context(ctx)?;
    let (auto_lags, cross_lags) = (MAX_LAG, 2 * MAX_LAG + 1);
    let (auto_limit, cross_limit) = (chance_limit(auto_lags), chance_limit(cross_lags));
    let white = r.auto_outside <= auto_limit;
    let warning = (!white).then(|| {
        format!(
            "the residuals are not white ({} of {auto_lags} autocorrelation lags outside the \
             bound, at most {auto_limit} by chance), so the bound 2.58/sqrt(N) is not valid \
             for the input cross-correlation and overstates its significance; for the \
             residual tests prefer a model with a noise model (identify --structure bj or \
             armax)",
            r.auto_outside
        )
    });
    let prewhitened = prewhitened_tests(&m, d.u(), d.y(), PREWHITEN_ORDER).map(|w| Prewhitened {
        ar_order: PREWHITEN_ORDER,
        residual_auto_outside: w.auto_outside,
        residual_cross_outside: w.cross_outside,
        residual_white: w.auto_outside <= auto_limit,
        residual_cross_within_chance: w.cross_outside <= cross_limit,
    });
    let out = CompareOut {
        model: a.model.display().to_string(),
        data: a.data.display().to_string(),
        samples: d.len(),
        input: d.input().name.clone(),
        output: d.output().name.clone(),
        notes: rec.notes.clone(),
        skipped_samples: skip,
        fit_estimated_initial_state_pct: est.fit_percent,
        fit_zero_initial_state_pct: zero.fit_percent,
        rms_error_estimated_initial_state: est.rms_error,
        rms_error_zero_initial_state: zero.rms_error,
        output_unit: d.output().unit.clone(),
        poor_validation_data: poor,
        predictions,
        residual_auto_outside: r.auto_outside,
        residual_cross_outside: r.cross_outside,
        residual_bound_99: r.bound_99,
        residual_auto_lags: auto_lags,
        residual_cross_lags: cross_lags,
        residual_auto_chance_limit: auto_limit,
        residual_cross_chance_limit: cross_limit,
        residual_white: white,
        residual_cross_within_chance: r.cross_outside <= cross_limit,
        residual_warning: warning,
        prewhitened,
    };
    if let Some(p) = &a.out {
        output::write(p, &inputs, d, &est.yhat, &a.mcap)?;
    }
    if let Some(p) = &a.plot {
        let t = output::times(d.len(), d.sample_rate_hz());
        let unit = d.output().unit.as_deref().unwrap_or("");
        let name = |p: &std::path::Path| {
            p.file_name().map_or_else(
                || p.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            )
        };
        let (data_name, model_name) = (name(&a.data), name(&a.model));
        let f = figure::CompareFigure {
            data: &data_name,
            model: &model_name,
            output: match &d.output().unit {
                Some(u) => format!("{} ({u})", d.output().name),
                None => d.output().name.clone(),
            },
            t_s: &t,
            y: d.y(),
            yhat: &est.yhat,
            fit_pct: est.fit_percent,
            rms: est.rms_error,
            unit,
            auto: &r.autocorrelation,
            cross: &r.cross_correlation,
            bound: r.bound_99,
            chance: (auto_limit, cross_limit),
            white,
        };
        figure::with_panels(&f, |panels| crate::plot::draw(p, panels))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    print_text(&out);
    Ok(())
}

/// The text report.
fn print_text(out: &CompareOut) {
    println!(
        "{} on {}: {} samples; input {}, output {}",
        out.model, out.data, out.samples, out.input, out.output
    );
    for n in &out.notes {
        println!("  note: {n}");
    }
    let unit = out.output_unit.as_deref().unwrap_or("output units");
    let scored = if out.skipped_samples > 0 {
        format!(" (samples from {} on, --skip)", out.skipped_samples)
    } else {
        String::new()
    };
    println!(
        "fit % (Eq 3.13), simulation{scored}: {:.2} % (initial state estimated), {:.2} % (zero)",
        out.fit_estimated_initial_state_pct, out.fit_zero_initial_state_pct
    );
    println!(
        "RMS error: {:.4e} {unit} (initial state estimated), {:.4e} {unit} (zero)",
        out.rms_error_estimated_initial_state, out.rms_error_zero_initial_state
    );
    if !out.poor_validation_data.is_empty() {
        println!("  warning: poor validation data for this model:");
        for w in &out.poor_validation_data {
            println!("    - {w}");
        }
    }
    for p in &out.predictions {
        println!(
            "fit % of the {}-step predictor: {:.2} %",
            p.horizon, p.fit_percent
        );
    }
    println!(
        "residuals: {} of {} autocorrelation lags and {} of {} input cross-correlation lags outside the 99 % bound {:.2e}",
        out.residual_auto_outside,
        out.residual_auto_lags,
        out.residual_cross_outside,
        out.residual_cross_lags,
        out.residual_bound_99
    );
    if let Some(w) = &out.residual_warning {
        println!("  warning: {w}");
        match &out.prewhitened {
            Some(pw) => println!(
                "  prewhitened by an AR({}) model of the residuals (Ljung 1999, 16.6): {} of {} \
                 autocorrelation and {} of {} input cross-correlation lags outside the bound: {}",
                pw.ar_order,
                pw.residual_auto_outside,
                out.residual_auto_lags,
                pw.residual_cross_outside,
                out.residual_cross_lags,
                match (pw.residual_white, pw.residual_cross_within_chance) {
                    (false, _) => "still not white, so this test is not valid either",
                    (true, true) => "within chance, the residuals are independent of the input",
                    (true, false) => "more than chance, the residuals depend on the input",
                }
            ),
            None => println!(
                "  (no prewhitened test: the record is too short for an AR({PREWHITEN_ORDER}) \
                 model of the residuals, or no AR model fits them)"
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chance_limits_of_the_lag_counts() {
        // P(X > 2) = 0.0020 and P(X > 1) = 0.0258 for Binomial(25, 0.01);
        // P(X > 3) = 0.0017 and P(X > 2) = 0.0146 for Binomial(51, 0.01); P(X > 0) = 0.01
        // for one lag is not below 1 %.
        assert_eq!(chance_limit(25), 2);
        assert_eq!(chance_limit(51), 3);
        assert_eq!(chance_limit(1), 1);
    }
}
