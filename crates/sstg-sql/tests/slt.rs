//! SQL logic tests: every `tests/sql/*.slt` file of the workspace, run against an `sstg` session over the
//! sample run of `sstg_tables::sample` (two scenes, every table).
//!
//! `SSTG_SLT_COMPLETE=1 cargo test -p sstg-sql --test slt` rewrites the expected results in place, as
//! DataFusion's `--complete` does; review the diff before committing it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use arrow::array::Array;
use arrow::datatypes::DataType;
use arrow::util::display::{ArrayFormatter, FormatOptions};
use libtest_mimic::{Arguments, Failed, Trial};
use sqllogictest::{
    DBOutput, DefaultColumnType, Runner, default_column_validator, default_normalizer, default_validator,
};
use sstg_sql::Session;

struct SltDb {
    session: Session,
    /// `SELECT * FROM paper_<name>` runs the paper table's SQL file itself (row order included).
    paper: bool,
}

/// One cell as text: NULL, `(empty)` for the empty string, floats in Rust's shortest round-trip form.
fn cell(array: &dyn Array, row: usize) -> String {
    if array.is_null(row) {
        return "NULL".to_owned();
    }
    if array.data_type() == &DataType::Float64 {
        let a = array.as_any().downcast_ref::<arrow::array::Float64Array>().unwrap();
        return format!("{:?}", a.value(row));
    }
    let opts = FormatOptions::default();
    let text = ArrayFormatter::try_new(array, &opts).unwrap().value(row).to_string();
    if text.is_empty() { "(empty)".to_owned() } else { text }
}

#[async_trait::async_trait]
impl sqllogictest::AsyncDB for SltDb {
    type Error = sstg_sql::Error;
    type ColumnType = DefaultColumnType;

    async fn run(&mut self, sql: &str) -> Result<DBOutput<Self::ColumnType>, Self::Error> {
        let table = sql.trim().strip_prefix("SELECT * FROM paper_").map(str::trim);
        let file = table
            .filter(|_| self.paper)
            .and_then(|name| sstg_sql::paper_tables::all().into_iter().find(|t| t.name == name));
        let sql = file.as_ref().map_or(sql, |t| t.sql.as_str());
        let (schema, batches) = self.session.sql_with_schema(sql).await?;
        if schema.fields().is_empty() {
            return Ok(DBOutput::StatementComplete(0));
        }
        let types = schema
            .fields()
            .iter()
            .map(|f| match f.data_type() {
                t if t.is_integer() => DefaultColumnType::Integer,
                t if t.is_floating() => DefaultColumnType::FloatingPoint,
                _ => DefaultColumnType::Text,
            })
            .collect();
        let mut rows = Vec::new();
        for batch in &batches {
            for row in 0..batch.num_rows() {
                rows.push(batch.columns().iter().map(|c| cell(c.as_ref(), row)).collect());
            }
        }
        Ok(DBOutput::Rows { types, rows })
    }

    async fn shutdown(&mut self) {}

    fn engine_name(&self) -> &'static str {
        "sstg"
    }
}

fn run_file(path: &Path, complete: bool) -> Result<(), Failed> {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    rt.block_on(async {
        let dir = tempfile::tempdir()?;
        // paper_*.slt test the paper tables (pipelines/tables/*.sql, queried as `SELECT * FROM paper_<name>`) on the tables
        // fixture; the other files use the sample run.
        let paper = path.file_name().is_some_and(|n| n.to_string_lossy().starts_with("paper_"));
        if paper {
            sstg_tables::sample::write_tables_fixture(dir.path())?;
        } else {
            sstg_tables::sample::write_sample_run(dir.path())?;
        }
        let run_dir = dir.path().to_path_buf();
        let mut runner = Runner::new(move || {
            let run_dir = run_dir.clone();
            async move { Ok(SltDb { session: Session::open_run(&run_dir)?, paper }) }
        });
        if complete {
            runner
                .update_test_file(path, " ", default_validator, default_normalizer, default_column_validator)
                .await
                .map_err(|e| Failed::from(e.to_string()))
        } else {
            runner.run_file_async(path).await.map_err(|e| Failed::from(e.display(true).to_string()))
        }
    })
}

fn main() -> ExitCode {
    let args = Arguments::from_args();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/sql");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&root)
        .expect("tests/sql exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "slt"))
        .collect();
    files.sort();
    let complete = std::env::var_os("SSTG_SLT_COMPLETE").is_some();
    let trials = files
        .into_iter()
        .map(|path| {
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            Trial::test(name, move || run_file(&path, complete))
        })
        .collect();
    libtest_mimic::run(&args, trials).exit_code()
}
