//! A changed world (`sstg world rearrange`): the same houses (walls, rooms, floors, stairs, scene ids) with some
//! benchmark objects moved, some removed and some added, as a building is found on a later visit.
//!
//! Per scene, with the scene's own stream of draws (seed, scene id), of its N benchmark-category objects:
//!
//! * **moved**: `round(moved · N)` objects standing on the floor go to a free spot of the same room at least
//!   1 m from where they stood (anything resting on one, a TV on its stand, goes with it);
//! * **removed**: `round(removed · N)` others are taken away (with anything resting on them);
//! * **added**: `round(added · N)` new objects, each a copy in size and shape of a floor-standing object of the
//!   house (so a category's plausible size and room kind), placed at a free spot of a random room of the same
//!   kind, with fresh ids above the house's.
//!
//! A free spot lies inside the room (clear of its walls), at least 0.3 m from every other object's footprint, at
//! least 1.0 m from the room's doorways (boundary points no wall covers) and clear of the stairs, as the
//! generator places furniture. An object that finds no spot in 200 tries stays (moved) or is not added; the
//! counts written say what was done. The episodes and goals are made anew on the changed houses (the evaluator
//! lane, `content/`), and `content/changes/<scene>.json` records the ids moved (with their old and new centres),
//! removed and added, for the evaluator only. `scenes/<scene>.positions.json` keeps where the first survey
//! stood (the original house's topology), so `sstg world survey --epoch 2` on the changed world re-surveys the
//! same places.

use std::path::Path;

use serde::{Deserialize, Serialize};

use sstg_stage_api::{Ctx, Input, Kind, Port, Report, Stage, paths};
use sstg_world::house::{Aabb, House, Object, StructureKind, parts_of};
use sstg_world::rng::Rng;
use sstg_world::world::{World, WorldManifest};
use sstg_world::{Error, Result};

use crate::content::{EpisodeParams, make_episodes, write_content};
use crate::io;

/// How much changes (`sstg world rearrange`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RearrangeParams {
    /// The draws' seed.
    pub seed: u64,
    /// Fraction of benchmark objects moved.
    pub moved: f64,
    /// Fraction removed.
    pub removed: f64,
    /// Fraction added (of the original count).
    pub added: f64,
}

/// What changed in one scene.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Changes {
    /// Scene.
    pub scene_id: String,
    /// Objects moved: id, category, old centre, new centre.
    pub moved: Vec<(u32, String, [f64; 3], [f64; 3])>,
    /// Objects removed: id, category.
    pub removed: Vec<(u32, String)>,
    /// Objects added: id, category.
    pub added: Vec<(u32, String)>,
}

const MARGIN_M: f64 = 0.3;
const DOOR_CLEAR_M: f64 = 1.0;
const TRIES: usize = 200;
/// A moved object goes at least this far (its corner), metres.
const MIN_MOVE_M: f64 = 1.0;

fn on(top: &Object, below: &Object) -> bool {
    (top.aabb.min[2] - below.aabb.max[2]).abs() < 0.06
        && top.aabb.min[0] < below.aabb.max[0]
        && below.aabb.min[0] < top.aabb.max[0]
        && top.aabb.min[1] < below.aabb.max[1]
        && below.aabb.min[1] < top.aabb.max[1]
}

/// Indices of the objects resting on object `i` (directly).
fn riders(h: &House, i: usize) -> Vec<usize> {
    (0..h.objects.len()).filter(|&j| j != i && on(&h.objects[j], &h.objects[i])).collect()
}

fn on_floor(h: &House, i: usize) -> bool {
    !(0..h.objects.len()).any(|j| j != i && on(&h.objects[i], &h.objects[j]))
}

/// Points of room `room`'s boundary (every 0.1 m, at 1 m above its floor) that no wall covers: its doorways.
fn doorways(h: &House, room: usize, z: f64) -> Vec<[f64; 2]> {
    let r = h.rooms[room].rect;
    let walls: Vec<&Aabb> = h.structure.iter().filter(|s| s.kind == StructureKind::Wall).map(|s| &s.aabb).collect();
    let covered = |x: f64, y: f64| {
        walls.iter().any(|a| {
            a.min[0] - 0.1 <= x
                && x <= a.max[0] + 0.1
                && a.min[1] - 0.1 <= y
                && y <= a.max[1] + 0.1
                && a.min[2] <= z + 1.0
                && z + 1.0 <= a.max[2]
        })
    };
    let mut out = Vec::new();
    let steps = |a: f64, b: f64| ((b - a) / 0.1).round() as usize;
    for k in 0..=steps(r[0], r[2]) {
        let x = r[0] + k as f64 * 0.1;
        for y in [r[1], r[3]] {
            if !covered(x, y) {
                out.push([x, y]);
            }
        }
    }
    for k in 0..=steps(r[1], r[3]) {
        let y = r[1] + k as f64 * 0.1;
        for x in [r[0], r[2]] {
            if !covered(x, y) {
                out.push([x, y]);
            }
        }
    }
    out
}

fn gap(a: &Aabb, p: [f64; 2]) -> f64 {
    let dx = (a.min[0] - p[0]).max(p[0] - a.max[0]).max(0.0);
    let dy = (a.min[1] - p[1]).max(p[1] - a.max[1]).max(0.0);
    dx.hypot(dy)
}

/// A free spot in `room` for a box of `size` (x, y extents) standing at height `z`, clear of every object but
/// those in `ignore`; the box's new minimum corner.
fn free_spot(
    h: &House,
    room: usize,
    size: [f64; 2],
    z: f64,
    ignore: &[usize],
    far_from: Option<[f64; 2]>,
    rng: &mut Rng,
) -> Option<[f64; 2]> {
    let r = h.rooms[room].rect;
    let inset = sstg_world::house::WALL_THICKNESS_M / 2.0 + 0.05;
    let (x0, y0, x1, y1) = (r[0] + inset, r[1] + inset, r[2] - inset - size[0], r[3] - inset - size[1]);
    if x1 <= x0 || y1 <= y0 {
        return None;
    }
    let doors = doorways(h, room, z);
    let stairs: Vec<&Aabb> = h.structure.iter().filter(|s| s.kind == StructureKind::Step).map(|s| &s.aabb).collect();
    for _ in 0..TRIES {
        let (px, py) = (rng.range(x0, x1), rng.range(y0, y1));
        if far_from.is_some_and(|f| (px - f[0]).hypot(py - f[1]) < MIN_MOVE_M) {
            continue;
        }
        let a = Aabb::new([px, py, z], [px + size[0], py + size[1], z + 1.0]);
        let clash = h.objects.iter().enumerate().any(|(j, o)| {
            !ignore.contains(&j)
                && o.aabb.min[2] < z + 2.0
                && o.aabb.max[2] > z
                && o.aabb.min[0] < a.max[0] + MARGIN_M
                && a.min[0] < o.aabb.max[0] + MARGIN_M
                && o.aabb.min[1] < a.max[1] + MARGIN_M
                && a.min[1] < o.aabb.max[1] + MARGIN_M
        }) || doors.iter().any(|d| gap(&a, *d) < DOOR_CLEAR_M)
            || stairs.iter().any(|s| {
                s.min[0] - 1.2 < a.max[0]
                    && a.min[0] < s.max[0] + 1.2
                    && s.min[1] - 1.2 < a.max[1]
                    && a.min[1] < s.max[1] + 1.2
            });
        if !clash {
            return Some([px, py]);
        }
    }
    None
}

fn shift(a: &Aabb, d: [f64; 2]) -> Aabb {
    Aabb::new([a.min[0] + d[0], a.min[1] + d[1], a.min[2]], [a.max[0] + d[0], a.max[1] + d[1], a.max[2]])
}

fn count(fraction: f64, n: usize) -> usize {
    ((fraction * n as f64).round() as usize).min(n)
}

/// `house` changed as the module docs say, and what changed.
pub fn rearrange(house: &House, p: &RearrangeParams) -> (House, Changes) {
    let mut h = house.clone();
    let mut rng = Rng::new(p.seed, &format!("rearrange/{}", house.scene_id));
    let mut ch = Changes { scene_id: house.scene_id.clone(), ..Changes::default() };
    let goals: Vec<usize> = (0..h.objects.len())
        .filter(|&i| sstg_core::categories::is_benchmark_category(&h.objects[i].category))
        .collect();
    let n = goals.len();
    // A random order of the goal objects: the first take the moves, the next the removals.
    let mut order = goals.clone();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.index(i + 1));
    }
    let movable: Vec<usize> = order.iter().copied().filter(|&i| on_floor(&h, i)).collect();
    let mut touched: Vec<usize> = Vec::new();
    for &i in movable.iter().take(count(p.moved, n)) {
        let carried = riders(&h, i);
        let o = &h.objects[i];
        let size = [o.aabb.max[0] - o.aabb.min[0], o.aabb.max[1] - o.aabb.min[1]];
        let mut ignore = carried.clone();
        ignore.push(i);
        let from = [o.aabb.min[0], o.aabb.min[1]];
        let Some(at) = free_spot(&h, o.room, size, o.aabb.min[2], &ignore, Some(from), &mut rng) else { continue };
        let d = [at[0] - o.aabb.min[0], at[1] - o.aabb.min[1]];
        for j in std::iter::once(i).chain(carried.iter().copied()) {
            let obj = &mut h.objects[j];
            let before = obj.aabb.centre();
            obj.aabb = shift(&obj.aabb, d);
            for part in &mut obj.parts {
                part.aabb = shift(&part.aabb, d);
            }
            touched.push(j);
            if sstg_core::categories::is_benchmark_category(&obj.category) {
                ch.moved.push((obj.id, obj.category.clone(), before, obj.aabb.centre()));
            }
        }
    }
    let mut gone: Vec<usize> = Vec::new();
    for &i in order.iter().filter(|i| !touched.contains(i)).take(count(p.removed, n)) {
        gone.push(i);
        gone.extend(riders(&h, i));
    }
    gone.sort_unstable();
    gone.dedup();
    for &i in &gone {
        let o = &h.objects[i];
        if sstg_core::categories::is_benchmark_category(&o.category) {
            ch.removed.push((o.id, o.category.clone()));
        }
    }
    let mut next_id = h.objects.iter().map(|o| o.id).max().unwrap_or(0) + 1;
    let mut kept: Vec<Object> =
        h.objects.iter().enumerate().filter(|(i, _)| !gone.contains(i)).map(|(_, o)| o.clone()).collect();
    h.objects.clear();
    h.objects.append(&mut kept);
    // Templates: floor-standing benchmark objects of the original house.
    let templates: Vec<&Object> = (0..house.objects.len())
        .filter(|&i| sstg_core::categories::is_benchmark_category(&house.objects[i].category) && on_floor(house, i))
        .map(|i| &house.objects[i])
        .collect();
    for _ in 0..count(p.added, n) {
        if templates.is_empty() {
            break;
        }
        let t = templates[rng.index(templates.len())];
        let kind = house.rooms[t.room].kind;
        let rooms: Vec<usize> =
            h.rooms.iter().filter(|r| r.kind == kind && r.floor == house.rooms[t.room].floor).map(|r| r.id).collect();
        let room = rooms[rng.index(rooms.len())];
        let size = [t.aabb.max[0] - t.aabb.min[0], t.aabb.max[1] - t.aabb.min[1]];
        let Some(at) = free_spot(&h, room, size, t.aabb.min[2], &[], None, &mut rng) else { continue };
        let aabb = Aabb::new([at[0], at[1], t.aabb.min[2]], [at[0] + size[0], at[1] + size[1], t.aabb.max[2]]);
        let back = sstg_world::house::nearest_wall(&aabb, &h.rooms[room].rect);
        let mut parts_rng = Rng::new(p.seed, &format!("rearrange/{}/parts/{next_id}", house.scene_id));
        let mut parts = parts_of(&t.category, &aabb, back, t.colour, &mut parts_rng);
        parts.retain(|q| q.aabb.min.iter().zip(&q.aabb.max).all(|(a, b)| b > a));
        h.objects.push(Object { id: next_id, category: t.category.clone(), room, aabb, colour: t.colour, parts });
        ch.added.push((next_id, t.category.clone()));
        next_id += 1;
    }
    (h, ch)
}

/// Writes `world` changed by `p` to `out` (a new directory): the houses, fresh episodes and goals with the
/// same counts and seeds, and `content/changes/<scene>.json`. Returns the changed world and its changes.
pub fn rearrange_world(world: &World, p: &RearrangeParams, out: &Path) -> Result<(World, Vec<Changes>)> {
    for (name, v) in [("moved", p.moved), ("removed", p.removed), ("added", p.added)] {
        if !(0.0..=1.0).contains(&v) {
            return Err(Error::BadInput(format!(
                "--{name} {}: expected a fraction in [0, 1]",
                sstg_core::text::number(v)
            )));
        }
    }
    if p.moved + p.removed > 1.0 {
        return Err(Error::BadInput(format!(
            "--moved {} and --removed {} add up to more than every object",
            p.moved, p.removed
        )));
    }
    if out.exists() {
        return Err(Error::BadInput(format!("{} exists; give a new directory for the changed world", out.display())));
    }
    // Inside the source world it would become part of what it is made from (and of that world's cache key). The
    // nearest existing ancestor of `out`, resolved, says where it would land.
    let source = world.dir.canonicalize().map_err(io("resolving", &world.dir))?;
    let landing = out
        .ancestors()
        .skip(1)
        .find_map(|a| if a.as_os_str().is_empty() { Path::new(".") } else { a }.canonicalize().ok());
    if landing.is_some_and(|p| p.starts_with(&source)) {
        return Err(Error::BadInput(format!(
            "--out {} is inside the source world {}; give a directory outside it",
            out.display(),
            world.dir.display()
        )));
    }
    // Built beside `out` and swapped into place whole; a failure leaves nothing (the staging guard removes it).
    let staging = sstg_core::fsx::Staging::beside(out).map_err(io("creating", out))?;
    let partial = staging.path().to_path_buf();
    std::fs::create_dir_all(partial.join("scenes")).map_err(io("creating", &partial))?;
    std::fs::create_dir_all(partial.join("content").join("changes")).map_err(io("creating", &partial))?;
    std::fs::create_dir_all(partial.join("history")).map_err(io("creating", &partial))?;
    let per = episode_counts(world)?;
    let results: Vec<Result<(usize, Changes)>> = {
        use rayon::prelude::*;
        world
            .manifest
            .scenes
            .par_iter()
            .enumerate()
            .map(|(i, id)| {
                let original = world.house(id)?;
                let (house, changes) = rearrange(&original, p);
                // The houses earlier surveys saw, for the simulated detector of their views.
                keep_history(world, id, &partial)?;
                // Where the first survey stood, so a re-survey of the changed house visits the same places.
                let positions = match world.survey_positions(id)? {
                    Some(p) => p,
                    None => sstg_world::survey::survey_positions(&original, i as u64)?,
                };
                // As IEEE-754 bit patterns: decimal text need not read back to the same double.
                let points: Vec<[u64; 3]> =
                    positions.iter().map(|q| [q.x.to_bits(), q.y.to_bits(), q.z.to_bits()]).collect();
                let text = serde_json::to_string(&points).map_err(|e| Error::BadInput(e.to_string()))?;
                let path = partial.join("scenes").join(format!("{id}.positions.json"));
                sstg_core::fsx::write_atomic(&path, text.as_bytes()).map_err(io("writing", &path))?;
                let text = serde_json::to_string(&house).map_err(|e| Error::BadInput(e.to_string()))?;
                let path = partial.join("scenes").join(format!("{id}.json"));
                sstg_core::fsx::write_atomic(&path, text.as_bytes()).map_err(io("writing", &path))?;
                let mesh = house.floor_plan().build(&sstg_nav::build::floorplan::FloorPlanParams::default())?;
                let content = make_episodes(
                    &house,
                    &mesh,
                    &EpisodeParams { count: per[i], seed: world.manifest.seed + i as u64, ..Default::default() },
                )?;
                write_content(&partial.join("content").join(format!("{id}.json.gz")), &house, &content)?;
                let text = serde_json::to_string_pretty(&changes).map_err(|e| Error::BadInput(e.to_string()))?;
                let path = partial.join("content").join("changes").join(format!("{id}.json"));
                sstg_core::fsx::write_atomic(&path, (text + "\n").as_bytes()).map_err(io("writing", &path))?;
                Ok((content.episodes.len(), changes))
            })
            .collect()
    };
    let (mut written, mut all) = (0, Vec::new());
    for r in results {
        let (n, c) = r?;
        written += n;
        all.push(c);
    }
    let manifest = WorldManifest { episodes: written, epoch: world.manifest.epoch + 1, ..world.manifest.clone() };
    let text = serde_json::to_string_pretty(&manifest).map_err(|e| Error::BadInput(e.to_string()))?;
    sstg_core::fsx::write_atomic(&partial.join("world.json"), (text + "\n").as_bytes())
        .map_err(io("writing", &partial))?;
    staging.commit().map_err(io("renaming into place", out))?;
    Ok((World::open(out)?, all))
}

/// What `sstg world rearrange` changed in `scene` of `world` (`content/changes/<scene>.json`, the evaluator
/// lane's); `None` for a scene of a world never rearranged.
///
/// # Errors
/// When the file cannot be read or is not a changes record.
pub fn read_changes(world: &World, scene: &str) -> Result<Option<Changes>> {
    let path = world.dir.join("content").join("changes").join(format!("{scene}.json"));
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(io("reading", &path))?;
    serde_json::from_str(&text).map(Some).map_err(|e| Error::BadFile {
        path,
        problem: format!("{e}; expected the changes `sstg world rearrange` writes"),
    })
}

/// Copies `world`'s kept houses of `scene` and its current one (as of its epoch) into `out/history/`.
fn keep_history(world: &World, scene: &str, out: &Path) -> Result<()> {
    let into = |e: u32| out.join("history").join(format!("{scene}.epoch{e}.json"));
    for e in 1..world.manifest.epoch {
        let from = world.history_path(scene, e);
        if from.exists() {
            let bytes = std::fs::read(&from).map_err(io("reading", &from))?;
            sstg_core::fsx::write_atomic(&into(e), &bytes).map_err(io("writing", &into(e)))?;
        }
    }
    let from = world.dir.join("scenes").join(format!("{scene}.json"));
    let bytes = std::fs::read(&from).map_err(io("reading", &from))?;
    let to = into(world.manifest.epoch);
    sstg_core::fsx::write_atomic(&to, &bytes).map_err(io("writing", &to))
}

/// Episodes per scene as the world was generated with (its preset's count spread over its scenes).
fn episode_counts(world: &World) -> Result<Vec<usize>> {
    let n = world.manifest.scenes.len();
    if n == 0 {
        return Err(Error::BadInput(format!("{} has no scenes", world.dir.display())));
    }
    let (_, episodes) = world.manifest.preset.size();
    Ok(crate::world::episodes_per_scene(episodes, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same walls and rooms; the counts asked for; moved objects in their room, in free space, their parts
    /// with them; removed ones gone; added ones new ids; the same draws give the same house.
    #[test]
    fn a_house_changes_as_asked_and_reproducibly() {
        let house = sstg_world::house::generate("00800-sstg0", 7, &sstg_world::house::HouseParams::default());
        let p = RearrangeParams { seed: 3, moved: 0.2, removed: 0.1, added: 0.1 };
        let (h, ch) = rearrange(&house, &p);
        assert_eq!(
            (h.structure.clone(), h.rooms.clone(), h.floors.clone()),
            (house.structure.clone(), house.rooms.clone(), house.floors.clone())
        );
        let n = house.goal_objects().count();
        assert!(n >= 10, "{n} goal objects");
        assert!(ch.removed.len() >= count(0.1, n), "{ch:?}");
        assert!(ch.moved.len() >= count(0.2, n) * 3 / 4, "{ch:?}");
        assert!(!ch.added.is_empty() && ch.added.len() <= count(0.1, n));
        for (id, _, before, after) in &ch.moved {
            let old = house.objects.iter().find(|o| o.id == *id).unwrap_or_else(|| unreachable!());
            let new = h.objects.iter().find(|o| o.id == *id).unwrap_or_else(|| unreachable!());
            assert_eq!(old.room, new.room);
            assert!((before[0] - after[0]).hypot(before[1] - after[1]) >= MIN_MOVE_M - 1e-9);
            let d = [new.aabb.min[0] - old.aabb.min[0], new.aabb.min[1] - old.aabb.min[1]];
            for (a, b) in old.parts.iter().zip(&new.parts) {
                assert!((b.aabb.min[0] - a.aabb.min[0] - d[0]).abs() < 1e-9);
            }
        }
        for (id, _) in &ch.removed {
            assert!(h.objects.iter().all(|o| o.id != *id));
        }
        let max_old = house.objects.iter().map(|o| o.id).max().unwrap_or(0);
        assert!(ch.added.iter().all(|(id, _)| *id > max_old));
        assert_eq!(rearrange(&house, &p), (h, ch));
    }
}

/// The `rearrange` stage's parameters (the part of `[maintenance]` that changes the world).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RearrangeSection {
    /// The draws' seed.
    pub seed: u64,
    /// Fraction of benchmark objects moved.
    pub moved: f64,
    /// Fraction removed.
    pub removed: f64,
    /// Fraction added.
    pub added: f64,
}

/// The changed world (`sstg world rearrange`): objects moved, removed and added.
pub struct Rearrange;

impl Stage for Rearrange {
    type Params = RearrangeSection;
    type Error = Error;
    const NAME: &'static str = "rearrange";
    const VERSION: u32 = 1;
    const ABOUT: &'static str = "The changed world: the same houses with objects moved, removed and added";
    const OUTPUTS: &'static [Port] = &[Port::Path(paths::WORLD)];
    const NAV: bool = false;
    const KIND: Kind = Kind::Command("sstg world rearrange");

    fn inputs(_: &RearrangeSection) -> Result<Vec<Input>> {
        Ok(vec![Input::path(paths::WORLD)])
    }

    fn run(p: &RearrangeSection, ctx: &Ctx<'_>) -> Result<Report> {
        let world = World::open(ctx.path(paths::WORLD)?)?;
        ctx.progress.message("rearranging the world");
        let params =
            crate::rearrange::RearrangeParams { seed: p.seed, moved: p.moved, removed: p.removed, added: p.added };
        let (w, changes) = crate::rearrange::rearrange_world(&world, &params, &ctx.output(paths::WORLD))?;
        let mut r = Report::default();
        let count = |f: fn(&crate::rearrange::Changes) -> usize| changes.iter().map(f).sum::<usize>();
        r.figure("moved", count(|c| c.moved.len()));
        r.figure("removed", count(|c| c.removed.len()));
        r.figure("added", count(|c| c.added.len()));
        r.figure("episodes", w.manifest.episodes);
        r.summary = format!(
            "rearrange: {} moved, {} removed, {} added; {} episodes",
            count(|c| c.moved.len()),
            count(|c| c.removed.len()),
            count(|c| c.added.len()),
            w.manifest.episodes
        );
        Ok(r)
    }
}
