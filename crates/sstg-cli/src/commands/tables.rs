//! `sstg tables`: every paper table of a run, as Markdown, LaTeX or CSV.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use sstg_sql::Session;
use sstg_sql::paper_tables::{self, Style};

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TableFormat {
    /// Markdown (terminal and reports).
    Md,
    /// LaTeX with booktabs, like the paper.
    Tex,
    /// CSV.
    Csv,
}

#[derive(Debug, Args)]
pub struct TablesArgs {
    /// The run directory.
    #[arg(long)]
    pub run: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value = "md")]
    pub format: TableFormat,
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
    let (style, ext) = match args.format {
        TableFormat::Md => (Style::Markdown, "md"),
        TableFormat::Tex => (Style::Latex, "tex"),
        TableFormat::Csv => (Style::Csv, "csv"),
    };
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting the async runtime")?;
    rt.block_on(async {
        let session = Session::open_run(&args.run).with_context(|| format!("opening run {}", args.run.display()))?;
        let have: Vec<String> = session.tables().iter().map(|t| t.name.clone()).collect();
        let mut written = 0;
        let mut skipped = Vec::new();
        if let Some(dir) = &args.out {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        for t in &chosen {
            if let Some(why) = paper_tables::missing_inputs(t, &have) {
                if args.only.is_some() {
                    bail!("{why}; run those stages first");
                }
                skipped.push(why);
                continue;
            }
            let grid = paper_tables::grid(&session, t).await.with_context(|| format!("table {}", t.name))?;
            let text = paper_tables::render(t, &grid, style);
            match &args.out {
                Some(dir) => {
                    let path = dir.join(format!("{}.{ext}", t.name));
                    sstg_core::fsx::write_atomic(&path, text.as_bytes())
                        .with_context(|| format!("writing {}", path.display()))?;
                }
                None => println!("{text}"),
            }
            written += 1;
        }
        for s in &skipped {
            eprintln!("skipped {s}");
        }
        if let Some(dir) = &args.out {
            eprintln!("wrote {written} tables to {}", dir.display());
        }
        Ok(ExitCode::SUCCESS)
    })
}
