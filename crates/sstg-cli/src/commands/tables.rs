//! `sstg tables`: every paper table of a run, as Markdown, LaTeX or CSV.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;
use clap::builder::TypedValueParser as _;
use sstg_sql::paper_tables::{self, Format};
use sstg_stage_api::paths;
use sstg_tables::vocab::Vocabulary;

/// The formats `--format` takes: the paper tables' own vocabulary (`outputs.tables` in a pipeline file).
fn formats() -> impl clap::builder::TypedValueParser<Value = Format> {
    clap::builder::PossibleValuesParser::new(<Format as Vocabulary>::VALUES).try_map(|s| s.parse::<Format>())
}

#[derive(Debug, Args)]
pub struct TablesArgs {
    /// The run directory.
    #[arg(long)]
    pub run: PathBuf,
    /// Output format.
    #[arg(long, default_value = "md", value_parser = formats())]
    pub format: Format,
    /// Write one file per table into this directory instead of printing.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only this table (e.g. table6_topk); `--list` shows the names.
    #[arg(long)]
    pub only: Option<String>,
    /// List the tables and what each needs, and exit.
    #[arg(long)]
    pub list: bool,
}

pub fn run(args: &TablesArgs) -> Result<ExitCode> {
    let all = paper_tables::all();
    if args.list {
        for t in &all {
            println!("{:<14} needs {:<45} {}", t.name, t.needs.join(", "), t.title);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let chosen: Vec<_> = match &args.only {
        Some(name) => {
            let t = all.iter().find(|t| t.name == *name).with_context(|| {
                format!(
                    "no table {name:?}; the tables are {}",
                    all.iter().map(|t| t.name.as_str()).collect::<Vec<_>>().join(", ")
                )
            })?;
            vec![t.clone()]
        }
        None => all.clone(),
    };
    let ext = args.format.as_str();
    // The pipeline's `tables` stage, through the registry: the chosen queries in the chosen format, written to
    // --out or to a scratch directory that is then printed.
    let sql: serde_json::Map<String, serde_json::Value> =
        chosen.iter().map(|t| (t.name.clone(), t.sql.clone().into())).collect();
    let set = [("formats", serde_json::json!([ext])), ("sql", sql.into())];
    let printed = tempfile::tempdir().context("creating a scratch directory")?;
    let dir = args.out.clone().unwrap_or_else(|| printed.path().join("tables"));
    let given = crate::commands::stage::Given { run: Some(args.run.clone()), ..Default::default() };
    let report = crate::commands::stage::run_into("tables", &set, &given, (paths::TABLES, &dir))
        .with_context(|| format!("rendering the tables of run {}", args.run.display()))?;
    if args.only.is_some()
        && let Some(why) = report.notes.first()
    {
        bail!("{}; run those stages first", why.trim_start_matches("skipped "));
    }
    let mut written = 0;
    for t in &chosen {
        let path = dir.join(format!("{}.{ext}", t.name));
        if !path.exists() {
            continue;
        }
        if args.out.is_none() {
            let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
            println!("{text}");
        }
        written += 1;
    }
    for n in &report.notes {
        eprintln!("{n}");
    }
    if let Some(dir) = &args.out {
        eprintln!("wrote {written} tables to {}", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}
