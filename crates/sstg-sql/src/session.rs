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

/// The longest statement a session plans, bytes: a paper table's query is a few kilobytes, and planning time and
/// stack grow with a statement's size.
pub const MAX_STATEMENT_BYTES: usize = 64 << 10;

/// The most operators (arithmetic, comparison, `AND`/`OR`, `UNION`, `CASE` arms, …) a statement may have: the
/// planner's time grows faster than linearly with them (a 10,000-term sum plans for minutes), and planning cannot
/// be interrupted. The paper's queries have a few hundred at most.
pub const MAX_OPERATORS: usize = 1_000;

/// The deepest nesting of parentheses a statement may have.
pub const MAX_NESTING: usize = 128;

/// The memory a session's queries may hold at once, by default (`Session::with_memory_limit`): sorts, joins and
/// aggregations past it fail with DataFusion's "resources exhausted" instead of taking the machine.
pub const DEFAULT_MEMORY_LIMIT: usize = 4 << 30;

/// The settings `SET` may change, each with the values it accepts: output formatting and batch sizes, nothing
/// that lets a statement take the machine (10⁸ target partitions) or change what a run's tables mean.
const SETTABLE: &[(&str, Option<(u64, u64)>)] = &[
    ("datafusion.execution.batch_size", Some((1, 1 << 20))),
    ("datafusion.execution.target_partitions", Some((1, 64))),
    ("datafusion.execution.time_zone", None),
    ("datafusion.sql_parser.enable_ident_normalization", None),
    ("datafusion.explain.format", None),
    ("datafusion.explain.show_statistics", None),
    ("datafusion.explain.show_schema", None),
    ("datafusion.format.null", None),
    ("datafusion.format.date_format", None),
    ("datafusion.format.datetime_format", None),
    ("datafusion.format.timestamp_format", None),
];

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
        Self::with_memory_limit(DEFAULT_MEMORY_LIMIT)
    }

    /// A session whose queries may hold at most `bytes` at once.
    pub fn with_memory_limit(bytes: usize) -> Self {
        // Identifiers stay case-sensitive as written; results are deterministic across runs.
        let config = SessionConfig::new().with_information_schema(true);
        let runtime = datafusion::execution::runtime_env::RuntimeEnvBuilder::new()
            .with_memory_limit(bytes, 1.0)
            .build_arc()
            .unwrap_or_else(|_| Arc::new(datafusion::execution::runtime_env::RuntimeEnv::default()));
        let ctx = SessionContext::new_with_config_rt(config, runtime);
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
        let (schema, mut stream) = self.sql_stream(query).await?;
        let mut batches = Vec::new();
        while let Some(b) = next_batch(&mut stream).await.transpose()? {
            batches.push(b);
        }
        Ok((schema, batches))
    }

    /// Runs one SQL statement and returns its result schema and its batches as they come, so a large result
    /// never has to be held whole.
    pub async fn sql_stream(
        &self,
        query: &str,
    ) -> Result<(SchemaRef, datafusion::execution::SendableRecordBatchStream)> {
        let df = self.plan(query).await?;
        let schema: SchemaRef = Arc::new(df.schema().as_arrow().clone());
        let task = Arc::new(df.task_ctx());
        let plan = df.create_physical_plan().await.map_err(|e| self.explain_missing(e))?;
        let plan = crate::recursion::cap(plan, crate::recursion::MAX_RECURSIVE_ROWS)?;
        let stream = datafusion::physical_plan::execute_stream(plan, task).map_err(|e| self.explain_missing(e))?;
        Ok((schema, stream))
    }

    /// Plans one statement within the session's limits: its length, read-only unless writable, and `SET` only
    /// of [`SETTABLE`] keys within their ranges.
    async fn plan(&self, query: &str) -> Result<datafusion::dataframe::DataFrame> {
        if query.len() > MAX_STATEMENT_BYTES {
            return Err(Error::DataFusion(DataFusionError::Plan(format!(
                "the statement is {} KiB; sstg sql plans statements of at most {} KiB",
                query.len() >> 10,
                MAX_STATEMENT_BYTES >> 10
            ))));
        }
        let (operators, nesting) = complexity(query);
        if operators > MAX_OPERATORS || nesting > MAX_NESTING {
            return Err(Error::DataFusion(DataFusionError::Plan(format!(
                "the statement has {operators} operators and parentheses {nesting} deep; sstg sql plans statements of \
                 at most {MAX_OPERATORS} operators and {MAX_NESTING} levels (planning time grows faster than the \
                 statement)"
            ))));
        }
        let run = async {
            let options = datafusion::execution::context::SQLOptions::new()
                .with_allow_ddl(self.writable)
                .with_allow_dml(self.writable);
            let plan = self.ctx.state().create_logical_plan(query).await?;
            check_set(&plan)?;
            options.verify_plan(&plan).map_err(|e| {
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
            self.ctx.execute_logical_plan(plan).await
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

/// The operators of `query` (outside string literals, quoted names and comments) and its deepest parenthesis
/// nesting: symbols (`+ - * / % = < > | & ^ ,` runs count once) and the words `AND`, `OR`, `UNION`, `INTERSECT`,
/// `EXCEPT`, `WHEN`, `JOIN`.
pub fn complexity(query: &str) -> (usize, usize) {
    const WORDS: [&str; 7] = ["and", "or", "union", "intersect", "except", "when", "join"];
    let b = query.as_bytes();
    let (mut operators, mut depth, mut deepest, mut i) = (0usize, 0usize, 0usize, 0usize);
    let mut in_symbol = false;
    while i < b.len() {
        let c = b[i];
        match c {
            b'\'' | b'"' => {
                // A quoted literal or name ('' and "" escape themselves).
                i += 1;
                while i < b.len() && !(b[i] == c && b.get(i + 1) != Some(&c)) {
                    i += if b[i] == c { 2 } else { 1 };
                }
            }
            b'-' if b.get(i + 1) == Some(&b'-') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                in_symbol = false;
                continue;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                    i += 1;
                }
                i += 2;
                in_symbol = false;
                continue;
            }
            b'(' => {
                depth += 1;
                deepest = deepest.max(depth);
            }
            b')' => depth = depth.saturating_sub(1),
            _ if c.is_ascii_alphabetic() || c == b'_' => {
                let start = i;
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                    i += 1;
                }
                let word = &query[start..i];
                operators += usize::from(WORDS.iter().any(|w| word.eq_ignore_ascii_case(w)));
                in_symbol = false;
                continue;
            }
            _ => {}
        }
        let symbol = matches!(c, b'+' | b'-' | b'*' | b'/' | b'%' | b'=' | b'<' | b'>' | b'|' | b'&' | b'^' | b',');
        operators += usize::from(symbol && !in_symbol);
        in_symbol = symbol;
        i += 1;
    }
    (operators, deepest)
}

/// The next batch of a result stream, or `None` at its end.
pub async fn next_batch(stream: &mut datafusion::execution::SendableRecordBatchStream) -> Option<Result<RecordBatch>> {
    use futures::StreamExt as _;
    stream.next().await.map(|r| r.map_err(Error::DataFusion))
}

/// Refuses a `SET` of a key outside [`SETTABLE`], or of a value outside its range.
fn check_set(plan: &datafusion::logical_expr::LogicalPlan) -> std::result::Result<(), DataFusionError> {
    use datafusion::logical_expr::{LogicalPlan, Statement};
    let LogicalPlan::Statement(Statement::SetVariable(set)) = plan else { return Ok(()) };
    let key = set.variable.to_ascii_lowercase();
    let Some((_, range)) = SETTABLE.iter().find(|(k, _)| *k == key) else {
        let keys: Vec<&str> = SETTABLE.iter().map(|(k, _)| *k).collect();
        return Err(DataFusionError::Plan(format!("SET {}: sstg sql may set only {}", set.variable, keys.join(", "))));
    };
    if let Some((lo, hi)) = range {
        let ok = set.value.trim().parse::<u64>().is_ok_and(|v| (*lo..=*hi).contains(&v));
        if !ok {
            return Err(DataFusionError::Plan(format!(
                "SET {} = {}: expected a whole number from {lo} to {hi}",
                set.variable,
                set.value.chars().take(40).collect::<String>()
            )));
        }
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::complexity;

    #[test]
    fn complexity_counts_operators_and_nesting_outside_literals_and_comments() {
        assert_eq!(complexity("SELECT 1 + 2 * 3"), (2, 0));
        assert_eq!(complexity("SELECT a FROM t WHERE a >= 1 AND (b <> 'x + y -- z' OR c)"), (4, 1));
        assert_eq!(complexity("SELECT 1 -- a + b + c\n/* d * e */ + ((2))"), (1, 2));
        assert_eq!(complexity("SELECT \"a+b\", 'it''s + x' FROM t"), (1, 0));
        // Every paper table's query is far inside the limits.
        for t in crate::paper_tables::all() {
            let (ops, depth) = complexity(&t.sql);
            assert!(ops < super::MAX_OPERATORS / 4 && depth < super::MAX_NESTING / 4, "{}: {ops}, {depth}", t.name);
        }
    }
}
