//! `sstg bench capture-memory`: ingest's peak memory on a capture of several gigabytes.
//!
//! The capture is synthesised in the survey convention (`schemas/capture.md`): nodes on a grid of a free 40 m
//! square `/map`, four views each at 640×640, colour `rgb8` and depth `16UC1` filled with noise so zstd cannot
//! shrink them (the bag on disk is as large as the images), `CameraInfo` and `/tf` per view. Ingest then runs as
//! the pipeline runs it (the stage, its `frames` partition streamed to disk), with the process's peak resident
//! memory reset before it and read after; `sstg capture check` runs the same way after it.

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use sstg_core::frames::{base_from_optical, pose_from_xyz_yaw};
use sstg_ros::bag::{BagWriter, Qos};
use sstg_ros::msg::{
    CameraInfo, Header, Image, MapMetaData, OccupancyGrid, Point, Pose, PoseStamped, Quaternion, TfMessage, Time,
    TransformStamped,
};
use sstg_stage_api::{Ctx, Quiet, paths};

const T0: i64 = 1_767_225_600_000_000_000;
const SIDE: u32 = 640;

fn tf(stamp: i64, parent: &str, child: &str, pose: &nalgebra::Isometry3<f64>) -> TransformStamped {
    let (t, q) = (pose.translation.vector, pose.rotation);
    TransformStamped::new(stamp, parent, child, [t.x, t.y, t.z], [q.i, q.j, q.k, q.w])
}

/// Fills `buf` with xorshift noise from `seed`.
fn noise(buf: &mut [u8], seed: u64) {
    let mut s = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    for chunk in buf.chunks_mut(8) {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let bytes = s.to_le_bytes();
        chunk.copy_from_slice(&bytes[..chunk.len()]);
    }
}

/// Writes a capture of at least `bytes` of images to `dir`; returns the views written.
fn synthesise(dir: &Path, bytes: u64) -> Result<usize> {
    let per_view = u64::from(SIDE * SIDE) * 5; // rgb8 + 16UC1
    let nodes = bytes.div_ceil(4 * per_view) as usize;
    let mut bag = BagWriter::create_replacing(dir)?;
    let t_node = bag.add_topic::<PoseStamped>("/survey/node", Qos::reliable_volatile())?;
    let t_tf = bag.add_topic::<TfMessage>("/tf", Qos::reliable_volatile())?;
    let t_static = bag.add_topic::<TfMessage>("/tf_static", Qos::latched())?;
    let t_rgb = bag.add_topic::<Image>("/camera/color/image_raw", Qos::reliable_volatile())?;
    let t_depth = bag.add_topic::<Image>("/camera/aligned_depth_to_color/image_raw", Qos::reliable_volatile())?;
    let t_info = bag.add_topic::<CameraInfo>("/camera/color/camera_info", Qos::reliable_volatile())?;
    let t_map = bag.add_topic::<OccupancyGrid>("/map", Qos::latched())?;
    let optical = nalgebra::Isometry3::from_parts(nalgebra::Translation3::identity(), base_from_optical());
    bag.write(
        t_static,
        T0,
        &TfMessage {
            transforms: vec![
                tf(T0, "base_link", "camera_link", &nalgebra::Isometry3::translation(0.0, 0.0, 1.25)),
                tf(T0, "camera_link", "camera_color_optical_frame", &optical),
            ],
        },
    )?;
    bag.write(
        t_map,
        T0,
        &OccupancyGrid {
            header: Header::new(Time::from_ns(T0), "map"),
            info: MapMetaData {
                map_load_time: Time::from_ns(T0),
                resolution: 0.1,
                width: 400,
                height: 400,
                origin: Pose { position: Point { x: -1.0, y: -1.0, z: 0.0 }, orientation: Quaternion::default() },
            },
            data: vec![0; 400 * 400],
        },
    )?;
    let side = (nodes as f64).sqrt().ceil() as usize;
    let spacing = 36.0 / side.max(1) as f64;
    let (mut rgb, mut depth) = (vec![0u8; (3 * SIDE * SIDE) as usize], vec![0u8; (2 * SIDE * SIDE) as usize]);
    let f = f64::from(SIDE) / (2.0 * (60f64).to_radians().tan());
    let c = f64::from(SIDE) / 2.0 - 0.5;
    for n in 0..nodes {
        let (x, y) = (0.5 + spacing * (n % side) as f64, 0.5 + spacing * (n / side) as f64);
        let t = T0 + 1_000_000_000 + n as i64 * 3_000_000_000;
        let pose = Pose { position: Point { x, y, z: 0.0 }, orientation: Quaternion::default() };
        bag.write(t_node, t, &PoseStamped { header: Header::new(Time::from_ns(t), "map"), pose })?;
        for v in 0..4u32 {
            let stamp = t + 100_000_000 + i64::from(v) * 500_000_000;
            let base = pose_from_xyz_yaw(x, y, 0.0, f64::from(v) * std::f64::consts::FRAC_PI_2);
            bag.write(t_tf, stamp, &TfMessage { transforms: vec![tf(stamp, "map", "base_link", &base)] })?;
            noise(&mut rgb, stamp as u64);
            noise(&mut depth, !(stamp as u64));
            let header = Header::new(Time::from_ns(stamp), "camera_color_optical_frame");
            let image = |encoding: &str, bpp: u32, data: &[u8]| Image {
                header: header.clone(),
                height: SIDE,
                width: SIDE,
                encoding: encoding.into(),
                is_bigendian: 0,
                step: bpp * SIDE,
                data: data.to_vec(),
            };
            bag.write(t_rgb, stamp, &image("rgb8", 3, &rgb))?;
            bag.write(t_depth, stamp, &image("16UC1", 2, &depth))?;
            let info = CameraInfo {
                header: header.clone(),
                height: SIDE,
                width: SIDE,
                distortion_model: "plumb_bob".into(),
                k: [f, 0.0, c, 0.0, f, c, 0.0, 0.0, 1.0],
                ..Default::default()
            };
            bag.write(t_info, stamp, &info)?;
        }
        if n % 50 == 49 {
            eprint!("\rsynthesising: {} of {nodes} nodes", n + 1);
        }
    }
    eprintln!();
    bag.finish()?;
    Ok(4 * nodes)
}

fn size_of(dir: &Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    entries
        .flatten()
        .map(|e| {
            let p = e.path();
            if p.is_dir() { size_of(&p) } else { e.metadata().map_or(0, |m| m.len()) }
        })
        .sum()
}

/// The bench: synthesise (unless `dir/capture` holds one already), ingest, report.
pub fn run(gb: f64, dir: &Path) -> Result<ExitCode> {
    let capture = dir.join("capture");
    let started = Instant::now();
    if capture.join("metadata.yaml").exists() {
        eprintln!("reusing the capture in {}", capture.display());
    } else {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        synthesise(&capture, (gb * 1e9) as u64)?;
    }
    let written_s = started.elapsed().as_secs_f64();
    let on_disk = size_of(&capture);
    let out = dir.join("run");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let stage = sstg_pipeline::stages::get("ingest")?;
    let params = stage.configure(None, &[])?;
    let space = sstg_stages::navspace::NavSpace::new(sstg_stages::navspace::NavSource::Capture(capture.clone()));
    let ctx = Ctx {
        out: &out,
        outputs: std::collections::BTreeMap::new(),
        inputs: std::iter::once((paths::CAPTURES.to_owned(), capture.clone())).collect(),
        digests: std::collections::BTreeMap::new(),
        nav: Some(&space),
        answers: None,
        scene: Some("capture".into()),
        progress: &Quiet,
    };
    let t = Instant::now();
    let (report, peak) = sstg_pipeline::memory::measure(|| stage.run(&params, &ctx));
    let report = report?;
    let ingest_s = t.elapsed().as_secs_f64();
    let frames = size_of(&out.join("frames"));
    // `sstg capture check` as the command runs it: the recording streamed, then what ingest keeps.
    let t = Instant::now();
    let check_params = sstg_stages::ingest::Params::default();
    let (checked, check_peak) =
        sstg_pipeline::memory::measure(|| sstg_stages::capture_check::check(&capture, &check_params, Some(&space)));
    let checked = checked?;
    let check_s = t.elapsed().as_secs_f64();
    println!("{:<34} {:>12}", "capture on disk", format!("{:.2} GB", on_disk as f64 / 1e9));
    println!("{:<34} {:>12}", "written in", format!("{written_s:.1} s"));
    println!("{:<34} {:>12}", "ingest", report.summary);
    println!("{:<34} {:>12}", "ingest time", format!("{ingest_s:.1} s ({:.0} MB/s)", on_disk as f64 / 1e6 / ingest_s));
    println!("{:<34} {:>12}", "frames table on disk", format!("{:.2} GB", frames as f64 / 1e9));
    println!(
        "{:<34} {:>12}",
        "peak resident memory (target < 1 GiB)",
        format!("{} MiB", sstg_pipeline::memory::mib(peak))
    );
    let (nodes, views) = checked.kept.unwrap_or_default();
    let verdict = if checked.ok() { "ok".to_owned() } else { format!("{} problems", checked.problems.len()) };
    println!("{:<34} {:>12}", "capture check", format!("{verdict}, keeps {nodes} nodes, {views} views"));
    println!("{:<34} {:>12}", "capture check time", format!("{check_s:.1} s"));
    println!(
        "{:<34} {:>12}",
        "capture check peak resident memory",
        format!("{} MiB", sstg_pipeline::memory::mib(check_peak))
    );
    Ok(ExitCode::SUCCESS)
}
