//! # sstg-world
//!
//! The embedded world: procedural houses ([`house`]), their scenes ([`scene`], boxes under a bounding volume hierarchy), views rasterised from them ([`raster`]) and
//! rendering ([`render`]) through a depth-camera model ([`depth`]), navigable space through `sstg-nav`, the survey capture as a ROS 2 bag ([`survey`]), and the simulated detector
//! ([`detector`]) and arrival verifier ([`verifier`]). A world on disk is read here ([`world`]); it is generated,
//! rearranged and given its ObjectNav episodes and goals by `sstg-episodes`, which no mapping or planning crate
//! may depend on.
//!
//! Its dependency rules are ARCHITECTURE.md's `dependency-rules` block (checked by `tests/check_dependencies.py`).

pub mod depth;
pub mod detector;
mod error;
pub mod house;
pub mod raster;
pub mod render;
pub mod rng;
pub mod scene;
pub mod survey;
pub mod topdown;
pub mod verifier;
pub mod world;

pub use error::{Error, Result};
