//! A small seeded generator (SplitMix64) so that scenes, sensor noise and random draws repeat
//! from a seed, the same on every machine.

/// SplitMix64: fast, good enough for scene sampling and sensor noise, and the same everywhere.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Two independent standard normal samples (Marsaglia's polar method: a point uniform in
    /// the unit disc, no trigonometry; a fifth of the points drawn are rejected). Half the
    /// logarithms and square roots of Box–Muller per sample, and no cosine: the sensor noise
    /// draws one per pixel, 300 000 per frame.
    pub fn normal_pair(&mut self) -> (f64, f64) {
        loop {
            let x = 2.0 * self.uniform() - 1.0;
            let y = 2.0 * self.uniform() - 1.0;
            let s = x * x + y * y;
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * s.ln() / s).sqrt();
                return (x * f, y * f);
            }
        }
    }

    /// An index below `n` (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.uniform() * n as f64) as usize % n.max(1)
    }
}

/// The first output of SplitMix64 seeded with `seed` (seed 0 gives 0xE220A8397B1DCDAF).
pub fn splitmix64(seed: u64) -> u64 {
    Rng::new(seed).next_u64()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_splitmix64_and_repeats_from_a_seed() {
        assert_eq!(Rng::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
        // The second output seeded with 0 is the first output seeded with the golden gamma.
        assert_eq!(splitmix64(0x9E37_79B9_7F4A_7C15), 0x6E78_9E6A_A1B9_65F4);
        let (mut a, mut b) = (Rng::new(7), Rng::new(7));
        for _ in 0..10 {
            assert_eq!(a.normal_pair(), b.normal_pair());
        }
    }

    #[test]
    fn normal_pairs_are_standard_normal_and_uncorrelated() {
        let mut rng = Rng::new(11);
        let n = 200_000;
        let pairs: Vec<(f64, f64)> = (0..n).map(|_| rng.normal_pair()).collect();
        let all = || pairs.iter().flat_map(|&(x, y)| [x, y]);
        let count = 2.0 * n as f64;
        let mean = all().sum::<f64>() / count;
        let variance = all().map(|x| (x - mean).powi(2)).sum::<f64>() / count;
        let within_one = all().filter(|x| x.abs() < 1.0).count() as f64 / count;
        let within_two = all().filter(|x| x.abs() < 2.0).count() as f64 / count;
        let correlation = pairs.iter().map(|&(x, y)| x * y).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((variance - 1.0).abs() < 0.01, "variance {variance}");
        // P(|Z| < 1) = 0.6827, P(|Z| < 2) = 0.9545 for a standard normal
        assert!((within_one - 0.6827).abs() < 0.005, "within one sigma {within_one}");
        assert!((within_two - 0.9545).abs() < 0.003, "within two sigma {within_two}");
        assert!(correlation.abs() < 0.01, "correlation {correlation}");
    }
}
