//! Live model endpoints: chat completions (`POST {base_url}/chat/completions`), the protocol vLLM, SGLang, the
//! llama.cpp server, Ollama and hosted services speak, and the answer cache that makes a re-run free.
//!
//! * **Requests** are sent by [`ChatClient::complete`], at temperature 0 with `max_tokens` (or
//!   `max_completion_tokens`, as the endpoint needs) and, optionally, a `response_format`. The API key is read
//!   from the environment variable named by `api_key_env` when the client is made; it goes only into the
//!   `Authorization` header, never into a table, a log line, `run.lock`, a cache key or an error message.
//! * **Failures.** A 429, a 5xx, a timeout or a dropped connection is retried up to `max_retries` times, after
//!   `min(max_backoff_s, backoff_s · 2^attempt)` seconds scaled by a jitter in [0.5, 1) (drawn from the request's
//!   key, so reruns wait alike), or after the `Retry-After` the endpoint sent, capped the same way. Every HTTP
//!   request counts against `budget` (0: none). A request that still fails (retries spent, another 4xx, a body
//!   that is not a chat completion, the budget spent) returns [`Outcome`] with its error: the caller records it
//!   as a failed response and the run goes on.
//! * **Bounds.** Settings are checked to sane ranges (`timeout_s` ≤ 1 hour, 0 ≤ `backoff_s` ≤ `max_backoff_s` ≤ 1
//!   hour, `Retry-After` capped at [`MAX_RETRY_AFTER_S`] on its own). No redirect is followed (a 3xx is a failure
//!   that names where it pointed: an API call that moves is not answered by whoever it moved to). An answer body
//!   may hold [`MAX_ANSWER_BYTES`]; it is read into typed structs that skip unknown fields and keep only the first
//!   choice and at most [`MAX_CONTENT_PARTS`] content parts. After `circuit_breaker` consecutive retryable
//!   failures (429, 5xx, timeouts) the client stops sending: every later request fails at once, saying why, and
//!   the stage is marked incomplete.
//! * **The key is redacted** from everything an endpoint returns (the answer, the model name, error bodies)
//!   before anything is recorded, cached, exported or printed: an endpoint or proxy that echoes it back cannot get
//!   it written.
//! * **The answer cache** ([`AnswerCache`]) keeps each successful answer in a side cache (`sstg_core::store`,
//!   `DIR/<hh>/<key>.json`), written atomically as soon as it arrives, keyed by the model, the prompt version and the digest of the request's
//!   content (text and image bytes). A re-run asks only for what it has no answer for, so a killed run resumes
//!   where it stopped and a finished one costs nothing.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use sstg_core::store::Store;

use crate::error::{Error, Result};

/// An endpoint's settings (`detect.openai.*`, `verify.openai.*`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChatParams {
    /// The API root; `/chat/completions` is appended (e.g. `http://127.0.0.1:8000/v1` for vLLM).
    pub base_url: String,
    /// The model name sent with each request (and recorded, with what the endpoint says answered).
    pub model: String,
    /// The environment variable that holds the API key; unset or empty: no `Authorization` header.
    pub api_key_env: String,
    /// Seconds a request may take, from connecting to the last byte.
    pub timeout_s: f64,
    /// Retries after a 429, a 5xx, a timeout or a dropped connection.
    pub max_retries: u32,
    /// The first retry's wait, seconds; it doubles with each retry.
    pub backoff_s: f64,
    /// The longest wait between retries, seconds (also caps `Retry-After`).
    pub max_backoff_s: f64,
    /// Requests in flight at once.
    pub concurrency: u32,
    /// HTTP requests a run may send, retries included (0: no limit).
    pub budget: u64,
    /// The answer's token limit.
    pub max_tokens: u32,
    /// The request field for it: `max_tokens` or `max_completion_tokens` (newer OpenAI models).
    pub max_tokens_field: String,
    /// `none`, `json_object`, or `json_schema` (the prompt's schema, for endpoints with structured output).
    pub response_format: String,
    /// Image `detail` sent with each data URL (`high`, as the paper's requests; `low`, `auto`).
    pub detail: String,
    /// Consecutive retryable failures (429, 5xx, timeouts) after which no more requests are sent (0: never stop).
    pub circuit_breaker: u32,
}

/// The largest answer body read, bytes (an answer is a few kilobytes; a larger one is refused, not parsed).
pub const MAX_ANSWER_BYTES: u64 = 8 << 20;
/// The most content parts an answer's message may have.
pub const MAX_CONTENT_PARTS: usize = 1024;
/// The longest `Retry-After` honoured, seconds (it is also capped by `max_backoff_s`).
pub const MAX_RETRY_AFTER_S: f64 = 600.0;
/// The longest `timeout_s` and `max_backoff_s`, seconds.
pub const MAX_WAIT_S: f64 = 3600.0;

impl Default for ChatParams {
    fn default() -> Self {
        Self {
            base_url: "http://127.0.0.1:8000/v1".into(),
            model: String::new(),
            api_key_env: "OPENAI_API_KEY".into(),
            timeout_s: 240.0,
            max_retries: 6,
            backoff_s: 1.0,
            max_backoff_s: 30.0,
            concurrency: 4,
            budget: 0,
            max_tokens: 1600,
            max_tokens_field: "max_tokens".into(),
            response_format: "none".into(),
            detail: "high".into(),
            circuit_breaker: 20,
        }
    }
}

impl ChatParams {
    /// Checks the settings, naming the parameter under `prefix` (e.g. `detect.openai`).
    pub fn check(&self, prefix: &str) -> Result<()> {
        let bad = |what: String| Err(Error::BadInput(format!("{prefix}.{what}")));
        if self.model.trim().is_empty() {
            return bad("model is empty: name the endpoint's model (e.g. --set openai.model=gpt-5.4)".into());
        }
        if !(self.base_url.starts_with("http://") || self.base_url.starts_with("https://")) {
            return bad(format!("base_url = {:?}: expected http://HOST[:PORT]/PATH or https://…", self.base_url));
        }
        if self.base_url.starts_with("https://") && !cfg!(feature = "tls") {
            return bad(format!(
                "base_url = {:?}: this sstg was built without TLS; build it with `--features tls` for https \
                 endpoints, or use plain HTTP to a local server",
                self.base_url
            ));
        }
        if !(self.timeout_s > 0.0 && self.timeout_s <= MAX_WAIT_S) {
            return bad(format!(
                "timeout_s = {}: expected seconds in (0, {MAX_WAIT_S}]",
                sstg_core::text::number(self.timeout_s)
            ));
        }
        if !(self.max_backoff_s >= 0.0 && self.max_backoff_s <= MAX_WAIT_S) {
            return bad(format!(
                "max_backoff_s = {}: expected seconds in [0, {MAX_WAIT_S}]",
                sstg_core::text::number(self.max_backoff_s)
            ));
        }
        if !(self.backoff_s >= 0.0 && self.backoff_s <= self.max_backoff_s) {
            return bad(format!(
                "backoff_s = {}: expected seconds in [0, max_backoff_s = {}]",
                sstg_core::text::number(self.backoff_s),
                sstg_core::text::number(self.max_backoff_s)
            ));
        }
        if self.max_retries > 100 {
            return bad(format!("max_retries = {}: expected 0 to 100", self.max_retries));
        }
        if self.max_tokens == 0 || self.max_tokens > 1_000_000 {
            return bad(format!("max_tokens = {}: expected 1 to 1000000", self.max_tokens));
        }
        if self.concurrency == 0 || self.concurrency > 256 {
            return bad(format!("concurrency = {}: expected 1 to 256", self.concurrency));
        }
        if !matches!(self.max_tokens_field.as_str(), "max_tokens" | "max_completion_tokens") {
            return bad(format!(
                "max_tokens_field = {:?}: expected max_tokens or max_completion_tokens",
                self.max_tokens_field
            ));
        }
        if !matches!(self.response_format.as_str(), "none" | "json_object" | "json_schema") {
            return bad(format!(
                "response_format = {:?}: expected none, json_object or json_schema",
                self.response_format
            ));
        }
        Ok(())
    }

    /// What the answers depend on besides the request content: the endpoint and model (no key, no limits).
    pub fn answer_key(&self) -> String {
        format!("{}\u{1f}{}\u{1f}{}", self.base_url.trim_end_matches('/'), self.model, self.response_format)
    }
}

/// One request's result.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Outcome {
    /// The answer's text; `None` when the request failed.
    pub raw: Option<String>,
    /// Why it failed.
    pub error: Option<String>,
    /// The model the endpoint says answered (else the one asked for).
    pub model: String,
    /// Seconds from the first attempt to the answer (or the failure), retries and waits included.
    pub latency_s: f64,
    /// Prompt tokens, when the endpoint reports usage.
    pub prompt_tokens: Option<u32>,
    /// Completion tokens, when reported.
    pub completion_tokens: Option<u32>,
    /// HTTP requests sent for it.
    pub attempts: u32,
    /// Whether it came from the answer cache.
    #[serde(skip)]
    pub cached: bool,
}

/// A chat-completions client with retries, a budget and bounded waits.
pub struct ChatClient {
    params: ChatParams,
    url: String,
    key: Option<String>,
    agent: ureq::Agent,
    sent: AtomicU64,
    /// Retryable failures in a row, over every request (reset by a success).
    failing: AtomicU64,
}

impl std::fmt::Debug for ChatClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The key is never shown.
        f.debug_struct("ChatClient")
            .field("url", &self.url)
            .field("model", &self.params.model)
            .field("key", &self.key.as_ref().map(|_| "<from the environment>"))
            .finish_non_exhaustive()
    }
}

/// Whether a failure is worth another attempt, and the wait the endpoint asked for.
enum Failure {
    Retry(String, Option<f64>),
    Final(String),
}

impl ChatClient {
    /// A client for `params` (checked), reading the key from the environment.
    pub fn new(params: &ChatParams, prefix: &str) -> Result<Self> {
        params.check(prefix)?;
        let key = std::env::var(&params.api_key_env).ok().filter(|k| !k.trim().is_empty());
        let agent = ureq::Agent::config_builder()
            .timeout_global(Some(Duration::from_secs_f64(params.timeout_s)))
            .http_status_as_error(false)
            .max_redirects(0)
            .build()
            .new_agent();
        Ok(Self {
            url: format!("{}/chat/completions", params.base_url.trim_end_matches('/')),
            params: params.clone(),
            key,
            agent,
            sent: AtomicU64::new(0),
            failing: AtomicU64::new(0),
        })
    }

    /// HTTP requests sent so far.
    pub fn sent(&self) -> u64 {
        self.sent.load(Ordering::Relaxed)
    }

    /// Requests in flight at once.
    pub fn concurrency(&self) -> usize {
        self.params.concurrency as usize
    }

    /// The request body for `content` (the user message's parts) and an optional JSON schema of the answer.
    pub fn body(&self, content: &[Value], schema: Option<&Value>) -> Value {
        let mut body = json!({
            "model": self.params.model,
            "temperature": 0,
            "messages": [{"role": "user", "content": content}],
        });
        body[self.params.max_tokens_field.as_str()] = json!(self.params.max_tokens);
        match (self.params.response_format.as_str(), schema) {
            ("json_object", _) => body["response_format"] = json!({"type": "json_object"}),
            ("json_schema", Some(s)) => {
                body["response_format"] =
                    json!({"type": "json_schema", "json_schema": {"name": "answer", "schema": s, "strict": false}});
            }
            _ => {}
        }
        body
    }

    /// An image part: a data URL of `bytes` (`mime` e.g. `image/jpeg`) at the configured detail.
    pub fn image_part(&self, mime: &str, bytes: &[u8]) -> Value {
        json!({"type": "image_url", "image_url": {"url": format!("data:{mime};base64,{}", base64(bytes)), "detail": self.params.detail}})
    }

    /// Sends `body`, retrying as the module docs say; `key` seeds the jitter.
    pub fn complete(&self, body: &Value, key: &str) -> Outcome {
        let started = Instant::now();
        let text = body.to_string();
        let mut attempt = 0u32;
        loop {
            let breaker = u64::from(self.params.circuit_breaker);
            let failing = self.failing.load(Ordering::Relaxed);
            if breaker > 0 && failing >= breaker {
                return self.failed(
                    started,
                    attempt,
                    format!(
                        "{}: not sent: the last {failing} requests failed in a row (429, 5xx or timeouts; \
                         circuit_breaker = {breaker}); the endpoint is down or limiting, run again later",
                        self.url
                    ),
                );
            }
            let budget = self.params.budget;
            let admitted = self
                .sent
                .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |n| (budget == 0 || n < budget).then_some(n + 1));
            if admitted.is_err() {
                return self.failed(started, attempt, format!("the request budget ({budget} requests) is spent"));
            }
            attempt += 1;
            let result = self.once(&text);
            match &result {
                Ok(_) => self.failing.store(0, Ordering::Relaxed),
                Err(Failure::Retry(..)) => {
                    self.failing.fetch_add(1, Ordering::Relaxed);
                }
                Err(Failure::Final(_)) => {}
            }
            match result {
                Ok(mut o) => {
                    o.latency_s = started.elapsed().as_secs_f64();
                    o.attempts = attempt;
                    return o;
                }
                Err(Failure::Final(why)) => return self.failed(started, attempt, why),
                Err(Failure::Retry(why, retry_after)) => {
                    if attempt > self.params.max_retries {
                        let why = format!("{why} (after {attempt} attempts)");
                        return self.failed(started, attempt, why);
                    }
                    let exp = self.params.backoff_s * 2f64.powi(attempt as i32 - 1);
                    let wait =
                        retry_after.map_or(exp * (0.5 + 0.5 * jitter(key, attempt)), |r| r.min(MAX_RETRY_AFTER_S));
                    std::thread::sleep(Duration::from_secs_f64(wait.clamp(0.0, self.params.max_backoff_s)));
                }
            }
        }
    }

    fn failed(&self, started: Instant, attempts: u32, why: String) -> Outcome {
        Outcome {
            error: Some(why),
            model: self.params.model.clone(),
            latency_s: started.elapsed().as_secs_f64(),
            attempts,
            ..Outcome::default()
        }
    }

    /// `text` with the key, and `Bearer <key>`, replaced by `[redacted]` (a key shorter than 8 characters only
    /// as `Bearer <key>`, so short keys do not blank out ordinary words).
    fn redact(&self, text: String) -> String {
        let Some(k) = &self.key else { return text };
        let text = text.replace(&format!("Bearer {k}"), "Bearer [redacted]");
        if k.len() >= 8 { text.replace(k.as_str(), "[redacted]") } else { text }
    }

    fn once(&self, body: &str) -> std::result::Result<Outcome, Failure> {
        self.exchange(body).map_err(|f| match f {
            Failure::Retry(why, after) => Failure::Retry(self.redact(why), after),
            Failure::Final(why) => Failure::Final(self.redact(why)),
        })
    }

    fn exchange(&self, body: &str) -> std::result::Result<Outcome, Failure> {
        let mut req = self.agent.post(&self.url).header("Content-Type", "application/json");
        if let Some(k) = &self.key {
            req = req.header("Authorization", format!("Bearer {k}"));
        }
        let mut resp = req.send(body).map_err(|e| transport(&e, &self.url))?;
        let status = resp.status().as_u16();
        if (300..400).contains(&status) {
            let to = resp.headers().get("location").and_then(|v| v.to_str().ok()).unwrap_or("nowhere").to_owned();
            return Err(Failure::Final(format!(
                "{}: HTTP {status}: redirected to {}; API calls follow no redirects (set base_url to where it points)",
                self.url,
                snippet(&to)
            )));
        }
        let retry_after = resp
            .headers()
            .get("retry-after")
            .and_then(|v| v.to_str().ok())
            .and_then(|s| s.trim().parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0);
        let text = resp.body_mut().with_config().limit(MAX_ANSWER_BYTES).read_to_string().map_err(|e| {
            let why = format!("{}: reading the answer (at most {} MiB): {e}", self.url, MAX_ANSWER_BYTES >> 20);
            if matches!(e, ureq::Error::BodyExceedsLimit(_)) { Failure::Final(why) } else { Failure::Retry(why, None) }
        })?;
        let text = self.redact(text);
        if status == 429 || status >= 500 {
            return Err(Failure::Retry(format!("{}: HTTP {status}: {}", self.url, snippet(&text)), retry_after));
        }
        if status != 200 {
            return Err(Failure::Final(format!("{}: HTTP {status}: {}", self.url, snippet(&text))));
        }
        parse_completion(&text, &self.params.model).map_err(|why| Failure::Final(format!("{}: {why}", self.url)))
    }
}

fn transport(e: &ureq::Error, url: &str) -> Failure {
    match e {
        ureq::Error::Timeout(t) => Failure::Retry(format!("{url}: timed out ({t})"), None),
        ureq::Error::Io(_) | ureq::Error::ConnectionFailed | ureq::Error::HostNotFound => {
            Failure::Retry(format!("{url}: {e}"), None)
        }
        _ => Failure::Final(format!("{url}: {e}")),
    }
}

/// The first 200 characters of an answer body, for messages, with its control characters escaped.
fn snippet(text: &str) -> String {
    let s: String = text.chars().take(200).collect();
    let s = sstg_core::text::printable_cell(&s).into_owned();
    if text.chars().count() > 200 { format!("{s}…") } else { s }
}

/// What is read of a chat completion: unknown fields are skipped without being kept.
#[derive(Deserialize)]
struct Completion {
    #[serde(default)]
    model: Option<String>,
    #[serde(default)]
    choices: FirstChoice,
    #[serde(default)]
    usage: Option<Usage>,
}

#[derive(Deserialize, Default)]
struct Usage {
    #[serde(default)]
    prompt_tokens: Option<u64>,
    #[serde(default)]
    completion_tokens: Option<u64>,
}

#[derive(Deserialize)]
struct Choice {
    message: Message,
}

#[derive(Deserialize)]
struct Message {
    #[serde(default)]
    content: Option<Content>,
}

/// A message's content: a string, or parts (some servers), of which only the text is kept, joined.
struct Content(String);

/// The first of the `choices`; the rest are skipped unread.
#[derive(Default)]
struct FirstChoice(Option<Choice>);

impl<'de> Deserialize<'de> for FirstChoice {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = FirstChoice;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a list of choices")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<FirstChoice, A::Error> {
                let first = seq.next_element::<Choice>()?;
                while seq.next_element::<serde::de::IgnoredAny>()?.is_some() {}
                Ok(FirstChoice(first))
            }
        }
        d.deserialize_seq(V)
    }
}

impl<'de> Deserialize<'de> for Content {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        #[derive(Deserialize)]
        struct Part {
            #[serde(default)]
            text: Option<String>,
        }
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Content;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a string or a list of content parts")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<Content, E> {
                Ok(Content(s.to_owned()))
            }
            fn visit_string<E: serde::de::Error>(self, s: String) -> std::result::Result<Content, E> {
                Ok(Content(s))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<Content, A::Error> {
                let (mut text, mut n) = (String::new(), 0usize);
                while let Some(part) = seq.next_element::<Part>()? {
                    n += 1;
                    if n > MAX_CONTENT_PARTS {
                        return Err(serde::de::Error::custom(format!("more than {MAX_CONTENT_PARTS} content parts")));
                    }
                    text.push_str(part.text.as_deref().unwrap_or(""));
                }
                Ok(Content(text))
            }
        }
        d.deserialize_any(V)
    }
}

/// The answer text, the model and the usage of a chat completion body.
fn parse_completion(text: &str, asked: &str) -> std::result::Result<Outcome, String> {
    let v: Completion = serde_json::from_str(text)
        .map_err(|e| format!("the answer is not JSON or not a chat completion ({e}): {}", snippet(text)))?;
    let Some(Content(content)) = v.choices.0.and_then(|c| c.message.content) else {
        return Err(format!(
            "the answer has no choices[0].message.content; expected a chat completion: {}",
            snippet(text)
        ));
    };
    let usage = v.usage.unwrap_or_default();
    let tokens = |t: Option<u64>| t.and_then(|t| u32::try_from(t).ok());
    Ok(Outcome {
        raw: Some(content),
        model: v.model.filter(|m| !m.is_empty()).unwrap_or_else(|| asked.to_owned()),
        prompt_tokens: tokens(usage.prompt_tokens),
        completion_tokens: tokens(usage.completion_tokens),
        ..Outcome::default()
    })
}

/// A number in [0, 1) from `key` and `attempt` (FNV-1a), so retries spread out but reruns wait alike.
fn jitter(key: &str, attempt: u32) -> f64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in key.bytes().chain(attempt.to_le_bytes()) {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Standard base64 with padding.
pub fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n =
            (u32::from(c[0]) << 16) | (u32::from(*c.get(1).unwrap_or(&0)) << 8) | u32::from(*c.get(2).unwrap_or(&0));
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            s.push(if i <= c.len() { ABC[((n >> shift) & 63) as usize] as char } else { '=' });
        }
    }
    s
}

/// Successful answers kept across runs, one file each (a [`Store`] side cache).
#[derive(Debug, Clone)]
pub struct AnswerCache {
    store: Store,
}

/// The salt of the answers' keys: bumped whenever a kept answer could stand for another request.
const ANSWERS_SALT: &str = "sstg chat answers 2";

/// A kept answer.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Kept {
    key: String,
    outcome: Outcome,
}

impl AnswerCache {
    /// A cache in `dir` (made when the first answer is kept).
    pub fn new(dir: &Path) -> Self {
        Self { store: Store::at(dir, ANSWERS_SALT, "json") }
    }

    /// The key of a request: the endpoint and model, the prompt version and the digest of the content.
    pub fn key(endpoint: &str, prompt_version: &str, content_digest: &str) -> String {
        sstg_core::store::key(ANSWERS_SALT, &[endpoint, prompt_version, content_digest])
    }

    /// The answer kept for `key`, if any (a damaged file is no answer).
    pub fn get(&self, key: &str) -> Option<Outcome> {
        let k: Kept = serde_json::from_slice(&self.store.get(key)?).ok()?;
        (k.key == key && k.outcome.raw.is_some()).then_some(Outcome { cached: true, ..k.outcome })
    }

    /// Keeps a successful answer (a failed one is asked again next time).
    pub fn put(&self, key: &str, outcome: &Outcome) -> Result<()> {
        if outcome.raw.is_none() {
            return Ok(());
        }
        let text = serde_json::to_string(&Kept { key: key.to_owned(), outcome: outcome.clone() })
            .map_err(|e| Error::Internal(e.to_string()))?;
        self.store.put(key, text.as_bytes()).map_err(crate::error::io("writing", &self.store.path(key)))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_of_the_rfc_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }

    #[test]
    fn completions_are_read_and_bad_bodies_named() {
        let o = parse_completion(
            r#"{"model":"m-1","choices":[{"message":{"content":"{}"}}],"usage":{"prompt_tokens":9,"completion_tokens":2}}"#,
            "m",
        )
        .unwrap_or_default();
        assert_eq!(
            (o.raw.as_deref(), o.model.as_str(), o.prompt_tokens, o.completion_tokens),
            (Some("{}"), "m-1", Some(9), Some(2))
        );
        assert!(parse_completion("<html>bad gateway</html>", "m").is_err_and(|e| e.contains("not JSON")));
        // Parts are joined, unknown fields skipped, only the first choice read; too many parts are refused.
        let o = parse_completion(
            r#"{"id":1,"choices":[{"message":{"content":[{"text":"a"},{"type":"x"},{"text":"b"}]}},{"bad":[]}]}"#,
            "m",
        )
        .unwrap_or_default();
        assert_eq!((o.raw.as_deref(), o.model.as_str()), (Some("ab"), "m"));
        let many = format!(r#"{{"choices":[{{"message":{{"content":[{}]}}}}]}}"#, vec!["{}"; 2000].join(","));
        assert!(parse_completion(&many, "m").is_err_and(|e| e.contains("1024 content parts")));
        assert!(parse_completion(r#"{"choices":[]}"#, "m").is_err_and(|e| e.contains("choices[0]")));
    }
}
