//! Things on walls: a mirror returns the depth of the mirror image, glass returns none, and the generated houses
//! carry windows, mirrors, pictures and wall-mounted TVs that the simulated models take for objects.
#![allow(clippy::unwrap_used)]

use sstg_core::camera::CameraModel;
use sstg_core::frames::{map_from_camera, pose_from_xyz_yaw};
use sstg_world::depth::DepthModel;
use sstg_world::detector::{Profile, instances, traits};
use sstg_world::house::{Aabb, House, HouseParams, Structure, StructureKind, feature_id, generate};
use sstg_world::render::{render, render_raycast};
use sstg_world::rng::Rng;
use sstg_world::scene::Scene;

/// A corridor along x: a wall 2 m ahead of the camera carrying `kind` (its face 1.88 m ahead), and a wall 1 m
/// behind it.
fn corridor(kind: StructureKind) -> House {
    let wall =
        |x0: f64, x1: f64| Structure { kind: StructureKind::Wall, aabb: Aabb::new([x0, -5.0, 0.0], [x1, 5.0, 2.6]) };
    House {
        scene_id: "mirror".into(),
        seed: 0,
        floors: vec![[-1.1, -5.0, 2.1, 5.0]],
        rooms: vec![],
        structure: vec![
            wall(2.0, 2.1),
            wall(-1.1, -1.0),
            Structure { kind, aabb: Aabb::new([1.88, -0.5, 0.75], [2.0, 0.5, 1.75]) },
        ],
        objects: vec![],
        stairs: vec![],
    }
}

fn centre_of(kind: StructureKind, depth: DepthModel) -> (f32, i32) {
    let house = corridor(kind);
    let scene = Scene::new(&house);
    let camera = CameraModel::from_hfov(64, 64, 60.0).unwrap();
    let pose = map_from_camera(&pose_from_xyz_yaw(0.0, 0.0, 0.0, 0.0), 1.25);
    let mut view = render(&scene, &camera, &pose);
    let reference = render_raycast(&scene, &camera, &pose);
    for (a, b) in view.depth_m.iter().zip(&reference.depth_m) {
        assert!((a - b).abs() < 1e-3 || (a.is_nan() && b.is_nan()), "rasteriser {a} against ray caster {b}");
    }
    depth.apply(&mut view, camera.fx, &mut Rng::new(1, "t"));
    let centre = 32 * 64 + 32;
    (view.depth_m[centre], view.semantic[centre])
}

#[test]
fn a_mirror_returns_the_depth_of_the_reflected_scene() {
    // The picture is where it hangs, 1.88 m ahead; the mirror shows the wall behind the camera: 1.88 m to the
    // mirror and 2.88 m back to that wall's face.
    let (picture, id) = centre_of(StructureKind::Picture, DepthModel::Ideal);
    assert!((picture - 1.88).abs() < 1e-3, "{picture}");
    assert_eq!(id, feature_id(2));
    let (mirror, id) = centre_of(StructureKind::Mirror, DepthModel::Ideal);
    assert!((mirror - 4.76).abs() < 1e-3, "{mirror}");
    assert_eq!(id, feature_id(2), "a mirror pixel keeps the mirror's id");
    // Through the D435, the mirror image's depth with the range noise at 4.76 m (σ ≈ 9 cm).
    let (noisy, _) = centre_of(StructureKind::Mirror, DepthModel::D435);
    assert!((noisy - 4.76).abs() < 0.4, "{noisy}");
}

#[test]
fn glass_returns_no_depth_through_the_depth_camera() {
    let (ideal, _) = centre_of(StructureKind::Window, DepthModel::Ideal);
    assert!((ideal - 1.88).abs() < 1e-3, "{ideal}");
    let (d435, _) = centre_of(StructureKind::Window, DepthModel::D435);
    assert!(d435.is_nan(), "{d435}");
}

#[test]
fn houses_have_windows_mirrors_pictures_and_wall_tvs_the_models_take_for_objects() {
    let mut kinds = std::collections::BTreeMap::new();
    let (mut wall_tvs, mut taken_for_tv) = (0, 0);
    for seed in 0..6 {
        let house = generate("00800-sstg0", seed, &HouseParams::default());
        for s in house.structure.iter().filter(|s| s.kind.is_feature()) {
            *kinds.entry(s.kind.name()).or_insert(0) += 1;
            // On a wall, above the floor.
            assert!(s.aabb.min[2] >= 0.29, "{s:?}");
        }
        wall_tvs += house.objects.iter().filter(|o| o.category == "tv_monitor" && o.aabb.min[2] > 0.9).count();
        for (id, o) in instances(&house).iter().filter(|(id, _)| **id < 0) {
            let t = traits(Profile::Gpt54.into(), &house, o);
            assert_eq!(t.label, None, "feature {id} is not a benchmark object");
            taken_for_tv += usize::from(t.other.as_ref().is_some_and(|(l, _)| l == "tv_monitor"));
        }
    }
    for kind in ["window", "mirror", "picture"] {
        assert!(kinds.get(kind).copied().unwrap_or(0) >= 3, "{kinds:?}");
    }
    assert!(wall_tvs >= 1, "no wall-mounted TV in six houses");
    assert!(taken_for_tv >= 1, "gpt54 takes no wall feature for a TV in six houses ({kinds:?})");
}
