//! Fuzzing what sstg reads from outside: every reader gets inputs mutated from valid seeds and must answer with
//! a value or an error, never a panic, an abort or a hang.
//!
//! A [`Target`] is one reader with its seeds (valid inputs built here, so they follow the formats as written).
//! An input is a seed with a list of [`Edit`]s applied: bit flips, bytes and little-endian words set to
//! boundary values (0, −1, 2³¹, 2⁶³, the largest u64), text tokens (`nan`, `1e309`, brackets, quotes) inserted,
//! spans removed, repeated or cut off. The edits are plain data, so the property tests in
//! `tests/fuzz.rs` draw them with proptest (which shrinks a failure to a small edit list), and `sstg bench fuzz`
//! draws millions of them from a seeded generator with [`fuzz`].

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use sstg_core::stats::numpy::Pcg64;

/// One reader under test.
#[derive(Debug, Clone, Copy)]
pub struct Target {
    /// Its name (`sstg bench fuzz --target NAME`).
    pub name: &'static str,
    /// What it reads and through which function.
    pub about: &'static str,
    /// Valid inputs to mutate.
    pub seeds: fn() -> Vec<Vec<u8>>,
    /// Reads one input; any result is fine, a panic is a failure.
    pub check: fn(&[u8]),
}

/// Every target.
pub const TARGETS: &[Target] = &[
    Target {
        name: "mcap",
        about: "an MCAP storage file (sstg_ros::read::read_mcap_bytes), then every message decoded by its type",
        seeds: seeds::mcap,
        check: checks::mcap,
    },
    Target {
        name: "cdr",
        about: "a CDR payload decoded as every ROS 2 message type sstg reads",
        seeds: seeds::cdr,
        check: checks::cdr,
    },
    Target {
        name: "map-image",
        about: "a PGM (P5/P2) or PNG map image, then a navmesh built from it",
        seeds: seeds::map_image,
        check: checks::map_image,
    },
    Target {
        name: "map-yaml",
        about: "a map_server YAML file, then a navmesh built with its resolution, origin and thresholds",
        seeds: seeds::map_yaml,
        check: checks::map_yaml,
    },
    Target {
        name: "bag-metadata",
        about: "a rosbag2 metadata.yaml, for the storage files it lists (sstg_ros::read::metadata_files)",
        seeds: seeds::bag_metadata,
        check: checks::bag_metadata,
    },
    Target {
        name: "image",
        about: "a compressed colour image as a JPEG and as a PNG, decoded as ingest decodes it (header first)",
        seeds: seeds::image,
        check: checks::image,
    },
    Target {
        name: "habitat",
        about: "a Habitat .navmesh file, then the navmesh built from it",
        seeds: seeds::habitat,
        check: checks::habitat,
    },
    Target {
        name: "pipeline",
        about: "a pipeline TOML file, then its stage DAG (parameter checks included)",
        seeds: seeds::pipeline,
        check: checks::pipeline,
    },
    Target { name: "setting", about: "a --set SECTION.KEY=VALUE line", seeds: seeds::setting, check: checks::setting },
    Target {
        name: "replay",
        about: "a detector replay JSONL file (ReplayDetector::parse)",
        seeds: seeds::replay,
        check: checks::replay,
    },
    Target {
        name: "detector-answer",
        about: "a detector's raw answer, by the JSON parser and the local model's panorama and per-view parsers",
        seeds: seeds::detector_answer,
        check: checks::detector_answer,
    },
    Target {
        name: "verifier-answer",
        about: "an arrival verifier's raw answer (verify::parse_answer)",
        seeds: seeds::verifier_answer,
        check: checks::verifier_answer,
    },
    Target {
        name: "http-request",
        about: "an HTTP/1.1 request to sstg serve (sstg_serve::http::read_request), in pieces of 1, 7 and 4096 bytes",
        seeds: seeds::http_request,
        check: checks::http_request,
    },
    Target {
        name: "serve-journal",
        about: "sstg serve's journal (sstg_serve::journal::replay), then every record as a state event",
        seeds: seeds::serve_journal,
        check: checks::serve_journal,
    },
    Target {
        name: "arrival-views",
        about: "an arrival's four views as JSON (base64 colour and 16-bit depth PNG; sstg_serve::views::decode)",
        seeds: seeds::arrival_views,
        check: checks::arrival_views,
    },
];

/// The target called `name`.
pub fn target(name: &str) -> Option<&'static Target> {
    TARGETS.iter().find(|t| t.name == name)
}

/// Text a text format is likely to choke on.
pub const TOKENS: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    ".inf",
    ".nan",
    "1e309",
    "-1e309",
    "1e-320",
    "-0",
    "-1",
    "0",
    "4294967296",
    "18446744073709551616",
    "9999999999999999999999",
    "\"",
    "'",
    "{",
    "}",
    "[",
    "]",
    ",",
    ":",
    "=",
    "\\",
    "\n",
    "\0",
    "null",
    "true",
    "[[",
    "]]",
    "```",
    "\u{feff}",
    "\u{fffd}",
    "é",
    "..",
    "/",
];

/// Little-endian words a binary format is likely to choke on: sizes, counts and lengths.
pub const WORDS: &[u64] =
    &[0, 1, 0x7f, 0x80, 0xff, 0xffff, 0x7fff_ffff, 0x8000_0000, 0xffff_ffff, 1 << 40, i64::MAX as u64, u64::MAX];

/// One change to a seed. Positions are taken modulo the input's length, so any value is valid.
#[derive(Debug, Clone, PartialEq, Eq)]
#[allow(missing_docs)] // each variant's line says what its fields are
pub enum Edit {
    /// Flips bit `bit % 8` of the byte at `at`.
    Flip { at: usize, bit: u8 },
    /// Sets the byte at `at`.
    Byte { at: usize, value: u8 },
    /// Overwrites `width % 8 + 1` bytes at `at` with the little-endian [`WORDS`]`[word % len]`.
    Word { at: usize, word: usize, width: u8 },
    /// Inserts [`TOKENS`]`[token % len]` at `at`.
    Token { at: usize, token: usize },
    /// Removes up to `len` bytes at `at`.
    Remove { at: usize, len: usize },
    /// Repeats up to `len` bytes at `at`, `times % 4 + 1` more times.
    Repeat { at: usize, len: usize, times: u8 },
    /// Cuts the input at `at`.
    Truncate { at: usize },
}

/// `seed` with `edits` applied in order.
pub fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut out = seed.to_vec();
    for e in edits {
        let n = out.len();
        let pos = |at: usize| if n == 0 { 0 } else { at % n };
        match *e {
            Edit::Flip { at, bit } if n > 0 => out[pos(at)] ^= 1 << (bit % 8),
            Edit::Byte { at, value } if n > 0 => out[pos(at)] = value,
            Edit::Word { at, word, width } if n > 0 => {
                let bytes = WORDS[word % WORDS.len()].to_le_bytes();
                let at = pos(at);
                let w = (usize::from(width % 8) + 1).min(n - at);
                out[at..at + w].copy_from_slice(&bytes[..w]);
            }
            Edit::Token { at, token } => {
                let at = if n == 0 { 0 } else { at % (n + 1) };
                let t = TOKENS[token % TOKENS.len()].as_bytes();
                out.splice(at..at, t.iter().copied());
            }
            Edit::Remove { at, len } if n > 0 => {
                let at = pos(at);
                out.drain(at..(at + len.min(64)).min(n));
            }
            Edit::Repeat { at, len, times } if n > 0 => {
                let at = pos(at);
                let span: Vec<u8> = out[at..(at + len.min(256)).min(n)].to_vec();
                for _ in 0..=times % 4 {
                    out.splice(at..at, span.iter().copied());
                }
            }
            Edit::Truncate { at } => out.truncate(if n == 0 { 0 } else { at % n }),
            _ => {}
        }
    }
    out
}

/// A random edit list of 1 to 8 edits (most inputs stay close to a valid seed, so they reach deep code).
pub fn random_edits(rng: &mut Pcg64) -> Vec<Edit> {
    let count = 1 + (rng.next_u64() % 8) as usize;
    (0..count)
        .map(|_| {
            let at = rng.next_u64() as usize;
            let r = rng.next_u64();
            match rng.next_u64() % 16 {
                0..=3 => Edit::Flip { at, bit: r as u8 },
                4..=5 => Edit::Byte { at, value: r as u8 },
                6..=8 => Edit::Word { at, word: r as usize, width: (r >> 32) as u8 },
                9..=11 => Edit::Token { at, token: r as usize },
                12 => Edit::Remove { at, len: 1 + (r % 16) as usize },
                13 => Edit::Repeat { at, len: 1 + (r % 64) as usize, times: (r >> 32) as u8 },
                _ => Edit::Truncate { at },
            }
        })
        .collect()
}

/// A panic found: the input that caused it and what it said.
#[derive(Debug, Clone)]
pub struct Crash {
    /// The input's bytes.
    pub input: Vec<u8>,
    /// The panic message.
    pub message: String,
}

/// What a fuzzing run of one target found.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// Inputs tried.
    pub inputs: u64,
    /// Panics, with the first few inputs that caused them.
    pub panics: u64,
    /// The first panicking inputs (at most 5).
    pub crashes: Vec<Crash>,
    /// The slowest input, seconds.
    pub slowest_s: f64,
    /// The slowest input's bytes.
    pub slowest: Vec<u8>,
    /// Seconds in all.
    pub seconds: f64,
}

/// Runs `target` on `count` inputs drawn from generator seed `seed` on the rayon pool; panics are caught and
/// counted (a panic hook that prints nothing is installed for the run).
pub fn fuzz(target: &Target, count: u64, seed: u64, progress: impl Fn(u64) + Sync) -> Outcome {
    use rayon::prelude::*;
    let seeds = (target.seeds)();
    let started = Instant::now();
    let done = AtomicU64::new(0);
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let workers = rayon::current_num_threads().max(1) as u64;
    let parts: Vec<Outcome> = (0..workers)
        .into_par_iter()
        .map(|w| {
            let mut rng = Pcg64::from_seed((u128::from(seed) << 64) | u128::from(w));
            let mut out = Outcome::default();
            let share = count / workers + u64::from(w < count % workers);
            for _ in 0..share {
                let base = &seeds[(rng.next_u64() % seeds.len() as u64) as usize];
                let input = apply(base, &random_edits(&mut rng));
                let t = Instant::now();
                let result = std::panic::catch_unwind(|| (target.check)(&input));
                let took = t.elapsed().as_secs_f64();
                if took > out.slowest_s {
                    out.slowest_s = took;
                    out.slowest.clone_from(&input);
                }
                out.inputs += 1;
                if let Err(payload) = result {
                    out.panics += 1;
                    if out.crashes.len() < 5 {
                        out.crashes.push(Crash { input, message: panic_message(payload.as_ref()) });
                    }
                }
                let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                if n.is_multiple_of(10_000) {
                    progress(n);
                }
            }
            out
        })
        .collect();
    std::panic::set_hook(hook);
    let mut total = Outcome { seconds: started.elapsed().as_secs_f64(), ..Default::default() };
    for p in parts {
        total.inputs += p.inputs;
        total.panics += p.panics;
        if p.slowest_s >= total.slowest_s {
            total.slowest_s = p.slowest_s;
            total.slowest = p.slowest;
        }
        total.crashes.extend(p.crashes);
    }
    total.crashes.truncate(5);
    total
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(a panic without a message)".into())
}

/// The path inputs are named by in messages (nothing is read from or written to it).
fn name(ext: &str) -> std::path::PathBuf {
    Path::new("fuzz-input").with_extension(ext)
}

mod checks {
    use sstg_nav::build::{habitat, occupancy, raster::RasterParams};
    use sstg_ros::msg::{self, Message};
    use sstg_stages::detect::{local, parser, replay::ReplayDetector};

    use super::name;

    fn text(bytes: &[u8]) -> std::borrow::Cow<'_, str> {
        String::from_utf8_lossy(bytes)
    }

    /// Decodes `data` as the type `type_name` names (unknown types are skipped).
    fn decode_as(type_name: &str, data: &[u8]) {
        match type_name {
            msg::TfMessage::TYPE => drop(msg::TfMessage::decode(data)),
            msg::Image::TYPE => drop(msg::Image::decode(data)),
            msg::CompressedImage::TYPE => drop(msg::CompressedImage::decode(data)),
            msg::CameraInfo::TYPE => drop(msg::CameraInfo::decode(data)),
            msg::PoseStamped::TYPE => drop(msg::PoseStamped::decode(data)),
            msg::OccupancyGrid::TYPE => drop(msg::OccupancyGrid::decode(data)),
            msg::Path::TYPE => drop(msg::Path::decode(data)),
            msg::MarkerArray::TYPE => drop(msg::MarkerArray::decode(data)),
            msg::StringMsg::TYPE => drop(msg::StringMsg::decode(data)),
            _ => {}
        }
    }

    pub(super) fn mcap(bytes: &[u8]) {
        let rec = sstg_ros::read::read_mcap_bytes(&name("mcap"), bytes);
        for m in &rec.messages {
            decode_as(&m.type_name, &m.data);
        }
    }

    pub(super) fn cdr(bytes: &[u8]) {
        for t in [
            msg::TfMessage::TYPE,
            msg::Image::TYPE,
            msg::CompressedImage::TYPE,
            msg::CameraInfo::TYPE,
            msg::PoseStamped::TYPE,
            msg::OccupancyGrid::TYPE,
            msg::Path::TYPE,
            msg::MarkerArray::TYPE,
            msg::StringMsg::TYPE,
        ] {
            decode_as(t, bytes);
        }
    }

    /// A navmesh from a small grid (bigger ones are only parsed: building is not what is fuzzed there).
    fn build(grid: &occupancy::OccupancyGrid, free_thresh: f64) {
        if grid.width.saturating_mul(grid.height) <= 4096 {
            drop(grid.build(free_thresh, &RasterParams::default(), "fuzz"));
        }
    }

    pub(super) fn map_image(bytes: &[u8]) {
        if let Ok(image) = occupancy::parse_image(&name("pgm"), bytes) {
            let data = image.shades.iter().map(|&s| if s > 200 { 0 } else { 100 }).collect();
            let grid = occupancy::OccupancyGrid {
                width: image.width,
                height: image.height,
                resolution_m: 0.5,
                origin: [0.0; 3],
                data,
            };
            build(&grid, 0.196);
        }
    }

    pub(super) fn map_yaml(bytes: &[u8]) {
        if let Ok(yaml) = occupancy::parse_yaml(&name("yaml"), &text(bytes)) {
            let (width, height) = (8, 8);
            let data = (0..width * height)
                .map(|i| {
                    if i % width == 0 || i % width == width - 1 || i / width == 0 || i / width == height - 1 {
                        100
                    } else {
                        0
                    }
                })
                .collect();
            let grid =
                occupancy::OccupancyGrid { width, height, resolution_m: yaml.resolution_m, origin: yaml.origin, data };
            build(&grid, yaml.free_thresh);
        }
    }

    pub(super) fn bag_metadata(bytes: &[u8]) {
        drop(sstg_ros::read::metadata_files(&name("yaml"), &text(bytes)));
    }

    pub(super) fn image(bytes: &[u8]) {
        drop(sstg_stages::ingest::compressed_size("jpeg", bytes));
        drop(sstg_stages::ingest::compressed_size("png", bytes));
    }

    pub(super) fn habitat(bytes: &[u8]) {
        if let Ok((layer, _)) = habitat::parse(&name("navmesh"), bytes)
            && layer.triangles.len() <= 4096
        {
            drop(sstg_nav::mesh::NavMesh::new(vec![layer], vec![]));
        }
    }

    pub(super) fn pipeline(bytes: &[u8]) {
        if let Ok(p) = crate::spec::Pipeline::parse(&text(bytes)) {
            drop(crate::dag::build(&p));
        }
    }

    pub(super) fn setting(bytes: &[u8]) {
        if let Ok(mut p) = crate::spec::Pipeline::parse(super::seeds::MINIVAL)
            && p.set(&text(bytes)).is_ok()
        {
            drop(crate::dag::build(&p));
        }
    }

    pub(super) fn replay(bytes: &[u8]) {
        drop(ReplayDetector::parse(&name("jsonl"), &text(bytes)));
    }

    pub(super) fn detector_answer(bytes: &[u8]) {
        let raw = text(bytes);
        drop(parser::parse(&raw));
        drop(local::parse_panorama(&raw));
        drop(local::parse_view(&raw, 1));
    }

    pub(super) fn http_request(bytes: &[u8]) {
        let limits = sstg_serve::http::Limits { body_bytes: 4096, ..sstg_serve::http::Limits::default() };
        for piece in [1, 7, 4096] {
            drop(sstg_serve::http::read_request(&mut sstg_serve::http::Bytes::new(bytes, piece), &limits));
        }
    }

    pub(super) fn serve_journal(bytes: &[u8]) {
        if let Ok((replay, _)) = sstg_serve::journal::replay(&name("journal"), bytes) {
            let mut state = sstg_serve::state::State::default();
            for r in &replay.records {
                if let Ok(event) = serde_json::from_slice::<sstg_serve::state::Event>(r) {
                    drop(state.apply(event));
                }
            }
        }
    }

    pub(super) fn arrival_views(bytes: &[u8]) {
        if let Ok(views) = serde_json::from_slice::<Vec<sstg_serve::views::ViewIn>>(bytes) {
            drop(sstg_serve::views::decode(&views));
        }
    }

    pub(super) fn verifier_answer(bytes: &[u8]) {
        drop(sstg_stages::verify::parse_answer(&text(bytes), "sofa"));
    }
}

mod seeds {
    use sstg_ros::bag::{BagWriter, Qos};
    use sstg_ros::msg::{self, Header, Message, Time};

    pub(super) const MINIVAL: &str = include_str!("../../../pipelines/minival.toml");
    const PAPER: &str = include_str!("../../../pipelines/paper.toml");

    fn header(ns: i64, frame: &str) -> Header {
        Header::new(Time::from_ns(ns), frame)
    }

    fn messages() -> (msg::TfMessage, msg::Image, msg::CameraInfo, msg::PoseStamped, msg::OccupancyGrid) {
        let tf = msg::TfMessage {
            transforms: vec![msg::TransformStamped {
                header: header(10, "map"),
                child_frame_id: "base_link".into(),
                transform: msg::Transform {
                    translation: msg::Vector3 { x: 1.0, y: 2.0, z: 0.0 },
                    rotation: msg::Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
                },
            }],
        };
        let image = msg::Image {
            header: header(10, "camera_color_optical_frame"),
            height: 2,
            width: 2,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 6,
            data: (0..12).collect(),
        };
        let info = msg::CameraInfo {
            header: header(10, "camera_color_optical_frame"),
            height: 2,
            width: 2,
            k: [1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0],
            ..Default::default()
        };
        let pose = msg::PoseStamped { header: header(10, "map"), ..Default::default() };
        let grid = msg::OccupancyGrid {
            header: header(10, "map"),
            info: msg::MapMetaData { resolution: 0.5, width: 3, height: 2, ..Default::default() },
            data: vec![0, 100, -1, 0, 0, 100],
        };
        (tf, image, info, pose, grid)
    }

    pub(super) fn cdr() -> Vec<Vec<u8>> {
        let (tf, image, info, pose, grid) = messages();
        vec![
            tf.encode(),
            image.encode(),
            info.encode(),
            pose.encode(),
            grid.encode(),
            msg::StringMsg { data: "{\"event\": \"goal\"}".into() }.encode(),
        ]
    }

    /// A small capture-like bag, read back as bytes (written to a temporary directory and removed).
    pub(super) fn mcap() -> Vec<Vec<u8>> {
        static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("sstg-fuzz-seed-{}-{n}", std::process::id()));
        let bytes = (|| -> sstg_ros::Result<Vec<u8>> {
            let (tf, image, info, pose, grid) = messages();
            let mut w = BagWriter::create_replacing(&dir)?;
            let t_tf = w.add_topic::<msg::TfMessage>("/tf", Qos::reliable_volatile())?;
            let t_img = w.add_topic::<msg::Image>("/camera/color/image_raw", Qos::reliable_volatile())?;
            let t_info = w.add_topic::<msg::CameraInfo>("/camera/color/camera_info", Qos::reliable_volatile())?;
            let t_node = w.add_topic::<msg::PoseStamped>("/survey/node", Qos::reliable_volatile())?;
            let t_map = w.add_topic::<msg::OccupancyGrid>("/map", Qos::reliable_volatile())?;
            for i in 0..3 {
                w.write(t_tf, 10 + i, &tf)?;
                w.write(t_img, 11 + i, &image)?;
                w.write(t_info, 11 + i, &info)?;
            }
            w.write(t_node, 20, &pose)?;
            w.write(t_map, 21, &grid)?;
            let out = w.finish()?;
            let files = sstg_ros::read::storage_files(&out)?;
            let file = files.first().cloned().unwrap_or_default();
            std::fs::read(&file).map_err(|source| {
                sstg_ros::Error::Io(sstg_core::fsx::FileError { action: "reading", path: file, source })
            })
        })();
        let _ = std::fs::remove_dir_all(&dir);
        match bytes {
            Ok(b) => vec![b],
            Err(e) => panic!("the MCAP seed could not be written: {e}"),
        }
    }

    pub(super) fn map_image() -> Vec<Vec<u8>> {
        let mut p5 = b"P5\n# a room\n6 6\n255\n".to_vec();
        let mut p2 = b"P2\n6 6\n255\n".to_vec();
        for y in 0..6 {
            for x in 0..6 {
                let v: u8 = if x == 0 || x == 5 || y == 0 || y == 5 { 0 } else { 254 };
                p5.push(v);
                p2.extend_from_slice(format!("{v} ").as_bytes());
            }
        }
        let p5_16 = {
            let mut b = b"P5 6 6 65535\n".to_vec();
            for i in 0..36u16 {
                b.extend_from_slice(&(i * 1800).to_be_bytes());
            }
            b
        };
        vec![p5, p2, p5_16, PNG.to_vec()]
    }

    /// A 6×6 greyscale PNG: a free room inside a wall.
    const PNG: [u8; 74] = [
        137, 80, 78, 71, 13, 10, 26, 10, 0, 0, 0, 13, 73, 72, 68, 82, 0, 0, 0, 6, 0, 0, 0, 6, 8, 0, 0, 0, 0, 197, 167,
        176, 148, 0, 0, 0, 17, 73, 68, 65, 84, 120, 218, 99, 96, 128, 130, 127, 64, 128, 139, 2, 3, 0, 77, 153, 15,
        225, 33, 73, 34, 54, 0, 0, 0, 0, 73, 69, 78, 68, 174, 66, 96, 130,
    ];

    pub(super) fn map_yaml() -> Vec<Vec<u8>> {
        [
            "image: map.pgm\nresolution: 0.5\norigin: [-1.0, -2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n\
             free_thresh: 0.196\nmode: trinary\n",
            "{image: m.pgm, resolution: 0.25, origin: [0, 0, 0.5], negate: true}\n",
            "# comment\nimage: \"map.png\"\nresolution: 1\norigin: [1, 2, 3]\nmode: scale\n",
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }

    /// What `BagWriter` writes, and a flow-style file of two storage files.
    pub(super) fn bag_metadata() -> Vec<Vec<u8>> {
        let dir = std::env::temp_dir().join(format!("sstg-fuzz-meta-{}", std::process::id()));
        let written = (|| -> sstg_ros::Result<Vec<u8>> {
            // Named `bag` whatever the temporary directory, so the seed is the same on every run.
            let mut w = BagWriter::create_replacing(&dir.join("bag"))?;
            let t = w.add_topic::<msg::PoseStamped>("/survey/node", Qos::reliable_volatile())?;
            w.write(t, 20, &msg::PoseStamped::default())?;
            let meta = w.finish()?.join("metadata.yaml");
            std::fs::read(&meta).map_err(|source| {
                sstg_ros::Error::Io(sstg_core::fsx::FileError { action: "reading", path: meta, source })
            })
        })();
        let _ = std::fs::remove_dir_all(&dir);
        let flow = b"{rosbag2_bagfile_information: {version: 8, relative_file_paths: [a_0.mcap, 'a_1.mcap']}}\n";
        match written {
            Ok(b) => vec![b, flow.to_vec()],
            Err(e) => panic!("the metadata.yaml seed could not be written: {e}"),
        }
    }

    /// Small JPEGs (baseline colour, progressive, greyscale) and PNGs (greyscale, colour with alpha).
    pub(super) fn image() -> Vec<Vec<u8>> {
        let rgb: Vec<u8> = (0..16 * 8 * 3).map(|i| (i * 37 % 251) as u8).collect();
        let jpeg = |progressive: bool, colour: jpeg_encoder::ColorType, data: &[u8]| {
            let mut out = Vec::new();
            let mut e = jpeg_encoder::Encoder::new(&mut out, 80);
            e.set_progressive(progressive);
            match e.encode(data, 16, 8, colour) {
                Ok(()) => out,
                Err(err) => panic!("the JPEG seed could not be encoded: {err}"),
            }
        };
        let rgba_png = {
            let mut out = Vec::new();
            let mut e = png::Encoder::new(&mut out, 4, 4);
            e.set_color(png::ColorType::Rgba);
            let written = e.write_header().and_then(|mut w| w.write_image_data(&[200; 64]));
            if let Err(err) = written {
                panic!("the PNG seed could not be encoded: {err}");
            }
            out
        };
        vec![
            jpeg(false, jpeg_encoder::ColorType::Rgb, &rgb),
            jpeg(true, jpeg_encoder::ColorType::Rgb, &rgb),
            jpeg(false, jpeg_encoder::ColorType::Luma, &rgb[..16 * 8]),
            PNG.to_vec(),
            rgba_png,
        ]
    }

    pub(super) fn habitat() -> Vec<Vec<u8>> {
        use sstg_nav::build::habitat::{encode_navmesh, encode_tile, example_ramp_tile};
        let tile = example_ramp_tile();
        let small = encode_tile(
            &[[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 0.0, 2.0], [0.0, 0.0, 2.0]],
            &[vec![0, 1, 2], vec![0, 2, 3]],
        );
        vec![encode_navmesh(1, std::slice::from_ref(&tile)), encode_navmesh(2, &[tile, small])]
    }

    pub(super) fn pipeline() -> Vec<Vec<u8>> {
        vec![MINIVAL.as_bytes().to_vec(), PAPER.as_bytes().to_vec()]
    }

    pub(super) fn setting() -> Vec<Vec<u8>> {
        [
            "fuse.cluster_radius_m=1.5",
            "ground.standoff_m=0.8",
            "world.preset=minival",
            "plan.k=3",
            "studies.seeds=3",
            "verify.rules=[\"paper\"]",
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }

    pub(super) fn replay() -> Vec<Vec<u8>> {
        vec![
            concat!(
                r#"{"scene_id": "s1", "node_id": 0, "model": "gpt-5.4", "prompt_version": "v1", "raw": "{\"detections\": []}", "latency_s": 1.5}"#,
                "\n",
                r#"{"scene_id": "s1", "node_id": 1, "error": "timeout"}"#,
                "\n\n",
                r#"{"scene_id": "s2", "node_id": 4294967295, "raw": null, "error": "429"}"#,
                "\n"
            )
            .as_bytes()
            .to_vec(),
        ]
    }

    pub(super) fn detector_answer() -> Vec<Vec<u8>> {
        [
            r#"{"detections": [{"view_index": 2, "category": "sofa", "bbox_norm": [0.1, 0.2, 0.5, 0.8], "confidence": 0.9}]}"#,
            "```json\n{\"detections\": [{\"view_index\": 0, \"category\": \"bed\", \"bbox_norm\": [100, 200, 900, 800], \"confidence\": 0.7}]}\n```",
            r#"[{"bbox_2d":[700,400,900,600],"label":"chair","confidence":0.8}, {"bbox_2d":[600,10,700,100],"label":"bed"}]"#,
            "I see a sofa.",
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }

    pub(super) fn verifier_answer() -> Vec<Vec<u8>> {
        [
            r#"{"target_category":"sofa","target_visible":true,"stop_geometry":"valid","view_index":0,"bbox_norm":[100,200,900,800],"confidence":0.94,"reason_code":"confirmed"}"#,
            r#"{"target_category":"chair","target_visible":false,"stop_geometry":"blocked","confidence":0.2}"#,
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }

    pub(super) fn http_request() -> Vec<Vec<u8>> {
        let body = r#"{"scene_id": "00800-sstg0", "start": {"x": 5.0, "y": 6.2, "yaw_deg": 90}, "text": "find the sofa", "k": 3}"#;
        vec![
            format!(
                "POST /v1/requests HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nContent-Type: application/json\r\n\
                 Content-Length: {}\r\n\r\n{body}",
                body.len()
            )
            .into_bytes(),
            b"GET /v1/requests?scene_id=00800-sstg0&status=navigating&limit=20 HTTP/1.1\r\nHost: x\r\n\
              Authorization: Bearer abc\r\n\r\n"
                .to_vec(),
            b"GET /v1/scenes/00800-sstg0/map?format=png HTTP/1.0\r\n\r\n".to_vec(),
        ]
    }

    pub(super) fn serve_journal() -> Vec<Vec<u8>> {
        let goal = r#"{"rank": 1, "layer": "H^F", "x": 1.5, "y": 2.0, "z": 0.0, "yaw_deg": 90.0, "score": 0.9, "support": 3, "leg_m": 4.2, "candidate_id": 7, "cluster_id": 0}"#;
        let request = format!(
            r#"{{"event": "request", "record": {{"id": "r000001", "scene_id": "s", "text": "find the sofa", "category": "sofa", "policy": "fusion_aware", "k": 3, "separation_m": 2.0, "start": {{"x": 0.0, "y": 0.0}}, "goals": [{goal}], "legs": [{{"goal": {goal}, "arrival": null}}], "status": "navigating", "created_ms": 1}}}}"#
        );
        let arrival = format!(
            r#"{{"event": "arrival", "id": "r000001", "leg": 0, "arrival": {{"pose": {{"x": 1.5, "y": 2.0}}, "accepted": false, "decided_by": "client", "at_ms": 2}}, "next": {goal}}}"#
        );
        let mut journal = sstg_serve::journal::MAGIC.to_vec();
        journal.extend(sstg_serve::journal::record(request.as_bytes()));
        journal.extend(sstg_serve::journal::record(arrival.as_bytes()));
        vec![journal]
    }

    pub(super) fn arrival_views() -> Vec<Vec<u8>> {
        let mut depth = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut depth, 4, 3);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Sixteen);
            if let Ok(mut w) = enc.write_header() {
                let data: Vec<u8> = (0..12u16).flat_map(|i| (1000 + i * 10).to_be_bytes()).collect();
                drop(w.write_image_data(&data));
            }
        }
        let colour = sstg_stages::chat::base64(&[0xFF, 0xD8, 0xFF, 0xE0, 0, 16, b'J', b'F', b'I', b'F']);
        let view = serde_json::json!({"colour": colour, "depth": sstg_stages::chat::base64(&depth),
                                      "intrinsics": {"fx": 320, "fy": 320, "cx": 2, "cy": 1.5}});
        vec![serde_json::json!([view, view, view, view]).to_string().into_bytes()]
    }
}
