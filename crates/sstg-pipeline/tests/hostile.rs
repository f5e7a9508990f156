//! Hostile inputs, one per class of the probe that found them (issue 19): each is refused with a message that
//! names what was wrong, without a panic, an abort, a hang or an allocation the input's size does not justify.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

use std::path::Path;

use sstg_nav::build::{habitat, occupancy, raster::RasterParams};
use sstg_pipeline::fuzz;
use sstg_ros::msg::{Message, StringMsg};

fn mcap_seed() -> Vec<u8> {
    (fuzz::target("mcap").unwrap().seeds)().remove(0)
}

/// The offset of the first record with `opcode` after the magic.
fn record(bytes: &[u8], opcode: u8) -> usize {
    let mut at = 8;
    while bytes[at] != opcode {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap());
        at += 9 + len as usize;
    }
    at
}

#[test]
fn an_mcap_record_length_of_two_to_the_64_is_a_problem_not_a_panic() {
    let mut bytes = mcap_seed();
    let at = record(&bytes, 0x01); // the header record
    bytes[at + 1..at + 9].copy_from_slice(&u64::MAX.to_le_bytes());
    let rec = sstg_ros::read::read_mcap_bytes(Path::new("x.mcap"), &bytes);
    assert!(rec.messages.is_empty());
    let p = rec.problems[0].to_string();
    assert!(p.contains("x.mcap") && p.contains("claims") && p.contains("damaged length"), "{p}");
}

#[test]
fn a_chunk_claiming_a_tebibyte_is_refused_before_it_is_allocated() {
    let mut bytes = mcap_seed();
    let at = record(&bytes, 0x06); // the first chunk: start, end, uncompressed size, ...
    bytes[at + 9 + 16..at + 9 + 24].copy_from_slice(&(1u64 << 40).to_le_bytes());
    let rec = sstg_ros::read::read_mcap_bytes(Path::new("x.mcap"), &bytes);
    let p = rec.problems.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ");
    assert!(p.contains("chunk") && p.contains("1099511627776"), "{p}");
}

#[test]
fn a_cdr_string_longer_than_its_payload_is_an_error() {
    let mut b = StringMsg { data: "hi".into() }.encode();
    b[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = StringMsg::decode(&b).unwrap_err().to_string();
    assert!(e.contains("std_msgs/msg/String") && e.contains("needs 4294967295 more bytes"), "{e}");
}

#[test]
fn a_pgm_whose_size_overflows_is_refused() {
    let e =
        occupancy::parse_image(Path::new("m.pgm"), b"P5\n4294967296 4294967296\n255\n\0\0").unwrap_err().to_string();
    assert!(e.contains("m.pgm") && e.contains("4294967296x4294967296"), "{e}");
    let e = occupancy::parse_image(Path::new("m.pgm"), b"P2 100000 100000 255 0 0 0").unwrap_err().to_string();
    assert!(e.contains("claims 100000x100000 pixels"), "{e}");
}

fn room(resolution_m: f64, origin: [f64; 3]) -> occupancy::OccupancyGrid {
    let data = (0..64).map(|i| if i % 8 == 0 || i % 8 == 7 || i / 8 == 0 || i / 8 == 7 { 100 } else { 0 }).collect();
    occupancy::OccupancyGrid { width: 8, height: 8, resolution_m, origin, data }
}

#[test]
fn a_map_resolution_of_1e300_or_1e_300_is_refused_not_a_panic_or_a_hang() {
    for res in [1e300, 1e-300] {
        let e = room(res, [0.0; 3]).build(0.196, &RasterParams::default(), "m.yaml").unwrap_err().to_string();
        assert!(e.contains("m.yaml") && e.contains("resolution"), "{e}");
    }
    // Finite but far away: the path engine's single precision could not hold it.
    let e = room(0.5, [1e9, 0.0, 0.0]).build(0.196, &RasterParams::default(), "m.yaml").unwrap_err().to_string();
    assert!(e.contains("m.yaml") && e.contains("100 km"), "{e}");
    let text = "image: m.pgm\nresolution: 0.05\norigin: [.inf, 0, 0]\n";
    let e = occupancy::parse_yaml(Path::new("m.yaml"), text).unwrap_err().to_string();
    assert!(e.contains("m.yaml") && e.contains("origin") && e.contains("finite"), "{e}");
}

#[test]
fn a_habitat_vertex_at_infinity_is_refused_before_the_mesh_is_built() {
    let verts = [[0.0, 0.0, 0.0], [f32::INFINITY, 0.0, 0.0], [4.0, 0.0, 2.0]];
    let bytes = habitat::encode_navmesh(2, &[habitat::encode_tile(&verts, &[vec![0, 1, 2]])]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("inf.navmesh");
    std::fs::write(&path, bytes).unwrap();
    let e = habitat::read(&path).unwrap_err().to_string();
    assert!(e.contains("inf.navmesh") && e.contains("vertex 1") && e.contains("not finite"), "{e}");
}
