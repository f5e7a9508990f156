//! `sstg capture check`: whether a robot's recording can be mapped, and what to change if not.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use sstg_stage_api::params;
use sstg_stages::capture_check::{self, Check};
use sstg_stages::navspace::{NavSource, NavSpace};

#[derive(Debug, Subcommand)]
pub enum CaptureCommand {
    /// Checks a recording (a rosbag2 directory or an .mcap file) against what ingest reads: per topic its type,
    /// count, rate, encodings and frames; the transform tree and the chains ingest looks up (map -> base,
    /// map -> the camera's optical frame), naming the missing link; CameraInfo sanity; depth units; stamps
    /// (colour images with no transform, depth without a colour partner); what ingest keeps (when the
    /// capture has /map or --nav is given); and the --set lines that fix a naming difference.
    /// Exits 0 when ingest would succeed, 2 otherwise.
    ///
    /// Examples:
    ///   sstg capture check survey.mcap
    ///   sstg capture check bag/ --set topics.rgb=/camera/camera/color/image_raw --set base_frame=base_footprint
    #[command(verbatim_doc_comment)]
    Check(CheckArgs),
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The recording.
    pub path: PathBuf,
    /// An ingest parameter, as `sstg stage ingest --set` takes it: topics.rgb=/camera/color/image_raw,
    /// base_frame=base_footprint, map_frame=odom, ... (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub settings: Vec<String>,
    /// The navigable space, to run ingest itself on the capture: world:DIR, map:FILE.yaml or capture:PATH
    /// (default: the capture's own /map, when it has one).
    #[arg(long)]
    pub nav: Option<String>,
}

pub fn run(cmd: &CaptureCommand) -> Result<ExitCode> {
    match cmd {
        CaptureCommand::Check(args) => check(args),
    }
}

fn check(args: &CheckArgs) -> Result<ExitCode> {
    let stage = sstg_pipeline::stages::get("ingest")?;
    let settings = args.settings.iter().map(|s| params::parse_setting(s)).collect::<Result<Vec<_>, _>>()?;
    let value = stage.configure(None, &settings)?;
    let params: sstg_stages::ingest::Params = serde_json::from_value(value).context("ingest parameters")?;
    let space = args.nav.as_deref().map(NavSource::parse).transpose()?.map(NavSpace::new);
    let c = capture_check::check(&args.path, &params, space.as_ref())
        .with_context(|| format!("checking {}", args.path.display()))?;
    print(args, &c);
    Ok(if c.ok() { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

/// The check's report. Topic names, frame ids and the problems quoting them come from the recording: their control
/// characters are printed as escapes.
fn print(args: &CheckArgs, c: &Check) {
    let say = |line: String| println!("{}", sstg_core::text::printable(&line));
    say(format!("{}", args.path.display()));
    say(format!("\n{:<44} {:<34} {:>8} {:>9}  encodings / frames", "topic", "type", "messages", "rate (Hz)"));
    for t in &c.topics {
        let rate = t.rate_hz.map_or_else(|| "-".to_owned(), |r| format!("{r:.2}"));
        let enc: Vec<&str> = t.encodings.iter().map(String::as_str).collect();
        let frames: Vec<&str> = t.frames.iter().map(String::as_str).collect();
        say(format!(
            "{:<44} {:<34} {:>8} {rate:>9}  {} {}",
            t.topic,
            t.type_name,
            t.messages,
            enc.join(","),
            frames.join(",")
        ));
    }
    say("\ntransforms:".to_owned());
    if c.tf.is_empty() {
        say("  (none)".to_owned());
    }
    for l in &c.tf {
        let kind = if l.is_static { "static" } else { "dynamic" };
        say(format!("  {} -> {} ({kind}, {} transforms)", l.parent, l.child, l.count));
    }
    say("\nchains ingest looks up:".to_owned());
    for line in &c.chains {
        say(format!("  {line}"));
    }
    for n in &c.notes {
        say(format!("note: {n}"));
    }
    if let Some((nodes, views)) = c.kept {
        say(format!("\ningest keeps {nodes} nodes and {views} views"));
    }
    if c.problems.is_empty() {
        say("\nok: ingest can map this recording".to_owned());
        return;
    }
    say(format!("\n{} problems:", c.problems.len()));
    for p in &c.problems {
        say(format!("  - {p}"));
    }
    if !c.suggestions.is_empty() {
        let sets: Vec<String> = c.suggestions.iter().map(|s| format!("--set {s}")).collect();
        let run: Vec<String> = c.suggestions.iter().map(|s| format!("--set ingest.{s}")).collect();
        say(format!("\nlikely fix (sstg capture check / sstg stage ingest):\n  {}", sets.join(" ")));
        say(format!("in a pipeline (sstg run):\n  {}", run.join(" ")));
    }
}
