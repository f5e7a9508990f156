//! The live verifier (`verify.backend = "openai"`): at each candidate STOP the embedded world renders the four
//! arrival views a robot would take there (view 0 facing the object estimate; [`sstg_world::verifier::arrival_views`],
//! the views the simulated verifier looks at), and a chat-completions endpoint ([`crate::chat`]) is asked whether
//! the target is there, with the arrival prompt (`pipelines/prompts/<version>.txt`, `{category}` filled in), then
//! `ARRIVAL VIEW k:` and the view as a JPEG data URL for k = 0..3. Its answer is parsed by the stage's
//! `parse_answer`, and the depth rule reads the rendered depth, as for the simulated verifier.
//!
//! Departure from the paper's request: its `REFERENCE:` image (the mapping view with the hypothesis' box drawn) is
//! not sent; the prompt names the category instead.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use serde_json::{Value, json};
use sstg_core::ids::Sha256;
use sstg_tables::responses::Status;

use super::{Depth, Request, Response, Verifier};
use crate::chat::{AnswerCache, ChatClient, ChatParams};
use crate::error::{Error, Result};

/// The arrival prompts, embedded from `pipelines/prompts/`.
pub const PROMPTS: &[(&str, &str)] =
    &[("sstg-arrival-v1", include_str!("../../../../pipelines/prompts/sstg-arrival-v1.txt"))];

/// The prompt text of `version`.
pub fn prompt(version: &str) -> Result<&'static str> {
    PROMPTS.iter().find(|(v, _)| *v == version).map(|(_, t)| *t).ok_or_else(|| {
        let known: Vec<&str> = PROMPTS.iter().map(|(v, _)| *v).collect();
        Error::BadInput(format!("verify.prompt {version:?}: the prompts are {}", known.join(", ")))
    })
}

type SceneData = Arc<sstg_world::scene::Scene>;

/// A verifier on a live endpoint, looking through the embedded world's camera.
pub struct OpenAiVerifier {
    client: ChatClient,
    endpoint: String,
    version: String,
    prompt: &'static str,
    cache: Option<AnswerCache>,
    scale: f64,
    world: sstg_world::world::World,
    scenes: std::sync::Mutex<BTreeMap<String, SceneData>>,
    errors: std::sync::Mutex<Vec<String>>,
}

impl OpenAiVerifier {
    /// A verifier on `params`' endpoint over the world in `dir`, answers kept in `cache` when given.
    pub fn new(params: &ChatParams, version: &str, scale: f64, dir: &Path, cache: Option<&Path>) -> Result<Self> {
        Ok(Self {
            client: ChatClient::new(params, "verify.openai")?,
            endpoint: params.answer_key(),
            version: version.to_owned(),
            prompt: prompt(version)?,
            cache: cache.map(AnswerCache::new),
            scale,
            world: sstg_world::world::World::open(dir)?,
            scenes: std::sync::Mutex::default(),
            errors: std::sync::Mutex::default(),
        })
    }

    fn scene(&self, id: &str) -> Result<SceneData> {
        if let Some(s) = self.scenes.lock().ok().and_then(|m| m.get(id).cloned()) {
            return Ok(s);
        }
        let scene = Arc::new(sstg_world::scene::Scene::new(&self.world.house(id)?));
        if let Ok(mut m) = self.scenes.lock() {
            m.insert(id.to_owned(), scene.clone());
        }
        Ok(scene)
    }

    /// Requests in flight at once.
    pub fn concurrency(&self) -> usize {
        self.client.concurrency()
    }

    /// The failed requests so far (candidate signature: why), and the HTTP requests sent.
    pub fn failures(&self) -> (Vec<String>, u64) {
        (self.errors.lock().map(|e| e.clone()).unwrap_or_default(), self.client.sent())
    }
}

impl Verifier for OpenAiVerifier {
    fn name(&self) -> String {
        "openai".into()
    }

    fn verify(&self, r: &Request) -> Result<Response> {
        let scene = self.scene(&r.scene_id)?;
        let (camera, views) = sstg_world::verifier::arrival_views(&scene, &r.stop, &r.object, self.scale)?;
        let mut jpegs = Vec::new();
        for v in &views {
            let mut jpeg = Vec::new();
            jpeg_encoder::Encoder::new(&mut jpeg, 90)
                .encode(&v.rgb, camera.width as u16, camera.height as u16, jpeg_encoder::ColorType::Rgb)
                .map_err(|e| Error::Internal(format!("encoding an arrival view as JPEG: {e}")))?;
            jpegs.push(jpeg);
        }
        let images: Vec<(&str, &[u8])> = jpegs.iter().map(|j| ("image/jpeg", j.as_slice())).collect();
        let (content, hex) = content(&self.client, self.prompt, &r.category, &images);
        let key = AnswerCache::key(&self.endpoint, &self.version, &hex);
        let outcome = if let Some(o) = self.cache.as_ref().and_then(|c| c.get(&key)) {
            o
        } else {
            let o = self.client.complete(&self.client.body(&content, None), &key);
            if let Some(c) = &self.cache {
                c.put(&key, &o)?;
            }
            o
        };
        if let Some(raw) = outcome.raw {
            let depth = Depth::Views(camera.width, camera.height, views.into_iter().map(|v| v.depth_m).collect());
            return Ok(Response { status: Status::Ok, raw: Some(raw), depth });
        }
        if let (Some(why), Ok(mut e)) = (outcome.error, self.errors.lock()) {
            e.push(format!("{}: {why}", r.signature));
        }
        Ok(Response { status: Status::RequestError, raw: None, depth: Depth::Measured(None) })
    }
}

/// The arrival request's content: the prompt for `category`, then `ARRIVAL VIEW k:` and each image; and the
/// SHA-256 of what was asked (the answer cache's key).
fn content(client: &ChatClient, prompt: &str, category: &str, images: &[(&str, &[u8])]) -> (Vec<Value>, String) {
    let text = prompt.replace("{category}", category);
    let mut digest = Sha256::new();
    digest.update(text.as_bytes());
    let mut content = vec![json!({"type": "text", "text": text})];
    for (k, (mime, bytes)) in images.iter().enumerate() {
        let label = format!("ARRIVAL VIEW {k}:");
        digest.update(label.as_bytes());
        digest.update(bytes);
        content.push(json!({"type": "text", "text": label}));
        content.push(client.image_part(mime, bytes));
    }
    (content, digest.hex())
}

/// One view a robot took on arrival, as it sent it.
#[derive(Debug, Clone)]
pub struct PostedView {
    /// `image/jpeg` or `image/png`.
    pub mime: &'static str,
    /// The colour image's bytes.
    pub colour: Vec<u8>,
    /// Depth image width, pixels.
    pub width: u32,
    /// Depth image height, pixels.
    pub height: u32,
    /// Depth, metres, row-major (0: no return).
    pub depth_m: Vec<f32>,
}

/// The live verifier on a robot's own arrival views (`sstg serve`): the same prompt and request as
/// [`OpenAiVerifier`], with the robot's images instead of rendered ones, and the depth rule on the robot's depth.
pub struct ViewsVerifier {
    client: ChatClient,
    prompt: &'static str,
    endpoint: String,
}

impl ViewsVerifier {
    /// A verifier on `params`' endpoint with the arrival prompt `version`.
    pub fn new(params: &ChatParams, version: &str) -> Result<Self> {
        Ok(Self {
            client: ChatClient::new(params, "verifier")?,
            prompt: prompt(version)?,
            endpoint: params.base_url.clone(),
        })
    }

    /// The endpoint's root (for logs: never its key).
    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// Asks whether `category` is in `views` (all four depth images of one size); with why the request failed, if it
    /// did (the endpoint's key is never in it).
    pub fn verify_views(&self, category: &str, views: &[PostedView]) -> (Response, Option<String>) {
        let images: Vec<(&str, &[u8])> = views.iter().map(|v| (v.mime, v.colour.as_slice())).collect();
        let (content, hex) = content(&self.client, self.prompt, category, &images);
        let outcome = self.client.complete(&self.client.body(&content, None), &hex);
        if let (Some(raw), Some(first)) = (outcome.raw, views.first()) {
            let depth = Depth::Views(first.width, first.height, views.iter().map(|v| v.depth_m.clone()).collect());
            return (Response { status: Status::Ok, raw: Some(raw), depth }, None);
        }
        let none = Response { status: Status::RequestError, raw: None, depth: Depth::Measured(None) };
        (none, Some(outcome.error.unwrap_or_else(|| "no views".into())))
    }
}
