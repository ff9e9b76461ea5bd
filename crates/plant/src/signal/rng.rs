//! The seeded generator: SplitMix64 (Steele, Lea and Flood 2014; Vigna's
//! `splitmix64.c`) with Box-Muller standard normals.
//!
//! Hand-written rather than taken from `rand_xoshiro` + `rand_distr`: it is ten lines,
//! and its stream (SplitMix64 bits, 53-bit uniforms, Box-Muller pairs in the order cos,
//! sin) is the one the shipped records and fixtures were generated from, which
//! `rand_distr`'s ziggurat normals would not reproduce.

use std::f64::consts::PI;

/// SplitMix64's increment, the golden ratio's fraction in 64 bits.
const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// A small, fast, seeded generator (SplitMix64) for reproducible noise.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
    /// The second normal of the last Box-Muller pair, not yet handed out.
    spare: Option<f64>,
}

impl Rng {
    /// A generator from a seed (the SplitMix64 state starts at `seed ^ GAMMA`).
    pub fn new(seed: u64) -> Rng {
        Rng {
            state: seed ^ GAMMA,
            spare: None,
        }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1): the top 53 bits of [`Rng::next_u64`].
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A pair of independent standard normals by Box-Muller, from two uniforms.
    /// Draws a fresh pair: a spare left by [`Rng::normal`] is dropped.
    pub fn normal_pair(&mut self) -> (f64, f64) {
        self.spare = None;
        let u1 = 1.0 - self.uniform(); // (0, 1]: the logarithm is finite
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        (r * (2.0 * PI * u2).cos(), r * (2.0 * PI * u2).sin())
    }

    /// One standard normal: the first of a [`Rng::normal_pair`], then its second. A
    /// sequence of `normal()` calls is the sequence of [`white_noise`] of unit sd.
    pub fn normal(&mut self) -> f64 {
        if let Some(v) = self.spare.take() {
            return v;
        }
        let (a, b) = self.normal_pair();
        self.spare = Some(b);
        a
    }
}

/// `n` samples of Gaussian white noise with standard deviation `sd`, seeded.
pub fn white_noise(n: usize, sd: f64, seed: u64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        let (a, b) = rng.normal_pair();
        out.push(a * sd);
        out.push(b * sd);
    }
    out.truncate(n);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bits_are_vignas_splitmix64() {
        // Golden values: splitmix64.c (Vigna, public domain) from the state x = 0; our
        // state starts at seed ^ GAMMA, so seed GAMMA is that state.
        let mut r = Rng::new(GAMMA);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(r.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn the_shipped_records_stream_is_kept() {
        // Golden values: the first samples of `sysid::signals::white_noise(n, 1, seed)`
        // before the generator moved here, the stream that made data/records/ident.mcap
        // (seed 1) and tests/fixtures/ident_4k.csv (seed 7); bit patterns of the f64s.
        let bits = |seed| {
            white_noise(3, 1.0, seed)
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            bits(1),
            [
                0x3FDA_EDBD_3027_63EE,
                0x4001_56BC_E20C_29E7,
                0xBFD2_96A9_696C_8DBA
            ]
        );
        assert_eq!(
            bits(7),
            [
                0x4002_2413_5D1A_F989,
                0xBFB0_5EF0_8B54_6B68,
                0x3FE4_5C29_4A15_70B7
            ]
        );
    }

    #[test]
    fn normals_one_at_a_time_are_the_white_noise() {
        for seed in [0u64, 1, 7, u64::MAX] {
            let w = white_noise(1001, 1.0, seed);
            let mut r = Rng::new(seed);
            let one: Vec<f64> = (0..1001).map(|_| r.normal()).collect();
            assert_eq!(w, one, "seed {seed}");
        }
        // sd scales the same draws.
        let (a, b) = (white_noise(10, 0.25, 3), white_noise(10, 1.0, 3));
        assert!(a.iter().zip(&b).all(|(x, y)| *x == 0.25 * y));
    }

    #[test]
    fn moments_and_reproducibility() {
        let n = 200_000;
        let xs = white_noise(n, 1.0, 7);
        assert_eq!(xs, white_noise(n, 1.0, 7));
        assert_ne!(xs[0], white_noise(1, 1.0, 8)[0]);
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.01, "{var}");
        let mut r = Rng::new(9);
        let u: Vec<f64> = (0..n).map(|_| r.uniform()).collect();
        assert!(u.iter().all(|v| (0.0..1.0).contains(v)));
        let um = u.iter().sum::<f64>() / n as f64;
        assert!((um - 0.5).abs() < 0.005, "{um}");
    }
}
