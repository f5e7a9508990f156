//! # sstg-world
//!
//! The embedded world: procedural houses ([`house`]), their scenes ([`scene`], boxes under a bounding volume hierarchy), views rasterised from them ([`raster`]) and
//! rendering ([`render`]) through a depth-camera model ([`depth`]), navigable space through `sstg-nav`, ObjectNav episodes and evaluator-only goals in
//! Habitat's format ([`episodes`]), the survey capture as a ROS 2 bag ([`survey`]), and the simulated detector
//! ([`detector`]) and arrival verifier ([`verifier`]).
//!
//! Its dependency rules are ARCHITECTURE.md's `dependency-rules` block (checked by `tests/check_dependencies.py`).

pub mod depth;
pub mod detector;
pub mod episodes;
mod error;
pub mod house;
pub mod raster;
pub mod rearrange;
pub mod render;
pub mod rng;
pub mod scene;
pub mod survey;
pub mod topdown;
pub mod verifier;
pub mod world;

pub use error::{Error, Result};
