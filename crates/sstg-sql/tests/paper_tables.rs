//! The paper tables on the sample run, against its hand counts (crates/sstg-tables/src/sample.rs): 3 nodes and
//! 2 edges per scene; one request per node, all answered; 2 kept detections per scene, both grounded; one
//! retained cluster per scene.
#![allow(clippy::unwrap_used)]

use sstg_sql::Session;
use sstg_sql::paper_tables::{all, grid};

#[tokio::test]
async fn counting_tables_match_the_sample_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    sstg_tables::sample::write_sample_run(dir.path()).unwrap();
    let session = Session::open_run(dir.path()).unwrap();
    let table = |name: &str| all().into_iter().find(|t| t.name == name).unwrap();
    let (head, rows) = grid(&session, &table("s3_topology")).await.unwrap();
    assert_eq!(head, ["Split / scene", "Nodes", "Edges"]);
    assert_eq!(rows, [["All scenes (2)", "6", "4"], ["apt-0", "3", "2"], ["apt-1", "3", "2"]]);
    let (_, rows) = grid(&session, &table("s4_requests")).await.unwrap();
    assert_eq!(rows, [["sim", "6", "6", "4", "4", "2"]]);
    // The sample has no Top-K or verified variants: Table 6 has only its single-target baseline, S10 is empty,
    // and neither is an error.
    let (_, rows) = grid(&session, &table("table6_topk")).await.unwrap();
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0][0], "Single fused target (no recovery)");
    assert!(grid(&session, &table("s10_arrival")).await.unwrap().1.is_empty());
}

/// The paper tables from tables held in memory (what the tables stage does) are the tables from the files, on
/// the sample run and on the richer fixture the SQL tests use; and a held table has only the columns the
/// queries read.
#[tokio::test]
async fn tables_held_in_memory_render_as_from_the_files() {
    for fixture in [sstg_tables::sample::write_sample_run, sstg_tables::sample::write_tables_fixture] {
        let dir = tempfile::tempdir().unwrap();
        fixture(dir.path()).unwrap();
        let files = Session::open_run(dir.path()).unwrap();
        let held = Session::open_run(dir.path()).unwrap();
        let have: Vec<String> = files.tables().iter().map(|t| t.name.clone()).collect();
        let runnable: Vec<_> =
            all().into_iter().filter(|t| sstg_sql::paper_tables::missing_inputs(t, &have).is_none()).collect();
        assert!(runnable.len() >= 3, "{have:?}");
        let sql: Vec<&str> = runnable.iter().map(|t| t.sql.as_str()).collect();
        held.hold_in_memory(&sql).await.unwrap();
        for t in &runnable {
            assert_eq!(grid(&files, t).await.unwrap(), grid(&held, t).await.unwrap(), "{}", t.name);
        }
        if have.iter().any(|t| t == "outcomes") && runnable.iter().any(|t| t.needs.iter().any(|n| n == "outcomes")) {
            let schema = held.context().table("outcomes").await.unwrap().schema().as_arrow().clone();
            assert!(schema.fields().len() < 19, "{schema:?}");
        }
    }
}
