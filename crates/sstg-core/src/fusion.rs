//! Noisy-OR fusion over independent sources (paper Eq. 4, REFERENCE.md §5).

use std::collections::BTreeMap;

use crate::error::{Error, Result, finite};

/// Per-source confidences are capped at this before combining, so one source never makes Q = 1.
pub const MAX_SOURCE_CONFIDENCE: f64 = 0.99;

/// `Q = 1 − Π_i (1 − min(0.99, c_i))`, where `c_i` is the maximum confidence reported by source `i`.
///
/// Sources are the distinct topology nodes that observed the hypothesis, so several boxes from one node
/// count once (their maximum) and never raise Q. The product runs in source order, so the result does not
/// depend on the order of `observations`. Empty input gives 0. Confidences must be finite and non-negative; above 1 (which the authors' parser lets
/// through) they are capped like any other at 0.99.
pub fn noisy_or<S: Ord>(observations: impl IntoIterator<Item = (S, f64)>) -> Result<f64> {
    let mut best: BTreeMap<S, f64> = BTreeMap::new();
    for (source, confidence) in observations {
        let c = finite("confidence", confidence)?;
        if c < 0.0 {
            return Err(Error::OutOfRange { what: "confidence", value: c, expected: "[0, inf)" });
        }
        best.entry(source).and_modify(|b| *b = b.max(c)).or_insert(c);
    }
    let miss: f64 = best.values().map(|c| 1.0 - c.min(MAX_SOURCE_CONFIDENCE)).product();
    Ok(1.0 - miss)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Two sources at 0.8 and 0.6: 1 − 0.2·0.4 = 0.92. A second, weaker box from source 1 changes nothing.
    #[test]
    fn two_sources_combine_and_duplicates_do_not() {
        let q = noisy_or([(1, 0.8), (2, 0.6)]).unwrap();
        assert!((q - 0.92).abs() < 1e-15);
        assert_eq!(noisy_or([(1, 0.8), (2, 0.6), (1, 0.7)]).unwrap(), q);
        assert_eq!(noisy_or([(1, 0.8), (1, 0.8), (1, 0.8)]).unwrap(), noisy_or([(1, 0.8)]).unwrap());
    }

    /// One source at 1.0 is capped: Q = 0.99. Nine sources at 0.99 saturate to exactly 1.0 in f64
    /// (REFERENCE.md §5: 1 − 0.01⁸ = 0.9999999999999999, 1 − 0.01⁹ rounds to 1).
    #[test]
    fn cap_and_saturation() {
        assert_eq!(noisy_or([(0, 1.0)]).unwrap(), 0.99);
        assert_eq!(noisy_or((0..8).map(|i| (i, 0.99))).unwrap(), 0.999_999_999_999_999_9);
        assert_eq!(noisy_or((0..9).map(|i| (i, 0.99))).unwrap(), 1.0);
        assert_eq!(noisy_or(Vec::<(u32, f64)>::new()).unwrap(), 0.0);
    }

    #[test]
    fn bad_confidences_are_errors() {
        assert!(noisy_or([(0, f64::NAN)]).is_err());
        assert!(noisy_or([(0, -0.5)]).is_err());
        assert_eq!(noisy_or([(0, 1.5)]).unwrap(), noisy_or([(0, 0.99)]).unwrap(), "capped like any other");
        assert!(noisy_or([(0, -0.1)]).is_err());
    }

    proptest! {
        /// Raising any one source's confidence never lowers Q.
        #[test]
        fn monotonic_in_each_source(cs in proptest::collection::vec(0.0f64..=1.0, 1..10), i in 0usize..10, bump in 0.0f64..1.0) {
            let i = i % cs.len();
            let before = noisy_or(cs.iter().copied().enumerate()).unwrap();
            let mut raised = cs.clone();
            raised[i] = (raised[i] + bump).min(1.0);
            let after = noisy_or(raised.into_iter().enumerate()).unwrap();
            prop_assert!(after >= before);
        }

        /// The order of observations does not matter, bit for bit.
        #[test]
        fn order_invariant(obs in proptest::collection::vec((0u32..5, 0.0f64..=1.0), 0..12)) {
            let mut reversed = obs.clone();
            reversed.reverse();
            prop_assert_eq!(noisy_or(obs).unwrap().to_bits(), noisy_or(reversed).unwrap().to_bits());
        }
    }
}
