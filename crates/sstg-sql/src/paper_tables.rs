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
    pub name: &'static str,
    /// The caption.
    pub title: String,
    /// Which protocol and measures it uses.
    pub protocol: String,
    /// The run tables it reads.
    pub needs: Vec<String>,
    /// The query.
    pub sql: &'static str,
}

const FILES: &[(&str, &str)] = &[
    ("table3_coverage", include_str!("../../../pipelines/tables/table3_coverage.sql")),
    ("table4_ablation", include_str!("../../../pipelines/tables/table4_ablation.sql")),
    ("table5_controls", include_str!("../../../pipelines/tables/table5_controls.sql")),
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
    FILES
        .iter()
        .map(|(name, sql)| PaperTable {
            name,
            title: header(sql, "title"),
            protocol: header(sql, "protocol"),
            needs: header(sql, "needs").split(',').map(|s| s.trim().to_owned()).filter(|s| !s.is_empty()).collect(),
            sql,
        })
        .collect()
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

/// Renders every paper table named in `names` that the session's run can make into `dir/<name>.<ext>` for each
/// `(style, ext)` (each query runs once; each file is written through a temporary file and a rename). Returns
/// how many files were written and why the other tables were skipped.
pub async fn write_all(
    session: &Session,
    dir: &std::path::Path,
    styles: &[(Style, &str)],
    names: &[&str],
) -> Result<(usize, Vec<String>)> {
    let have: Vec<String> = session.tables().iter().map(|t| t.name.clone()).collect();
    let (mut written, mut skipped) = (0, Vec::new());
    let mut runnable = Vec::new();
    for t in all().into_iter().filter(|t| names.contains(&t.name)) {
        match missing_inputs(&t, &have) {
            Some(why) => skipped.push(why),
            None => runnable.push(t),
        }
    }
    // Every table a query reads is read once, into memory (only the columns the queries use); the queries then
    // run at once (DataFusion interleaves them on the runtime's threads); the files are written in the paper's
    // order.
    let sql: Vec<&str> = runnable.iter().map(|t| t.sql).collect();
    session.hold_in_memory(&sql).await?;
    let mut set = tokio::task::JoinSet::new();
    for (i, t) in runnable.iter().enumerate() {
        let (session, t) = (session.clone(), t.clone());
        set.spawn(async move { (i, grid(&session, &t).await) });
    }
    let mut grids: Vec<Option<Grid>> = vec![None; runnable.len()];
    while let Some(done) = set.join_next().await {
        let (i, g) = done.map_err(|e| datafusion::error::DataFusionError::External(Box::new(e)))?;
        grids[i] = Some(g?);
    }
    for (t, grid) in runnable.iter().zip(grids) {
        let Some(grid) = grid else { continue };
        for (style, ext) in styles {
            let text = render(t, &grid, *style);
            let path = dir.join(format!("{}.{ext}", t.name));
            sstg_core::fsx::write_atomic(&path, text.as_bytes())
                .map_err(|source| crate::error::Error::Io { path: path.clone(), source })?;
            written += 1;
        }
    }
    Ok((written, skipped))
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
    let (schema, batches) = session.sql_with_schema(table.sql).await?;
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
