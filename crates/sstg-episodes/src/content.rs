//! ObjectNav episodes and goals in Habitat's format (`content/<scene>.json.gz`, HABITAT.md §D.1), written and
//! read in Habitat coordinates and converted to the map frame at this boundary. These files are the
//! evaluator lane: nothing in mapping or planning reads them, and no crate that maps or plans depends on this
//! one (ARCHITECTURE.md's `[reach]` rule).
//!
//! * Goal viewpoints: navigable points on a 0.2 m grid within 1 m (plan view) of the object's box from which a
//!   ray at camera height (1.25 m) reaches the object; `iou` is the fraction of five points on the object
//!   that are visible from there (a stand-in for Habitat's rendered-mask IoU).
//! * Starts: on the largest island, geodesic to the nearest viewpoint of the category in [1, 30] m, and
//!   geodesic / straight line ≥ 1.1. `info.geodesic_distance` is that geodesic, exact from `sstg-nav`.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::Path;

use nalgebra::{Point3, Vector3};
use serde_json::{Value, json};
use sstg_core::frames::habitat;
use sstg_nav::{Location, NavMesh};

use sstg_core::geometry::CAMERA_HEIGHT_M;
use sstg_world::house::{House, Object};
use sstg_world::rng::Rng;
use sstg_world::scene::Scene;
use sstg_world::{Error, Result};

use crate::io;

/// One goal viewpoint (map frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewpoint {
    /// Base position on the floor.
    pub position: Point3<f64>,
    /// Heading facing the object.
    pub yaw_rad: f64,
    /// Visible fraction of the object.
    pub iou: f64,
}

/// One goal object and its viewpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// Object id.
    pub object_id: u32,
    /// Category.
    pub category: String,
    /// Object centre (map frame).
    pub position: Point3<f64>,
    /// Room index.
    pub room: usize,
    /// Viewpoints.
    pub view_points: Vec<Viewpoint>,
}

/// One episode (map frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// Id within the file.
    pub episode_id: String,
    /// Target category.
    pub category: String,
    /// Start position on the floor.
    pub start: Point3<f64>,
    /// Start heading.
    pub start_yaw_rad: f64,
    /// ℓ: geodesic to the nearest viewpoint, metres.
    pub geodesic_m: f64,
    /// Straight line to that viewpoint, metres.
    pub euclidean_m: f64,
    /// The goal object reached by ℓ.
    pub closest_goal_object_id: u32,
}

/// One scene's episodes and goals.
#[derive(Debug, Clone, PartialEq)]
pub struct Content {
    /// Episodes.
    pub episodes: Vec<Episode>,
    /// Goals by category (sorted).
    pub goals: BTreeMap<String, Vec<Goal>>,
}

/// Episode generation parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeParams {
    /// Episodes wanted for the scene.
    pub count: usize,
    /// Seed.
    pub seed: u64,
    /// Shortest allowed geodesic, metres.
    pub min_geodesic_m: f64,
    /// Longest allowed geodesic, metres.
    pub max_geodesic_m: f64,
    /// Smallest geodesic / straight-line ratio.
    pub min_ratio: f64,
}

impl Default for EpisodeParams {
    fn default() -> Self {
        Self { count: 15, seed: 0, min_geodesic_m: 1.0, max_geodesic_m: 30.0, min_ratio: 1.1 }
    }
}

fn box_distance_xy(o: &Object, p: &Point3<f64>) -> f64 {
    let dx = (o.aabb.min[0] - p.x).max(p.x - o.aabb.max[0]).max(0.0);
    let dy = (o.aabb.min[1] - p.y).max(p.y - o.aabb.max[1]).max(0.0);
    dx.hypot(dy)
}

/// The fraction of five points of `o` visible from `eye`: the centre and four around it at mid height for a
/// solid object, the centres of its five largest parts for one made of parts (a chair's centre is empty space).
pub fn visible_fraction(scene: &Scene, o: &Object, eye: &Point3<f64>) -> f64 {
    let c = o.aabb.centre();
    let h = o.aabb.half();
    let targets: Vec<[f64; 3]> = if o.parts.is_empty() {
        vec![
            [c[0], c[1], c[2]],
            [c[0] - 0.6 * h[0], c[1], c[2] + 0.5 * h[2]],
            [c[0] + 0.6 * h[0], c[1], c[2] + 0.5 * h[2]],
            [c[0], c[1] - 0.6 * h[1], c[2] + 0.5 * h[2]],
            [c[0], c[1] + 0.6 * h[1], c[2] + 0.5 * h[2]],
        ]
    } else {
        let mut parts = o.parts.clone();
        let volume = |a: &sstg_world::house::Aabb| (0..3).map(|i| a.max[i] - a.min[i]).product::<f64>();
        parts.sort_by(|a, b| volume(&b.aabb).total_cmp(&volume(&a.aabb)));
        parts.iter().take(5).map(|p| p.aabb.centre()).collect()
    };
    let seen = targets
        .iter()
        .filter(|t| {
            let d = Vector3::new(t[0] - eye.x, t[1] - eye.y, t[2] - eye.z);
            let len = d.norm();
            len > 1e-6 && scene.cast(eye, &(d / len), len + 1.0).is_some_and(|hit| hit.object_id == o.id)
        })
        .count();
    seen as f64 / targets.len() as f64
}

fn viewpoints(scene: &Scene, mesh: &NavMesh, o: &Object) -> Vec<Viewpoint> {
    let floor_z = if o.aabb.min[2] >= sstg_world::house::UPPER_FLOOR_Z_M - 0.5 {
        sstg_world::house::UPPER_FLOOR_Z_M
    } else {
        0.0
    };
    let step = 0.2;
    let mut out = Vec::new();
    let (x0, y0) = ((o.aabb.min[0] - 1.0) / step, (o.aabb.min[1] - 1.0) / step);
    let (x1, y1) = ((o.aabb.max[0] + 1.0) / step, (o.aabb.max[1] + 1.0) / step);
    for ix in x0.floor() as i64..=x1.ceil() as i64 {
        for iy in y0.floor() as i64..=y1.ceil() as i64 {
            let p = Point3::new(ix as f64 * step, iy as f64 * step, floor_z);
            if box_distance_xy(o, &p) > 1.0 || !mesh.is_navigable(&p) {
                continue;
            }
            let eye = Point3::new(p.x, p.y, p.z + CAMERA_HEIGHT_M);
            let iou = visible_fraction(scene, o, &eye);
            if iou > 0.0 {
                let c = o.aabb.centre();
                out.push(Viewpoint { position: p, yaw_rad: (c[1] - p.y).atan2(c[0] - p.x), iou });
            }
        }
    }
    out
}

/// Goals and episodes for one house.
pub fn make_episodes(house: &House, mesh: &NavMesh, params: &EpisodeParams) -> Result<Content> {
    let scene = Scene::new(house);
    let mut goals: BTreeMap<String, Vec<Goal>> = BTreeMap::new();
    for o in house.goal_objects() {
        let vps = viewpoints(&scene, mesh, o);
        if vps.is_empty() {
            continue;
        }
        let c = o.aabb.centre();
        goals.entry(o.category.clone()).or_default().push(Goal {
            object_id: o.id,
            category: o.category.clone(),
            position: Point3::new(c[0], c[1], c[2]),
            room: o.room,
            view_points: vps,
        });
    }
    let mut rng = Rng::new(params.seed, &format!("episodes/{}", house.scene_id));
    let categories: Vec<&String> = goals.keys().collect();
    let mut episodes = Vec::new();
    if categories.is_empty() {
        return Ok(Content { episodes, goals });
    }
    let starts = mesh.sample(params.count * 200 + 200, params.seed ^ 0x5eed, true);
    let mut next_start = 0;
    let mut failures = 0;
    while episodes.len() < params.count && failures < categories.len() * 4 {
        let category = categories[(episodes.len() + failures) % categories.len()];
        let targets: Vec<(u32, Location, Point3<f64>)> = goals[category]
            .iter()
            .flat_map(|g| {
                g.view_points.iter().filter_map(move |v| mesh.locate(&v.position).map(|l| (g.object_id, l, v.position)))
            })
            .collect();
        let locs: Vec<Location> = targets.iter().map(|t| t.1).collect();
        let mut found = None;
        for _ in 0..200 {
            let Some(start) = starts.get(next_start) else { break };
            next_start += 1;
            let Some((i, d)) = mesh.nearest_geodesic(start, &locs) else { continue };
            let e = (targets[i].2 - start.point).norm();
            if d >= params.min_geodesic_m && d <= params.max_geodesic_m && e > 0.0 && d / e >= params.min_ratio {
                found = Some((*start, d, e, targets[i].0));
                break;
            }
        }
        match found {
            Some((start, d, e, object_id)) => {
                let yaw = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
                episodes.push(Episode {
                    episode_id: episodes.len().to_string(),
                    category: category.clone(),
                    start: start.point,
                    start_yaw_rad: yaw,
                    geodesic_m: d,
                    euclidean_m: e,
                    closest_goal_object_id: object_id,
                });
            }
            None => failures += 1,
        }
    }
    Ok(Content { episodes, goals })
}

fn hab(p: &Point3<f64>) -> Value {
    json!(habitat::position_from_map(p))
}

fn hab_rot(yaw: f64) -> Value {
    json!(habitat::yaw_quaternion(yaw))
}

/// Writes `content/<scene>.json.gz` in habitat-lab's ObjectNav layout (Habitat coordinates).
pub fn write_content(path: &Path, house: &House, content: &Content) -> Result<()> {
    let glb = format!("{}.basis.glb", house.scene_id);
    let scene_path = format!("sstg/{}/{glb}", house.scene_id);
    let episodes: Vec<Value> = content
        .episodes
        .iter()
        .map(|e| {
            json!({
                "episode_id": e.episode_id,
                "scene_id": scene_path,
                "scene_dataset_config": "",
                "additional_obj_config_paths": [],
                "start_position": hab(&e.start),
                "start_rotation": hab_rot(e.start_yaw_rad),
                "info": {"geodesic_distance": e.geodesic_m, "euclidean_distance": e.euclidean_m, "closest_goal_object_id": e.closest_goal_object_id},
                "goals": [],
                "start_room": null,
                "shortest_paths": null,
                "object_category": e.category,
            })
        })
        .collect();
    let mut by_cat = serde_json::Map::new();
    for (cat, goals) in &content.goals {
        let list: Vec<Value> = goals
            .iter()
            .map(|g| {
                json!({
                    "position": hab(&g.position),
                    "radius": null,
                    "object_id": g.object_id,
                    "object_name": format!("{}_{}", g.category, g.object_id),
                    "object_name_id": null,
                    "object_category": g.category,
                    "room_id": g.room.to_string(),
                    "room_name": null,
                    "view_points": g.view_points.iter().map(|v| json!({"agent_state": {"position": hab(&v.position), "rotation": hab_rot(v.yaw_rad)}, "iou": v.iou})).collect::<Vec<_>>(),
                })
            })
            .collect();
        by_cat.insert(format!("{glb}_{cat}"), Value::Array(list));
    }
    let cats = ["chair", "bed", "plant", "toilet", "tv_monitor", "sofa"];
    let ids: serde_json::Map<String, Value> =
        cats.iter().enumerate().map(|(i, c)| ((*c).to_owned(), json!(i))).collect();
    let doc = json!({
        "episodes": episodes,
        "goals_by_category": by_cat,
        "category_to_task_category_id": ids,
        "category_to_scene_annotation_category_id": ids,
    });
    let text = serde_json::to_vec(&doc).map_err(|e| Error::BadInput(e.to_string()))?;
    sstg_core::fsx::write_atomic_with(path, |w| {
        let mut gz = flate2::write::GzEncoder::new(w, flate2::Compression::new(6));
        gz.write_all(&text)?;
        gz.finish().map(|_| ())
    })
    .map_err(io("writing", path))
}

fn num(v: &Value, what: &str, path: &Path) -> Result<f64> {
    v.as_f64().ok_or_else(|| Error::BadFile { path: path.to_path_buf(), problem: format!("{what} is not a number") })
}

fn point(v: &Value, what: &str, path: &Path) -> Result<Point3<f64>> {
    let a = v
        .as_array()
        .filter(|a| a.len() == 3)
        .ok_or_else(|| Error::BadFile { path: path.to_path_buf(), problem: format!("{what} is not [x, y, z]") })?;
    Ok(habitat::position_to_map([num(&a[0], what, path)?, num(&a[1], what, path)?, num(&a[2], what, path)?]))
}

fn yaw(v: &Value, what: &str, path: &Path) -> Result<f64> {
    let a = v
        .as_array()
        .filter(|a| a.len() == 4)
        .ok_or_else(|| Error::BadFile { path: path.to_path_buf(), problem: format!("{what} is not [x, y, z, w]") })?;
    let q = [num(&a[0], what, path)?, num(&a[1], what, path)?, num(&a[2], what, path)?, num(&a[3], what, path)?];
    Ok(habitat::yaw_of_quaternion(q))
}

/// Reads a `content/<scene>.json.gz` (ours or habitat-lab's), converting to the map frame.
pub fn read_content(path: &Path) -> Result<Content> {
    let file = std::fs::File::open(path).map_err(io("opening", path))?;
    let mut text = Vec::new();
    flate2::read::GzDecoder::new(file).read_to_end(&mut text).map_err(io("decompressing", path))?;
    let doc: Value = serde_json::from_slice(&text)
        .map_err(|e| Error::BadFile { path: path.to_path_buf(), problem: e.to_string() })?;
    let mut goals: BTreeMap<String, Vec<Goal>> = BTreeMap::new();
    if let Some(map) = doc.get("goals_by_category").and_then(Value::as_object) {
        for list in map.values() {
            for g in list.as_array().into_iter().flatten() {
                let category = g["object_category"].as_str().unwrap_or_default().to_owned();
                let mut view_points = Vec::new();
                for v in g["view_points"].as_array().into_iter().flatten() {
                    view_points.push(Viewpoint {
                        position: point(&v["agent_state"]["position"], "view point position", path)?,
                        yaw_rad: yaw(&v["agent_state"]["rotation"], "view point rotation", path)?,
                        iou: v["iou"].as_f64().unwrap_or(0.0),
                    });
                }
                goals.entry(category.clone()).or_default().push(Goal {
                    object_id: g["object_id"].as_u64().unwrap_or(0) as u32,
                    category,
                    position: point(&g["position"], "goal position", path)?,
                    room: g["room_id"].as_str().and_then(|s| s.parse().ok()).unwrap_or(0),
                    view_points,
                });
            }
        }
    }
    let mut episodes = Vec::new();
    for e in doc["episodes"].as_array().into_iter().flatten() {
        episodes.push(Episode {
            episode_id: e["episode_id"].as_str().map_or_else(|| e["episode_id"].to_string(), str::to_owned),
            category: e["object_category"].as_str().unwrap_or_default().to_owned(),
            start: point(&e["start_position"], "start_position", path)?,
            start_yaw_rad: yaw(&e["start_rotation"], "start_rotation", path)?,
            geodesic_m: num(&e["info"]["geodesic_distance"], "info.geodesic_distance", path)?,
            euclidean_m: e["info"]["euclidean_distance"].as_f64().unwrap_or(f64::NAN),
            closest_goal_object_id: e["info"]["closest_goal_object_id"].as_u64().unwrap_or(0) as u32,
        });
    }
    Ok(Content { episodes, goals })
}
