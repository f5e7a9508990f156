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

use serde_json::json;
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
        let text = self.prompt.replace("{category}", &r.category);
        let mut digest = Sha256::new();
        digest.update(text.as_bytes());
        let mut content = vec![json!({"type": "text", "text": text})];
        for (k, v) in views.iter().enumerate() {
            let mut jpeg = Vec::new();
            jpeg_encoder::Encoder::new(&mut jpeg, 90)
                .encode(&v.rgb, camera.width as u16, camera.height as u16, jpeg_encoder::ColorType::Rgb)
                .map_err(|e| Error::Internal(format!("encoding an arrival view as JPEG: {e}")))?;
            let label = format!("ARRIVAL VIEW {k}:");
            digest.update(label.as_bytes());
            digest.update(&jpeg);
            content.push(json!({"type": "text", "text": label}));
            content.push(self.client.image_part("image/jpeg", &jpeg));
        }
        let hex = digest.hex();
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
