//! The simulated detector's mechanisms, one test each: an error trait shows in a share of views close to its
//! propensity, and a wider view returns more items from the same places.
#![allow(clippy::unwrap_used)]

use sstg_core::camera::CameraModel;
use sstg_core::frames::{map_from_camera, pose_from_xyz_yaw};
use sstg_core::geometry::CAMERA_HEIGHT_M;
use sstg_world::detector::{Profile, SemanticView, perceived_label, respond, traits};
use sstg_world::house::{House, HouseParams, generate};

/// The detections of one raw answer as (view, label) pairs; a truncated answer has none.
fn parsed(raw: &str) -> Vec<(u64, String)> {
    let cleaned = raw.trim().trim_start_matches("```json").trim_end_matches("```").trim().to_owned();
    let Ok(json) = serde_json::from_str::<serde_json::Value>(&cleaned) else { return Vec::new() };
    json["detections"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| (d["view_index"].as_u64().unwrap(), d["category"].as_str().unwrap().to_owned()))
        .collect()
}

#[test]
fn a_partial_trait_shows_in_a_share_of_views_close_to_its_propensity() {
    // An instance seen in full (and never missed) whose consistent other label shows in 30–80 % of views.
    let mut found = None;
    'search: for seed in 0..200 {
        let house = generate("s", seed, &HouseParams::default());
        for o in &house.objects {
            let t = traits(Profile::Gpt54.into(), &house, o);
            if let Some((label, q)) = &t.other
                && t.miss == 0.0
                && t.label.is_some()
                && (0.3..0.8).contains(q)
            {
                found = Some((house.clone(), o.clone(), label.clone(), *q));
                break 'search;
            }
        }
    }
    let (house, object, label, q) = found.expect("some instance has a partial mislabel or synonym");
    let ids = vec![object.id as i32; 64 * 64];
    let views = [SemanticView { width: 64, height: 64, ids: &ids, hfov_deg: 90.0, map_from_camera: None }; 4];
    let (mut other, mut reported) = (0usize, 0usize);
    for node in 0..400 {
        for (_, l) in parsed(&respond(Profile::Gpt54.into(), 3, &house, node, &views)) {
            reported += 1;
            other += usize::from(l == label);
        }
    }
    assert!(reported > 1000, "{reported} reports of an instance that fills every view");
    let share = other as f64 / reported as f64;
    // Within four standard errors, plus the 2 % of one-off confusions that move a report either way.
    let tolerance = 4.0 * (q * (1.0 - q) / reported as f64).sqrt() + 0.02;
    assert!((share - q).abs() < tolerance, "{label}: in {share:.3} of reports, propensity {q:.3} (±{tolerance:.3})");
    // The arrival verifier shares the label most views give.
    let usual = if q > 0.5 { label.clone() } else { object.category.clone() };
    assert_eq!(perceived_label(Profile::Gpt54.into(), &house, &object), Some(usual));
}

/// Every node of `house` at the survey's positions, four views each, at `hfov` on a 640-wide sensor scaled by
/// `scale`: the items the model returns in all.
fn items(house: &House, hfov: f64, height: u32, scale: f64, profile: Profile) -> usize {
    let scene = sstg_world::scene::Scene::new(house);
    let (w, h) = ((640.0 * scale) as u32, (f64::from(height) * scale) as u32);
    let camera = CameraModel::from_hfov(w, h, hfov).unwrap();
    let points = sstg_world::survey::survey_positions(house, 0).unwrap();
    let mut n = 0;
    for (node, p) in points.iter().enumerate() {
        let rendered: Vec<_> = (0..4)
            .map(|v| {
                let base = pose_from_xyz_yaw(p.x, p.y, p.z, f64::from(v) * std::f64::consts::FRAC_PI_2);
                sstg_world::render::render(&scene, &camera, &map_from_camera(&base, CAMERA_HEIGHT_M))
            })
            .collect();
        let views: Vec<SemanticView<'_>> = rendered
            .iter()
            .map(|r| SemanticView {
                width: r.width,
                height: r.height,
                ids: &r.semantic,
                hfov_deg: hfov,
                map_from_camera: None,
            })
            .collect();
        n += parsed(&respond(profile.into(), 1, house, node as u32, &views)).len();
    }
    n
}

#[test]
fn a_wide_view_returns_more_items_than_a_narrow_one_from_the_same_places() {
    // The paper's two cameras: 90° at 640×360 and 120° at 640×640, rendered at a quarter of that.
    for profile in [Profile::Gpt54, Profile::Mimo] {
        let (mut narrow, mut wide) = (0, 0);
        for seed in 0..2 {
            let house = generate("00800-sstg0", seed, &HouseParams::default());
            narrow += items(&house, 90.0, 360, 0.25, profile);
            wide += items(&house, 120.0, 640, 0.25, profile);
        }
        assert!(narrow > 50, "{profile:?}: {narrow} items at 90°");
        assert!(wide as f64 > 1.1 * narrow as f64, "{profile:?}: {wide} items at 120° against {narrow} at 90°");
    }
}

#[test]
fn boxes_off_axis_in_a_wide_view_err_more_than_on_axis() {
    let house = generate("00800-sstg0", 0, &HouseParams::default());
    let object = house.objects.iter().find(|o| o.category == "bed").unwrap();
    let t = traits(Profile::Mimo.into(), &house, object);
    assert!(t.miss < 0.5, "pick a bed mimo sees");
    // A 20×20-pixel block of the bed in a 160×160, 120° view: at the centre, then in a corner.
    let error = |x0: usize, y0: usize| -> f64 {
        let mut ids = vec![0i32; 160 * 160];
        for y in y0..y0 + 20 {
            for x in x0..x0 + 20 {
                ids[y * 160 + x] = object.id as i32;
            }
        }
        let views = [SemanticView { width: 160, height: 160, ids: &ids, hfov_deg: 120.0, map_from_camera: None }];
        let mut centres = Vec::new();
        for node in 0..300 {
            let raw = respond(Profile::Mimo.into(), 5, &house, node, &views);
            let cleaned = raw.trim().trim_start_matches("```json").trim_end_matches("```").trim().to_owned();
            let Ok(json) = serde_json::from_str::<serde_json::Value>(&cleaned) else { continue };
            for d in json["detections"].as_array().unwrap() {
                let b: Vec<f64> = d["bbox_norm"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
                let scale = if b.iter().any(|x| *x > 1.5) { 1000.0 } else { 1.0 };
                if b.iter().all(|x| (0.0..=scale).contains(x)) {
                    centres.push([(b[0] + b[2]) / (2.0 * scale), (b[1] + b[3]) / (2.0 * scale)]);
                }
            }
        }
        assert!(centres.len() > 100, "{} detections", centres.len());
        // The spread of the box centre over views (the instance's own bias is the same in every view).
        let n = centres.len() as f64;
        let mean = [0, 1].map(|a| centres.iter().map(|c| c[a]).sum::<f64>() / n);
        let var: f64 = centres.iter().map(|c| (c[0] - mean[0]).powi(2) + (c[1] - mean[1]).powi(2)).sum::<f64>() / n;
        var.sqrt()
    };
    // The corner block's centre is about 59° off axis, the centre block's on it.
    let (centre, corner) = (error(70, 70), error(16, 16));
    assert!(corner > 1.5 * centre, "box centre spread {corner:.4} in the corner against {centre:.4} at the centre");
}

/// ARCHITECTURE.md carries the detector's parameter table; it must be the module doc's, row for row.
#[test]
fn the_parameter_table_in_architecture_is_the_detectors() {
    let rows = |text: &str, prefix: &str| -> Vec<String> {
        text.lines().filter_map(|l| l.strip_prefix(prefix)).filter(|l| l.starts_with('|')).map(str::to_owned).collect()
    };
    let module = rows(include_str!("../src/detector.rs"), "//! ");
    let architecture: Vec<String> = rows(include_str!("../../../ARCHITECTURE.md"), "")
        .into_iter()
        .skip_while(|l| !l.starts_with("| parameter | `gpt54`"))
        .take(module.len())
        .collect();
    assert!(module.len() > 10, "{} rows in the module doc's table", module.len());
    assert_eq!(architecture, module, "copy the table of crates/sstg-world/src/detector.rs into ARCHITECTURE.md");
}
