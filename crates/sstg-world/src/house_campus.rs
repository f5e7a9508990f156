//! A building at a campus's scale: one floor of about 15,000 m², corridors between rows of rooms, a few hundred
//! rooms furnished as the houses' rooms are (offices with desks, chairs and monitors; meeting rooms; lounges
//! with sofas and TVs; restrooms; on-call rooms with beds), cross corridors joining the corridors, and a few
//! rooms with no door, which are islands of their own as closed rooms are in a real building's map.
//!
//! Along y the floor repeats a band: a row of rooms, a corridor, a row of rooms (the rows of neighbouring bands
//! stand back to back). Along x cross corridors cut the bands every `cross_every_m`. Each row between two cross
//! corridors is split into rooms of 3.2–6 m (now and then a large one of 8–12 m), each with a door to its
//! corridor; neighbours share a door now and then.

use serde::{Deserialize, Serialize};

use super::{Aabb, adjacent, snap};
use super::{Builder, DOOR_WIDTH_M, House, Room, RoomKind, Structure, StructureKind, WALL_HEIGHT_M, WALL_THICKNESS_M};
use crate::rng::Rng;

/// Campus generation parameters (every one free: sized like an office building, not taken from a source).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CampusParams {
    /// Footprint along x, metres.
    pub width_m: f64,
    /// Footprint along y, metres.
    pub depth_m: f64,
    /// Corridor width, metres.
    pub corridor_m: f64,
    /// Depth of a row of rooms, metres (adjusted so the bands fill the footprint).
    pub room_depth_m: f64,
    /// Spacing of the cross corridors, metres.
    pub cross_every_m: f64,
    /// Probability that a room has no door (an island).
    pub closed_probability: f64,
    /// Probability of a door between neighbouring rooms of a row.
    pub extra_door_probability: f64,
}

impl Default for CampusParams {
    fn default() -> Self {
        Self {
            width_m: 150.0,
            depth_m: 100.0,
            corridor_m: 2.4,
            room_depth_m: 5.5,
            cross_every_m: 30.0,
            closed_probability: 0.03,
            extra_door_probability: 0.15,
        }
    }
}

impl CampusParams {
    /// Refuses footprints too small for one band and one room, and probabilities outside [0, 1].
    pub fn check(&self) -> crate::Result<()> {
        let bad = |what: String| Err(crate::Error::BadInput(format!("campus: {what}")));
        if !(self.corridor_m >= DOOR_WIDTH_M + 0.3 && self.corridor_m <= 10.0) {
            return bad(format!("corridor_m {} must be in [{}, 10] m", self.corridor_m, DOOR_WIDTH_M + 0.3));
        }
        if !(self.room_depth_m >= 3.0 && self.room_depth_m <= 20.0) {
            return bad(format!("room_depth_m {} must be in [3, 20] m", self.room_depth_m));
        }
        if !(self.depth_m >= 2.0 * self.room_depth_m + self.corridor_m && self.depth_m <= 1000.0) {
            return bad(format!(
                "depth_m {} must hold one band (two rows and a corridor) and be at most 1000 m",
                self.depth_m
            ));
        }
        if !(self.cross_every_m >= 8.0 && self.width_m >= 8.0 && self.width_m <= 1000.0) {
            return bad(format!(
                "width_m {} must be in [8, 1000] m and cross_every_m {} at least 8 m",
                self.width_m, self.cross_every_m
            ));
        }
        for (name, p) in
            [("closed_probability", self.closed_probability), ("extra_door_probability", self.extra_door_probability)]
        {
            if !(0.0..=1.0).contains(&p) {
                return bad(format!("{name} {p} must be in [0, 1]"));
            }
        }
        Ok(())
    }
}

/// Generates the campus building (one floor).
pub fn generate_campus(scene_id: &str, seed: u64, params: &CampusParams) -> crate::Result<House> {
    params.check()?;
    let mut b = Builder {
        seed,
        rng: Rng::new(seed, "campus"),
        rooms: Vec::new(),
        structure: Vec::new(),
        objects: Vec::new(),
        door_zones: Vec::new(),
    };
    let (w, d) = (snap(params.width_m), snap(params.depth_m));
    let ground = [0.0, 0.0, w, d];
    b.slabs_and_outer_walls(ground, 0.0);
    let c = params.corridor_m;
    // Bands of (row, corridor, row), as many as fit at the asked room depth, the rows deepened to fill.
    let bands = ((d / (2.0 * params.room_depth_m + c)).floor() as usize).max(1);
    let row_depth = (d / bands as f64 - c) / 2.0;
    // Cross corridors: centred in each gap between segments of about `cross_every_m`.
    let segments = ((w / params.cross_every_m).round() as usize).max(1);
    let cross_x: Vec<f64> = (1..segments).map(|k| snap(w * k as f64 / segments as f64 - c / 2.0)).collect();
    let mut x_cuts = vec![(0.0, 0.0)];
    x_cuts.extend(cross_x.iter().map(|&x| (x, x + c)));
    x_cuts.push((w, w));
    let mut corridors = Vec::new();
    for band in 0..bands {
        let y0 = snap(band as f64 * (2.0 * row_depth + c));
        let (cy0, cy1) = (snap(y0 + row_depth), snap(y0 + row_depth + c));
        let y1 = if band + 1 == bands { d } else { snap(y0 + 2.0 * row_depth + c) };
        corridors.push(b.room(RoomKind::Hallway, [0.0, cy0, w, cy1]));
        // The rows: below the corridor (door on its upper wall), above it (door on its lower wall, and a back
        // wall shared with the next band's first row). Only the outermost rows meet no cross corridor piece,
        // so only their ends are walled here.
        for (row, door_y, outermost) in [([y0, cy0], cy0, band == 0), ([cy1, y1], cy1, band + 1 == bands)] {
            for seg in x_cuts.windows(2) {
                let (sx0, sx1) = (seg[0].1, seg[1].0);
                let back = (door_y == cy1 && band + 1 < bands).then_some(y1);
                b.row(params, [sx0, row[0], sx1, row[1]], (door_y, back), outermost.then_some(w));
            }
        }
    }
    // Cross corridor pieces between consecutive corridors (through the back-to-back rows), walled along x.
    for pair in corridors.windows(2) {
        let (below, above) = (b.rooms[pair[0]].rect, b.rooms[pair[1]].rect);
        for &x in &cross_x {
            let rect = [x, below[3], x + c, above[1]];
            b.room(RoomKind::Hallway, rect);
            for wx in [x, x + c] {
                b.wall_with_door(&[0.0, wx, rect[1], rect[3], rect[3] - rect[1]], 0.0, false);
            }
        }
    }
    // Corridors and rooms are furnished as the houses' are (plants in the corridors now and then).
    for room in 0..b.rooms.len() {
        b.furnish(room, 0.0);
    }
    b.decorate(&[ground]);
    Ok(House {
        scene_id: scene_id.to_owned(),
        seed,
        floors: vec![ground],
        rooms: b.rooms,
        structure: b.structure,
        objects: b.objects,
        stairs: Vec::new(),
    })
}

impl Builder {
    /// Floor and ceiling slabs and the four outer walls (inside the footprint) of a footprint at height `z`.
    pub(super) fn slabs_and_outer_walls(&mut self, rect: [f64; 4], z: f64) {
        self.structure.push(Structure {
            kind: StructureKind::Floor,
            aabb: Aabb::new([rect[0], rect[1], z - 0.1], [rect[2], rect[3], z]),
        });
        self.structure.push(Structure {
            kind: StructureKind::Ceiling,
            aabb: Aabb::new([rect[0], rect[1], z + WALL_HEIGHT_M], [rect[2], rect[3], z + WALL_HEIGHT_M + 0.1]),
        });
        let t = WALL_THICKNESS_M;
        let top = z + WALL_HEIGHT_M;
        for a in [
            Aabb::new([rect[0], rect[1], z], [rect[2], rect[1] + t, top]),
            Aabb::new([rect[0], rect[3] - t, z], [rect[2], rect[3], top]),
            Aabb::new([rect[0], rect[1], z], [rect[0] + t, rect[3], top]),
            Aabb::new([rect[2] - t, rect[1], z], [rect[2], rect[3], top]),
        ] {
            self.structure.push(Structure { kind: StructureKind::Wall, aabb: a });
        }
    }

    /// Adds a room on the ground floor; its index.
    fn room(&mut self, kind: RoomKind, rect: [f64; 4]) -> usize {
        let id = self.rooms.len();
        self.rooms.push(Room { id, kind, floor: 0, rect });
        id
    }

    /// Splits one row `[x0, y0, x1, y1]` into rooms, each with a door on the corridor wall at `door_y` (unless
    /// closed), walls between neighbours (now and then with a door), a wall along `back` when given, and walls
    /// at the row's ends inside a footprint `width` wide when given.
    fn row(&mut self, params: &CampusParams, rect: [f64; 4], (door_y, back): (f64, Option<f64>), width: Option<f64>) {
        let mut cuts = vec![rect[0]];
        loop {
            let last = *cuts.last().unwrap_or(&rect[0]);
            let wide = if self.rng.chance(0.12) { self.rng.range(8.0, 12.0) } else { self.rng.range(3.2, 6.0) };
            if rect[2] - last < wide + 3.2 {
                break;
            }
            cuts.push(snap(last + wide));
        }
        cuts.push(rect[2]);
        let first = self.rooms.len();
        for pair in cuts.windows(2) {
            let r = [pair[0], rect[1], pair[1], rect[3]];
            let kind = self.campus_kind(r);
            self.room(kind, r);
        }
        for k in first..self.rooms.len() {
            let r = self.rooms[k].rect;
            let closed = self.rng.chance(params.closed_probability);
            let door = r[2] - r[0] >= DOOR_WIDTH_M + 0.6 && !closed;
            self.wall_with_door(&[1.0, door_y, r[0], r[2], r[2] - r[0]], 0.0, door);
            if let Some(y) = back {
                self.wall_with_door(&[1.0, y, r[0], r[2], r[2] - r[0]], 0.0, false);
            }
            if k + 1 < self.rooms.len()
                && let Some(s) = adjacent(&r, &self.rooms[k + 1].rect)
            {
                let door = s[4] >= DOOR_WIDTH_M + 0.6 && self.rng.chance(params.extra_door_probability);
                self.wall_with_door(&s, 0.0, door);
            }
        }
        if let Some(w) = width {
            for x in [rect[0], rect[2]].into_iter().filter(|&x| x > 1e-9 && x < w - 1e-9) {
                self.wall_with_door(&[0.0, x, rect[1], rect[3], rect[3] - rect[1]], 0.0, false);
            }
        }
    }

    /// What a room of a row is for: large rooms are meeting rooms or lounges, small ones offices mostly, with
    /// restrooms and on-call rooms among them.
    fn campus_kind(&mut self, r: [f64; 4]) -> RoomKind {
        let width = r[2] - r[0];
        if width >= 8.0 {
            return if self.rng.chance(0.5) { RoomKind::Kitchen } else { RoomKind::Living };
        }
        let u = self.rng.range(0.0, 1.0);
        if u < 0.1 {
            RoomKind::Bathroom
        } else if u < 0.2 {
            RoomKind::Bedroom
        } else if u < 0.28 {
            RoomKind::Living
        } else {
            RoomKind::Office
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[ignore = "prints the default campus's rooms and objects"]
    fn default_campus_counts() {
        let a = generate_campus("c", 1, &CampusParams::default()).unwrap();
        let mut counts = std::collections::BTreeMap::new();
        for o in &a.objects {
            *counts.entry(o.category.as_str()).or_insert(0) += 1;
        }
        println!("{} rooms, {} structure, {} objects: {counts:?}", a.rooms.len(), a.structure.len(), a.objects.len());
    }

    #[test]
    fn a_campus_is_large_deterministic_and_holds_every_category() {
        let params = CampusParams { width_m: 60.0, depth_m: 40.0, ..Default::default() };
        let a = generate_campus("c", 3, &params).unwrap();
        assert_eq!(a, generate_campus("c", 3, &params).unwrap());
        let offices = a.rooms.iter().filter(|r| r.kind == RoomKind::Office).count();
        assert!(a.rooms.len() >= 40 && offices >= 15, "{} rooms, {offices} offices", a.rooms.len());
        for category in sstg_core::categories::CATEGORIES {
            assert!(a.objects.iter().any(|o| o.category == *category), "no {category}");
        }
        let bad = CampusParams { depth_m: 5.0, ..Default::default() };
        let e = generate_campus("c", 3, &bad).unwrap_err().to_string();
        assert!(e.contains("depth_m 5"), "{e}");
    }
}
