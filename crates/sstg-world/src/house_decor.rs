//! Things on walls, where real detectors hallucinate (PERCEPTION.md §5): windows in outer walls, mirrors,
//! picture frames and wall-mounted TVs, placed after the furniture from a stream of their own.

use super::{Aabb, Builder, Material, Object, Part, RoomKind, Structure, StructureKind, UPPER_FLOOR_Z_M};
use crate::rng::Rng;

/// One thing a room may have on its walls: what, the chance, its width range and its bottom and top above the
/// floor (metres), and whether it goes on outer walls only (windows).
type Decor = (StructureKind, f64, [f64; 2], [f64; 2], bool);

impl Builder {
    /// Things on walls, where real detectors hallucinate (PERCEPTION.md §5): windows in outer walls, mirrors,
    /// picture frames and wall-mounted TVs. Drawn from a stream of their own after the furniture, so the rooms,
    /// doors and furniture are those of a house without them.
    pub(super) fn decorate(&mut self, floors: &[[f64; 4]]) {
        let mut rng = Rng::new(self.seed, "decor");
        for room in 0..self.rooms.len() {
            let (kind, floor) = (self.rooms[room].kind, self.rooms[room].floor);
            let z = UPPER_FLOOR_Z_M * floor as f64;
            let outer = floors.get(floor).copied().unwrap_or([f64::NAN; 4]);
            let plan: &[Decor] = match kind {
                RoomKind::Living => &[
                    (StructureKind::Window, 0.9, [1.2, 1.6], [0.9, 2.1], true),
                    (StructureKind::Window, 0.5, [1.0, 1.4], [0.9, 2.1], true),
                    (StructureKind::Picture, 0.8, [0.6, 1.0], [1.3, 1.9], false),
                    (StructureKind::Picture, 0.4, [0.4, 0.7], [1.4, 1.9], false),
                ],
                RoomKind::Bedroom => &[
                    (StructureKind::Window, 0.85, [1.0, 1.4], [0.9, 2.1], true),
                    (StructureKind::Picture, 0.6, [0.5, 0.9], [1.3, 1.9], false),
                    (StructureKind::Mirror, 0.3, [0.4, 0.6], [0.3, 1.9], false),
                ],
                RoomKind::Kitchen => &[(StructureKind::Window, 0.8, [0.9, 1.3], [1.0, 2.0], true)],
                RoomKind::Bathroom => &[
                    (StructureKind::Mirror, 0.9, [0.5, 0.8], [1.1, 1.9], false),
                    (StructureKind::Window, 0.4, [0.5, 0.7], [1.4, 2.0], true),
                ],
                RoomKind::Office => &[
                    (StructureKind::Window, 0.85, [1.0, 1.4], [0.9, 2.1], true),
                    (StructureKind::Picture, 0.5, [0.5, 0.9], [1.3, 1.9], false),
                ],
                RoomKind::Hallway => &[
                    (StructureKind::Picture, 0.5, [0.4, 0.8], [1.3, 1.9], false),
                    (StructureKind::Mirror, 0.3, [0.5, 0.7], [1.0, 1.8], false),
                ],
            };
            for &(what, chance, width, height, outer_only) in plan {
                if !rng.chance(chance) {
                    continue;
                }
                let w = rng.range(width[0], width[1]);
                if let Some(aabb) =
                    self.on_wall(&mut rng, room, w, [z + height[0], z + height[1]], 0.12, outer_only.then_some(&outer))
                {
                    self.structure.push(Structure { kind: what, aabb });
                }
            }
            // A wall-mounted TV, a thin dark or lit screen at eye height.
            if matches!(kind, RoomKind::Living | RoomKind::Bedroom) && rng.chance(0.3) {
                let w = rng.range(0.9, 1.3);
                let h = 0.56 * w;
                let bottom = z + rng.range(1.0, 1.3);
                if let Some(aabb) = self.on_wall(&mut rng, room, w, [bottom, bottom + h], 0.16, None) {
                    let id = self.objects.len() as u32 + 1;
                    let mut parts_rng = Rng::new(self.seed, &format!("parts/{id}"));
                    let material = if parts_rng.chance(0.5) { Material::Dark } else { Material::Matte };
                    let parts = vec![Part { aabb, colour: [18, 18, 22], material }];
                    self.objects.push(Object {
                        id,
                        category: "tv_monitor".into(),
                        room,
                        aabb,
                        colour: [25, 25, 30],
                        parts,
                    });
                }
            }
        }
    }

    /// A box `w` wide and `z` high on a wall of `room`, reaching `depth_m` into the room from the room's edge
    /// (through the wall's thickness), on one whole wall piece (not across a door or an open plan), clear of
    /// furniture in front of it, of other things on walls and of door zones; on an outer wall of `outer` when
    /// given. `None` after 30 tries.
    fn on_wall(
        &self,
        rng: &mut Rng,
        room: usize,
        w: f64,
        z: [f64; 2],
        depth_m: f64,
        outer: Option<&[f64; 4]>,
    ) -> Option<Aabb> {
        let r = self.rooms[room].rect;
        for _ in 0..30 {
            let side = rng.index(4);
            let along = rng.f64();
            // The axis the wall runs along, and the wall's coordinate on the other.
            let (axis, edge, into) = match side {
                0 => (1, r[0], 1.0),
                1 => (1, r[2], -1.0),
                2 => (0, r[1], 1.0),
                _ => (0, r[3], -1.0),
            };
            if let Some(o) = outer {
                let on_outer = if axis == 1 { edge == o[0] || edge == o[2] } else { edge == o[1] || edge == o[3] };
                if !on_outer {
                    continue;
                }
            }
            let (lo, hi) = if axis == 1 { (r[1], r[3]) } else { (r[0], r[2]) };
            if hi - lo < w + 0.8 {
                continue;
            }
            let a0 = lo + 0.4 + along * (hi - lo - 0.8 - w);
            let (n0, n1) = if into > 0.0 { (edge, edge + depth_m) } else { (edge - depth_m, edge) };
            let aabb = if axis == 1 {
                Aabb::new([n0, a0, z[0]], [n1, a0 + w, z[1]])
            } else {
                Aabb::new([a0, n0, z[0]], [a0 + w, n1, z[1]])
            };
            let on_a_wall = self.structure.iter().any(|s| {
                s.kind == StructureKind::Wall
                    && s.aabb.min[axis] <= aabb.min[axis]
                    && aabb.max[axis] <= s.aabb.max[axis]
                    && s.aabb.min[1 - axis] <= edge
                    && edge <= s.aabb.max[1 - axis]
                    && s.aabb.min[2] <= z[0]
                    && z[1] <= s.aabb.max[2]
            });
            // What stands in front of it, up to 0.6 m into the room, must be lower than its bottom.
            let mut front = aabb;
            if into > 0.0 {
                front.max[1 - axis] += 0.6;
            } else {
                front.min[1 - axis] -= 0.6;
            }
            let blocked = self
                .objects
                .iter()
                .any(|o| o.aabb.overlaps_xy(&front, 0.05) && o.aabb.max[2] > z[0] && o.aabb.min[2] < z[1])
                || self.structure.iter().any(|s| {
                    s.kind.is_feature()
                        && s.aabb.overlaps_xy(&aabb, 0.2)
                        && s.aabb.min[2] < z[1]
                        && z[0] < s.aabb.max[2]
                })
                || self.door_zones.iter().any(|d| d.overlaps_xy(&aabb, 0.1) && d.min[2] < z[1] && z[0] < d.max[2]);
            if on_a_wall && !blocked {
                return Some(aabb);
            }
        }
        None
    }
}
