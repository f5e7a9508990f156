//! The `sim` verifier backend: the embedded world's simulated verifier, rendering the arrival views.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use sstg_tables::responses::Status;

use super::{Depth, Request, Response, Verifier};
use crate::error::{Error, Result};

/// The world's simulated verifier.
pub struct SimVerifier {
    model: sstg_world::detector::Model,
    seed: u64,
    scale: f64,
    world: sstg_world::world::World,
    scenes: std::sync::Mutex<BTreeMap<String, Arc<(sstg_world::house::House, sstg_world::scene::Scene)>>>,
}

impl SimVerifier {
    /// Over the world in `dir`.
    pub fn new(profile: &str, seed: u64, scale: f64, dir: &Path) -> Result<Self> {
        let profile =
            sstg_world::detector::Profile::parse_or_explain(profile, "verify.profile").map_err(Error::BadInput)?;
        Ok(Self {
            model: profile.into(),
            seed,
            scale,
            world: sstg_world::world::World::open(dir)?,
            scenes: std::sync::Mutex::default(),
        })
    }

    /// The same verifier with the model's free knobs scaled by `tuning` (the detector's, whose traits it shares).
    pub fn tuned(self, tuning: sstg_world::detector::Tuning) -> Result<Self> {
        tuning.check("verify.tuning").map_err(Error::BadInput)?;
        Ok(Self { model: sstg_world::detector::Model { tuning, ..self.model }, ..self })
    }

    fn scene(&self, id: &str) -> Result<Arc<(sstg_world::house::House, sstg_world::scene::Scene)>> {
        if let Some(s) = self.scenes.lock().ok().and_then(|m| m.get(id).cloned()) {
            return Ok(s);
        }
        let house = self.world.house(id)?;
        let scene = sstg_world::scene::Scene::new(&house);
        let data = Arc::new((house, scene));
        if let Ok(mut m) = self.scenes.lock() {
            m.insert(id.to_owned(), data.clone());
        }
        Ok(data)
    }
}

impl Verifier for SimVerifier {
    fn name(&self) -> String {
        format!("sim-{}", self.model.profile.model().trim_start_matches("sim-"))
    }

    fn verify(&self, r: &Request) -> Result<Response> {
        let data = self.scene(&r.scene_id)?;
        let a = sstg_world::verifier::verify(
            self.model,
            self.seed,
            &data.0,
            &data.1,
            &r.stop,
            &r.object,
            &r.category,
            self.scale,
        )?;
        Ok(Response { status: Status::Ok, raw: Some(a.raw), depth: Depth::Views(a.width, a.height, a.depth_m) })
    }
}
