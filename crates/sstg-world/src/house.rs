//! Procedural houses: a footprint split into typed rooms, walls with doors on a spanning tree plus loops,
//! open-plan merges, furniture by room type with realistic sizes (NAVIGATION.md §4), distractors that occlude,
//! and an optional second floor joined by a stair. Everything is an axis-aligned box.
//!
//! Furniture is made of parts ([`Part`]): a chair is a seat, a back and four legs; a table a top and legs; a bed
//! a frame, a mattress and a headboard; a sofa a base, a back and two arms; a plant a pot, a stem and sparse
//! foliage; a TV or monitor a thin dark screen on a stand; a toilet a bowl and a tank. Every part carries its
//! object's instance id, so the semantic image still names the object, but a box centre can now fall between a
//! chair's legs or through a plant onto the wall behind, as it does in real scenes. The object's `aabb` (the
//! union of its parts) stays its footprint on the navmesh.

use serde::{Deserialize, Serialize};
use sstg_nav::build::floorplan::{Floor, FloorPlan, Stair};

use crate::rng::Rng;

#[path = "house_campus.rs"]
mod campus;
#[path = "house_decor.rs"]
mod decor;

pub use campus::{CampusParams, generate_campus};

/// Wall height, metres.
pub const WALL_HEIGHT_M: f64 = 2.6;
/// Wall thickness, metres.
pub const WALL_THICKNESS_M: f64 = 0.1;
/// Door width, metres.
pub const DOOR_WIDTH_M: f64 = 0.9;
/// Height of the second floor, metres.
pub const UPPER_FLOOR_Z_M: f64 = 3.0;

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Minimum corner.
    pub min: [f64; 3],
    /// Maximum corner.
    pub max: [f64; 3],
}

impl Aabb {
    /// A box from its corners.
    pub fn new(min: [f64; 3], max: [f64; 3]) -> Self {
        Self { min, max }
    }
    /// Centre.
    pub fn centre(&self) -> [f64; 3] {
        [0.5 * (self.min[0] + self.max[0]), 0.5 * (self.min[1] + self.max[1]), 0.5 * (self.min[2] + self.max[2])]
    }
    /// Half extents.
    pub fn half(&self) -> [f64; 3] {
        [0.5 * (self.max[0] - self.min[0]), 0.5 * (self.max[1] - self.min[1]), 0.5 * (self.max[2] - self.min[2])]
    }
    fn overlaps_xy(&self, o: &Aabb, margin: f64) -> bool {
        self.min[0] < o.max[0] + margin
            && o.min[0] < self.max[0] + margin
            && self.min[1] < o.max[1] + margin
            && o.min[1] < self.max[1] + margin
    }
    /// The plan-view footprint as a ring.
    pub fn footprint(&self) -> Vec<[f64; 2]> {
        vec![
            [self.min[0], self.min[1]],
            [self.max[0], self.min[1]],
            [self.max[0], self.max[1]],
            [self.min[0], self.max[1]],
        ]
    }
}

/// What a room is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoomKind {
    /// Living room: sofa, TV.
    Living,
    /// Kitchen: table and chairs.
    Kitchen,
    /// Bedroom: bed.
    Bedroom,
    /// Bathroom: toilet.
    Bathroom,
    /// Office: desk, chair, monitor.
    Office,
    /// Hallway.
    Hallway,
}

/// A room: a rectangle on a floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Room {
    /// Index.
    pub id: usize,
    /// Type.
    pub kind: RoomKind,
    /// Floor index.
    pub floor: usize,
    /// `[x0, y0, x1, y1]`, metres.
    pub rect: [f64; 4],
}

/// A physical object: benchmark categories (`chair`, `bed`, `plant`, `toilet`, `tv_monitor`, `sofa`) and
/// distractors (`table`, `cabinet`, `shelf`, …). Object ids start at 1; 0 in a semantic image means structure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Object {
    /// Instance id (≥ 1).
    pub id: u32,
    /// Category label.
    pub category: String,
    /// Room it stands in.
    pub room: usize,
    /// Its box.
    pub aabb: Aabb,
    /// Base colour, RGB.
    pub colour: [u8; 3],
    /// Its parts (empty: one solid part, the whole `aabb`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<Part>,
}

/// What a surface is made of, as far as an active-stereo depth camera cares.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Material {
    /// Diffuse furniture, walls and floors: depth returns.
    #[default]
    Matte,
    /// Dark, absorbing or specular surfaces (a black TV screen): depth mostly drops out.
    Dark,
    /// Glass (a window in an outer wall): the camera sees through it to what is behind, outside and beyond
    /// its range, so no depth returns.
    Glass,
    /// A mirror: the camera sees the reflected scene, so depth is the length of the reflected path.
    Mirror,
}

/// One piece of an object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// Its box.
    pub aabb: Aabb,
    /// Its colour, RGB.
    pub colour: [u8; 3],
    /// Its material.
    #[serde(default, skip_serializing_if = "is_matte")]
    pub material: Material,
}

#[allow(clippy::trivially_copy_pass_by_ref, reason = "serde's skip_serializing_if passes a reference")]
fn is_matte(m: &Material) -> bool {
    *m == Material::Matte
}

impl Object {
    /// The parts to draw and cast rays at: the listed ones, or the whole box.
    pub fn solid_parts(&self) -> Vec<Part> {
        if self.parts.is_empty() {
            vec![Part { aabb: self.aabb, colour: self.colour, material: Material::Matte }]
        } else {
            self.parts.clone()
        }
    }
}

/// The side of a box its back (headboard, backrest, tank) is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Toward −x.
    MinX,
    /// Toward +x.
    MaxX,
    /// Toward −y.
    MinY,
    /// Toward +y.
    MaxY,
}

/// A sub-box of `a` in a frame where `u` runs along the back, `v` from the front (0) to the back (1), both as
/// fractions, and `z` is metres above the box's bottom.
fn sub(a: &Aabb, back: Side, u: [f64; 2], v: [f64; 2], z: [f64; 2]) -> Aabb {
    let (w, d) = (a.max[0] - a.min[0], a.max[1] - a.min[1]);
    let (z0, z1) = (a.min[2] + z[0], (a.min[2] + z[1]).min(a.max[2]));
    let (x, y) = match back {
        Side::MaxY => ([u[0], u[1]], [v[0], v[1]]),
        Side::MinY => ([u[0], u[1]], [1.0 - v[1], 1.0 - v[0]]),
        Side::MaxX => ([v[0], v[1]], [u[0], u[1]]),
        Side::MinX => ([1.0 - v[1], 1.0 - v[0]], [u[0], u[1]]),
    };
    Aabb::new([a.min[0] + x[0] * w, a.min[1] + y[0] * d, z0], [a.min[0] + x[1] * w, a.min[1] + y[1] * d, z1])
}

/// Legs of side `size_m` at the four corners of `a`, up to `height_m` above its bottom.
fn legs(a: &Aabb, size_m: f64, height_m: f64) -> Vec<Aabb> {
    let (w, d) = (a.max[0] - a.min[0], a.max[1] - a.min[1]);
    let (fu, fv) = ((size_m / w).min(0.45), (size_m / d).min(0.45));
    let mut out = Vec::new();
    for u in [[0.0, fu], [1.0 - fu, 1.0]] {
        for v in [[0.0, fv], [1.0 - fv, 1.0]] {
            out.push(sub(a, Side::MaxY, u, v, [0.0, height_m]));
        }
    }
    out
}

/// The parts of an object of `category` filling `a`, with its back toward `back`. Chairs, tables, beds, sofas,
/// plants, screens and toilets are built of parts; cabinets, shelves, counters and stands stay solid.
pub fn parts_of(category: &str, a: &Aabb, back: Side, colour: [u8; 3], rng: &mut Rng) -> Vec<Part> {
    let h = a.max[2] - a.min[2];
    let shade = |k: f64| colour.map(|c| (f64::from(c) * k).round().clamp(0.0, 255.0) as u8);
    let part = |aabb: Aabb, colour: [u8; 3]| Part { aabb, colour, material: Material::Matte };
    let small = (a.max[0] - a.min[0]).max(a.max[1] - a.min[1]) < 0.6;
    match category {
        "chair" if small => {
            // Dining or desk chair: four thin legs, a seat at 0.45 m, a backrest on one side.
            let mut out: Vec<Part> = legs(a, 0.04, 0.42).into_iter().map(|l| part(l, shade(0.7))).collect();
            out.push(part(sub(a, back, [0.0, 1.0], [0.0, 1.0], [0.42, 0.47]), colour));
            out.push(part(sub(a, back, [0.05, 0.95], [0.88, 1.0], [0.47, h]), colour));
            out
        }
        "chair" | "sofa" => {
            // Armchair or sofa: a seat base, a back and two arms.
            let arm = if category == "sofa" { 0.1 } else { 0.16 };
            let seat = if category == "sofa" { 0.42 } else { 0.4 };
            vec![
                part(sub(a, back, [arm, 1.0 - arm], [0.0, 0.78], [0.0, seat]), colour),
                part(sub(a, back, [0.0, 1.0], [0.78, 1.0], [0.0, h]), shade(0.85)),
                part(sub(a, back, [0.0, arm], [0.0, 0.78], [0.0, 0.62 * h.min(1.0)]), shade(0.9)),
                part(sub(a, back, [1.0 - arm, 1.0], [0.0, 0.78], [0.0, 0.62 * h.min(1.0)]), shade(0.9)),
            ]
        }
        "table" => {
            let mut out: Vec<Part> = legs(a, 0.05, h - 0.04).into_iter().map(|l| part(l, shade(0.8))).collect();
            out.push(part(Aabb::new([a.min[0], a.min[1], a.max[2] - 0.04], a.max), colour));
            out
        }
        "bed" => vec![
            part(sub(a, back, [0.0, 1.0], [0.0, 0.94], [0.0, 0.28]), shade(0.6)),
            part(sub(a, back, [0.03, 0.97], [0.01, 0.93], [0.28, 0.55]), colour),
            part(sub(a, back, [0.0, 1.0], [0.94, 1.0], [0.0, h]), shade(0.55)),
        ],
        "plant" => {
            let mut out = vec![
                part(sub(a, back, [0.2, 0.8], [0.2, 0.8], [0.0, 0.3 * h]), [150, 85, 55]),
                part(sub(a, back, [0.46, 0.54], [0.46, 0.54], [0.3 * h, 0.6 * h]), [70, 90, 40]),
            ];
            // Sparse foliage: a few leaf clumps with gaps between them.
            for _ in 0..7 {
                let s = rng.range(0.22, 0.38);
                let (u0, v0) = (rng.range(0.0, 1.0 - s), rng.range(0.0, 1.0 - s));
                let z0 = rng.range(0.45, 0.85) * h;
                let clump = sub(a, back, [u0, u0 + s], [v0, v0 + s], [z0, (z0 + rng.range(0.1, 0.2)).min(h)]);
                out.push(part(clump, shade(rng.range(0.8, 1.15))));
            }
            out
        }
        "tv_monitor" => {
            // A thin screen above a neck and foot (the thin axis of the box is its depth). Half the screens are
            // black and glossy, which an active-stereo camera cannot see; the rest return depth.
            let foot = 0.06_f64.min(0.2 * h);
            let thin_x = a.max[0] - a.min[0] < a.max[1] - a.min[1];
            let c = a.centre();
            let (nx, ny) = if thin_x { (a.half()[0], 0.04) } else { (0.04, a.half()[1]) };
            let material = if rng.chance(0.5) { Material::Dark } else { Material::Matte };
            vec![
                Part { aabb: Aabb::new([a.min[0], a.min[1], a.min[2] + foot], a.max), colour: [18, 18, 22], material },
                part(
                    Aabb::new([c[0] - nx, c[1] - ny, a.min[2]], [c[0] + nx, c[1] + ny, a.min[2] + foot]),
                    [60, 60, 65],
                ),
            ]
        }
        "toilet" => vec![
            part(sub(a, back, [0.12, 0.88], [0.0, 0.7], [0.0, 0.42]), colour),
            part(sub(a, back, [0.0, 1.0], [0.7, 1.0], [0.0, h]), shade(0.95)),
        ],
        _ => Vec::new(),
    }
}

/// What a structural box is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StructureKind {
    /// A floor slab.
    Floor,
    /// A ceiling slab.
    Ceiling,
    /// A wall.
    Wall,
    /// A stair step.
    Step,
    /// A window in an outer wall (glass; see [`Material::Glass`]).
    Window,
    /// A mirror on a wall (see [`Material::Mirror`]).
    Mirror,
    /// A picture frame on a wall.
    Picture,
}

impl StructureKind {
    /// Whether this is a thing on a wall a detector can see as an object (a window, a mirror, a picture):
    /// these carry their own id in the semantic image ([`feature_id`]).
    pub fn is_feature(self) -> bool {
        matches!(self, Self::Window | Self::Mirror | Self::Picture)
    }

    /// The feature's name, as a category a detector can mistake for something else.
    pub fn name(self) -> &'static str {
        match self {
            Self::Floor => "floor",
            Self::Ceiling => "ceiling",
            Self::Wall => "wall",
            Self::Step => "step",
            Self::Window => "window",
            Self::Mirror => "mirror",
            Self::Picture => "picture",
        }
    }
}

/// The id of wall feature `index` (its index in [`House::structure`]) in a semantic image: `-1 - index`, so
/// objects keep the positive ids and walls, floors and ceilings 0.
pub fn feature_id(index: usize) -> i32 {
    -1 - index as i32
}

/// The index in [`House::structure`] of the wall feature a negative semantic id names.
pub fn feature_index(id: i32) -> Option<usize> {
    (id < 0).then(|| (-1 - i64::from(id)) as usize)
}

/// A structural box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Structure {
    /// What it is.
    pub kind: StructureKind,
    /// Its box.
    pub aabb: Aabb,
}

/// A whole house.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct House {
    /// Scene id.
    pub scene_id: String,
    /// Seed it was generated from.
    pub seed: u64,
    /// Footprint per floor, `[x0, y0, x1, y1]`.
    pub floors: Vec<[f64; 4]>,
    /// Rooms.
    pub rooms: Vec<Room>,
    /// Walls, slabs, steps.
    pub structure: Vec<Structure>,
    /// Furniture.
    pub objects: Vec<Object>,
    /// Stairs for the navmesh (bottom on floor 0, top on floor 1).
    pub stairs: Vec<Stair>,
}

fn snap(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}

/// Generation parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HouseParams {
    /// Median footprint area, m² (log-normal).
    pub median_area_m2: f64,
    /// Spread of the footprint area (σ of its logarithm).
    pub area_sigma: f64,
    /// Probability of a second floor.
    pub second_floor_probability: f64,
    /// Probability of an extra door between adjacent rooms already connected (loops).
    pub extra_door_probability: f64,
    /// Probability of an open-plan living room and kitchen.
    pub open_plan_probability: f64,
}

impl Default for HouseParams {
    fn default() -> Self {
        // Calibrated so the 0.8 m topology gives ~74–399 nodes per scene, mean ~184 (the paper's HM3D split).
        Self {
            median_area_m2: 165.0,
            area_sigma: 0.4,
            second_floor_probability: 0.2,
            extra_door_probability: 0.3,
            open_plan_probability: 0.3,
        }
    }
}

struct Builder {
    seed: u64,
    rng: Rng,
    rooms: Vec<Room>,
    structure: Vec<Structure>,
    objects: Vec<Object>,
    door_zones: Vec<Aabb>,
}

/// Generates one house.
pub fn generate(scene_id: &str, seed: u64, params: &HouseParams) -> House {
    let mut b = Builder {
        seed,
        rng: Rng::new(seed, "house"),
        rooms: Vec::new(),
        structure: Vec::new(),
        objects: Vec::new(),
        door_zones: Vec::new(),
    };
    let area = (params.median_area_m2.ln() + params.area_sigma * b.rng.normal()).exp().clamp(60.0, 420.0);
    let aspect = b.rng.range(0.75, 1.35);
    let w = snap((area * aspect).sqrt()).max(6.0);
    let h = snap(area / w).max(6.0);
    let ground = [0.0, 0.0, w, h];
    let mut floors = vec![ground];
    let two = b.rng.chance(params.second_floor_probability);
    b.floor(0, ground, 0.0, params, true);
    let mut stairs = Vec::new();
    if two {
        // The upper floor covers the west part of the house; the stair climbs along y at its east edge.
        let uw = snap(w * b.rng.range(0.4, 0.6)).max(4.0);
        let upper = [0.0, 0.0, uw, h];
        floors.push(upper);
        let sx = uw - 1.3;
        let (y0, y1) = (h * 0.5 - 1.6, h * 0.5 + 1.6);
        let run = y1 - y0;
        let steps = 17;
        for k in 0..steps {
            let z = UPPER_FLOOR_Z_M * f64::from(k + 1) / f64::from(steps);
            let ya = y0 + run * f64::from(k) / f64::from(steps);
            b.structure.push(Structure {
                kind: StructureKind::Step,
                aabb: Aabb::new([sx, ya, 0.0], [sx + 1.0, ya + run / f64::from(steps), z]),
            });
        }
        // The stair's footprint must stay clear of furniture on the ground floor.
        b.door_zones.push(Aabb::new([sx - 0.6, y0 - 1.2, 0.0], [sx + 1.6, y1 + 0.2, 3.0]));
        // And the upper landing must stay clear of furniture on the upper floor.
        b.door_zones
            .push(Aabb::new([sx - 0.6, y0 - 0.2, UPPER_FLOOR_Z_M], [sx + 1.6, y1 + 1.4, UPPER_FLOOR_Z_M + 3.0]));
        b.floor(1, upper, UPPER_FLOOR_Z_M, params, false);
        stairs.push(Stair { lower: 0, bottom: [sx + 0.5, y0 - 0.6], upper: 1, top: [sx + 0.5, y1 + 0.6] });
    }
    b.decorate(&floors);
    House {
        scene_id: scene_id.to_owned(),
        seed,
        floors,
        rooms: b.rooms,
        structure: b.structure,
        objects: b.objects,
        stairs,
    }
}

impl Builder {
    fn floor(&mut self, floor: usize, rect: [f64; 4], z: f64, params: &HouseParams, ground: bool) {
        self.slabs_and_outer_walls(rect, z);
        // Rooms by recursive splitting of the largest room along its longer side.
        let first = self.rooms.len();
        let mut rects = vec![rect];
        let target = if ground { 16.0 } else { 14.0 };
        loop {
            let (i, r) = rects
                .iter()
                .enumerate()
                .map(|(i, r)| (i, (r[2] - r[0]) * (r[3] - r[1])))
                .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
            let rr = rects[i];
            let (wx, wy) = (rr[2] - rr[0], rr[3] - rr[1]);
            if r < target * 1.6 || wx.max(wy) < 4.2 || rects.len() >= 12 {
                break;
            }
            let f = self.rng.range(0.35, 0.65);
            if wx >= wy {
                let x = snap(rr[0] + f * wx);
                rects.swap_remove(i);
                rects.push([rr[0], rr[1], x, rr[3]]);
                rects.push([x, rr[1], rr[2], rr[3]]);
            } else {
                let y = snap(rr[1] + f * wy);
                rects.swap_remove(i);
                rects.push([rr[0], rr[1], rr[2], y]);
                rects.push([rr[0], y, rr[2], rr[3]]);
            }
        }
        rects.sort_by(|a, b| a[1].total_cmp(&b[1]).then(a[0].total_cmp(&b[0])));
        // Types: largest living, smallest bathroom, a kitchen next to the living room, narrow ones hallways.
        let areas: Vec<f64> = rects.iter().map(|r| (r[2] - r[0]) * (r[3] - r[1])).collect();
        let mut order: Vec<usize> = (0..rects.len()).collect();
        order.sort_by(|&a, &b| areas[b].total_cmp(&areas[a]).then(a.cmp(&b)));
        let mut kinds = vec![RoomKind::Bedroom; rects.len()];
        let n = rects.len();
        if ground {
            kinds[order[0]] = RoomKind::Living;
            if n > 1 {
                kinds[order[n - 1]] = RoomKind::Bathroom;
            }
            if let Some(&k) = order
                .iter()
                .skip(1)
                .find(|&&k| kinds[k] == RoomKind::Bedroom && adjacent(&rects[k], &rects[order[0]]).is_some())
            {
                kinds[k] = RoomKind::Kitchen;
            } else if n > 2 {
                kinds[order[1]] = RoomKind::Kitchen;
            }
            if n >= 6
                && let Some(&k) = order.iter().rev().skip(1).find(|&&k| kinds[k] == RoomKind::Bedroom)
            {
                kinds[k] = RoomKind::Office;
            }
        } else if n > 1 {
            kinds[order[n - 1]] = RoomKind::Bathroom;
        }
        for (k, r) in rects.iter().enumerate() {
            if kinds[k] == RoomKind::Bedroom && (r[2] - r[0]).min(r[3] - r[1]) < 2.4 {
                kinds[k] = RoomKind::Hallway;
            }
        }
        for (k, r) in rects.iter().enumerate() {
            self.rooms.push(Room { id: first + k, kind: kinds[k], floor, rect: *r });
        }
        // Doors: a spanning tree from the living room (or room 0), then loops; open plan sometimes.
        let adj: Vec<(usize, usize, [f64; 5])> = (0..n)
            .flat_map(|a| ((a + 1)..n).map(move |b| (a, b)))
            .filter_map(|(a, b)| adjacent(&rects[a], &rects[b]).map(|s| (a, b, s)))
            .collect();
        let root = kinds.iter().position(|k| *k == RoomKind::Living).unwrap_or(0);
        let mut connected = vec![false; n];
        connected[root] = true;
        let mut doors = vec![false; adj.len()];
        loop {
            let next = adj
                .iter()
                .enumerate()
                .find(|(_, (a, b, s))| connected[*a] != connected[*b] && s[4] >= DOOR_WIDTH_M + 0.6);
            let Some((e, (a, b, _))) = next else { break };
            doors[e] = true;
            connected[*a] = true;
            connected[*b] = true;
        }
        for (e, (_, _, s)) in adj.iter().enumerate() {
            if !doors[e] && s[4] >= DOOR_WIDTH_M + 0.6 && self.rng.chance(params.extra_door_probability) {
                doors[e] = true;
            }
        }
        let open_plan = self.rng.chance(params.open_plan_probability);
        for (e, (a, b, s)) in adj.iter().enumerate() {
            let pair = (kinds[*a], kinds[*b]);
            let merge = open_plan
                && matches!(pair, (RoomKind::Living, RoomKind::Kitchen) | (RoomKind::Kitchen, RoomKind::Living));
            if merge {
                continue; // no wall at all
            }
            self.wall_with_door(s, z, doors[e]);
        }
        // Furniture.
        for k in 0..n {
            self.furnish(first + k, z);
        }
    }

    /// A wall along shared segment `s` = [axis (0: x = const, 1: y = const), coord, from, to, length].
    fn wall_with_door(&mut self, s: &[f64; 5], z: f64, door: bool) {
        let (axis, c, from, to) = (s[0], s[1], s[2], s[3]);
        let half = WALL_THICKNESS_M / 2.0;
        let top = z + WALL_HEIGHT_M;
        let mut pieces = vec![(from, to)];
        if door {
            let lo = from + 0.3;
            let hi = to - 0.3 - DOOR_WIDTH_M;
            let d0 = snap(self.rng.range(lo, hi.max(lo)));
            let d1 = d0 + DOOR_WIDTH_M;
            pieces = vec![(from, d0), (d1, to)];
            let zone = if axis == 0.0 {
                Aabb::new([c - 1.0, d0, z], [c + 1.0, d1, top])
            } else {
                Aabb::new([d0, c - 1.0, z], [d1, c + 1.0, top])
            };
            self.door_zones.push(zone);
        }
        for (a, b) in pieces {
            if b - a < 0.05 {
                continue;
            }
            let aabb = if axis == 0.0 {
                Aabb::new([c - half, a, z], [c + half, b, top])
            } else {
                Aabb::new([a, c - half, z], [b, c + half, top])
            };
            self.structure.push(Structure { kind: StructureKind::Wall, aabb });
        }
    }

    /// Places a `w × d × h` box in `room`, against a wall when asked, at height `z0` above the floor. Returns
    /// the box, or `None` after 60 failed tries.
    #[allow(
        clippy::too_many_arguments,
        reason = "a private builder step; the arguments are one box's size, height and rules"
    )]
    fn place(&mut self, room: usize, w: f64, d: f64, h: f64, z: f64, against_wall: bool, margin: f64) -> Option<Aabb> {
        let r = self.rooms[room].rect;
        let inset = WALL_THICKNESS_M / 2.0 + 0.05;
        let (x0, y0, x1, y1) = (r[0] + inset, r[1] + inset, r[2] - inset, r[3] - inset);
        for _ in 0..60 {
            let rotate = self.rng.chance(0.5);
            let (bw, bd) = if rotate { (d, w) } else { (w, d) };
            if bw > x1 - x0 || bd > y1 - y0 {
                continue;
            }
            let (mut px, mut py) = (self.rng.range(x0, x1 - bw), self.rng.range(y0, y1 - bd));
            if against_wall {
                match self.rng.index(4) {
                    0 => px = x0,
                    1 => px = x1 - bw,
                    2 => py = y0,
                    _ => py = y1 - bd,
                }
            }
            let aabb = Aabb::new([px, py, z], [px + bw, py + bd, z + h]);
            let clash = self.objects.iter().any(|o| {
                o.aabb.overlaps_xy(&aabb, margin) && o.aabb.min[2] < aabb.max[2] && aabb.min[2] < o.aabb.max[2] + 2.0
            }) || self
                .door_zones
                .iter()
                .any(|dz| dz.overlaps_xy(&aabb, 0.0) && (dz.min[2] - z).abs() < 1.0);
            if !clash {
                return Some(aabb);
            }
        }
        None
    }

    fn add(&mut self, room: usize, category: &str, aabb: Aabb) -> u32 {
        self.add_facing(room, category, aabb, None)
    }

    /// Adds an object with its back toward `back` (default: the nearest wall).
    fn add_facing(&mut self, room: usize, category: &str, aabb: Aabb, back: Option<Side>) -> u32 {
        let id = self.objects.len() as u32 + 1;
        let colour: [u8; 3] = match category {
            "chair" => [150, 90, 40],
            "bed" => [200, 190, 230],
            "plant" => [40, 150, 50],
            "toilet" => [240, 240, 245],
            "tv_monitor" => [25, 25, 30],
            "sofa" => [170, 50, 50],
            "table" => [120, 80, 45],
            "cabinet" => [190, 170, 120],
            "shelf" => [140, 110, 80],
            "counter" => [200, 200, 190],
            "stand" => [90, 70, 50],
            _ => [128, 128, 128],
        };
        // A little variation per instance so instances differ in colour like real furniture.
        let j = (self.rng.range(-18.0, 18.0)) as i32;
        let colour = colour.map(|c| (i32::from(c) + j).clamp(0, 255) as u8);
        let back = back.unwrap_or_else(|| nearest_wall(&aabb, &self.rooms[room].rect));
        // Parts draw from their own stream, so the layout is the same with or without them.
        let mut rng = Rng::new(self.seed, &format!("parts/{id}"));
        let mut parts = parts_of(category, &aabb, back, colour, &mut rng);
        parts.retain(|p| p.aabb.min.iter().zip(&p.aabb.max).all(|(a, b)| b > a));
        self.objects.push(Object { id, category: category.to_owned(), room, aabb, colour, parts });
        id
    }

    fn put(&mut self, room: usize, category: &str, size: [f64; 3], z: f64, wall: bool, margin: f64) -> Option<Aabb> {
        let j = |rng: &mut Rng, v: f64| v * rng.range(0.87, 1.15);
        let (w, d, h) = (j(&mut self.rng, size[0]), j(&mut self.rng, size[1]), j(&mut self.rng, size[2]));
        let a = self.place(room, w, d, h, z, wall, margin)?;
        self.add(room, category, a);
        Some(a)
    }

    fn furnish(&mut self, room: usize, z: f64) {
        self.furnish_kind(room, z);
        // Clutter, as in real homes (HM3D scenes hold far more goal-category objects than a minimal furnishing):
        // a plant in most rooms, and chairs where people sit.
        let kind = self.rooms[room].kind;
        if kind != RoomKind::Hallway && self.rng.chance(0.6) {
            self.put(room, "plant", [0.3, 0.3, 0.6], z, true, 0.3);
        }
        if matches!(kind, RoomKind::Bedroom | RoomKind::Office | RoomKind::Kitchen) && self.rng.chance(0.5) {
            self.put(room, "chair", [0.46, 0.46, 0.95], z, true, 0.3);
        }
    }

    fn furnish_kind(&mut self, room: usize, z: f64) {
        let kind = self.rooms[room].kind;
        let m = 0.5;
        match kind {
            RoomKind::Living => {
                self.put(room, "sofa", [2.1, 0.92, 0.9], z, true, m);
                if let Some(stand) = self.put(room, "stand", [1.2, 0.45, 0.5], z, true, m) {
                    let c = stand.centre();
                    let (hw, hd) = if stand.max[0] - stand.min[0] > stand.max[1] - stand.min[1] {
                        (0.55, 0.05)
                    } else {
                        (0.05, 0.55)
                    };
                    let tv =
                        Aabb::new([c[0] - hw, c[1] - hd, stand.max[2]], [c[0] + hw, c[1] + hd, stand.max[2] + 0.65]);
                    self.add(room, "tv_monitor", tv);
                }
                self.put(room, "table", [1.1, 0.6, 0.45], z, false, m);
                if self.rng.chance(0.6) {
                    self.put(room, "chair", [0.8, 0.8, 0.9], z, false, m);
                }
                self.put(room, "plant", [0.4, 0.4, 0.9], z, true, 0.3);
                if self.rng.chance(0.5) {
                    self.put(room, "shelf", [0.9, 0.35, 1.8], z, true, m);
                }
                // A lived-in room (HM3D's are cluttered): another armchair, another plant, a cabinet.
                if self.rng.chance(0.4) {
                    self.put(room, "chair", [0.8, 0.8, 0.9], z, false, m);
                }
                if self.rng.chance(0.5) {
                    self.put(room, "plant", [0.35, 0.35, 0.7], z, true, 0.3);
                }
                if self.rng.chance(0.5) {
                    self.put(room, "cabinet", [0.9, 0.45, 0.9], z, true, m);
                }
            }
            RoomKind::Kitchen => {
                self.put(room, "counter", [2.4, 0.6, 0.9], z, true, m);
                if let Some(t) = self.put(room, "table", [1.4, 0.9, 0.75], z, false, 1.0) {
                    let c = t.centre();
                    let (hx, hy) = (t.half()[0], t.half()[1]);
                    for (dx, dy) in [(0.0, hy + 0.35), (0.0, -hy - 0.35), (hx + 0.35, 0.0), (-hx - 0.35, 0.0)] {
                        if self.rng.chance(0.85) {
                            let ch = Aabb::new(
                                [c[0] + dx - 0.22, c[1] + dy - 0.22, z],
                                [c[0] + dx + 0.22, c[1] + dy + 0.22, z + 0.95],
                            );
                            let r = self.rooms[room].rect;
                            if ch.min[0] > r[0] + 0.2
                                && ch.max[0] < r[2] - 0.2
                                && ch.min[1] > r[1] + 0.2
                                && ch.max[1] < r[3] - 0.2
                            {
                                self.add_facing(room, "chair", ch, Some(away_from(dx, dy)));
                            }
                        }
                    }
                }
                self.put(room, "cabinet", [0.7, 0.7, 1.8], z, true, m);
                if self.rng.chance(0.4) {
                    self.put(room, "plant", [0.3, 0.3, 0.5], z, true, 0.3);
                }
            }
            RoomKind::Bedroom => {
                self.put(room, "bed", [1.6, 2.1, 0.55], z, true, m);
                self.put(room, "cabinet", [1.2, 0.6, 2.0], z, true, m);
                if self.rng.chance(0.4) {
                    self.put(room, "plant", [0.35, 0.35, 0.7], z, true, 0.3);
                }
                if self.rng.chance(0.35) {
                    self.desk(room, z);
                }
                if self.rng.chance(0.4) {
                    self.put(room, "chair", [0.46, 0.46, 0.95], z, true, 0.3);
                }
                if self.rng.chance(0.3) {
                    self.put(room, "plant", [0.35, 0.35, 0.7], z, true, 0.3);
                }
            }
            RoomKind::Bathroom => {
                self.put(room, "toilet", [0.45, 0.7, 0.8], z, true, 0.3);
                self.put(room, "cabinet", [0.6, 0.45, 0.85], z, true, 0.3);
                if self.rng.chance(0.25) {
                    self.put(room, "plant", [0.3, 0.3, 0.5], z, true, 0.2);
                }
            }
            RoomKind::Office => {
                self.desk(room, z);
                self.put(room, "shelf", [0.9, 0.35, 1.8], z, true, m);
                self.put(room, "plant", [0.4, 0.4, 0.9], z, true, 0.3);
            }
            RoomKind::Hallway => {
                if self.rng.chance(0.5) {
                    self.put(room, "plant", [0.4, 0.4, 0.9], z, true, 0.3);
                }
            }
        }
    }

    fn desk(&mut self, room: usize, z: f64) {
        if let Some(d) = self.put(room, "table", [1.2, 0.6, 0.75], z, true, 0.6) {
            let c = d.centre();
            let along_x = d.max[0] - d.min[0] > d.max[1] - d.min[1];
            let (hw, hd) = if along_x { (0.28, 0.03) } else { (0.03, 0.28) };
            self.add(
                room,
                "tv_monitor",
                Aabb::new([c[0] - hw, c[1] - hd, d.max[2]], [c[0] + hw, c[1] + hd, d.max[2] + 0.35]),
            );
            let r = self.rooms[room].rect;
            let (cx, cy) = if along_x {
                (c[0], if (d.min[1] - r[1]) < (r[3] - d.max[1]) { d.max[1] + 0.35 } else { d.min[1] - 0.35 })
            } else {
                (if (d.min[0] - r[0]) < (r[2] - d.max[0]) { d.max[0] + 0.35 } else { d.min[0] - 0.35 }, c[1])
            };
            let back = Some(away_from(cx - c[0], cy - c[1]));
            self.add_facing(
                room,
                "chair",
                Aabb::new([cx - 0.23, cy - 0.23, z], [cx + 0.23, cy + 0.23, z + 0.95]),
                back,
            );
        }
    }
}

/// The side of `a` nearest to a wall of the room `rect`.
pub fn nearest_wall(a: &Aabb, rect: &[f64; 4]) -> Side {
    let gaps = [
        (a.min[0] - rect[0], Side::MinX),
        (rect[2] - a.max[0], Side::MaxX),
        (a.min[1] - rect[1], Side::MinY),
        (rect[3] - a.max[1], Side::MaxY),
    ];
    gaps.iter().fold(gaps[0], |best, g| if g.0 < best.0 { *g } else { best }).1
}

/// The side of a chair at offset (`dx`, `dy`) from its table that faces away from the table.
fn away_from(dx: f64, dy: f64) -> Side {
    if dx.abs() > dy.abs() {
        if dx > 0.0 { Side::MaxX } else { Side::MinX }
    } else if dy > 0.0 {
        Side::MaxY
    } else {
        Side::MinY
    }
}

/// The shared wall segment of two room rectangles: `[axis, coord, from, to, length]`.
fn adjacent(a: &[f64; 4], b: &[f64; 4]) -> Option<[f64; 5]> {
    let eps = 1e-6;
    for (ax, c) in [(0.0, a[2]), (0.0, a[0])] {
        if (c - b[0]).abs() < eps || (c - b[2]).abs() < eps {
            let (from, to) = (a[1].max(b[1]), a[3].min(b[3]));
            if to - from > eps {
                return Some([ax, c, from, to, to - from]);
            }
        }
    }
    for (ax, c) in [(1.0, a[3]), (1.0, a[1])] {
        if (c - b[1]).abs() < eps || (c - b[3]).abs() < eps {
            let (from, to) = (a[0].max(b[0]), a[2].min(b[2]));
            if to - from > eps {
                return Some([ax, c, from, to, to - from]);
            }
        }
    }
    None
}

impl House {
    /// The floor plan for the navmesh: per floor the footprint, with walls and furniture footprints (anything
    /// that stands on the floor) as holes; the stair's ground footprint is a hole too, its landing a connector.
    pub fn floor_plan(&self) -> FloorPlan {
        let floors = self
            .floors
            .iter()
            .enumerate()
            .map(|(f, rect)| {
                let z = if f == 0 { 0.0 } else { UPPER_FLOOR_Z_M };
                let on_floor = |a: &Aabb| a.min[2] < z + 0.3 && a.max[2] > z + 0.05;
                let mut holes: Vec<Vec<[f64; 2]>> = self
                    .structure
                    .iter()
                    .filter(|s| s.kind == StructureKind::Wall || (s.kind == StructureKind::Step && f == 0))
                    .filter(|s| on_floor(&s.aabb))
                    .map(|s| s.aabb.footprint())
                    .collect();
                holes.extend(self.objects.iter().filter(|o| on_floor(&o.aabb)).map(|o| o.aabb.footprint()));
                if f == 1 {
                    // The stairwell: no floor above the stair.
                    for s in self.structure.iter().filter(|s| s.kind == StructureKind::Step) {
                        holes.push(s.aabb.footprint());
                    }
                }
                Floor {
                    z_m: z,
                    outer: vec![[rect[0], rect[1]], [rect[2], rect[1]], [rect[2], rect[3]], [rect[0], rect[3]]],
                    holes,
                }
            })
            .collect();
        FloorPlan { floors, stairs: self.stairs.clone() }
    }

    /// Objects of the six benchmark categories.
    pub fn goal_objects(&self) -> impl Iterator<Item = &Object> {
        self.objects.iter().filter(|o| sstg_core::categories::is_benchmark_category(&o.category))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generation_is_deterministic_and_varied() {
        let a = generate("s0", 1, &HouseParams::default());
        let b = generate("s0", 1, &HouseParams::default());
        assert_eq!(a, b);
        let c = generate("s1", 2, &HouseParams::default());
        assert_ne!(a.floors, c.floors);
        for h in [&a, &c] {
            assert!(h.rooms.iter().any(|r| r.kind == RoomKind::Living));
            assert!(h.goal_objects().count() >= 3, "{} goal objects", h.goal_objects().count());
        }
    }

    #[test]
    fn beds_in_bedrooms_toilets_in_bathrooms() {
        for seed in 0..20 {
            let h = generate("s", seed, &HouseParams::default());
            for o in &h.objects {
                let kind = h.rooms[o.room].kind;
                match o.category.as_str() {
                    "bed" => assert_eq!(kind, RoomKind::Bedroom),
                    "toilet" => assert_eq!(kind, RoomKind::Bathroom),
                    "sofa" => assert_eq!(kind, RoomKind::Living),
                    _ => {}
                }
            }
        }
    }
}
