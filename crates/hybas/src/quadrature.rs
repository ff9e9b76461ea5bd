//! Quadrature of the arc-length excess (Eq 5).
//!
//! With `x = (Ld/2) t` and `a = c Ld^3 / 2`, the slope of Eq 2 is
//! `w'(x) = -a t (1 - t^2)` and Eq 5 becomes, per unit dynamic length,
//!
//! ```text
//! (arc length - Ld) / Ld = F(a) = int_0^1 g(a t (1 - t^2)) dt,
//! g(u) = sqrt(1 + u^2) - 1 = u^2 / (1 + sqrt(1 + u^2)),
//! ```
//!
//! the second form of `g` having no cancellation, so excess strains of 1e-8 keep all
//! their digits. The integrand is a smooth function of a polynomial, so composite
//! Gauss-Legendre converges exponentially in the order; the paper's left Riemann sum
//! is offered for comparison.

use serde::{Deserialize, Serialize};

use crate::error::{HybasError, Result};

/// How to integrate Eq 5.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "method")]
pub enum Quadrature {
    /// Composite Gauss-Legendre: `panels` equal panels of `order` nodes on [0, 1].
    GaussLegendre {
        /// Number of equal panels (>= 1).
        panels: usize,
        /// Nodes per panel (1..=64).
        order: usize,
    },
    /// The paper's left Riemann sum with `subintervals` equal steps over the whole beam
    /// `[-Ld/2, Ld/2]` (Appendix A Sec 4 uses 1000).
    LeftRiemann {
        /// Number of subintervals (>= 1).
        subintervals: usize,
    },
}

impl Default for Quadrature {
    fn default() -> Self {
        Quadrature::GaussLegendre {
            panels: 4,
            order: 12,
        }
    }
}

/// Nodes and weights of a rule for `int_0^1 f(t) dt` with `f` even in `t`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

impl Rule {
    /// Build the rule for `q`.
    pub fn new(q: Quadrature) -> Result<Rule> {
        match q {
            Quadrature::GaussLegendre { panels, order } => {
                if panels == 0 || panels > 100_000 {
                    return Err(HybasError::BadSetting {
                        name: "quadrature.panels",
                        message: format!("must be 1..=100000, got {panels}"),
                    });
                }
                if order == 0 || order > 64 {
                    return Err(HybasError::BadSetting {
                        name: "quadrature.order",
                        message: format!("must be 1..=64, got {order}"),
                    });
                }
                let (x, w) = gauss_legendre(order);
                let h = 1.0 / panels as f64;
                let mut nodes = Vec::with_capacity(panels * order);
                let mut weights = Vec::with_capacity(panels * order);
                for p in 0..panels {
                    let mid = (p as f64 + 0.5) * h;
                    for (xi, wi) in x.iter().zip(&w) {
                        nodes.push(mid + 0.5 * h * xi);
                        weights.push(0.5 * h * wi);
                    }
                }
                Ok(Rule { nodes, weights })
            }
            Quadrature::LeftRiemann { subintervals } => {
                if subintervals == 0 || subintervals > 10_000_000 {
                    return Err(HybasError::BadSetting {
                        name: "quadrature.subintervals",
                        message: format!("must be 1..=10000000, got {subintervals}"),
                    });
                }
                // int_0^1 f = (1/2) int_{-1}^{1} f for even f; left points t_i = -1 + i h.
                let h = 2.0 / subintervals as f64;
                let nodes = (0..subintervals).map(|i| -1.0 + i as f64 * h).collect();
                let weights = vec![0.5 * h; subintervals];
                Ok(Rule { nodes, weights })
            }
        }
    }

    /// `sum_i w_i f(t_i)`.
    pub fn integrate(&self, f: impl Fn(f64) -> f64) -> f64 {
        self.nodes
            .iter()
            .zip(&self.weights)
            .map(|(&t, &w)| w * f(t))
            .sum()
    }

    /// Number of integrand evaluations per integral.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True if the rule has no nodes (never, for a rule built by [`Rule::new`]).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

/// `g(u) = sqrt(1 + u^2) - 1`, without cancellation.
pub fn arc_excess_integrand(u: f64) -> f64 {
    let u2 = u * u;
    u2 / (1.0 + (1.0 + u2).sqrt())
}

/// `F(a)`: the arc-length excess per unit dynamic length for shape parameter
/// `a = c Ld^3 / 2`.
pub fn excess_strain(a: f64, rule: &Rule) -> f64 {
    rule.integrate(|t| arc_excess_integrand(a * t * (1.0 - t * t)))
}

/// Gauss-Legendre nodes and weights on [-1, 1] (Newton iteration on P_n).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    let nf = n as f64;
    for i in 0..n.div_ceil(2) {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * z * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 1 { z } else { p1 };
            let pn1 = if n == 1 { 1.0 } else { p0 };
            dp = nf * (z * pn - pn1) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        if n == 1 {
            dp = 1.0;
            z = 0.0;
        }
        x[i] = -z;
        x[n - 1 - i] = z;
        let wi = 2.0 / ((1.0 - z * z) * dp * dp);
        w[i] = wi;
        w[n - 1 - i] = wi;
    }
    (x, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        for n in 1..=20 {
            let (x, w) = gauss_legendre(n);
            assert!((w.iter().sum::<f64>() - 2.0).abs() < 1e-13, "n={n}");
            // degree 2n-1 is exact: int_{-1}^{1} t^(2m) = 2/(2m+1)
            for m in 0..n {
                let q: f64 = x
                    .iter()
                    .zip(&w)
                    .map(|(t, wi)| wi * t.powi(2 * m as i32))
                    .sum();
                assert!((q - 2.0 / (2 * m + 1) as f64).abs() < 1e-13, "n={n} m={m}");
            }
        }
    }

    #[test]
    fn small_slope_limit_is_four_a_squared_over_105() {
        // g(u) ~ u^2/2, int_0^1 t^2 (1-t^2)^2 dt = 8/105, so F(a) ~ 4 a^2 / 105.
        let rule = Rule::new(Quadrature::default()).unwrap();
        let a = 1e-6;
        let f = excess_strain(a, &rule);
        assert!((f / (4.0 * a * a / 105.0) - 1.0).abs() < 1e-10);
    }

    #[test]
    fn riemann_matches_gauss_because_the_integrand_vanishes_at_both_ends() {
        let gl = Rule::new(Quadrature::default()).unwrap();
        let lr = Rule::new(Quadrature::LeftRiemann { subintervals: 1000 }).unwrap();
        for a in [0.01, 0.1, 1.0] {
            let (x, y) = (excess_strain(a, &gl), excess_strain(a, &lr));
            assert!((x / y - 1.0).abs() < 1e-9, "a={a}: {x} vs {y}");
        }
    }

    #[test]
    fn bad_settings() {
        assert!(
            Rule::new(Quadrature::GaussLegendre {
                panels: 0,
                order: 8
            })
            .is_err()
        );
        assert!(
            Rule::new(Quadrature::GaussLegendre {
                panels: 1,
                order: 65
            })
            .is_err()
        );
        assert!(Rule::new(Quadrature::LeftRiemann { subintervals: 0 }).is_err());
    }
}
