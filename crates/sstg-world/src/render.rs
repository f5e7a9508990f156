//! RGB-D and semantic views: [`render`] rasterises the scene's boxes ([`crate::raster`]); [`render_raycast`] casts
//! a ray per pixel through the scene's box hierarchy, in parallel over rows, and is kept as the reference the rasteriser is
//! checked against (`tests/render.rs`) and for `sstg bench render`.
//!
//! Depth is z-depth along the optical axis (what RGB-D cameras and Habitat report), quantised to millimetres
//! for 16UC1 (0 = no return beyond the range) or kept in metres for 32FC1. RGB is flat per-material colour
//! with Lambertian shading from a light above the camera, which Foxglove shows as a recognisable room. The
//! semantic image holds the object id of each pixel (0 = walls, floors, ceilings): simulation only.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use sstg_core::camera::CameraModel;
use sstg_core::frames::Pose;

use crate::house::Material;
pub use crate::raster::Lens;
use crate::scene::Scene;

/// Farthest depth returned, metres (beyond it a pixel has no depth).
pub const MAX_RANGE_M: f64 = 20.0;

/// One rendered view.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// z-depth, metres (NaN where nothing was hit), row-major.
    pub depth_m: Vec<f32>,
    /// RGB, row-major, 3 bytes a pixel.
    pub rgb: Vec<u8>,
    /// Object id per pixel.
    pub semantic: Vec<i32>,
    /// Material per pixel (for the depth camera, [`crate::depth`]).
    pub material: Vec<Material>,
    /// |cos| of the angle between the ray and the surface normal per pixel (1 where nothing was hit).
    pub cos_incidence: Vec<f32>,
}

impl View {
    /// An empty view of `camera`'s size, with room for every pixel.
    pub(crate) fn with_capacity(camera: &CameraModel) -> Self {
        let n = camera.width as usize * camera.height as usize;
        Self {
            width: camera.width,
            height: camera.height,
            depth_m: Vec::with_capacity(n),
            rgb: Vec::with_capacity(3 * n),
            semantic: Vec::with_capacity(n),
            material: Vec::with_capacity(n),
            cos_incidence: Vec::with_capacity(n),
        }
    }

    /// Depth as 16UC1 millimetres, little-endian bytes (0 = no return).
    pub fn depth_16uc1(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(2 * self.depth_m.len());
        for d in &self.depth_m {
            // Rounded to the nearest millimetre (`as` saturates to [0, 65535]); no return is 0.
            let mm = if d.is_finite() { (f64::from(*d) * 1000.0 + 0.5) as u16 } else { 0 };
            out.extend_from_slice(&mm.to_le_bytes());
        }
        out
    }

    /// Depth as 32FC1 metres, little-endian bytes (NaN = no return).
    pub fn depth_32fc1(&self) -> Vec<u8> {
        self.depth_m.iter().flat_map(|d| d.to_le_bytes()).collect()
    }

    /// Semantic ids as 32SC1 little-endian bytes.
    pub fn semantic_32sc1(&self) -> Vec<u8> {
        self.semantic.iter().flat_map(|v| v.to_le_bytes()).collect()
    }
}

/// Renders the view of `camera` at `map_from_camera` (ROS optical frame), on the calling thread.
pub fn render(scene: &Scene, camera: &CameraModel, map_from_camera: &Pose) -> View {
    render_with(scene, &Lens::new(camera), map_from_camera)
}

/// [`render`] with the camera's pixel rays computed once ([`Lens::new`]), for many views of one camera.
pub fn render_with(scene: &Scene, lens: &Lens, map_from_camera: &Pose) -> View {
    let mut view = crate::raster::rasterise_with(scene, lens, map_from_camera);
    reflect(scene, &mut view, map_from_camera, |x, y| lens.ray(x, y));
    view
}

/// What mirrors show: each mirror pixel takes the reflected scene's colour and, as its depth, the z-depth of the
/// mirror image (the reflected path's whole length along the pixel's ray), which is what a depth camera
/// measures in a mirror. `ray(x, y)` is the optical-frame ray of a pixel (z = 1). The pixel keeps the mirror's
/// id and material; a reflected ray that meets nothing within range leaves it without depth.
fn reflect(scene: &Scene, view: &mut View, map_from_camera: &Pose, ray: impl Fn(usize, usize) -> Vector3<f64>) {
    let w = view.width as usize;
    let origin = Point3::from(map_from_camera.translation.vector);
    let forward = map_from_camera.rotation * Vector3::z();
    for i in 0..view.depth_m.len() {
        if view.material[i] != Material::Mirror || !view.depth_m[i].is_finite() {
            continue;
        }
        let Some(part) = crate::house::feature_index(view.semantic[i]) else { continue };
        let [lo, hi] = scene.part(part).aabb;
        // The mirror's face is normal to the box's thinnest axis.
        let axis = (0..3).min_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b]))).unwrap_or(0);
        let dir = (map_from_camera.rotation * ray(i % w, i / w)).normalize();
        let along = dir.dot(&forward);
        let t = f64::from(view.depth_m[i]) / along;
        let mut bounced = dir;
        bounced[axis] = -bounced[axis];
        let from = origin + dir * t + bounced * 1e-4;
        match scene.cast(&from, &bounced, MAX_RANGE_M - t) {
            Some(hit) if hit.distance_m > 0.0 => {
                view.depth_m[i] = ((t + 1e-4 + hit.distance_m) * along) as f32;
                let shade = 0.5 + 0.4 * hit.normal.dot(&bounced).abs();
                let rgb = hit.colour.map(|c| (f64::from(c) * shade).round().min(255.0) as u8);
                view.rgb[3 * i..3 * i + 3].copy_from_slice(&rgb);
                view.cos_incidence[i] = hit.normal.dot(&bounced).abs() as f32;
            }
            _ => view.depth_m[i] = f32::NAN,
        }
    }
}

/// The same view by casting one ray per pixel (parallel over rows): the reference for [`render`].
pub fn render_raycast(scene: &Scene, camera: &CameraModel, map_from_camera: &Pose) -> View {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let origin = Point3::from(map_from_camera.translation.vector);
    let forward = map_from_camera.rotation * Vector3::z();
    let light = -(map_from_camera.rotation * Vector3::y()) * 0.6 - forward * 0.8;
    let light = light.normalize();
    let rows: Vec<Row> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut row = Row::with_capacity(w);
            for x in 0..w {
                let (u, v) = camera.pixel_to_normalized(x as f64, y as f64);
                let ray_cam = camera.ray(u, v);
                let dir = (map_from_camera.rotation * ray_cam).normalize();
                if let Some(hit) = scene.cast(&origin, &dir, MAX_RANGE_M) {
                    // z-depth = distance × cos(angle to the optical axis).
                    row.depth.push((hit.distance_m * dir.dot(&forward)) as f32);
                    let shade = 0.55 + 0.45 * hit.normal.dot(&light).abs();
                    row.rgb.extend(hit.colour.map(|c| (f64::from(c) * shade).round().min(255.0) as u8));
                    row.semantic.push(hit.object_id as i32);
                    row.material.push(hit.material);
                    row.cos.push(hit.normal.dot(&dir).abs() as f32);
                } else {
                    row.depth.push(f32::NAN);
                    row.rgb.extend([0, 0, 0]);
                    row.semantic.push(0);
                    row.material.push(Material::Matte);
                    row.cos.push(1.0);
                }
            }
            row
        })
        .collect();
    let mut view = View::with_capacity(camera);
    for r in rows {
        view.depth_m.extend(r.depth);
        view.rgb.extend(r.rgb);
        view.semantic.extend(r.semantic);
        view.material.extend(r.material);
        view.cos_incidence.extend(r.cos);
    }
    reflect(scene, &mut view, map_from_camera, |x, y| {
        let (u, v) = camera.pixel_to_normalized(x as f64, y as f64);
        camera.ray(u, v)
    });
    view
}

/// One rendered row.
struct Row {
    depth: Vec<f32>,
    rgb: Vec<u8>,
    semantic: Vec<i32>,
    material: Vec<Material>,
    cos: Vec<f32>,
}

impl Row {
    fn with_capacity(w: usize) -> Self {
        Self {
            depth: Vec::with_capacity(w),
            rgb: Vec::with_capacity(3 * w),
            semantic: Vec::with_capacity(w),
            material: Vec::with_capacity(w),
            cos: Vec::with_capacity(w),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::house::{Aabb, House, Object, Structure, StructureKind};
    use sstg_core::frames::{map_from_camera, pose_from_xyz_yaw};

    fn wall_scene(distance: f64) -> House {
        House {
            scene_id: "t".into(),
            seed: 0,
            floors: vec![[0.0, -5.0, 10.0, 5.0]],
            rooms: vec![],
            structure: vec![Structure {
                kind: StructureKind::Wall,
                aabb: Aabb::new([distance, -50.0, -50.0], [distance + 0.1, 50.0, 50.0]),
            }],
            objects: vec![Object {
                id: 7,
                category: "chair".into(),
                room: 0,
                aabb: Aabb::new([2.0, -0.2, 1.05], [2.4, 0.2, 1.45]),
                colour: [1, 2, 3],
                parts: vec![],
            }],
            stairs: vec![],
        }
    }

    /// A wall 3 m ahead gives z-depth 3.000 m at every pixel (within the millimetre quantisation), and a box on
    /// the optical axis 2 m ahead shows up with its id at the image centre.
    #[test]
    fn depth_of_a_wall_and_the_id_of_a_box() {
        let scene = Scene::new(&wall_scene(3.0));
        let camera = CameraModel::from_hfov(64, 36, 90.0).unwrap();
        let cam = map_from_camera(&pose_from_xyz_yaw(0.0, 0.0, 0.0, 0.0), 1.25);
        let view = render(&scene, &camera, &cam);
        let mm: Vec<u16> = view.depth_16uc1().chunks(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect();
        let centre = (18 * 64 + 32) as usize;
        assert_eq!(view.semantic[centre], 7);
        assert!((view.depth_m[centre] - 2.0).abs() < 1e-4);
        for (i, d) in mm.iter().enumerate() {
            if view.semantic[i] == 0 {
                assert!((i32::from(*d) - 3000).abs() <= 1, "pixel {i}: {d} mm");
            }
        }
    }
}
