//! `sstg world` as a user runs it.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

use std::process::{Command, Output};

fn sstg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sstg")).args(args).output().unwrap()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn generate_render_and_survey_one_scene() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("w");
    let o = sstg(&[
        "world",
        "generate",
        "--preset",
        "minival",
        "--scenes",
        "1",
        "--seed",
        "7",
        "--out",
        world.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(world.join("world.json")).unwrap()).unwrap();
    let scene = manifest["scenes"][0].as_str().unwrap().to_owned();
    let png = dir.path().join("top.png");
    let o =
        sstg(&["world", "render", "--world", world.to_str().unwrap(), "--scene", &scene, "-o", png.to_str().unwrap()]);
    assert!(o.status.success(), "{}", err(&o));
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let cap = dir.path().join("cap");
    let o = sstg(&[
        "world",
        "survey",
        "--world",
        world.to_str().unwrap(),
        "--out",
        cap.to_str().unwrap(),
        "--scale",
        "0.05",
        "--depth",
        "32FC1",
    ]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(cap.join(&scene).join("metadata.yaml").exists());
    let meta = std::fs::read_to_string(cap.join(&scene).join("metadata.yaml")).unwrap();
    assert!(meta.contains("/camera/aligned_depth_to_color/image_raw"));
    // A colour-topic typo makes no views: ingest says so, names the image topics the recording has, and exits 2.
    let run = dir.path().join("run");
    let o = sstg(&[
        "stage",
        "ingest",
        "--capture",
        cap.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--set",
        "topics.rgb=/camera/typo",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", err(&o));
    assert!(
        err(&o).contains("no colour images on /camera/typo")
            && err(&o).contains("image topics are /camera/color/image_raw"),
        "{}",
        err(&o)
    );
}

#[test]
fn bad_requests_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let o = sstg(&["world", "generate", "--preset", "huge", "--out", dir.path().join("w").to_str().unwrap()]);
    assert!(!o.status.success() && err(&o).contains("minival"), "{}", err(&o));
    let mine = dir.path().join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("keep.txt"), "x").unwrap();
    let o = sstg(&["world", "generate", "--out", mine.to_str().unwrap()]);
    assert!(!o.status.success() && err(&o).contains("not an sstg world"), "{}", err(&o));
    assert!(mine.join("keep.txt").exists());
    let w = dir.path().join("w2");
    assert!(sstg(&["world", "generate", "--scenes", "1", "--out", w.to_str().unwrap()]).status.success());
    let o = sstg(&[
        "world",
        "render",
        "--world",
        w.to_str().unwrap(),
        "--scene",
        "nope",
        "-o",
        dir.path().join("x.png").to_str().unwrap(),
    ]);
    assert!(!o.status.success() && err(&o).contains("no scene \"nope\""), "{}", err(&o));
    let o = sstg(&[
        "world",
        "survey",
        "--world",
        w.to_str().unwrap(),
        "--out",
        dir.path().join("c").to_str().unwrap(),
        "--fov",
        "75",
    ]);
    assert!(!o.status.success() && err(&o).contains("--fov"), "{}", err(&o));
    let o =
        sstg(&["world", "survey", "--world", mine.to_str().unwrap(), "--out", dir.path().join("c").to_str().unwrap()]);
    assert!(!o.status.success() && err(&o).contains("no world.json"), "{}", err(&o));
    // A survey that would be empty or mis-stamped is refused, not run: rooms the scene lacks, an epoch past what a
    // ROS 2 stamp holds.
    let c = dir.path().join("c2");
    let survey = |extra: &[&str]| {
        let mut args = vec!["world", "survey", "--world", w.to_str().unwrap(), "--out", c.to_str().unwrap()];
        args.extend_from_slice(extra);
        sstg(&args)
    };
    let o = survey(&["--nodes", "rooms:63"]);
    assert!(!o.status.success() && err(&o).contains("has no room 63 (its rooms are 0,"), "{}", err(&o));
    let o = survey(&["--epoch", "148"]);
    assert!(!o.status.success() && err(&o).contains("epochs run from 1 to 147"), "{}", err(&o));
    assert!(!c.exists(), "a refused survey wrote {}", c.display());
    // Bounds on what a typo could ask for, and a changed world kept out of its source.
    let o = sstg(&["world", "generate", "--scenes", "1000000", "--out", dir.path().join("big").to_str().unwrap()]);
    assert!(!o.status.success() && err(&o).contains("at most 1000 scenes"), "{}", err(&o));
    let inner = w.join("changed");
    let o = sstg(&["world", "rearrange", "--world", w.to_str().unwrap(), "--out", inner.to_str().unwrap()]);
    assert!(!o.status.success() && err(&o).contains("inside the source world"), "{}", err(&o));
    assert!(!inner.exists());
}

/// A changed world and a partial re-survey of it: the same scenes and survey places, some objects moved,
/// removed and added (named in the evaluator's content/changes/), fresh episodes; `--nodes 0.25 --epoch 2`
/// visits a quarter of the first survey's places (those still navigable), stamped 30 days later.
#[test]
fn a_rearranged_world_is_resurveyed_in_part_later() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let ok = |args: &[&str]| {
        let o = sstg(args);
        assert!(o.status.success(), "sstg {}: {}", args.join(" "), err(&o));
        format!("{}{}", String::from_utf8_lossy(&o.stdout), err(&o))
    };
    ok(&["world", "generate", "--preset", "minival", "--scenes", "1", "--seed", "2", "--out", &p("w")]);
    let out = ok(&["world", "rearrange", "--world", &p("w"), "--seed", "5", "--out", &p("w2")]);
    assert!(out.contains("objects moved") && out.contains("1 scenes"), "{out}");
    let scene = "00800-sstg2";
    let changes: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("w2/content/changes").join(format!("{scene}.json"))).unwrap(),
    )
    .unwrap();
    assert!(!changes["moved"].as_array().unwrap().is_empty(), "{changes}");
    assert!(dir.path().join("w2/content").join(format!("{scene}.json.gz")).is_file());
    // The same seed gives the same changed world.
    ok(&["world", "rearrange", "--world", &p("w"), "--seed", "5", "--out", &p("w2b")]);
    for f in [
        format!("scenes/{scene}.json"),
        format!("content/changes/{scene}.json"),
        format!("scenes/{scene}.positions.json"),
    ] {
        assert_eq!(
            std::fs::read(dir.path().join("w2").join(&f)).unwrap(),
            std::fs::read(dir.path().join("w2b").join(&f)).unwrap(),
            "{f}"
        );
    }
    ok(&["world", "survey", "--world", &p("w"), "--out", &p("c1"), "--scale", "0.1"]);
    ok(&[
        "world",
        "survey",
        "--world",
        &p("w2"),
        "--out",
        &p("c2"),
        "--scale",
        "0.1",
        "--nodes",
        "0.25",
        "--epoch",
        "2",
    ]);
    for (c, w, r) in [("c1", "w", "r1"), ("c2", "w2", "r2")] {
        ok(&["stage", "ingest", "--world", &p(w), "--capture", &p(c), "--out", &p(r)]);
    }
    let read = |r: &str, t: &str| {
        let o = sstg(&["sql", "--run", &p(r), "--format", "csv", t]);
        String::from_utf8_lossy(&o.stdout).lines().skip(1).map(str::to_owned).collect::<Vec<_>>()
    };
    let first = read("r1", "SELECT x_m, y_m FROM nodes ORDER BY x_m, y_m");
    let second = read("r2", "SELECT x_m, y_m FROM nodes ORDER BY x_m, y_m");
    assert!(!second.is_empty() && second.len() * 3 < first.len(), "{} of {}", second.len(), first.len());
    assert!(second.iter().all(|n| first.contains(n)), "every re-survey node is a first-survey place");
    let last = read("r1", "SELECT max(stamp_ns) FROM views")[0].parse::<i64>().unwrap();
    let later = read("r2", "SELECT min(stamp_ns) FROM views")[0].parse::<i64>().unwrap();
    assert!(later - last > 29 * 86_400 * 1_000_000_000, "{last} {later}");
    // Rooms, and what is refused.
    ok(&[
        "world",
        "survey",
        "--world",
        &p("w2"),
        "--out",
        &p("c3"),
        "--scale",
        "0.1",
        "--nodes",
        "rooms:0,1",
        "--epoch",
        "3",
    ]);
    for (args, says) in [
        (vec!["world", "survey", "--world", &p("w2"), "--out", &p("c4"), "--nodes", "1.5"], "--nodes 1.5"),
        (vec!["world", "survey", "--world", &p("w2"), "--out", &p("c4"), "--nodes", "rooms:x"], "room id"),
        (vec!["world", "survey", "--world", &p("w2"), "--out", &p("c4"), "--epoch", "0"], "--epoch 0"),
        (vec!["world", "rearrange", "--world", &p("w"), "--out", &p("w2")], "exists"),
        (
            vec!["world", "rearrange", "--world", &p("w"), "--moved", "0.8", "--removed", "0.5", "--out", &p("w5")],
            "more than",
        ),
    ] {
        let o = sstg(&args);
        assert!(!o.status.success() && err(&o).contains(says), "{args:?}: {}", err(&o));
    }
}

/// The campus preset is one building of many rooms with closed ones (islands); `sstg world map` writes its floor
/// as a map_server map that `sstg map info` reads back with the same islands; bad sizes are clear errors.
#[test]
fn a_campus_world_is_one_building_and_its_floor_is_a_map() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("campus");
    let o =
        sstg(&["world", "generate", "--preset", "campus", "--campus-size", "45x30", "--out", world.to_str().unwrap()]);
    assert!(o.status.success(), "{}", err(&o));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(world.join("world.json")).unwrap()).unwrap();
    assert_eq!(manifest["preset"], "campus");
    let scene = manifest["scenes"][0].as_str().unwrap().to_owned();
    let house: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(world.join("scenes").join(format!("{scene}.json"))).unwrap())
            .unwrap();
    assert!(house["rooms"].as_array().unwrap().len() >= 30, "a campus floor has many rooms");
    let maps = dir.path().join("maps");
    let o =
        sstg(&["world", "map", "--world", world.to_str().unwrap(), "--scene", &scene, "--out", maps.to_str().unwrap()]);
    assert!(o.status.success(), "{}", err(&o));
    let yaml = maps.join(format!("{scene}.yaml"));
    assert!(maps.join(format!("{scene}.pgm")).exists());
    let o = sstg(&["map", "info", yaml.to_str().unwrap()]);
    assert!(o.status.success(), "{}", err(&o));
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(info.contains("navigable area"), "{info}");
    for (args, want) in [
        (vec!["world", "generate", "--preset", "minival", "--campus-size", "45x30"], "only with --preset campus"),
        (vec!["world", "generate", "--preset", "campus", "--campus-size", "45"], "expected WIDTHxDEPTH"),
        (vec!["world", "generate", "--preset", "campus", "--campus-size", "45x5"], "depth_m 5"),
        (vec!["world", "map", "--scene", &scene, "--resolution", "7"], "--resolution 7"),
        (vec!["world", "map", "--scene", &scene, "--floor", "3"], "--floor 3"),
    ] {
        let mut args = args.clone();
        let out = dir.path().join("out");
        if args[1] == "generate" {
            args.extend(["--out", out.to_str().unwrap()]);
        } else {
            args.extend(["--world", world.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        }
        let o = sstg(&args);
        assert!(!o.status.success() && err(&o).contains(want), "{args:?}: {}", err(&o));
    }
}
