//! The statistics of the results page: Wilson score intervals for success rates and McNemar's
//! exact test for two methods tried on the same scenes.

/// The 0.975 quantile of the standard normal: a two-sided 95 % interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The 95 % Wilson score interval of `successes` out of `trials`, as fractions `(low, high)`.
/// `(0, 1)` for no trials. Unlike the normal approximation it stays inside [0, 1] and is
/// honest at 0 % and 100 % with few trials.
pub fn wilson(successes: u64, trials: u64) -> (f64, f64) {
    if trials == 0 {
        return (0.0, 1.0);
    }
    let n = trials as f64;
    let p = successes as f64 / n;
    let z2 = Z95 * Z95;
    let denominator = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denominator;
    let half = Z95 / denominator * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // At 0 and n the bound is exactly 0 or 1; rounding would leave it a hair inside.
    let low = if successes == 0 { 0.0 } else { (centre - half).max(0.0) };
    let high = if successes >= trials { 1.0 } else { (centre + half).min(1.0) };
    (low, high)
}

/// McNemar's exact test (two-sided) on paired outcomes: `only_first` scenes where the first
/// method succeeded and the second failed, `only_second` the other way round. The p-value of
/// the discordant pairs splitting as unevenly as this under "either method equally likely".
pub fn mcnemar_exact(only_first: u64, only_second: u64) -> f64 {
    let n = only_first + only_second;
    if n == 0 {
        return 1.0;
    }
    let k = only_first.min(only_second);
    // Binomial(n, 1/2) probabilities, built up term by term in log space (n is at most a few
    // hundred scenes, but 0.5^n underflows long before the terms matter).
    let ln_half_n = -(n as f64) * std::f64::consts::LN_2;
    let mut ln_choose = 0.0f64; // ln C(n, 0)
    let mut tail = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_choose += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_choose + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_published_values() {
        // 46 of 50 (the paper's 92 %): 0.8116 to 0.9685 (Wilson, 95 %).
        let (lo, hi) = wilson(46, 50);
        assert!((lo - 0.8116).abs() < 5e-4 && (hi - 0.9685).abs() < 5e-4, "{lo} {hi}");
        // None of 10: the upper bound is 0.2775, not 0.
        let (lo, hi) = wilson(0, 10);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 5e-4, "{lo} {hi}");
        let (lo, hi) = wilson(10, 10);
        assert!((lo - 0.7225).abs() < 5e-4 && hi == 1.0, "{lo} {hi}");
        assert_eq!(wilson(0, 0), (0.0, 1.0));
    }

    #[test]
    fn mcnemar_exact_matches_the_binomial_tail() {
        // 1 against 9 discordant pairs: 2 * (1 + 10) / 1024.
        assert!((mcnemar_exact(9, 1) - 22.0 / 1024.0).abs() < 1e-12);
        assert!((mcnemar_exact(1, 9) - 22.0 / 1024.0).abs() < 1e-12);
        assert_eq!(mcnemar_exact(5, 5), 1.0);
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        // 0 against 6: 2 / 64.
        assert!((mcnemar_exact(6, 0) - 2.0 / 64.0).abs() < 1e-12);
        // Many pairs do not underflow: 30 against 70.
        let p = mcnemar_exact(30, 70);
        assert!(p > 0.0 && p < 1e-4, "{p}");
    }
}
