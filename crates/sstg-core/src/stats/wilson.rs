use super::Interval;
use crate::error::{Error, Result};

/// The normal quantile the paper uses for 95 % intervals.
pub const WILSON_Z: f64 = 1.96;

/// The Wilson score interval for `successes` out of `trials`, z = 1.96, clipped to [0, 1].
///
/// `p = s/n; d = 1 + z²/n; c = (p + z²/(2n))/d; h = z·sqrt(p(1−p)/n + z²/(4n²))/d` → `[max(0, c−h), min(1, c+h)]`.
/// The authors return [0, 0] for n = 0; here it is an error, since no interval exists.
pub fn wilson(successes: u64, trials: u64) -> Result<Interval> {
    if trials == 0 {
        return Err(Error::Empty { what: "Wilson interval", unit: "trial" });
    }
    if successes > trials {
        return Err(Error::SuccessesExceedTrials { successes, trials });
    }
    let (s, n, z) = (successes as f64, trials as f64, WILSON_Z);
    let p = s / n;
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    Ok(Interval { lo: (c - h).max(0.0), hi: (c + h).min(1.0) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// REFERENCE.md §7 check values (the authors' Python, printed to 6 digits), and Table S5's [0.908, 0.941].
    #[test]
    fn reproduces_the_papers_intervals() {
        for (s, n, lo, hi) in [
            (926, 1000, 0.908_094, 0.940_645),
            (920, 1000, 0.901_533, 0.935_252),
            (835, 1000, 0.810_720, 0.856_716),
            (994, 1000, 0.986_972, 0.997_247),
            (29, 30, 0.833_292, 0.994_092),
            (30, 30, 0.886_483, 1.0),
        ] {
            let ci = wilson(s, n).unwrap();
            assert!((ci.lo - lo).abs() < 5e-7 && (ci.hi - hi).abs() < 5e-7, "{s}/{n}: {ci:?}");
        }
    }

    /// Hand-derived: 0/1 gives c = (0 + 1.9208)/4.8416 = 0.396728 and h = 1.96·sqrt(0.9604)/4.8416 = 1.9208/4.8416 = 0.396728,
    /// so the interval is [0, 0.793457].
    #[test]
    fn zero_successes_in_one_trial() {
        let ci = wilson(0, 1).unwrap();
        assert_eq!(ci.lo, 0.0);
        assert!((ci.hi - 0.793_457).abs() < 1e-6);
    }

    #[test]
    fn no_trials_or_too_many_successes_are_errors() {
        assert!(matches!(wilson(0, 0), Err(Error::Empty { .. })));
        assert!(matches!(wilson(5, 4), Err(Error::SuccessesExceedTrials { .. })));
    }

    proptest! {
        /// The interval contains the observed rate and stays within [0, 1].
        #[test]
        fn contains_the_observed_rate(n in 1u64..100_000, frac in 0.0f64..=1.0) {
            let s = ((n as f64) * frac).floor() as u64;
            let ci = wilson(s, n).unwrap();
            prop_assert!(ci.contains(s as f64 / n as f64));
            prop_assert!(0.0 <= ci.lo && ci.hi <= 1.0);
        }
    }
}
