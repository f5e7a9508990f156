//! A robot's four arrival views as it posts them: each a colour image (JPEG or PNG, base64) and a depth image
//! (ROS `16UC1`: a 16-bit greyscale PNG in millimetres, base64), optionally with the camera's intrinsics. Checked
//! and decoded here, so the verifier is only ever handed four well-formed views of one size.

use serde::Deserialize;
use sstg_stages::verify::openai::PostedView;

/// Views an arrival must carry (the paper's four, 90° apart, view 0 facing the goal's object estimate).
pub const VIEWS: usize = 4;
/// The largest depth image side, pixels.
const MAX_SIDE: u32 = 4096;

/// One view in an arrival's body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewIn {
    /// The colour image, base64 (JPEG or PNG).
    pub colour: String,
    /// The depth image, base64: a 16-bit greyscale PNG (`16UC1`), in units of `depth_scale_m`.
    pub depth: String,
    /// Metres per depth unit (0.001: millimetres, as ROS's `16UC1`).
    #[serde(default = "millimetre")]
    pub depth_scale_m: f64,
    /// The colour camera's pinhole intrinsics (checked, kept for the record).
    #[serde(default)]
    pub intrinsics: Option<Intrinsics>,
}

fn millimetre() -> f64 {
    0.001
}

/// Pinhole intrinsics, pixels.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    /// Focal length along x.
    pub fx: f64,
    /// Focal length along y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

/// Base64 (standard alphabet, padding optional, whitespace skipped) to bytes.
pub fn base64_decode(text: &str) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(text.len() / 4 * 3);
    let (mut acc, mut bits) = (0u32, 0u32);
    for (i, c) in text.bytes().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' => break,
            b' ' | b'\n' | b'\r' | b'\t' => continue,
            _ => return Err(format!("byte {i} ({:?}) is not base64", c as char)),
        };
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Ok(out)
}

fn colour_type(bytes: &[u8]) -> Option<&'static str> {
    if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        Some("image/jpeg")
    } else if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some("image/png")
    } else {
        None
    }
}

/// A 16-bit greyscale PNG to metres (`scale` metres per unit; 0 stays 0, no return).
fn depth_png(bytes: &[u8], scale: f64) -> Result<(u32, u32, Vec<f32>), String> {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder.read_info().map_err(|e| format!("not a PNG: {e}"))?;
    let info = reader.info();
    let (w, h) = (info.width, info.height);
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
        return Err(format!(
            "a {:?} {:?}-bit PNG; expected 16-bit greyscale (16UC1)",
            info.color_type, info.bit_depth as u8
        ));
    }
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(format!("{w}x{h} pixels; expected 1 to {MAX_SIDE} a side"));
    }
    let mut buf = vec![0u8; reader.output_buffer_size().ok_or("a PNG too large to decode")?];
    let frame = reader.next_frame(&mut buf).map_err(|e| format!("a damaged PNG: {e}"))?;
    let data = &buf[..frame.buffer_size()];
    let depth = data.chunks_exact(2).map(|p| (f64::from(u16::from_be_bytes([p[0], p[1]])) * scale) as f32).collect();
    Ok((w, h, depth))
}

/// Checks and decodes an arrival's views.
pub fn decode(views: &[ViewIn]) -> Result<Vec<PostedView>, String> {
    if views.len() != VIEWS {
        return Err(format!("\"views\": {} views; expected {VIEWS}, 90° apart, view 0 facing the goal", views.len()));
    }
    let mut out: Vec<PostedView> = Vec::with_capacity(VIEWS);
    for (k, v) in views.iter().enumerate() {
        let at = |what: String| format!("\"views\"[{k}]: {what}");
        let colour = base64_decode(&v.colour).map_err(|e| at(format!("colour: {e}")))?;
        let mime = colour_type(&colour).ok_or_else(|| at("colour: expected a JPEG or PNG image".into()))?;
        if !(v.depth_scale_m.is_finite() && v.depth_scale_m > 0.0 && v.depth_scale_m <= 1.0) {
            return Err(at(format!("depth_scale_m {}: expected (0, 1] metres per unit", v.depth_scale_m)));
        }
        if let Some(i) = v.intrinsics
            && ![i.fx, i.fy, i.cx, i.cy].iter().all(|x| x.is_finite() && *x > 0.0)
        {
            return Err(at("intrinsics: fx, fy, cx and cy must be positive numbers (pixels)".into()));
        }
        let depth = base64_decode(&v.depth).map_err(|e| at(format!("depth: {e}")))?;
        let (width, height, depth_m) = depth_png(&depth, v.depth_scale_m).map_err(|e| at(format!("depth: {e}")))?;
        if let Some(first) = out.first()
            && (first.width, first.height) != (width, height)
        {
            return Err(at(format!(
                "depth is {width}x{height}; view 0's is {}x{}: every view's depth must be one size",
                first.width, first.height
            )));
        }
        out.push(PostedView { mime, colour, width, height, depth_m });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_the_encoder_of_the_chat_client() {
        for n in 0..40usize {
            let bytes: Vec<u8> = (0..n).map(|i| (i * 37 + 11) as u8).collect();
            let text = sstg_stages::chat::base64(&bytes);
            assert_eq!(base64_decode(&text).unwrap(), bytes);
        }
        assert!(base64_decode("ab*d").unwrap_err().contains("byte 2"));
    }

    fn depth(w: u32, h: u32, mm: u16) -> String {
        let mut bytes = Vec::new();
        let mut enc = png::Encoder::new(&mut bytes, w, h);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        let data: Vec<u8> = (0..w * h).flat_map(|_| mm.to_be_bytes()).collect();
        enc.write_header().unwrap().write_image_data(&data).unwrap();
        sstg_stages::chat::base64(&bytes)
    }

    #[test]
    fn four_views_decode_and_wrong_ones_name_the_view() {
        let jpeg = sstg_stages::chat::base64(&[0xFF, 0xD8, 0xFF, 0xE0, 1, 2]);
        let view = |d: String| ViewIn { colour: jpeg.clone(), depth: d, depth_scale_m: 0.001, intrinsics: None };
        let ok: Vec<ViewIn> = (0..4).map(|_| view(depth(4, 3, 1500))).collect();
        let got = decode(&ok).unwrap();
        assert_eq!((got[0].width, got[0].height, got[0].mime), (4, 3, "image/jpeg"));
        assert!((got[3].depth_m[5] - 1.5).abs() < 1e-6);
        assert!(decode(&ok[..3]).unwrap_err().contains("3 views"));
        let mut odd: Vec<ViewIn> = (0..4).map(|_| view(depth(4, 3, 1500))).collect();
        odd[2] = view(depth(5, 3, 1500));
        assert!(decode(&odd).unwrap_err().contains("\"views\"[2]: depth is 5x3"));
        odd[2] = ViewIn { colour: sstg_stages::chat::base64(b"GIF89a"), ..view(depth(4, 3, 1)) };
        assert!(decode(&odd).unwrap_err().contains("\"views\"[2]: colour: expected a JPEG or PNG"));
        odd[2] = view(sstg_stages::chat::base64(b"not a png"));
        assert!(decode(&odd).unwrap_err().contains("\"views\"[2]: depth: not a PNG"));
    }
}
