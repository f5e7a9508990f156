//! Builders: every source of navigable space ends as a [`crate::NavMesh`].
//!
//! * [`floorplan`]: floor-plan polygons with holes per floor, inflated by an agent radius, stairs between floors.
//! * [`occupancy`]: ROS map_server maps (YAML + PGM/PNG) and `nav_msgs/OccupancyGrid` values.
//! * [`habitat`]: Habitat-Sim `.navmesh` files (MSET versions 1 and 2).
//!
//! Floor plans and occupancy grids share one raster pipeline ([`raster`]): a free-cell mask, free specks
//! below a minimum area dropped, inflation by the agent radius (exact Euclidean distance transform), contour
//! tracing along cell edges, simplification with an error of at most half a cell, and constrained Delaunay
//! triangulation of each free region with its holes.

pub mod floorplan;
pub mod habitat;
pub mod occupancy;
pub mod office;
pub mod raster;

use std::path::{Path, PathBuf};

use crate::error::{Result, bad_file};
use crate::mesh::NavMesh;

/// What was loaded, for reports.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A map_server map, with what the raster pipeline did.
    MapServer(raster::RasterReport),
    /// A Habitat `.navmesh`.
    Habitat(habitat::HabitatReport),
    /// A floor plan.
    FloorPlan {
        /// Floors.
        floors: usize,
        /// Stairs.
        stairs: usize,
    },
}

/// Loads MAP by its extension: a map_server `.yaml`/`.yml` (raster pipeline with `params`) or a Habitat
/// `.navmesh`; `builtin:apartment` and `builtin:apartment2` name the example floor plans (one or two floors).
pub fn load(path: &Path, params: &raster::RasterParams) -> Result<(NavMesh, Source)> {
    let name = path.to_string_lossy();
    if let Some(builtin) = name.strip_prefix("builtin:") {
        let two_floors = match builtin {
            "apartment" => false,
            "apartment2" => true,
            other => {
                return Err(bad_file(
                    path,
                    format!("unknown builtin {other:?}; builtin:apartment and builtin:apartment2 exist"),
                ));
            }
        };
        let plan = floorplan::example_apartment(two_floors);
        let fp = floorplan::FloorPlanParams { raster: *params, ..Default::default() };
        return Ok((plan.build(&fp)?, Source::FloorPlan { floors: plan.floors.len(), stairs: plan.stairs.len() }));
    }
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("yaml" | "yml") => {
            let (mesh, report) = occupancy::build_from_yaml(path, params)?;
            Ok((mesh, Source::MapServer(report)))
        }
        Some("navmesh") => {
            let (mesh, report) = habitat::read(path)?;
            Ok((mesh, Source::Habitat(report)))
        }
        _ => Err(bad_file(path, "expected a ROS map_server map (.yaml) or a Habitat navmesh (.navmesh)")),
    }
}

/// The files [`load`] reads for `path`: a map_server YAML and the image it names, a `.navmesh` alone, nothing for
/// a builtin. What a map is made of, so a digest of it (a cache key) changes when the image does.
///
/// # Errors
/// When a YAML cannot be read or parsed (it names the file).
pub fn files_read(path: &Path) -> Result<Vec<PathBuf>> {
    if path.to_string_lossy().starts_with("builtin:") {
        return Ok(Vec::new());
    }
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("yaml" | "yml") => Ok(vec![path.to_path_buf(), occupancy::read_yaml(path)?.image]),
        _ => Ok(vec![path.to_path_buf()]),
    }
}
