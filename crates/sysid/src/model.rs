//! Polynomial input-output models of the family `A y = B/F u + C/D e` (Ljung's general
//! structure; thesis Eq 1.2 and Table 1.2), with polynomials in `q^-1`.
//!
//! `B(q) = b1 q^-nk + ... + b_nb q^-(nk+nb-1)`; `A, C, D, F` are monic. ARX has
//! `C = D = F = 1`, ARMAX `D = F = 1`, OE `A = C = D = 1`, BJ `A = 1`.

use serde::{Deserialize, Serialize};

use plant::{Tf, Timebase, Zpk};

use crate::error::Result;
use crate::filt::{conv, filter};

/// The model structures of thesis Table 1.2 that this crate estimates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Structure {
    /// `A y = B u + e`.
    Arx,
    /// `A y = B u + C e`.
    Armax,
    /// `y = B/F u + e`.
    Oe,
    /// `y = B/F u + C/D e`.
    Bj,
}

impl std::fmt::Display for Structure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Structure::Arx => "ARX",
            Structure::Armax => "ARMAX",
            Structure::Oe => "OE",
            Structure::Bj => "BJ",
        })
    }
}

/// Polynomial orders and input delay, as MATLAB writes them (`[na nb nc nd nf nk]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Orders {
    /// Order of A.
    pub na: usize,
    /// Number of B coefficients.
    pub nb: usize,
    /// Order of C.
    pub nc: usize,
    /// Order of D.
    pub nd: usize,
    /// Order of F.
    pub nf: usize,
    /// Input delay in samples.
    pub nk: usize,
}

impl Orders {
    /// Number of free parameters.
    pub fn n_params(&self) -> usize {
        self.na + self.nb + self.nc + self.nd + self.nf
    }
}

/// A polynomial model with its sampling period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolyModel {
    /// Structure the model was estimated in.
    pub structure: Structure,
    /// `[1, a1, .., a_na]`.
    pub a: Vec<f64>,
    /// `[b1, .., b_nb]` (applied from delay `nk` on).
    pub b: Vec<f64>,
    /// `[1, c1, .., c_nc]`.
    pub c: Vec<f64>,
    /// `[1, d1, .., d_nd]`.
    pub d: Vec<f64>,
    /// `[1, f1, .., f_nf]`.
    pub f: Vec<f64>,
    /// Input delay in samples.
    pub nk: usize,
    /// Sampling period in seconds.
    pub ts_s: f64,
}

fn monic(p: &[f64]) -> Vec<f64> {
    let mut v = vec![1.0];
    v.extend_from_slice(p);
    v
}

impl PolyModel {
    /// The thesis's Box-Jenkins model, Eq 3.12 at Ts = 20 us (`plant::thesis`), with its
    /// noise model C/D.
    pub fn thesis_eq_3_12() -> PolyModel {
        use plant::thesis::{BJ_B, BJ_C, BJ_D, BJ_F, TS_S};
        PolyModel::new(Structure::Bj, &[], &BJ_B, &BJ_C, &BJ_D, &BJ_F, 1, TS_S)
    }

    /// Build from the free coefficients (without the leading ones of A, C, D, F).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        structure: Structure,
        a: &[f64],
        b: &[f64],
        c: &[f64],
        d: &[f64],
        f: &[f64],
        nk: usize,
        ts_s: f64,
    ) -> PolyModel {
        PolyModel {
            structure,
            a: monic(a),
            b: b.to_vec(),
            c: monic(c),
            d: monic(d),
            f: monic(f),
            nk,
            ts_s,
        }
    }

    /// A discrete transfer function `G(z)` as the output-error model `y = B/F u + e`
    /// (descending powers of `z` divided by `z^deg(den)`: the leading zeros of `B` in
    /// `q^-1` are the delay `nk`).
    pub fn from_discrete_tf(tf: &Tf) -> Result<PolyModel> {
        let ts = tf
            .timebase
            .ts_s()
            .ok_or(crate::error::SysidError::BadOption {
                name: "model",
                reason: "an output-error model needs a discrete transfer function".into(),
            })?;
        let (m, n) = tf.degrees();
        let d0 = tf.den[0];
        let mut bq = vec![0.0; n.saturating_sub(m)];
        bq.extend(tf.num.iter().map(|v| v / d0));
        let nk = bq.iter().take_while(|v| **v == 0.0).count().min(bq.len());
        let f: Vec<f64> = tf.den[1..].iter().map(|v| v / d0).collect();
        Ok(PolyModel::new(
            Structure::Oe,
            &[],
            &bq[nk..],
            &[],
            &[],
            &f,
            nk,
            ts,
        ))
    }

    /// Orders of this model.
    pub fn orders(&self) -> Orders {
        Orders {
            na: self.a.len() - 1,
            nb: self.b.len(),
            nc: self.c.len() - 1,
            nd: self.d.len() - 1,
            nf: self.f.len() - 1,
            nk: self.nk,
        }
    }

    /// The free parameters in MATLAB's order `[a, b, c, d, f]`.
    pub fn params(&self) -> Vec<f64> {
        let mut p = Vec::new();
        p.extend_from_slice(&self.a[1..]);
        p.extend_from_slice(&self.b);
        p.extend_from_slice(&self.c[1..]);
        p.extend_from_slice(&self.d[1..]);
        p.extend_from_slice(&self.f[1..]);
        p
    }

    /// Replace the free parameters (same layout as [`PolyModel::params`]).
    pub fn with_params(&self, theta: &[f64]) -> PolyModel {
        let o = self.orders();
        let mut i = 0;
        let mut take = |n: usize| {
            let s = theta[i..i + n].to_vec();
            i += n;
            s
        };
        let a = take(o.na);
        let b = take(o.nb);
        let c = take(o.nc);
        let d = take(o.nd);
        let f = take(o.nf);
        PolyModel::new(self.structure, &a, &b, &c, &d, &f, self.nk, self.ts_s)
    }

    /// Names of the parameters (`a1`, `b1`, ..) in the layout of [`PolyModel::params`].
    pub fn param_names(&self) -> Vec<String> {
        let o = self.orders();
        let mut n = Vec::new();
        for (l, k) in [
            ("a", o.na),
            ("b", o.nb),
            ("c", o.nc),
            ("d", o.nd),
            ("f", o.nf),
        ] {
            for i in 1..=k {
                n.push(format!("{l}{i}"));
            }
        }
        n
    }

    /// `B(q)` as a full polynomial in `q^-1`, with the `nk` leading zeros.
    pub fn b_q(&self) -> Vec<f64> {
        let mut v = vec![0.0; self.nk];
        v.extend_from_slice(&self.b);
        if v.is_empty() {
            v.push(0.0);
        }
        v
    }

    /// The same model in Box-Jenkins form `y = B/F' u + C/D' e` with `F' = A F` and
    /// `D' = A D`: identical `G`, `H`, simulations and predictors (an ARX model
    /// `A y = B u + e` becomes `F' = D' = A`, `C = 1`).
    pub fn as_bj(&self) -> PolyModel {
        PolyModel {
            structure: Structure::Bj,
            a: vec![1.0],
            b: self.b.clone(),
            c: self.c.clone(),
            d: conv(&self.a, &self.d),
            f: conv(&self.a, &self.f),
            nk: self.nk,
            ts_s: self.ts_s,
        }
    }

    /// Denominator of the input-output part, `A F`.
    pub fn af(&self) -> Vec<f64> {
        conv(&self.a, &self.f)
    }

    /// Input-output transfer function `G = B / (A F)` in `z`.
    pub fn g_tf(&self) -> Result<Tf> {
        Ok(Tf::from_q_inverse(&self.b_q(), &self.af(), self.ts_s)?)
    }

    /// Noise transfer function `H = C / (A D)` in `z`.
    pub fn h_tf(&self) -> Result<Tf> {
        Ok(Tf::from_q_inverse(
            &self.c,
            &conv(&self.a, &self.d),
            self.ts_s,
        )?)
    }

    /// `G` in zero-pole-gain form.
    pub fn g_zpk(&self) -> Result<Zpk> {
        Ok(self.g_tf()?.to_zpk()?)
    }

    /// Continuous-time equivalent of `G` by matched pole-zero (thesis Eq 3.14); an
    /// error when `G` has a delay beyond one sample (see [`Self::g_continuous_delay`]).
    pub fn g_continuous(&self) -> Result<Zpk> {
        Ok(plant::discretize::d2c_matched(&self.g_zpk()?)?)
    }

    /// [`Self::g_continuous`] of `G` without its pure delay, and that delay in samples
    /// (the poles of `G` at `z = 0`: `nk - 1` for `nb <= nf + 1`).
    pub fn g_continuous_delay(&self) -> Result<(Zpk, usize)> {
        Ok(plant::discretize::d2c_matched_delay(&self.g_zpk()?)?)
    }

    /// Timebase of the model.
    pub fn timebase(&self) -> Timebase {
        Timebase::Discrete { ts_s: self.ts_s }
    }

    /// Simulated output `B/(A F) u` from rest.
    pub fn simulate(&self, u: &[f64]) -> Vec<f64> {
        filter(&self.b_q(), &self.af(), u)
    }

    /// One-step prediction errors `e = D/C (A y - B/F u)` from zero initial conditions.
    pub fn residuals(&self, u: &[f64], y: &[f64]) -> Vec<f64> {
        let w = filter(&self.b_q(), &self.f, u);
        let ay = filter(&self.a, &[1.0], y);
        let v: Vec<f64> = ay.iter().zip(&w).map(|(a, b)| a - b).collect();
        filter(&self.d, &self.c, &v)
    }

    /// Simulated output of the full model driven by `u` and the noise `e`.
    pub fn simulate_with_noise(&self, u: &[f64], e: &[f64]) -> Vec<f64> {
        let g = self.simulate(u);
        let h = filter(&self.c, &conv(&self.a, &self.d), e);
        g.iter().zip(&h).map(|(a, b)| a + b).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residuals_of_true_model_are_the_noise() {
        let m = PolyModel::new(
            Structure::Bj,
            &[],
            &[0.5, 0.2],
            &[0.3],
            &[-0.6],
            &[-0.7],
            1,
            1.0,
        );
        let u: Vec<f64> = (0..200).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        let e: Vec<f64> = (0..200)
            .map(|i| ((i * 53) % 7) as f64 * 0.1 - 0.3)
            .collect();
        let y = m.simulate_with_noise(&u, &e);
        let r = m.residuals(&u, &y);
        for (a, b) in r.iter().zip(&e) {
            assert!((a - b).abs() < 1e-10);
        }
        assert_eq!(m.with_params(&m.params()), m);
    }

    #[test]
    fn box_jenkins_form_of_an_armax_model_predicts_the_same() {
        let m = PolyModel::new(
            Structure::Armax,
            &[-1.1, 0.3],
            &[0.5, 0.2],
            &[0.4],
            &[],
            &[],
            2,
            1.0,
        );
        let bj = m.as_bj();
        assert_eq!(bj.structure, Structure::Bj);
        let u: Vec<f64> = (0..300).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        let e: Vec<f64> = (0..300)
            .map(|i| ((i * 53) % 7) as f64 * 0.1 - 0.3)
            .collect();
        let y = m.simulate_with_noise(&u, &e);
        for (a, b) in bj.simulate_with_noise(&u, &e).iter().zip(&y) {
            assert!((a - b).abs() < 1e-10, "{a} vs {b}");
        }
        for (a, b) in bj.residuals(&u, &y).iter().zip(&e) {
            assert!((a - b).abs() < 1e-10, "{a} vs {b}");
        }
    }
}
