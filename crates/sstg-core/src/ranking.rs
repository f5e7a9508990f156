//! Ranking keys of the query stage (paper "LexSort(−Q, d)", REFERENCE.md §6.2).
//!
//! A key is compared lexicographically, smaller first; distances break ties. Sorting must be stable so that
//! remaining ties keep map order, as Python's `sorted` and `min` do.

use std::cmp::Ordering;

/// Which fields rank a candidate, in the authors' names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RankingKey {
    /// `(−score, d)`: Q for fused hypotheses, the raw confidence for residual ones.
    CategoryScore,
    /// `(−support, −confidence, d)`.
    SupportConfidence,
    /// `(−confidence, −support, d)`: the fusion-aware fallback over the residual layer.
    ConfidenceSupport,
}

/// What a key reads from one candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RankInputs {
    /// Category score (Q or confidence).
    pub score: f64,
    /// Raw confidence of the representative detection.
    pub confidence: f64,
    /// Number of distinct source nodes.
    pub support: u32,
    /// Geodesic distance from the query start, metres.
    pub distance_m: f64,
}

impl RankingKey {
    /// The key of one candidate; compare with [`compare_keys`].
    pub fn key(self, c: &RankInputs) -> [f64; 3] {
        let support = f64::from(c.support);
        match self {
            Self::CategoryScore => [-c.score, c.distance_m, 0.0],
            Self::SupportConfidence => [-support, -c.confidence, c.distance_m],
            Self::ConfidenceSupport => [-c.confidence, -support, c.distance_m],
        }
    }
}

/// Lexicographic comparison of two keys with a total order on floats.
pub fn compare_keys(a: &[f64; 3], b: &[f64; 3]) -> Ordering {
    a.iter().zip(b).map(|(x, y)| x.total_cmp(y)).find(|o| o.is_ne()).unwrap_or(Ordering::Equal)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The authors' `test_fused_support_ranking_breaks_saturated_scores`: near {Q 1.0, conf 0.99, support 2,
    /// d 2} and far {Q 1.0, conf 0.97, support 12, d 8}.
    #[test]
    fn fused_support_ranking_breaks_saturated_scores() {
        let near = RankInputs { score: 1.0, confidence: 0.99, support: 2, distance_m: 2.0 };
        let far = RankInputs { score: 1.0, confidence: 0.97, support: 12, distance_m: 8.0 };
        let k = |key: RankingKey, c| key.key(c);
        assert_eq!(
            compare_keys(&k(RankingKey::SupportConfidence, &far), &k(RankingKey::SupportConfidence, &near)),
            Ordering::Less
        );
        assert_eq!(
            compare_keys(&k(RankingKey::ConfidenceSupport, &near), &k(RankingKey::ConfidenceSupport, &far)),
            Ordering::Less
        );
        // Saturated Q: the category score falls through to distance, so the nearer wins.
        assert_eq!(
            compare_keys(&k(RankingKey::CategoryScore, &near), &k(RankingKey::CategoryScore, &far)),
            Ordering::Less
        );
    }
}
