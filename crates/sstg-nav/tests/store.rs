//! The kept navmesh (`NavMesh::to_bytes`/`from_bytes`): a mesh read back answers every query with the same bits,
//! damaged bytes are errors and never panics, and the builders' output is fingerprinted against
//! `BUILD_VERSION`, so a change to how meshes are built cannot be served from meshes kept by older code.
//!
//! After a deliberate change to the builders: bump `sstg_nav::mesh::BUILD_VERSION`, then record the new
//! fingerprints with `SSTG_BLESS=1 cargo test -p sstg-nav --test store`.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // the blessed fingerprints are written directly

use nalgebra::Point3;
use sstg_nav::NavMesh;
use sstg_nav::build::floorplan::{FloorPlanParams, example_apartment};
use sstg_nav::build::habitat::{self, encode_navmesh};
use sstg_nav::build::raster::RasterParams;
use sstg_nav::mesh::{BUILD_VERSION, STORE_FORMAT};

const FINGERPRINTS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/store_fingerprints.txt");

fn willow() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/maps/willow/willow.yaml")
}

fn meshes() -> Vec<(&'static str, NavMesh)> {
    let mut out = vec![
        ("apartment", example_apartment(false).build(&FloorPlanParams::default()).unwrap()),
        ("apartment2", example_apartment(true).build(&FloorPlanParams::default()).unwrap()),
    ];
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ramp.navmesh");
    std::fs::write(&path, encode_navmesh(2, &[habitat::example_ramp_tile()])).unwrap();
    out.push(("habitat ramp", habitat::read(&path).unwrap().0));
    out
}

/// Every query kind on `a` and `b`, compared bit for bit.
fn same_answers(what: &str, a: &NavMesh, b: &NavMesh) {
    let pool = a.sample(60, 7, false);
    assert_eq!(pool, b.sample(60, 7, false), "{what}: samples");
    for w in pool.chunks_exact(2) {
        let (p, q) = (&w[0], &w[1]);
        assert_eq!(a.locate(&p.point), b.locate(&p.point), "{what}: locate");
        let far = Point3::new(p.point.x + 0.37, p.point.y - 0.21, p.point.z);
        assert_eq!(a.snap(&far, 0.5), b.snap(&far, 0.5), "{what}: snap");
        let (da, db) = (a.geodesic_between(p, q), b.geodesic_between(p, q));
        assert_eq!(da.map(f64::to_bits), db.map(f64::to_bits), "{what}: geodesic");
        assert_eq!(a.path_between(p, q), b.path_between(p, q), "{what}: path");
        assert_eq!(a.geodesic_within(p, q, 3.0), b.geodesic_within(p, q, 3.0), "{what}: within 3 m");
        let (fa, fb) = (a.distance_field(&[*p]), b.distance_field(&[*p]));
        assert_eq!(fa.to(a, q).map(f64::to_bits), fb.to(b, q).map(f64::to_bits), "{what}: field");
    }
    assert_eq!(a.islands(), b.islands(), "{what}: islands");
    assert_eq!(a.bounds(), b.bounds(), "{what}: bounds");
}

#[test]
fn a_mesh_read_back_answers_with_the_same_bits() {
    for (what, mesh) in meshes() {
        // Kept before its corner graph was built: the one read back builds its own.
        let early = NavMesh::from_bytes(&mesh.to_bytes()).unwrap();
        assert!(!early.corner_graph_built());
        same_answers(what, &mesh, &early);
        // Kept with it: read back, not rebuilt, and the bytes round-trip exactly.
        assert!(mesh.corner_graph_built());
        let bytes = mesh.to_bytes();
        let kept = NavMesh::from_bytes(&bytes).unwrap();
        assert!(kept.corner_graph_built());
        assert_eq!(kept.to_bytes(), bytes, "{what}: bytes");
        same_answers(what, &mesh, &kept);
    }
    let map = willow();
    if map.exists() {
        let (mesh, _) = sstg_nav::build::load(&map, &RasterParams::default()).unwrap();
        let _ = mesh.corner_graph();
        let kept = NavMesh::from_bytes(&mesh.to_bytes()).unwrap();
        same_answers("willow", &mesh, &kept);
    }
}

/// A graph with hub labels (what a mesh above `MAX_CORNER_NODES` corners keeps) reads back with its labels:
/// the same bytes and the same bits; damaged, its bytes are errors, never panics.
#[test]
fn a_mesh_with_hub_labels_reads_back_with_the_same_bits() {
    let mesh = example_apartment(true).build(&FloorPlanParams::default()).unwrap().with_hub_labels();
    assert!(mesh.corner_graph().unwrap().mean_label().is_some());
    let bytes = mesh.to_bytes();
    let kept = NavMesh::from_bytes(&bytes).unwrap();
    assert!(kept.corner_graph_built() && kept.corner_graph().unwrap().mean_label().is_some());
    assert_eq!(kept.to_bytes(), bytes);
    same_answers("labelled apartment", &mesh, &kept);
    let mut rng = 0x2545_f491_4f6c_dd1d_u64;
    for _ in 0..1000 {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let mut b = bytes.clone();
        // The labels are the payload's last part: damage them most.
        let tail = (b.len() - 24) / 4;
        let at = b.len() - 1 - (rng as usize) % tail;
        b[at] = (rng >> 40) as u8;
        recrc(&mut b);
        if let Ok(m) = NavMesh::from_bytes(&b) {
            let pool = m.sample(6, 1, false);
            for w in pool.chunks_exact(2) {
                let _ = (m.geodesic_between(&w[0], &w[1]), m.path_between(&w[0], &w[1]));
            }
        }
    }
}

/// The payload with its header's CRC made to match, so the structural checks are what is tested.
fn recrc(bytes: &mut [u8]) {
    let crc = crc32fast::hash(&bytes[24..]);
    bytes[20..24].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn damaged_bytes_are_errors_not_panics() {
    let (_, mesh) = meshes().swap_remove(1);
    let _ = mesh.corner_graph();
    let bytes = mesh.to_bytes();
    // Truncated anywhere, header included.
    for cut in (0..bytes.len()).step_by(97).chain([0, 7, 23, 24, bytes.len() - 1]) {
        let err = NavMesh::from_bytes(&bytes[..cut]).map(|_| ()).unwrap_err().to_string();
        assert!(err.starts_with("kept navmesh:"), "cut at {cut}: {err}");
    }
    // A flipped bit: the CRC says so.
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 0x10;
    let err = NavMesh::from_bytes(&flipped).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("CRC-32"), "{err}");
    // Another format.
    let mut other = bytes.clone();
    other[8] = 99;
    assert!(NavMesh::from_bytes(&other).map(|_| ()).unwrap_err().to_string().contains("format 99"));
    // Any byte of the payload set to anything, the CRC fixed: an error or a mesh, never a panic; and a huge
    // count is refused before it is allocated.
    let mut rng = 0x9e37_79b9_7f4a_7c15_u64;
    for _ in 0..1000 {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let mut b = bytes.clone();
        let at = 24 + (rng as usize) % (b.len() - 24);
        b[at] = (rng >> 40) as u8;
        if rng.is_multiple_of(3) && at + 8 <= b.len() {
            b[at..at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
        }
        recrc(&mut b);
        let _ = NavMesh::from_bytes(&b);
    }
    let mut leftover = bytes.clone();
    leftover.extend_from_slice(&[0; 5]);
    let len = (leftover.len() - 24) as u64;
    leftover[12..20].copy_from_slice(&len.to_le_bytes());
    recrc(&mut leftover);
    assert!(NavMesh::from_bytes(&leftover).map(|_| ()).unwrap_err().to_string().contains("left over"));
}

/// A mesh's bytes as their CRC-32 and length: enough to notice that a builder changed.
fn fingerprint(mesh: &NavMesh) -> String {
    let b = mesh.to_bytes();
    format!("{:08x}-{}", crc32fast::hash(&b), b.len())
}

#[test]
fn the_builders_output_is_fingerprinted_against_build_version() {
    let mut lines = vec![format!("format {STORE_FORMAT} build {BUILD_VERSION}")];
    for ((what, mesh), (_, again)) in meshes().into_iter().zip(meshes()) {
        let _ = (mesh.corner_graph(), again.corner_graph());
        // The bytes are a function of the input alone (no clock, no addresses): built twice, the same bytes.
        assert_eq!(mesh.to_bytes(), again.to_bytes(), "{what}: built twice, other bytes");
        lines.push(format!("{what}: {}", fingerprint(&mesh)));
    }
    let text = format!("{}\n", lines.join("\n"));
    if std::env::var("SSTG_BLESS").is_ok_and(|v| v == "1") {
        std::fs::write(FINGERPRINTS, &text).unwrap();
        return;
    }
    let blessed = std::fs::read_to_string(FINGERPRINTS).unwrap_or_default();
    if blessed == text {
        return;
    }
    let same_version = blessed.lines().next() == text.lines().next();
    panic!(
        "{}\nblessed:\n{blessed}\nnow:\n{text}",
        if same_version {
            "the navmesh builders now build other meshes from the same inputs: bump \
             sstg_nav::mesh::BUILD_VERSION (kept meshes would otherwise be served for the new code), then \
             SSTG_BLESS=1 cargo test -p sstg-nav --test store"
        } else {
            "BUILD_VERSION or STORE_FORMAT changed: record the fingerprints with SSTG_BLESS=1 cargo test -p sstg-nav \
             --test store"
        }
    );
}
