//! `sstg figures`: the paper's figures of a run (PNG and SVG), by the pipeline's `figures` stage.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use sstg_stage_api::paths;

#[derive(Debug, Args)]
pub struct FiguresArgs {
    /// The run directory.
    #[arg(long)]
    pub run: PathBuf,
    /// Output directory (one .png and one .svg per figure).
    #[arg(long)]
    pub out: PathBuf,
    /// Navigable space for the semantic maps (default: what the run recorded).
    #[arg(long)]
    pub nav: Option<String>,
}

pub fn run(args: &FiguresArgs) -> Result<ExitCode> {
    // The maps' navigable space: --nav, else what the run recorded.
    let given = crate::commands::stage::Given {
        input: args.run.clone(),
        run: Some(args.run.clone()),
        nav: args.nav.clone(),
        space_optional: true,
        ..Default::default()
    };
    let report = crate::commands::stage::run_into("figures", &[], &given, (paths::FIGURES, &args.out))
        .with_context(|| format!("drawing the figures of run {}", args.run.display()))?;
    for n in &report.notes {
        eprintln!("note: {n}");
    }
    println!("wrote {} as PNG and SVG to {}", report.summary, args.out.display());
    Ok(ExitCode::SUCCESS)
}
