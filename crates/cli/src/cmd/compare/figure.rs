//! `compare --plot`: the figure of MATLAB's `compare` and `resid` in one. Measured and
//! simulated output over time with the fit % in the title, the residual beneath, the
//! residual autocorrelation (lags 1..25) and the residual-input cross-correlation (lags
//! -25..25) as stems with the 99 % bound `2.58 / sqrt(N)` dashed on both sides.

use anyhow::Result;

use crate::plot::{Panel, Scale};

/// What the figure shows, in plain numbers (the figure test builds one by hand).
pub struct CompareFigure<'a> {
    /// The record's name (a file).
    pub data: &'a str,
    /// The model's name (a file).
    pub model: &'a str,
    /// The output's label for the y axis, with its unit (`/y (um)`).
    pub output: String,
    /// Time of each sample (s).
    pub t_s: &'a [f64],
    /// Measured output.
    pub y: &'a [f64],
    /// Simulated output (initial state estimated).
    pub yhat: &'a [f64],
    /// Fit % of `yhat` (thesis Eq 3.13).
    pub fit_pct: f64,
    /// RMS of `y - yhat` over the scored samples.
    pub rms: f64,
    /// The output's unit, for the RMS ("" when unknown).
    pub unit: &'a str,
    /// Autocorrelation of the residual, lags 1..=L.
    pub auto: &'a [f64],
    /// Cross-correlation of the residual and the input, lags -L..=L.
    pub cross: &'a [f64],
    /// The 99 % bound.
    pub bound: f64,
    /// How many lags may lie outside the bound by chance (auto, cross).
    pub chance: (usize, usize),
    /// Whether the residuals are white (else the cross-correlation's bound does not hold).
    pub white: bool,
}

/// Stems at lags `first, first + 1, ...` with the values `v`: one polyline broken by NaN.
fn stems(first: i64, v: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut x = Vec::with_capacity(3 * v.len());
    let mut y = Vec::with_capacity(3 * v.len());
    for (k, c) in v.iter().enumerate() {
        let l = (first + k as i64) as f64;
        x.extend([l, l, f64::NAN]);
        y.extend([0.0, *c, f64::NAN]);
    }
    (x, y)
}

/// Three significant digits, without an exponent from 0.001 to 9999 (`0.143`, `21.0`).
fn sig3(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !(1e-3..1e4).contains(&a) {
        return format!("{v:.2e}");
    }
    let d = (2 - a.log10().floor() as i32).max(0) as usize;
    format!("{v:.d$}")
}

/// The 99 % band `+-bound` dashed, and the zero line, on a correlation panel.
fn band(bound: f64, mut p: Panel<'_>) -> Panel<'_> {
    p.hlines = vec![
        (bound, "99 % bound".into()),
        (-bound, String::new()),
        (0.0, String::new()),
    ];
    p.x_scale = Scale::Linear;
    p
}

fn outside(v: &[f64], bound: f64) -> usize {
    v.iter().filter(|c| c.abs() > bound).count()
}

/// Build the four panels and hand them to `sink` (the file, or the figure test).
pub fn with_panels<R>(
    f: &CompareFigure<'_>,
    sink: impl FnOnce(&[Panel<'_>]) -> Result<R>,
) -> Result<R> {
    let resid: Vec<f64> = f.y.iter().zip(f.yhat).map(|(a, b)| a - b).collect();
    let lags = f.auto.len() as i64;
    let (ax, ay) = stems(1, f.auto);
    let (cx, cy) = stems(-lags, f.cross);
    // An empty line one lag beyond each end, so the first and last stems are not on the frame.
    let (auto_ends, cross_ends) = (
        [0.0, (lags + 1) as f64],
        [-(lags + 1) as f64, (lags + 1) as f64],
    );
    let nan = [f64::NAN; 2];
    let unit = if f.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", f.unit)
    };
    let out = Panel::new(
        format!(
            "{} simulated on {}: fit {:.2} % (initial state estimated)",
            f.model, f.data, f.fit_pct
        ),
        "time",
        f.output.clone(),
    )
    .time_axis()
    .line("measured", f.t_s, f.y, 0)
    .line("simulated", f.t_s, f.yhat, 1);
    let res = Panel::new(
        format!("Residual, measured - simulated (RMS {}{unit})", sig3(f.rms)),
        "time",
        format!(
            "residual{}",
            if unit.is_empty() {
                String::new()
            } else {
                format!(" ({})", f.unit)
            }
        ),
    )
    .time_axis()
    .line("residual", f.t_s, &resid, 4);
    let auto = band(
        f.bound,
        Panel::new(
            format!(
                "Residual autocorrelation: {} of {} lags outside the 99 % bound (at most {} by chance)",
                outside(f.auto, f.bound),
                f.auto.len(),
                f.chance.0
            ),
            "lag (samples)",
            "autocorrelation",
        )
        .line("", &auto_ends, &nan, 0)
        .line("r_ee(lag) / r_ee(0)", &ax, &ay, 0),
    );
    let caveat = if f.white {
        ""
    } else {
        "; not valid, residuals not white"
    };
    let cross = band(
        f.bound,
        Panel::new(
            format!(
                "Residual-input cross-correlation: {} of {} lags outside (at most {} by chance){caveat}",
                outside(f.cross, f.bound),
                f.cross.len(),
                f.chance.1
            ),
            "lag (samples; positive: the input leads)",
            "cross-correlation",
        )
        .line("", &cross_ends, &nan, 2)
        .line("r_eu(lag), normalised", &cx, &cy, 2),
    );
    sink(&[out, res, auto, cross])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::tests::check_figure;

    #[test]
    fn compare_figure_as_a_person_sees_it() {
        // A lightly damped response to a chirp-like input, its simulation slightly off,
        // and correlations with lags in and out of the band (2^16 samples at 50 kHz).
        let n = 1 << 16;
        let t: Vec<f64> = (0..n).map(|k| k as f64 / 50e3).collect();
        let y: Vec<f64> = t.iter().map(|t| (300.0 * t * t).sin() + 0.4).collect();
        let yhat: Vec<f64> = t
            .iter()
            .zip(&y)
            .map(|(t, y)| 0.97 * y + 0.01 * (9e3 * t).sin())
            .collect();
        let auto: Vec<f64> = (1..=25).map(|l| 0.3 * 0.8f64.powi(l)).collect();
        let cross: Vec<f64> = (-25..=25)
            .map(|l: i32| 0.02 * (l as f64 * 0.7).sin())
            .collect();
        let f = CompareFigure {
            data: "valid.mcap",
            model: "actuator_bj.toml",
            output: "/y (um)".into(),
            t_s: &t,
            y: &y,
            yhat: &yhat,
            fit_pct: 96.5,
            rms: 0.021,
            unit: "um",
            auto: &auto,
            cross: &cross,
            bound: 2.58 / (n as f64).sqrt(),
            chance: (2, 3),
            white: false,
        };
        let titles = with_panels(&f, |panels| {
            let d = check_figure(panels);
            assert_eq!(d.len(), 4);
            // The lag axes reach one lag beyond the stems at each end, and the band is
            // inside the correlation panels.
            assert!(d[2].x.lo <= 0.0 && d[2].x.hi >= 26.0, "{:?}", d[2].x);
            assert!(d[3].x.lo <= -26.0 && d[3].x.hi >= 26.0, "{:?}", d[3].x);
            for p in &d[2..] {
                assert!(p.y.lo < -f.bound && p.y.hi > f.bound, "{:?}", p.y);
            }
            Ok(panels.iter().map(|p| p.title.clone()).collect::<Vec<_>>())
        })
        .unwrap();
        assert!(titles[0].contains("fit 96.50 %"), "{}", titles[0]);
        assert!(titles[1].contains("RMS 0.0210 um"), "{}", titles[1]);
        assert_eq!(
            (sig3(0.1431), sig3(21.04), sig3(1234.0)),
            ("0.143".into(), "21.0".into(), "1234".into())
        );
        assert_eq!(sig3(2.5e-7), "2.50e-7");
        assert!(titles[2].contains("of 25 lags"), "{}", titles[2]);
        assert!(titles[3].contains("not white"), "{}", titles[3]);
    }
}
