//! The second read: the frames' pixels, found by stamp and occurrence, handed to a sink in key order.

use std::collections::BTreeMap;
use std::path::Path;

use sstg_ros::msg::{CompressedImage, Image, Message};
use sstg_ros::read::read_recording_each;
use sstg_tables::frames::FrameRow;

use super::decode::{compressed_colour, depth_image, header_stamp, raw_colour};
use super::{FrameSink, Params, poisoned};
use crate::error::{Error, Result};

/// A sink that writes a scene's partition of `frames` as the frames come (the stage).
pub(super) struct Partition<'a> {
    pub(super) part: sstg_tables::io::PartitionStream<FrameRow>,
    pub(super) rows: &'a std::sync::atomic::AtomicUsize,
}

impl FrameSink for Partition<'_> {
    fn push(&mut self, frames: Vec<FrameRow>) -> Result<()> {
        self.part.push(&frames)?;
        self.rows.fetch_add(frames.len(), std::sync::atomic::Ordering::Relaxed);
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        Ok(self.part.finish()?)
    }
}

/// A sink that keeps the frames (for [`run`]).
pub(super) struct Keep<'a>(pub(super) &'a std::sync::Mutex<Vec<FrameRow>>);

impl FrameSink for Keep<'_> {
    fn push(&mut self, frames: Vec<FrameRow>) -> Result<()> {
        self.0.lock().map_err(|_| poisoned())?.extend(frames);
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        Ok(())
    }
}

/// Where a frame's images are in the recording: the colour message and the depth message, each by header
/// stamp and occurrence (the second read finds them by these).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(super) struct FrameRef {
    pub(super) colour: (i64, usize),
    pub(super) depth: (i64, usize),
}

/// Bytes of frames handed to a sink at once (each batch is a row group of `frames`).
pub(super) const FRAME_BATCH_BYTES: usize = 32 << 20;

/// The second read: fills `stubs` (frames without pixels, in any order) with their colour and depth images,
/// found by stamp and occurrence (`refs`, one per stub), and hands them to `sink` in key order. Memory holds only
/// the images whose partner or predecessor in key order has not streamed past yet, and one batch.
pub(super) fn fill_frames(
    path: &Path,
    params: &Params,
    compressed: bool,
    mut stubs: Vec<FrameRow>,
    refs: &[FrameRef],
    sink: &mut dyn FrameSink,
) -> Result<()> {
    use std::collections::HashMap;
    let t = &params.topics;
    let colour_topic = if compressed { t.rgb_compressed.as_str() } else { t.rgb.as_str() };
    let colour_type = if compressed { CompressedImage::TYPE } else { Image::TYPE };
    // Emission order: by key.
    let mut order: Vec<usize> = (0..stubs.len()).collect();
    order.sort_by_key(|&i| (stubs[i].node_id, stubs[i].view_index));
    let mut position = vec![0; stubs.len()];
    for (p, &i) in order.iter().enumerate() {
        position[i] = p;
    }
    let mut need_colour: HashMap<(i64, usize), usize> = HashMap::new();
    let mut need_depth: HashMap<(i64, usize), Vec<usize>> = HashMap::new();
    for (i, r) in refs.iter().enumerate() {
        need_colour.insert(r.colour, i);
        need_depth.entry(r.depth).or_default().push(i);
    }
    let depth_stamps: std::collections::HashSet<i64> = need_depth.keys().map(|k| k.0).collect();
    let (mut colour_seen, mut depth_seen) = (HashMap::<i64, usize>::new(), HashMap::<i64, usize>::new());
    let mut missing: Vec<u8> = vec![2; stubs.len()]; // images still to come per stub
    let mut ready: BTreeMap<usize, FrameRow> = BTreeMap::new();
    let (mut next, mut batch, mut batch_bytes) = (0usize, Vec::new(), 0usize);
    let mut failed: Option<Error> = None;
    let mut slots: Vec<Option<FrameRow>> = stubs.drain(..).map(Some).collect();
    let mut done = |i: usize, slots: &mut Vec<Option<FrameRow>>, failed: &mut Option<Error>| {
        missing[i] -= 1;
        if missing[i] > 0 {
            return;
        }
        if let Some(f) = slots[i].take() {
            ready.insert(position[i], f);
        }
        while let Some(f) = ready.remove(&next) {
            batch_bytes += f.rgb.len() + f.depth.len();
            batch.push(f);
            next += 1;
            if batch_bytes >= FRAME_BATCH_BYTES {
                batch_bytes = 0;
                if let Err(e) = sink.push(std::mem::take(&mut batch)) {
                    failed.get_or_insert(e);
                }
            }
        }
    };
    read_recording_each(path, &mut |m| {
        if failed.is_some() {
            return;
        }
        if m.topic == colour_topic && m.type_name == colour_type {
            let stamp = header_stamp(&m, compressed);
            let n = colour_seen.entry(stamp).or_default();
            let key = (stamp, *n);
            *n += 1;
            let Some(i) = need_colour.remove(&key) else { return };
            let colour = if compressed {
                CompressedImage::decode(&m.data)
                    .map_err(|e| e.to_string())
                    .and_then(|c| compressed_colour(&c, &m.topic))
            } else {
                Image::decode(&m.data).map_err(|e| e.to_string()).and_then(|img| raw_colour(img, &m.topic))
            };
            match (colour, slots[i].as_mut()) {
                (Ok(c), Some(f)) => f.rgb = c.data,
                (Err(why), _) => {
                    failed.get_or_insert(Error::Internal(format!("{}: the second read of {why}", path.display())));
                    return;
                }
                (Ok(_), None) => {}
            }
            done(i, &mut slots, &mut failed);
        } else if m.topic == t.depth && m.type_name == Image::TYPE {
            let Ok(img) = Image::decode(&m.data) else { return };
            let stamp = img.header.stamp.to_ns();
            if !depth_stamps.contains(&stamp) {
                return;
            }
            let Ok(d) = depth_image(&img) else { return };
            let n = depth_seen.entry(stamp).or_default();
            let key = (stamp, *n);
            *n += 1;
            let Some(users) = need_depth.remove(&key) else { return };
            for i in users {
                if let Some(f) = slots[i].as_mut() {
                    f.depth.clone_from(&d.data);
                }
                done(i, &mut slots, &mut failed);
            }
        }
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    if next < order.len() {
        let f = &order[next];
        return Err(Error::Internal(format!(
            "{}: the second read did not find the images of frame {} (of {} frames); the file changed while it was read?",
            path.display(),
            f,
            order.len()
        )));
    }
    sink.push(batch)
}
