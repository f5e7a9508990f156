//! `sstg serve`: a run's map as a persistent HTTP service (crates/sstg-serve).

use std::net::{SocketAddr, TcpListener};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;
use sstg_serve::api::{Options, Service, VerifierChoice, default_journal};
use sstg_serve::server::{self, Config};

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// A run directory (the --out of `sstg run` or `sstg demo`): its map is loaded once and served.
    #[arg(long)]
    pub run: PathBuf,
    /// Address to listen on. Loopback by default; any other address needs --token-env.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// The journal of requests, arrivals and verdicts (default: RUN.serve/journal, beside the run). It is
    /// replayed on start, so a restarted server continues where it stopped.
    #[arg(long)]
    pub journal: Option<PathBuf>,
    /// The name of an environment variable holding the bearer token every API call must carry. Required off
    /// loopback; the token itself is never logged or stored.
    #[arg(long, value_name = "VAR")]
    pub token_env: Option<String>,
    /// Allow browser calls from this origin (e.g. http://localhost:3000). Off by default.
    #[arg(long, value_name = "ORIGIN")]
    pub cors: Option<String>,
    /// Worker threads answering requests.
    #[arg(long, default_value_t = 4)]
    pub workers: usize,
    /// Accepted connections waiting for a worker, at most; more get 429 with Retry-After.
    #[arg(long, default_value_t = 64)]
    pub queue: usize,
    /// Largest request body, MiB (arrival views are the large ones).
    #[arg(long, default_value_t = 32)]
    pub max_body_mib: usize,
    /// Seconds a client may take to send one request.
    #[arg(long, default_value_t = 10)]
    pub read_timeout_s: u64,
    /// More phrases (phrase,category rows) on top of schemas/synonyms.csv.
    #[arg(long)]
    pub synonyms: Option<PathBuf>,
    /// Navigable space (default: what the run recorded).
    #[arg(long)]
    pub nav: Option<String>,
    /// One line per request on stderr (method, path, status, time); errors are always logged.
    #[arg(long)]
    pub access_log: bool,
    /// Who looks at an arrival's views: none (arrivals carry the robot's verdict), sim (the embedded world's
    /// simulated verifier renders them at the robot's pose: `"views": "simulated"`), replay (recorded answers
    /// from --verifier-answers, by the goal's signature: `"views": "recorded"`), or openai (a live
    /// OpenAI-compatible endpoint is shown the four views the robot posts).
    #[arg(long, value_enum, default_value = "none")]
    pub verifier: VerifierName,
    /// Recorded verifier answers for `--verifier replay` (JSON Lines of signature, raw, depth_m: the verify
    /// stage's replay format).
    #[arg(long)]
    pub verifier_answers: Option<PathBuf>,
    /// The live verifier's API root (`/chat/completions` is appended).
    #[arg(long, default_value = "http://127.0.0.1:8000/v1")]
    pub verifier_url: String,
    /// The live verifier's model name.
    #[arg(long, default_value = "")]
    pub verifier_model: String,
    /// The environment variable holding the live verifier's API key (unset: no Authorization header).
    #[arg(long, default_value = "OPENAI_API_KEY")]
    pub verifier_key_env: String,
    /// Seconds one verifier request may take.
    #[arg(long, default_value_t = 60.0)]
    pub verifier_timeout_s: f64,
    /// The simulated verifier's model profile (gpt54, mimo, qwen3b).
    #[arg(long, default_value = "gpt54")]
    pub verifier_profile: String,
    /// How a verifier's answer becomes accept: strict_dual_geometry (the paper's: visible, confidence >= 0.75,
    /// depth 0.25-2.5 m and geometry valid), rgbd_only, visible_depth or visible.
    #[arg(long, default_value = "strict_dual_geometry")]
    pub verify_rule: String,
}

/// A verifier backend for arrivals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VerifierName {
    /// Arrivals carry the robot's own verdict.
    None,
    /// The embedded world's simulated verifier.
    Sim,
    /// Recorded answers.
    Replay,
    /// A live OpenAI-compatible endpoint.
    Openai,
}

/// The figures crate's pictures, for the service's map routes.
struct Figures;

impl sstg_serve::api::Painter for Figures {
    fn scene(
        &self,
        run: &std::path::Path,
        scene: &str,
        space: &sstg_stages::navspace::NavSpace,
        png: bool,
    ) -> std::result::Result<Vec<u8>, String> {
        let map = sstg_figures::maps::SceneMap::read(run, scene, space).map_err(|e| e.to_string())?;
        encode(map.figure(40.0), png)
    }

    fn request(
        &self,
        answer: &sstg_stages::request::Answer,
        representation: &str,
        png: bool,
    ) -> std::result::Result<Vec<u8>, String> {
        encode(sstg_figures::maps::request(&answer.mesh, &answer.episode, representation, 40.0), png)
    }
}

fn encode(fig: sstg_figures::draw::Figure, png: bool) -> std::result::Result<Vec<u8>, String> {
    if png { fig.png().map_err(|e| e.to_string()) } else { Ok(fig.into_svg().into_bytes()) }
}

pub fn serve(args: &ServeArgs) -> Result<ExitCode> {
    let token = match &args.token_env {
        Some(var) => match std::env::var(var) {
            Ok(t) if !t.trim().is_empty() => Some(t.trim().to_owned()),
            _ => bail!("--token-env {var}: the environment variable {var} is not set (or empty); nothing was started"),
        },
        None if !server::is_loopback(&args.addr) => bail!(
            "--addr {}: serving beyond this machine needs a bearer token; set one in an environment variable and name \
             it with --token-env VAR (nothing was started)",
            args.addr
        ),
        None => None,
    };
    if args.workers == 0 || args.queue == 0 || args.max_body_mib == 0 || args.read_timeout_s == 0 {
        bail!("--workers, --queue, --max-body-mib and --read-timeout-s must each be at least 1");
    }
    let run = std::path::absolute(&args.run).with_context(|| format!("--run {}", args.run.display()))?;
    let synonyms = super::nav::synonyms(args.synonyms.as_ref())?;
    let journal = args.journal.clone().unwrap_or_else(|| default_journal(&run));
    let rule: sstg_tables::verdicts::DecisionRule =
        args.verify_rule.parse().map_err(|e: String| anyhow::anyhow!("--verify-rule: {e}"))?;
    let verifier = match args.verifier {
        VerifierName::None => VerifierChoice::None,
        VerifierName::Sim => VerifierChoice::Sim { profile: args.verifier_profile.clone(), seed: 0 },
        VerifierName::Replay => VerifierChoice::Replay {
            answers: args.verifier_answers.clone().context("--verifier replay needs --verifier-answers FILE")?,
        },
        VerifierName::Openai => VerifierChoice::Live {
            chat: sstg_stages::chat::ChatParams {
                base_url: args.verifier_url.clone(),
                model: args.verifier_model.clone(),
                api_key_env: args.verifier_key_env.clone(),
                timeout_s: args.verifier_timeout_s,
                max_retries: 2,
                concurrency: args.workers as u32,
                max_tokens: 900,
                ..sstg_stages::chat::ChatParams::default()
            },
            prompt: sstg_stages::verify::Params::default().prompt,
        },
    };
    let options = Options {
        run: run.clone(),
        journal: journal.clone(),
        synonyms,
        token: token.clone(),
        cors: args.cors.clone(),
        nav: args.nav.clone(),
        verifier,
        rule,
        painter: Arc::new(Figures),
    };
    let (service, loaded) = Service::open(&options).with_context(|| format!("loading {}", run.display()))?;
    let listener = TcpListener::bind(args.addr).with_context(|| format!("listening on {}", args.addr))?;
    let local = listener.local_addr()?;
    if loaded.torn_bytes > 0 {
        eprintln!(
            "journal {}: a final record cut short by a crash ({} bytes, never acknowledged) was cut off; its bytes \
             are kept in {}",
            journal.display(),
            loaded.torn_bytes,
            sstg_serve::journal::torn_path(&journal, loaded.torn_at).display()
        );
    }
    eprintln!(
        "serving {} ({} scenes) on http://{local}/ with {} workers; journal {} ({} requests, {} navigating); \
         verifier {:?}{}",
        run.display(),
        loaded.scenes,
        args.workers,
        journal.display(),
        loaded.requests,
        loaded.open,
        args.verifier,
        if token.is_some() { "; bearer token required" } else { "" }
    );
    let config = Config {
        workers: args.workers,
        queue: args.queue,
        limits: sstg_serve::http::Limits {
            body_bytes: args.max_body_mib * 1024 * 1024,
            read_within: Duration::from_secs(args.read_timeout_s),
            ..sstg_serve::http::Limits::default()
        },
        access_log: args.access_log,
        ..Config::default()
    };
    let served = server::serve(&Arc::new(service), &listener, &config)?;
    eprintln!("stopped: {} connections answered, {} turned away busy", served.answered, served.busy);
    Ok(ExitCode::SUCCESS)
}
