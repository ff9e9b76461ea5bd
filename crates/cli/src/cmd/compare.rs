//! `piezoctl compare MODEL DATA`: a discrete model in a plant file (what `identify -o`
//! writes, or any plant file whose actuator is discrete: `form = "bj"`, or `tf`/`zpk`
//! with `ts_s`) simulated on any record (chirp, step, doublet) and scored by fit %
//! (thesis Eq 3.13), with the initial state estimated (MATLAB compare's default) and
//! zero, plus k-step prediction fits and residual tests.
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
use sysid::model::{PolyModel, Structure};
use sysid::validate::{InitialState, ResidualTests, compare, prediction_fit, residual_tests};

use crate::args::channels::ChannelArgs;
use piezo_io::plant_file::{PlantSpec, load_plant};
use piezo_io::source::Source;

/// Arguments of `piezoctl compare`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::COMPARE)]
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
    fit_estimated_initial_state_pct: f64,
    fit_zero_initial_state_pct: f64,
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
    let spec = load_plant(&Source::read(&a.model)?)?;
    let m = discrete_model(&spec, &a.model)?;
    let rec = a.channels.read_at(&a.data, 1.0 / m.ts_s)?;
    let d = &rec.data;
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
    let est = compare(&m, d, InitialState::Estimate).with_context(ctx)?;
    let zero = compare(&m, d, InitialState::Zero).with_context(ctx)?;
    let mut predictions = Vec::new();
    for &k in &a.horizons {
        let f = prediction_fit(&m, d, k).with_context(|| format!("--horizons {k}"))?;
        predictions.push(Prediction {
            horizon: k,
            fit_percent: f,
        });
    }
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
        fit_estimated_initial_state_pct: est.fit_percent,
        fit_zero_initial_state_pct: zero.fit_percent,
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
    Ok(())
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
