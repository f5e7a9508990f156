//! `tables`: the paper tables of a run, rendered by their SQL (`pipelines/tables/*.sql`) in each format asked.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sstg_stage_api::{Ctx, Input, Kind, Port, Report, Stage, io, paths};

use crate::error::{Error, Result};

/// `tables`' parameters: the formats, and the SQL of every paper table (so editing a query re-renders).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TablesParams {
    /// The formats to write.
    pub formats: Vec<crate::paper_tables::Format>,
    /// Table name → its SQL.
    pub sql: BTreeMap<String, String>,
}

impl TablesParams {
    /// The paper tables in `formats`.
    pub fn new(formats: &[crate::paper_tables::Format]) -> Self {
        let sql = crate::paper_tables::all().into_iter().map(|t| (t.name, t.sql)).collect();
        Self { formats: formats.to_vec(), sql }
    }

    /// Only the tables whose names start with one of `prefixes` (a maintenance run renders Table M1 alone).
    #[must_use]
    pub fn only(mut self, prefixes: &[&str]) -> Self {
        self.sql.retain(|name, _| prefixes.iter().any(|p| name.starts_with(p)));
        self
    }
}

/// The directory of the stage cache that keeps bootstrap intervals between runs.
pub const INTERVALS_DIR: &str = "intervals";

/// The directory of the stage cache that keeps each paper table's query result between runs.
pub const QUERIES_DIR: &str = "tables-queries";

/// The digest of the exposed table `table` from its parts' digests (`<table>#0`, `<table>#1`, …, in part order);
/// `None` when it has no part among `digests`.
fn table_digest(digests: &BTreeMap<String, String>, table: &str) -> Option<String> {
    let parts: Vec<&str> = (0..).map_while(|i| digests.get(&format!("{table}#{i}")).map(String::as_str)).collect();
    (!parts.is_empty()).then(|| parts.join(" "))
}

/// Runs `f` with what the paper tables' queries compute kept beside the stage cache, when the runner keeps caches
/// (`ctx.answers`): each query's result, keyed by its text and the digests of the tables it reads (every part of
/// an exposed table, `<table>#<part>`, is an input of the stages that query), so a run in which one query or one
/// table changed runs only the queries that see the change; and the bootstrap intervals
/// (`crate::functions::keep_intervals_in`), so only those whose rows changed are redrawn. The tables stage and the
/// figures stage keep theirs alike, so a chart drawn after the tables stage runs no query.
pub fn with_kept<T>(ctx: &Ctx<'_>, f: impl FnOnce(Option<&crate::paper_tables::Kept<'_>>) -> T) -> T {
    let digest = |table: &str| table_digest(&ctx.digests, table);
    let kept = ctx.answers.as_ref().map(|root| crate::paper_tables::Kept {
        store: crate::paper_tables::Kept::store(&root.join(QUERIES_DIR)),
        digest: &digest,
    });
    crate::functions::keep_intervals_in(ctx.answers.as_ref().map(|root| root.join(INTERVALS_DIR)));
    let out = f(kept.as_ref());
    crate::functions::keep_intervals_in(None);
    out
}

/// Renders the paper tables of the run being assembled.
pub struct Tables;

impl Stage for Tables {
    type Params = TablesParams;
    type Error = Error;
    const NAME: &'static str = "tables";
    // 2: runs `sql` as given (was: the embedded query of the same name), reports the queries run and kept.
    // 3: the table parts it reads are a declared family (`*#*`), not appended by the DAG (the same bytes).
    const VERSION: u32 = 3;
    const ABOUT: &'static str = "The paper tables of the run (md, tex, csv)";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::TABLES)];
    const NAV: bool = false;
    const KIND: Kind = Kind::Command("sstg tables");

    fn inputs(_: &TablesParams) -> Result<Vec<Input>> {
        // The run directory, and every part of every table it shows (`<table>#<part>`), so the key changes with
        // them and each query is kept under the digests of the tables it reads.
        Ok(vec![Input::path(paths::RUN), Input::family("*#*")])
    }

    fn run(p: &TablesParams, ctx: &Ctx<'_>) -> Result<Report> {
        let run = ctx.path(paths::RUN)?;
        let out = ctx.output(paths::TABLES);
        std::fs::create_dir_all(&out).map_err(io("creating", &out))?;
        let rt = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .map_err(io("starting the async runtime", Path::new(".")))?;
        let styles: Vec<(crate::paper_tables::Style, &str)> =
            p.formats.iter().map(|f| (f.style(), f.as_str())).collect();
        let tables: Vec<crate::paper_tables::PaperTable> =
            p.sql.iter().map(|(name, sql)| crate::paper_tables::PaperTable::parse(name, sql)).collect();
        let rendered = with_kept(ctx, |kept| {
            rt.block_on(async {
                let session = crate::Session::open_run(run)?;
                crate::paper_tables::write_all(&session, &out, &styles, &tables, kept).await
            })
        });
        let done = rendered?;
        let written = done.files;
        let mut r = Report::default();
        r.figure("files", written);
        r.notes.extend(done.skipped.iter().map(|why| format!("skipped {why}")));
        r.figure("skipped", done.skipped);
        r.figure("queries_run", done.ran);
        r.figure("queries_kept", done.kept);
        r.summary = format!("tables: {written} files");
        Ok(r)
    }
}
