//! ROS map_server maps (YAML + PGM/PNG) and `nav_msgs/OccupancyGrid` values.
//!
//! The YAML keys are those of nav2_map_server: `image`, `resolution`, `origin: [x, y, yaw]`, `negate`,
//! `occupied_thresh`, `free_thresh` and `mode` (`trinary`, the default, `scale` or `raw`). A pixel's
//! occupancy is `p = (255 − shade)/255` (or `shade/255` with `negate: 1`), where shade is the mean of the
//! colour channels; `p > occupied_thresh` is occupied (100), `p < free_thresh` free (0), anything else
//! unknown (−1). Unknown is never navigable. Image row 0 is the top of the map.

use std::path::{Path, PathBuf};
use yaml_rust2::Yaml;

use super::raster::{FreeMask, RasterParams, RasterReport, mask_to_layer};
use crate::error::{Error, Result, bad_file, within};
use crate::mesh::NavMesh;

/// A map_server map's metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct MapYaml {
    /// The image file, resolved relative to the YAML.
    pub image: PathBuf,
    /// Cell size, metres.
    pub resolution_m: f64,
    /// Pose of the lower-left pixel: x, y (metres) and yaw (radians).
    pub origin: [f64; 3],
    /// Whether white means occupied.
    pub negate: bool,
    /// Occupancy above this is occupied.
    pub occupied_thresh: f64,
    /// Occupancy below this is free.
    pub free_thresh: f64,
    /// `trinary`, `scale` or `raw`.
    pub mode: String,
}

/// An occupancy grid: values 0–100 (probability of occupancy, %) or −1 (unknown), row 0 at the bottom,
/// as in `nav_msgs/OccupancyGrid`.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Cell size, metres.
    pub resolution_m: f64,
    /// Map-frame x, y and yaw of the grid origin (corner of cell 0).
    pub origin: [f64; 3],
    /// Row-major values, row 0 = lowest y.
    pub data: Vec<i8>,
}

impl OccupancyGrid {
    /// The navigable cells: known and with occupancy below `free_thresh` (as a fraction).
    pub fn free_mask(&self, free_thresh: f64) -> FreeMask {
        FreeMask {
            width: self.width,
            height: self.height,
            resolution_m: self.resolution_m,
            origin: [self.origin[0], self.origin[1]],
            origin_yaw_rad: self.origin[2],
            free: self.data.iter().map(|&v| v >= 0 && f64::from(v) < free_thresh * 100.0).collect(),
        }
    }

    /// Builds a navmesh (one floor at z = 0).
    pub fn build(&self, free_thresh: f64, params: &RasterParams, what: &str) -> Result<(NavMesh, RasterReport)> {
        if self.data.len() != self.width * self.height || self.width == 0 || self.height == 0 {
            return Err(Error::BadInput(format!(
                "{what}: occupancy grid is {}x{} but has {} values",
                self.width,
                self.height,
                self.data.len()
            )));
        }
        if !(self.resolution_m.is_finite() && self.resolution_m > 0.0) {
            return Err(Error::BadInput(format!("{what}: resolution must be positive, got {}", self.resolution_m)));
        }
        let (layer, report) = mask_to_layer(self.free_mask(free_thresh), params, 0, 0.0, what)?;
        Ok((NavMesh::new(vec![layer], vec![]).map_err(|e| within(what, e))?, report))
    }
}

/// A YAML number (an integer or a real) as f64.
fn number(y: &Yaml) -> Option<f64> {
    match y {
        Yaml::Real(_) => y.as_f64(),
        Yaml::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// Reads a map_server YAML file (block or flow style: it is parsed as YAML).
pub fn read_yaml(path: &Path) -> Result<MapYaml> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    parse_yaml(path, &text)
}

/// Parses a map_server YAML text (`path` names it in messages and anchors the image's relative path).
pub fn parse_yaml(path: &Path, text: &str) -> Result<MapYaml> {
    let docs = crate::yaml::load(text).map_err(|e| bad_file(path, e))?;
    let Some(doc @ Yaml::Hash(_)) = docs.first() else {
        return Err(bad_file(path, "expected a mapping of map_server keys (image, resolution, origin, ...)"));
    };
    let key = |k: &str| -> Option<&Yaml> {
        let v = &doc[k];
        (!v.is_badvalue() && !v.is_null()).then_some(v)
    };
    let num = |k: &str, default: Option<f64>| -> Result<Option<f64>> {
        match key(k) {
            None => Ok(default),
            Some(v) => number(v).map(Some).ok_or_else(|| bad_file(path, format!("{k}: expected a number, got {v:?}"))),
        }
    };
    let image = match key("image") {
        None => None,
        Some(v) => Some(
            v.as_str().ok_or_else(|| bad_file(path, format!("image: expected a file name, got {v:?}")))?.to_owned(),
        ),
    };
    let resolution = num("resolution", None)?;
    let origin = match key("origin") {
        None => None,
        Some(v) => {
            let parts: Option<Vec<f64>> = v.as_vec().map(|list| list.iter().filter_map(number).collect());
            match parts {
                Some(p) if p.len() == 3 && v.as_vec().is_some_and(|l| l.len() == 3) => Some([p[0], p[1], p[2]]),
                _ => return Err(bad_file(path, format!("origin: expected [x, y, yaw], got {v:?}"))),
            }
        }
    };
    let negate = match key("negate") {
        None => false,
        Some(Yaml::Integer(i)) => *i != 0,
        Some(Yaml::Boolean(b)) => *b,
        Some(v) => return Err(bad_file(path, format!("negate: expected 0, 1, true or false, got {v:?}"))),
    };
    let occupied = num("occupied_thresh", Some(0.65))?.unwrap_or(0.65);
    let free = num("free_thresh", Some(0.196))?.unwrap_or(0.196);
    let mode = match key("mode") {
        None => "trinary".to_owned(),
        Some(v) => v.as_str().ok_or_else(|| bad_file(path, format!("mode: expected a name, got {v:?}")))?.to_owned(),
    };
    let image = image.ok_or_else(|| bad_file(path, "no `image:` key (the map image file)"))?;
    let resolution_m = resolution.ok_or_else(|| bad_file(path, "no `resolution:` key (metres per cell)"))?;
    if !(resolution_m.is_finite() && resolution_m > 0.0) {
        return Err(bad_file(path, format!("resolution must be a positive number of metres, got {resolution_m}")));
    }
    let origin = origin.ok_or_else(|| bad_file(path, "no `origin:` key ([x, y, yaw] of the lower-left pixel)"))?;
    if origin.iter().any(|v| !v.is_finite()) {
        return Err(bad_file(path, format!("origin: expected finite [x, y, yaw], got {origin:?}")));
    }
    if !matches!(mode.as_str(), "trinary" | "scale" | "raw") {
        return Err(bad_file(path, format!("mode {mode:?}: expected trinary, scale or raw")));
    }
    if !(0.0..=1.0).contains(&free) || !(0.0..=1.0).contains(&occupied) || free > occupied {
        return Err(bad_file(
            path,
            format!("thresholds must satisfy 0 <= free_thresh ({free}) <= occupied_thresh ({occupied}) <= 1"),
        ));
    }
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    Ok(MapYaml {
        image: dir.join(image),
        resolution_m,
        origin,
        negate,
        occupied_thresh: occupied,
        free_thresh: free,
        mode,
    })
}

/// A greyscale image: width, height, shades 0–255 (row 0 at the top).
#[derive(Debug, Clone, PartialEq)]
pub struct GreyImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major shades.
    pub shades: Vec<u8>,
}

/// Reads a PGM (P5 binary or P2 ASCII, 8- or 16-bit) or PNG image as shades.
pub fn read_image(path: &Path) -> Result<GreyImage> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    parse_image(path, &bytes)
}

/// Parses a PGM or PNG image held in memory (`path` names it in messages).
pub fn parse_image(path: &Path, bytes: &[u8]) -> Result<GreyImage> {
    if bytes.starts_with(b"P5") || bytes.starts_with(b"P2") {
        read_pgm(path, bytes)
    } else if bytes.starts_with(&[0x89, b'P', b'N', b'G']) {
        read_png(path, bytes)
    } else {
        Err(bad_file(path, "not a PGM (P5/P2) or PNG image"))
    }
}

fn read_pgm(path: &Path, bytes: &[u8]) -> Result<GreyImage> {
    // Header: magic, width, height, maxval, separated by whitespace, with # comments.
    let mut fields = Vec::new();
    let mut i = 2;
    while fields.len() < 3 {
        while i < bytes.len() && bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        if i < bytes.len() && bytes[i] == b'#' {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        let start = i;
        while i < bytes.len() && bytes[i].is_ascii_digit() {
            i += 1;
        }
        if start == i {
            return Err(bad_file(path, "PGM header is truncated or malformed (expected width, height, maxval)"));
        }
        let text = std::str::from_utf8(&bytes[start..i]).unwrap_or("0");
        fields.push(
            text.parse::<usize>().map_err(|_| bad_file(path, format!("PGM header value {text:?} is not a number")))?,
        );
    }
    let (width, height, maxval) = (fields[0], fields[1], fields[2]);
    if width == 0 || height == 0 || maxval == 0 || maxval > 65535 {
        return Err(bad_file(path, format!("PGM header {width}x{height} maxval {maxval} is invalid")));
    }
    // Every pixel takes at least one byte of the file (two for a P2 value and its separator), so a header that
    // claims more pixels than the file has bytes is refused before anything is allocated for them.
    let n = width.checked_mul(height).filter(|n| *n <= bytes.len()).ok_or_else(|| {
        bad_file(path, format!("PGM header claims {width}x{height} pixels but the file has {} bytes", bytes.len()))
    })?;
    let scale = |v: usize| ((v * 255 + maxval / 2) / maxval).min(255) as u8;
    let shades = if bytes.starts_with(b"P5") {
        i += 1; // the single whitespace after maxval
        let per = if maxval > 255 { 2 } else { 1 };
        let data = bytes.get(i..).unwrap_or_default();
        if data.len() / per < n {
            return Err(bad_file(
                path,
                format!("PGM data is truncated: {width}x{height} needs {} bytes, found {}", n * per, data.len()),
            ));
        }
        if per == 1 {
            data[..n].iter().map(|&v| scale(usize::from(v))).collect()
        } else {
            data[..2 * n].chunks_exact(2).map(|c| scale(usize::from(u16::from_be_bytes([c[0], c[1]])))).collect()
        }
    } else {
        let text = std::str::from_utf8(&bytes[i..]).map_err(|_| bad_file(path, "P2 PGM data is not text"))?;
        let values: Vec<usize> = text
            .split_ascii_whitespace()
            .take(n)
            .enumerate()
            .map(|(k, t)| match t.parse::<usize>() {
                Ok(v) if v <= maxval => Ok(v),
                Ok(_) => Err(bad_file(path, format!("P2 PGM value {t} of pixel {k} is above maxval {maxval}"))),
                Err(_) => Err(bad_file(path, format!("P2 PGM value {t:?} is not a number"))),
            })
            .collect::<Result<_>>()?;
        if values.len() < n {
            return Err(bad_file(
                path,
                format!("PGM data is truncated: {width}x{height} needs {n} values, found {}", values.len()),
            ));
        }
        values.into_iter().map(scale).collect()
    };
    Ok(GreyImage { width, height, shades })
}

/// The most one byte of deflate data can expand to.
const PNG_MAX_RATIO: usize = 1032;

fn read_png(path: &Path, bytes: &[u8]) -> Result<GreyImage> {
    // Deflate cannot expand a byte into more than 1,032, so a header that claims a larger image than that is
    // damaged; the decoder is held to the same bound for what it allocates itself.
    let bound = bytes.len().saturating_mul(PNG_MAX_RATIO).max(1 << 20);
    let mut decoder = png::Decoder::new_with_limits(std::io::Cursor::new(bytes), png::Limits { bytes: bound });
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(|e| bad_file(path, format!("PNG: {e}")))?;
    let size = reader.output_buffer_size().filter(|n| *n <= bound).ok_or_else(|| {
        let (w, h) = reader.info().size();
        bad_file(path, format!("PNG header claims {w}x{h} pixels, more than {} bytes can hold", bytes.len()))
    })?;
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf).map_err(|e| bad_file(path, format!("PNG: {e}")))?;
    let channels = info.color_type.samples();
    let colour = match info.color_type {
        png::ColorType::GrayscaleAlpha | png::ColorType::Rgba => channels - 1,
        _ => channels,
    };
    let (width, height) = (info.width as usize, info.height as usize);
    let shades = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .map(|px| (px[..colour].iter().map(|&v| u32::from(v)).sum::<u32>() / colour as u32) as u8)
        .collect();
    Ok(GreyImage { width, height, shades })
}

/// A map_server map as an occupancy grid (values as map_server publishes them).
pub fn read_map(yaml_path: &Path) -> Result<(MapYaml, OccupancyGrid)> {
    let yaml = read_yaml(yaml_path)?;
    let image = read_image(&yaml.image)?;
    let mut data = vec![-1i8; image.width * image.height];
    for row in 0..image.height {
        for x in 0..image.width {
            let shade = f64::from(image.shades[row * image.width + x]);
            let occ = if yaml.negate { shade / 255.0 } else { (255.0 - shade) / 255.0 };
            let value = match yaml.mode.as_str() {
                "raw" => shade.min(100.0) as i8,
                "scale" if occ > yaml.occupied_thresh => 100,
                "scale" if occ < yaml.free_thresh => 0,
                "scale" => (99.0 * (occ - yaml.free_thresh) / (yaml.occupied_thresh - yaml.free_thresh)).round() as i8,
                _ if occ > yaml.occupied_thresh => 100,
                _ if occ < yaml.free_thresh => 0,
                _ => -1,
            };
            // Row 0 of the image is the top of the map; row 0 of the grid is the bottom.
            data[(image.height - 1 - row) * image.width + x] = value;
        }
    }
    let grid = OccupancyGrid {
        width: image.width,
        height: image.height,
        resolution_m: yaml.resolution_m,
        origin: yaml.origin,
        data,
    };
    Ok((yaml, grid))
}

/// Builds a navmesh from a map_server YAML file.
pub fn build_from_yaml(yaml_path: &Path, params: &RasterParams) -> Result<(NavMesh, RasterReport)> {
    let (yaml, grid) = read_map(yaml_path)?;
    // Trinary maps are already thresholded: 0 is free. Scale/raw keep values; free means below free_thresh.
    grid.build(yaml.free_thresh, params, &yaml_path.display().to_string())
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    /// A P2 value above maxval (here one whose × 255 overflowed, found by the fuzz test) is refused with the
    /// pixel and the bound, not a panic.
    #[test]
    fn a_p2_value_above_maxval_is_refused() {
        let path = std::path::Path::new("m.pgm");
        let e = parse_image(path, b"P2 2 1 255 7 18446744073709551615").unwrap_err().to_string();
        assert!(e.contains("m.pgm") && e.contains("pixel 1") && e.contains("above maxval 255"), "{e}");
        let e = parse_image(path, b"P2 1 1 100 101").unwrap_err().to_string();
        assert!(e.contains("above maxval 100"), "{e}");
        assert_eq!(parse_image(path, b"P2 2 1 100 0 100").unwrap().shades, vec![0, 255]);
    }

    fn pgm(width: usize, height: usize, pixel: impl Fn(usize, usize) -> u8) -> Vec<u8> {
        let mut out = format!("P5\n# made by a test\n{width} {height}\n255\n").into_bytes();
        for row in 0..height {
            for x in 0..width {
                out.push(pixel(x, row));
            }
        }
        out
    }

    /// A 40×20 map at 0.05 m, free except a wall column at x = 20 in the top half of the image; origin (1, 2).
    #[test]
    fn reads_a_map_server_map_with_origin_and_flip() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "m.pgm", &pgm(40, 20, |x, row| if x == 20 && row < 10 { 0 } else { 254 }));
        let yaml = write(dir.path(), "m.yaml", b"image: m.pgm\nresolution: 0.05\norigin: [1.0, 2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n");
        let (meta, grid) = read_map(&yaml).unwrap();
        assert_eq!((meta.resolution_m, grid.width, grid.height), (0.05, 40, 20));
        // Image row 0 (top) is grid row 19: the wall is at grid rows 10..20.
        assert_eq!(grid.data[19 * 40 + 20], 100);
        assert_eq!(grid.data[40 + 20], 0);
        let (mesh, _) =
            grid.build(meta.free_thresh, &RasterParams { agent_radius_m: 0.0, ..Default::default() }, "m").unwrap();
        let (lo, hi) = mesh.bounds();
        assert!(
            (lo.x - 1.0).abs() < 1e-9
                && (lo.y - 2.0).abs() < 1e-9
                && (hi.x - 3.0).abs() < 1e-9
                && (hi.y - 3.0).abs() < 1e-9
        );
        // The wall is near the top: (2.02, 2.9) is in it, (2.02, 2.1) is free.
        assert!(!mesh.is_navigable(&nalgebra::Point3::new(2.02, 2.9, 0.0)));
        assert!(mesh.is_navigable(&nalgebra::Point3::new(2.02, 2.1, 0.0)));
    }

    /// origin yaw rotates the grid about its origin: with yaw 90° the map's +x runs along the grid's columns.
    #[test]
    fn origin_yaw_rotates_the_grid() {
        let grid = OccupancyGrid {
            width: 20,
            height: 10,
            resolution_m: 0.1,
            origin: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            data: vec![0; 200],
        };
        let (mesh, _) = grid.build(0.196, &RasterParams { agent_radius_m: 0.0, ..Default::default() }, "g").unwrap();
        let (lo, hi) = mesh.bounds();
        assert!(
            (lo.x + 1.0).abs() < 1e-9 && (hi.x).abs() < 1e-9 && lo.y.abs() < 1e-9 && (hi.y - 2.0).abs() < 1e-9,
            "{lo} {hi}"
        );
    }

    #[test]
    fn unknown_is_not_navigable() {
        let mut data = vec![0i8; 100];
        for v in data.iter_mut().take(50) {
            *v = -1;
        }
        let grid = OccupancyGrid { width: 10, height: 10, resolution_m: 0.1, origin: [0.0; 3], data };
        let (mesh, _) = grid.build(0.196, &RasterParams { agent_radius_m: 0.0, ..Default::default() }, "g").unwrap();
        assert!((mesh.area_m2() - 0.5).abs() < 1e-9);
    }

    /// A map_server file is YAML, in any style: flow style, comments, quotes and integer values read alike.
    #[test]
    fn flow_style_and_quoted_yaml_read_like_block_style() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "m.pgm", &pgm(10, 10, |_, _| 254));
        let block =
            read_yaml(&write(dir.path(), "a.yaml", b"image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")).unwrap();
        for text in [
            &b"{image: m.pgm, resolution: 0.05, origin: [0, 0, 0]}\n"[..],
            b"# a comment\nimage: \"m.pgm\"   # trailing comment\nresolution: 5.0e-2\norigin:\n  - 0\n  - 0.0\n  - 0\n",
        ] {
            let y = read_yaml(&write(dir.path(), "b.yaml", text)).unwrap();
            assert_eq!(y, block, "{}", String::from_utf8_lossy(text));
        }
        for (bad, says) in [
            (&b"image: m.pgm\nresolution: fast\norigin: [0, 0, 0]\n"[..], "resolution: expected a number"),
            (b"image: m.pgm\nresolution: 0.05\norigin: [0, 0]\n", "origin: expected [x, y, yaw]"),
            (b"- just\n- a list\n", "expected a mapping"),
            (b"image: [unclosed\n", "not YAML"),
        ] {
            let e = read_yaml(&write(dir.path(), "c.yaml", bad)).unwrap_err().to_string();
            assert!(e.contains("c.yaml") && e.contains(says), "{e}");
        }
    }

    #[test]
    fn bad_files_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let full = pgm(10, 10, |_, _| 254);
        write(dir.path(), "t.pgm", &full[..full.len() - 7]);
        let yaml = write(dir.path(), "t.yaml", b"image: t.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n");
        let msg = read_map(&yaml).unwrap_err().to_string();
        assert!(msg.contains("t.pgm") && msg.contains("truncated"), "{msg}");
        let yaml = write(dir.path(), "nores.yaml", b"image: t.pgm\norigin: [0, 0, 0]\n");
        let msg = read_yaml(&yaml).unwrap_err().to_string();
        assert!(msg.contains("nores.yaml") && msg.contains("resolution"), "{msg}");
        write(dir.path(), "black.pgm", &pgm(10, 10, |_, _| 0));
        let yaml = write(dir.path(), "black.yaml", b"image: black.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n");
        let msg = build_from_yaml(&yaml, &RasterParams::default()).unwrap_err().to_string();
        assert!(msg.contains("black.yaml has no navigable space"), "{msg}");
        let msg = read_yaml(&dir.path().join("missing.yaml")).unwrap_err().to_string();
        assert!(msg.contains("missing.yaml"), "{msg}");
    }

    #[test]
    fn reads_png_maps() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.png");
        let file = std::fs::File::create(&path).unwrap();
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), 4, 2);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().unwrap();
        w.write_image_data(&[
            255, 255, 255, 0, 0, 0, 255, 255, 255, 200, 200, 200, 0, 0, 0, 255, 255, 255, 10, 20, 30, 255, 255, 255,
        ])
        .unwrap();
        drop(w);
        let img = read_image(&path).unwrap();
        assert_eq!((img.width, img.height), (4, 2));
        assert_eq!(img.shades[..4], [255, 0, 255, 200]);
        assert_eq!(img.shades[6], 20);
    }
}
