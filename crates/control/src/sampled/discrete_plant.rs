//! The plant discretised for the inner loop.

use plant::Ss;
use plant::discretize::{self, Method};

use crate::error::Result;

/// Up to this many 2x2 blocks go to the unrolled inner loop (plants of order <= 8).
pub(super) const MAX_BLOCKS: usize = 4;

/// The plant discretised for the inner loop, without allocation per step: block-diagonal
/// (parallel form) with at most [`MAX_BLOCKS`] 2x2 blocks in fixed arrays (padded with
/// zero blocks, so the loops unroll), or dense when the poles are repeated or the plant
/// is larger. Real poles are paired into diagonal 2x2 blocks.
#[derive(Clone)]
pub(super) struct FastPlant {
    pub(super) n: usize,
    /// Block coefficients: A row-major (4), B (2), C (2) per block.
    pub(super) a: [[f64; 4]; MAX_BLOCKS],
    pub(super) b: [[f64; 2]; MAX_BLOCKS],
    pub(super) c: [[f64; 2]; MAX_BLOCKS],
    /// `C_i A_i` per block: the output one step ahead is `sum_i ca_i . x_i + g u`,
    /// which depends on `u` through one multiply-add only (the loop's critical path).
    pub(super) ca: [[f64; 2]; MAX_BLOCKS],
    /// `D + sum_i C_i B_i`.
    pub(super) g: f64,
    /// The block form's output `C x + D u` for the last `u` passed to `advance`.
    pub(super) y: f64,
    /// Dense fallback: A row-major, B, C.
    pub(super) dense: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    pub(super) d: f64,
    /// Number of blocks in use (the rest are zero padding).
    pub(super) blocks: usize,
    /// Block state.
    pub(super) xb: [f64; 2 * MAX_BLOCKS],
    /// Dense state and scratch.
    pub(super) xd: Vec<f64>,
    pub(super) tmp: Vec<f64>,
}

impl FastPlant {
    pub(super) fn dense(ss: &Ss) -> FastPlant {
        let n = ss.order();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = ss.a[(i, j)];
            }
        }
        FastPlant {
            n,
            a: [[0.0; 4]; MAX_BLOCKS],
            b: [[0.0; 2]; MAX_BLOCKS],
            c: [[0.0; 2]; MAX_BLOCKS],
            ca: [[0.0; 2]; MAX_BLOCKS],
            g: 0.0,
            y: 0.0,
            dense: Some((
                a,
                ss.b.iter().copied().collect(),
                ss.c.iter().copied().collect(),
            )),
            d: ss.d,
            blocks: 0,
            xb: [0.0; 2 * MAX_BLOCKS],
            xd: vec![0.0; n],
            tmp: vec![0.0; n],
        }
    }

    /// Discretise `plant` with ZOH at `h`, in parallel form when possible. The last
    /// plant discretised on this thread is remembered (repeated runs of one loop, as a
    /// learning run's iterations, discretise it once); the result is the same.
    pub(super) fn new(plant: &Ss, h: f64) -> Result<FastPlant> {
        thread_local! {
            static LAST: std::cell::RefCell<Option<(Ss, u64, FastPlant)>> =
                const { std::cell::RefCell::new(None) };
        }
        let hit = LAST.with_borrow(|l| match l {
            Some((p, hb, f)) if *hb == h.to_bits() && p == plant => Some(f.clone()),
            _ => None,
        });
        if let Some(f) = hit {
            return Ok(f);
        }
        let f = FastPlant::discretise(plant, h)?;
        LAST.set(Some((plant.clone(), h.to_bits(), f.clone())));
        Ok(f)
    }

    fn discretise(plant: &Ss, h: f64) -> Result<FastPlant> {
        let dense = discretize::c2d(plant, h, Method::Zoh)?;
        let fallback = || FastPlant::dense(&dense);
        let Ok(par) = plant.to_zpk().and_then(|z| Ss::parallel_form(&z)) else {
            return Ok(fallback());
        };
        let Ok(pd) = discretize::c2d(&par, h, Method::Zoh) else {
            return Ok(fallback());
        };
        // The two realisations must agree before the fast one is trusted.
        let nyq = std::f64::consts::PI / h;
        for w in [0.0, 1e-3 * nyq, 0.01 * nyq, 0.1 * nyq, 0.3 * nyq, 0.7 * nyq] {
            let z = plant::zpk::point(pd.timebase, w);
            let (x, y) = (pd.eval(z), dense.eval(z));
            if !((x - y).norm() <= 1e-8 * y.norm().max(1e-300)) {
                return Ok(fallback());
            }
        }
        let n = par.order();
        let mut blocks: Vec<([f64; 4], [f64; 2], [f64; 2])> = Vec::new();
        let mut reals: Vec<(f64, f64, f64)> = Vec::new();
        let mut k = 0;
        while k < n {
            if k + 1 < n && par.a[(k, k + 1)] != 0.0 {
                blocks.push((
                    [
                        pd.a[(k, k)],
                        pd.a[(k, k + 1)],
                        pd.a[(k + 1, k)],
                        pd.a[(k + 1, k + 1)],
                    ],
                    [pd.b[k], pd.b[k + 1]],
                    [pd.c[k], pd.c[k + 1]],
                ));
                k += 2;
            } else {
                reals.push((pd.a[(k, k)], pd.b[k], pd.c[k]));
                k += 1;
            }
        }
        for pair in reals.chunks(2) {
            let (a0, b0, c0) = pair[0];
            let (a1, b1, c1) = pair.get(1).copied().unwrap_or((0.0, 0.0, 0.0));
            blocks.push(([a0, 0.0, 0.0, a1], [b0, b1], [c0, c1]));
        }
        if blocks.len() > MAX_BLOCKS {
            return Ok(fallback());
        }
        let mut fp = FastPlant {
            n: 2 * MAX_BLOCKS,
            a: [[0.0; 4]; MAX_BLOCKS],
            b: [[0.0; 2]; MAX_BLOCKS],
            c: [[0.0; 2]; MAX_BLOCKS],
            ca: [[0.0; 2]; MAX_BLOCKS],
            g: pd.d,
            y: 0.0,
            dense: None,
            d: pd.d,
            blocks: blocks.len(),
            xb: [0.0; 2 * MAX_BLOCKS],
            xd: Vec::new(),
            tmp: Vec::new(),
        };
        for (i, (a, b, c)) in blocks.into_iter().enumerate() {
            fp.a[i] = a;
            fp.b[i] = b;
            fp.c[i] = c;
            fp.ca[i] = [c[0] * a[0] + c[1] * a[2], c[0] * a[1] + c[1] * a[3]];
            fp.g += c[0] * b[0] + c[1] * b[1];
        }
        Ok(fp)
    }

    /// The output `C x + D u`, where `u` is the input last passed to [`Self::advance`]
    /// (0 before the first): in block form it was computed there as
    /// `sum_i (C_i A_i) x_i + (D + sum_i C_i B_i) u` from the state before the step.
    #[inline(always)]
    pub(super) fn output(&self, u: f64) -> f64 {
        if let Some((_, _, c)) = &self.dense {
            return self.d * u + c.iter().zip(&self.xd).map(|(c, x)| c * x).sum::<f64>();
        }
        self.y
    }

    #[inline(always)]
    pub(super) fn advance(&mut self, u: f64) {
        if let Some((a, b, _)) = &self.dense {
            let n = self.n;
            for ((t, row), b) in self.tmp.iter_mut().zip(a.chunks_exact(n)).zip(b) {
                *t = b * u
                    + row
                        .iter()
                        .zip(self.xd.iter())
                        .map(|(a, x)| a * x)
                        .sum::<f64>();
            }
            self.xd.copy_from_slice(&self.tmp[..n]);
            return;
        }
        let x = &mut self.xb;
        let mut q = 0.0;
        for i in 0..MAX_BLOCKS {
            q += self.ca[i][0] * x[2 * i] + self.ca[i][1] * x[2 * i + 1];
        }
        self.y = q + self.g * u;
        for i in 0..MAX_BLOCKS {
            let (x0, x1) = (x[2 * i], x[2 * i + 1]);
            let a = &self.a[i];
            x[2 * i] = a[0] * x0 + a[1] * x1 + self.b[i][0] * u;
            x[2 * i + 1] = a[2] * x0 + a[3] * x1 + self.b[i][1] * u;
        }
    }
}
