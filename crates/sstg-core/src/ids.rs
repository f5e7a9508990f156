//! Identifiers shared across tables.

/// The episode key `"{scene}_{category}_{episode_id}"` (REFERENCE.md §7).
///
/// Episode ids repeat across categories in ObjectNav, so the id alone is not a key.
pub fn episode_key(scene_id: &str, category: &str, episode_id: &str) -> String {
    format!("{scene_id}_{category}_{episode_id}")
}

/// Lower-case hex of `bytes` (a digest as a file name or cache key).
pub fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write as _;
    bytes.iter().fold(String::with_capacity(bytes.len() * 2), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

/// The SHA-256 of `bytes`, in lower-case hex: the one content key every cache and store of sstg names files by.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let mut h = Sha256::new();
    h.update(bytes);
    h.hex()
}

/// SHA-256 over several parts fed in order ([`sha256_hex`] for one).
#[derive(Debug, Clone, Default)]
pub struct Sha256(sha2::Sha256);

impl Sha256 {
    /// An empty digest.
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds `bytes`.
    pub fn update(&mut self, bytes: impl AsRef<[u8]>) -> &mut Self {
        sha2::Digest::update(&mut self.0, bytes.as_ref());
        self
    }

    /// The digest in lower-case hex.
    pub fn hex(self) -> String {
        hex(&sha2::Digest::finalize(self.0))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn episode_key_joins_scene_category_and_id() {
        assert_eq!(super::episode_key("TEEsavR23oF", "chair", "4"), "TEEsavR23oF_chair_4");
    }

    #[test]
    fn hex_is_two_lower_case_digits_a_byte() {
        assert_eq!(super::hex(&[0x00, 0x0a, 0xff]), "000aff");
    }
}
