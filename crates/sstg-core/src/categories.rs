//! The benchmark categories.
//!
//! A category is a string, not an enum: the method is open-vocabulary. The six benchmark categories are the
//! strings the mapping parser accepts (REFERENCE.md §3: exact, case-sensitive, no synonyms). Language
//! normalisation of user requests ("couch", "television") lives in a synonyms table kept as data, not here.

/// The six ObjectNav categories of the paper, in the authors' order.
pub const CATEGORIES: [&str; 6] = ["chair", "bed", "plant", "toilet", "tv_monitor", "sofa"];

/// The same six in sorted order: fusion iterates categories in this order (REFERENCE.md §5).
pub const CATEGORIES_SORTED: [&str; 6] = ["bed", "chair", "plant", "sofa", "toilet", "tv_monitor"];

/// Whether `label` is exactly one of the six benchmark categories (case-sensitive, as the parser).
pub fn is_benchmark_category(label: &str) -> bool {
    CATEGORIES.contains(&label)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorted_list_is_the_sorted_benchmark_list() {
        let mut sorted = CATEGORIES;
        sorted.sort_unstable();
        assert_eq!(sorted, CATEGORIES_SORTED);
    }

    #[test]
    fn membership_is_exact_and_case_sensitive() {
        assert!(is_benchmark_category("tv_monitor"));
        for rejected in ["tv", "monitor", "TV/monitor", "couch", "Chair", " chair", ""] {
            assert!(!is_benchmark_category(rejected), "{rejected:?} must be rejected");
        }
    }
}
