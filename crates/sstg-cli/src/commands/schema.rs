//! `sstg schema`: export, show and sample the table schemas.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum SchemaCommand {
    /// Write schemas/tables/<table>.json and schemas/README.md from the code.
    ///
    /// A test fails when the committed copies and the code disagree; run this after changing a table.
    Export {
        /// Directory to write into.
        #[arg(long, default_value = "schemas")]
        out: PathBuf,
    },
    /// List the tables, or show one table's columns, types and meanings.
    Show {
        /// Table name (omit to list every table).
        table: Option<String>,
    },
    /// Write a small example run with every table (two scenes), to try `sstg sql --run` on.
    Sample {
        /// Directory to write the tables into (created; must be empty or absent).
        #[arg(long)]
        out: PathBuf,
        /// Write the paper-tables fixture instead (every variant the paper tables read, hand-countable values;
        /// `sstg tables --run DIR` renders all of them).
        #[arg(long)]
        tables_fixture: bool,
    },
}

pub fn run(cmd: &SchemaCommand) -> Result<ExitCode> {
    match cmd {
        SchemaCommand::Export { out } => {
            let written =
                sstg_tables::export::write(out).with_context(|| format!("writing schemas to {}", out.display()))?;
            println!("wrote {} files under {}", written.len(), out.display());
        }
        SchemaCommand::Show { table: None } => {
            println!("{:<16} {:>7}  {:<10} {:<44} description", "table", "version", "made by", "key");
            for t in sstg_tables::catalog() {
                println!(
                    "{:<16} {:>7}  {:<10} {:<44} {}",
                    t.name,
                    t.version,
                    t.made_by,
                    t.key.join(", "),
                    t.description
                );
            }
        }
        SchemaCommand::Show { table: Some(name) } => {
            let Some(t) = sstg_tables::lookup(name) else {
                let names: Vec<&str> = sstg_tables::catalog().iter().map(|t| t.name).collect();
                bail!("no table named {name:?}; the tables are: {}", names.join(", "));
            };
            println!("{} (schema version {}, made by {}): {}", t.name, t.version, t.made_by, t.description);
            println!("key / sort order: {}", t.key.join(", "));
            if t.partitioned {
                println!("partitioned by scene_id: {}/scene_id=<scene>/part-0.parquet", t.name);
            }
            println!();
            for c in &t.columns {
                let values = c.values.map(|v| format!(" One of: {}.", v.join(", "))).unwrap_or_default();
                println!(
                    "  {:<28} {:<8} {}{}{values}",
                    c.name,
                    c.data_type.to_string(),
                    if c.nullable { "(nullable) " } else { "" },
                    c.description
                );
            }
        }
        SchemaCommand::Sample { out, tables_fixture } => {
            if out.exists()
                && std::fs::read_dir(out).with_context(|| format!("reading {}", out.display()))?.next().is_some()
            {
                bail!("{} exists and is not empty; choose a new directory", out.display());
            }
            std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
            if *tables_fixture {
                sstg_tables::sample::write_tables_fixture(out)
            } else {
                sstg_tables::sample::write_sample_run(out)
            }
            .with_context(|| format!("writing the sample run to {}", out.display()))?;
            println!("wrote the sample run ({} tables, 2 scenes) to {}", sstg_tables::catalog().len(), out.display());
            println!(
                "try: sstg sql --run {} \"SELECT variant, avg(spl) FROM outcomes GROUP BY variant\"",
                out.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
