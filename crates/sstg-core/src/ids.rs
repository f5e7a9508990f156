//! Identifiers shared across tables.

/// The episode key `"{scene}_{category}_{episode_id}"` (REFERENCE.md §7).
///
/// Episode ids repeat across categories in ObjectNav, so the id alone is not a key.
pub fn episode_key(scene_id: &str, category: &str, episode_id: &str) -> String {
    format!("{scene_id}_{category}_{episode_id}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn episode_key_joins_scene_category_and_id() {
        assert_eq!(super::episode_key("TEEsavR23oF", "chair", "4"), "TEEsavR23oF_chair_4");
    }
}
