//! Round trips, determinism, atomicity and errors of the table files.
#![allow(clippy::unwrap_used, clippy::expect_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

use std::collections::BTreeMap;
use std::path::Path;

use sstg_tables::io::{read_table, write_table};
use sstg_tables::sample::{sample_run, write_sample_run};
use sstg_tables::{Error, Table, catalog, nodes::NodeRow, variants::VariantRow};

fn files_under(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    sstg_core::fsx::read_tree(dir).unwrap()
}

fn round_trip<T: Table>(rows: &[T]) {
    let dir = tempfile::tempdir().unwrap();
    write_table(dir.path(), rows).unwrap();
    let back: Vec<T> = read_table(dir.path(), None).unwrap();
    let mut expected = rows.to_vec();
    expected.sort_by(|a, b| a.partition().cmp(&b.partition()).then_with(|| a.cmp_key(b)));
    assert_eq!(back, expected, "table {}", T::NAME);
    assert!(!back.is_empty(), "sample of {} must not be empty", T::NAME);
}

#[test]
fn every_table_round_trips() {
    let r = sample_run();
    round_trip(&r.scenes);
    round_trip(&r.nodes);
    round_trip(&r.edges);
    round_trip(&r.views);
    round_trip(&r.frames);
    round_trip(&r.responses);
    round_trip(&r.detections);
    round_trip(&r.candidates);
    round_trip(&r.clusters);
    round_trip(&r.cluster_members);
    round_trip(&r.episodes);
    round_trip(&r.goals);
    round_trip(&r.visits);
    round_trip(&r.verdicts);
    round_trip(&r.outcomes);
    round_trip(&r.variants);
}

#[test]
fn layout_is_hive_partitioned_by_scene() {
    let dir = tempfile::tempdir().unwrap();
    write_sample_run(dir.path()).unwrap();
    let files = files_under(dir.path());
    assert!(files.contains_key("nodes/scene_id=apt-0/part-0.parquet"));
    assert!(files.contains_key("nodes/scene_id=apt-1/part-0.parquet"));
    assert!(files.contains_key("variants/part-0.parquet"));
    // Every catalogued table was written and nothing else (no temporary directories left behind).
    let tops: std::collections::BTreeSet<String> =
        files.keys().map(|k| k.split('/').next().unwrap().to_owned()).collect();
    let names: std::collections::BTreeSet<String> = catalog().iter().map(|t| t.name.to_owned()).collect();
    assert_eq!(tops, names);
}

#[test]
fn same_rows_in_any_order_give_identical_bytes() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    write_sample_run(a.path()).unwrap();
    let mut r = sample_run();
    r.nodes.reverse();
    r.views.reverse();
    r.outcomes.reverse();
    write_table(b.path(), &r.nodes).unwrap();
    write_table(b.path(), &r.views).unwrap();
    write_table(b.path(), &r.outcomes).unwrap();
    let (fa, fb) = (files_under(a.path()), files_under(b.path()));
    for (name, bytes) in &fb {
        assert_eq!(Some(bytes), fa.get(name), "{name} differs");
    }
    // And a second write of the same table over the first is byte-identical too.
    write_sample_run(a.path()).unwrap();
    assert_eq!(files_under(a.path()), fa);
}

#[test]
fn duplicate_keys_are_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let mut nodes = sample_run().nodes;
    nodes.push(nodes[0].clone());
    match write_table(dir.path(), &nodes) {
        Err(Error::DuplicateKey { table: "nodes", key, .. }) => assert!(key.contains("node_id=0"), "{key}"),
        other => panic!("expected a duplicate-key error, got {other:?}"),
    }
}

#[test]
fn a_failed_write_leaves_the_previous_table_intact() {
    let dir = tempfile::tempdir().unwrap();
    let good = sample_run().nodes;
    write_table(dir.path(), &good).unwrap();
    let mut bad = good.clone();
    bad.push(NodeRow { scene_id: "../escape".into(), ..good[0].clone() });
    let err = write_table(dir.path(), &bad).unwrap_err();
    assert!(matches!(err, Error::BadSceneId { .. }), "{err}");
    assert!(err.to_string().contains("../escape"));
    assert_eq!(read_table::<NodeRow>(dir.path(), None).unwrap(), good);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers, vec![std::ffi::OsString::from("nodes")]);
}

#[test]
fn reading_one_scene_reads_only_its_partition() {
    let dir = tempfile::tempdir().unwrap();
    write_sample_run(dir.path()).unwrap();
    let nodes: Vec<NodeRow> = read_table(dir.path(), Some("apt-1")).unwrap();
    assert_eq!(nodes.len(), 3);
    assert!(nodes.iter().all(|n| n.scene_id == "apt-1"));
}

#[test]
fn a_skipped_binary_column_reads_back_empty_and_the_rest_unchanged() {
    use sstg_tables::frames::FrameRow;
    let dir = tempfile::tempdir().unwrap();
    write_sample_run(dir.path()).unwrap();
    let all: Vec<FrameRow> = read_table(dir.path(), Some("apt-0")).unwrap();
    let depth_only: Vec<FrameRow> = sstg_tables::io::read_table_skipping(dir.path(), Some("apt-0"), &["rgb"]).unwrap();
    assert!(!all.is_empty() && all.iter().all(|f| !f.rgb.is_empty()));
    let blanked: Vec<FrameRow> = all.into_iter().map(|f| FrameRow { rgb: Vec::new(), ..f }).collect();
    assert_eq!(depth_only, blanked);
    // Only binary columns can be skipped.
    let err = sstg_tables::io::read_table_skipping::<FrameRow>(dir.path(), None, &["rgb_width"]).unwrap_err();
    assert!(err.to_string().contains("only binary columns"), "{err}");
}

#[test]
fn a_missing_table_names_the_stage_that_makes_it() {
    let dir = tempfile::tempdir().unwrap();
    let err = read_table::<VariantRow>(dir.path(), None).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("variants") && msg.contains("plan stage"), "{msg}");
}

#[test]
fn a_file_of_another_table_or_version_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    write_sample_run(dir.path()).unwrap();
    // Put an `edges` file where a `nodes` file should be: the columns do not match.
    let nodes_file = dir.path().join("nodes/scene_id=apt-0/part-0.parquet");
    std::fs::copy(dir.path().join("edges/scene_id=apt-0/part-0.parquet"), &nodes_file).unwrap();
    let msg = read_table::<NodeRow>(dir.path(), None).unwrap_err().to_string();
    assert!(msg.contains("column node_id") && msg.contains("missing") && msg.contains("part-0.parquet"), "{msg}");
    // A truncated file.
    let bytes = std::fs::read(dir.path().join("variants/part-0.parquet")).unwrap();
    std::fs::write(dir.path().join("variants/part-0.parquet"), &bytes[..bytes.len() / 2]).unwrap();
    let msg = read_table::<VariantRow>(dir.path(), None).unwrap_err().to_string();
    assert!(msg.contains("variants") && msg.contains("parquet error"), "{msg}");
}

#[test]
fn files_carry_table_name_and_schema_version() {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    let dir = tempfile::tempdir().unwrap();
    write_sample_run(dir.path()).unwrap();
    let file = std::fs::File::open(dir.path().join("nodes/scene_id=apt-0/part-0.parquet")).unwrap();
    let reader = SerializedFileReader::new(file).unwrap();
    let meta = reader.metadata().file_metadata();
    let kv: BTreeMap<String, Option<String>> =
        meta.key_value_metadata().unwrap().iter().map(|k| (k.key.clone(), k.value.clone())).collect();
    assert_eq!(kv.get("sstg.table"), Some(&Some("nodes".to_owned())));
    assert_eq!(kv.get("sstg.schema_version"), Some(&Some("1".to_owned())));
    assert!(meta.created_by().unwrap().starts_with("sstg-tables"));
    // scene_id lives in the directory name, not in the file.
    let names: Vec<String> = meta.schema_descr().columns().iter().map(|c| c.name().to_owned()).collect();
    assert!(!names.contains(&"scene_id".to_owned()) && names.contains(&"node_id".to_owned()));
}

/// A table written a partition at a time is the bytes `write_table` writes; a scene twice, a row of another
/// scene, or an unfinished writer are refused or leave the old copy.
#[test]
fn a_table_written_by_partition_is_the_same_bytes() {
    use sstg_tables::io::{TableWriter, partitions};
    use sstg_tables::outcomes::OutcomeRow;
    let r = sample_run();
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    write_table(a.path(), &r.outcomes).unwrap();
    let scenes = partitions::<OutcomeRow>(a.path()).unwrap();
    assert!(scenes.len() >= 2, "the sample has two scenes");
    let mut w = TableWriter::<OutcomeRow>::begin(b.path()).unwrap();
    for scene in scenes.iter().rev() {
        let mut rows: Vec<OutcomeRow> = r.outcomes.iter().filter(|o| &o.scene_id == scene).cloned().collect();
        rows.reverse();
        w.write_partition(scene, &rows).unwrap();
    }
    let again = r.outcomes.iter().filter(|o| o.scene_id == scenes[0]).cloned().collect::<Vec<_>>();
    assert!(w.write_partition(&scenes[0], &again).is_err(), "a scene written twice");
    assert!(w.write_partition(&scenes[1], &again).is_err(), "rows of another scene");
    w.finish().unwrap();
    assert_eq!(files_under(a.path()), files_under(b.path()));

    // A scene without rows has no partition, as with write_table.
    let c = tempfile::tempdir().unwrap();
    let mut w = TableWriter::<OutcomeRow>::begin(c.path()).unwrap();
    w.write_partition("empty-scene", &[]).unwrap();
    assert!(w.write_partition("empty-scene", &[]).is_err(), "an empty scene written twice");
    w.finish().unwrap();
    assert!(partitions::<OutcomeRow>(c.path()).unwrap().is_empty());

    // Dropped unfinished: the table already there stays, and nothing is left beside it.
    let mut w = TableWriter::<OutcomeRow>::begin(b.path()).unwrap();
    w.write_partition(&scenes[0], &again[..1]).unwrap();
    drop(w);
    assert_eq!(files_under(a.path()), files_under(b.path()));
}

/// A partition streamed a batch at a time holds the rows `write_table` writes (read back equal), one row group
/// per batch; rows out of key order, a repeated key or another scene's row are refused; no rows, no partition.
#[test]
fn a_streamed_partition_holds_the_same_rows() {
    use sstg_tables::io::{TableWriter, partitions, read_table};
    use sstg_tables::outcomes::OutcomeRow;
    let r = sample_run();
    let a = tempfile::tempdir().unwrap();
    write_table(a.path(), &r.outcomes).unwrap();
    let scenes = partitions::<OutcomeRow>(a.path()).unwrap();
    let scene = &scenes[0];
    let mut rows: Vec<OutcomeRow> = r.outcomes.iter().filter(|o| &o.scene_id == scene).cloned().collect();
    rows.sort_by(sstg_tables::Table::cmp_key);
    assert!(rows.len() >= 3);
    let b = tempfile::tempdir().unwrap();
    let mut w = TableWriter::<OutcomeRow>::begin(b.path()).unwrap();
    let mut part = w.stream_partition(scene).unwrap();
    part.push(&rows[..1]).unwrap();
    part.push(&rows[1..]).unwrap();
    assert!(part.push(&rows[..1]).is_err(), "a row before the last one written");
    let other = r.outcomes.iter().find(|o| &o.scene_id != scene).unwrap().clone();
    assert!(part.push(&[other]).is_err(), "a row of another scene");
    part.finish().unwrap();
    assert!(w.stream_partition(scene).is_err(), "a scene opened twice");
    let empty = w.stream_partition("empty-scene").unwrap();
    empty.finish().unwrap();
    w.finish().unwrap();
    assert_eq!(read_table::<OutcomeRow>(b.path(), Some(scene)).unwrap(), rows);
    assert_eq!(partitions::<OutcomeRow>(b.path()).unwrap(), vec![scene.clone()]);
    let file = b.path().join("outcomes").join(format!("scene_id={scene}")).join("part-0.parquet");
    let meta = parquet::file::reader::FileReader::metadata(
        &parquet::file::serialized_reader::SerializedFileReader::new(std::fs::File::open(&file).unwrap()).unwrap(),
    )
    .clone();
    assert_eq!(meta.num_row_groups(), 2, "one row group per batch");
}
