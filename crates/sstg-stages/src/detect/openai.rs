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
//!
//! With `detect.layout = "panorama2x2"` (the paper's local Qwen lane) the request is the panorama prompt and one
//! 1280×720 JPEG tiling the four views 2×2 (each resized to its 640×360 tile, bilinear), and the answer is read
//! by `qwen-panorama-v1`.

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
use sstg_world::detector::{Layout, PANORAMA_TILE};

/// A versioned prompt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Prompt {
    /// Its version (the file stem).
    pub version: &'static str,
    /// Its text.
    pub text: &'static str,
    /// The layout of the views it describes.
    pub layout: Layout,
}

/// The grounding prompts, embedded from `pipelines/prompts/`.
pub const PROMPTS: &[Prompt] = &[
    Prompt {
        version: "sstg-grounding-v1",
        text: include_str!("../../../../pipelines/prompts/sstg-grounding-v1.txt"),
        layout: Layout::Views,
    },
    Prompt {
        version: "sstg-grounding-panorama-v1",
        text: include_str!("../../../../pipelines/prompts/sstg-grounding-panorama-v1.txt"),
        layout: Layout::Panorama2x2,
    },
    Prompt {
        version: "sstg-grounding-open-v1",
        text: include_str!("../../../../pipelines/prompts/sstg-grounding-open-v1.txt"),
        layout: Layout::Views,
    },
];

/// Where a prompt lists the categories it asks for (`detect.categories`, joined by ", ").
pub const CATEGORIES_SLOT: &str = "{categories}";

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
    /// The prompt's text with its categories filled in.
    text: String,
    layout: Layout,
    cache: Option<AnswerCache>,
    frames: PathBuf,
    loaded: Mutex<BTreeMap<String, SceneFrames>>,
    cached: std::sync::atomic::AtomicUsize,
}

impl OpenAiDetector {
    /// A detector sending the views of `frames` (the directory that holds the table) to `params`' endpoint, with
    /// answers kept in `cache` when given.
    pub fn new(
        params: &ChatParams,
        prompt_version: &str,
        layout: Layout,
        frames: &Path,
        cache: Option<&Path>,
    ) -> Result<Self> {
        Ok(Self {
            client: ChatClient::new(params, "detect.openai")?,
            endpoint: params.answer_key(),
            prompt: prompt(prompt_version)?,
            text: prompt(prompt_version)?.text.replace(CATEGORIES_SLOT, &sstg_core::categories::CATEGORIES.join(", ")),
            layout,
            cache: cache.map(AnswerCache::new),
            frames: frames.to_path_buf(),
            loaded: Mutex::new(BTreeMap::new()),
            cached: std::sync::atomic::AtomicUsize::new(0),
        })
    }

    /// The same detector asking for `categories` (a prompt without [`CATEGORIES_SLOT`] is sent as written).
    #[must_use]
    pub fn with_categories(mut self, categories: &[String]) -> Self {
        self.text = self.prompt.text.replace(CATEGORIES_SLOT, &categories.join(", "));
        self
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
        digest.update(self.text.as_bytes());
        let mut content = vec![json!({"type": "text", "text": self.text})];
        if self.layout == Layout::Panorama2x2 {
            let mut tiles = Vec::new();
            for v in views {
                let f = frames.get(&(node, v.view_index)).ok_or_else(|| {
                    format!("view {} of node {node} has no frame (ingest with keep_frames = true)", v.view_index)
                })?;
                tiles.push((v.view_index, f));
            }
            let bytes = panorama(&tiles)?;
            digest.update(b"PANORAMA 2x2:");
            digest.update(&bytes);
            content.push(self.client.image_part("image/jpeg", &bytes));
            return Ok((content, digest.hex()));
        }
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

/// A frame's colour image as RGB8 pixels: its width, height and bytes.
pub fn pixels_of(f: &FrameRow) -> std::result::Result<(usize, usize, Vec<u8>), String> {
    let (w, h) = (f.rgb_width as usize, f.rgb_height as usize);
    let rgb = match f.rgb_encoding.as_str() {
        "rgb8" => f.rgb.clone(),
        "jpeg" | "jpg" => {
            let mut d = jpeg_decoder::Decoder::new(f.rgb.as_slice());
            let px = d.decode().map_err(|e| format!("the JPEG does not decode: {e}"))?;
            match d.info().map(|i| i.pixel_format) {
                Some(jpeg_decoder::PixelFormat::RGB24) => px,
                Some(jpeg_decoder::PixelFormat::L8) => px.iter().flat_map(|g| [*g; 3]).collect(),
                other => return Err(format!("JPEG pixel format {other:?}; expected RGB or greyscale")),
            }
        }
        "png" => {
            let mut decoder = png::Decoder::new(std::io::Cursor::new(f.rgb.as_slice()));
            decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
            let mut reader = decoder.read_info().map_err(|e| format!("the PNG does not decode: {e}"))?;
            let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
            let frame = reader.next_frame(&mut buf).map_err(|e| format!("the PNG does not decode: {e}"))?;
            let channels = frame.color_type.samples();
            buf.truncate(frame.buffer_size());
            buf.chunks_exact(channels)
                .flat_map(|p| if channels >= 3 { [p[0], p[1], p[2]] } else { [p[0]; 3] })
                .collect()
        }
        other => return Err(format!("frame encoding {other:?}; expected rgb8, jpeg or png")),
    };
    if rgb.len() != 3 * w * h {
        return Err(format!("{} colour bytes; expected {w}x{h}x3", rgb.len()));
    }
    Ok((w, h, rgb))
}

/// The 2×2 panorama of a node's views (view k in tile (k / 2, k % 2)), each resized to a 640×360 tile
/// (bilinear), as a JPEG (quality 90).
pub fn panorama(tiles: &[(u32, &FrameRow)]) -> std::result::Result<Vec<u8>, String> {
    let [tw, th] = PANORAMA_TILE.map(|x| x as usize);
    let (pw, ph) = (2 * tw, 2 * th);
    let mut out = vec![0u8; 3 * pw * ph];
    for (view, f) in tiles {
        if *view > 3 {
            return Err(format!("view {view}: the 2x2 panorama has views 0 to 3"));
        }
        let (w, h, rgb) = pixels_of(f).map_err(|e| format!("view {view}: {e}"))?;
        let (ox, oy) = (tw * (*view as usize % 2), th * (*view as usize / 2));
        for y in 0..th {
            let sy = ((y as f64 + 0.5) * h as f64 / th as f64 - 0.5).clamp(0.0, (h - 1) as f64);
            let (y0, fy) = (sy.floor() as usize, sy.fract());
            let y1 = (y0 + 1).min(h - 1);
            for x in 0..tw {
                let sx = ((x as f64 + 0.5) * w as f64 / tw as f64 - 0.5).clamp(0.0, (w - 1) as f64);
                let (x0, fx) = (sx.floor() as usize, sx.fract());
                let x1 = (x0 + 1).min(w - 1);
                for c in 0..3 {
                    let at = |xx: usize, yy: usize| f64::from(rgb[3 * (yy * w + xx) + c]);
                    let top = at(x0, y0) * (1.0 - fx) + at(x1, y0) * fx;
                    let bottom = at(x0, y1) * (1.0 - fx) + at(x1, y1) * fx;
                    out[3 * ((oy + y) * pw + ox + x) + c] = (top * (1.0 - fy) + bottom * fy).round() as u8;
                }
            }
        }
    }
    let mut jpeg = Vec::new();
    jpeg_encoder::Encoder::new(&mut jpeg, 90)
        .encode(&out, pw as u16, ph as u16, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| format!("encoding the panorama: {e}"))?;
    Ok(jpeg)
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
        // The panorama's answer is a bare list, as the local Qwen lane's: no schema for it.
        let schema = (self.layout == Layout::Views).then(schema);
        let body = self.client.body(&content, schema.as_ref());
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
