//! The simulated arrival verifier: four fresh views at a candidate STOP pose (view 0 facing the object
//! estimate) and an answer in the verifier's JSON (`target_visible`, `stop_geometry`, `view_index`,
//! `bbox_norm`, `confidence`, `target_category`), with noise (REFERENCE.md §8).
//!
//! The verifier is the same model as the detector: it sees an object as the category its traits give it
//! ([`crate::detector::perceived_label`]), so an armchair the model calls a sofa is confirmed as a sofa on
//! arrival (a false accept), and an instance the model misses is not seen there either.

use nalgebra::Point3;
use sstg_core::frames::{map_from_camera, pose_from_xyz_yaw, yaw_toward};

use crate::depth::DepthModel;
use crate::detector::{Model, perceived_label};
use crate::house::House;
use crate::render::{View, render};
use crate::rng::Rng;
use crate::scene::Scene;

/// The verifier's raw answer and the four arrival views' depth (for the depth rule).
#[derive(Debug, Clone)]
pub struct Arrival {
    /// Raw JSON text.
    pub raw: String,
    /// Depth per view (metres, NaN = none), row-major.
    pub depth_m: Vec<Vec<f32>>,
    /// View size.
    pub width: u32,
    /// View size.
    pub height: u32,
}

/// The four arrival views at `stop` (view 0 facing `object_estimate`, then turned 90° at a time) with the
/// verifier's 640×640, 120° camera at `scale`, 1.25 m up, their depth through the survey's depth camera
/// ([`DepthModel::D435`]: holes on black screens, noise, edges), its draws keyed by the pose: what the simulated
/// and the live verifiers look at.
pub fn arrival_views(
    scene: &Scene,
    stop: &Point3<f64>,
    object_estimate: &Point3<f64>,
    scale: f64,
) -> crate::Result<(sstg_core::camera::CameraModel, Vec<View>)> {
    let camera = crate::survey::camera_for(120.0, scale)?;
    let yaw0 = yaw_toward(stop, object_estimate);
    let views = (0..4usize)
        .map(|v| {
            let base = pose_from_xyz_yaw(stop.x, stop.y, stop.z, yaw0 + v as f64 * std::f64::consts::FRAC_PI_2);
            let mut view = render(scene, &camera, &map_from_camera(&base, sstg_core::geometry::CAMERA_HEIGHT_M));
            let key = format!("arrival depth/{:x}/{:x}/{:x}/{v}", stop.x.to_bits(), stop.y.to_bits(), stop.z.to_bits());
            DepthModel::D435.apply(&mut view, camera.k()[0], &mut Rng::new(0, &key));
            view
        })
        .collect();
    Ok((camera, views))
}

/// Renders four views at `stop` (view 0 facing `object_estimate`) and answers for `expected`.
#[allow(
    clippy::too_many_arguments,
    reason = "mirrors the verifier request: profile, seed, scene, pose, target and camera scale"
)]
pub fn verify(
    model: Model,
    seed: u64,
    house: &House,
    scene: &Scene,
    stop: &Point3<f64>,
    object_estimate: &Point3<f64>,
    expected: &str,
    scale: f64,
) -> crate::Result<Arrival> {
    let (camera, views) = arrival_views(scene, stop, object_estimate, scale)?;
    let key = format!("verify/{}/{expected}/{:.3},{:.3}", house.scene_id, stop.x, stop.y);
    let mut rng = Rng::new(seed, &key);
    let total = f64::from(camera.width * camera.height);
    let mut best: Option<(usize, usize, [f64; 4], f32)> = None;
    let mut depths = Vec::new();
    // Objects and wall features (a picture the model takes for a TV), by semantic id: a table indexed by the id
    // (objects from 1, features from -1 down), looked up once per pixel.
    let (mut objects, mut features) = (
        vec![false; house.objects.iter().map(|o| o.id as usize + 1).max().unwrap_or(1)],
        vec![false; house.structure.len() + 1],
    );
    for (id, o) in crate::detector::instances(house) {
        let slot = if id > 0 {
            objects.get_mut(id as usize)
        } else {
            features.get_mut(crate::house::feature_index(id).unwrap_or(usize::MAX))
        };
        if let Some(s) = slot {
            *s = perceived_label(model, house, &o).as_deref() == Some(expected);
        }
    }
    let looks_like_target = |id: i32| match id {
        0 => false,
        id if id > 0 => objects.get(id as usize).copied().unwrap_or(false),
        id => crate::house::feature_index(id).and_then(|i| features.get(i)).copied().unwrap_or(false),
    };
    for (v, view) in views.into_iter().enumerate() {
        let mut count = 0;
        let (mut lo, mut hi) = ([u32::MAX; 2], [0u32; 2]);
        let mut nearest = f32::INFINITY;
        for (i, id) in view.semantic.iter().enumerate() {
            let is_target = looks_like_target(*id);
            if is_target {
                count += 1;
                let (x, y) = ((i as u32) % camera.width, (i as u32) / camera.width);
                lo = [lo[0].min(x), lo[1].min(y)];
                hi = [hi[0].max(x), hi[1].max(y)];
                nearest = nearest.min(view.depth_m[i]);
            }
        }
        if count > 0 && best.is_none_or(|b| count > b.1) {
            let (w, h) = (f64::from(camera.width), f64::from(camera.height));
            best = Some((
                v,
                count,
                [f64::from(lo[0]) / w, f64::from(lo[1]) / h, f64::from(hi[0] + 1) / w, f64::from(hi[1] + 1) / h],
                nearest,
            ));
        }
        depths.push(view.depth_m);
    }
    let noise = model.verifier_noise();
    let visible = best.is_some_and(|b| b.1 as f64 / total > 0.002);
    let flip = rng.chance(noise);
    let says_visible = visible != flip;
    let (view_index, bbox, near) = best.map_or((0, [0.0, 0.0, 0.0, 0.0], f32::INFINITY), |b| (b.0, b.2, b.3));
    let geometry = if !says_visible {
        "uncertain"
    } else if (0.3..=2.5).contains(&near) && !rng.chance(noise) {
        "valid"
    } else if rng.chance(0.5) {
        "invalid"
    } else {
        "uncertain"
    };
    let confidence = if says_visible {
        (0.88 + 0.08 * rng.normal()).clamp(0.4, 0.99)
    } else {
        (0.3 + 0.15 * rng.normal()).clamp(0.0, 0.7)
    };
    let category = if says_visible && rng.chance(noise / 2.0) { "chair" } else { expected };
    let raw = if says_visible {
        format!(
            "{{\"target_category\":\"{category}\",\"target_visible\":true,\"stop_geometry\":\"{geometry}\",\"view_index\":{view_index},\"bbox_norm\":[{:.3},{:.3},{:.3},{:.3}],\"confidence\":{confidence:.2},\"reason_code\":\"sim\"}}",
            bbox[0], bbox[1], bbox[2], bbox[3]
        )
    } else {
        format!(
            "{{\"target_category\":\"{expected}\",\"target_visible\":false,\"stop_geometry\":\"uncertain\",\"view_index\":null,\"bbox_norm\":null,\"confidence\":{confidence:.2},\"reason_code\":\"not_seen\"}}"
        )
    };
    Ok(Arrival { raw, depth_m: depths, width: camera.width, height: camera.height })
}
