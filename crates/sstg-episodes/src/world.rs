//! Generating the embedded world: its houses (`scenes/<scene>.json`, `sstg-world`) and its ObjectNav content
//! (`content/<scene>.json.gz`, [`crate::content`]), and the `world` stage that does it in a pipeline.
//!
//! Generation is deterministic: the same preset, scene count and seed give byte-identical files. The
//! directory is built beside its destination and swapped into place whole; an existing directory is replaced
//! only if it is a world (it holds `world.json`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sstg_stage_api::{Ctx, Input, Kind, Port, Report, Stage, paths};
use sstg_world::house::{CampusParams, HouseParams, generate, generate_campus};
use sstg_world::world::{Preset, World, WorldManifest, scene_id};
use sstg_world::{Error, Result};

use crate::content::{EpisodeParams, make_episodes, write_content};
use crate::io;

/// `episodes` spread over `n` scenes as evenly as possible, earlier scenes taking the remainder.
pub(crate) fn episodes_per_scene(episodes: usize, n: usize) -> Vec<usize> {
    (0..n).map(|i| episodes / n + usize::from(i < episodes % n)).collect()
}

/// The most scenes a generated world may have.
pub const MAX_SCENES: usize = 1000;

/// Generates a world into `out`.
pub fn generate_world(preset: Preset, scenes: Option<usize>, seed: u64, out: &Path) -> Result<World> {
    generate_world_with(preset, scenes, seed, &CampusParams::default(), out)
}

/// [`generate_world`], with the campus preset's building shaped by `campus`.
pub fn generate_world_with(
    preset: Preset,
    scenes: Option<usize>,
    seed: u64,
    campus: &CampusParams,
    out: &Path,
) -> Result<World> {
    campus.check()?;
    let (default_scenes, episodes) = preset.size();
    let n = scenes.unwrap_or(default_scenes);
    if n == 0 {
        return Err(Error::BadInput("--scenes must be at least 1".into()));
    }
    if n > MAX_SCENES {
        return Err(Error::BadInput(format!("--scenes {n}: at most {MAX_SCENES} scenes (the full split has 36)")));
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
    // Built beside `out` and swapped into place whole; a failure leaves nothing (the staging guard removes it).
    let staging = sstg_core::fsx::Staging::beside(out).map_err(io("creating", out))?;
    let partial = staging.path().to_path_buf();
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
                let house_seed = seed.wrapping_mul(1_000_003).wrapping_add(i as u64);
                let house = if preset == Preset::Campus {
                    generate_campus(id, house_seed, campus)?
                } else {
                    generate(id, house_seed, &params)
                };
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
    let manifest =
        WorldManifest { sstg_world: 1, preset, seed, scenes: ids, episodes: written, house: params, epoch: 1 };
    let text = serde_json::to_string_pretty(&manifest).map_err(|e| Error::BadInput(e.to_string()))?;
    sstg_core::fsx::write_atomic(&partial.join("world.json"), (text + "\n").as_bytes())
        .map_err(io("writing", &partial))?;
    staging.commit().map_err(io("renaming into place", out))?;
    World::open(out)
}

/// `[world]`: generate the embedded world, or use one on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldSection {
    /// `minival` (2 scenes, 30 episodes), `full` (36 scenes, 1,000 episodes) or `campus` (one building of about
    /// 15,000 m², 200 episodes).
    pub preset: Preset,
    /// Number of scenes (default: the preset's).
    pub scenes: Option<usize>,
    /// Generator seed.
    pub seed: u64,
    /// An existing world directory (`sstg world generate`) instead of generating one; relative to the
    /// pipeline file.
    pub dir: Option<PathBuf>,
    /// The campus building's size and layout (`preset = "campus"`; `world.campus.width_m=60` and
    /// `world.campus.depth_m=40` make a smaller one).
    #[serde(skip_serializing_if = "is_default_campus")]
    pub campus: CampusParams,
}

fn is_default_campus(c: &CampusParams) -> bool {
    *c == CampusParams::default()
}

impl Default for WorldSection {
    fn default() -> Self {
        Self { preset: Preset::Minival, scenes: None, seed: 0, dir: None, campus: CampusParams::default() }
    }
}

/// Generates the embedded world.
pub struct GenerateWorld;

impl Stage for GenerateWorld {
    type Params = WorldSection;
    type Error = Error;
    const NAME: &'static str = "world";
    /// 2: furniture of parts.
    /// 3: geodesics from the corner graph (exact where polyanya was not).
    /// 4: windows, mirrors, picture frames and wall-mounted TVs.
    const VERSION: u32 = 4;
    const ABOUT: &'static str = "The embedded world: houses, their navmeshes and ObjectNav content";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::WORLD)];
    const NAV: bool = false;
    const KIND: Kind = Kind::Command("sstg world generate");

    fn inputs(_: &WorldSection) -> Result<Vec<Input>> {
        Ok(Vec::new())
    }

    fn run(p: &WorldSection, ctx: &Ctx<'_>) -> Result<Report> {
        ctx.progress.message(&format!("generating the {} world", p.preset.as_str()));
        if p.preset != Preset::Campus && !is_default_campus(&p.campus) {
            return Err(Error::BadInput(format!(
                "world.campus is set but world.preset is {:?}: the campus parameters shape the campus preset only",
                p.preset.as_str()
            )));
        }
        let w = generate_world_with(p.preset, p.scenes, p.seed, &p.campus, &ctx.output(paths::WORLD))?;
        let mut r = Report::default();
        r.figure("scenes", w.manifest.scenes.len());
        r.figure("episodes", w.manifest.episodes);
        r.summary = format!("world: {} scenes, {} episodes", w.manifest.scenes.len(), w.manifest.episodes);
        Ok(r)
    }
}
