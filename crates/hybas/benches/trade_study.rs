//! Benchmarks: one solve of Eq 5 and the full trade study of Appendix A
//! (6 pairs x 2 voltages x 3 configurations).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hybas::{
    Active, Drive, Geometry, Hybas, LimitKind, Material, MaterialDb, Quadrature, Role, Settings,
    VoltageConvention, trade_study,
};

fn table3() -> MaterialDb {
    let m = |id: &str, role, d31, field, limit, e| Material {
        id: id.into(),
        name: id.into(),
        role,
        d31_pc_per_n: d31,
        max_field_kv_cm: field,
        limit,
        modulus_gpa: e,
        source: String::new(),
    };
    use LimitKind::*;
    use Role::*;
    MaterialDb {
        version: 1,
        materials: vec![
            m("hard-pzt", Negative, -150.0, 20.0, DepolingField, 79.0),
            m("soft-pzt", Negative, -360.0, 20.0, DepolingField, 67.0),
            m("pzn-pt", Negative, -970.0, 20.0, DepolingField, 12.0),
            m("pvdf-uni", Positive, 20.0, 1600.0, DielectricStrength, 2.0),
            m("pvdf-bi", Positive, 8.0, 1600.0, DielectricStrength, 2.0),
        ],
    }
}

fn bench(c: &mut Criterion) {
    let db = table3();
    let g = Geometry::table1();
    let h = Hybas::new(&g, db.get("pzn-pt").unwrap(), db.get("pvdf-uni").unwrap()).unwrap();
    let drive = Drive {
        v_rms: 650.0,
        active: Active::Both,
        convention: VoltageConvention::Peak,
    };
    let gl = Settings::default();
    c.bench_function("solve 650 V_RMS, Gauss-Legendre 4x12", |b| {
        b.iter(|| h.solve(black_box(&drive), &gl).unwrap())
    });
    let riemann = Settings {
        quadrature: Quadrature::LeftRiemann { subintervals: 1000 },
        ..Settings::default()
    };
    c.bench_function("solve 650 V_RMS, left Riemann 1000 (paper)", |b| {
        b.iter(|| h.solve(black_box(&drive), &riemann).unwrap())
    });
    c.bench_function("trade study, Table 3 at 100 and 650 V_RMS", |b| {
        b.iter(|| {
            trade_study(
                black_box(&db),
                &g,
                &[100.0, 650.0],
                VoltageConvention::Peak,
                &gl,
            )
            .unwrap()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
