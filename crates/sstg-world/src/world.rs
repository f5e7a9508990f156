//! A generated world on disk, read: `world.json` (preset, seed, scenes) and `scenes/<scene>.json` (each house).
//! Its `content/<scene>.json.gz` (episodes and goals in Habitat's ObjectNav format: the evaluator lane) is
//! written and read by `sstg-episodes` alone, which also generates worlds (`sstg_episodes::world`), so no crate
//! that maps or plans can reach the goals.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, io};
use crate::house::{House, HouseParams};

/// A preset: how many scenes and episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// 2 scenes, 30 episodes: the paper's minival controls.
    Minival,
    /// 36 scenes, 1,000 episodes over the six categories: the paper's full validation split.
    Full,
    /// One building at a campus's scale (about 15,000 m², a few hundred rooms; `house::generate_campus`),
    /// 200 episodes: the whole method at the scale of a robot's building.
    Campus,
}

impl Preset {
    /// Parses `minival` or `full`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "minival" => Ok(Self::Minival),
            "full" => Ok(Self::Full),
            "campus" => Ok(Self::Campus),
            other => Err(Error::BadInput(format!(
                "unknown preset {other:?}; the presets are minival (2 scenes, 30 episodes), full (36 scenes, 1000 \
                 episodes) and campus (one building of about 15,000 m², 200 episodes)"
            ))),
        }
    }

    /// Its name in parameter files.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Minival => "minival",
            Self::Full => "full",
            Self::Campus => "campus",
        }
    }

    /// (scenes, episodes).
    pub fn size(self) -> (usize, usize) {
        match self {
            Self::Minival => (2, 30),
            Self::Full => (36, 1000),
            Self::Campus => (1, 200),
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
    /// The survey epoch from which these houses hold (1; a world made by `sstg world rearrange` from one at
    /// epoch e holds from e + 1, and keeps the earlier houses in `history/`).
    #[serde(default = "first_epoch", skip_serializing_if = "is_first_epoch")]
    pub epoch: u32,
}

fn first_epoch() -> u32 {
    1
}

#[allow(clippy::trivially_copy_pass_by_ref)] // serde's signature
fn is_first_epoch(e: &u32) -> bool {
    *e == 1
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
                Error::Io(sstg_core::fsx::FileError { action: "reading", path: path.clone(), source })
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
    /// (`scenes/<scene>.positions.json`, IEEE-754 bits, written by `sstg_episodes::rearrange::rearrange_world`); `None` for a world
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
        read_house(&self.house_path(scene)?)
    }

    /// The file [`Self::house`] reads: `scenes/<scene>.json`.
    ///
    /// # Errors
    /// When the world has no such scene.
    pub fn house_path(&self, scene: &str) -> Result<PathBuf> {
        self.scene_index(scene)?;
        Ok(self.dir.join("scenes").join(format!("{scene}.json")))
    }

    /// Whether a survey of this world may be stamped as epoch `epoch`: from 1, and not before the epoch its
    /// houses hold from (a changed world's survey shows the changed houses, so it is a later survey).
    ///
    /// # Errors
    /// Why not, naming the epochs.
    pub fn check_survey_epoch(&self, epoch: u32) -> std::result::Result<(), String> {
        if epoch == 0 {
            return Err("0: epochs count from 1 (the first survey)".into());
        }
        crate::survey::check_epoch(epoch)?;
        if epoch < self.manifest.epoch {
            return Err(format!(
                "{epoch}: {} is a changed world whose houses hold from epoch {}, so its surveys are epoch {} or later",
                self.dir.display(),
                self.manifest.epoch,
                self.manifest.epoch
            ));
        }
        Ok(())
    }

    /// Where the house of `scene` as it stood from epoch `epoch` is kept (`history/<scene>.epoch<e>.json`).
    pub fn history_path(&self, scene: &str, epoch: u32) -> PathBuf {
        self.dir.join("history").join(format!("{scene}.epoch{epoch}.json"))
    }

    /// The house of `scene` as it stood at survey epoch `epoch`: this world's own from [`WorldManifest::epoch`]
    /// on, else the latest kept in `history/` that began at or before `epoch` (the simulator's record of what an
    /// earlier survey saw; only the simulated detector reads it).
    ///
    /// # Errors
    /// When no house of that epoch is kept, or it cannot be read.
    pub fn house_at(&self, scene: &str, epoch: u32) -> Result<House> {
        if epoch >= self.manifest.epoch {
            return self.house(scene);
        }
        self.scene_index(scene)?;
        for e in (1..=epoch).rev() {
            let path = self.history_path(scene, e);
            if path.exists() {
                return read_house(&path);
            }
        }
        Err(Error::BadInput(format!(
            "{}: scene {scene} holds from epoch {}, and no house of epoch {epoch} is kept in history/",
            self.dir.display(),
            self.manifest.epoch
        )))
    }
}

fn read_house(path: &Path) -> Result<House> {
    let text = std::fs::read_to_string(path).map_err(io("reading", path))?;
    serde_json::from_str(&text).map_err(|e| Error::BadFile { path: path.to_path_buf(), problem: e.to_string() })
}
