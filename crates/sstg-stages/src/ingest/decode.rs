//! Decoding the images: colour (raw and compressed), depth (16UC1, 32FC1), stamps, and the nearest by stamp.

use std::collections::BTreeMap;

use sstg_ros::msg::{CompressedImage, Image, Message};
use sstg_ros::read::RawMessage;
use sstg_tables::frames::{DepthEncoding, FrameRow, RgbEncoding};

use crate::error::Result;

pub(super) struct Colour {
    pub(super) stamp: i64,
    pub(super) frame_id: String,
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) encoding: RgbEncoding,
    pub(super) data: Vec<u8>,
    pub(super) topic: String,
    /// Its position among the messages of its topic with the same header stamp (0 for the first).
    pub(super) occurrence: usize,
}

pub(super) struct Depth {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) encoding: DepthEncoding,
    pub(super) data: Vec<u8>,
    /// Its position among the usable depth images with the same stamp (the last one is kept).
    pub(super) occurrence: usize,
}

/// Keyed by stamp; the nearest within `tol`.
pub(super) fn nearest<T>(map: &BTreeMap<i64, T>, stamp: i64, tol: i64) -> Option<&T> {
    nearest_entry(map, stamp, tol).map(|(_, v)| v)
}

/// Keyed by stamp; the nearest within `tol`, with its stamp.
pub(super) fn nearest_entry<T>(map: &BTreeMap<i64, T>, stamp: i64, tol: i64) -> Option<(i64, &T)> {
    let before = map.range(..=stamp).next_back();
    let after = map.range(stamp..).next();
    [before, after]
        .into_iter()
        .flatten()
        .filter(|(s, _)| (**s - stamp).abs() <= tol)
        .min_by_key(|(s, _)| (**s - stamp).abs())
        .map(|(s, v)| (*s, v))
}

pub(super) fn stamp_text(ns: i64) -> String {
    format!("{}.{:09} s", ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000))
}

/// The header stamp of a colour message, or its receive time when it does not decode.
pub(super) fn header_stamp(m: &RawMessage, compressed: bool) -> i64 {
    let stamp = if compressed {
        CompressedImage::decode(&m.data).map(|c| c.header.stamp.to_ns()).ok()
    } else {
        Image::decode(&m.data).map(|c| c.header.stamp.to_ns()).ok()
    };
    stamp.unwrap_or(m.log_time_ns as i64)
}

pub(super) fn raw_colour(img: Image, topic: &str) -> Result<Colour, String> {
    let at = stamp_text(img.header.stamp.to_ns());
    let (w, h) = (img.width as usize, img.height as usize);
    if !matches!(img.encoding.as_str(), "rgb8" | "bgr8") {
        return Err(format!("{topic} at {at}: encoding {:?}; expected rgb8 or bgr8", img.encoding));
    }
    check_size((img.width, img.height), topic, &at, "image")?;
    if w == 0 || h == 0 || (img.step as usize) < 3 * w || img.data.len() < img.step as usize * h {
        return Err(format!(
            "{topic} at {at}: {}x{} step {} with {} bytes; expected at least step x height bytes and step >= 3 x width",
            img.width,
            img.height,
            img.step,
            img.data.len()
        ));
    }
    let mut data = Vec::with_capacity(3 * w * h);
    for row in 0..h {
        let line = &img.data[row * img.step as usize..row * img.step as usize + 3 * w];
        if img.encoding == "bgr8" {
            for px in line.chunks_exact(3) {
                data.extend_from_slice(&[px[2], px[1], px[0]]);
            }
        } else {
            data.extend_from_slice(line);
        }
    }
    Ok(Colour {
        stamp: img.header.stamp.to_ns(),
        frame_id: img.header.frame_id,
        width: img.width,
        height: img.height,
        encoding: RgbEncoding::Rgb8,
        data,
        topic: topic.to_owned(),
        occurrence: 0,
    })
}

/// The most pixels a camera image may have (a 8K sensor has 33 million): more is a corrupt or hostile header.
pub const MAX_IMAGE_PIXELS: usize = 40_000_000;

/// Whether a camera gives images of `w` × `h`: sides 1 to 16,384 and at most [`MAX_IMAGE_PIXELS`].
fn camera_size(w: u32, h: u32) -> bool {
    (1..=16_384).contains(&w) && (1..=16_384).contains(&h) && (w as usize) * (h as usize) <= MAX_IMAGE_PIXELS
}

/// Refuses an image whose header claims more than [`MAX_IMAGE_PIXELS`] or a side over 16,384.
fn check_size((w, h): (u32, u32), topic: &str, at: &str, kind: &str) -> Result<(), String> {
    if !camera_size(w, h) {
        return Err(format!(
            "{topic} at {at}: the {kind}'s header claims {w}x{h} pixels; expected a camera image (sides 1 to 16384, at \
             most {MAX_IMAGE_PIXELS} pixels)"
        ));
    }
    Ok(())
}

pub(super) fn compressed_colour(img: &CompressedImage, topic: &str) -> Result<Colour, String> {
    let at = stamp_text(img.header.stamp.to_ns());
    let format = img.format.to_ascii_lowercase();
    let (encoding, size) = if format.contains("jpeg") || format.contains("jpg") {
        let mut d = jpeg_decoder::Decoder::new(img.data.as_slice());
        // The header first: an image whose header claims more pixels than a camera has is refused before a
        // buffer of that size is made.
        d.read_info().map_err(|e| format!("{topic} at {at}: the JPEG does not decode: its header: {e}"))?;
        let info = d.info().ok_or_else(|| format!("{topic} at {at}: the JPEG has no header"))?;
        let size = (u32::from(info.width), u32::from(info.height));
        check_size(size, topic, &at, "JPEG")?;
        d.set_max_decoding_buffer_size(MAX_IMAGE_PIXELS * 4);
        d.decode().map_err(|e| format!("{topic} at {at}: the JPEG does not decode: {e}"))?;
        (RgbEncoding::Jpeg, size)
    } else if format.contains("png") {
        let decoder = png::Decoder::new_with_limits(
            std::io::Cursor::new(img.data.as_slice()),
            png::Limits { bytes: MAX_IMAGE_PIXELS * 8 },
        );
        let mut reader = decoder.read_info().map_err(|e| format!("{topic} at {at}: the PNG does not decode: {e}"))?;
        let header = reader.info();
        check_size((header.width, header.height), topic, &at, "PNG")?;
        let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
        let frame =
            reader.next_frame(&mut buf).map_err(|e| format!("{topic} at {at}: the PNG does not decode: {e}"))?;
        (RgbEncoding::Png, (frame.width, frame.height))
    } else {
        return Err(format!("{topic} at {at}: format {:?}; expected jpeg or png", img.format));
    };
    Ok(Colour {
        stamp: img.header.stamp.to_ns(),
        frame_id: img.header.frame_id.clone(),
        width: size.0,
        height: size.1,
        encoding,
        data: img.data.clone(),
        topic: topic.to_owned(),
        occurrence: 0,
    })
}

/// Decodes a compressed colour image (`format` as a `CompressedImage` names it) as ingest does, header first
/// and within [`MAX_IMAGE_PIXELS`]: its width and height, or what is wrong. For the fuzz targets.
pub fn compressed_size(format: &str, data: &[u8]) -> Result<(u32, u32), String> {
    let img = CompressedImage { format: format.to_owned(), data: data.to_vec(), ..Default::default() };
    compressed_colour(&img, "/image").map(|c| (c.width, c.height))
}

/// Depth as little-endian 16UC1 or 32FC1 rows without padding, or what is wrong with it.
pub(super) fn depth_image(img: &Image) -> Result<Depth, String> {
    let bpp = match img.encoding.as_str() {
        "16UC1" | "mono16" => 2,
        "32FC1" => 4,
        other => return Err(format!("encoding {other:?}; expected 16UC1 (millimetres) or 32FC1 (metres)")),
    };
    let (w, h) = (img.width, img.height);
    if !camera_size(w, h) {
        return Err(format!(
            "{w}x{h} pixels; expected a depth camera's image (sides 1 to 16384, at most {MAX_IMAGE_PIXELS} pixels)"
        ));
    }
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    if w == 0 || h == 0 || step < bpp * w || img.data.len() < step * h {
        return Err(format!(
            "{}x{} step {} with {} bytes; expected at least step x height bytes and step >= {bpp} x width",
            img.width,
            img.height,
            img.step,
            img.data.len()
        ));
    }
    let mut data = Vec::with_capacity(bpp * w * h);
    for row in 0..h {
        let line = &img.data[row * step..row * step + bpp * w];
        if img.is_bigendian != 0 {
            for px in line.chunks_exact(bpp) {
                data.extend(px.iter().rev());
            }
        } else {
            data.extend_from_slice(line);
        }
    }
    let encoding = if bpp == 2 { DepthEncoding::Mm16 } else { DepthEncoding::M32 };
    Ok(Depth { width: img.width, height: img.height, encoding, data, occurrence: 0 })
}

/// The depth of a frame in metres (16UC1 millimetres converted; 0 and NaN stay invalid).
pub fn depth_metres(frame: &FrameRow) -> Result<Vec<f32>, String> {
    let n = frame.depth_width as usize * frame.depth_height as usize;
    match frame.depth_encoding {
        DepthEncoding::Mm16 if frame.depth.len() == 2 * n => {
            Ok(sstg_ros::msg::pixels::u16_le_over(&frame.depth, 1000.0))
        }
        DepthEncoding::M32 if frame.depth.len() == 4 * n => Ok(sstg_ros::msg::pixels::f32_le(&frame.depth)),
        other => Err(format!(
            "frame node {} view {}: depth {other} with {} bytes for {}x{}",
            frame.node_id,
            frame.view_index,
            frame.depth.len(),
            frame.depth_width,
            frame.depth_height
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small JPEG whose header is rewritten to claim 65500×65500 pixels is refused from its header, before any
    /// buffer of that size is made; the honest one decodes.
    #[test]
    fn an_image_header_claiming_a_huge_size_is_refused_before_decoding() {
        let mut jpeg = Vec::new();
        jpeg_encoder::Encoder::new(&mut jpeg, 90)
            .encode(&[90u8; 8 * 8 * 3], 8, 8, jpeg_encoder::ColorType::Rgb)
            .unwrap_or_else(|e| panic!("{e}"));
        let img = |data: Vec<u8>| CompressedImage {
            header: sstg_ros::msg::Header::new(sstg_ros::msg::Time::from_ns(5), "camera_color_optical_frame"),
            format: "jpeg".into(),
            data,
        };
        let ok = compressed_colour(&img(jpeg.clone()), "/c").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((ok.width, ok.height), (8, 8));
        // SOF0 (FF C0): length (2), precision (1), height (2), width (2).
        let sof = jpeg.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap_or_else(|| panic!("no SOF0"));
        jpeg[sof + 5..sof + 9].copy_from_slice(&[0xFF, 0xDC, 0xFF, 0xDC]);
        let e = compressed_colour(&img(jpeg), "/c").map(|_| ()).unwrap_err();
        assert!(e.contains("header claims 65500x65500"), "{e}");
    }
}
