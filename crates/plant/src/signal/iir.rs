//! `y = (B / A) x` by direct form II transposed, over a whole signal or one sample at
//! a time.

/// `y = (b / a) x` with zero initial conditions; `a[0]` must be nonzero.
#[inline]
pub fn filter(b: &[f64], a: &[f64], x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    filter_into(b, a, x, &mut y);
    y
}

/// [`filter`] writing into `y` (same length as `x`).
///
/// A numerator with `k >= 2` leading zeros (an input delay of `k` samples) is run as
/// the delay `q^-(k-1)` followed by the filter with one leading zero, so that the
/// recursion's length does not grow with the delay (the arithmetic is the same as for
/// `k = 1`).
#[inline]
pub fn filter_into(b: &[f64], a: &[f64], x: &[f64], y: &mut [f64]) {
    assert_eq!(x.len(), y.len(), "filter_into: output length");
    let lead = b.iter().take_while(|v| **v == 0.0).count();
    if lead >= 2 && lead < b.len() {
        let n = x.len();
        let shift = lead - 1;
        if shift >= n {
            y.fill(0.0);
            return;
        }
        y[..shift].fill(0.0);
        filter_into(&b[shift..], a, &x[..n - shift], &mut y[shift..]);
        return;
    }
    let (bn, an) = normalized(b, a);
    let n = bn.len();
    // Small fixed orders dominate (1..=8): a state array on the stack when it fits.
    match n {
        1 => {
            for (yo, &xi) in y.iter_mut().zip(x) {
                *yo = bn[0] * xi;
            }
        }
        2 => run::<1>(&bn, &an, x, y),
        3 => run::<2>(&bn, &an, x, y),
        4 => run::<3>(&bn, &an, x, y),
        5 => run::<4>(&bn, &an, x, y),
        6 => run::<5>(&bn, &an, x, y),
        7 => run::<6>(&bn, &an, x, y),
        8 => run::<7>(&bn, &an, x, y),
        9 => run::<8>(&bn, &an, x, y),
        _ => run_dyn(&bn, &an, x, y),
    }
}

fn run<const M: usize>(b: &[f64], a: &[f64], x: &[f64], y: &mut [f64]) {
    let mut z = [0.0f64; M];
    let mut bb = [0.0f64; M];
    let mut aa = [0.0f64; M];
    bb.copy_from_slice(&b[1..=M]);
    aa.copy_from_slice(&a[1..=M]);
    let b0 = b[0];
    for (yo, &xi) in y.iter_mut().zip(x) {
        let yi = b0 * xi + z[0];
        for k in 0..M - 1 {
            z[k] = bb[k] * xi - aa[k] * yi + z[k + 1];
        }
        z[M - 1] = bb[M - 1] * xi - aa[M - 1] * yi;
        *yo = yi;
    }
}

/// `b` and `a` divided by `a[0]` and padded with zeros to a common length.
pub fn normalized(b: &[f64], a: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = b.len().max(a.len());
    let pad = |p: &[f64]| {
        let mut v: Vec<f64> = p.iter().map(|c| c / a[0]).collect();
        v.resize(n, 0.0);
        v
    };
    (pad(b), pad(a))
}

/// The same filter `b / a` applied to two signals at once (two independent recursions
/// interleaved, so the loop is not bound by the latency of one).
#[inline]
pub fn filter2(b: &[f64], a: &[f64], x1: &[f64], x2: &[f64]) -> (Vec<f64>, Vec<f64>) {
    assert_eq!(x1.len(), x2.len(), "filter2: lengths");
    let (bn, an) = normalized(b, a);
    let n = bn.len();
    let mut y1 = vec![0.0; x1.len()];
    let mut y2 = vec![0.0; x2.len()];
    match n {
        1 => {
            for i in 0..x1.len() {
                y1[i] = bn[0] * x1[i];
                y2[i] = bn[0] * x2[i];
            }
        }
        2 => run2::<1>(&bn, &an, x1, x2, &mut y1, &mut y2),
        3 => run2::<2>(&bn, &an, x1, x2, &mut y1, &mut y2),
        4 => run2::<3>(&bn, &an, x1, x2, &mut y1, &mut y2),
        5 => run2::<4>(&bn, &an, x1, x2, &mut y1, &mut y2),
        6 => run2::<5>(&bn, &an, x1, x2, &mut y1, &mut y2),
        7 => run2::<6>(&bn, &an, x1, x2, &mut y1, &mut y2),
        8 => run2::<7>(&bn, &an, x1, x2, &mut y1, &mut y2),
        9 => run2::<8>(&bn, &an, x1, x2, &mut y1, &mut y2),
        _ => {
            run_dyn(&bn, &an, x1, &mut y1);
            run_dyn(&bn, &an, x2, &mut y2);
        }
    }
    (y1, y2)
}

fn run2<const M: usize>(
    b: &[f64],
    a: &[f64],
    x1: &[f64],
    x2: &[f64],
    y1: &mut [f64],
    y2: &mut [f64],
) {
    let mut z1 = [0.0f64; M];
    let mut z2 = [0.0f64; M];
    let mut bb = [0.0f64; M];
    let mut aa = [0.0f64; M];
    bb.copy_from_slice(&b[1..=M]);
    aa.copy_from_slice(&a[1..=M]);
    let b0 = b[0];
    for (((o1, o2), &u1), &u2) in y1.iter_mut().zip(y2.iter_mut()).zip(x1).zip(x2) {
        let v1 = b0 * u1 + z1[0];
        let v2 = b0 * u2 + z2[0];
        for k in 0..M - 1 {
            z1[k] = bb[k] * u1 - aa[k] * v1 + z1[k + 1];
            z2[k] = bb[k] * u2 - aa[k] * v2 + z2[k + 1];
        }
        z1[M - 1] = bb[M - 1] * u1 - aa[M - 1] * v1;
        z2[M - 1] = bb[M - 1] * u2 - aa[M - 1] * v2;
        *o1 = v1;
        *o2 = v2;
    }
}

fn run_dyn(b: &[f64], a: &[f64], x: &[f64], y: &mut [f64]) {
    let m = b.len() - 1;
    let mut z = vec![0.0; m];
    for (yo, &xi) in y.iter_mut().zip(x) {
        let yi = b[0] * xi + z[0];
        for k in 0..m - 1 {
            z[k] = b[k + 1] * xi - a[k + 1] * yi + z[k + 1];
        }
        z[m - 1] = b[m] * xi - a[m] * yi;
        *yo = yi;
    }
}

/// The filter of [`filter`] one sample at a time: the same recursion and the same
/// arithmetic, with its state kept between calls, for loops whose input is made as
/// they run (the sampled loop's sensor noise).
#[derive(Debug, Clone)]
pub struct Iir {
    b: Vec<f64>,
    a: Vec<f64>,
    z: Vec<f64>,
}

impl Iir {
    /// The filter `b / a` at rest. `a` must be non-empty with `a[0]` nonzero (callers
    /// check this on input: the plant file refuses an empty or non-monic C/D).
    pub fn new(b: &[f64], a: &[f64]) -> Iir {
        let (b, a) = normalized(b, a);
        let z = vec![0.0; b.len() - 1];
        Iir { b, a, z }
    }

    /// Filter one sample.
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        let (b, a, z) = (&self.b, &self.a, &mut self.z);
        let m = z.len();
        if m == 0 {
            return b[0] * x;
        }
        let y = b[0] * x + z[0];
        for k in 0..m - 1 {
            z[k] = b[k + 1] * x - a[k + 1] * y + z[k + 1];
        }
        z[m - 1] = b[m] * x - a[m] * y;
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_matches_recursion() {
        // y(t) = 0.5 x(t) + 0.2 x(t-1) + 0.9 y(t-1) - 0.3 y(t-2)
        let x: Vec<f64> = (0..50).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let y = filter(&[0.5, 0.2], &[1.0, -0.9, 0.3], &x);
        let mut r = vec![0.0; x.len()];
        for t in 0..x.len() {
            let mut v = 0.5 * x[t];
            if t >= 1 {
                v += 0.2 * x[t - 1] + 0.9 * r[t - 1];
            }
            if t >= 2 {
                v -= 0.3 * r[t - 2];
            }
            r[t] = v;
        }
        for (a, b) in y.iter().zip(&r) {
            assert!((a - b).abs() < 1e-12);
        }
        // Long (dynamic) path agrees with the fixed-size path.
        let b: Vec<f64> = (0..12).map(|k| 0.1 / (k + 1) as f64).collect();
        let mut a = vec![0.0; 12];
        a[0] = 1.0;
        a[1] = -0.5;
        let y1 = filter(&b, &a, &x);
        let y2 = filter(&b, &a[..2], &x);
        for (p, q) in y1.iter().zip(&y2) {
            assert!((p - q).abs() < 1e-12);
        }
    }

    #[test]
    fn a_long_input_delay_is_a_shift() {
        // B = q^-k (0.5 + 0.2 q^-1): the output is the k = 1 output delayed k-1 more
        // samples, bit for bit (the delay is not run through the recursion).
        let x: Vec<f64> = (0..400).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let a = [1.0, -0.9, 0.3];
        let one = filter(&[0.0, 0.5, 0.2], &a, &x);
        for k in [2usize, 3, 37, 399, 450] {
            let mut b = vec![0.0; k];
            b.extend([0.5, 0.2]);
            let y = filter(&b, &a, &x);
            for t in 0..x.len() {
                let want = if t + 1 >= k { one[t + 1 - k] } else { 0.0 };
                assert_eq!(y[t], want, "k {k}, t {t}");
            }
        }
    }

    #[test]
    fn one_sample_at_a_time_is_the_whole_filter() {
        // Bit for bit, at the fixed orders, the dynamic one, a pure gain and a[0] != 1.
        let x: Vec<f64> = (0..300).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let long: Vec<f64> = (0..12).map(|k| 0.1 / (k + 1) as f64).collect();
        let cases: [(&[f64], &[f64]); 5] = [
            (&[0.5, 0.2], &[1.0, -0.9, 0.3]),
            (&[1.0, -0.3], &[1.0, -0.95]),
            (&long, &[1.0, -0.5]),
            (&[2.0], &[1.0]),
            (&[0.4, 0.1, 0.0, 0.2], &[2.0, -1.0]),
        ];
        for (b, a) in cases {
            let whole = filter(b, a, &x);
            let mut iir = Iir::new(b, a);
            let one: Vec<f64> = x.iter().map(|&v| iir.step(v)).collect();
            assert_eq!(whole, one, "b {b:?}, a {a:?}");
        }
    }

    #[test]
    fn two_at_once_are_two_single_filters() {
        let x1: Vec<f64> = (0..500).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let x2: Vec<f64> = (0..500)
            .map(|i| ((i * 104_729) % 17) as f64 - 8.0)
            .collect();
        let long: Vec<f64> = (0..11).map(|k| 0.2 / (k + 2) as f64).collect();
        for (b, a) in [
            (&[0.5, 0.2][..], &[1.0, -0.9, 0.3][..]),
            (&long, &[1.0, -0.4]),
        ] {
            let (y1, y2) = filter2(b, a, &x1, &x2);
            assert_eq!(y1, filter(b, a, &x1));
            assert_eq!(y2, filter(b, a, &x2));
        }
    }
}
