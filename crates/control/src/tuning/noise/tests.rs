use super::*;
use crate::budget::rig_sources;
use crate::sampled::{Disturbance, SensorNoise};
use crate::tuning::ms::{MsOptions, ms_design};
use plant::thesis;

const TS: f64 = 20e-6;

/// The thesis rig (Eq 5.3, H = -1, 50 kHz) with its sensor noise (BJ C/D, 2 nm) and
/// floor disturbance (2.7), converters off (as `tune` without --quantization).
fn tuner() -> NoiseTuner {
    let noise = SensorNoise {
        sd_um: 0.002,
        c: vec![1.0, thesis::BJ_C[0]],
        d: vec![1.0, thesis::BJ_D[0]],
    };
    let dist = Disturbance {
        freq_hz: (0.1, 0.5),
        amplitude_mean_um: 0.0348,
        amplitude_sd_um: 0.0185,
    };
    let p = thesis::plant_eq_5_3().to_ss().unwrap();
    NoiseTuner::new(
        &p,
        thesis::SENSOR_GAIN,
        TS,
        rig_sources([None; 3], Some(&noise), Some(&dist)),
    )
    .unwrap()
}

fn opts(objective: NoiseObjective) -> NoiseTuneOptions {
    NoiseTuneOptions {
        objective,
        ms: 1.4,
        mt: 1.4,
        pid_tf_s: None,
    }
}

#[test]
fn at_the_ms_designs_bandwidth_the_noise_design_is_no_worse() {
    let t = tuner();
    let hp = thesis::plant_eq_5_3().scaled(thesis::SENSOR_GAIN);
    let ms = t
        .evaluate(&ms_design(&hp, &MsOptions::default()).unwrap().pid)
        .unwrap();
    // Found by the search alone (no start).
    let d = t
        .design(
            &opts(NoiseObjective::MinNoise {
                min_bandwidth_hz: ms.bandwidth_hz,
            }),
            &[],
        )
        .unwrap();
    let b = d.best.unwrap();
    assert!(
        b.bandwidth_hz >= ms.bandwidth_hz && b.ms <= 1.4 && b.mt <= 1.4,
        "{b:?}"
    );
    assert!(
        b.rms_um <= ms.rms_um,
        "noise design {} um, Ms design {} um",
        b.rms_um,
        ms.rms_um
    );
}

#[test]
fn the_curve_holds_its_bandwidths_and_the_bound_gives_the_bandwidth_back() {
    let t = tuner();
    let o = opts(NoiseObjective::MinNoise {
        min_bandwidth_hz: 10.0,
    });
    // A PI meets Ms = Mt = 1.4 up to about 38 Hz on this plant (the Ms design's ki).
    let top = t.max_bandwidth(&o).unwrap();
    assert!(
        top.bandwidth_hz > 30.0 && top.bandwidth_hz < 60.0,
        "{top:?}"
    );
    let curve = t.tradeoff(&o, &[10.0, 20.0, 30.0], &[]).unwrap();
    let rms: Vec<f64> = curve
        .iter()
        .map(|(_, d)| d.best.as_ref().unwrap().rms_um)
        .collect();
    for (b, d) in &curve {
        let got = d.best.as_ref().unwrap().bandwidth_hz;
        assert!(got >= *b && got <= 1.02 * b, "{b} Hz: {got} Hz");
    }
    // On this rig the floor disturbance (through S) and the resonance of T dominate:
    // below the Ms bound's bandwidth, more bandwidth costs no noise.
    assert!(rms[2] <= rms[0], "{rms:?}");
    // The largest bandwidth under the 20 Hz design's noise is at least 20 Hz.
    let bound = rms[1] * (1.0 + 1e-9);
    let d = t
        .design(
            &opts(NoiseObjective::MaxBandwidth { max_rms_um: bound }),
            &[],
        )
        .unwrap();
    let b = d.best.unwrap();
    assert!(b.rms_um <= bound && b.bandwidth_hz >= 20.0 * 0.99, "{b:?}");
}

#[test]
fn an_unreachable_bandwidth_is_infeasible() {
    let d = tuner()
        .design(
            &opts(NoiseObjective::MinNoise {
                min_bandwidth_hz: 20_000.0,
            }),
            &[],
        )
        .unwrap();
    assert!(d.best.is_none());
    assert!(
        matches!(d.status, NoiseTuneStatus::Infeasible(_)),
        "{:?}",
        d.status
    );
    let bad = NoiseTuneOptions {
        ms: 1.0,
        ..opts(NoiseObjective::MinNoise {
            min_bandwidth_hz: 1.0,
        })
    };
    assert!(
        tuner()
            .design(&bad, &[])
            .unwrap_err()
            .to_string()
            .contains("must exceed 1")
    );
}
