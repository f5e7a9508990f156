//! `sstg sql`: SQL over a run's tables.

use std::io::{BufRead, IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use sstg_sql::Session;

use crate::output::{Format, write_batches};

#[derive(Debug, Args)]
pub struct SqlArgs {
    /// Run directory whose tables to register (e.g. data/runs/minival). Without it only functions are available.
    #[arg(long)]
    run: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
    /// Allow statements that write (INSERT, COPY ... TO, CREATE TABLE/VIEW). Off by default: a run's tables are
    /// shared with the stage cache, and what `sstg nav` and later stages read must not change under them.
    #[arg(long)]
    writable: bool,
    /// The SQL to run. Omit to read statements from standard input.
    query: Option<String>,
}

pub fn run(args: &SqlArgs) -> Result<ExitCode> {
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting the async runtime")?;
    rt.block_on(async {
        let session = match &args.run {
            Some(dir) => Session::open_run(dir).with_context(|| format!("opening run {}", dir.display()))?,
            None => Session::new(),
        }
        .writable(args.writable);
        if let Some(query) = &args.query {
            run_statement(&session, query, args.format).await?;
            return Ok(ExitCode::SUCCESS);
        }
        repl(&session, args.format).await
    })
}

async fn run_statement(session: &Session, query: &str, format: Format) -> Result<()> {
    let (schema, batches) = session.sql_with_schema(query).await?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if !schema.fields().is_empty() {
        write_batches(&mut out, &schema, &batches, format)?;
    }
    Ok(())
}

/// Reads statements from stdin. On a terminal, prompts and keeps going after errors; from a pipe, stops at
/// the first error with a non-zero exit.
async fn repl(session: &Session, format: Format) -> Result<ExitCode> {
    let interactive = std::io::stdin().is_terminal();
    if interactive {
        let tables = session.tables().len();
        println!(
            "sstg sql: {tables} tables registered. End statements with ';'. \\d lists tables, \\f functions, \\q quits."
        );
    }
    let stdin = std::io::stdin();
    let mut buffer = String::new();
    let mut failed = false;
    let prompt = |continuation: bool| {
        if interactive {
            print!("{}", if continuation { "   ...> " } else { "sstg> " });
            let _ = std::io::stdout().flush();
        }
    };
    prompt(false);
    for line in stdin.lock().lines() {
        let line = line.context("reading standard input")?;
        let trimmed = line.trim();
        if buffer.is_empty() && trimmed.starts_with('\\') {
            if trimmed == "\\q" {
                break;
            }
            meta_command(session, trimmed);
            prompt(false);
            continue;
        }
        buffer.push_str(&line);
        buffer.push('\n');
        if trimmed.ends_with(';') {
            let statement = std::mem::take(&mut buffer);
            if let Err(e) = run_statement(session, &statement, format).await {
                eprintln!("error: {e}");
                failed = true;
                if !interactive {
                    return Ok(ExitCode::FAILURE);
                }
            }
        }
        prompt(!buffer.trim().is_empty());
    }
    if !buffer.trim().is_empty()
        && let Err(e) = run_statement(session, &buffer, format).await
    {
        eprintln!("error: {e}");
        failed = true;
    }
    Ok(if failed && !interactive { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

fn meta_command(session: &Session, command: &str) {
    let mut parts = command.split_whitespace();
    match (parts.next(), parts.next()) {
        (Some("\\d"), None) => {
            if session.tables().is_empty() {
                println!("no tables registered (start with --run DIR)");
            }
            for t in session.tables() {
                println!("{:<16} {:>3} columns  {}", t.name, t.schema.fields().len(), t.description.unwrap_or(""));
            }
        }
        (Some("\\d"), Some(name)) => match session.tables().iter().find(|t| t.name == name) {
            Some(t) => {
                for f in t.schema.fields() {
                    let doc = f.metadata().get("description").map_or("", String::as_str);
                    println!("  {:<28} {:<8} {}", f.name(), f.data_type().to_string(), doc);
                }
            }
            None => println!("no table {name:?} in this session; \\d lists them"),
        },
        (Some("\\f"), _) => {
            for f in sstg_sql::functions::scalar_functions() {
                if let Some(doc) = f.documentation() {
                    println!("{:<56} {}", doc.syntax_example, doc.description);
                }
            }
            for f in sstg_sql::functions::aggregate_functions() {
                if let Some(doc) = f.documentation() {
                    println!("{:<56} {}", doc.syntax_example, doc.description);
                }
            }
        }
        _ => println!("unknown command {command}; \\d [TABLE], \\f and \\q are understood"),
    }
}
