//! Opening runs: registration, pruning, and the message for a missing table.
#![allow(clippy::unwrap_used)]

use arrow::array::{Array, Int64Array};
use sstg_sql::{Error, Session};

#[tokio::test]
async fn a_missing_table_names_the_stage_that_makes_it() {
    let dir = tempfile::tempdir().unwrap();
    let run = sstg_tables::sample::sample_run();
    sstg_tables::io::write_table(dir.path(), &run.outcomes).unwrap();
    let session = Session::open_run(dir.path()).unwrap();
    assert_eq!(session.tables().iter().map(|t| t.name.as_str()).collect::<Vec<_>>(), vec!["outcomes"]);
    let err = session.sql("SELECT count(*) FROM verdicts").await.unwrap_err();
    assert!(matches!(err, Error::MissingTable { ref table, made_by: "verify", .. } if table == "verdicts"), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("verify stage")
            && msg.contains(&dir.path().canonicalize().unwrap().display().to_string())
            && msg.contains("has no verdicts table"),
        "{msg}"
    );
}

#[tokio::test]
async fn every_sample_table_is_queryable_with_its_row_count() {
    let dir = tempfile::tempdir().unwrap();
    sstg_tables::sample::write_sample_run(dir.path()).unwrap();
    let session = Session::open_run(dir.path()).unwrap();
    assert_eq!(session.tables().len(), sstg_tables::catalog().len());
    let r = sstg_tables::sample::sample_run();
    for (name, rows) in
        [("nodes", r.nodes.len()), ("frames", r.frames.len()), ("variants", r.variants.len()), ("goals", r.goals.len())]
    {
        let batches = session.sql(&format!("SELECT count(*) FROM {name}")).await.unwrap();
        let n = batches[0].column(0).as_any().downcast_ref::<Int64Array>().unwrap().value(0);
        assert_eq!(n as usize, rows, "{name}");
    }
    // The partition column is last and typed as text.
    let nodes = session.tables().iter().find(|t| t.name == "nodes").unwrap();
    assert_eq!(nodes.schema.fields().last().unwrap().name(), "scene_id");
}

#[tokio::test]
async fn an_empty_partitioned_table_is_an_empty_result_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    sstg_tables::io::write_table::<sstg_tables::verdicts::VerdictRow>(dir.path(), &[]).unwrap();
    let session = Session::open_run(dir.path()).unwrap();
    let batches = session.sql("SELECT count(*) AS n FROM verdicts").await.unwrap();
    let n = batches[0].column(0).as_any().downcast_ref::<Int64Array>().unwrap();
    assert_eq!((n.len(), n.value(0)), (1, 0));
}

#[tokio::test]
async fn a_run_directory_that_does_not_exist_is_a_clear_error() {
    let err = Session::open_run(std::path::Path::new("/nonexistent/run")).err().unwrap();
    assert!(err.to_string().contains("/nonexistent/run"), "{err}");
}
