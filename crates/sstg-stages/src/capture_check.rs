//! `sstg capture check`: what a recording holds, whether ingest can map it, and the `--set` lines that would
//! fix a naming difference.
//!
//! It reads the recording once (as ingest does, damage included) and reports: per topic its type, count, rate,
//! encodings and frames; the transform tree and the two chains ingest looks up (map → base, map → the camera's
//! optical frame), naming the missing link; `CameraInfo` sanity (focal length, size against the images); depth
//! units (a 16UC1 capture whose values look like metres, a 32FC1 one that looks like millimetres); stamp
//! problems (colour images with no transform at their stamp, depth images with no colour partner); and, when
//! the navigable space is known, what ingest itself keeps and refuses.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fmt::Write as _;
use std::path::Path;

use sstg_core::tf::TfBuffer;
use sstg_ros::msg::{CameraInfo, CompressedImage, Image, Message, PoseStamped, TfMessage};
use sstg_ros::read::{RawMessage, read_recording_each};

use crate::error::Result;
use crate::ingest::{self, Capture, FrameSink, Params, Topics};
use crate::navspace::NavSpace;
use crate::trajectory::NodeSource;

/// One topic of the recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopicSummary {
    /// Topic name.
    pub topic: String,
    /// Message type.
    pub type_name: String,
    /// Messages.
    pub messages: u64,
    /// Messages per second over the span of receive times (none with fewer than two).
    pub rate_hz: Option<f64>,
    /// Image encodings seen.
    pub encodings: BTreeSet<String>,
    /// Header frames seen.
    pub frames: BTreeSet<String>,
}

/// One parent → child link of the transform tree.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct TfLink {
    /// Parent frame.
    pub parent: String,
    /// Child frame.
    pub child: String,
    /// Whether it came from the static topic.
    pub is_static: bool,
    /// Transforms recorded on it.
    pub count: u64,
}

/// Everything `sstg capture check` says.
#[derive(Debug, Clone, Default)]
pub struct Check {
    /// Topics in declaration order.
    pub topics: Vec<TopicSummary>,
    /// The transform tree.
    pub tf: Vec<TfLink>,
    /// One line per chain ingest needs: found (with its frames) or which link is missing.
    pub chains: Vec<String>,
    /// Observations that are not problems (rates, units that look right, what ingest kept).
    pub notes: Vec<String>,
    /// What would stop ingest or make it drop views.
    pub problems: Vec<String>,
    /// `--set KEY=VALUE` settings of the ingest stage that would fix a naming difference.
    pub suggestions: Vec<String>,
    /// Nodes and views ingest keeps (when it ran: the navigable space was known).
    pub kept: Option<(usize, usize)>,
}

impl Check {
    /// Whether ingest would succeed: no problem found.
    pub fn ok(&self) -> bool {
        self.problems.is_empty()
    }
}

fn strip(frame: &str) -> String {
    ingest::strip(frame).to_owned()
}

/// What is read while the recording streams past.
#[derive(Default)]
struct Seen {
    stamps: BTreeMap<String, (u64, u64)>,
    encodings: BTreeMap<String, BTreeSet<String>>,
    frames: BTreeMap<String, BTreeSet<String>>,
    links: BTreeMap<(String, String, bool), u64>,
    colour: Vec<(i64, String, u32, u32)>,
    depth: Vec<i64>,
    depth_samples: Vec<(String, f64)>,
    /// Depth images with no valid pixel at all (every value 0 or not finite).
    depth_empty: usize,
    info: Option<CameraInfo>,
}

impl Seen {
    fn take(&mut self, m: &RawMessage, t: &Topics, tf: &mut TfBuffer) {
        let span = self.stamps.entry(m.topic.clone()).or_insert((m.log_time_ns, m.log_time_ns));
        span.0 = span.0.min(m.log_time_ns);
        span.1 = span.1.max(m.log_time_ns);
        let mut frame = |f: &str| {
            self.frames.entry(m.topic.clone()).or_default().insert(strip(f));
        };
        match m.type_name.as_str() {
            TfMessage::TYPE => {
                let is_static = m.topic == t.tf_static;
                for ts in TfMessage::decode(&m.data).map(|x| x.transforms).unwrap_or_default() {
                    let (parent, child) = (strip(&ts.header.frame_id), strip(&ts.child_frame_id));
                    *self.links.entry((parent.clone(), child.clone(), is_static)).or_default() += 1;
                    tf.insert(&parent, &child, ts.header.stamp.to_ns(), ingest::isometry(&ts.transform), is_static);
                }
            }
            Image::TYPE => {
                let Ok(img) = Image::decode(&m.data) else { return };
                frame(&img.header.frame_id);
                self.encodings.entry(m.topic.clone()).or_default().insert(img.encoding.clone());
                if m.topic == t.rgb {
                    self.colour.push((img.header.stamp.to_ns(), strip(&img.header.frame_id), img.width, img.height));
                } else if m.topic == t.depth {
                    self.depth.push(img.header.stamp.to_ns());
                    self.depth_empty += usize::from(!has_valid_depth(&img));
                    if self.depth_samples.len() < 5
                        && let Some(median) = median_depth(&img)
                    {
                        self.depth_samples.push((img.encoding.clone(), median));
                    }
                }
            }
            CompressedImage::TYPE => {
                let Ok(img) = CompressedImage::decode(&m.data) else { return };
                frame(&img.header.frame_id);
                self.encodings.entry(m.topic.clone()).or_default().insert(img.format.clone());
                if m.topic == t.rgb_compressed {
                    self.colour.push((img.header.stamp.to_ns(), strip(&img.header.frame_id), 0, 0));
                }
            }
            CameraInfo::TYPE => {
                let Ok(info) = CameraInfo::decode(&m.data) else { return };
                frame(&info.header.frame_id);
                if m.topic == t.camera_info && self.info.is_none() {
                    self.info = Some(info);
                }
            }
            PoseStamped::TYPE => {
                if let Ok(p) = PoseStamped::decode(&m.data) {
                    frame(&p.header.frame_id);
                }
            }
            _ => {}
        }
    }
}

/// Whether a depth image has a valid pixel (a non-zero 16-bit value, a finite positive float), looked for until
/// the first: one read of a few bytes for any working camera.
fn has_valid_depth(img: &Image) -> bool {
    match img.encoding.as_str() {
        "16UC1" | "mono16" => img.data.chunks_exact(2).any(|b| b != [0, 0]),
        "32FC1" => img.data.chunks_exact(4).any(|b| {
            let v = if img.is_bigendian != 0 {
                f32::from_be_bytes([b[0], b[1], b[2], b[3]])
            } else {
                f32::from_le_bytes([b[0], b[1], b[2], b[3]])
            };
            v.is_finite() && v > 0.0
        }),
        // Another encoding is named elsewhere; it is not counted as empty here.
        _ => true,
    }
}

/// The median of a depth image's valid values, in its own unit.
fn median_depth(img: &Image) -> Option<f64> {
    let mut values: Vec<f64> = match img.encoding.as_str() {
        "16UC1" | "mono16" => img
            .data
            .chunks_exact(2)
            .map(|b| {
                f64::from(if img.is_bigendian != 0 {
                    u16::from_be_bytes([b[0], b[1]])
                } else {
                    u16::from_le_bytes([b[0], b[1]])
                })
            })
            .filter(|v| *v > 0.0)
            .collect(),
        "32FC1" => img
            .data
            .chunks_exact(4)
            .map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])))
            .filter(|v| v.is_finite() && *v > 0.0)
            .collect(),
        _ => return None,
    };
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    Some(values[values.len() / 2])
}

/// Frames joined to `from` by transforms (either direction), with the path to each.
fn reachable(links: &[TfLink], from: &str) -> BTreeMap<String, Vec<String>> {
    let mut adj: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for l in links {
        adj.entry(&l.parent).or_default().push(&l.child);
        adj.entry(&l.child).or_default().push(&l.parent);
    }
    let mut paths = BTreeMap::from([(from.to_owned(), vec![from.to_owned()])]);
    let mut queue = VecDeque::from([from.to_owned()]);
    while let Some(f) = queue.pop_front() {
        let here = paths[&f].clone();
        for next in adj.get(f.as_str()).into_iter().flatten() {
            if !paths.contains_key(*next) {
                let mut p = here.clone();
                p.push((*next).to_owned());
                paths.insert((*next).to_owned(), p);
                queue.push_back((*next).to_owned());
            }
        }
    }
    paths
}

/// The chain `from → to`, or a line naming the missing link and a suggestion when a likely frame exists.
fn chain(links: &[TfLink], from: &str, to: &str, setting: &str, check: &mut Check) {
    let near = reachable(links, from);
    if let Some(path) = near.get(to) {
        check.chains.push(format!("{from} -> {to}: {}", path.join(" -> ")));
        return;
    }
    let all: BTreeSet<&str> = links.iter().flat_map(|l| [l.parent.as_str(), l.child.as_str()]).collect();
    let other = reachable(links, to);
    let mut line = format!("{from} -> {to}: missing");
    if !all.contains(from) {
        let _ = write!(line, "; no transform names frame {from}");
    }
    if !all.contains(to) {
        let _ = write!(line, "; no transform names frame {to}");
    }
    if all.contains(from) && all.contains(to) {
        let a: Vec<&String> = near.keys().collect();
        let b: Vec<&String> = other.keys().collect();
        let _ = write!(
            line,
            "; {from} reaches {a:?} and {to} reaches {b:?}: a transform between these two groups is missing"
        );
    }
    check.chains.push(line.clone());
    check.problems.push(format!("transform chain {line}"));
    // A frame that is connected to `from` and named like the missing one (base_footprint for base_link).
    if !all.contains(to) && !setting.is_empty() {
        let stem = to.split('_').next().unwrap_or(to);
        if let Some(f) = near.keys().find(|f| f.as_str() != from && f.starts_with(stem)) {
            check.suggestions.push(format!("{setting}={f}"));
        }
    }
}

/// Suggests the busiest channel of `type_name` that `fits`, for a topic the recording does not have; whether
/// one was found.
fn suggest_topic(
    check: &mut Check,
    key: &str,
    wanted: &str,
    type_name: &str,
    fits: impl Fn(&TopicSummary) -> bool,
) -> bool {
    if check.topics.iter().any(|t| t.topic == wanted && t.messages > 0) {
        return false;
    }
    let best = check.topics.iter().filter(|t| t.type_name == type_name && fits(t)).max_by_key(|t| t.messages);
    if let Some(t) = best {
        let line = format!("topics.{key}={}", t.topic);
        check.suggestions.push(line);
        return true;
    }
    false
}

/// Checks the recording at `path` against ingest's `params`. With `space` (or a `/map` in the capture), ingest
/// itself runs on it in memory and what it keeps and refuses is reported too.
pub fn check(path: &Path, params: &Params, space: Option<&NavSpace>) -> Result<Check> {
    let t = &params.topics;
    let mut tf = TfBuffer::new(params.tf_tolerance_ns);
    let mut seen = Seen::default();
    // Streamed: each message is looked at and let go, so the check holds what it counts, never the recording.
    let rec = read_recording_each(path, &mut |m| seen.take(&m, t, &mut tf))?;
    let mut c = Check::default();
    c.problems.extend(rec.problems.iter().map(ToString::to_string));
    for ch in &rec.channels {
        let (first, last) = seen.stamps.get(&ch.topic).copied().unwrap_or_default();
        let rate_hz =
            (ch.messages > 1 && last > first).then(|| (ch.messages - 1) as f64 / ((last - first) as f64 * 1e-9));
        c.topics.push(TopicSummary {
            topic: ch.topic.clone(),
            type_name: ch.type_name.clone(),
            messages: ch.messages,
            rate_hz,
            encodings: seen.encodings.remove(&ch.topic).unwrap_or_default(),
            frames: seen.frames.remove(&ch.topic).unwrap_or_default(),
        });
    }
    c.tf = seen
        .links
        .iter()
        .map(|((p, ch, s), n)| TfLink { parent: p.clone(), child: ch.clone(), is_static: *s, count: *n })
        .collect();
    tree(&mut c);

    topics(&mut c, params, &seen);
    chains(&mut c, params, &seen, &tf);
    camera(&mut c, params, &seen);
    kept(&mut c, path, params, space);
    c.suggestions.sort();
    c.suggestions.dedup();
    Ok(c)
}

/// The transform tree's faults, as tf2 warns of them: a frame with two parents (tf2 re-parents it, so every
/// lookup through it changes) and cycles.
fn tree(c: &mut Check) {
    let mut parents: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for l in &c.tf {
        parents.entry(l.child.as_str()).or_default().insert(l.parent.as_str());
    }
    let mut problems = Vec::new();
    for (child, ps) in &parents {
        if ps.len() > 1 {
            let list: Vec<&str> = ps.iter().copied().collect();
            problems.push(format!(
                "frame {child} has {} parents ({}): tf2 re-parents it with each transform, so every lookup through \
                 it changes",
                ps.len(),
                list.join(", ")
            ));
        }
    }
    // A cycle: walking up from a frame, by any of its parents, comes back to it.
    let mut cyclic = BTreeSet::new();
    for start in parents.keys() {
        let (mut stack, mut seen) = (vec![*start], BTreeSet::new());
        while let Some(at) = stack.pop() {
            for p in parents.get(at).into_iter().flatten() {
                if p == start {
                    cyclic.insert(*start);
                } else if seen.insert(*p) {
                    stack.push(p);
                }
            }
        }
    }
    if !cyclic.is_empty() {
        let list: Vec<&str> = cyclic.into_iter().collect();
        problems.push(format!("the transforms form a cycle through {}", list.join(", ")));
    }
    c.problems.extend(problems);
}

/// The topics ingest reads, and the channel that would do when a name differs.
fn topics(c: &mut Check, params: &Params, seen: &Seen) {
    let t = &params.topics;
    // Topics: what ingest reads, and the channel that would do when a name differs.
    let is_colour = |s: &TopicSummary| s.encodings.iter().any(|e| matches!(e.as_str(), "rgb8" | "bgr8"));
    let is_depth = |s: &TopicSummary| s.encodings.iter().any(|e| matches!(e.as_str(), "16UC1" | "mono16" | "32FC1"));
    let present: BTreeSet<String> = c.topics.iter().filter(|s| s.messages > 0).map(|s| s.topic.clone()).collect();
    let has = |topic: &str| present.contains(topic);
    if !has(&t.rgb) && !has(&t.rgb_compressed) {
        c.problems.push(format!("no colour images on {} or {}", t.rgb, t.rgb_compressed));
        if !suggest_topic(c, "rgb", &t.rgb, Image::TYPE, is_colour) {
            suggest_topic(c, "rgb_compressed", &t.rgb_compressed, CompressedImage::TYPE, |_| true);
        }
    }
    let by_topic = params.nodes == NodeSource::Topic;
    for (key, topic, ty) in [
        ("depth", &t.depth, Image::TYPE),
        ("camera_info", &t.camera_info, CameraInfo::TYPE),
        ("node", &t.node, PoseStamped::TYPE),
    ] {
        if key == "node" && !by_topic {
            continue;
        }
        if !has(topic) {
            c.problems.push(format!("no {ty} messages on {topic} (ingest's topics.{key})"));
            match key {
                "depth" => {
                    suggest_topic(c, key, topic, ty, is_depth);
                }
                "camera_info" => {
                    // The colour camera's info: the one whose frame matches the colour images'.
                    let colour_frames: BTreeSet<String> = seen.colour.iter().map(|x| x.1.clone()).collect();
                    let same_frame = |s: &TopicSummary| s.frames.iter().any(|f| colour_frames.contains(f));
                    if !suggest_topic(c, key, topic, ty, same_frame) {
                        suggest_topic(c, key, topic, ty, |_| true);
                    }
                }
                _ => {
                    // No pose topic to remap to: the nodes can come from the map -> base track instead.
                    if !suggest_topic(c, key, topic, ty, |_| true) {
                        c.suggestions.push("nodes=trajectory".into());
                    }
                }
            }
        }
    }
    if !has(&t.tf) && !has(&t.tf_static) {
        c.problems.push(format!("no transforms on {} or {}", t.tf, t.tf_static));
    }
    let cameras =
        c.topics.iter().filter(|s| s.type_name == Image::TYPE || s.type_name == CompressedImage::TYPE).count();
    if cameras == 0 {
        c.problems
            .push("the recording has no camera topics (sensor_msgs/Image or CompressedImage): nothing to map".into());
    }
}

/// The transform chains ingest looks up, and every colour image placed at its stamp.
fn chains(c: &mut Check, params: &Params, seen: &Seen, tf: &TfBuffer) {
    // The transform chains ingest looks up.
    // The optical frame: as configured, else the colour images' (those of another colour topic when the
    // configured one is empty, so the chain is checked before the topic is remapped).
    let colour_elsewhere = || {
        c.topics
            .iter()
            .find(|s| s.encodings.iter().any(|e| matches!(e.as_str(), "rgb8" | "bgr8" | "jpeg" | "png")))
            .and_then(|s| s.frames.first().cloned())
    };
    let optical = if params.optical_frame.is_empty() {
        seen.colour.first().map(|x| x.1.clone()).or_else(colour_elsewhere)
    } else {
        Some(params.optical_frame.clone())
    };
    chain(&c.tf.clone(), &params.map_frame, &params.base_frame, "base_frame", c);
    if let Some(optical) = &optical {
        chain(&c.tf.clone(), &params.map_frame, optical, "", c);
        // Every colour image needs map -> optical at its stamp.
        let unplaced: Vec<i64> =
            seen.colour.iter().filter(|x| tf.lookup(&params.map_frame, optical, x.0).is_err()).map(|x| x.0).collect();
        if let Some(first) = unplaced.first() {
            c.problems.push(format!(
                "{} of {} colour images have no {} -> {optical} transform within {} ms of their stamp (first at {:.3} s)",
                unplaced.len(),
                seen.colour.len(),
                params.map_frame,
                params.tf_tolerance_ns / 1_000_000,
                *first as f64 * 1e-9
            ));
        }
    }
}

/// Depth partners and units, and the intrinsics.
fn camera(c: &mut Check, params: &Params, seen: &Seen) {
    let t = &params.topics;
    // Depth images need a colour partner.
    let colour_stamps: BTreeSet<i64> = seen.colour.iter().map(|x| x.0).collect();
    let tol = params.pair_tolerance_ns;
    let lonely = seen.depth.iter().filter(|s| colour_stamps.range(*s - tol..=*s + tol).next().is_none()).count();
    if lonely > 0 {
        c.problems.push(format!(
            "{lonely} of {} depth images have no colour image within {} ms",
            seen.depth.len(),
            tol / 1_000_000
        ));
    }
    // Depth with nothing in it: a camera that streamed zeros (a cable, an exposure, a disabled emitter).
    if !seen.depth.is_empty() && seen.depth_empty == seen.depth.len() {
        c.problems.push(format!(
            "none of the {} depth images on {} has a valid pixel (every value 0 or not finite): grounding needs depth",
            seen.depth.len(),
            t.depth
        ));
    } else if seen.depth_empty > 0 {
        c.notes.push(format!(
            "{} of {} depth images on {} have no valid pixel; their views will give no candidates",
            seen.depth_empty,
            seen.depth.len(),
            t.depth
        ));
    }
    // Depth units.
    for (encoding, median) in seen.depth_samples.iter().take(1) {
        match encoding.as_str() {
            "16UC1" | "mono16" if *median < 20.0 => c.problems.push(format!(
                "depth is {encoding} (millimetres by convention) but its median value is {median}: these look like \
                 metres; write millimetres, or 32FC1 metres"
            )),
            "32FC1" if *median > 100.0 => c.problems.push(format!(
                "depth is 32FC1 (metres by convention) but its median value is {median}: these look like millimetres"
            )),
            _ => c.notes.push(format!("depth {encoding}: median {median} (plausible units)")),
        }
    }
    // Intrinsics.
    if let Some(info) = &seen.info {
        let (fx, fy) = (info.k[0], info.k[4]);
        if !((1.0..=1e7).contains(&fx) && (1.0..=1e7).contains(&fy)) {
            c.problems.push(format!("{}: focal length fx {fx}, fy {fy}; expected 1 to 10^7 pixels", t.camera_info));
        }
        if let Some((_, _, w, h)) = seen.colour.iter().find(|x| x.2 > 0)
            && (info.width, info.height) != (*w, *h)
        {
            c.problems.push(format!(
                "{} is {}x{} but the colour images are {w}x{h}; expected the colour camera's info",
                t.camera_info, info.width, info.height
            ));
        }
    }
}

/// What ingest itself keeps and refuses, when the navigable space is known (given, or the capture's /map).
fn kept(c: &mut Check, path: &Path, params: &Params, space: Option<&NavSpace>) {
    // What ingest keeps.
    let recorded = c.topics.iter().any(|s| s.topic == ingest::topics::MAP);
    let own = recorded.then(|| NavSpace::new(crate::navspace::NavSource::Capture(path.to_path_buf())));
    match space.or(own.as_ref()) {
        Some(space) => {
            let capture = Capture { scene_id: "capture", scene_index: 0, path };
            // Streamed as the stage streams: each batch of frames is counted and let go.
            match ingest::run_streaming(&[capture], space, params, &|_| Ok(Box::new(Discard) as Box<dyn FrameSink>)) {
                Ok(out) => {
                    c.kept = Some((out.nodes.len(), out.views.len()));
                    for r in &out.reports {
                        for p in &r.problems {
                            if !c.problems.contains(p) {
                                c.problems.push(format!("ingest: {p}"));
                            }
                        }
                    }
                }
                Err(e) => c.problems.push(format!("ingest: {e}")),
            }
        }
        None => c.notes.push(
            "the capture has no /map and no --nav was given: what ingest keeps is not checked (give --nav)".into(),
        ),
    }
}

/// The frames ingest would write, decoded and let go.
struct Discard;

impl FrameSink for Discard {
    fn push(&mut self, _: Vec<sstg_tables::frames::FrameRow>) -> Result<()> {
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        Ok(())
    }
}
