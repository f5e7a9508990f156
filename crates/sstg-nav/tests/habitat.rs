//! Habitat `.navmesh` files: written here byte by byte following NAVIGATION.md §2, then read back.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

use nalgebra::Point3;
use sstg_nav::build::habitat::{self, encode_navmesh as navmesh, encode_tile as tile};

/// From Habitat (1, 0, 1) on the floor to (8, 3, 1) on the landing: 3 + √(3² + 3²) + 1 = 8.2426 m in 3-D,
/// converted to the map frame as (−z, −x, y).
#[test]
fn reads_versions_1_and_2_and_measures_the_climb() {
    for version in [1, 2] {
        let bytes = navmesh(version, &[habitat::example_ramp_tile()]);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("scene.navmesh");
        std::fs::write(&path, &bytes).unwrap();
        let (mesh, report) = habitat::read(&path).unwrap();
        assert_eq!((report.version, report.tiles, report.polygons), (version, 1, 3));
        assert_eq!(report.agent_radius_m, (version == 2).then_some(0.1));
        let a = Point3::new(-1.0, -1.0, 0.0);
        let b = Point3::new(-1.0, -8.0, 3.0);
        let d = mesh.geodesic(&a, &b).unwrap().unwrap();
        assert!((d - (4.0 + 18f64.sqrt())).abs() < 1e-3, "v{version}: {d}");
        assert!((mesh.area_m2() - 18.0).abs() < 1e-4);
        // A surface with heights is answered by the path engine (3-D lengths over the surface), not the
        // corner graph, and a one-to-many field falls back to it.
        assert!(mesh.corner_graph().is_none());
        let field = mesh.distance_field(&[mesh.locate(&a).unwrap()]);
        assert_eq!(field.to(&mesh, &mesh.locate(&b).unwrap()), Some(d));
        // The ramp's middle is at half height.
        let mid = mesh.locate(&Point3::new(-1.0, -5.5, 1.5)).unwrap();
        assert!((mid.point.z - 1.5).abs() < 1e-4);
    }
}

#[test]
fn bad_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.navmesh");
    let mut bytes = navmesh(2, &[habitat::example_ramp_tile()]);
    bytes[0] = b'X';
    std::fs::write(&path, &bytes).unwrap();
    let msg = habitat::read(&path).unwrap_err().to_string();
    assert!(msg.contains("bad.navmesh") && msg.contains("bad magic"), "{msg}");

    // A tile whose dataSize does not match its sections.
    let mut t = habitat::example_ramp_tile();
    t.extend_from_slice(&[0; 8]);
    std::fs::write(&path, navmesh(2, &[t])).unwrap();
    let msg = habitat::read(&path).unwrap_err().to_string();
    assert!(msg.contains("sections add up to") && msg.contains("dataSize"), "{msg}");

    // Truncated in the middle of a tile.
    let bytes = navmesh(1, &[habitat::example_ramp_tile()]);
    std::fs::write(&path, &bytes[..bytes.len() - 40]).unwrap();
    let msg = habitat::read(&path).unwrap_err().to_string();
    assert!(msg.contains("runs past the end"), "{msg}");

    // A version this reader does not know.
    let mut bytes = navmesh(2, &[habitat::example_ramp_tile()]);
    bytes[4] = 9;
    std::fs::write(&path, &bytes).unwrap();
    assert!(habitat::read(&path).unwrap_err().to_string().contains("MSET version 9"));
}

/// A floor above another in plan view (Habitat y 0 and 3, joined by a ramp at x 4–7): points are told apart
/// by height, and going upstairs walks the ramp: 3 + √18 + 6 = 13.2426 m.
#[test]
fn overlapping_floors_are_told_apart_by_height() {
    let verts = [
        [0.0, 0.0, 0.0],
        [4.0, 0.0, 0.0],
        [4.0, 0.0, 2.0],
        [0.0, 0.0, 2.0],
        [7.0, 3.0, 0.0],
        [7.0, 3.0, 2.0],
        [0.0, 3.0, 2.0],
        [0.0, 3.0, 0.0],
    ];
    let t = tile(&verts, &[vec![0, 3, 2, 1], vec![1, 2, 5, 4], vec![4, 5, 6, 7]]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two_floors.navmesh");
    std::fs::write(&path, navmesh(2, &[t])).unwrap();
    let (mesh, _) = habitat::read(&path).unwrap();
    let down = mesh.locate(&Point3::new(-1.0, -1.0, 0.2)).unwrap();
    let up = mesh.locate(&Point3::new(-1.0, -1.0, 2.9)).unwrap();
    assert!((down.point.z - 0.0).abs() < 1e-6 && (up.point.z - 3.0).abs() < 1e-6);
    let d = mesh.geodesic_between(&down, &up).unwrap();
    assert!((d - (9.0 + 18f64.sqrt())).abs() < 1e-3, "{d}");
}
