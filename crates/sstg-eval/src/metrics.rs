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

/// A goal distance field, made once by whichever worker asks first.
type FieldCell = std::sync::Arc<std::sync::OnceLock<Field>>;

/// Goal viewpoints per (scene, category), located on the navmesh, with a DTG cache.
pub struct Goals<'a> {
    viewpoints: BTreeMap<(&'a str, &'a str), Vec<Location>>,
    /// One multi-source distance field per (scene, category), from all its viewpoints, made on first use by
    /// the first worker that asks (the others wait for it rather than make it again).
    fields: Mutex<HashMap<(String, String), FieldCell>>,
    cache: Mutex<HashMap<DtgKey, Option<f64>>>,
    queries: Mutex<usize>,
}

impl<'a> Goals<'a> {
    /// Locates every viewpoint of `goals` on `mesh_of(scene)`, each run of one scene's rows on its own core.
    pub fn new(goals: &'a [GoalRow], mesh_of: impl Fn(&str) -> Option<std::sync::Arc<NavMesh>> + Sync) -> Self {
        use rayon::prelude::*;
        let runs: Vec<&'a [GoalRow]> = goals.chunk_by(|a, b| a.scene_id == b.scene_id).collect();
        let located: Vec<Vec<((&'a str, &'a str), Location)>> = runs
            .par_iter()
            .map(|rows| {
                let Some(mesh) = mesh_of(&rows[0].scene_id) else { return Vec::new() };
                rows.iter()
                    .filter_map(|g| {
                        let (Some(x), Some(y), Some(z)) = (g.viewpoint_x_m, g.viewpoint_y_m, g.viewpoint_z_m) else {
                            return None;
                        };
                        let loc = mesh.snap(&Point3::new(x, y, z), 0.5)?;
                        Some(((g.scene_id.as_str(), g.category.as_str()), loc))
                    })
                    .collect()
            })
            .collect();
        let mut viewpoints: BTreeMap<(&str, &str), Vec<Location>> = BTreeMap::new();
        for same in located.iter().flat_map(|run| run.chunk_by(|a, b| a.0 == b.0)) {
            viewpoints.entry(same[0].0).or_default().extend(same.iter().map(|(_, loc)| *loc));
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
            let cell = self.field_cell(scene, category)?;
            cell.get_or_init(|| mesh.distance_field(targets)).to(mesh, &from)
        })();
        if let Ok(mut q) = self.queries.lock() {
            *q += 1;
        }
        if let Ok(mut c) = self.cache.lock() {
            c.insert(key, d);
        }
        d
    }

    /// Makes, on every core, the distance field of each (scene, category) that a goal distance in `wanted`
    /// still needs (one not known yet), on `mesh_of(scene)`. Workers that score variants side by side walk
    /// the same episodes in the same order, so without this they would wait on each other's fields.
    pub fn prepare<'p>(
        &self,
        wanted: impl IntoIterator<Item = (&'p str, &'p str, Point3<f64>)>,
        mesh_of: impl Fn(&str) -> Option<std::sync::Arc<NavMesh>> + Sync,
    ) {
        use rayon::prelude::*;
        let pairs: std::collections::BTreeSet<(&str, &str)> = {
            let Ok(known) = self.cache.lock() else { return };
            // A visit's pair is most often the one before it (an episode's visits come together): those are
            // passed over without a look-up.
            let mut last: Option<(&str, &str)> = None;
            wanted
                .into_iter()
                .filter(|&(scene, category, _)| {
                    let again = known.is_empty() && last.is_some_and(|l| l == (scene, category));
                    last = Some((scene, category));
                    !again
                })
                .filter(|(scene, category, p)| {
                    self.has(scene, category)
                        && (known.is_empty()
                            || !known.contains_key(&(
                                (*scene).to_owned(),
                                (*category).to_owned(),
                                [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()],
                            )))
                })
                .map(|(scene, category, _)| (scene, category))
                .collect()
        };
        let pairs: Vec<(&str, &str)> = pairs.into_iter().collect();
        pairs.par_iter().for_each(|&(scene, category)| {
            let (Some(mesh), Some(targets)) = (mesh_of(scene), self.viewpoints.get(&(scene, category))) else {
                return;
            };
            if let Some(cell) = self.field_cell(scene, category) {
                cell.get_or_init(|| mesh.distance_field(targets));
            }
        });
    }

    /// The (possibly still empty) field of a (scene, category).
    fn field_cell(&self, scene: &str, category: &str) -> Option<FieldCell> {
        Some(self.fields.lock().ok()?.entry((scene.to_owned(), category.to_owned())).or_default().clone())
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

    /// Frees the fields and distances on a thread of their own ([`sstg_core::drop_later`]): many large
    /// allocations, and the caller is done with them.
    pub fn free_later(self) {
        sstg_core::drop_later((self.fields, self.cache));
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
