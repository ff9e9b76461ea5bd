//! Unit tests of `piezoctl reproduce`.

use super::*;
use num_complex::Complex64;

#[test]
fn true_model_is_eq_3_12() {
    let want = plant::thesis::bj_eq_3_12();
    let got = thesis_bj().g_tf().unwrap();
    for w in [0.01, 0.3, 1.0, 2.5] {
        let z = Complex64::from_polar(1.0, w);
        assert!((want.eval(z) - got.eval(z)).norm() < 1e-12 * want.eval(z).norm().max(1.0));
    }
}

#[test]
fn five_significant_digits() {
    assert_eq!(g(1.92183), "1.9218");
    assert_eq!(g(2497.81), "2497.8");
    assert_eq!(g(-3.105e16), "-3.1050e16");
    assert_eq!(g(0.0), "0");
    assert_eq!(g(-50.0), "-50");
}

#[test]
fn one_computed_figure_per_row() {
    // The identified branch exercises the same code; the embedded one is cheap.
    let gh = load_loop_plant(None, true).unwrap();
    let agh = load_loop_plant(None, false).unwrap();
    let d2c =
        plant::discretize::d2c_matched(&plant::thesis::bj_eq_3_12().to_zpk().unwrap()).unwrap();
    let cells = figures(&d2c, &gh, &agh, 82.0).unwrap();
    assert_eq!(cells.len(), ROWS.len());
    assert!((cells[11].values[0] - 1.9218).abs() < 2e-3);
}
