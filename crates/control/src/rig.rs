//! The thesis rig's hardware around the plant, for the tests, benchmarks and examples that
//! run the sampled loop as the thesis ran it. The product reads the same values from
//! `data/plant/thesis.toml` (a test in `piezo-io` holds the two equal).

use crate::sampled::{Disturbance, Quantizer, SensorNoise};

/// The DAC as a quantiser of the actuator's voltage: the dSPACE DS2102, 16 bits over
/// +-10 V (thesis 2.2), times the Trek amplifier's 1000 V/V (thesis 2.3). One step is
/// 0.305 V at the actuator.
pub fn dac() -> Quantizer {
    // 16 bits over a non-empty finite range: `bits` cannot refuse it.
    Quantizer::bits(16, -10_000.0, 10_000.0).expect("16 bits over +-10 kV")
}

/// The ADC as a quantiser of the measured position: the DS2003 set to 16 bits over
/// +-10 V (thesis 2.2), times the OVD-20's 2 um/V (Appendix D). One step is 0.61 nm.
pub fn adc() -> Quantizer {
    Quantizer::bits(16, -20.0, 20.0).expect("16 bits over +-20 um")
}

/// The vibrometer's decoder: 8 nm steps over +-16 um (thesis 2.6.1, Appendix D).
pub fn decoder() -> Quantizer {
    Quantizer {
        lsb: 0.008,
        min: -16.0,
        max: 16.0,
    }
}

/// The floor disturbance: a 0.1-0.5 Hz sine, peak 34.8 nm mean, 18.5 nm standard
/// deviation (thesis 2.7, Table 2.3 and Fig 2.17).
pub fn disturbance() -> Disturbance {
    Disturbance {
        freq_hz: (0.1, 0.5),
        amplitude_mean_um: 0.0348,
        amplitude_sd_um: 0.0185,
    }
}

/// The sensor noise: the Box-Jenkins noise model `C/D` of thesis Eq 3.12 driven by a
/// 2 nm white innovation (the innovation's level is not in the thesis: assumed).
pub fn sensor_noise() -> SensorNoise {
    SensorNoise {
        sd_um: 0.002,
        c: vec![1.0, 0.5793],
        d: vec![1.0, -0.4078],
    }
}

/// The three converters in the order the budget and the design judge take them:
/// `[DAC, decoder, ADC]`.
pub fn converters() -> [Option<Quantizer>; 3] {
    [Some(dac()), Some(decoder()), Some(adc())]
}
