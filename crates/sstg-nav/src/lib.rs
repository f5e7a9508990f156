//! # sstg-nav
//!
//! Navigable space and exact geodesics. Every distance the method uses (edge lengths, fusion's 3 m STOP
//! test, ranking, leg lengths, SPL, the 1 m success test) is a shortest path on this navmesh.
//!
//! * [`NavMesh`]: triangulated floors (layers), connectors between floors (stairs), islands; queries
//!   `locate`/`is_navigable`, `snap`, seeded area-weighted `sample`, `geodesic`, `path`, one-to-many
//!   ([`NavMesh::distance_field`], [`Field`]) and bounded geodesics. Shortest paths are exact (any-angle,
//!   optimal): on flat meshes through a corner graph with exact distances between reflex corners
//!   ([`CornerGraph`]: an all-pairs table, or hub labels ([`mesh::hubs`]) on buildings too large for one), on
//!   surfaces with heights through polyanya; lengths are 3-D.
//! * [`build`]: from floor-plan polygons, ROS map_server maps and occupancy grids, Habitat `.navmesh` files.
//! * [`topology`]: the navigable pool, greedy farthest-point cover and edges (REFERENCE.md §1).
//! * [`render`]: a top-down PNG of a mesh, its islands and a topology.
//! * [`yaml`]: YAML from outside, read without aliases and within a node count.
//! * [`grid`]: a 16-connected grid Dijkstra, only to measure what exactness buys.
//!
//! Its dependency rules are ARCHITECTURE.md's `dependency-rules` block (checked by `tests/check_dependencies.py`).
//!
//! ```
//! use nalgebra::Point3;
//! use sstg_nav::build::floorplan::{FloorPlan, Floor};
//!
//! // A 6 × 4 m room with a 0.2 m wall from x = 3 across most of it, for a 0.1 m agent.
//! let plan = FloorPlan::single(Floor {
//!     z_m: 0.0,
//!     outer: vec![[0.0, 0.0], [6.0, 0.0], [6.0, 4.0], [0.0, 4.0]],
//!     holes: vec![vec![[2.9, 0.0], [3.1, 0.0], [3.1, 3.0], [2.9, 3.0]]],
//! });
//! let mesh = plan.build(&Default::default())?;
//! let d = mesh.geodesic(&Point3::new(1.0, 1.0, 0.0), &Point3::new(5.0, 1.0, 0.0))?.expect("reachable");
//! // Around the wall end at (3, 3), inflated by the radius: about 2 × √(1.8² + 2.1²) + 0.4 = 5.9 m.
//! assert!((d - 5.93).abs() < 0.1, "the path goes around the wall: {d}");
//! # Ok::<(), sstg_nav::Error>(())
//! ```

pub mod build;
mod error;
pub mod grid;
pub mod mesh;
pub mod render;
pub mod topology;
pub mod yaml;

pub use error::{Error, Result};
pub use mesh::{Connector, CornerGraph, Field, Island, LayerInput, Location, NavMesh};
