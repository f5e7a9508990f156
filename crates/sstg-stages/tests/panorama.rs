//! The simulated detector on the 2×2 panorama: its boxes are read back by the panorama parser into the tile
//! they were drawn in, and a wrong-tile box lands in another tile than its object's view.
#![allow(clippy::unwrap_used)]

use sstg_stages::detect::local::parse_panorama;
use sstg_stages::detect::parser::statuses;
use sstg_world::detector::{Layout, Model, Profile, SemanticView, Tuning, respond_as, traits};
use sstg_world::house::{HouseParams, generate};

/// The views a panorama-tiled `qwen3b` reports an object in, when it fills a block of view 0 alone (160×90
/// views, the 90° camera's aspect), over many nodes.
fn reported_views(tuning: Tuning) -> Vec<i64> {
    let house = generate("00800-sstg0", 0, &HouseParams::default());
    let model = Model { profile: Profile::Qwen3b, tuning };
    let object = house
        .objects
        .iter()
        .find(|o| o.category == "bed" && traits(model, &house, o).usual_label().as_deref() == Some("bed"))
        .unwrap();
    let (w, h) = (160usize, 90usize);
    let mut first = vec![0i32; w * h];
    for y in 30..70 {
        for x in 50..110 {
            first[y * w + x] = object.id as i32;
        }
    }
    let empty = vec![0i32; w * h];
    let view = |ids| SemanticView { width: w as u32, height: h as u32, ids, hfov_deg: 90.0, map_from_camera: None };
    let views = [view(&first[..]), view(&empty[..]), view(&empty[..]), view(&empty[..])];
    let mut out = Vec::new();
    for node in 0..400 {
        let raw = respond_as(model, 7, &house, node, &views, Layout::Panorama2x2);
        let Ok(items) = parse_panorama(&raw) else { continue };
        out.extend(
            items
                .iter()
                .filter(|i| i.status == statuses::OK && i.category.as_deref() == Some("bed"))
                .filter_map(|i| i.view_index),
        );
    }
    out
}

#[test]
fn panorama_boxes_come_back_in_their_tile_and_wrong_tile_boxes_in_another() {
    let usual = reported_views(Tuning::default());
    assert!(usual.len() > 100, "{} beds read back", usual.len());
    let elsewhere = usual.iter().filter(|v| **v != 0).count();
    assert!(elsewhere > 0, "qwen3b never puts a box in the wrong tile");
    assert!((elsewhere as f64) < 0.2 * usual.len() as f64, "{elsewhere} of {} in another tile", usual.len());
    // With the wrong-tile rate raised to certainty, every box read back is in another tile.
    let always = reported_views(Tuning { wrong_view: 100.0, ..Tuning::default() });
    assert!(!always.is_empty());
    assert!(always.iter().all(|v| *v != 0), "{always:?}");
    assert!([1, 2, 3].iter().all(|t| always.contains(t)), "every other tile is used: {always:?}");
}
