//! A top-down PNG of a navmesh: navigable triangles coloured by island, optional nodes and edges.
//! No fonts are needed.

use std::path::Path;

use nalgebra::Point3;

use crate::error::{Error, Result};
use crate::mesh::NavMesh;

/// Extra things to draw over the mesh.
#[derive(Debug, Clone, Default)]
pub struct Overlay {
    /// Points drawn as dots (e.g. topology nodes).
    pub nodes: Vec<Point3<f64>>,
    /// Segments drawn as lines (e.g. topology edges).
    pub edges: Vec<(Point3<f64>, Point3<f64>)>,
    /// Polylines drawn thick (e.g. a path).
    pub paths: Vec<Vec<Point3<f64>>>,
}

const PALETTE: [[u8; 3]; 8] = [
    [144, 190, 228],
    [170, 214, 160],
    [240, 200, 140],
    [206, 170, 220],
    [240, 160, 160],
    [160, 220, 214],
    [220, 220, 150],
    [200, 200, 200],
];

/// An RGB picture in map coordinates (x right, y up), for top-down drawings.
#[derive(Debug, Clone)]
pub struct Canvas {
    width: usize,
    height: usize,
    px: Vec<u8>,
    min: [f64; 2],
    scale: f64,
}

impl Canvas {
    /// A white canvas covering `[min, max]` (plan view) plus `margin`, at `px_per_m`.
    pub fn new(min: [f64; 2], max: [f64; 2], margin: f64, px_per_m: f64) -> Result<Self> {
        let lo = [min[0] - margin, min[1] - margin];
        let (w, h) = (
            ((max[0] - min[0] + 2.0 * margin) * px_per_m).ceil() as usize,
            ((max[1] - min[1] + 2.0 * margin) * px_per_m).ceil() as usize,
        );
        if w == 0 || h == 0 || w * h > 64_000_000 {
            return Err(Error::BadInput(format!("a {w}x{h} picture is too large or empty; choose another scale")));
        }
        Ok(Self { width: w, height: h, px: vec![255; 3 * w * h], min: lo, scale: px_per_m })
    }

    /// Fills the axis-aligned rectangle `[x0, y0]–[x1, y1]` (metres).
    pub fn fill_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, colour: [u8; 3]) {
        let a = self.to_px(&Point3::new(x0, y0, 0.0));
        let b = self.to_px(&Point3::new(x1, y1, 0.0));
        for y in a.1.min(b.1).round() as i64..=a.1.max(b.1).round() as i64 {
            for x in a.0.min(b.0).round() as i64..=a.0.max(b.0).round() as i64 {
                self.put(x, y, colour);
            }
        }
    }

    /// A line between two map points, `thick` pixels either side.
    pub fn segment(&mut self, a: &Point3<f64>, b: &Point3<f64>, colour: [u8; 3], thick: i64) {
        let (pa, pb) = (self.to_px(a), self.to_px(b));
        self.line(pa, pb, colour, thick);
    }

    /// A dot of `radius_m` at a map point.
    pub fn disc(&mut self, c: &Point3<f64>, radius_m: f64, colour: [u8; 3]) {
        let r = (radius_m * self.scale).round().max(1.0) as i64;
        let p = self.to_px(c);
        self.dot(p, r, colour);
    }

    /// Fills a map-frame triangle.
    pub fn fill_triangle(&mut self, a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>, colour: [u8; 3]) {
        let (pa, pb, pc) = (self.to_px(a), self.to_px(b), self.to_px(c));
        self.triangle(pa, pb, pc, colour);
    }

    /// Writes the PNG atomically.
    pub fn save_png(&self, path: &Path) -> Result<(usize, usize)> {
        write_png(path, self.width, self.height, &self.px)
    }

    fn to_px(&self, p: &Point3<f64>) -> (f64, f64) {
        ((p.x - self.min[0]) * self.scale, self.height as f64 - 1.0 - (p.y - self.min[1]) * self.scale)
    }
    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = 3 * (y as usize * self.width + x as usize);
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }
    fn triangle(&mut self, a: (f64, f64), b: (f64, f64), c: (f64, f64), colour: [u8; 3]) {
        let (x0, x1) = (a.0.min(b.0).min(c.0).floor() as i64, a.0.max(b.0).max(c.0).ceil() as i64);
        let (y0, y1) = (a.1.min(b.1).min(c.1).floor() as i64, a.1.max(b.1).max(c.1).ceil() as i64);
        let edge = |p: (f64, f64), q: (f64, f64), r: (f64, f64)| (q.0 - p.0) * (r.1 - p.1) - (q.1 - p.1) * (r.0 - p.0);
        let area = edge(a, b, c);
        if area.abs() < 1e-12 {
            return;
        }
        for y in y0..=y1 {
            for x in x0..=x1 {
                let p = (x as f64 + 0.5, y as f64 + 0.5);
                let (w0, w1, w2) = (edge(b, c, p) / area, edge(c, a, p) / area, edge(a, b, p) / area);
                if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
                    self.put(x, y, colour);
                }
            }
        }
    }
    fn line(&mut self, a: (f64, f64), b: (f64, f64), colour: [u8; 3], thick: i64) {
        let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let (x, y) = ((a.0 + t * (b.0 - a.0)).round() as i64, (a.1 + t * (b.1 - a.1)).round() as i64);
            for dy in -thick..=thick {
                for dx in -thick..=thick {
                    self.put(x + dx, y + dy, colour);
                }
            }
        }
    }
    fn dot(&mut self, c: (f64, f64), r: i64, colour: [u8; 3]) {
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.put(c.0.round() as i64 + dx, c.1.round() as i64 + dy, colour);
                }
            }
        }
    }
}

/// Renders the mesh at `px_per_m` pixels per metre (all floors overlaid, upper floors on top).
pub fn render_png(mesh: &NavMesh, overlay: &Overlay, px_per_m: f64, path: &Path) -> Result<(usize, usize)> {
    let (lo, hi) = mesh.bounds();
    let mut canvas = Canvas::new([lo.x, lo.y], [hi.x, hi.y], 0.5, px_per_m)?;
    draw_mesh(&mut canvas, mesh);
    draw_overlay(&mut canvas, overlay, px_per_m);
    canvas.save_png(path)
}

/// Draws the mesh's triangles coloured by island and its boundary.
pub fn draw_mesh(canvas: &mut Canvas, mesh: &NavMesh) {
    for (li, layer) in mesh.layers().iter().enumerate() {
        for (t, tri) in layer.triangles().iter().enumerate() {
            let loc = crate::mesh::Location { layer: li, triangle: t as u32, point: Point3::origin() };
            let colour = PALETTE[mesh.island_of(&loc) as usize % PALETTE.len()];
            let v = |i: u32| {
                let p = layer.vertices()[i as usize];
                canvas.to_px(&Point3::new(p[0], p[1], p[2]))
            };
            let (a, b, c) = (v(tri[0]), v(tri[1]), v(tri[2]));
            canvas.triangle(a, b, c, colour);
        }
    }
    for (_, a, b) in mesh.boundary_edges() {
        let (pa, pb) = (canvas.to_px(&a), canvas.to_px(&b));
        canvas.line(pa, pb, [60, 60, 60], 0);
    }
}

/// Draws edges, paths and nodes.
pub fn draw_overlay(canvas: &mut Canvas, overlay: &Overlay, px_per_m: f64) {
    for (a, b) in &overlay.edges {
        let (pa, pb) = (canvas.to_px(a), canvas.to_px(b));
        canvas.line(pa, pb, [120, 120, 200], 0);
    }
    for path_points in &overlay.paths {
        for w in path_points.windows(2) {
            let (pa, pb) = (canvas.to_px(&w[0]), canvas.to_px(&w[1]));
            canvas.line(pa, pb, [220, 30, 30], 1);
        }
    }
    let r = (0.08 * px_per_m).round().max(1.0) as i64;
    for n in &overlay.nodes {
        let c = canvas.to_px(n);
        canvas.dot(c, r, [20, 20, 120]);
    }
}

/// Writes an RGB8 image as PNG, atomically (temporary file, then rename).
pub fn write_png(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<(usize, usize)> {
    sstg_core::fsx::write_atomic_with(path, |w| encode_png_into(w, width, height, rgb))
        .map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    Ok((width, height))
}

/// An RGB8 image as PNG bytes.
pub fn encode_png(width: usize, height: usize, rgb: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    encode_png_into(&mut out, width, height, rgb)?;
    Ok(out)
}

fn encode_png_into(w: &mut impl std::io::Write, width: usize, height: usize, rgb: &[u8]) -> std::io::Result<()> {
    let mut enc = png::Encoder::new(w, width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    // The PNG-tuned deflate: charts and maps are flat colours, which it packs nearly as tightly as zlib's
    // balanced level at a fraction of the time (a re-fusion redraws every chart).
    enc.set_compression(png::Compression::Fast);
    let mut writer = enc.write_header().map_err(|e| std::io::Error::other(format!("png: {e}")))?;
    writer.write_image_data(rgb).map_err(|e| std::io::Error::other(format!("png: {e}")))
}
