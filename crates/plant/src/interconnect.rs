//! Series, parallel and feedback interconnections in state space.
//!
//! Systems with different timebases are refused, never silently combined.

use nalgebra::{DMatrix, DVector};

use crate::error::{PlantError, Result};
use crate::ss::Ss;

/// `g2 * g1`: the output of `g1` drives `g2`.
pub fn series(g1: &Ss, g2: &Ss) -> Result<Ss> {
    g1.timebase.check_same(&g2.timebase)?;
    let (n1, n2) = (g1.order(), g2.order());
    let n = n1 + n2;
    let mut a = DMatrix::<f64>::zeros(n, n);
    a.view_mut((0, 0), (n1, n1)).copy_from(&g1.a);
    a.view_mut((n1, n1), (n2, n2)).copy_from(&g2.a);
    a.view_mut((n1, 0), (n2, n1))
        .copy_from(&(&g2.b * g1.c.transpose()));
    let mut b = DVector::<f64>::zeros(n);
    b.rows_mut(0, n1).copy_from(&g1.b);
    b.rows_mut(n1, n2).copy_from(&(&g2.b * g1.d));
    let mut c = DVector::<f64>::zeros(n);
    c.rows_mut(0, n1).copy_from(&(&g1.c * g2.d));
    c.rows_mut(n1, n2).copy_from(&g2.c);
    Ok(Ss {
        a,
        b,
        c,
        d: g1.d * g2.d,
        timebase: g1.timebase,
    })
}

/// `g1 + g2`: both driven by the same input, outputs summed.
pub fn parallel(g1: &Ss, g2: &Ss) -> Result<Ss> {
    g1.timebase.check_same(&g2.timebase)?;
    let (n1, n2) = (g1.order(), g2.order());
    let n = n1 + n2;
    let mut a = DMatrix::<f64>::zeros(n, n);
    a.view_mut((0, 0), (n1, n1)).copy_from(&g1.a);
    a.view_mut((n1, n1), (n2, n2)).copy_from(&g2.a);
    let mut b = DVector::<f64>::zeros(n);
    b.rows_mut(0, n1).copy_from(&g1.b);
    b.rows_mut(n1, n2).copy_from(&g2.b);
    let mut c = DVector::<f64>::zeros(n);
    c.rows_mut(0, n1).copy_from(&g1.c);
    c.rows_mut(n1, n2).copy_from(&g2.c);
    Ok(Ss {
        a,
        b,
        c,
        d: g1.d + g2.d,
        timebase: g1.timebase,
    })
}

/// Closed loop of `g` with `h` in the feedback path (thesis Fig 4.9 a): `y = g u`,
/// `u = r + sign * h y`. `sign = -1.0` is negative feedback, `g / (1 + g h)`.
pub fn feedback(g: &Ss, h: &Ss, sign: f64) -> Result<Ss> {
    g.timebase.check_same(&h.timebase)?;
    let e_den = 1.0 - sign * g.d * h.d;
    if e_den.abs() <= 1e-14 * (1.0 + (g.d * h.d).abs()) {
        return Err(PlantError::AlgebraicLoop);
    }
    let e = 1.0 / e_den;
    let (n1, n2) = (g.order(), h.order());
    let n = n1 + n2;
    // y = e (C1 x1 + sign D1 C2 x2 + D1 r); u = r + sign (C2 x2 + D2 y).
    let cy1 = &g.c * e;
    let cy2 = &h.c * (e * sign * g.d);
    let dy = e * g.d;
    let cu1 = &cy1 * (sign * h.d);
    let cu2 = &h.c * sign + &cy2 * (sign * h.d);
    let du = 1.0 + sign * h.d * dy;
    let mut a = DMatrix::<f64>::zeros(n, n);
    a.view_mut((0, 0), (n1, n1))
        .copy_from(&(&g.a + &g.b * cu1.transpose()));
    a.view_mut((0, n1), (n1, n2))
        .copy_from(&(&g.b * cu2.transpose()));
    a.view_mut((n1, 0), (n2, n1))
        .copy_from(&(&h.b * cy1.transpose()));
    a.view_mut((n1, n1), (n2, n2))
        .copy_from(&(&h.a + &h.b * cy2.transpose()));
    let mut b = DVector::<f64>::zeros(n);
    b.rows_mut(0, n1).copy_from(&(&g.b * du));
    b.rows_mut(n1, n2).copy_from(&(&h.b * dy));
    let mut c = DVector::<f64>::zeros(n);
    c.rows_mut(0, n1).copy_from(&cy1);
    c.rows_mut(n1, n2).copy_from(&cy2);
    Ok(Ss {
        a,
        b,
        c,
        d: dy,
        timebase: g.timebase,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Tf, Timebase};
    use num_complex::Complex64;

    fn tf(num: &[f64], den: &[f64]) -> Ss {
        Tf::new(num.to_vec(), den.to_vec(), Timebase::Continuous)
            .unwrap()
            .to_ss()
            .unwrap()
    }

    #[test]
    fn feedback_matches_the_formula() {
        let g = tf(&[2.0, 1.0], &[1.0, 3.0, 5.0]);
        let h = tf(&[1.0], &[0.1, 1.0]);
        let cl = feedback(&g, &h, -1.0).unwrap();
        for w in [0.0, 0.3, 2.0, 40.0] {
            let s = Complex64::new(0.0, w);
            let (gv, hv) = (g.eval(s), h.eval(s));
            let want = gv / (1.0 + gv * hv);
            assert!((cl.eval(s) - want).norm() < 1e-12 * want.norm().max(1e-12));
        }
    }

    #[test]
    fn feedback_with_feedthrough_and_positive_sign() {
        let g = tf(&[1.0, 2.0], &[1.0, 1.0]);
        let h = Ss::gain(0.5, Timebase::Continuous);
        let cl = feedback(&g, &h, 1.0).unwrap();
        let s = Complex64::new(0.0, 1.7);
        let gv = g.eval(s);
        let want = gv / (1.0 - gv * 0.5);
        assert!((cl.eval(s) - want).norm() < 1e-12);
        assert!(matches!(
            feedback(
                &Ss::gain(1.0, Timebase::Continuous),
                &Ss::gain(1.0, Timebase::Continuous),
                1.0
            ),
            Err(PlantError::AlgebraicLoop)
        ));
    }

    #[test]
    fn series_and_parallel() {
        let g1 = tf(&[1.0], &[1.0, 1.0]);
        let g2 = tf(&[3.0, 1.0], &[1.0, 0.5, 4.0]);
        let s = Complex64::new(0.0, 0.9);
        assert!((series(&g1, &g2).unwrap().eval(s) - g1.eval(s) * g2.eval(s)).norm() < 1e-13);
        assert!((parallel(&g1, &g2).unwrap().eval(s) - (g1.eval(s) + g2.eval(s))).norm() < 1e-13);
    }

    #[test]
    fn mixed_timebases_are_refused() {
        let g1 = tf(&[1.0], &[1.0, 1.0]);
        let mut g2 = g1.clone();
        g2.timebase = Timebase::discrete(1e-3).unwrap();
        assert!(matches!(
            series(&g1, &g2),
            Err(PlantError::TimebaseMismatch(..))
        ));
    }
}
