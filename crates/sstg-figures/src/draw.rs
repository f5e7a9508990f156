//! A drawing that is written twice: as SVG (text as text, in DejaVu Sans when the viewer has it) and as PNG
//! (rasterised here, text in the embedded subset of DejaVu Sans, `assets/DejaVuSans-subset.ttf`, freely
//! licensed: `assets/DejaVuSans-LICENSE.txt`), so figures need no system fonts and no plotting library, and
//! the same run gives the same bytes on any machine. Every text's box is recorded, so layout rules (inside the
//! canvas, no two labels overlapping) can be checked.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::OnceLock;

use crate::Result;
use ab_glyph::{Font as _, FontRef, PxScale, ScaleFont as _};

/// The embedded typeface.
const FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans-subset.ttf");

fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).ok()).as_ref()
}

/// The width of `s` at `size` pixels, in pixels.
pub fn text_width(s: &str, size: f64) -> f64 {
    let Some(f) = font() else { return 0.6 * size * s.chars().count() as f64 };
    let sf = f.as_scaled(PxScale::from(size as f32));
    let mut w = 0.0f32;
    let mut prev = None;
    for ch in s.chars() {
        let id = sf.glyph_id(ch);
        if let Some(p) = prev {
            w += sf.kern(p, id);
        }
        w += sf.h_advance(id);
        prev = Some(id);
    }
    f64::from(w)
}

/// A text's box on the figure: (left, top, right, bottom) in pixels, and the text.
pub type TextBox = ([f64; 4], String);

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Text alignment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    /// Left edge at x.
    Start,
    /// Centred on x.
    Middle,
    /// Right edge at x.
    End,
}

/// A figure of `width`×`height` pixels (y down).
pub struct Figure {
    width: usize,
    height: usize,
    px: Vec<u8>,
    svg: String,
    texts: Vec<TextBox>,
}

fn hex(c: Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

impl Figure {
    /// A white figure.
    pub fn new(width: usize, height: usize) -> Self {
        let svg = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\" font-family=\"DejaVu Sans, sans-serif\">\n<rect width=\"{width}\" height=\"{height}\" fill=\"#ffffff\"/>\n"
        );
        Self { width, height, px: vec![255; width * height * 3], svg, texts: Vec::new() }
    }

    /// Its size, pixels.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The box of every text drawn so far, in drawing order.
    pub fn texts(&self) -> &[TextBox] {
        &self.texts
    }

    fn blend(&mut self, x: i64, y: i64, c: Rgb, alpha: f32) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height && alpha > 0.0 {
            let i = (y as usize * self.width + x as usize) * 3;
            let a = alpha.min(1.0);
            for (px, ink) in self.px[i..i + 3].iter_mut().zip(c) {
                *px = (f32::from(*px) * (1.0 - a) + f32::from(ink) * a).round() as u8;
            }
        }
    }

    fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = (y as usize * self.width + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    /// A filled rectangle.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, c: Rgb) {
        let _ = writeln!(
            self.svg,
            "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{w:.1}\" height=\"{h:.1}\" fill=\"{}\"/>",
            hex(c)
        );
        for yy in y.round() as i64..(y + h).round() as i64 {
            for xx in x.round() as i64..(x + w).round() as i64 {
                self.put(xx, yy, c);
            }
        }
    }

    /// A line of `width` pixels.
    pub fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, c: Rgb, width: f64) {
        let _ = writeln!(
            self.svg,
            "<line x1=\"{x1:.1}\" y1=\"{y1:.1}\" x2=\"{x2:.1}\" y2=\"{y2:.1}\" stroke=\"{}\" stroke-width=\"{width:.1}\"/>",
            hex(c)
        );
        let steps = ((x2 - x1).abs().max((y2 - y1).abs()).ceil() as usize).max(1);
        let r = ((width - 1.0) / 2.0).max(0.0).round() as i64;
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            let (x, y) = ((x1 + (x2 - x1) * t).round() as i64, (y1 + (y2 - y1) * t).round() as i64);
            for dy in -r..=r {
                for dx in -r..=r {
                    self.put(x + dx, y + dy, c);
                }
            }
        }
    }

    /// A filled disc.
    pub fn disc(&mut self, cx: f64, cy: f64, radius: f64, c: Rgb) {
        let _ = writeln!(self.svg, "<circle cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"{radius:.1}\" fill=\"{}\"/>", hex(c));
        let r = radius.ceil() as i64;
        for dy in -r..=r {
            for dx in -r..=r {
                if (dx * dx + dy * dy) as f64 <= radius * radius {
                    self.put(cx.round() as i64 + dx, cy.round() as i64 + dy, c);
                }
            }
        }
    }

    /// A ring.
    pub fn ring(&mut self, cx: f64, cy: f64, radius: f64, c: Rgb) {
        let _ = writeln!(
            self.svg,
            "<circle cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"{radius:.1}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\"/>",
            hex(c)
        );
        let n = (radius * 8.0).ceil().max(16.0) as usize;
        for i in 0..n {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            self.put((cx + radius * a.cos()).round() as i64, (cy + radius * a.sin()).round() as i64, c);
        }
    }

    /// A filled polygon (even-odd scanline fill in the PNG).
    pub fn polygon(&mut self, pts: &[(f64, f64)], c: Rgb) {
        let list: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
        let _ = writeln!(self.svg, "<polygon points=\"{}\" fill=\"{}\"/>", list.join(" "), hex(c));
        let (ymin, ymax) = pts.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
        for y in ymin.floor() as i64..=ymax.ceil() as i64 {
            let yc = y as f64 + 0.5;
            let mut xs: Vec<f64> = Vec::new();
            for i in 0..pts.len() {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                if (a.1 <= yc) != (b.1 <= yc) {
                    xs.push(a.0 + (yc - a.1) / (b.1 - a.1) * (b.0 - a.0));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                for x in pair[0].round() as i64..pair[1].round() as i64 {
                    self.put(x, y, c);
                }
            }
        }
    }

    /// Text of `size` pixels, anchored at (x, baseline y).
    pub fn text(&mut self, x: f64, y: f64, s: &str, size: f64, anchor: Anchor, c: Rgb) {
        let a = match anchor {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        };
        let _ = writeln!(
            self.svg,
            "<text x=\"{x:.1}\" y=\"{y:.1}\" font-size=\"{size:.0}\" text-anchor=\"{a}\" fill=\"{}\">{}</text>",
            hex(c),
            esc(s)
        );
        let w = text_width(s, size);
        let x0 = match anchor {
            Anchor::Start => x,
            Anchor::Middle => x - w / 2.0,
            Anchor::End => x - w,
        };
        // The box a reader sees: cap height above the baseline, descenders below.
        self.texts.push(([x0, y - 0.76 * size, x0 + w, y + 0.24 * size], s.to_owned()));
        let Some(f) = font() else { return };
        let scale = PxScale::from(size as f32);
        let sf = f.as_scaled(scale);
        let mut caret = x0 as f32;
        let mut prev = None;
        for ch in s.chars() {
            let id = sf.glyph_id(ch);
            if let Some(p) = prev {
                caret += sf.kern(p, id);
            }
            let glyph = id.with_scale_and_position(scale, ab_glyph::point(caret, y as f32));
            caret += sf.h_advance(id);
            prev = Some(id);
            if let Some(outline) = f.outline_glyph(glyph) {
                let bounds = outline.px_bounds();
                let (bx, by) = (bounds.min.x as i64, bounds.min.y as i64);
                let mut cover = Vec::new();
                outline.draw(|gx, gy, v| cover.push((bx + i64::from(gx), by + i64::from(gy), v)));
                for (px, py, v) in cover {
                    self.blend(px, py, c, v);
                }
            }
        }
    }

    /// The figure as SVG text.
    pub fn into_svg(mut self) -> String {
        self.svg.push_str("</svg>\n");
        self.svg
    }

    /// The figure as PNG bytes.
    pub fn png(&self) -> Result<Vec<u8>> {
        sstg_nav::render::encode_png(self.width, self.height, &self.px)
            .map_err(|e| crate::Error::Internal(format!("encoding a figure as PNG: {e}")))
    }

    /// Writes `stem.png` and `stem.svg`.
    pub fn save(mut self, stem: &Path) -> Result<()> {
        self.svg.push_str("</svg>\n");
        let svg = stem.with_extension("svg");
        sstg_core::fsx::write_atomic(&svg, self.svg.as_bytes()).map_err(sstg_core::fsx::io("writing", &svg))?;
        sstg_nav::render::write_png(&stem.with_extension("png"), self.width, self.height, &self.px)?;
        Ok(())
    }
}
