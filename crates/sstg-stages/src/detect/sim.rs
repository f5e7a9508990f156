//! The simulated detector backend: the embedded world's detector over the capture's semantic images.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use sstg_ros::msg::{Image, Message as _};
use sstg_tables::views::ViewRow;
use sstg_world::detector::{Layout, Model, Profile, SemanticView, Tuning, respond_as};
use sstg_world::house::House;
use sstg_world::world::World;

use super::{Answer, Detector, PROMPT_VERSION};
use crate::error::{Error, Result};

/// The simulation-only semantic topic.
pub const SEMANTIC_TOPIC: &str = "/sim/semantic/image_raw";

struct SceneData {
    /// Survey epoch → the house its views show ([`World::house_at`]), and its digest (part of answer keys).
    houses: BTreeMap<u32, (House, String)>,
    /// stamp → (width, height, ids run-length encoded, SHA-256 of the image's bytes: part of answer keys, empty
    /// without a cache). A semantic image is a few dozen runs a row, so a building's tens of thousands of views
    /// take a few hundred MiB, where their pixels would take gigabytes.
    semantic: BTreeMap<i64, (u32, u32, Runs, String)>,
}

/// Instance ids as runs: (id, how many pixels in a row).
type Runs = Vec<(i32, u32)>;

/// `ids` as runs.
fn encode_runs(ids: impl Iterator<Item = i32>) -> Runs {
    let mut runs: Runs = Vec::new();
    for id in ids {
        match runs.last_mut() {
            Some((last, n)) if *last == id => *n += 1,
            _ => runs.push((id, 1)),
        }
    }
    runs.shrink_to_fit();
    runs
}

/// The ids `runs` hold.
fn decode_runs(runs: &[(i32, u32)]) -> Vec<i32> {
    runs.iter().flat_map(|&(id, n)| std::iter::repeat_n(id, n as usize)).collect()
}

/// The world's detector. Scenes are loaded on first use.
pub struct SimDetector {
    profile: Profile,
    tuning: Tuning,
    layout: Layout,
    seed: u64,
    world: World,
    captures: PathBuf,
    scenes: Mutex<BTreeMap<String, std::sync::Arc<SceneData>>>,
    /// Answers kept by content (the profile, seed, node, the house of its epoch and its semantic images), so a
    /// map re-made with a later survey computes only the new nodes' answers, as a live backend pays only for them.
    cache: Option<crate::chat::AnswerCache>,
    counts: [std::sync::atomic::AtomicUsize; 2],
}

impl SimDetector {
    /// A detector over `world` and its captures (`captures/<scene>/`), keeping its answers in `answers`: the
    /// profile as documented, sent four views ([`Self::tuned`] for the rest).
    pub fn new(profile: &str, seed: u64, world: &Path, captures: &Path, answers: Option<&Path>) -> Result<Self> {
        let profile = Profile::parse_or_explain(profile, "detect.profile").map_err(Error::BadInput)?;
        Ok(Self {
            profile,
            tuning: Tuning::default(),
            layout: Layout::Views,
            seed,
            world: World::open(world)?,
            captures: captures.to_path_buf(),
            scenes: Mutex::new(BTreeMap::new()),
            cache: answers.map(crate::chat::AnswerCache::new),
            counts: Default::default(),
        })
    }

    /// The same detector with its free knobs scaled by `tuning`, sent its views in `layout`.
    pub fn tuned(self, tuning: Tuning, layout: Layout) -> Result<Self> {
        tuning.check("detect.tuning").map_err(Error::BadInput)?;
        Ok(Self { tuning, layout, ..self })
    }

    fn scene(&self, scene: &str) -> Result<std::sync::Arc<SceneData>> {
        if let Some(s) = self.scenes.lock().ok().and_then(|m| m.get(scene).cloned()) {
            return Ok(s);
        }
        // Only the semantic images are kept as each survey's recording is read, each as runs as soon as it is
        // read.
        let mut semantic = BTreeMap::new();
        let mut failed = None;
        let bags = crate::scene_recordings(&self.captures, scene)?;
        for bag in &bags {
            sstg_ros::read::read_recording_each(bag, &mut |m| {
                if m.topic != SEMANTIC_TOPIC || failed.is_some() {
                    return;
                }
                match self.semantic_image(bag, &m.data) {
                    Ok((stamp, image)) => {
                        semantic.insert(stamp, image);
                    }
                    Err(e) => failed = Some(e),
                }
            })?;
            if let Some(e) = failed.take() {
                return Err(e);
            }
        }
        let mut houses = BTreeMap::new();
        for stamp in semantic.keys() {
            let epoch = sstg_world::survey::epoch_of_stamp(*stamp);
            if let std::collections::btree_map::Entry::Vacant(slot) = houses.entry(epoch) {
                slot.insert(digested(self.world.house_at(scene, epoch)?)?);
            }
        }
        if houses.is_empty() {
            houses.insert(1, digested(self.world.house(scene)?)?);
        }
        let data = std::sync::Arc::new(SceneData { houses, semantic });
        if let Ok(mut m) = self.scenes.lock() {
            m.insert(scene.to_owned(), data.clone());
        }
        Ok(data)
    }
}

impl SimDetector {
    /// One `/sim/semantic/image_raw` message of `bag`: its stamp, size, runs and digest.
    fn semantic_image(&self, bag: &Path, data: &[u8]) -> Result<(i64, (u32, u32, Runs, String))> {
        let img = Image::decode(data)?;
        if img.encoding != "32SC1" || img.data.len() != 4 * (img.width * img.height) as usize {
            return Err(Error::BadFile {
                path: bag.to_path_buf(),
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
        let ids = img.data.chunks_exact(4).map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        // Taken only when answers are kept (the key is built only then).
        let digest = self.cache.as_ref().map(|_| sstg_core::ids::sha256_hex(&img.data)).unwrap_or_default();
        Ok((img.header.stamp.to_ns(), (img.width, img.height, encode_runs(ids), digest)))
    }
}

/// A house with the digest of its JSON.
fn digested(house: House) -> Result<(House, String)> {
    let text = serde_json::to_vec(&house).map_err(|e| Error::Internal(format!("house does not serialise: {e}")))?;
    let digest = sstg_core::ids::sha256_hex(&text);
    Ok((house, digest))
}

impl Detector for SimDetector {
    fn notes(&self) -> Vec<String> {
        let [computed, cached] = self.counts.each_ref().map(|c| c.load(std::sync::atomic::Ordering::Relaxed));
        if self.cache.is_none() {
            return Vec::new();
        }
        vec![format!("{computed} nodes answered by the simulated detector; {cached} from the answer cache")]
    }

    fn release(&self, scene: &str) {
        if let Ok(mut m) = self.scenes.lock() {
            m.remove(scene);
        }
    }

    fn respond(&self, scene: &str, node_id: u32, views: &[&ViewRow]) -> Result<Answer> {
        let data = self.scene(scene)?;
        let mut sem = Vec::new();
        let pixels: Vec<Vec<i32>> = views
            .iter()
            .map(|v| data.semantic.get(&v.stamp_ns).map(|s| decode_runs(&s.2)).unwrap_or_default())
            .collect();
        for (v, ids) in views.iter().zip(&pixels) {
            let Some((w, h, _, digest)) = data.semantic.get(&v.stamp_ns) else {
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
            let hfov_deg = 2.0 * (f64::from(*w) / (2.0 * v.fx)).atan().to_degrees();
            let map_from_camera = nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(v.camera_x_m, v.camera_y_m, v.camera_z_m),
                nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    v.camera_qw,
                    v.camera_qx,
                    v.camera_qy,
                    v.camera_qz,
                )),
            );
            sem.push((
                SemanticView { width: *w, height: *h, ids, hfov_deg, map_from_camera: Some(map_from_camera) },
                digest,
            ));
        }
        // A node's views are one survey's: the house of their epoch is the one they show.
        let epoch = views.first().map_or(1, |v| sstg_world::survey::epoch_of_stamp(v.stamp_ns));
        let (house, house_digest) = data
            .houses
            .get(&epoch)
            .or_else(|| data.houses.values().next_back())
            .ok_or_else(|| Error::Internal(format!("scene {scene}: no house loaded for the simulated detector")))?;
        let key = self.cache.as_ref().map(|_| {
            let mut content =
                format!("{}\u{1e}{}\u{1e}{scene}\u{1e}{node_id}\u{1e}{house_digest}", self.profile.name(), self.seed);
            // The ids' little-endian bytes are the image's own bytes, so their digest was taken as it was read.
            for (v, digest) in &sem {
                let _ = write!(content, "\u{1e}{}x{}@{:x}:{digest}", v.width, v.height, v.hfov_deg.to_bits());
            }
            if !self.layout.is_views() {
                let _ = write!(content, "\u{1e}layout {:?}", self.layout);
            }
            if !self.tuning.is_default() {
                let _ = write!(content, "\u{1e}tuning {}", serde_json::to_string(&self.tuning).unwrap_or_default());
            }
            let model = format!("sim model {}", sstg_world::detector::MODEL_VERSION);
            crate::chat::AnswerCache::key(&model, PROMPT_VERSION, &sstg_core::ids::sha256_hex(content.as_bytes()))
        });
        let kept = match (&self.cache, &key) {
            (Some(c), Some(k)) => c.get(k).and_then(|o| o.raw),
            _ => None,
        };
        let raw = if let Some(raw) = kept {
            self.counts[1].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            raw
        } else {
            let views: Vec<SemanticView<'_>> = sem.iter().map(|(v, _)| *v).collect();
            let model = Model { profile: self.profile, tuning: self.tuning };
            let raw = respond_as(model, self.seed, house, node_id, &views, self.layout);
            self.counts[0].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            if let (Some(c), Some(k)) = (&self.cache, &key) {
                let outcome = crate::chat::Outcome {
                    raw: Some(raw.clone()),
                    model: self.profile.model().into(),
                    ..Default::default()
                };
                c.put(k, &outcome)?;
            }
            raw
        };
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
