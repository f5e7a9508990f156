//! The simulated detector backend: the embedded world's detector over the capture's semantic images.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use sstg_ros::msg::{Image, Message as _};
use sstg_tables::views::ViewRow;
use sstg_world::detector::{Profile, SemanticView, respond};
use sstg_world::house::House;
use sstg_world::world::World;

use super::{Answer, Detector, PROMPT_VERSION};
use crate::error::{Error, Result};

/// The simulation-only semantic topic.
pub const SEMANTIC_TOPIC: &str = "/sim/semantic/image_raw";

struct SceneData {
    house: House,
    /// stamp → (width, height, ids)
    semantic: BTreeMap<i64, (u32, u32, Vec<i32>)>,
}

/// The world's detector. Scenes are loaded on first use.
pub struct SimDetector {
    profile: Profile,
    seed: u64,
    world: World,
    captures: PathBuf,
    scenes: Mutex<BTreeMap<String, std::sync::Arc<SceneData>>>,
}

impl SimDetector {
    /// A detector over `world` and its captures (`captures/<scene>/`).
    pub fn new(profile: &str, seed: u64, world: &Path, captures: &Path) -> Result<Self> {
        let profile = Profile::parse_or_explain(profile, "detect.profile").map_err(Error::BadInput)?;
        Ok(Self {
            profile,
            seed,
            world: World::open(world)?,
            captures: captures.to_path_buf(),
            scenes: Mutex::new(BTreeMap::new()),
        })
    }

    fn scene(&self, scene: &str) -> Result<std::sync::Arc<SceneData>> {
        if let Some(s) = self.scenes.lock().ok().and_then(|m| m.get(scene).cloned()) {
            return Ok(s);
        }
        let house = self.world.house(scene)?;
        let bag = if self.captures.join(scene).exists() { self.captures.join(scene) } else { self.captures.clone() };
        // Only the semantic images are kept as the recording is read.
        let mut images = Vec::new();
        sstg_ros::read::read_recording_each(&bag, &mut |m| {
            if m.topic == SEMANTIC_TOPIC {
                images.push(m);
            }
        })?;
        let mut semantic = BTreeMap::new();
        for m in &images {
            let img = Image::decode(&m.data)?;
            if img.encoding != "32SC1" || img.data.len() != 4 * (img.width * img.height) as usize {
                return Err(Error::BadFile {
                    path: bag.clone(),
                    problem: format!(
                        "{SEMANTIC_TOPIC} at {} ns: {} {}x{} with {} bytes; expected 32SC1 instance ids",
                        img.header.stamp.to_ns(),
                        img.encoding,
                        img.width,
                        img.height,
                        img.data.len()
                    ),
                });
            }
            let ids = img.data.chunks_exact(4).map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
            semantic.insert(img.header.stamp.to_ns(), (img.width, img.height, ids));
        }
        drop(images);
        let data = std::sync::Arc::new(SceneData { house, semantic });
        if let Ok(mut m) = self.scenes.lock() {
            m.insert(scene.to_owned(), data.clone());
        }
        Ok(data)
    }
}

impl Detector for SimDetector {
    fn release(&self, scene: &str) {
        if let Ok(mut m) = self.scenes.lock() {
            m.remove(scene);
        }
    }

    fn respond(&self, scene: &str, node_id: u32, views: &[&ViewRow]) -> Result<Answer> {
        let data = self.scene(scene)?;
        let mut sem = Vec::new();
        for v in views {
            let Some((w, h, ids)) = data.semantic.get(&v.stamp_ns) else {
                return Ok(Answer {
                    raw: None,
                    error: Some(format!(
                        "no {SEMANTIC_TOPIC} image at {} ns for node {node_id} view {} (the simulated detector needs the \
                         simulation's semantic images)",
                        v.stamp_ns, v.view_index
                    )),
                    status: sstg_tables::responses::Status::RequestError,
                    model: self.profile.model().into(),
                    prompt_version: PROMPT_VERSION.into(),
                    latency_s: None,
                    prompt_tokens: None,
                    completion_tokens: None,
                });
            };
            sem.push(SemanticView { width: *w, height: *h, ids });
        }
        let raw = respond(self.profile, self.seed, &data.house, node_id, &sem);
        Ok(Answer {
            raw: Some(raw),
            error: None,
            status: sstg_tables::responses::Status::Ok,
            model: self.profile.model().into(),
            prompt_version: PROMPT_VERSION.into(),
            // No latency: a simulated answer takes no time worth recording, and tables stay byte-identical.
            latency_s: None,
            prompt_tokens: None,
            completion_tokens: None,
        })
    }
}
