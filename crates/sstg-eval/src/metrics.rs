//! The measures (REFERENCE.md §7): DTG as the geodesic from a position to the nearest goal viewpoint of the
//! category, success within a protocol's radius, SPL = S·ℓ/max(ℓ, p). Goal distances are cached by position
//! (never by a map-local node id, which two maps can reuse for different places).

use std::collections::{BTreeMap, HashMap};
use std::sync::Mutex;

use nalgebra::Point3;
use sstg_nav::{Field, Location, NavMesh};
use sstg_tables::goals::GoalRow;

/// A success protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Protocol {
    /// Its name in `variants.protocol`.
    pub name: sstg_tables::outcomes::Protocol,
    /// Variant suffix ("" for the paper's).
    pub suffix: &'static str,
    /// Success radius, metres.
    pub radius_m: f64,
    /// Whether the radius is inclusive (≤) or strict (<).
    pub inclusive: bool,
}

/// The paper's protocol (the authors' code): DTG ≤ 1.0 m to the goal viewpoints.
pub const PAPER: Protocol =
    Protocol { name: sstg_tables::outcomes::Protocol::Paper, suffix: "", radius_m: 1.0, inclusive: true };
/// habitat-lab's ObjectNav: distance to the viewpoints below 0.1 m.
pub const HABITAT: Protocol =
    Protocol { name: sstg_tables::outcomes::Protocol::Habitat, suffix: "@habitat", radius_m: 0.1, inclusive: false };

impl Protocol {
    /// Whether a DTG counts as success.
    pub fn success(&self, dtg: Option<f64>) -> bool {
        dtg.is_some_and(|d| if self.inclusive { d <= self.radius_m } else { d < self.radius_m })
    }
}

/// SPL = S · ℓ / max(ℓ, p).
pub fn spl(success: bool, optimal_m: f64, planned_m: f64) -> f64 {
    if success && optimal_m > 0.0 {
        optimal_m / optimal_m.max(planned_m)
    } else if success {
        1.0
    } else {
        0.0
    }
}

/// The authors' `densify`: each segment split into `max(1, ceil(d/spacing))` steps, endpoints kept.
pub fn densify(points: &[Point3<f64>], spacing_m: f64) -> Vec<Point3<f64>> {
    let Some(first) = points.first() else { return Vec::new() };
    let mut out = vec![*first];
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let count = ((b - a).norm() / spacing_m).ceil().max(1.0) as usize;
        for i in 1..=count {
            out.push(a + (b - a) * (i as f64 / count as f64));
        }
    }
    out
}

/// (scene, category, position bits): what a goal distance is cached by.
pub type DtgKey = (String, String, [u64; 3]);

/// Goal viewpoints per (scene, category), located on the navmesh, with a DTG cache.
pub struct Goals<'a> {
    viewpoints: BTreeMap<(&'a str, &'a str), Vec<Location>>,
    /// One multi-source distance field per (scene, category), from all its viewpoints, made on first use.
    fields: Mutex<HashMap<(String, String), std::sync::Arc<Field>>>,
    cache: Mutex<HashMap<DtgKey, Option<f64>>>,
    queries: Mutex<usize>,
}

impl<'a> Goals<'a> {
    /// Locates every viewpoint of `goals` on `mesh_of(scene)`.
    pub fn new(goals: &'a [GoalRow], mut mesh_of: impl FnMut(&str) -> Option<std::sync::Arc<NavMesh>>) -> Self {
        let mut viewpoints: BTreeMap<(&str, &str), Vec<Location>> = BTreeMap::new();
        let mut meshes: BTreeMap<&str, Option<std::sync::Arc<NavMesh>>> = BTreeMap::new();
        for g in goals {
            let (Some(x), Some(y), Some(z)) = (g.viewpoint_x_m, g.viewpoint_y_m, g.viewpoint_z_m) else { continue };
            let mesh = meshes.entry(g.scene_id.as_str()).or_insert_with(|| mesh_of(&g.scene_id));
            if let Some(loc) = mesh.as_ref().and_then(|m| m.snap(&Point3::new(x, y, z), 0.5)) {
                viewpoints.entry((g.scene_id.as_str(), g.category.as_str())).or_default().push(loc);
            }
        }
        Self { viewpoints, fields: Mutex::default(), cache: Mutex::default(), queries: Mutex::new(0) }
    }

    /// Whether the scene has any viewpoint of `category`.
    pub fn has(&self, scene: &str, category: &str) -> bool {
        self.viewpoints.get(&(scene, category)).is_some_and(|v| !v.is_empty())
    }

    /// The DTG of `p` for `category`: the geodesic to the nearest viewpoint, `None` when none is reachable.
    pub fn dtg(&self, mesh: &NavMesh, scene: &str, category: &str, p: &Point3<f64>) -> Option<f64> {
        let key = (scene.to_owned(), category.to_owned(), [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]);
        if let Some(d) = self.cache.lock().ok().and_then(|c| c.get(&key).copied()) {
            return d;
        }
        let d = (|| {
            let targets = self.viewpoints.get(&(scene, category))?;
            let from = mesh.locate(p).or_else(|| mesh.snap(p, 0.5))?;
            let field = {
                let key = (scene.to_owned(), category.to_owned());
                let known = self.fields.lock().ok().and_then(|f| f.get(&key).cloned());
                known.unwrap_or_else(|| {
                    let field = std::sync::Arc::new(mesh.distance_field(targets));
                    if let Ok(mut f) = self.fields.lock() {
                        f.insert(key, field.clone());
                    }
                    field
                })
            };
            field.to(mesh, &from)
        })();
        if let Ok(mut q) = self.queries.lock() {
            *q += 1;
        }
        if let Ok(mut c) = self.cache.lock() {
            c.insert(key, d);
        }
        d
    }

    /// Whether `p` is within `radius_m` geodesic of a viewpoint of `category`: only viewpoints within the
    /// radius in a straight line are searched, and each search is bounded by the radius.
    pub fn within(&self, mesh: &NavMesh, scene: &str, category: &str, p: &Point3<f64>, radius_m: f64) -> bool {
        let Some(targets) = self.viewpoints.get(&(scene, category)) else { return false };
        let near: Vec<&Location> = targets.iter().filter(|t| (t.point - p).norm() <= radius_m).collect();
        if near.is_empty() {
            return false;
        }
        let Some(from) = mesh.locate(p).or_else(|| mesh.snap(p, 0.5)) else { return false };
        near.iter().any(|t| mesh.geodesic_within(&from, t, radius_m).is_some())
    }

    /// DTG computations made (cache misses).
    pub fn queries(&self) -> usize {
        self.queries.lock().map_or(0, |q| *q)
    }

    /// Every goal distance known so far (computed, or given by [`Self::remember`]), sorted.
    pub fn known(&self) -> Vec<(DtgKey, Option<f64>)> {
        let mut all: Vec<(DtgKey, Option<f64>)> =
            self.cache.lock().map(|c| c.iter().map(|(k, v)| (k.clone(), *v)).collect()).unwrap_or_default();
        all.sort_by(|a, b| a.0.cmp(&b.0));
        all
    }

    /// Goal distances computed before on the same goals and navigable space ([`crate::dtg_store`]), served as
    /// if computed now (they are the computed values, to the bit).
    pub fn remember(&self, known: impl IntoIterator<Item = (DtgKey, Option<f64>)>) {
        if let Ok(mut c) = self.cache.lock() {
            c.extend(known);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The authors' `test_densify_preserves_endpoints` and `test_spl_definition`.
    #[test]
    fn densify_and_spl() {
        let d = densify(&[Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0)], 0.25);
        assert_eq!(d.len(), 5);
        assert_eq!((d[0], d[4]), (Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0)));
        assert_eq!(spl(true, 5.0, 10.0), 0.5);
        assert_eq!(spl(false, 5.0, 5.0), 0.0);
        assert_eq!(spl(true, 5.0, 4.0), 1.0, "planned shorter than optimal counts as optimal");
    }

    #[test]
    fn protocols() {
        assert!(PAPER.success(Some(1.0)) && !PAPER.success(Some(1.01)) && !PAPER.success(None));
        assert!(HABITAT.success(Some(0.05)) && !HABITAT.success(Some(0.1)));
    }
}
