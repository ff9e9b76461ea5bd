use super::*;
use crate::budget::fit::{FitOptions, fit_psd};

fn model(corner: Option<f64>) -> NoiseSpectrum {
    NoiseSpectrum {
        white_um_per_rthz: 2e-5,
        corner_hz: corner,
        lowest_hz: None,
        bands: vec![Band {
            lo_hz: 0.1,
            hi_hz: 0.5,
            rms_um: 0.02,
        }],
        amplifier_v_per_rthz: None,
    }
}

#[test]
fn the_ladder_falls_as_one_over_f_between_lowest_and_corner() {
    let m = model(Some(20.0));
    assert!((m.ladder_gain2(1e4) - 1.0).abs() < 1e-3);
    // Flat below lowest_hz (2 Hz) at 1 + f_c / f_l = 11.
    assert!((m.ladder_gain2(0.01) / 11.0 - 1.0).abs() < 1e-3);
    // Between them, within 1.5 dB of 1 + f_c / f.
    for f in [2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 50.0] {
        let ratio = m.ladder_gain2(f) / (1.0 + 20.0 / f);
        assert!((10.0 * ratio.log10()).abs() < 1.5, "{f} Hz: {ratio}");
    }
}

/// The discrete filter the loop draws has the variance of the model over 0 .. fs/2.
#[test]
fn the_loop_filter_keeps_the_model_variance() {
    let ts = 1e-3;
    for corner in [None, Some(5.0), Some(30.0)] {
        let m = model(corner);
        let n = m.sensor_noise(ts).unwrap();
        let mut iir = plant::signal::Iir::new(&n.c, &n.d);
        let mut var = 0.0;
        for k in 0..200_000 {
            let h = iir.step(if k == 0 { 1.0 } else { 0.0 });
            var += h * h;
        }
        let var = var * n.sd_um.powi(2);
        let want = m.sensor_variance(0.0, 0.5 / ts);
        assert!(
            (var / want - 1.0).abs() < 0.03,
            "{corner:?}: filter {var}, model {want}"
        );
    }
}

#[test]
fn too_many_decades_too_slow_and_two_bands_are_refused() {
    let mut m = model(Some(10.0));
    m.lowest_hz = Some(0.01);
    assert!(m.validate().is_err());
    let mut m = model(Some(0.01));
    m.lowest_hz = Some(0.0001);
    let e = m.sensor_noise(20e-6).unwrap_err().to_string();
    assert!(e.contains("lowest_hz"), "{e}");
    let mut m = model(None);
    m.bands.push(m.bands[0]);
    assert!(m.disturbance().is_err());
}

/// Fitted to its own PSD (no estimation scatter), the model comes back.
#[test]
fn the_fit_recovers_a_model_from_its_own_psd() {
    let df = 0.01;
    let f: Vec<f64> = (0..50_000).map(|k| k as f64 * df).collect();
    for corner in [None, Some(8.0)] {
        let m = model(corner);
        let psd: Vec<f64> = f.iter().map(|&x| m.psd(x)).collect();
        let opts = FitOptions {
            bands_hz: vec![(0.1, 0.5)],
            exclude_hz: vec![],
            corner: true,
        };
        let r = fit_psd(&f, &psd, df, &opts).unwrap();
        let s = &r.spectrum;
        assert!(
            (s.white_um_per_rthz / 2e-5 - 1.0).abs() < 0.02,
            "{corner:?}: {s:?}"
        );
        match corner {
            None => assert!(s.corner_hz.is_none_or(|c| c < 0.05), "{s:?}"),
            Some(c) => assert!((s.corner_hz.unwrap() / c - 1.0).abs() < 0.1, "{s:?}"),
        }
        assert!((s.bands[0].rms_um / 0.02 - 1.0).abs() < 0.03, "{s:?}");
        assert!(r.residual_db < 0.2, "{}", r.residual_db);
        assert!((r.model_rms_um / r.psd_rms_um - 1.0).abs() < 0.01, "{r:?}");
    }
}
