//! The house as parry3d shapes: one compound of cuboids (every wall, slab, step and furniture part a
//! shape), so one BVH ray cast returns the part hit, hence its object id and material.
//!
//! parry3d 0.31 speaks glam (f32); the world is in nalgebra f64, converted here, the one place that calls it.

use nalgebra::{Point3, Vector3};
use parry3d::math::{Pose3, Vec3};
use parry3d::query::Ray;
use parry3d::shape::{CompositeShapeRef, Compound, SharedShape};

use crate::house::{Aabb, House, Material, StructureKind};

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray, metres.
    pub distance_m: f64,
    /// Object id (≥ 1) for furniture, 0 for structure.
    pub object_id: u32,
    /// Surface colour before shading.
    pub colour: [u8; 3],
    /// Surface normal (unit).
    pub normal: Vector3<f64>,
    /// The surface's material.
    pub material: Material,
}

#[derive(Debug, Clone, Copy)]
struct PartInfo {
    object_id: u32,
    colour: [u8; 3],
    material: Material,
}

/// The ray-castable scene of a house.
pub struct Scene {
    compound: Compound,
    parts: Vec<PartInfo>,
    /// Every part's box as the ray caster sees it (its f32 centre ± f32 half extents), for the rasteriser.
    boxes: Vec<[[f64; 3]; 2]>,
}

/// A part's box as parry3d holds it: an f32 centre and f32 half extents.
fn as_cast(a: &Aabb) -> [[f64; 3]; 2] {
    let (c, h) = (a.centre(), a.half());
    let lo = std::array::from_fn(|i| f64::from(c[i] as f32) - f64::from(h[i] as f32));
    let hi = std::array::from_fn(|i| f64::from(c[i] as f32) + f64::from(h[i] as f32));
    [lo, hi]
}

/// What the rasteriser needs of one part.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PartView {
    /// Its box, `[min, max]`.
    pub aabb: [[f64; 3]; 2],
    /// Object id (0 for structure).
    pub object_id: u32,
    /// Colour before shading.
    pub colour: [u8; 3],
    /// Material.
    pub material: Material,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene").field("parts", &self.parts.len()).finish_non_exhaustive()
    }
}

fn cuboid(a: &Aabb) -> (Pose3, SharedShape) {
    let c = a.centre();
    let h = a.half();
    (
        Pose3::translation(c[0] as f32, c[1] as f32, c[2] as f32),
        SharedShape::cuboid(h[0] as f32, h[1] as f32, h[2] as f32),
    )
}

impl Scene {
    /// Builds the compound.
    pub fn new(house: &House) -> Self {
        let mut shapes = Vec::new();
        let mut parts = Vec::new();
        let mut boxes = Vec::new();
        for s in &house.structure {
            shapes.push(cuboid(&s.aabb));
            boxes.push(as_cast(&s.aabb));
            let colour = match s.kind {
                StructureKind::Floor => [176, 150, 118],
                StructureKind::Ceiling => [235, 235, 230],
                StructureKind::Wall => [214, 208, 196],
                StructureKind::Step => [150, 120, 90],
            };
            parts.push(PartInfo { object_id: 0, colour, material: Material::Matte });
        }
        for o in &house.objects {
            for p in o.solid_parts() {
                shapes.push(cuboid(&p.aabb));
                boxes.push(as_cast(&p.aabb));
                parts.push(PartInfo { object_id: o.id, colour: p.colour, material: p.material });
            }
        }
        Self { compound: Compound::new(shapes), parts, boxes }
    }

    /// Part `i` for the rasteriser.
    pub(crate) fn part(&self, i: usize) -> PartView {
        let info = self.parts[i];
        PartView { aabb: self.boxes[i], object_id: info.object_id, colour: info.colour, material: info.material }
    }

    /// Number of parts (rays are cast against all of them through a BVH).
    pub fn part_count(&self) -> usize {
        self.parts.len()
    }

    /// The first surface along `dir` (unit) from `origin` within `max_m`.
    pub fn cast(&self, origin: &Point3<f64>, dir: &Vector3<f64>, max_m: f64) -> Option<Hit> {
        let ray = Ray::new(
            Vec3::new(origin.x as f32, origin.y as f32, origin.z as f32),
            Vec3::new(dir.x as f32, dir.y as f32, dir.z as f32),
        );
        let (part, hit) = CompositeShapeRef(&self.compound).cast_local_ray_and_get_normal(&ray, max_m as f32, true)?;
        let info = self.parts.get(part as usize)?;
        let n = hit.normal;
        Some(Hit {
            distance_m: f64::from(hit.time_of_impact),
            object_id: info.object_id,
            colour: info.colour,
            normal: Vector3::new(f64::from(n.x), f64::from(n.y), f64::from(n.z)),
            material: info.material,
        })
    }
}
