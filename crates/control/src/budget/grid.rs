//! The frequency grid of the budget's cumulative curves.

use super::{BudgetLoop, ClosedLoop, Source, Spectrum};

/// Frequencies of the cumulative curves: logarithmic from 1e-4 of the Nyquist frequency
/// (or below the lowest disturbance band), linear over the whole band, and dense around
/// every lightly damped closed-loop pole.
pub(super) fn grid(lp: &BudgetLoop, cl: &ClosedLoop, sources: &[Source]) -> Vec<f64> {
    let nyq = 0.5 / lp.ts_s;
    let mut lo = nyq * 1e-6;
    for s in sources {
        if let Spectrum::RandomSine { band_hz, .. } = &s.spectrum {
            lo = lo.min(band_hz.0 * 0.5);
        }
    }
    let mut f: Vec<f64> = Vec::new();
    let decades = (nyq / lo).log10();
    let nlog = (decades * 400.0).ceil() as usize;
    f.extend((0..=nlog).map(|i| lo * 10f64.powf(decades * i as f64 / nlog as f64)));
    f.extend((1..=20_000).map(|i| nyq * i as f64 / 20_000.0));
    for s in sources {
        if let Spectrum::RandomSine { band_hz, .. } = &s.spectrum {
            f.extend((0..=400).map(|i| band_hz.0 + (band_hz.1 - band_hz.0) * i as f64 / 400.0));
        }
    }
    for p in cl.a.clone().complex_eigenvalues().iter() {
        let (r, th) = (p.norm(), p.arg().abs());
        if r <= 0.0 || th == 0.0 {
            continue;
        }
        let fc = th / (2.0 * std::f64::consts::PI * lp.ts_s);
        // Half-power half-width of the mode, from its radius: (1 - r) / (2 pi T).
        let hw = ((1.0 - r) / (2.0 * std::f64::consts::PI * lp.ts_s)).max(1e-9 * nyq);
        f.extend((-400..=400).map(|i| fc + hw * 0.05 * i as f64));
    }
    f.retain(|x| *x > 0.0 && *x <= nyq);
    f.sort_by(|a, b| a.total_cmp(b));
    f.dedup();
    f
}
