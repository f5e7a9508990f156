//! The [`Table`] trait and the `define_table!` macro every table module uses.

use std::cmp::Ordering;
use std::collections::HashMap;
use std::sync::Arc;

use arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use arrow::record_batch::RecordBatch;

use crate::error::Result;

/// Key of the schema-version entry in Arrow schema metadata and Parquet key-value metadata.
pub const META_SCHEMA_VERSION: &str = "sstg.schema_version";
/// Key of the table-name entry in the metadata.
pub const META_TABLE: &str = "sstg.table";
/// Key of the field-description entry in each Arrow field's metadata.
pub const META_DESCRIPTION: &str = "description";
/// The partition column of partitioned tables.
pub const PARTITION_COLUMN: &str = "scene_id";

/// One column, as documented.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ColumnDoc {
    /// Column name.
    pub name: &'static str,
    /// Arrow type.
    pub data_type: DataType,
    /// Whether nulls are allowed.
    pub nullable: bool,
    /// What a value means, with its unit.
    pub description: String,
    /// The allowed values of a vocabulary column (an enum), else `None`.
    pub values: Option<&'static [&'static str]>,
}

/// A table that stages exchange: its schema, typed rows, key and sort order.
///
/// Implemented by `define_table!`; every table module in this crate has one.
pub trait Table: Sized + Clone + std::fmt::Debug + PartialEq + Send + Sync {
    /// Directory and SQL name, e.g. `"nodes"`.
    const NAME: &'static str;
    /// Schema version, written into every file; bump it when a column changes meaning or type.
    const VERSION: u32;
    /// One line: what a row is.
    const DESCRIPTION: &'static str;
    /// The key columns, also the stable sort order of rows in a file.
    const KEY: &'static [&'static str];
    /// Which stage writes this table (named in errors when it is missing).
    const MADE_BY: &'static str;
    /// Whether the table is hive-partitioned by `scene_id`.
    const PARTITIONED: bool;

    /// Every column, in order (including `scene_id` for partitioned tables).
    fn columns() -> Vec<ColumnDoc>;
    /// Columns to a record batch, in row order (the rows by reference: a writer sorts references, not rows).
    fn to_batch(rows: &[&Self]) -> Result<RecordBatch>;
    /// A record batch (with every column, possibly cast) to rows.
    fn from_batch(batch: &RecordBatch, path: Option<&std::path::Path>) -> Result<Vec<Self>>;
    /// Compares the key columns of two rows.
    fn cmp_key(&self, other: &Self) -> Ordering;
    /// The key of a row, rendered for an error message.
    fn key_display(&self) -> String;
    /// The partition value of a row (`None` for unpartitioned tables).
    fn partition(&self) -> Option<&str>;

    /// The table's full Arrow schema, with metadata: columns in order, `scene_id` first.
    fn schema() -> SchemaRef {
        schema_of::<Self>(Self::columns())
    }

    /// The schema of the Parquet files: partitioned tables leave `scene_id` to the directory name.
    fn file_schema() -> SchemaRef {
        schema_of::<Self>(
            Self::columns().into_iter().filter(|c| !(Self::PARTITIONED && c.name == PARTITION_COLUMN)).collect(),
        )
    }
}

fn schema_of<T: Table>(columns: Vec<ColumnDoc>) -> SchemaRef {
    let fields: Vec<Field> = columns
        .into_iter()
        .map(|c| {
            Field::new(c.name, c.data_type, c.nullable)
                .with_metadata(HashMap::from([(META_DESCRIPTION.to_owned(), c.description)]))
        })
        .collect();
    let metadata = HashMap::from([
        (META_TABLE.to_owned(), T::NAME.to_owned()),
        (META_SCHEMA_VERSION.to_owned(), T::VERSION.to_string()),
    ]);
    Arc::new(Schema::new_with_metadata(fields, metadata))
}

/// Joins doc-comment lines into one description.
pub fn join_doc(lines: &[&str]) -> String {
    lines.iter().map(|l| l.trim()).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ")
}

/// Defines a table: the row struct, its [`Table`] impl and a marker of the table's name.
///
/// ```ignore
/// define_table! {
///     /// One topology node.
///     pub struct NodeRow => "nodes", version 1, made_by "topology", partitioned true,
///     key [scene_id, node_id],
///     {
///         /// Scene.
///         scene_id: String,
///         /// Farthest-point order.
///         node_id: u32,
///     }
/// }
/// ```
#[macro_export]
macro_rules! define_table {
    (
        $(#[doc = $sdoc:literal])*
        pub struct $row:ident => $name:literal, version $version:literal, made_by $maker:literal,
        partitioned $partitioned:tt,
        key [$($key:ident),+ $(,)?],
        {
            $(
                $(#[doc = $fdoc:literal])*
                $field:ident : $ty:ty
            ),+ $(,)?
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $row {
            $(
                $(#[doc = $fdoc])*
                pub $field: $ty,
            )+
        }

        impl $crate::Table for $row {
            const NAME: &'static str = $name;
            const VERSION: u32 = $version;
            const DESCRIPTION: &'static str = concat!($($sdoc),*);
            const KEY: &'static [&'static str] = &[$(stringify!($key)),+];
            const MADE_BY: &'static str = $maker;
            const PARTITIONED: bool = $partitioned;

            fn columns() -> Vec<$crate::ColumnDoc> {
                vec![$(
                    $crate::ColumnDoc {
                        name: stringify!($field),
                        data_type: <$ty as $crate::column::ColumnType>::data_type(),
                        nullable: <$ty as $crate::column::ColumnType>::nullable(),
                        description: $crate::table::join_doc(&[$($fdoc),*]),
                        values: <$ty as $crate::column::ColumnType>::values(),
                    }
                ),+]
            }

            fn to_batch(rows: &[&Self]) -> $crate::Result<arrow::record_batch::RecordBatch> {
                let columns: Vec<arrow::array::ArrayRef> = vec![$(
                    <$ty as $crate::column::ColumnType>::build(rows.iter().map(|r| &r.$field))
                ),+];
                arrow::record_batch::RecordBatch::try_new(<Self as $crate::Table>::schema(), columns)
                    .map_err(|source| $crate::Error::Arrow { table: $name, source })
            }

            fn from_batch(
                batch: &arrow::record_batch::RecordBatch,
                path: Option<&std::path::Path>,
            ) -> $crate::Result<Vec<Self>> {
                $(
                    let $field: Vec<$ty> = {
                        let column = batch.column_by_name(stringify!($field)).ok_or_else(|| $crate::Error::Column {
                            table: $name,
                            column: stringify!($field),
                            problem: "is missing".to_owned(),
                            path: path.map(std::path::Path::to_path_buf),
                        })?;
                        $crate::column::read_column::<$ty>(column).map_err(|problem| $crate::Error::Column {
                            table: $name,
                            column: stringify!($field),
                            problem,
                            path: path.map(std::path::Path::to_path_buf),
                        })?
                    };
                )+
                let mut rows = Vec::with_capacity(batch.num_rows());
                $(let mut $field = $field.into_iter();)+
                for _ in 0..batch.num_rows() {
                    rows.push(Self { $($field: $field.next().ok_or_else(|| $crate::Error::Column {
                        table: $name,
                        column: stringify!($field),
                        problem: "is shorter than the batch".to_owned(),
                        path: path.map(std::path::Path::to_path_buf),
                    })?),+ });
                }
                Ok(rows)
            }

            fn cmp_key(&self, other: &Self) -> std::cmp::Ordering {
                std::cmp::Ordering::Equal
                    $(.then_with(|| $crate::column::KeyOrd::key_cmp(&self.$key, &other.$key)))+
            }

            fn key_display(&self) -> String {
                let parts: Vec<String> = vec![$(
                    format!("{}={}", stringify!($key), $crate::column::KeyOrd::key_display(&self.$key))
                ),+];
                parts.join(", ")
            }

            fn partition(&self) -> Option<&str> {
                $crate::partition_value!($partitioned, self)
            }
        }
    };
}

/// `Some(&row.scene_id)` for partitioned tables, `None` otherwise.
#[doc(hidden)]
#[macro_export]
macro_rules! partition_value {
    (true, $row:expr) => {
        Some($row.scene_id.as_str())
    };
    (false, $row:expr) => {
        None
    };
}
