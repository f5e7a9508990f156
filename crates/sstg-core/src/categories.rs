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

/// The six benchmark categories as owned strings (a configurable vocabulary's default).
pub fn benchmark_vocabulary() -> Vec<String> {
    CATEGORIES.iter().map(|c| (*c).to_owned()).collect()
}

/// Whether `categories` is the benchmark's six, in the authors' order.
pub fn is_benchmark_vocabulary(categories: &[String]) -> bool {
    categories.iter().map(String::as_str).eq(CATEGORIES)
}

/// Whether `label` can name a category: 1–40 lower-case ASCII letters, digits and underscores, starting with a
/// letter (as the benchmark's `tv_monitor`), so it is one token in a prompt, a file name and a table.
pub fn is_label(label: &str) -> bool {
    (1..=40).contains(&label.len())
        && label.starts_with(|c: char| c.is_ascii_lowercase())
        && label.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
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
    fn labels_are_single_lower_case_tokens() {
        assert!(is_benchmark_vocabulary(&benchmark_vocabulary()));
        assert!(!is_benchmark_vocabulary(&["chair".to_owned()]));
        for good in ["toy", "tv_monitor", "fire_extinguisher", "shelf2"] {
            assert!(is_label(good), "{good}");
        }
        for bad in ["", "Toy", "toy car", "2toy", "toy-car", "écran", &"x".repeat(41)] {
            assert!(!is_label(bad), "{bad:?}");
        }
    }

    #[test]
    fn membership_is_exact_and_case_sensitive() {
        assert!(is_benchmark_category("tv_monitor"));
        for rejected in ["tv", "monitor", "TV/monitor", "couch", "Chair", " chair", ""] {
            assert!(!is_benchmark_category(rejected), "{rejected:?} must be rejected");
        }
    }
}
