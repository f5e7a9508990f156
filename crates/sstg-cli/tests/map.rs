//! `sstg map` as a user runs it, on the real Willow Garage SLAM map and the built-in apartment.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

use std::path::PathBuf;
use std::process::{Command, Output};

fn sstg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sstg")).args(args).output().unwrap()
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn willow() -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/maps/willow/willow.yaml").display().to_string()
}

#[test]
fn info_reports_floors_area_islands_and_build_time() {
    let o = sstg(&["map", "info", &willow()]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    for needle in ["floors: 1", "navigable area:", "islands:", "build time:", "map_server"] {
        assert!(out.contains(needle), "{needle:?} missing:\n{out}");
    }
    let o = sstg(&["map", "info", "builtin:apartment2"]);
    let (out, _) = text(&o);
    assert!(out.contains("floors: 2") && out.contains("connectors: 1") && out.contains("islands: 1"), "{out}");
}

#[test]
fn geodesic_pairs_csv_in_and_out() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("pairs.csv");
    // Same point, a straight hallway segment, and a pair from the hallway into a room through its door.
    std::fs::write(&pairs, "ax,ay,az,bx,by,bz\n2,6,0,2,6,0\n2,6,0,10,6,0\n8,6,0,8,2,0\n").unwrap();
    let out = dir.path().join("out.csv");
    let o = sstg(&[
        "map",
        "geodesic",
        "builtin:apartment",
        "--pairs",
        pairs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let csv = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(csv.lines().next().unwrap(), "ax,ay,az,bx,by,bz,geodesic_m");
    let d: Vec<f64> = rows.iter().map(|r| r[6].parse().unwrap()).collect();
    assert!(d[0].abs() < 1e-9);
    assert!((d[1] - 8.0).abs() < 1e-3, "{}", d[1]);
    // Through the door at x in [6.5, 7.4]: longer than the 4 m straight line.
    assert!(d[2] > 4.0 + 0.01, "{}", d[2]);
}

#[test]
fn a_point_off_the_map_names_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("pairs.csv");
    std::fs::write(&pairs, "ax,ay,az,bx,by,bz\n2,6,0,3,6,0\n2,6,0,40,40,0\n").unwrap();
    let o = sstg(&["map", "geodesic", "builtin:apartment", "--pairs", pairs.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(err.contains("line 3") && err.contains("not on the navmesh") && err.contains("--snap"), "{err}");
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "ax,ay,bx\n1,2,3\n").unwrap();
    let (_, err) = text(&sstg(&["map", "geodesic", "builtin:apartment", "--pairs", bad.to_str().unwrap()]));
    assert!(err.contains("no column \"az\""), "{err}");
}

#[test]
fn sample_is_seeded() {
    let a = sstg(&["map", "sample", "builtin:apartment", "-n", "5", "--seed", "3"]);
    let b = sstg(&["map", "sample", "builtin:apartment", "-n", "5", "--seed", "3"]);
    let c = sstg(&["map", "sample", "builtin:apartment", "-n", "5", "--seed", "4"]);
    assert_eq!(a.stdout, b.stdout);
    assert_ne!(a.stdout, c.stdout);
    assert_eq!(text(&a).0.lines().count(), 6);
}

#[test]
fn topology_writes_tables_that_sql_reads() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("topo");
    let o = sstg(&["map", "topology", "builtin:apartment", "--out", out.to_str().unwrap(), "--scene", "apartment"]);
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(stdout.contains("nodes") && stdout.contains("cover radius"), "{stdout}");
    let sql = |query: &str| sstg(&["sql", "--run", out.to_str().unwrap(), "--format", "csv", query]);
    let o = sql("SELECT count(*) AS n, max(geodesic_m) <= 3.84 AS ok FROM edges");
    let (csv, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(csv.ends_with(",true\n"), "{csv}");
    let o = sql("SELECT min(node_id), count(*) BETWEEN 150 AND 260 FROM nodes");
    assert!(text(&o).0.contains("0,true"), "{}", text(&o).0);
    assert!(stdout.contains("pool 12000") && stdout.contains("of at most 2500"), "the paper's sizes here: {stdout}");
    assert!(!err.contains("warning"), "{err}");
}

/// A node cap too small for the space, or a pool too sparse, is said on stderr, with the figures and the parameter
/// to change; a size that is not a number is a clear error.
#[test]
fn topology_warns_when_the_cover_cannot_reach_r() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("topo");
    let o = sstg(&["map", "topology", "builtin:apartment", "--out", out.to_str().unwrap(), "--max-nodes", "40"]);
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(stdout.contains("40 nodes of at most 40"), "{stdout}");
    assert!(err.contains("warning: ") && err.contains("node cap of 40 bound") && err.contains("max_nodes"), "{err}");
    let o = sstg(&["map", "topology", "builtin:apartment", "--out", out.to_str().unwrap(), "--pool-size", "50"]);
    let err = text(&o).1;
    assert!(o.status.success() && err.contains("the pool is sparse: 50 points") && err.contains("pool_size"), "{err}");
    let o = sstg(&["map", "topology", "builtin:apartment", "--out", out.to_str().unwrap(), "--pool-size", "lots"]);
    let err = text(&o).1;
    assert!(!o.status.success() && err.contains("expected a whole number or \"auto\""), "{err}");
}

/// A generated office floor is a map_server map every `sstg map` command reads; bad sizes are clear errors.
#[test]
fn a_generated_office_floor_is_a_map_the_map_commands_read() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("office");
    let args = [
        "map",
        "generate",
        "--out",
        out.to_str().unwrap(),
        "--width",
        "50",
        "--depth",
        "36",
        "--seed",
        "2",
        "--ragged",
        "0",
    ];
    let o = sstg(&args);
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(stdout.contains("rooms with a door") && stdout.contains("office.yaml"), "{stdout}");
    let first = std::fs::read(out.join("office.pgm")).unwrap();
    assert!(sstg(&args).status.success());
    assert_eq!(std::fs::read(out.join("office.pgm")).unwrap(), first, "the same seed, the same map");
    let yaml = out.join("office.yaml");
    let o = sstg(&["map", "info", yaml.to_str().unwrap()]);
    let (stdout, err) = text(&o);
    assert!(o.status.success() && stdout.contains("islands:"), "{stdout}{err}");
    let o = sstg(&["map", "topology", yaml.to_str().unwrap(), "--out", dir.path().join("t").to_str().unwrap()]);
    assert!(o.status.success() && !text(&o).1.contains("warning"), "{}", text(&o).1);
    let o = sstg(&["map", "generate", "--out", out.to_str().unwrap(), "--width", "5"]);
    assert!(!o.status.success() && text(&o).1.contains("expected 15–2000 m"), "{}", text(&o).1);
}

/// The scale benchmark prints a row per footprint, with every column filled; a malformed size is refused.
#[test]
fn the_scale_benchmark_prints_a_row_per_size() {
    let o = sstg(&["bench", "scale", "--sizes", "20x15", "--pairs", "20"]);
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let row = stdout.lines().find(|l| l.starts_with("| 20 × 15 m |")).unwrap_or_else(|| panic!("{stdout}"));
    assert_eq!(row.matches('|').count(), 11, "{row}");
    assert!(row.contains("12000, ") && row.contains(" µs ("), "{row}");
    let o = sstg(&["bench", "scale", "--sizes", "big"]);
    assert!(!o.status.success() && text(&o).1.contains("expected WIDTHxDEPTH"), "{}", text(&o).1);
}

#[test]
fn render_writes_a_png() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("apartment.png");
    let o = sstg(&["map", "render", "builtin:apartment2", "-o", png.to_str().unwrap(), "--topology"]);
    assert!(o.status.success(), "{}", text(&o).1);
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}

#[test]
fn bad_maps_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = dir.path().join("m.yaml");
    std::fs::write(&yaml, "image: m.pgm\norigin: [0, 0, 0]\n").unwrap();
    let (_, err) = text(&sstg(&["map", "info", yaml.to_str().unwrap()]));
    assert!(err.contains("m.yaml") && err.contains("resolution"), "{err}");
    let (_, err) = text(&sstg(&["map", "info", "map.txt"]));
    assert!(err.contains("map.txt") && err.contains(".navmesh"), "{err}");
    let (_, err) = text(&sstg(&["map", "info", "builtin:castle"]));
    assert!(err.contains("builtin:apartment"), "{err}");
}
