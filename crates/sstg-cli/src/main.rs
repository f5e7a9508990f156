//! # sstg
//!
//! The command-line tool: one subcommand per user task. This is the only crate that uses `anyhow`; every
//! library error is reported once, here, with its context chain.

mod commands;
mod output;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// mimalloc instead of glibc's malloc: its freed memory is reused by the thread that next asks, so a stage
/// that reads a table's rows, or a scene's navmesh, does not fault in fresh pages for each one.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// sstg: a robot's one-time survey as reusable navigation infrastructure.
///
/// It implements the SSTG-Nav method as staged batch jobs over Arrow/Parquet tables: a survey becomes
/// topology nodes, detections, grounded candidates and fused object hypotheses; requests are answered with
/// ranked reachable stopping poses; every table of the paper is a SQL query over the results.
#[derive(Debug, Parser)]
#[command(name = "sstg", version, propagate_version = true, arg_required_else_help = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The whole method on the embedded world, end to end: generate it, survey it into ROS 2 bags, run
    /// pipelines/paper.toml (every paper table), draw the figures, write a Nav2 bag for an example request,
    /// and print the headline numbers and where every output is. Cached: a second demo takes seconds.
    ///
    /// Examples:
    ///   sstg demo                          (minival main lane: ~18 s from a cold cache, once built)
    ///   sstg demo --preset full --out data/runs/paper
    #[command(verbatim_doc_comment)]
    Demo(commands::run::DemoArgs),
    /// Run a pipeline file through the stage cache: only stages whose parameters or inputs changed run.
    ///
    /// A stage's cache key is its name, version, canonical parameters and the digests of its inputs; outputs
    /// live in data/cache/<stage>/<key>/, and the run directory (default data/runs/<name>) links them and
    /// records every key in run.lock. Then the paper tables (RUN/tables), figures (RUN/figures) and
    /// RUN/report.md.
    ///
    /// Examples:
    ///   sstg run pipelines/minival.toml
    ///   sstg run pipelines/minival.toml --set fuse.cluster_radius_m=1.5 --explain
    ///   sstg run pipelines/full.toml --out data/runs/r15 --set fuse.cluster_radius_m=1.5
    #[command(verbatim_doc_comment)]
    Run(commands::run::RunArgs),
    /// Query a run's tables with SQL (DataFusion), with the paper's statistics as functions.
    ///
    /// With QUERY, runs it and prints the result. Without QUERY, reads statements from standard input
    /// (an interactive prompt on a terminal). Statements end with ';'. At the prompt: \d lists tables,
    /// \d NAME shows a table's columns, \f lists the sstg functions, \q quits.
    ///
    /// Functions: wilson_lo(s, n), wilson_hi(s, n), mcnemar_p(gains, losses), and the aggregates
    /// bootstrap_lo/hi(x, seed, n_boot [, order_key]) and paired_bootstrap_lo/hi(a, b, seed, n_boot [, order_key]).
    ///
    /// Examples:
    ///   sstg sql "SELECT round(wilson_lo(926, 1000), 3)"
    ///   sstg sql --run data/runs/minival "SELECT variant, avg(spl) FROM outcomes GROUP BY variant"
    #[command(verbatim_doc_comment)]
    Sql(commands::sql::SqlArgs),
    /// Navigable space: build a navmesh from a SLAM map or a Habitat .navmesh and query it.
    ///
    /// MAP is a ROS map_server YAML (with its PGM/PNG) or a Habitat .navmesh. Geodesics are exact shortest
    /// paths on the navmesh (any-angle, 3-D lengths), never grid approximations.
    #[command(subcommand)]
    Map(commands::map::MapCommand),
    /// The embedded world: generate procedural houses with episodes, survey them into ROS 2 bags, draw them.
    ///
    /// `sstg world generate --preset minival --out data/worlds/minival` then
    /// `sstg world survey --world data/worlds/minival --out data/captures/minival`.
    #[command(subcommand)]
    World(commands::world::WorldCommand),
    /// Run one stage alone: the same stage, parameters and report as in a pipeline (NAME below).
    ///
    /// Each reads the tables of earlier stages from --in and writes its own to --out (the same directory
    /// by default); the world, captures and recorded answers it reads come from --world, --capture and
    /// --responses. Parameters have the paper's values; change them with --set key=value and list them with
    /// --show-params. A stage that finds problems in its input (ingest: a damaged capture) names each one
    /// (topic, stamp, what was expected), writes everything readable, and exits with status 2.
    ///
    /// The embedded world, end to end:
    ///   sstg stage ingest --world W --capture C --out R
    ///   sstg stage detect --world W --capture C --out R          (sim backend, profile gpt54)
    ///   sstg stage ground --out R
    ///   sstg stage fuse --out R --set min_support=1
    /// A robot's bag with recorded answers:
    ///   sstg stage ingest --capture survey.mcap --nav map:office.yaml --out R
    ///   sstg stage detect --responses gpt54.jsonl --out R
    #[command(verbatim_doc_comment)]
    Stage(commands::stage::StageArgs),
    /// A robot's recording: check it against what ingest reads before mapping it.
    #[command(subcommand)]
    Capture(commands::capture::CaptureCommand),
    /// The paper's tables from a run's outcomes, variants and counts, as Markdown, LaTeX (booktabs) or CSV.
    ///
    /// Each table is a SQL file in pipelines/tables/ (embedded); the same query runs on any run. A table whose
    /// inputs are missing is skipped with the stage that makes them.
    Tables(commands::tables::TablesArgs),
    /// The paper's figures from a run, as PNG and SVG: semantic maps per scene, results with intervals,
    /// per category, density and corruption.
    Figures(commands::figures::FiguresArgs),
    /// Answer a request from a run: the ranked reachable STOP poses, printed, drawn or written as a Nav2 bag.
    ///
    /// Examples:
    ///   sstg nav --run data/runs/minival --scene 00800-sstg0 --start 2.0,3.5 "find the sofa"
    ///   sstg nav --run R --scene S --start 2,3.5,0,1.57 "where's the TV" --k 3 --bag tv_bag --render tv.png
    #[command(verbatim_doc_comment)]
    Nav(commands::nav::NavArgs),
    /// Serve a run's map over HTTP/1.1 and JSON: requests answered with ranked STOP poses, arrivals with accept or
    /// the next goal, every request, arrival and verdict kept in a journal that survives a crash. A web page is at
    /// `/`, the API's description at `/openapi.json`.
    ///
    /// Examples:
    ///   sstg serve --run data/runs/minival                       (http://127.0.0.1:8080/)
    ///   curl -s localhost:8080/v1/requests -H 'Content-Type: application/json' \
    ///        -d '{"scene_id":"00800-sstg0","start":{"x":2,"y":3.5},"text":"find the sofa"}'
    ///   SSTG_TOKEN=... sstg serve --run R --addr 0.0.0.0:8080 --token-env SSTG_TOKEN
    #[command(verbatim_doc_comment)]
    Serve(commands::serve::ServeArgs),
    /// Write the goals of every episode of a variant as one Nav2 bag (/goal_pose, /plan, /sstg/candidates,
    /// /sstg/events, /tf_static), spaced as a robot would send them.
    Execute(commands::nav::ExecuteArgs),
    /// Export run data for other tools: the topology as a Nav2 Route Server graph.
    #[command(subcommand)]
    Export(commands::nav::ExportCommand),
    /// Benchmarks: the method's stages timed on the embedded world (medians over repetitions).
    #[command(subcommand)]
    Bench(commands::bench::BenchCommand),
    /// Table schemas: export them to schemas/, show one, or write a sample run to try queries on.
    #[command(subcommand)]
    Schema(commands::schema::SchemaCommand),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(args) => commands::run::demo(&args),
        Command::Run(args) => commands::run::run(&args),
        Command::Sql(args) => commands::sql::run(&args),
        Command::Schema(cmd) => commands::schema::run(&cmd),
        Command::Map(cmd) => commands::map::run(&cmd),
        Command::World(cmd) => commands::world::run(&cmd),
        Command::Stage(args) => commands::stage::run(&args),
        Command::Serve(args) => commands::serve::serve(&args),
        Command::Capture(cmd) => commands::capture::run(&cmd),
        Command::Bench(cmd) => commands::bench::run(&cmd),
        Command::Nav(args) => commands::nav::nav(&args),
        Command::Tables(args) => commands::tables::run(&args),
        Command::Figures(args) => commands::figures::run(&args),
        Command::Execute(args) => commands::nav::execute(&args),
        Command::Export(cmd) => commands::nav::export(&cmd),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            // Print the context chain once: causes whose text the message above already contains are skipped.
            // What an error quotes may come from outside (a bag's frame ids, an endpoint's body): its control
            // characters are printed as escapes.
            let mut shown = e.to_string();
            eprintln!("error: {}", sstg_core::text::printable(&shown));
            for cause in e.chain().skip(1) {
                let text = cause.to_string();
                if !shown.contains(&text) {
                    eprintln!("  caused by: {}", sstg_core::text::printable(&text));
                    shown.push_str(&text);
                }
            }
            ExitCode::FAILURE
        }
    }
}
