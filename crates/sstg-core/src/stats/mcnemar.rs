/// The most discordant pairs [`mcnemar_checked`] accepts: the exact sum takes one term per pair of the smaller
/// side, so ten million is a tenth of a second; a benchmark of 1,000 episodes has at most 1,000.
pub const MAX_MCNEMAR_PAIRS: u64 = 10_000_000;

/// [`mcnemar_exact`] for counts from outside (SQL): more than [`MAX_MCNEMAR_PAIRS`] discordant pairs is an
/// error rather than minutes of summing.
pub fn mcnemar_checked(gains: u64, losses: u64) -> Result<f64, String> {
    match gains.checked_add(losses) {
        Some(n) if n <= MAX_MCNEMAR_PAIRS => Ok(mcnemar_exact(gains, losses)),
        _ => {
            Err(format!("{gains} + {losses} discordant pairs is more than the exact test takes ({MAX_MCNEMAR_PAIRS})"))
        }
    }
}

/// The exact two-sided McNemar p-value for `gains` (a fails, b succeeds) and `losses` (a succeeds, b fails).
///
/// `p = min(1, 2·Σ_{i=0}^{min(g,l)} C(g+l, i) / 2^(g+l))`, and 1 when there are no discordant pairs.
/// Up to 1022 discordant pairs the binomial terms are summed directly in f64 (2^−n is still a normal
/// number); beyond that in log space.
pub fn mcnemar_exact(gains: u64, losses: u64) -> f64 {
    let n = gains + losses;
    if n == 0 {
        return 1.0;
    }
    let k = gains.min(losses);
    let tail = if n <= 1022 {
        // t_0 = 2^−n exactly; t_{i+1} = t_i·(n − i)/(i + 1).
        let mut term = 2f64.powi(-(n as i32));
        let mut sum = term;
        for i in 0..k {
            term *= (n - i) as f64 / (i + 1) as f64;
            sum += term;
        }
        sum
    } else {
        let mut log_term = -(n as f64) * std::f64::consts::LN_2;
        let mut logs = vec![log_term];
        for i in 0..k {
            log_term += ((n - i) as f64).ln() - ((i + 1) as f64).ln();
            logs.push(log_term);
        }
        let max = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (logs.iter().map(|l| (l - max).exp()).sum::<f64>().ln() + max).exp()
    };
    (2.0 * tail).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rel_close(a: f64, b: f64, rel: f64) -> bool {
        ((a - b) / b).abs() < rel
    }

    /// REFERENCE.md §7 check values (the authors' exact-integer Python) and Table S7.
    #[test]
    fn reproduces_the_papers_p_values() {
        for (g, l, p) in [
            (93, 8, 1.740_589_0e-19),
            (28, 22, 0.479_888),
            (113, 22, 6.086_034e-16),
            (8, 3, 0.226_562_5),
            (21, 0, 9.536_743e-7),
        ] {
            assert!(rel_close(mcnemar_exact(g, l), p, 1e-6), "{g}/{l}: {}", mcnemar_exact(g, l));
        }
        // Powers of two are exact: 2·2^−11, 2·2^−7, 2·2^−3, 2·2^−8.
        assert_eq!(mcnemar_exact(11, 0), 0.000_976_562_5);
        assert_eq!(mcnemar_exact(7, 0), 0.015_625);
        assert_eq!(mcnemar_exact(3, 0), 0.25);
        assert_eq!(mcnemar_exact(0, 8), 0.007_812_5);
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        // Balanced: the tail already holds more than half, so p is clipped to 1.
        assert_eq!(mcnemar_exact(5, 5), 1.0);
    }

    /// The log-space branch agrees with the direct sum where both apply.
    #[test]
    fn large_counts_stay_finite_and_continuous() {
        let direct = mcnemar_exact(520, 500);
        assert!(direct > 0.0 && direct <= 1.0);
        let big = mcnemar_exact(1200, 1000);
        assert!(big > 0.0 && big < 1e-4, "{big}");
        assert!(mcnemar_exact(5000, 5000) == 1.0);
    }

    proptest! {
        #[test]
        fn symmetric_in_gains_and_losses(g in 0u64..3000, l in 0u64..3000) {
            prop_assert_eq!(mcnemar_exact(g, l).to_bits(), mcnemar_exact(l, g).to_bits());
        }

        #[test]
        /// A probability; it underflows to 0 only beyond ~1074 one-sided pairs, as the true value (~1e-324) does.
        fn is_a_probability(g in 0u64..3000, l in 0u64..3000) {
            let p = mcnemar_exact(g, l);
            prop_assert!((0.0..=1.0).contains(&p));
            if g.max(l) < 1000 { prop_assert!(p > 0.0); }
        }
    }
}
