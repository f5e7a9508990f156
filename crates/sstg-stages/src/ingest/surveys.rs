//! Several surveys of one scene: the first read of each recording, their order by stamp, the same-house check,
//! and the merge into one scene.

use std::path::Path;

use sstg_ros::read::read_recording_each;

use super::accumulate::Accumulator;
use super::decode::stamp_text;
use super::frames::{FrameRef, fill_frames};
use super::{Capture, OpenSink, Output, Params, topics};
use crate::error::{Error, Result};
use crate::navspace::NavSpace;

/// One recording's first read: everything but the pixels.
pub(super) struct FirstRead {
    pub(super) out: Output,
    pub(super) refs: Vec<FrameRef>,
    pub(super) compressed: bool,
    pub(super) map: Option<Vec<u8>>,
    pub(super) path: std::path::PathBuf,
}

impl FirstRead {
    /// The first and last view stamps (`None` without views).
    pub(super) fn span(&self) -> Option<(i64, i64)> {
        let stamps = self.out.views.iter().map(|v| v.stamp_ns);
        Some((stamps.clone().min()?, stamps.max()?))
    }
}

/// The first read of one recording: it keeps everything but the pixels and decides every node, view and
/// pairing ([`fill_frames`] takes the pixels in a second read).
pub(super) fn first_read(capture: &Capture<'_>, space: &NavSpace, params: &Params) -> Result<FirstRead> {
    let mut acc = Accumulator::new(capture.scene_id, params);
    // Messages are taken as they are read, so the recording is never held whole; the reader's problems (found
    // as it reads) come first in the report, as they did when the whole recording was read first.
    let mut messages = 0;
    let rec = read_recording_each(capture.path, &mut |m| {
        messages += 1;
        acc.feed(&m);
    })?;
    acc.report.messages = messages;
    acc.report.problems.splice(0..0, rec.problems.iter().map(ToString::to_string));
    let map = acc.map.take();
    let (out, refs, compressed) = acc.finish(capture, space)?;
    Ok(FirstRead { out, refs, compressed, map, path: capture.path.to_path_buf() })
}

/// The surveys of one scene (one recording each), read twice: the first read of every recording decides the
/// order (by stamp: a later survey's views all come after the earlier one's; overlapping surveys are refused)
/// and checks that each later survey maps the same house as the first (their `/map`s agree); then each
/// survey's views get its epoch, its nodes are numbered after the earlier surveys', and the second reads take
/// the pixels, survey after survey, into the scene's one sink.
pub(super) fn surveys(
    captures: &[&Capture<'_>],
    space: &NavSpace,
    params: &Params,
    open: &OpenSink<'_>,
) -> Result<Output> {
    let mut reads = captures.iter().map(|c| first_read(c, space, params)).collect::<Result<Vec<_>>>()?;
    let scene = captures[0].scene_id;
    if reads.len() > 1 {
        reads.sort_by_key(|r| r.span().map_or(i64::MAX, |s| s.0));
        for w in reads.windows(2) {
            if let (Some(a), Some(b)) = (w[0].span(), w[1].span())
                && b.0 <= a.1
            {
                return Err(Error::BadInput(format!(
                    "scene {scene}: the surveys {} (views {} to {}) and {} (views {} to {}) overlap in time; each \
                     survey of a scene must come after the one before it (its first view later than the other's \
                     last), which is how the surveys are ordered into epochs",
                    w[0].path.display(),
                    stamp_text(a.0),
                    stamp_text(a.1),
                    w[1].path.display(),
                    stamp_text(b.0),
                    stamp_text(b.1),
                )));
            }
        }
        for r in &reads[1..] {
            same_house(scene, &reads[0], r)?;
        }
    }
    let mut sink = if params.keep_frames { Some(open(scene)?) } else { None };
    let (mut out, mut offset, several) = (Output::default(), 0u32, reads.len() > 1);
    for (e, r) in reads.into_iter().enumerate() {
        let FirstRead { out: mut o, refs, compressed, path, .. } = r;
        let epoch = e as u32 + 1;
        let count = o.nodes.iter().map(|n| n.node_id + 1).max().unwrap_or(0);
        for n in &mut o.nodes {
            n.node_id += offset;
        }
        for v in &mut o.views {
            v.node_id += offset;
            v.epoch = epoch;
        }
        let mut stubs = std::mem::take(&mut o.frames);
        for f in &mut stubs {
            f.node_id += offset;
        }
        if let Some(sink) = sink.as_mut() {
            fill_frames(&path, params, compressed, stubs, &refs, sink.as_mut())?;
        }
        if several {
            for rep in &mut o.reports {
                rep.scene_id = format!("{scene} survey {epoch} ({}, nodes {offset}..)", path.display());
            }
        }
        if out.scenes.is_empty() {
            out.scenes = o.scenes;
        }
        out.nodes.extend(o.nodes);
        out.views.extend(o.views);
        out.reports.extend(o.reports);
        offset += count;
    }
    if let Some(sink) = sink {
        sink.finish()?;
    }
    Ok(out)
}

/// The least share of free cells two surveys' `/map`s must have in common (intersection over union) to be of
/// one house: furniture moved between surveys changes a few per cent; another floor plan most.
pub const SAME_HOUSE_IOU: f64 = 0.5;

/// Refuses `later` as a re-survey of `first` when their `/map`s show different floor plans.
pub(super) fn same_house(scene: &str, first: &FirstRead, later: &FirstRead) -> Result<()> {
    use sstg_ros::msg::{Message as _, OccupancyGrid};
    let (Some(a), Some(b)) = (&first.map, &later.map) else { return Ok(()) };
    let decode = |bytes: &[u8], path: &Path| {
        OccupancyGrid::decode(bytes).map_err(|e| Error::BadFile {
            path: path.to_path_buf(),
            problem: format!("{}: cannot decode: {e}", topics::MAP),
        })
    };
    let (a, b) = (decode(a, &first.path)?, decode(b, &later.path)?);
    let iou = free_iou(&a, &b);
    if iou < SAME_HOUSE_IOU {
        return Err(Error::BadInput(format!(
            "scene {scene}: {} is not a survey of the house {} surveyed: their {} maps share {:.0} % of their free \
             space (at least {:.0} % expected of one floor plan); give each house's surveys under its own scene",
            later.path.display(),
            first.path.display(),
            topics::MAP,
            100.0 * iou,
            100.0 * SAME_HOUSE_IOU,
        )));
    }
    Ok(())
}

/// Intersection over union of two occupancy grids' free cells (value 0), each cell of `b` looked up in `a` by its
/// centre in the map frame.
pub(super) fn free_iou(a: &sstg_ros::msg::OccupancyGrid, b: &sstg_ros::msg::OccupancyGrid) -> f64 {
    let frame = |g: &sstg_ros::msg::OccupancyGrid| {
        let q = &g.info.origin.orientation;
        let yaw = (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
        (g.info.origin.position.x, g.info.origin.position.y, yaw, f64::from(g.info.resolution))
    };
    let (ax, ay, ayaw, ares) = frame(a);
    let (bx, by, byaw, bres) = frame(b);
    let (aw, ah) = (a.info.width as usize, a.info.height as usize);
    let free = |g: &sstg_ros::msg::OccupancyGrid, i: usize| g.data.get(i).is_some_and(|v| *v == 0);
    let count_a = (0..aw * ah).filter(|&i| free(a, i)).count();
    let (mut both, mut count_b) = (0usize, 0usize);
    for row in 0..b.info.height as usize {
        for col in 0..b.info.width as usize {
            if !free(b, row * b.info.width as usize + col) {
                continue;
            }
            count_b += 1;
            let (u, v) = ((col as f64 + 0.5) * bres, (row as f64 + 0.5) * bres);
            let (x, y) = (bx + u * byaw.cos() - v * byaw.sin(), by + u * byaw.sin() + v * byaw.cos());
            let (dx, dy) = (x - ax, y - ay);
            let (u, v) = (dx * ayaw.cos() + dy * ayaw.sin(), -dx * ayaw.sin() + dy * ayaw.cos());
            let (c, r) = ((u / ares).floor(), (v / ares).floor());
            if c >= 0.0 && r >= 0.0 && (c as usize) < aw && (r as usize) < ah && free(a, r as usize * aw + c as usize) {
                both += 1;
            }
        }
    }
    let union = count_a + count_b - both;
    if union == 0 { 1.0 } else { both as f64 / union as f64 }
}
