//! `sstg sql`: SQL over a run's tables.

use std::io::{BufRead, IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use sstg_sql::Session;

use crate::output::{Format, write_table};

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
    /// The memory all of a statement's operators may hold at once, MiB (sorts, joins and aggregations past it
    /// fail with "resources exhausted" instead of taking the machine).
    #[arg(long, default_value_t = sstg_sql::DEFAULT_MEMORY_LIMIT >> 20, value_parser = clap::value_parser!(usize))]
    memory_limit_mb: usize,
    /// Seconds a statement may run, results included (0: no limit). A `WITH RECURSIVE` stops earlier, at 10,000
    /// iterations or 1,000,000 rows, with an error that says so.
    #[arg(long, default_value_t = 600.0)]
    timeout_s: f64,
    /// Rows the table format prints (the rest are counted, not held); csv, json and parquet stream every row.
    #[arg(long, default_value_t = 10_000)]
    max_rows: usize,
    /// The SQL to run. Omit to read statements from standard input.
    query: Option<String>,
}

/// Stack of the threads that plan and run statements: a long expression or many `UNION ALL`s recurse deeply.
const STACK_BYTES: usize = 256 << 20;

pub fn run(args: &SqlArgs) -> Result<ExitCode> {
    if !(args.timeout_s >= 0.0 && args.timeout_s <= 86_400.0) {
        anyhow::bail!("--timeout-s {}: expected seconds from 0 (no limit) to 86400", args.timeout_s);
    }
    if args.memory_limit_mb == 0 {
        anyhow::bail!("--memory-limit-mb 0: expected at least 1 MiB");
    }
    let limits = Limits {
        timeout: (args.timeout_s > 0.0).then(|| std::time::Duration::from_secs_f64(args.timeout_s)),
        max_rows: args.max_rows,
    };
    let (run, format, writable, query) = (args.run.clone(), args.format, args.writable, args.query.clone());
    let memory = args.memory_limit_mb.saturating_mul(1 << 20);
    let worker = std::thread::Builder::new().stack_size(STACK_BYTES).spawn(move || -> Result<ExitCode> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .thread_stack_size(STACK_BYTES)
            .build()
            .context("starting the async runtime")?;
        rt.block_on(async {
            let mut session = Session::with_memory_limit(memory).writable(writable);
            if let Some(dir) = &run {
                session.register_run(dir).with_context(|| format!("opening run {}", dir.display()))?;
            }
            if let Some(query) = &query {
                run_statement(&session, query, format, &limits).await?;
                return Ok(ExitCode::SUCCESS);
            }
            repl(&session, format, &limits).await
        })
    })?;
    worker.join().map_err(|_| anyhow::anyhow!("the statement's thread panicked"))?
}

/// What one statement may take.
struct Limits {
    timeout: Option<std::time::Duration>,
    max_rows: usize,
}

async fn run_statement(session: &Session, query: &str, format: Format, limits: &Limits) -> Result<()> {
    let work = stream_statement(session, query, format, limits.max_rows);
    match limits.timeout {
        Some(t) => tokio::time::timeout(t, work).await.map_err(|_| {
            anyhow::anyhow!(
                "the statement ran past --timeout-s {} (a very large join or result); raise --timeout-s, or add a LIMIT",
                t.as_secs_f64()
            )
        })?,
        None => work.await,
    }
}

/// Runs `query` and writes its result as the batches come: csv, json and parquet hold one batch at a time; the
/// table format holds at most `max_rows` rows and counts the rest.
async fn stream_statement(session: &Session, query: &str, format: Format, max_rows: usize) -> Result<()> {
    let (schema, mut stream) = session.sql_stream(query).await?;
    if schema.fields().is_empty() {
        while sstg_sql::next_batch(&mut stream).await.transpose()?.is_some() {}
        return Ok(());
    }
    let mut out = std::io::BufWriter::new(std::io::stdout());
    if format == Format::Table {
        let (mut kept, mut rows, mut hidden) = (Vec::new(), 0usize, 0usize);
        while let Some(b) = sstg_sql::next_batch(&mut stream).await.transpose()? {
            let room = max_rows - rows.min(max_rows);
            if room >= b.num_rows() {
                rows += b.num_rows();
                kept.push(b);
            } else {
                hidden += b.num_rows() - room;
                if room > 0 {
                    kept.push(b.slice(0, room));
                    rows += room;
                }
            }
        }
        write_table(&mut out, &schema, &kept)?;
        out.flush()?;
        if hidden > 0 {
            eprintln!("… {hidden} more rows not shown (--max-rows {max_rows}); --format csv writes every row");
        }
        return Ok(());
    }
    let mut writer = crate::output::StreamWriter::new(&mut out, &schema, format)?;
    while let Some(b) = sstg_sql::next_batch(&mut stream).await.transpose()? {
        writer.write(&b)?;
    }
    writer.finish(&schema)?;
    out.flush()?;
    Ok(())
}

/// Reads statements from stdin. On a terminal, prompts and keeps going after errors; from a pipe, stops at
/// the first error with a non-zero exit.
async fn repl(session: &Session, format: Format, limits: &Limits) -> Result<ExitCode> {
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
            if let Err(e) = run_statement(session, &statement, format, limits).await {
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
        && let Err(e) = run_statement(session, &buffer, format, limits).await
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
