//! The DataFusion session over a run directory.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow::datatypes::{DataType, Schema, SchemaRef};
use arrow::record_batch::RecordBatch;
use datafusion::datasource::file_format::parquet::ParquetFormat;
use datafusion::datasource::listing::{ListingOptions, ListingTable, ListingTableConfig, ListingTableUrl};
use datafusion::error::DataFusionError;
use datafusion::prelude::{SessionConfig, SessionContext};

use crate::error::{Error, Result};

/// A table registered in the session, for `\d`.
#[derive(Debug, Clone)]
pub struct TableSummary {
    /// SQL name.
    pub name: String,
    /// Columns as registered (partition column last).
    pub schema: SchemaRef,
    /// What a row is, for `sstg` tables.
    pub description: Option<&'static str>,
}

/// Table → the columns a query reads from it.
pub type Columns = std::collections::BTreeMap<String, std::collections::BTreeSet<String>>;

/// A SQL session with the `sstg` functions and, optionally, a run's tables. A clone shares the registered
/// tables (DataFusion's context is reference-counted), so queries can run concurrently.
#[derive(Clone)]
pub struct Session {
    ctx: SessionContext,
    run: Option<PathBuf>,
    tables: Vec<TableSummary>,
    writable: bool,
}

impl Default for Session {
    fn default() -> Self {
        Self::new()
    }
}

impl Session {
    /// A session with the statistics functions and no tables.
    pub fn new() -> Self {
        // Identifiers stay case-sensitive as written; results are deterministic across runs.
        let config = SessionConfig::new().with_information_schema(true);
        let ctx = SessionContext::new_with_config(config);
        crate::functions::register_all(&ctx);
        Self { ctx, run: None, tables: Vec::new(), writable: false }
    }

    /// The session, allowed to run statements that write (`INSERT`, `COPY … TO`, `CREATE …`). A session is
    /// read-only by default: a query must not change what `sstg nav`, `sstg tables` and the figures read from a
    /// run.
    #[must_use]
    pub fn writable(mut self, allow: bool) -> Self {
        self.writable = allow;
        self
    }

    /// A session over every `sstg` table found in `run` (a directory holding `<table>/` directories).
    pub fn open_run(run: &Path) -> Result<Self> {
        let mut session = Self::new();
        session.register_run(run)?;
        Ok(session)
    }

    /// Registers every `sstg` table directory under `run`. Returns the names registered.
    pub fn register_run(&mut self, run: &Path) -> Result<Vec<String>> {
        let root = run.canonicalize().map_err(|source| Error::RunDir { path: run.to_path_buf(), source })?;
        let entries = std::fs::read_dir(&root).map_err(|source| Error::RunDir { path: root.clone(), source })?;
        let mut names: Vec<String> = entries
            .filter_map(std::result::Result::ok)
            .filter(|e| e.path().is_dir())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| sstg_tables::lookup(n).is_some())
            .collect();
        names.sort();
        for name in &names {
            let Some(info) = sstg_tables::lookup(name) else { continue };
            let url = ListingTableUrl::parse(format!("{}/", root.join(name).display()))?;
            let mut options = ListingOptions::new(Arc::new(ParquetFormat::default())).with_file_extension(".parquet");
            if info.partitioned {
                options = options
                    .with_table_partition_cols(vec![(sstg_tables::table::PARTITION_COLUMN.to_owned(), DataType::Utf8)]);
            }
            // Without the table-level metadata (`sstg.table`, `sstg.schema_version`): DataFusion 55 rejects a join
            // of two tables whose schema metadata differ ("physical input schema should be the same ..."), and
            // the versions are checked when the files are written and read by sstg-tables anyway. Text columns are
            // read as string views (DataFusion's default for Parquet): the reader points into the decoded pages
            // instead of copying every string, a third of the tables stage's load of two million outcome rows.
            let file_schema = Arc::new(Schema::new(
                info.file_schema
                    .fields()
                    .iter()
                    .map(|f| match f.data_type() {
                        DataType::Utf8 => Arc::new(f.as_ref().clone().with_data_type(DataType::Utf8View)),
                        _ => f.clone(),
                    })
                    .collect::<Vec<_>>(),
            ));
            let config = ListingTableConfig::new(url).with_listing_options(options).with_schema(file_schema);
            let table = Arc::new(ListingTable::try_new(config)?);
            let schema = with_descriptions(&datafusion::datasource::TableProvider::schema(table.as_ref()), &info);
            self.ctx.register_table(name.as_str(), table)?;
            self.tables.push(TableSummary { name: name.clone(), schema, description: Some(info.description) });
        }
        self.run = Some(root);
        Ok(names)
    }

    /// The tables `query` reads, each with the columns it reads from it (planned and optimised, not run).
    ///
    /// # Errors
    /// When the query does not plan.
    pub async fn columns_read(&self, query: &str) -> Result<Columns> {
        use datafusion::common::tree_node::TreeNodeRecursion;
        use datafusion::logical_expr::LogicalPlan;
        let mut used = Columns::new();
        let plan = self.ctx.state().create_logical_plan(query).await?;
        let plan = self.ctx.state().optimize(&plan)?;
        plan.apply_with_subqueries(|node| {
            if let LogicalPlan::TableScan(scan) = node {
                let name = scan.table_name.table().to_owned();
                let schema = scan.source.schema();
                let mut columns: std::collections::BTreeSet<String> = match &scan.projection {
                    Some(p) => p.iter().map(|i| schema.field(*i).name().clone()).collect(),
                    None => schema.fields().iter().map(|f| f.name().clone()).collect(),
                };
                // A filter the provider applies itself (a partition column's) names columns the projection may
                // leave out.
                for f in &scan.filters {
                    columns.extend(f.column_refs().into_iter().map(|c| c.name.clone()));
                }
                used.entry(name).or_default().extend(columns);
            }
            Ok(TreeNodeRecursion::Continue)
        })?;
        Ok(used)
    }

    /// Reads the registered tables that `queries` read into memory once, only the columns they use, so the
    /// queries that follow share one read of the files instead of each opening and decoding them again (the paper
    /// tables are fifteen queries, twelve of them over the same two million `outcomes` rows). Each partition holds
    /// its files' rows in their order, as a scan of the files would read them. Tables no query reads, and tables
    /// not registered from the run, are left as they are.
    ///
    /// # Errors
    /// When a query does not plan or a table's files cannot be read.
    pub async fn hold_in_memory(&self, queries: &[&str]) -> Result<()> {
        let mut used = Columns::new();
        for q in queries {
            for (name, columns) in self.columns_read(q).await? {
                used.entry(name).or_default().extend(columns);
            }
        }
        self.hold_columns(&used).await
    }

    /// [`Self::hold_in_memory`] for columns already known (from [`Self::columns_read`]).
    ///
    /// # Errors
    /// When a table's files cannot be read.
    pub async fn hold_columns(&self, used: &Columns) -> Result<()> {
        for (name, columns) in used {
            if !self.tables.iter().any(|t| t.name == *name) {
                continue;
            }
            let df = self.ctx.table(name.as_str()).await?;
            // In the table's order, so `SELECT *` over the held table lists them as the files do.
            let ordered: Vec<String> =
                df.schema().fields().iter().map(|f| f.name().clone()).filter(|n| columns.contains(n)).collect();
            let refs: Vec<&str> = ordered.iter().map(String::as_str).collect();
            let df = df.select_columns(&refs)?;
            let schema: SchemaRef = Arc::new(df.schema().as_arrow().clone());
            let mut parts = df.collect_partitioned().await?;
            if parts.is_empty() {
                parts.push(Vec::new());
            }
            let table = datafusion::datasource::MemTable::try_new(schema, parts)?;
            self.ctx.deregister_table(name.as_str())?;
            self.ctx.register_table(name.as_str(), Arc::new(table))?;
        }
        Ok(())
    }

    /// The tables registered so far, by name.
    pub fn tables(&self) -> &[TableSummary] {
        &self.tables
    }

    /// The run directory, when one was opened.
    pub fn run(&self) -> Option<&Path> {
        self.run.as_deref()
    }

    /// The underlying DataFusion context, to register more tables or functions.
    pub fn context(&self) -> &SessionContext {
        &self.ctx
    }

    /// Runs one SQL statement and collects its result.
    ///
    /// A query that names an `sstg` table this run lacks says which stage makes it.
    pub async fn sql(&self, query: &str) -> Result<Vec<RecordBatch>> {
        Ok(self.sql_with_schema(query).await?.1)
    }

    /// Runs one SQL statement and returns its result schema (empty for statements such as `SET`) and batches.
    pub async fn sql_with_schema(&self, query: &str) -> Result<(SchemaRef, Vec<RecordBatch>)> {
        let run = async {
            let options = datafusion::execution::context::SQLOptions::new()
                .with_allow_ddl(self.writable)
                .with_allow_dml(self.writable);
            let df = self.ctx.sql_with_options(query, options).await.map_err(|e| {
                if self.writable || !e.to_string().contains("not supported") {
                    e
                } else {
                    let e = e.to_string();
                    DataFusionError::Plan(format!(
                        "{}: sstg sql is read-only (a run's tables are shared with the stage cache); pass --writable \
                         to write, or write results with --format parquet > FILE",
                        e.trim_start_matches("Error during planning: ")
                    ))
                }
            })?;
            let schema: SchemaRef = Arc::new(df.schema().as_arrow().clone());
            Ok::<_, DataFusionError>((schema, df.collect().await?))
        };
        run.await.map_err(|e| self.explain_missing(e))
    }

    fn explain_missing(&self, e: DataFusionError) -> Error {
        let message = e.to_string();
        if message.contains("not found") {
            for info in sstg_tables::catalog() {
                let quoted = [format!("'{}'", info.name), format!("'datafusion.public.{}'", info.name)];
                let registered = self.tables.iter().any(|t| t.name == info.name);
                if !registered && quoted.iter().any(|q| message.contains(q.as_str())) {
                    return Error::MissingTable {
                        table: info.name.to_owned(),
                        made_by: info.made_by,
                        run: self.run.as_ref().map_or_else(
                            || "no run is open (pass --run DIR)".to_owned(),
                            |r| format!("run {} has no {} table", r.display(), info.name),
                        ),
                        query_error: message,
                    };
                }
            }
        }
        Error::DataFusion(e)
    }
}

/// The registered schema with each field's description from the catalogue (the partition column included).
fn with_descriptions(schema: &SchemaRef, info: &sstg_tables::TableInfo) -> SchemaRef {
    let fields: Vec<arrow::datatypes::Field> = schema
        .fields()
        .iter()
        .map(|f| {
            let doc =
                info.columns.iter().find(|c| c.name == f.name()).map(|c| c.description.clone()).unwrap_or_default();
            let mut metadata = f.metadata().clone();
            metadata.insert(sstg_tables::table::META_DESCRIPTION.to_owned(), doc);
            f.as_ref().clone().with_metadata(metadata)
        })
        .collect();
    Arc::new(arrow::datatypes::Schema::new_with_metadata(fields, schema.metadata().clone()))
}
