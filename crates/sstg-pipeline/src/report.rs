//! `RUN/report.md`: the headline tables, what each stage kept and dropped, the timings, and links to every
//! output of the run.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::cache::write_atomic;
use crate::error::Result;
use crate::run::{Status, Summary, rows_line};

/// The report file.
pub const REPORT: &str = "report.md";

/// The tables shown in full at the top of the report (the rest are linked).
pub const HEADLINE: &[&str] = &["table4_ablation", "table6_topk", "table5_controls", "s4_requests"];

/// A rendered table of the run, if it was made.
pub fn table_md(run: &Path, name: &str) -> Option<String> {
    std::fs::read_to_string(run.join("tables").join(format!("{name}.md"))).ok()
}

fn counts(v: &Value) -> Option<String> {
    let m = v.as_object()?;
    (!m.is_empty()).then(|| m.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", "))
}

/// Writes `RUN/report.md`; `outputs` are other files of the run worth a link (figures, bags), relative to it.
pub fn write(summary: &Summary, outputs: &[(String, PathBuf)]) -> Result<PathBuf> {
    let run = &summary.run;
    let mut md = String::new();
    let name = run.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let _ = writeln!(md, "# Run `{name}`\n");
    let ran = summary.stages.iter().filter(|s| s.status == Status::Ran).count();
    let _ = writeln!(
        md,
        "{} stages: {ran} ran, {} came from the cache; {:.1} s in all. `run.lock` records every stage's cache key, \
         parameters and input digests.\n",
        summary.stages.len(),
        summary.stages.len() - ran,
        summary.seconds
    );
    for t in HEADLINE {
        if let Some(text) = table_md(run, t) {
            let _ = writeln!(md, "{}\n", text.trim_end());
        }
    }
    if let Ok(perception) = crate::perception::Perception::measure(run) {
        let _ = writeln!(
            md,
            "## Perception against the paper\n\nEach simulated model has one number fitted to a detection-level figure \
             below (Table S4's items per request); the category ordering of its misses follows Table S6, and its \
             other parameters are free, each listed with its source in ARCHITECTURE.md. Outcomes are measured, never \
             tuned. `sstg bench perception` measures these figures on any preset and profile.\n\n{}",
            perception.markdown(crate::perception::Perception::paper_row_of_run(run))
        );
    }
    let _ = writeln!(md, "## What each stage kept and dropped\n");
    for s in &summary.stages {
        let mut parts = Vec::new();
        for (k, v) in &s.report {
            if k.starts_with("rows.") || k == "notes" || k == "problem_examples" || k == "skipped" {
                continue;
            }
            match counts(v) {
                Some(c) => parts.push(format!("{k}: {c}")),
                None if v.is_number() => parts.push(format!("{k} {v}")),
                None => {}
            }
        }
        let rows = rows_line(&s.report);
        if let Some(r) = rows.strip_prefix("; ") {
            parts.insert(0, r.to_owned());
        }
        if parts.is_empty() {
            continue;
        }
        let _ = writeln!(md, "- **{}**: {}", s.id, parts.join("; "));
        if let Some(Value::Array(examples)) = s.report.get("problem_examples") {
            for e in examples.iter().filter_map(Value::as_str).take(5) {
                let _ = writeln!(md, "  - problem: {e}");
            }
        }
        if let Some(Value::Array(notes)) = s.report.get("notes") {
            for n in notes.iter().filter_map(Value::as_str).take(5) {
                let _ = writeln!(md, "  - note: {n}");
            }
        }
    }
    let _ = writeln!(
        md,
        "\n## Timings and memory\n\nPeak memory is the process's resident high-water mark while the stage was built \
         (what earlier stages still held included; `–` where it cannot be measured).\n\n\
         | stage | status | this run, s | when built, s | peak memory when built, MiB |\n|---|---|---|---|---:|"
    );
    for s in &summary.stages {
        let status = match s.status {
            Status::Ran => "ran",
            Status::Cached => "cached",
        };
        let _ = writeln!(
            md,
            "| {} | {status} | {:.2} | {:.2} | {} |",
            s.id,
            s.seconds,
            s.built_seconds,
            crate::memory::mib(s.built_peak_bytes)
        );
    }
    for p in &summary.phases {
        let _ = writeln!(md, "| ({}) | – | {:.2} | – | {} |", p.name, p.seconds, crate::memory::mib(p.peak_bytes));
    }
    let _ = writeln!(md, "\n## Outputs\n");
    let mut files: Vec<String> = std::fs::read_dir(run.join("tables"))
        .map(|d| d.filter_map(|e| Some(e.ok()?.file_name().to_string_lossy().into_owned())).collect())
        .unwrap_or_default();
    files.retain(|t| !t.starts_with('.'));
    files.sort();
    let mut by_table: Vec<(String, Vec<String>)> = Vec::new();
    for f in &files {
        let (stem, ext) = f.rsplit_once('.').unwrap_or((f.as_str(), ""));
        let link = format!("[{ext}](tables/{f})");
        match by_table.iter_mut().find(|(t, _)| t == stem) {
            Some((_, links)) => links.push(link),
            None => by_table.push((stem.to_owned(), vec![link])),
        }
    }
    if !by_table.is_empty() {
        let _ = writeln!(md, "- paper tables:");
        for (t, links) in &by_table {
            let _ = writeln!(md, "  - {t}: {}", links.join(", "));
        }
    }
    for (label, path) in outputs {
        let _ = writeln!(md, "- {label}: [{}]({})", path.display(), path.display());
    }
    let _ = writeln!(
        md,
        "- the run's tables, for `sstg sql --run {}`, polars or DuckDB: one directory per table",
        run.display()
    );
    let path = run.join(REPORT);
    write_atomic(&path, md.as_bytes())?;
    Ok(path)
}
