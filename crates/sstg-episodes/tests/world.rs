//! The embedded world as generated: determinism, episode and viewpoint rules, the capture, the detector and
//! verifier.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

use std::collections::BTreeMap;
use std::path::Path;

use sstg_episodes::content::read_content;
use sstg_episodes::world::generate_world;
use sstg_world::world::{Preset, World};

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    sstg_core::fsx::read_tree(dir).unwrap()
}

#[test]
fn generation_is_byte_identical_for_a_seed() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    generate_world(Preset::Minival, None, 5, &a).unwrap();
    generate_world(Preset::Minival, None, 5, &b).unwrap();
    let (fa, fb) = (files(&a), files(&b));
    assert_eq!(fa, fb);
    assert!(fa.contains_key("world.json") && fa.keys().any(|k| k.ends_with(".json.gz")));
    let c = dir.path().join("c");
    generate_world(Preset::Minival, None, 6, &c).unwrap();
    assert_ne!(files(&c), fa);
}

#[test]
fn episodes_and_viewpoints_obey_their_rules() {
    let dir = tempfile::tempdir().unwrap();
    let w = generate_world(Preset::Minival, None, 1, &dir.path().join("w")).unwrap();
    assert_eq!(w.manifest.episodes, 30);
    for scene in &w.manifest.scenes {
        let house = w.house(scene).unwrap();
        let mesh = house.floor_plan().build(&sstg_nav::build::floorplan::FloorPlanParams::default()).unwrap();
        let content = read_content(&w.dir.join("content").join(format!("{scene}.json.gz"))).unwrap();
        assert!(!content.goals.is_empty());
        for (cat, goals) in &content.goals {
            for g in goals {
                let o = house.objects.iter().find(|o| o.id == g.object_id).unwrap();
                assert_eq!(&o.category, cat);
                assert!(!g.view_points.is_empty());
                for v in &g.view_points {
                    assert!(mesh.is_navigable(&v.position), "viewpoint off the navmesh");
                    let dx = (o.aabb.min[0] - v.position.x).max(v.position.x - o.aabb.max[0]).max(0.0);
                    let dy = (o.aabb.min[1] - v.position.y).max(v.position.y - o.aabb.max[1]).max(0.0);
                    assert!(dx.hypot(dy) <= 1.0 + 1e-9, "viewpoint more than 1 m from the object");
                    assert!(v.iou > 0.0 && v.iou <= 1.0);
                }
            }
        }
        for e in &content.episodes {
            assert!(mesh.is_navigable(&e.start));
            assert!((1.0..=30.0).contains(&e.geodesic_m), "{}", e.geodesic_m);
            assert!(e.geodesic_m / e.euclidean_m >= 1.1 - 1e-9);
            // ℓ is the exact geodesic to the nearest viewpoint of the category.
            let targets: Vec<_> = content.goals[&e.category]
                .iter()
                .flat_map(|g| g.view_points.iter().map(|v| mesh.locate(&v.position).unwrap()))
                .collect();
            let (_, d) = mesh.nearest_geodesic(&mesh.locate(&e.start).unwrap(), &targets).unwrap();
            assert!((d - e.geodesic_m).abs() < 1e-6, "{d} vs {}", e.geodesic_m);
        }
    }
}

#[test]
fn bad_requests_are_clear_errors_and_leave_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    assert!(Preset::parse("huge").unwrap_err().to_string().contains("minival"));
    let busy = dir.path().join("busy");
    std::fs::create_dir_all(&busy).unwrap();
    std::fs::write(busy.join("notes.txt"), "mine").unwrap();
    let err = generate_world(Preset::Minival, None, 0, &busy).unwrap_err().to_string();
    assert!(err.contains("is not an sstg world"), "{err}");
    assert_eq!(std::fs::read_to_string(busy.join("notes.txt")).unwrap(), "mine");
    assert!(!dir.path().join("busy.partial").exists());
    let w = generate_world(Preset::Minival, Some(1), 0, &dir.path().join("w")).unwrap();
    let err = w.house("no-such-scene").unwrap_err().to_string();
    assert!(err.contains("no scene \"no-such-scene\"") && err.contains(&w.manifest.scenes[0]), "{err}");
    assert!(World::open(&busy).unwrap_err().to_string().contains("no world.json"));
}

#[test]
fn the_capture_is_byte_identical_and_complete() {
    let dir = tempfile::tempdir().unwrap();
    let w = generate_world(Preset::Minival, Some(1), 2, &dir.path().join("w")).unwrap();
    let house = w.house(&w.manifest.scenes[0]).unwrap();
    let params = sstg_world::survey::SurveyParams { scale: 0.05, ..Default::default() };
    // Same bag name in two places (the name is part of the metadata).
    let (a, b) = (dir.path().join("one").join("bag"), dir.path().join("two").join("bag"));
    std::fs::create_dir_all(a.parent().unwrap()).unwrap();
    std::fs::create_dir_all(b.parent().unwrap()).unwrap();
    let ra = sstg_world::survey::survey(&house, &a, &params).unwrap();
    sstg_world::survey::survey(&house, &b, &params).unwrap();
    assert_eq!(ra.views, 4 * ra.nodes);
    // 8 topics: per view tf, rgb, depth, info, semantic; per node the node pose; tf_static and map once.
    assert_eq!(ra.messages as usize, 5 * ra.views + ra.nodes + 2);
    let (fa, fb) = (files(&a), files(&b));
    assert_eq!(fa.len(), 3, "the MCAP, metadata.yaml and the Foxglove layout");
    let layout: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join(sstg_ros::foxglove::LAYOUT_FILE)).unwrap()).unwrap();
    let named = sstg_ros::foxglove::topics_named(&layout);
    let bag = sstg_ros::read::read_recording(&a).unwrap();
    for t in &named {
        assert!(bag.channels.iter().any(|c| &c.topic == t), "the layout names {t}, which the capture lacks");
    }
    assert!(named.iter().any(|t| t == "/camera/color/image_raw") && named.iter().any(|t| t == "/map"), "{named:?}");
    assert!(fa == fb, "two surveys of the same house differ");
}

#[test]
fn the_detector_answers_in_the_papers_format_and_is_seeded() {
    let dir = tempfile::tempdir().unwrap();
    let w = generate_world(Preset::Minival, Some(1), 4, &dir.path().join("w")).unwrap();
    let house = w.house(&w.manifest.scenes[0]).unwrap();
    let scene = sstg_world::scene::Scene::new(&house);
    let camera = sstg_world::survey::camera_for(120.0, 0.25).unwrap();
    // Look at every goal object from one of its viewpoints, in four directions.
    let content = read_content(&w.dir.join("content").join(format!("{}.json.gz", house.scene_id))).unwrap();
    let mut detected = 0;
    let mut parsed = 0;
    let mut answers = 0;
    for (node, g) in content.goals.values().flatten().enumerate() {
        let v = g.view_points[0];
        let renders: Vec<_> = (0..4)
            .map(|k| {
                let base = sstg_core::frames::pose_from_xyz_yaw(
                    v.position.x,
                    v.position.y,
                    v.position.z,
                    v.yaw_rad + f64::from(k) * std::f64::consts::FRAC_PI_2,
                );
                sstg_world::render::render(&scene, &camera, &sstg_core::frames::map_from_camera(&base, 1.25))
            })
            .collect();
        let views: Vec<_> = renders
            .iter()
            .map(|r| sstg_world::detector::SemanticView {
                width: r.width,
                height: r.height,
                ids: &r.semantic,
                hfov_deg: 120.0,
                map_from_camera: None,
            })
            .collect();
        let raw =
            sstg_world::detector::respond(sstg_world::detector::Profile::Gpt54.into(), 9, &house, node as u32, &views);
        assert_eq!(
            raw,
            sstg_world::detector::respond(sstg_world::detector::Profile::Gpt54.into(), 9, &house, node as u32, &views)
        );
        answers += 1;
        let cleaned = raw.trim().replace("```json", "").replace("```", "");
        if let Ok(json) = serde_json::from_str::<serde_json::Value>(cleaned.trim()) {
            parsed += 1;
            let dets = json["detections"].as_array().unwrap();
            if dets.iter().any(|d| d["category"] == g.category.as_str() && d["view_index"] == 0) {
                detected += 1;
            }
        }
    }
    assert!(answers > 3 && parsed >= answers - 1, "{parsed}/{answers} answers parse");
    assert!(detected * 2 >= answers, "the gpt54 profile sees most goals it faces: {detected}/{answers}");
    // The verifier at a goal viewpoint facing the object sees it.
    let g = content.goals.values().flatten().next().unwrap();
    let stop = g.view_points[0].position;
    let arrival = sstg_world::verifier::verify(
        sstg_world::detector::Profile::Gpt54.into(),
        1,
        &house,
        &scene,
        &stop,
        &g.position,
        &g.category,
        0.25,
    )
    .unwrap();
    let json: serde_json::Value = serde_json::from_str(&arrival.raw).unwrap();
    assert!(json["target_category"].as_str().is_some());
    assert_eq!(arrival.depth_m.len(), 4);
}

/// A dining chair is legs, a seat and a back: a ray under the seat, between the legs, passes through to the
/// wall behind; a ray at seat height hits the chair.
#[test]
fn a_ray_through_the_gap_of_a_chair_hits_what_is_behind_it() {
    use nalgebra::{Point3, Vector3};
    use sstg_world::house::{Aabb, House, Object, Side, Structure, StructureKind, parts_of};
    let chair_box = Aabb::new([2.0, -0.22, 0.0], [2.44, 0.22, 0.95]);
    let colour = [150, 90, 40];
    let parts = parts_of("chair", &chair_box, Side::MaxX, colour, &mut sstg_world::rng::Rng::new(0, "chair"));
    assert!(parts.len() >= 6, "a chair has legs, a seat and a back: {} parts", parts.len());
    let house = House {
        scene_id: "t".into(),
        seed: 0,
        floors: vec![[0.0, -5.0, 10.0, 5.0]],
        rooms: vec![],
        structure: vec![Structure { kind: StructureKind::Wall, aabb: Aabb::new([4.0, -5.0, 0.0], [4.1, 5.0, 2.6]) }],
        objects: vec![Object { id: 1, category: "chair".into(), room: 0, aabb: chair_box, colour, parts }],
        stairs: vec![],
    };
    let scene = sstg_world::scene::Scene::new(&house);
    let east = Vector3::x();
    let under_seat = scene.cast(&Point3::new(0.0, 0.0, 0.2), &east, 20.0).unwrap();
    assert_eq!(under_seat.object_id, 0, "between the legs the ray reaches the wall");
    assert!((under_seat.distance_m - 4.0).abs() < 1e-4);
    let seat = scene.cast(&Point3::new(0.0, 0.0, 0.445), &east, 20.0).unwrap();
    assert_eq!(seat.object_id, 1);
    let back = scene.cast(&Point3::new(0.0, 0.0, 0.8), &east, 20.0).unwrap();
    assert_eq!(back.object_id, 1, "above the seat the back (on the +x side) is hit");
    assert!(back.distance_m > 2.3, "the back stands at the far side: {}", back.distance_m);
}

/// Every object of a generated house that should be of parts is, and the parts stay inside its box (its
/// footprint on the navmesh).
#[test]
fn furniture_is_made_of_parts_inside_its_footprint() {
    let house = sstg_world::house::generate("s", 3, &sstg_world::house::HouseParams::default());
    let mut built = BTreeMap::new();
    for o in &house.objects {
        if !o.parts.is_empty() {
            *built.entry(o.category.as_str()).or_insert(0) += 1;
        }
        for p in &o.parts {
            for i in 0..3 {
                assert!(p.aabb.min[i] >= o.aabb.min[i] - 1e-9 && p.aabb.max[i] <= o.aabb.max[i] + 1e-9, "{o:?}");
                assert!(p.aabb.max[i] > p.aabb.min[i]);
            }
        }
    }
    for c in ["chair", "sofa", "bed", "tv_monitor", "table"] {
        assert!(built.contains_key(c), "no {c} of parts in {built:?}");
    }
    // Some screens are black and glossy (no depth), others return depth.
    let houses: Vec<_> =
        (0..6).map(|s| sstg_world::house::generate("s", s, &sstg_world::house::HouseParams::default())).collect();
    let screens: Vec<_> = houses.iter().flat_map(|h| h.objects.iter().filter(|o| o.category == "tv_monitor")).collect();
    let black =
        screens.iter().filter(|o| o.parts.iter().any(|p| p.material == sstg_world::house::Material::Dark)).count();
    assert!(black > 0 && black < screens.len(), "{black} of {} screens are black", screens.len());
}

/// Every house of the `full` split: the corner graph (which answers every geodesic on these flat floor plans)
/// equals the path engine, polyanya, within 1e-6 relative on random pairs, across floors and stairs too. And every
/// house is within the paper's scale, so the topology's derived pool and node cap are the paper's 12,000 and 2,500.
#[test]
fn corner_graph_equals_the_path_engine_in_every_full_house() {
    let dir = tempfile::tempdir().unwrap();
    let w = generate_world(Preset::Full, None, 0, &dir.path().join("w")).unwrap();
    let mut pairs = 0;
    for scene in &w.manifest.scenes {
        let mesh = w
            .house(scene)
            .unwrap()
            .floor_plan()
            .build(&sstg_nav::build::floorplan::FloorPlanParams::default())
            .unwrap();
        assert!(mesh.corner_graph().is_some(), "{scene}");
        let (auto, area) = (sstg_nav::topology::TopologyParams::default(), mesh.area_m2());
        assert_eq!((auto.pool_for(area), auto.cap_for(area)), (12_000, 2_500), "{scene}: {area} m²");
        for pair in mesh.sample(300, 3, false).chunks(2) {
            let (a, b) = (&pair[0], &pair[1]);
            let (ours, theirs) = (mesh.geodesic_between(a, b), mesh.search_geodesic_between(a, b));
            let same = match (ours, theirs) {
                (Some(x), Some(y)) => (x - y).abs() <= 1e-6 * y.max(1.0),
                (x, y) => x == y,
            };
            assert!(same, "{scene}: {:?} -> {:?}: corner graph {ours:?}, polyanya {theirs:?}", a.point, b.point);
            pairs += 1;
        }
    }
    assert_eq!(pairs, 150 * w.manifest.scenes.len());
}
