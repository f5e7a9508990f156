//! A generated world on disk: `world.json` (preset, seed, scenes), `scenes/<scene>.json` (each house) and
//! `content/<scene>.json.gz` (episodes and goals in Habitat's ObjectNav format: the evaluator lane).
//!
//! Generation is deterministic: the same preset, scene count and seed give byte-identical files. The
//! directory is written as `<dir>.partial` and renamed into place; an existing directory is replaced only if
//! it is a world (it holds `world.json`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::episodes::{EpisodeParams, make_episodes, write_content};
use crate::error::{Error, Result, io};
use crate::house::{House, HouseParams, generate};

/// A preset: how many scenes and episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// 2 scenes, 30 episodes: the paper's minival controls.
    Minival,
    /// 36 scenes, 1,000 episodes over the six categories: the paper's full validation split.
    Full,
}

impl Preset {
    /// Parses `minival` or `full`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "minival" => Ok(Self::Minival),
            "full" => Ok(Self::Full),
            other => Err(Error::BadInput(format!(
                "unknown preset {other:?}; the presets are minival (2 scenes, 30 episodes) and full (36 scenes, 1000 episodes)"
            ))),
        }
    }

    /// (scenes, episodes).
    pub fn size(self) -> (usize, usize) {
        match self {
            Self::Minival => (2, 30),
            Self::Full => (36, 1000),
        }
    }
}

/// `world.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldManifest {
    /// Format marker.
    pub sstg_world: u32,
    /// Preset.
    pub preset: Preset,
    /// Seed.
    pub seed: u64,
    /// Scene ids in scene-index order (seeds and topology use this order).
    pub scenes: Vec<String>,
    /// Episodes written.
    pub episodes: usize,
    /// House parameters.
    pub house: HouseParams,
}

/// A loaded world.
#[derive(Debug, Clone)]
pub struct World {
    /// Its directory.
    pub dir: PathBuf,
    /// The manifest.
    pub manifest: WorldManifest,
}

/// The scene id of scene `index` of a world with `seed`.
pub fn scene_id(seed: u64, index: usize) -> String {
    format!("{:05}-sstg{seed}", 800 + index)
}

/// `episodes` spread over `n` scenes as evenly as possible, earlier scenes taking the remainder.
pub(crate) fn episodes_per_scene(episodes: usize, n: usize) -> Vec<usize> {
    (0..n).map(|i| episodes / n + usize::from(i < episodes % n)).collect()
}

/// Generates a world into `out`.
pub fn generate_world(preset: Preset, scenes: Option<usize>, seed: u64, out: &Path) -> Result<World> {
    let (default_scenes, episodes) = preset.size();
    let n = scenes.unwrap_or(default_scenes);
    if n == 0 {
        return Err(Error::BadInput("--scenes must be at least 1".into()));
    }
    if out.exists() && !out.join("world.json").exists() {
        let empty = std::fs::read_dir(out).map_err(io("reading", out))?.next().is_none();
        if !empty {
            return Err(Error::BadInput(format!(
                "{} exists and is not an sstg world (no world.json); choose a new directory",
                out.display()
            )));
        }
    }
    let name = out.file_name().and_then(|n| n.to_str()).unwrap_or("world");
    let partial = out.with_file_name(format!("{name}.partial"));
    if partial.exists() {
        std::fs::remove_dir_all(&partial).map_err(io("removing", &partial))?;
    }
    std::fs::create_dir_all(partial.join("scenes")).map_err(io("creating", &partial))?;
    std::fs::create_dir_all(partial.join("content")).map_err(io("creating", &partial))?;
    let params = HouseParams {
        second_floor_probability: if preset == Preset::Minival { 0.0 } else { 0.2 },
        ..Default::default()
    };
    let ids: Vec<String> = (0..n).map(|i| scene_id(seed, i)).collect();
    let per = episodes_per_scene(episodes, n);
    let results: Vec<Result<usize>> = {
        use rayon::prelude::*;
        ids.par_iter()
            .enumerate()
            .map(|(i, id)| {
                let house = generate(id, seed.wrapping_mul(1_000_003).wrapping_add(i as u64), &params);
                let scene_json = serde_json::to_string(&house).map_err(|e| Error::BadInput(e.to_string()))?;
                let path = partial.join("scenes").join(format!("{id}.json"));
                sstg_core::fsx::write_atomic(&path, scene_json.as_bytes()).map_err(io("writing", &path))?;
                let mesh = house.floor_plan().build(&sstg_nav::build::floorplan::FloorPlanParams::default())?;
                let content = make_episodes(
                    &house,
                    &mesh,
                    &EpisodeParams { count: per[i], seed: seed + i as u64, ..Default::default() },
                )?;
                write_content(&partial.join("content").join(format!("{id}.json.gz")), &house, &content)?;
                Ok(content.episodes.len())
            })
            .collect()
    };
    let mut written = 0;
    for r in results {
        written += r?;
    }
    let manifest = WorldManifest { sstg_world: 1, preset, seed, scenes: ids, episodes: written, house: params };
    let text = serde_json::to_string_pretty(&manifest).map_err(|e| Error::BadInput(e.to_string()))?;
    sstg_core::fsx::write_atomic(&partial.join("world.json"), (text + "\n").as_bytes())
        .map_err(io("writing", &partial))?;
    sstg_core::fsx::replace_dir(&partial, out, &[]).map_err(io("renaming into place", out))?;
    World::open(out)
}

impl World {
    /// Opens a world directory.
    pub fn open(dir: &Path) -> Result<Self> {
        let path = dir.join("world.json");
        let text = std::fs::read_to_string(&path).map_err(|source| {
            if source.kind() == std::io::ErrorKind::NotFound {
                Error::BadInput(format!(
                    "{} is not an sstg world (no world.json); make one with `sstg world generate`",
                    dir.display()
                ))
            } else {
                Error::Io { action: "reading", path: path.clone(), source }
            }
        })?;
        let manifest: WorldManifest =
            serde_json::from_str(&text).map_err(|e| Error::BadFile { path, problem: e.to_string() })?;
        Ok(Self { dir: dir.to_path_buf(), manifest })
    }

    /// The index of `scene` (its position in the manifest), or an error listing the scenes.
    pub fn scene_index(&self, scene: &str) -> Result<usize> {
        self.manifest.scenes.iter().position(|s| s == scene).ok_or_else(|| {
            Error::BadInput(format!(
                "no scene {scene:?} in {}; its scenes are {}",
                self.dir.display(),
                self.manifest.scenes.join(", ")
            ))
        })
    }

    /// Where the first survey of `scene` stood, when this world is a changed copy of another
    /// (`scenes/<scene>.positions.json`, IEEE-754 bits, written by [`crate::rearrange::rearrange_world`]); `None` for a world
    /// surveyed at its own topology.
    pub fn survey_positions(&self, scene: &str) -> Result<Option<Vec<nalgebra::Point3<f64>>>> {
        let path = self.dir.join("scenes").join(format!("{scene}.positions.json"));
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(io("reading", &path))?;
        // Each position as the IEEE-754 bits of x, y, z (exact, as decimal text need not be).
        let points: Vec<[u64; 3]> = serde_json::from_str(&text).map_err(|e| Error::BadFile {
            path: path.clone(),
            problem: format!("{e}; expected [[x_bits, y_bits, z_bits], ...] (IEEE-754 bit patterns)"),
        })?;
        let point =
            |p: [u64; 3]| nalgebra::Point3::new(f64::from_bits(p[0]), f64::from_bits(p[1]), f64::from_bits(p[2]));
        let bad =
            points.iter().map(|p| point(*p)).position(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()));
        if let Some(i) = bad {
            return Err(Error::BadFile { path, problem: format!("position {i} is not finite") });
        }
        Ok(Some(points.into_iter().map(point).collect()))
    }

    /// Loads one house.
    pub fn house(&self, scene: &str) -> Result<House> {
        self.scene_index(scene)?;
        let path = self.dir.join("scenes").join(format!("{scene}.json"));
        let text = std::fs::read_to_string(&path).map_err(io("reading", &path))?;
        serde_json::from_str(&text).map_err(|e| Error::BadFile { path, problem: e.to_string() })
    }
}
