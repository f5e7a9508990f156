//! The live backend (`detect.backend = "openai"`): each node's four views, from `frames`, go to a
//! chat-completions endpoint ([`crate::chat`]) with the grounding prompt; the raw answer comes back unchanged
//! and is parsed by the stage like any other.
//!
//! The request is the prompt (a versioned data file, `pipelines/prompts/<version>.txt`, its version recorded in
//! `responses.prompt_version`), then `VIEW k:` and the view as a data URL for k = 0..3, as the paper's requests
//! interleave them. A raw `rgb8` frame is sent as a JPEG (quality 90); a frame recorded compressed (JPEG or PNG)
//! is sent as recorded. Answers go through the answer cache keyed by the endpoint, the model, the prompt version
//! and the digest of the request's text and image bytes, so a re-run, or a run killed half way, asks only for
//! what it has not been answered.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use serde_json::{Value, json};
use sstg_core::ids::Sha256;
use sstg_tables::frames::FrameRow;
use sstg_tables::io::read_table;
use sstg_tables::responses::Status;
use sstg_tables::views::ViewRow;

use super::{Answer, Detector};
use crate::chat::{AnswerCache, ChatClient, ChatParams};
use crate::error::{Error, Result};

/// A versioned prompt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Prompt {
    /// Its version (the file stem).
    pub version: &'static str,
    /// Its text.
    pub text: &'static str,
}

/// The grounding prompts, embedded from `pipelines/prompts/`.
pub const PROMPTS: &[Prompt] = &[Prompt {
    version: "sstg-grounding-v1",
    text: include_str!("../../../../pipelines/prompts/sstg-grounding-v1.txt"),
}];

/// The prompt of `version`.
pub fn prompt(version: &str) -> Result<Prompt> {
    PROMPTS.iter().copied().find(|p| p.version == version).ok_or_else(|| {
        let known: Vec<&str> = PROMPTS.iter().map(|p| p.version).collect();
        Error::BadInput(format!("detect.prompt {version:?}: the prompts are {}", known.join(", ")))
    })
}

/// The answer's JSON schema, for endpoints with structured output (`response_format = "json_schema"`).
fn schema() -> Value {
    json!({
        "type": "object",
        "properties": {"detections": {"type": "array", "items": {
            "type": "object",
            "properties": {
                "view_index": {"type": "integer"},
                "category": {"type": "string"},
                "bbox_norm": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4},
                "confidence": {"type": "number"}
            },
            "required": ["view_index", "category", "bbox_norm", "confidence"]
        }}},
        "required": ["detections"]
    })
}

/// Frames of one scene by (node, view).
type SceneFrames = Arc<BTreeMap<(u32, u32), FrameRow>>;

/// A detector on a live endpoint.
pub struct OpenAiDetector {
    client: ChatClient,
    endpoint: String,
    prompt: Prompt,
    cache: Option<AnswerCache>,
    frames: PathBuf,
    loaded: Mutex<BTreeMap<String, SceneFrames>>,
    cached: std::sync::atomic::AtomicUsize,
}

impl OpenAiDetector {
    /// A detector sending the views of `frames` (the directory that holds the table) to `params`' endpoint, with
    /// answers kept in `cache` when given.
    pub fn new(params: &ChatParams, prompt_version: &str, frames: &Path, cache: Option<&Path>) -> Result<Self> {
        Ok(Self {
            client: ChatClient::new(params, "detect.openai")?,
            endpoint: params.answer_key(),
            prompt: prompt(prompt_version)?,
            cache: cache.map(AnswerCache::new),
            frames: frames.to_path_buf(),
            loaded: Mutex::new(BTreeMap::new()),
            cached: std::sync::atomic::AtomicUsize::new(0),
        })
    }

    fn scene(&self, scene: &str) -> Result<SceneFrames> {
        let mut loaded = self.loaded.lock().map_err(|_| Error::Internal("a detector thread panicked".into()))?;
        if let Some(f) = loaded.get(scene) {
            return Ok(f.clone());
        }
        let rows: Vec<FrameRow> = read_table(&self.frames, Some(scene))?;
        let map: SceneFrames = Arc::new(rows.into_iter().map(|f| ((f.node_id, f.view_index), f)).collect());
        loaded.insert(scene.to_owned(), map.clone());
        Ok(map)
    }

    /// The request content and its digest, or why the node cannot be asked about.
    fn content(
        &self,
        frames: &SceneFrames,
        node: u32,
        views: &[&ViewRow],
    ) -> std::result::Result<(Vec<Value>, String), String> {
        let mut digest = Sha256::new();
        digest.update(self.prompt.text.as_bytes());
        let mut content = vec![json!({"type": "text", "text": self.prompt.text})];
        for v in views {
            let f = frames.get(&(node, v.view_index)).ok_or_else(|| {
                format!("view {} of node {node} has no frame (ingest with keep_frames = true)", v.view_index)
            })?;
            let (mime, bytes) = image_of(f)?;
            let label = format!("VIEW {}:", v.view_index);
            digest.update(label.as_bytes());
            digest.update(&bytes);
            content.push(json!({"type": "text", "text": label}));
            content.push(self.client.image_part(mime, &bytes));
        }
        let hex = digest.hex();
        Ok((content, hex))
    }

    /// HTTP requests sent, and answers taken from the cache.
    pub fn counts(&self) -> (u64, usize) {
        (self.client.sent(), self.cached.load(std::sync::atomic::Ordering::Relaxed))
    }
}

/// A frame's colour image as sent: JPEG for raw pixels, the recorded bytes for a compressed image (its MIME type
/// and bytes).
pub fn image_of(f: &FrameRow) -> std::result::Result<(&'static str, Vec<u8>), String> {
    match f.rgb_encoding.as_str() {
        "jpeg" | "jpg" => Ok(("image/jpeg", f.rgb.clone())),
        "png" => Ok(("image/png", f.rgb.clone())),
        "rgb8" => {
            let (w, h) = (f.rgb_width, f.rgb_height);
            let (Ok(w16), Ok(h16)) = (u16::try_from(w), u16::try_from(h)) else {
                return Err(format!("a {w}x{h} image is too large to send as JPEG"));
            };
            if f.rgb.len() != 3 * w as usize * h as usize {
                return Err(format!("rgb8 frame of {} bytes; expected {w}x{h}x3", f.rgb.len()));
            }
            let mut out = Vec::new();
            jpeg_encoder::Encoder::new(&mut out, 90)
                .encode(&f.rgb, w16, h16, jpeg_encoder::ColorType::Rgb)
                .map_err(|e| format!("encoding a JPEG: {e}"))?;
            Ok(("image/jpeg", out))
        }
        other => Err(format!("frame encoding {other:?}; expected rgb8, jpeg or png")),
    }
}

impl Detector for OpenAiDetector {
    fn respond(&self, scene: &str, node_id: u32, views: &[&ViewRow]) -> Result<Answer> {
        let frames = self.scene(scene)?;
        let answer = |o: crate::chat::Outcome| Answer {
            status: if o.raw.is_some() { Status::Ok } else { Status::RequestError },
            raw: o.raw,
            error: o.error,
            model: o.model,
            prompt_version: self.prompt.version.to_owned(),
            latency_s: Some(o.latency_s),
            prompt_tokens: o.prompt_tokens,
            completion_tokens: o.completion_tokens,
        };
        let (content, digest) = match self.content(&frames, node_id, views) {
            Ok(c) => c,
            Err(why) => {
                return Ok(Answer {
                    status: Status::RequestError,
                    error: Some(why),
                    latency_s: None,
                    ..answer(crate::chat::Outcome::default())
                });
            }
        };
        let key = AnswerCache::key(&self.endpoint, self.prompt.version, &digest);
        if let Some(o) = self.cache.as_ref().and_then(|c| c.get(&key)) {
            self.cached.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return Ok(answer(o));
        }
        let body = self.client.body(&content, Some(&schema()));
        let o = self.client.complete(&body, &key);
        if let Some(c) = &self.cache {
            c.put(&key, &o)?;
        }
        Ok(answer(o))
    }

    fn release(&self, scene: &str) {
        if let Ok(mut l) = self.loaded.lock() {
            l.remove(scene);
        }
    }

    fn concurrency(&self) -> Option<usize> {
        Some(self.client.concurrency())
    }

    fn notes(&self) -> Vec<String> {
        let (sent, cached) = self.counts();
        vec![format!("{} HTTP requests sent; {cached} answers from the answer cache", sent)]
    }
}
