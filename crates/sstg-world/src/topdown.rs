//! `sstg world render`: a top-down picture of a house — rooms, walls, objects by category, the navmesh
//! boundary and the survey nodes.

use std::path::Path;

use nalgebra::Point3;
use sstg_nav::NavMesh;
use sstg_nav::render::Canvas;

use crate::error::{Error, Result};
use crate::house::{House, RoomKind, StructureKind};

/// The colour of a category in pictures (shared with the semantic-map figures).
pub fn category_colour(category: &str) -> [u8; 3] {
    match category {
        "chair" => [230, 120, 20],
        "bed" => [120, 80, 200],
        "plant" => [30, 160, 40],
        "toilet" => [20, 170, 200],
        "tv_monitor" => [20, 20, 20],
        "sofa" => [210, 30, 60],
        _ => [170, 160, 150],
    }
}

/// Draws floor `floor` of `house` (with `mesh` and `nodes`) to `path`.
pub fn render_house(
    house: &House,
    mesh: &NavMesh,
    nodes: &[Point3<f64>],
    floor: usize,
    px_per_m: f64,
    path: &Path,
) -> Result<(usize, usize)> {
    let Some(rect) = house.floors.get(floor) else {
        return Err(Error::BadInput(format!(
            "scene {} has {} floors; there is no floor {floor}",
            house.scene_id,
            house.floors.len()
        )));
    };
    let mut canvas = Canvas::new([rect[0], rect[1]], [rect[2], rect[3]], 0.5, px_per_m)?;
    for room in house.rooms.iter().filter(|r| r.floor == floor) {
        let c = match room.kind {
            RoomKind::Living => [250, 236, 210],
            RoomKind::Kitchen => [236, 250, 220],
            RoomKind::Bedroom => [226, 232, 252],
            RoomKind::Bathroom => [214, 244, 250],
            RoomKind::Office => [246, 226, 246],
            RoomKind::Hallway => [238, 238, 238],
        };
        canvas.fill_rect(room.rect[0], room.rect[1], room.rect[2], room.rect[3], c);
    }
    let z = if floor == 0 { 0.0 } else { crate::house::UPPER_FLOOR_Z_M };
    for layer in mesh.layers().iter().filter(|l| (l.z_m - z).abs() < 0.5) {
        for tri in layer.triangles() {
            let v = |i: u32| {
                let p = layer.vertices()[i as usize];
                Point3::new(p[0], p[1], 0.0)
            };
            canvas.fill_triangle(&v(tri[0]), &v(tri[1]), &v(tri[2]), [200, 222, 240]);
        }
    }
    for (_, a, b) in mesh.boundary_edges().into_iter().filter(|(li, _, _)| (mesh.layers()[*li].z_m - z).abs() < 0.5) {
        canvas.segment(&a, &b, [90, 130, 170], 0);
    }
    for s in house
        .structure
        .iter()
        .filter(|s| (s.kind == StructureKind::Wall || s.kind == StructureKind::Step) && (s.aabb.min[2] - z).abs() < 0.5)
    {
        canvas.fill_rect(
            s.aabb.min[0],
            s.aabb.min[1],
            s.aabb.max[0],
            s.aabb.max[1],
            if s.kind == StructureKind::Wall { [60, 60, 60] } else { [150, 120, 90] },
        );
    }
    let mut objects: Vec<_> =
        house.objects.iter().filter(|o| (o.aabb.min[2] - z) < 2.0 && o.aabb.min[2] >= z - 0.5).collect();
    // Things on top of others (TVs, monitors) last, so they stay visible.
    objects.sort_by(|a, b| a.aabb.min[2].total_cmp(&b.aabb.min[2]));
    for o in objects {
        canvas.fill_rect(o.aabb.min[0], o.aabb.min[1], o.aabb.max[0], o.aabb.max[1], category_colour(&o.category));
    }
    for n in nodes.iter().filter(|n| (n.z - z).abs() < 0.5) {
        canvas.disc(n, 0.06, [20, 20, 120]);
    }
    Ok(canvas.save_png(path)?)
}
