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
}
