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
