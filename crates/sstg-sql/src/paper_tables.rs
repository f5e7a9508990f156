//! The paper's tables as SQL files (`pipelines/tables/*.sql`, embedded at build time), and their rendering as
//! Markdown, LaTeX (booktabs, like the paper) or CSV. Each file starts with `-- title:`, `-- protocol:` and
//! `-- needs:` lines; the query runs unchanged on any run, so a parameter change or a new detector gives new
//! tables with no new code.

use std::fmt::Write as _;

use arrow::array::{Array, RecordBatch};
use arrow::util::display::{ArrayFormatter, FormatOptions};

use crate::error::Result;
use crate::session::Session;

/// One paper table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PaperTable {
    /// Short name (the file stem), e.g. `table6_topk`.
    pub name: String,
    /// The caption.
    pub title: String,
    /// Which protocol and measures it uses.
    pub protocol: String,
    /// The run tables it reads.
    pub needs: Vec<String>,
    /// The query.
    pub sql: String,
}

impl PaperTable {
    /// The table `name` whose query is `sql`, its caption and inputs read from the `-- title:`, `-- protocol:` and
    /// `-- needs:` lines.
    pub fn parse(name: &str, sql: &str) -> Self {
        Self {
            name: name.to_owned(),
            title: header(sql, "title"),
            protocol: header(sql, "protocol"),
            needs: header(sql, "needs").split(',').map(|s| s.trim().to_owned()).filter(|s| !s.is_empty()).collect(),
            sql: sql.to_owned(),
        }
    }
}

const FILES: &[(&str, &str)] = &[
    ("table3_coverage", include_str!("../../../pipelines/tables/table3_coverage.sql")),
    ("table4_ablation", include_str!("../../../pipelines/tables/table4_ablation.sql")),
    ("table5_controls", include_str!("../../../pipelines/tables/table5_controls.sql")),
    ("table5_controls_ci", include_str!("../../../pipelines/tables/table5_controls_ci.sql")),
    ("table6_topk", include_str!("../../../pipelines/tables/table6_topk.sql")),
    ("s2_target_view", include_str!("../../../pipelines/tables/s2_target_view.sql")),
    ("s3_topology", include_str!("../../../pipelines/tables/s3_topology.sql")),
    ("s4_requests", include_str!("../../../pipelines/tables/s4_requests.sql")),
    ("s5_independent", include_str!("../../../pipelines/tables/s5_independent.sql")),
    ("s6_category", include_str!("../../../pipelines/tables/s6_category.sql")),
    ("s7_paired", include_str!("../../../pipelines/tables/s7_paired.sql")),
    ("s8_density", include_str!("../../../pipelines/tables/s8_density.sql")),
    ("s9_separation", include_str!("../../../pipelines/tables/s9_separation.sql")),
    ("s10_arrival", include_str!("../../../pipelines/tables/s10_arrival.sql")),
    ("s11_corruption", include_str!("../../../pipelines/tables/s11_corruption.sql")),
    ("m1_maintenance", include_str!("../../../pipelines/tables/m1_maintenance.sql")),
];

fn header(sql: &str, key: &str) -> String {
    sql.lines().find_map(|l| l.strip_prefix(&format!("-- {key}:"))).map(|s| s.trim().to_owned()).unwrap_or_default()
}

/// Every paper table, in the paper's order.
pub fn all() -> Vec<PaperTable> {
    FILES.iter().map(|(name, sql)| PaperTable::parse(name, sql)).collect()
}

/// Why `table` cannot be made from the tables `have`: e.g. "s10_arrival: the run has no verdicts (made by
/// verify)"; `None` when it can.
pub fn missing_inputs(table: &PaperTable, have: &[String]) -> Option<String> {
    let missing: Vec<String> = table
        .needs
        .iter()
        .filter(|n| !have.contains(n))
        .map(|m| format!("{m} (made by {})", sstg_tables::lookup(m).map_or("?", |i| i.made_by)))
        .collect();
    (!missing.is_empty()).then(|| format!("{}: the run has no {}", table.name, missing.join(", ")))
}

/// What [`write_all`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Written {
    /// Files written.
    pub files: usize,
    /// Why each table not rendered was skipped.
    pub skipped: Vec<String>,
    /// Queries run.
    pub ran: usize,
    /// Queries whose result was kept from an earlier run on the same inputs.
    pub kept: usize,
}

/// Where each query's result is kept between runs, and what a table's content is: the pipeline's tables stage
/// keeps them in a side cache of its cache (`sstg_core::store`, `CACHE/tables-queries`), so a run in which one
/// query's text or one of its tables changed runs that query alone, and a run that only asks for another format
/// runs none.
pub struct Kept<'a> {
    /// The results kept ([`Kept::store`] makes one in a directory).
    pub store: sstg_core::store::Store,
    /// A table's content digest, when it is known; a query that reads a table without one is always run.
    pub digest: &'a (dyn Fn(&str) -> Option<String> + Sync),
}

/// Bumped whenever a kept result could differ from what the query gives today for the same text and inputs
/// (the cell formatting, or the statistics functions the queries call).
const KEPT_FORMAT: &str = "sstg paper table grid 2";

impl Kept<'_> {
    /// The store of query results in `dir`.
    pub fn store(dir: &std::path::Path) -> sstg_core::store::Store {
        sstg_core::store::Store::at(dir, KEPT_FORMAT, "json")
    }

    /// The name `table`'s result is kept under: the key of its name, its query and the name and digest of every
    /// table the query reads (`reads`, from its plan, not its `-- needs:` line, so a query that reads a table it
    /// does not declare is still keyed by it); `None` when a table it reads has no digest.
    fn name(&self, table: &PaperTable, reads: &crate::session::Columns) -> Option<String> {
        let mut parts = vec![table.name.clone(), table.sql.clone()];
        for read in reads.keys() {
            parts.push(read.clone());
            parts.push((self.digest)(read)?);
        }
        Some(self.store.key(&parts))
    }

    /// The grid kept under `name`, if one reads back whole (a file that does not is run again and rewritten).
    fn get(&self, name: &str) -> Option<Grid> {
        let grid: Grid = serde_json::from_slice(&self.store.get(name)?).ok()?;
        grid.1.iter().all(|r| r.len() == grid.0.len()).then_some(grid)
    }

    /// Keeps `grid` under `name` (atomically; a failure is said, and only means the query runs again next time).
    fn put(&self, name: &str, grid: &Grid) {
        let kept =
            serde_json::to_vec(grid).map_err(std::io::Error::other).and_then(|bytes| self.store.put(name, &bytes));
        if let Err(e) = kept {
            eprintln!("tables: keeping a query's result in {}: {e}", self.store.path(name).display());
        }
    }
}

/// Renders every table of `tables` that the session's run can make into `dir/<name>.<ext>` for each
/// `(style, ext)` (each query runs at most once; each file is written through a temporary file and a rename).
/// With `kept`, a query whose text and inputs are those of an earlier run is not run again.
pub async fn write_all(
    session: &Session,
    dir: &std::path::Path,
    styles: &[(Style, &str)],
    tables: &[PaperTable],
    kept: Option<&Kept<'_>>,
) -> Result<Written> {
    let have: Vec<String> = session.tables().iter().map(|t| t.name.clone()).collect();
    let mut done = Written::default();
    let mut runnable = Vec::new();
    for t in tables {
        match missing_inputs(t, &have) {
            Some(why) => done.skipped.push(why),
            None => runnable.push(t),
        }
    }
    let (grids, ran, kept_n) = results(session, &runnable, kept).await?;
    done.kept = kept_n;
    done.ran = ran;
    // The files, in the paper's order.
    for (t, grid) in runnable.iter().zip(grids) {
        for (style, ext) in styles {
            let text = render(t, &grid, *style);
            let path = dir.join(format!("{}.{ext}", t.name));
            sstg_core::fsx::write_atomic(&path, text.as_bytes())
                .map_err(|source| crate::error::Error::Io { path: path.clone(), source })?;
            done.files += 1;
        }
    }
    Ok(done)
}

/// The result of each of `runnable` (in their order), each run on `session` unless `kept` holds it, with how many
/// ran and how many were kept. The tables stage writes them; the figures stage draws from them, so a chart after
/// the tables stage runs no query (both key their results alike).
pub async fn results(
    session: &Session,
    runnable: &[&PaperTable],
    kept: Option<&Kept<'_>>,
) -> Result<(Vec<Grid>, usize, usize)> {
    // What each query reads (planned once), and its kept result or the name to keep it under once it has run.
    let mut reads = Vec::with_capacity(runnable.len());
    for t in runnable {
        reads.push(session.columns_read(&t.sql).await?);
    }
    let mut grids: Vec<Option<Grid>> = vec![None; runnable.len()];
    let mut names: Vec<Option<String>> = vec![None; runnable.len()];
    if let Some(kept) = kept {
        for (i, t) in runnable.iter().enumerate() {
            names[i] = kept.name(t, &reads[i]);
            grids[i] = names[i].as_deref().and_then(|n| kept.get(n));
        }
    }
    let kept_n = grids.iter().flatten().count();
    let mut ran = 0;
    // Every table a query to run reads is read once, into memory (only the columns those queries use); the
    // queries then run at once (DataFusion interleaves them on the runtime's threads).
    let to_run: Vec<usize> = (0..runnable.len()).filter(|i| grids[*i].is_none()).collect();
    let mut used = crate::session::Columns::new();
    for &i in &to_run {
        for (table, columns) in &reads[i] {
            used.entry(table.clone()).or_default().extend(columns.iter().cloned());
        }
    }
    session.hold_columns(&used).await?;
    let mut set = tokio::task::JoinSet::new();
    for &i in &to_run {
        let (session, t) = (session.clone(), (*runnable[i]).clone());
        set.spawn(async move { (i, grid(&session, &t).await) });
    }
    while let Some(finished) = set.join_next().await {
        let (i, g) = finished.map_err(|e| datafusion::error::DataFusionError::External(Box::new(e)))?;
        let g = g?;
        if let (Some(kept), Some(name)) = (kept, &names[i]) {
            kept.put(name, &g);
        }
        grids[i] = Some(g);
        ran += 1;
    }
    // Every query either was kept or ran (a failure returned above), so none is missing.
    Ok((grids.into_iter().flatten().collect(), ran, kept_n))
}

sstg_tables::vocabulary_enum! {
    /// A format the paper tables are written in (`outputs.tables`, `sstg tables --format`).
    pub enum Format {
        /// Markdown (terminal and reports).
        Md = "md",
        /// LaTeX with booktabs, like the paper.
        Tex = "tex",
        /// CSV with a header row.
        Csv = "csv",
    }
}

impl Format {
    /// How it is rendered.
    pub fn style(self) -> Style {
        match self {
            Self::Md => Style::Markdown,
            Self::Tex => Style::Latex,
            Self::Csv => Style::Csv,
        }
    }
}

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A Markdown table with the caption above.
    Markdown,
    /// A LaTeX `table` with booktabs rules.
    Latex,
    /// CSV with a header row.
    Csv,
}

/// A table's header and cells as text (NULL as an en dash).
pub type Grid = (Vec<String>, Vec<Vec<String>>);

/// Runs `table` on `session`.
pub async fn grid(session: &Session, table: &PaperTable) -> Result<Grid> {
    let (schema, batches) = session.sql_with_schema(&table.sql).await?;
    let head = schema.fields().iter().map(|f| f.name().clone()).collect();
    Ok((head, cells(&batches)))
}

fn cells(batches: &[RecordBatch]) -> Vec<Vec<String>> {
    let opts = FormatOptions::default();
    let mut rows = Vec::new();
    for b in batches {
        let fmts: Vec<_> = b.columns().iter().map(|c| (c, ArrayFormatter::try_new(c.as_ref(), &opts).ok())).collect();
        for r in 0..b.num_rows() {
            rows.push(
                fmts.iter()
                    .map(|(c, f)| {
                        if c.is_null(r) {
                            "–".to_owned()
                        } else {
                            f.as_ref().map_or_else(String::new, |f| f.value(r).to_string())
                        }
                    })
                    .collect(),
            );
        }
    }
    rows
}

fn latex_escape(s: &str) -> String {
    s.replace('\\', "\\textbackslash{}")
        .replace('&', "\\&")
        .replace('%', "\\%")
        .replace('_', "\\_")
        .replace('#', "\\#")
        .replace('^', "\\^{}")
        .replace('Δ', "$\\Delta$")
        .replace('–', "--")
}

fn numeric(s: &str) -> bool {
    s.parse::<f64>().is_ok() || s == "–"
}

/// Renders a grid.
pub fn render(table: &PaperTable, grid: &Grid, style: Style) -> String {
    let (head, rows) = grid;
    match style {
        Style::Markdown => {
            let mut s = format!("**{}**  \n_{}_\n\n| {} |\n|", table.title, table.protocol, head.join(" | "));
            for (i, _) in head.iter().enumerate() {
                let right = !rows.is_empty() && rows.iter().all(|r| numeric(&r[i]));
                s.push_str(if right { "---:|" } else { "---|" });
            }
            s.push('\n');
            for r in rows {
                let _ = writeln!(s, "| {} |", r.join(" | "));
            }
            s
        }
        Style::Latex => {
            let align: String = (0..head.len())
                .map(|i| if !rows.is_empty() && rows.iter().all(|r| numeric(&r[i])) { 'r' } else { 'l' })
                .collect();
            let mut s = format!(
                "\\begin{{table}}[t]\n\\centering\n\\caption{{{} Protocol: {}.}}\n\\label{{tab:{}}}\n\\begin{{tabular}}{{{align}}}\n\\toprule\n{} \\\\\n\\midrule\n",
                latex_escape(&table.title),
                latex_escape(&table.protocol),
                table.name,
                head.iter().map(|h| latex_escape(h)).collect::<Vec<_>>().join(" & ")
            );
            for r in rows {
                let _ = writeln!(s, "{} \\\\", r.iter().map(|c| latex_escape(c)).collect::<Vec<_>>().join(" & "));
            }
            s.push_str("\\bottomrule\n\\end{tabular}\n\\end{table}\n");
            s
        }
        Style::Csv => {
            let quote = |c: &str| {
                if c.contains([',', '"', '\n']) { format!("\"{}\"", c.replace('"', "\"\"")) } else { c.to_owned() }
            };
            let mut s = head.iter().map(|h| quote(h)).collect::<Vec<_>>().join(",") + "\n";
            for r in rows {
                let line: Vec<String> = r.iter().map(|c| if c == "–" { String::new() } else { quote(c) }).collect();
                s.push_str(&(line.join(",") + "\n"));
            }
            s
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_has_its_header() {
        for t in all() {
            assert!(!t.title.is_empty() && !t.protocol.is_empty() && !t.needs.is_empty(), "{}", t.name);
        }
    }

    #[test]
    fn renders_three_ways() {
        let t = &all()[0];
        let g: Grid =
            (vec!["Policy".into(), "SR".into()], vec![vec!["a_b".into(), "0.9".into()], vec!["c".into(), "–".into()]]);
        let md = render(t, &g, Style::Markdown);
        assert!(md.contains("| Policy | SR |\n|---|---:|\n| a_b | 0.9 |"), "{md}");
        let tex = render(t, &g, Style::Latex);
        assert!(
            tex.contains("\\toprule\nPolicy & SR \\\\\n\\midrule\na\\_b & 0.9 \\\\\nc & -- \\\\\n\\bottomrule"),
            "{tex}"
        );
        assert_eq!(render(t, &g, Style::Csv), "Policy,SR\na_b,0.9\nc,\n");
    }
}
