//! Fuzz targets of the hysteresis file, the HYBAS inputs and the lab record formats (MAT
//! v5, NumPy `.npy`/`.npz`, LabVIEW TDMS): each reader must return `Ok` or `Err` on any
//! damage, never panic. What a reader accepts goes one step further, as a command would
//! take it: a hysteresis model is inverted over its range, a HYBAS pair of materials
//! solved on the geometry, a lab record's channels become a record.

use piezo_io::hybas_file;
use piezo_io::hysteresis_file::{HysteresisFile, load_hysteresis};
use piezo_io::record::Record;
use piezo_io::source::Source;
use plant::hysteresis::{Creep, Hysteresis, PrandtlIshlinskii};

use super::mutate::Kind;
use super::{Scratch, Seed, fixture, fuzz, text_seeds};

/// Hysteresis files as `piezoctl hysteresis -o` writes them: with and without creep and
/// the output polynomial.
fn hysteresis_seeds() -> Vec<Seed> {
    let with_creep = Hysteresis {
        pi: PrandtlIshlinskii::new(vec![0.0, 20.0, 40.0, 80.0], vec![0.6, 0.1, 0.05, 0.02])
            .expect("model"),
        poly: vec![0.01, 1e-5],
        offset: 1.5,
        creep: Some(Creep::new(vec![0.05, 0.5], vec![0.02, 0.03], 20e-6).expect("creep")),
    };
    let plain = Hysteresis {
        pi: PrandtlIshlinskii::new(vec![0.0, 50.0], vec![1.0, 0.2]).expect("model"),
        poly: Vec::new(),
        offset: 0.0,
        creep: None,
    };
    let mut file = HysteresisFile::new(
        "fuzz",
        "a seed of the fuzz target",
        &with_creep,
        (-50.0, 500.0),
    );
    file.fit = Some(piezo_io::hysteresis_file::FitTable {
        loop_width_percent: 15.0,
        fit_percent: 99.6,
        rms_error: 0.012,
        output_unit: "um".into(),
    });
    let files = [
        ("creep", file),
        (
            "plain",
            HysteresisFile::new("plain", "a seed", &plain, (0.0, 100.0)),
        ),
    ];
    files
        .into_iter()
        .map(|(n, f)| Seed::new(n, f.to_toml().expect("toml").into_bytes()))
        .collect()
}

#[test]
fn fuzz_hysteresis_files() {
    let seeds = hysteresis_seeds();
    let scratch = Scratch::new("case.toml");
    fuzz("hysteresis_files", &seeds, Kind::Text, 300, |_, m, _| {
        let Ok(spec) = Source::read(scratch.put(m)).and_then(|s| load_hysteresis(&s)) else {
            return false;
        };
        // As `compensate` would use it: the model and its inverse over the range.
        let (lo, hi) = spec.range_v;
        let v: Vec<f64> = (0..=64).map(|k| lo + (hi - lo) * k as f64 / 64.0).collect();
        let w = spec.model.apply(&v);
        if let Ok(mut inv) = spec.model.inverse(lo, hi) {
            let _ = inv.apply(&w);
        }
        true
    });
}

#[test]
fn fuzz_hybas_files() {
    let mut seeds = text_seeds(
        &["data/hybas/materials.toml", "data/hybas/geometry.toml"],
        &[],
    );
    for s in &mut seeds {
        s.field = Some(if s.name.contains("materials") {
            "materials"
        } else {
            "geometry"
        });
    }
    let scratch = Scratch::new("case.toml");
    let db0 = hybas_file::materials(&Source::embedded("m", hybas_file::DEFAULT_MATERIALS))
        .expect("the shipped materials");
    let g0 = hybas_file::geometry(&Source::embedded("g", hybas_file::DEFAULT_GEOMETRY))
        .expect("the shipped geometry");
    fuzz("hybas_files", &seeds, Kind::Text, 300, |seed, m, rng| {
        let Ok(src) = Source::read(scratch.put(m)) else {
            return false;
        };
        let (db, g) = if seed.field == Some("materials") {
            match hybas_file::materials(&src) {
                Ok(db) => (db, g0.clone()),
                Err(_) => return false,
            }
        } else {
            match hybas_file::geometry(&src) {
                Ok(g) => (db0.clone(), g),
                Err(_) => return false,
            }
        };
        // As `hybas` would: a negative and a positive material solved on the geometry.
        if rng.below(4) == 0 {
            let neg = db.materials.iter().find(|x| x.d31_pc_per_n < 0.0);
            let pos = db.materials.iter().find(|x| x.d31_pc_per_n > 0.0);
            if let (Some(n), Some(p)) = (neg, pos)
                && let Ok(h) = hybas::Hybas::new(&g, n, p)
            {
                let drive = hybas::Drive {
                    v_rms: 100.0,
                    active: hybas::Active::Both,
                    convention: hybas::VoltageConvention::default(),
                };
                let _ = h.solve(&drive, &hybas::Settings::default());
            }
        }
        true
    });
}

#[test]
fn fuzz_lab_records() {
    let files = [
        "tests/fixtures/lab_ident.mat",
        "tests/fixtures/lab_iddata.mat",
        "tests/fixtures/lab_struct.mat",
        "tests/fixtures/lab_controldesk.mat",
        "tests/fixtures/lab_ident.npy",
        "tests/fixtures/lab_f32_fortran.npy",
        "tests/fixtures/lab_ident.npz",
        "tests/fixtures/lab_deflated.npz",
        "tests/fixtures/lab_ident.tdms",
    ];
    let seeds: Vec<Seed> = files.iter().map(|f| Seed::new(*f, fixture(f))).collect();
    let scratch: Vec<(&str, Scratch)> = ["mat", "npy", "npz", "tdms"]
        .into_iter()
        .map(|e| (e, Scratch::new(&format!("case.{e}"))))
        .collect();
    fuzz("lab_records", &seeds, Kind::Binary, 300, |seed, m, rng| {
        let ext = seed.name.rsplit('.').next().unwrap_or("");
        let Some((_, s)) = scratch.iter().find(|(e, _)| *e == ext) else {
            return false;
        };
        let rate = if rng.below(2) == 0 { None } else { Some(50e3) };
        Record::read(s.put(m), None, rate).is_ok()
    });
}
