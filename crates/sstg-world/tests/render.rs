//! The rasteriser against the ray caster on the survey's own poses: depth within 1 mm on at least 99.9 % of
//! pixels, and instance ids equal except on edge pixels (where the ray caster's id differs from a neighbour's).
#![allow(clippy::unwrap_used)]

use sstg_core::frames::{map_from_camera, pose_from_xyz_yaw};
use sstg_nav::topology::{TopologyParams, build_topology};
use sstg_world::house::{HouseParams, generate};
use sstg_world::render::{View, render, render_raycast};
use sstg_world::scene::Scene;
use sstg_world::survey::camera_for;

#[derive(Default, Debug)]
struct Tally {
    pixels: usize,
    depth_off: usize,
    id_off_interior: usize,
    id_off_edge: usize,
    rgb_off_interior: usize,
}

fn edge(v: &View, x: usize, y: usize) -> bool {
    let (w, h) = (v.width as usize, v.height as usize);
    let id = v.semantic[y * w + x];
    let d = v.depth_m[y * w + x];
    for (dx, dy) in [(-1i64, -1i64), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
        if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
            continue;
        }
        let j = ny as usize * w + nx as usize;
        // A different id, or a depth step (an edge between two faces of one object).
        if v.semantic[j] != id || v.depth_m[j].is_nan() != d.is_nan() || (v.depth_m[j] - d).abs() > 0.05 {
            return true;
        }
    }
    false
}

fn compare(a: &View, b: &View, t: &mut Tally) {
    let w = a.width as usize;
    for i in 0..a.depth_m.len() {
        t.pixels += 1;
        let (da, db) = (a.depth_m[i], b.depth_m[i]);
        let same_depth = (da.is_nan() && db.is_nan()) || (da - db).abs() <= 1e-3;
        t.depth_off += usize::from(!same_depth);
        let on_edge = edge(b, i % w, i / w);
        if a.semantic[i] != b.semantic[i] {
            if on_edge {
                t.id_off_edge += 1;
            } else {
                t.id_off_interior += 1;
            }
        }
        if !on_edge && a.rgb[3 * i..3 * i + 3] != b.rgb[3 * i..3 * i + 3] {
            t.rgb_off_interior += 1;
        }
    }
}

#[test]
fn the_rasteriser_matches_the_ray_caster_on_survey_views() {
    let mut t = Tally::default();
    for (k, seed) in [3u64, 11, 29].into_iter().enumerate() {
        let house = generate(&format!("cmp{k}"), seed, &HouseParams::default());
        let scene = Scene::new(&house);
        let mesh = house.floor_plan().build(&sstg_nav::build::floorplan::FloorPlanParams::default()).unwrap();
        let topo = build_topology(&mesh, &TopologyParams { seed: 20_260_719 + k as u64, ..Default::default() });
        // Both presets: 120° square and 90° wide, at a quarter of the paper's resolution on eight nodes, and at
        // the paper's 640×640 on one.
        for (hfov, scale, nodes) in [(120.0, 0.25, 8), (90.0, 0.25, 8), (120.0, 1.0, 1)] {
            let camera = camera_for(hfov, scale).unwrap();
            for node in topo.nodes.iter().step_by(3).take(nodes) {
                for v in 0..4 {
                    let yaw = f64::from(v) * std::f64::consts::FRAC_PI_2 + 0.3 * f64::from(k as u32);
                    let p = node.point;
                    let pose = map_from_camera(&pose_from_xyz_yaw(p.x, p.y, p.z, yaw), 1.25);
                    compare(&render(&scene, &camera, &pose), &render_raycast(&scene, &camera, &pose), &mut t);
                }
            }
        }
    }
    eprintln!("{t:?}");
    assert!(t.pixels > 100_000);
    assert!(t.depth_off as f64 <= 1e-3 * t.pixels as f64, "{t:?}");
    assert_eq!(t.id_off_interior, 0, "{t:?}");
    assert!(t.rgb_off_interior as f64 <= 1e-4 * t.pixels as f64, "{t:?}");
}

/// A camera inside a box sees it at depth 0 everywhere, as the solid ray cast does.
#[test]
fn a_camera_inside_a_box_sees_it_everywhere() {
    let house = generate("inside", 5, &HouseParams::default());
    let scene = Scene::new(&house);
    let o = house.objects.iter().find(|o| o.aabb.max[2] > 1.3 && o.parts.is_empty()).or(house.objects.first());
    let o = o.unwrap();
    let part = o.solid_parts()[0];
    let c = part.aabb.centre();
    let camera = camera_for(120.0, 0.1).unwrap();
    let pose = map_from_camera(&pose_from_xyz_yaw(c[0], c[1], c[2] - 1.25, 0.4), 1.25);
    let (a, b) = (render(&scene, &camera, &pose), render_raycast(&scene, &camera, &pose));
    assert_eq!(a.depth_m, b.depth_m);
    assert_eq!(a.semantic, b.semantic);
}
