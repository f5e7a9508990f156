//! Navmeshes kept between processes (`NavSpace::with_store`): a second process reads what the first built (the
//! corner graph too), answers the same, keys the mesh by what it is built from (a changed map image is a new
//! mesh), and rebuilds, says so and rewrites a kept file that is damaged.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

use std::path::Path;

use sstg_stages::navspace::{NavSource, NavSpace, Persisted};

/// A 4 × 3 m room at 0.05 m cells with a pillar in it, as a map_server YAML and PGM.
fn write_map(dir: &Path, pillar_x: usize) -> std::path::PathBuf {
    let (w, h) = (80usize, 60usize);
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    for row in 0..h {
        for x in 0..w {
            let wall = row < 2 || row >= h - 2 || x < 2 || x >= w - 2;
            let pillar = (pillar_x..pillar_x + 8).contains(&x) && (20..40).contains(&row);
            pgm.push(if wall || pillar { 0 } else { 254 });
        }
    }
    std::fs::write(dir.join("room.pgm"), pgm).unwrap();
    let yaml = dir.join("room.yaml");
    std::fs::write(
        &yaml,
        "image: room.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
    )
    .unwrap();
    yaml
}

/// The kept meshes: `<hh>/<key>.navmesh` files in the store's shards.
fn kept_files(store: &Path) -> Vec<std::path::PathBuf> {
    let list = |d: &Path| {
        std::fs::read_dir(d)
            .map_or_else(|_| Vec::new(), |d| d.filter_map(|e| e.ok().map(|e| e.path())).collect::<Vec<_>>())
    };
    let mut files: Vec<_> = list(store)
        .into_iter()
        .filter(|shard| shard.is_dir())
        .flat_map(|shard| list(&shard))
        .filter(|p| p.extension().is_some_and(|x| x == "navmesh"))
        .collect();
    files.sort();
    files
}

fn geodesic(space: &NavSpace) -> u64 {
    let mesh = space.mesh("room").unwrap();
    let pool = mesh.sample(2, 3, true);
    mesh.geodesic_between(&pool[0], &pool[1]).unwrap().to_bits()
}

#[test]
fn a_second_process_reads_the_mesh_the_first_built() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = write_map(dir.path(), 30);
    let store = dir.path().join("navmesh");

    // Built, kept only once its corner graph is built too (a geodesic builds it).
    let first = NavSpace::new(NavSource::Map(yaml.clone())).with_store(&store);
    let _ = first.mesh("room").unwrap();
    let built = first.persist().unwrap();
    assert_eq!(built.written, 1);
    let d = geodesic(&first);
    let completed = first.persist().unwrap();
    assert_eq!(completed.written, 1, "rewritten with its corner graph");
    assert_eq!(first.persist().unwrap(), Persisted::default(), "nothing new to keep");
    let files = kept_files(&store);
    assert_eq!(files.len(), 1);

    // Read back whole: same answer, corner graph included, nothing to write.
    let second = NavSpace::new(NavSource::Map(yaml.clone())).with_store(&store);
    assert!(second.mesh("room").unwrap().corner_graph_built());
    assert_eq!(geodesic(&second), d);
    assert_eq!(second.persist().unwrap(), Persisted::default());

    // Without a store nothing is read or written, and the answer is the same.
    let plain = NavSpace::new(NavSource::Map(yaml.clone()));
    assert!(!plain.mesh("room").unwrap().corner_graph_built());
    assert_eq!(geodesic(&plain), d);
    assert_eq!(plain.persist().unwrap(), Persisted::default());

    // The image changed, the YAML did not: another mesh, kept under another key.
    write_map(dir.path(), 50);
    let moved = NavSpace::new(NavSource::Map(yaml.clone())).with_store(&store);
    assert!(!moved.mesh("room").unwrap().corner_graph_built(), "built, not read");
    let _ = geodesic(&moved);
    assert_eq!(moved.persist().unwrap().written, 1);
    assert_eq!(kept_files(&store).len(), 2);

    // A damaged kept file: rebuilt, and written again whole.
    let latest = kept_files(&store).into_iter().find(|f| *f != files[0]).unwrap();
    let mut bytes = std::fs::read(&latest).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&latest, &bytes).unwrap();
    let again = NavSpace::new(NavSource::Map(yaml)).with_store(&store);
    assert!(!again.mesh("room").unwrap().corner_graph_built(), "the damaged file is not used");
    let _ = geodesic(&again);
    assert_eq!(again.persist().unwrap().written, 1);
    assert!(sstg_nav::NavMesh::from_bytes(&std::fs::read(&latest).unwrap()).is_ok());
}

/// The builtin example plans are built from no file, so nothing could tell them apart in a key: they are not kept.
#[test]
fn builtin_plans_are_not_kept() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("navmesh");
    for name in ["builtin:apartment", "builtin:apartment2"] {
        let space = NavSpace::new(NavSource::Map(name.into())).with_store(&store);
        let mesh = space.mesh("scene").unwrap();
        assert!(mesh.area_m2() > 0.0);
        assert_eq!(space.persist().unwrap(), Persisted::default(), "{name}");
    }
    assert!(kept_files(&store).is_empty());
}
