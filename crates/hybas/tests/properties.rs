//! Property tests (seeded): the solution does not depend on the quadrature resolution,
//! agrees with the small-deflection closed form, and satisfies Eq 5.

use hybas::quadrature::{Rule, excess_strain};
use hybas::{
    Active, Drive, Geometry, Hybas, LimitKind, Material, Quadrature, Role, Settings, SolveStatus,
    VoltageConvention, small_deflection_c, solve_excess,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

fn config() -> Config {
    Config {
        cases: 96,
        rng_seed: RngSeed::Fixed(0x0048_5942_4153),
        failure_persistence: None,
        ..Config::default()
    }
}

fn settings(q: Quadrature) -> Settings {
    Settings {
        quadrature: q,
        enforce_limits: false,
        ..Settings::default()
    }
}

fn material(role: Role, d31: f64) -> Material {
    Material {
        id: "m".into(),
        name: "m".into(),
        role,
        d31_pc_per_n: d31,
        max_field_kv_cm: 1e4,
        limit: LimitKind::DepolingField,
        modulus_gpa: 10.0,
        source: String::new(),
    }
}

proptest! {
    #![proptest_config(config())]

    /// Gauss-Legendre at any resolution from 1 x 8 to 64 x 20 gives the same c to 1e-12;
    /// the paper's left Riemann sum (>= 1000 steps) agrees to 1e-9 (its error is O(h^4)
    /// here because the integrand and its slope vanish at both clamped ends).
    #[test]
    fn independent_of_quadrature_resolution(
        log_e in -8.0f64..-2.0,
        ld_mm in 1.0f64..50.0,
        panels in 1usize..=64,
        order in 8usize..=20,
        steps in 1000usize..5000,
    ) {
        let e = 10f64.powf(log_e);
        let ld = ld_mm * 1e-3;
        let reference = solve_excess(e, ld, &settings(Quadrature::GaussLegendre { panels: 64, order: 20 })).unwrap().0;
        let c = solve_excess(e, ld, &settings(Quadrature::GaussLegendre { panels, order })).unwrap().0;
        prop_assert!((c / reference - 1.0).abs() < 1e-12, "{} vs {}", c, reference);
        let r = solve_excess(e, ld, &settings(Quadrature::LeftRiemann { subintervals: steps })).unwrap().0;
        prop_assert!((r / reference - 1.0).abs() < 1e-9, "{} vs {}", r, reference);
    }

    /// c^2 = 105 e / Ld^6 at small excess strain e; the first correction is +0.367 e
    /// (from g(u) = u^2/2 - u^4/8 + ...), so c/c0 - 1 lies in (0, 0.5 e).
    #[test]
    fn closed_form_at_small_strain(log_e in -9.0f64..-3.0, ld_mm in 1.0f64..50.0) {
        let e = 10f64.powf(log_e);
        let ld = ld_mm * 1e-3;
        let (c, _, status) = solve_excess(e, ld, &Settings::default()).unwrap();
        prop_assert_eq!(status, SolveStatus::Converged);
        let c0 = small_deflection_c(e, ld);
        let rel = c / c0 - 1.0;
        prop_assert!(rel > -1e-14 && rel < 0.5 * e + 1e-14, "e={} rel={}", e, rel);
        if e > 1e-6 {
            prop_assert!((rel / e - 0.367).abs() < 0.01, "e={} rel/e={}", e, rel / e);
        }
    }

    /// The solved c satisfies Eq 5 to ~1e-14 of the excess, and c grows with the excess.
    #[test]
    fn satisfies_eq5_and_is_monotone(log_e in -8.0f64..-1.0, ld_mm in 1.0f64..50.0) {
        let e = 10f64.powf(log_e);
        let ld = ld_mm * 1e-3;
        let s = Settings::default();
        let (c, _, _) = solve_excess(e, ld, &s).unwrap();
        let rule = Rule::new(s.quadrature).unwrap();
        let f = excess_strain(0.5 * c * ld.powi(3), &rule);
        prop_assert!((f / e - 1.0).abs() < 1e-12, "F={} e={}", f, e);
        let (c2, _, _) = solve_excess(e * 1.001, ld, &s).unwrap();
        prop_assert!(c2 > c);
    }

    /// Any valid actuator converges with a negligible residual, and driving both
    /// components deflects more than either alone.
    #[test]
    fn hybas_converges_and_both_beats_either(
        d_neg in -2000.0f64..-10.0,
        d_pos in 1.0f64..50.0,
        t_esc in 100.0f64..1000.0,
        v_rms in 1.0f64..1000.0,
    ) {
        let mut g = Geometry::table1();
        g.esc.thickness_um = t_esc;
        let neg = material(Role::Negative, d_neg);
        let pos = material(Role::Positive, d_pos);
        let h = Hybas::new(&g, &neg, &pos).unwrap();
        let mut w = [0.0; 3];
        for (i, active) in Active::ALL.into_iter().enumerate() {
            let d = Drive { v_rms, active, convention: VoltageConvention::Peak };
            let sol = h.solve(&d, &settings(Quadrature::default())).unwrap();
            prop_assert_eq!(sol.status, SolveStatus::Converged);
            prop_assert!(sol.residual.abs() < 1e-14 * (1.0 + sol.strains.excess));
            w[i] = sol.w_max_m;
        }
        prop_assert!(w[2] > w[0] && w[2] > w[1]);
    }
}
