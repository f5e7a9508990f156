//! # sstg-tables
//!
//! The tables `sstg` stages exchange, one module per table: its Arrow schema (with a schema version in the
//! metadata), a typed row struct, conversion both ways, and deterministic Parquet I/O partitioned by
//! `scene_id` ([`io`]). The stable row order of each table is its key, written down in its module.
//!
//! Its dependency rules are ARCHITECTURE.md's `dependency-rules` block (checked by `tests/check_dependencies.py`).
//!
//! ```
//! use sstg_tables::{io, nodes::NodeRow};
//!
//! let dir = tempfile::tempdir()?;
//! let rows = vec![NodeRow {
//!     scene_id: "apartment-0".into(), node_id: 0, x_m: 1.0, y_m: 2.0, z_m: 0.0, yaw_rad: 0.0, floor: 0,
//!     source: "uniform_farthest_point".into(), sampling_seed: Some(20_260_719),
//! }];
//! io::write_table(dir.path(), &rows)?;              // nodes/scene_id=apartment-0/part-0.parquet
//! assert_eq!(io::read_table::<NodeRow>(dir.path(), None)?, rows);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod column;
mod error;
pub mod export;
pub mod io;
pub mod sample;
pub mod table;
pub mod vocab;

pub mod candidates;
pub mod cluster_evidence;
pub mod cluster_members;
pub mod clusters;
pub mod detections;
pub mod edges;
pub mod episodes;
pub mod frames;
pub mod goals;
pub mod map_costs;
pub mod nodes;
pub mod object_changes;
pub mod outcomes;
pub mod responses;
pub mod scenes;
pub mod variants;
pub mod verdicts;
pub mod views;
pub mod visits;

pub use error::{Error, Result};
pub use table::{ColumnDoc, Table};

use arrow::datatypes::SchemaRef;

/// A table's description without its row type, for catalogues (SQL registration, schema export).
#[derive(Debug, Clone)]
pub struct TableInfo {
    /// Directory and SQL name.
    pub name: &'static str,
    /// Schema version.
    pub version: u32,
    /// What a row is.
    pub description: &'static str,
    /// Key columns = sort order.
    pub key: &'static [&'static str],
    /// Which stage writes it.
    pub made_by: &'static str,
    /// Whether partitioned by `scene_id`.
    pub partitioned: bool,
    /// All columns.
    pub columns: Vec<ColumnDoc>,
    /// The full schema (with `scene_id`).
    pub schema: SchemaRef,
    /// The schema stored in the files (without `scene_id` for partitioned tables).
    pub file_schema: SchemaRef,
}

/// The [`TableInfo`] of `T`.
pub fn info<T: Table>() -> TableInfo {
    TableInfo {
        name: T::NAME,
        version: T::VERSION,
        description: T::DESCRIPTION.trim(),
        key: T::KEY,
        made_by: T::MADE_BY,
        partitioned: T::PARTITIONED,
        columns: T::columns(),
        schema: T::schema(),
        file_schema: T::file_schema(),
    }
}

/// Every table, in data-flow order.
pub fn catalog() -> Vec<TableInfo> {
    vec![
        info::<scenes::SceneRow>(),
        info::<nodes::NodeRow>(),
        info::<edges::EdgeRow>(),
        info::<views::ViewRow>(),
        info::<frames::FrameRow>(),
        info::<responses::ResponseRow>(),
        info::<detections::DetectionRow>(),
        info::<candidates::CandidateRow>(),
        info::<clusters::ClusterRow>(),
        info::<cluster_members::ClusterMemberRow>(),
        info::<cluster_evidence::ClusterEvidenceRow>(),
        info::<episodes::EpisodeRow>(),
        info::<goals::GoalRow>(),
        info::<visits::VisitRow>(),
        info::<verdicts::VerdictRow>(),
        info::<outcomes::OutcomeRow>(),
        info::<variants::VariantRow>(),
        info::<object_changes::ObjectChangeRow>(),
        info::<map_costs::MapCostRow>(),
    ]
}

/// The [`TableInfo`] of the table called `name`, if it is one of ours.
pub fn lookup(name: &str) -> Option<TableInfo> {
    catalog().into_iter().find(|t| t.name == name)
}
