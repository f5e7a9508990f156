//! The exported schemas in `schemas/` must match the code. Regenerate with `sstg schema export`.
#![allow(clippy::unwrap_used)]

#[test]
fn exported_schemas_match_the_code() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../schemas");
    let stale = sstg_tables::export::stale(&dir);
    assert!(
        stale.is_empty(),
        "schemas/ is out of date with crates/sstg-tables: {stale:?}. Run `cargo run -p sstg-cli -- schema export`."
    );
}
