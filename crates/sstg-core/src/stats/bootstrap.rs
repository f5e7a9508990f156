use super::Interval;
use super::numpy::{Pcg64, mean, quantile_sorted};
use crate::error::{Error, Result, finite};

/// The two-sided level of the paper's bootstrap intervals: the 2.5 % and 97.5 % quantiles.
pub const BOOTSTRAP_LEVEL: f64 = 0.95;

/// The most resamples an interval may draw: 100 times the paper's 10,000. More gains no precision a table
/// can show, and a damaged or hostile `n_boot` must not allocate or loop without bound.
pub const MAX_BOOTSTRAP_RESAMPLES: usize = 1_000_000;

/// The most single draws (`n_boot` × values) one interval may make: about a minute on one core.
pub const MAX_BOOTSTRAP_DRAWS: u64 = 5_000_000_000;

/// The authors' `bootstrap_ci(values, seed, n_boot)`: the percentile interval of the mean.
///
/// `rng = default_rng(seed); means = mean(rng.choice(values, (n_boot, len)), axis=1);
/// quantile(means, [0.025, 0.975])`, reproduced bit for bit, so the order of `values` matters exactly as
/// it does in the Python. The paper's defaults are n_boot = 10,000 with seeds 0, k, 20260720(+k) by table.
pub fn bootstrap_mean_ci(values: &[f64], seed: u64, n_boot: usize) -> Result<Interval> {
    if values.is_empty() {
        return Err(Error::Empty { what: "bootstrap interval", unit: "value" });
    }
    if n_boot == 0 {
        return Err(Error::Empty { what: "bootstrap interval", unit: "resample" });
    }
    if n_boot > MAX_BOOTSTRAP_RESAMPLES {
        return Err(Error::OutOfRange {
            what: "bootstrap resamples (n_boot)",
            value: n_boot as f64,
            expected: "[1, 1000000] (the paper uses 10,000)",
        });
    }
    for &v in values {
        finite("bootstrap value", v)?;
    }
    let n = values.len();
    if (n as u64).saturating_mul(n_boot as u64) > MAX_BOOTSTRAP_DRAWS {
        return Err(Error::OutOfRange {
            what: "bootstrap draws (n_boot × values)",
            value: n as f64 * n_boot as f64,
            expected: "[0, 5e9] (use fewer resamples, or fewer rows per group)",
        });
    }
    if n as u64 > 1 << 32 {
        return Err(Error::OutOfRange {
            what: "bootstrap sample size",
            value: n as f64,
            expected: "at most 2^32 values",
        });
    }
    let mut rng = Pcg64::from_seed(u128::from(seed));
    let mut row = vec![0.0; n];
    let mut means: Vec<f64> = (0..n_boot)
        .map(|_| {
            rng.resample(values, &mut row);
            mean(&row)
        })
        .collect();
    means.sort_unstable_by(f64::total_cmp);
    let tail = (1.0 - BOOTSTRAP_LEVEL) / 2.0;
    Ok(Interval { lo: quantile_sorted(&means, tail), hi: quantile_sorted(&means, 1.0 - tail) })
}

/// The paired bootstrap interval of the mean difference `b − a` (`tools/compare_variants.py`).
///
/// Rows are resampled as pairs with `default_rng(seed).integers(0, n, (n_boot, n))`, which draws the same
/// indices as `choice`, so this is [`bootstrap_mean_ci`] of the differences. The authors use seed 20260719.
pub fn paired_bootstrap_delta_ci(a: &[f64], b: &[f64], seed: u64, n_boot: usize) -> Result<Interval> {
    if a.len() != b.len() {
        return Err(Error::LengthMismatch { what: "paired bootstrap", left: a.len(), right: b.len() });
    }
    let delta: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
    bootstrap_mean_ci(&delta, seed, n_boot)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// REFERENCE.md §7 goldens (NumPy 2.4.6), exact to the last bit.
    #[test]
    fn reproduces_the_authors_goldens() {
        let ci = bootstrap_mean_ci(&[0.0, 1.0, 1.0], 7, 1000).unwrap();
        assert_eq!((ci.lo, ci.hi), (0.0, 1.0));
        let ci = bootstrap_mean_ci(&[0.1, 0.5, 0.9, 0.0, 1.0], 0, 10_000).unwrap();
        assert_eq!((ci.lo, ci.hi), (0.139_999_999_999_999_99, 0.86));
        let ci = bootstrap_mean_ci(&[0.1, -0.2, 0.3, 0.0], 20_260_719, 10_000).unwrap();
        assert_eq!((ci.lo, ci.hi), (-0.125, 0.224_999_999_999_999_98));
    }

    /// 1,000 values from `default_rng(5).random(1000)` (n > 128 exercises pairwise summation); NumPy printed
    /// [0.47265093342491904, 0.5087734112013976] for seed 0, and for the first 37 values with seed 42 and
    /// 500 resamples [0.38967364990081305, 0.6007872431105697].
    #[test]
    fn matches_numpy_on_a_thousand_values() {
        let mut rng = Pcg64::from_seed(5);
        let x: Vec<f64> = (0..1000).map(|_| rng.next_f64()).collect();
        let ci = bootstrap_mean_ci(&x, 0, 10_000).unwrap();
        assert_eq!((ci.lo, ci.hi), (0.472_650_933_424_919_04, 0.508_773_411_201_397_6));
        let ci = bootstrap_mean_ci(&x[..37], 42, 500).unwrap();
        assert_eq!((ci.lo, ci.hi), (0.389_673_649_900_813_05, 0.600_787_243_110_569_7));
    }

    /// The authors' determinism test: two calls give the same interval.
    #[test]
    fn resample_counts_are_bounded_before_any_work() {
        let e = bootstrap_mean_ci(&[1.0, 0.0], 0, 2_000_000_000).unwrap_err().to_string();
        assert!(e.contains("n_boot") && e.contains("1000000"), "{e}");
        let many = vec![1.0; 10_000];
        let e = bootstrap_mean_ci(&many, 0, MAX_BOOTSTRAP_RESAMPLES).unwrap_err().to_string();
        assert!(e.contains("draws"), "{e}");
        assert!(bootstrap_mean_ci(&[1.0, 0.0], 0, 10_000).is_ok());
    }

    #[test]
    fn deterministic_for_a_seed() {
        let a = bootstrap_mean_ci(&[0.0, 1.0, 1.0], 7, 1000).unwrap();
        assert_eq!(a, bootstrap_mean_ci(&[0.0, 1.0, 1.0], 7, 1000).unwrap());
    }

    #[test]
    fn paired_is_the_bootstrap_of_differences() {
        let a = [0.0, 0.5, 0.2, 0.9];
        let b = [0.1, 0.3, 0.5, 0.9];
        let paired = paired_bootstrap_delta_ci(&a, &b, 20_260_719, 2000).unwrap();
        let delta: Vec<f64> = a.iter().zip(&b).map(|(x, y)| y - x).collect();
        assert_eq!(paired, bootstrap_mean_ci(&delta, 20_260_719, 2000).unwrap());
        assert!(paired_bootstrap_delta_ci(&a, &b[..3], 0, 10).is_err());
    }

    #[test]
    fn empty_or_non_finite_input_is_an_error() {
        assert!(bootstrap_mean_ci(&[], 0, 100).is_err());
        assert!(bootstrap_mean_ci(&[1.0], 0, 0).is_err());
        assert!(bootstrap_mean_ci(&[1.0, f64::NAN], 0, 100).is_err());
    }
}
