use super::*;
use plant::Zpk;

#[test]
fn embedded_files_load() {
    let p = load_plant(&Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1)).unwrap();
    assert_eq!(p.loop_plant.poles.len(), 6);
    assert_eq!(p.operating_v, (-50.0, 500.0));
    assert!((p.dac.unwrap().lsb - 20_000.0 / 65536.0).abs() < 1e-12);
    assert!((p.adc.unwrap().lsb - 40.0 / 65536.0).abs() < 1e-12);
    let bj = load_plant(&Source::embedded(BJ_PLANT.0, BJ_PLANT.1)).unwrap();
    assert!(bj.actuator_discrete.is_some());
    // DC gain of the matched d2c of Eq 3.12: B(1)/F(1) = -26.28 dB, from the
    // equation's coefficients (the matched map keeps the DC gain).
    let g = bj.actuator.dcgain().unwrap();
    assert!((20.0 * g.abs().log10() + 26.28).abs() < 0.01);
}

#[test]
fn the_libraries_thesis_rig_is_the_shipped_plant_file() {
    // `control::rig` serves the tests and benchmarks that run the thesis rig without a
    // plant file; it must be what data/plant/thesis.toml says.
    let p = load_plant(&Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1)).unwrap();
    assert_eq!(p.dac, Some(control::rig::dac()));
    assert_eq!(p.adc, Some(control::rig::adc()));
    assert_eq!(p.decoder, Some(control::rig::decoder()));
    assert_eq!(p.disturbance, Some(control::rig::disturbance()));
    assert_eq!(p.noise, Some(control::rig::sensor_noise()));
}

#[test]
fn bj_actuator_keeps_the_box_jenkins_model() {
    let text = include_str!("../../../../data/plant/actuator_bj.toml");
    let p = load_plant(&Source::embedded("actuator_bj.toml", text)).unwrap();
    let bj = p.actuator_bj.expect("form bj");
    assert_eq!(bj.b, [0.0, -0.0199, 0.03581, -0.02098, 0.0006357]);
    assert_eq!(bj.c, [1.0, 0.5793]);
    assert_eq!(bj.d, [1.0, -0.4078]);
    assert_eq!(bj.ts_s, 20e-6);
    assert_eq!(bj.noise_sd_um, Some(0.097));
    assert!(p.amplifier.is_none());
    // Without c and d the noise model is white; a non-monic c and a negative sd are
    // refused, naming the key.
    let white = text
        .replace("c = [1.0, 0.5793]\n", "")
        .replace("d = [1.0, -0.4078]\n", "");
    let bj = load_plant(&Source::embedded("w", &white))
        .unwrap()
        .actuator_bj
        .unwrap();
    assert_eq!((bj.c, bj.d), (vec![1.0], vec![1.0]));
    let bad = text.replace("c = [1.0, 0.5793]", "c = [2.0, 0.5793]");
    let e = load_plant(&Source::embedded("bad", &bad))
        .unwrap_err()
        .to_string();
    assert!(e.contains("monic"), "{e}");
    let bad = text.replace("noise_sd_um = 0.097", "noise_sd_um = -1.0");
    let e = load_plant(&Source::embedded("bad", &bad))
        .unwrap_err()
        .to_string();
    assert!(e.contains("noise_sd_um"), "{e}");
    // The plant files with an amplifier have no direct BJ path but keep the model.
    let t = load_plant(&Source::embedded(BJ_PLANT.0, BJ_PLANT.1)).unwrap();
    assert!(t.actuator_bj.is_some() && t.amplifier.is_some());
}

#[test]
fn embedded_default_is_the_printed_thesis_plant() {
    let p = load_plant(&Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1)).unwrap();
    let want = plant::thesis::plant_eq_5_3();
    let w: Vec<f64> = plant::freq::logspace(1.0, 1e5, 50)
        .iter()
        .map(|f| 2.0 * std::f64::consts::PI * f)
        .collect();
    for (a, b) in p.loop_plant.freqresp(&w).iter().zip(want.freqresp(&w)) {
        assert!((a - b).norm() <= 1e-12 * b.norm());
    }
    assert_eq!(p.sensor_gain, plant::thesis::SENSOR_GAIN);
}

fn err(text: &str) -> String {
    load_plant(&Source::embedded("p.toml", text))
        .unwrap_err()
        .to_string()
}

#[test]
fn errors_name_file_line_and_key() {
    let base = DEFAULT_PLANT.1;
    let e = err(&base.replace(
        "operating_v = [-50.0, 500.0]",
        "operating_v = [500.0, -50.0]",
    ));
    assert!(
        e.contains("p.toml, line") && e.contains("limits.operating_v") && e.contains("min < max"),
        "{e}"
    );
    let e = err(&base.replace("gain = -1.0", "gian = -1.0"));
    assert!(e.contains("p.toml, line") && e.contains("gian"), "{e}");
    let e = err(&base.replace(
        "num = [-307.4, -5.294e7, -1.867e11, -3.105e16]",
        "num = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]",
    ));
    assert!(e.contains("improper"), "{e}");
    let e = err(&base.replace("form = \"tf\"", "form = \"ss\""));
    assert!(e.contains("actuator.form") && e.contains("\"ss\""), "{e}");
    let e = err(&base.replace("version = 1", "version = 7"));
    assert!(e.contains("version 1"), "{e}");
    let e = err(&base.replace("den = [1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17]\n", ""));
    assert!(e.contains("actuator.den") && e.contains("missing"), "{e}");
    let e = err(&base.replace(
        "bits = 16\nrange_v = [-10.0, 10.0]\namplifier",
        "bits = \"sixteen\"\nrange_v = [-10.0, 10.0]\namplifier",
    ));
    assert!(e.contains("p.toml, line"), "{e}");
    let e = err("version = 1\nname = [");
    assert!(e.contains("p.toml, line"), "{e}");
}

/// A first-order BJ model identified from a record in mV and um.
fn identified() -> Identified {
    let model = sysid::model::PolyModel {
        structure: sysid::model::Structure::Bj,
        a: vec![1.0],
        b: vec![0.1],
        c: vec![1.0, 0.2],
        d: vec![1.0, -0.3],
        f: vec![1.0, -0.5],
        nk: 1,
        ts_s: 20e-6,
    };
    let channel = |name: &str, unit: &str, k: f64| IdentifiedChannel {
        name: name.into(),
        unit: Some(unit.into()),
        to_file_unit: Some(k),
    };
    Identified {
        data: "r.mcap".into(),
        input: channel("/u", "mV", 1e-3),
        output: channel("/y", "um", 1.0),
        validation: "v.mcap".into(),
        initial_state: "zero".into(),
        chosen: "BJ".into(),
        fits: vec![schema::FitToml {
            model: "BJ".into(),
            fit_percent: 81.5,
        }],
        model: Some(model),
        params_sd: Some(vec![0.01; 4]),
        innovation_sd: Some(0.1),
        continuous_fit: None,
        dc_gain: Some(0.2),
        continuous_zeros: vec![],
        continuous_poles: vec![num_complex::Complex64::new(-3.0e4, 0.0)],
        continuous_gain: Some(6.0e3),
        rig: None,
    }
}

#[test]
fn written_plant_files_load_back_as_written() {
    let id = identified();
    let text = plant_toml(&id).unwrap();
    let p = load_plant(&Source::embedded("w.toml", &text)).unwrap();
    let bj = p.actuator_bj.expect("form bj");
    // B in V: 0.1 um/mV is 100 um/V; one sample of delay.
    assert_eq!(bj.b, [0.0, 100.0]);
    assert_eq!(
        (bj.f, bj.c, bj.d),
        (vec![1.0, -0.5], vec![1.0, 0.2], vec![1.0, -0.3])
    );
    assert_eq!((bj.ts_s, bj.noise_sd_um), (20e-6, Some(0.1)));
    assert_eq!(p.sensor_gain, 1.0);
    assert_eq!(p.operating_v, (-50.0, 500.0));
    // The same schema reads what it wrote, [identification] included.
    let back: schema::PlantToml = toml::from_str(&text).unwrap();
    let ident = back.identification.unwrap();
    assert_eq!(ident.fits, id.fits);
    assert_eq!(ident.estimated, id.model);
    assert_eq!(
        ident.units,
        "input [mV] and output [um] converted to V and um"
    );
    assert!(back.actuator.source.contains("fit 81.50 % on v.mcap"));
    // A negative DC gain flips the sensor; no model at all is an error.
    let neg = Identified {
        dc_gain: Some(-0.2),
        ..id.clone()
    };
    let p = load_plant(&Source::embedded("n.toml", &plant_toml(&neg).unwrap())).unwrap();
    assert_eq!(p.sensor_gain, -1.0);
    let none = Identified { model: None, ..id };
    assert!(matches!(plant_toml(&none), Err(crate::Error::NoModel)));
}

#[test]
fn written_files_carry_the_rig_with_the_feedback_sign() {
    // The thesis rig (H = -1) around a model of positive DC gain: the sensor's sign is
    // flipped, and said; amplifier, converters and limits are the thesis's.
    let rig = super::Rig::from_source(&Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1)).unwrap();
    let id = Identified {
        rig: Some(rig),
        ..identified()
    };
    let text = plant_toml(&id).unwrap();
    let p = load_plant(&Source::embedded("r.toml", &text)).unwrap();
    let thesis = load_plant(&Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1)).unwrap();
    assert_eq!(p.sensor_gain, 1.0);
    assert!(
        text.contains("its sign set to + (the file says -1)"),
        "{text}"
    );
    assert_eq!(p.amplifier, thesis.amplifier);
    assert_eq!(
        (p.dac, p.adc, p.decoder),
        (thesis.dac, thesis.adc, thesis.decoder)
    );
    assert_eq!(
        (p.operating_v, p.absolute_v),
        (thesis.operating_v, thesis.absolute_v)
    );
    assert!(p.disturbance.is_none() && p.noise.is_none());
    let back: schema::PlantToml = toml::from_str(&text).unwrap();
    let note = back.identification.unwrap().rig.unwrap();
    assert!(
        note.starts_with(
            "amplifier, sensor, DAC, ADC, limits from <embedded data/plant/thesis.toml>"
        ),
        "{note}"
    );
    // With a negative DC gain the thesis's H = -1 is kept as it is.
    let neg = Identified {
        dc_gain: Some(-0.2),
        ..id
    };
    let text = plant_toml(&neg).unwrap();
    assert!(!text.contains("its sign set"), "{text}");
    let p = load_plant(&Source::embedded("n.toml", &text)).unwrap();
    assert_eq!(p.sensor_gain, -1.0);
}

#[test]
fn written_continuous_fits_load_as_zpk() {
    let z = Zpk::new(
        vec![],
        vec![
            num_complex::Complex64::new(-100.0, 2.0e4),
            num_complex::Complex64::new(-100.0, -2.0e4),
        ],
        4.0e8,
        plant::Timebase::Continuous,
    )
    .unwrap();
    let id = Identified {
        model: None,
        params_sd: None,
        innovation_sd: None,
        continuous_fit: Some(z.clone()),
        input: IdentifiedChannel {
            unit: None,
            to_file_unit: None,
            ..identified().input
        },
        ..identified()
    };
    let text = plant_toml(&id).unwrap();
    assert!(text.contains("form = \"zpk\""), "{text}");
    assert!(text.contains("not both known units"), "{text}");
    let p = load_plant(&Source::embedded("z.toml", &text)).unwrap();
    assert_eq!(p.actuator.poles, z.poles);
    assert_eq!(p.actuator.gain, z.gain);
    assert!(p.actuator_discrete.is_none());
}

#[test]
fn shipped_plant_files_survive_the_schema_both_ways() {
    for text in [
        DEFAULT_PLANT.1,
        BJ_PLANT.1,
        include_str!("../../../../data/plant/actuator_bj.toml"),
    ] {
        let a: schema::PlantToml = toml::from_str(text).unwrap();
        let b: schema::PlantToml = toml::from_str(&toml::to_string(&a).unwrap()).unwrap();
        assert_eq!(a, b);
    }
}

// Issue 11, items 3 and 4: every number is range-checked where it is read, the message
// naming the line and the key; model orders are limited.
#[test]
fn numbers_outside_their_physical_range_are_refused_at_the_key() {
    let bj = include_str!("../../../../data/plant/actuator_bj.toml");
    let base = DEFAULT_PLANT.1;
    for (text, from, to, key, says) in [
        (
            bj,
            "ts_s = 20e-6",
            "ts_s = 1e300",
            "actuator.ts_s",
            "sample period 1e300 s",
        ),
        (
            bj,
            "ts_s = 20e-6",
            "ts_s = 1e-300",
            "actuator.ts_s",
            "outside the accepted",
        ),
        (
            base,
            "gain = -1.0",
            "gain = 5e-324",
            "sensor.gain",
            "outside the accepted range",
        ),
        (
            base,
            "gain = -1.0",
            "gain = 1e300",
            "sensor.gain",
            "outside the accepted range",
        ),
        (
            base,
            "operating_v = [-50.0, 500.0]",
            "operating_v = [-1e308, 1e308]",
            "limits.operating_v",
            "at most 1e9 in magnitude",
        ),
        (
            base,
            "amplitude_mean_um = 0.0348",
            "amplitude_mean_um = inf",
            "disturbance.amplitude_mean_um",
            "found inf",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        let e = err(&text.replacen(from, to, 1));
        assert!(
            e.contains("p.toml, line") && e.contains(key) && e.contains(says),
            "{to}: {e}"
        );
    }
    let den: Vec<String> = (0..2001).map(|k| format!("{}", 1.0 + k as f64)).collect();
    let e = err(&base.replacen(
        "den = [1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17]",
        &format!("den = [{}]", den.join(", ")),
        1,
    ));
    assert!(
        e.contains("actuator.den") && e.contains("models of order up to 100"),
        "{e}"
    );
}
