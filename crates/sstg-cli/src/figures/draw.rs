//! A drawing that is written twice: as SVG (text as text) and as PNG (rasterised here, labels in the
//! public-domain 8×8 bitmap font of `font8x8`), so figures need no system fonts and no plotting library.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use font8x8::UnicodeFonts as _;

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
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\" font-family=\"sans-serif\">\n<rect width=\"{width}\" height=\"{height}\" fill=\"#ffffff\"/>\n"
        );
        Self { width, height, px: vec![255; width * height * 3], svg }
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

    /// Text of `size` pixels (a multiple of 8 in the PNG), anchored at (x, baseline y).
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
        let scale = ((size / 10.0).round() as i64).max(1);
        let w = s.chars().count() as i64 * 8 * scale;
        let x0 = match anchor {
            Anchor::Start => x.round() as i64,
            Anchor::Middle => x.round() as i64 - w / 2,
            Anchor::End => x.round() as i64 - w,
        };
        let y0 = y.round() as i64 - 8 * scale + scale;
        for (i, ch) in s.chars().enumerate() {
            let glyph = font8x8::BASIC_FONTS.get(ch).or_else(|| font8x8::BASIC_FONTS.get('?')).unwrap_or([0; 8]);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits >> col & 1 == 1 {
                        for sy in 0..scale {
                            for sx in 0..scale {
                                self.put(x0 + (i as i64 * 8 + col) * scale + sx, y0 + row as i64 * scale + sy, c);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Writes `stem.png` and `stem.svg`.
    pub fn save(mut self, stem: &Path) -> Result<()> {
        self.svg.push_str("</svg>\n");
        let svg = stem.with_extension("svg");
        sstg_core::fsx::write_atomic(&svg, self.svg.as_bytes())
            .with_context(|| format!("writing {}", svg.display()))?;
        sstg_nav::render::write_png(&stem.with_extension("png"), self.width, self.height, &self.px)
            .with_context(|| format!("writing {}", stem.with_extension("png").display()))?;
        Ok(())
    }
}
