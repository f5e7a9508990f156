//! Top-down pictures over the navmesh: the semantic map of a scene (its grounded candidates and fused
//! clusters by category, kept and dropped, with the survey's nodes), an overview page of every scene, and the
//! picture of one request (its ranked visits, legs and STOP poses). Each has a title, a legend and a scale bar.

use std::sync::Arc;

use crate::Result;
use nalgebra::Point3;
use sstg_nav::NavMesh;
use sstg_stages::execute::Episode;
use sstg_stages::navspace::NavSpace;
use sstg_tables::candidates::{CandidateRow, Status};
use sstg_tables::clusters::ClusterRow;
use sstg_tables::io::read_table;
use sstg_tables::nodes::NodeRow;
use sstg_tables::visits::Layer;

use super::INK;
use super::draw::{Anchor, Figure, Rgb, text_width};

/// Outside the navigable space: walls, furniture, the outdoors.
const BLOCKED: Rgb = [150, 154, 160];
/// The navigable space.
const FREE: Rgb = [246, 247, 249];
const NODE: Rgb = [170, 175, 185];
const PATH: Rgb = [40, 90, 200];

/// Where a map is drawn on a figure: its origin in pixels and its scale.
#[derive(Debug, Clone, Copy)]
struct View {
    x0: f64,
    y0: f64,
    lo: Point3<f64>,
    hi: Point3<f64>,
    px_per_m: f64,
}

impl View {
    fn x(&self, x: f64) -> f64 {
        self.x0 + (x - self.lo.x) * self.px_per_m
    }
    fn y(&self, y: f64) -> f64 {
        self.y0 + (self.hi.y - y) * self.px_per_m
    }
    fn width(&self) -> f64 {
        (self.hi.x - self.lo.x) * self.px_per_m
    }
    fn height(&self) -> f64 {
        (self.hi.y - self.lo.y) * self.px_per_m
    }
}

/// The ground floor: blocked space dark, navigable space light, so obstacles read as obstacles.
fn floor(fig: &mut Figure, mesh: &NavMesh, v: &View) {
    fig.rect(v.x0, v.y0, v.width(), v.height(), BLOCKED);
    for layer in mesh.layers().iter().filter(|l| l.floor == 0) {
        let vs = layer.vertices();
        for t in layer.triangles() {
            let pts: Vec<(f64, f64)> = t.iter().map(|&i| (v.x(vs[i as usize][0]), v.y(vs[i as usize][1]))).collect();
            fig.polygon(&pts, FREE);
        }
    }
}

/// A scale bar of 1, 2, 5 or 10 m (the longest that fits in about 120 px), its left end at (x, y).
fn scale_bar(fig: &mut Figure, x: f64, y: f64, px_per_m: f64) {
    let metres = [10.0, 5.0, 2.0, 1.0, 0.5].into_iter().find(|m| m * px_per_m <= 120.0).unwrap_or(0.5);
    let len = metres * px_per_m;
    fig.line(x, y, x + len, y, INK, 2.0);
    fig.line(x, y - 4.0, x, y + 4.0, INK, 1.5);
    fig.line(x + len, y - 4.0, x + len, y + 4.0, INK, 1.5);
    fig.text(x + len + 6.0, y + 4.0, &format!("{metres} m"), 10.0, Anchor::Start, INK);
}

/// A legend row: items drawn by `mark` with their labels, left to right from (x, y); returns where it ends.
/// How a legend entry's mark is drawn at (x, y).
type Mark<'a> = &'a dyn Fn(&mut Figure, f64, f64);
/// A legend entry: its mark and its label.
type LegendItem<'a> = (Mark<'a>, String);

fn legend_row(fig: &mut Figure, x: f64, y: f64, items: &[LegendItem<'_>]) -> f64 {
    let mut cx = x;
    for (mark, label) in items {
        mark(fig, cx + 5.0, y - 4.0);
        fig.text(cx + 14.0, y, label, 10.0, Anchor::Start, INK);
        cx += 26.0 + text_width(label, 10.0);
    }
    cx
}

/// The categories a map's legend lists: the six benchmark ones, then, sorted, any other that `shown` names (a
/// vocabulary of the run's own, `detect.categories`).
fn legend_categories<'a>(shown: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut own: Vec<&str> = shown.filter(|c| !sstg_core::categories::is_benchmark_category(c)).collect();
    own.sort_unstable();
    own.dedup();
    sstg_core::categories::CATEGORIES_SORTED.iter().copied().chain(own).collect()
}

/// One scene's semantic map: what `sstg figures` draws.
pub struct SceneMap {
    scene: String,
    mesh: Arc<NavMesh>,
    candidates: Vec<CandidateRow>,
    clusters: Vec<ClusterRow>,
    nodes: Vec<NodeRow>,
}

fn on_floor0(z: f64) -> bool {
    z < 1.5
}

impl SceneMap {
    /// Reads one scene of a run.
    pub fn read(run: &std::path::Path, scene: &str, space: &NavSpace) -> Result<Self> {
        let candidates: Vec<CandidateRow> = read_table(run, Some(scene))?;
        Ok(Self {
            scene: scene.to_owned(),
            mesh: space.mesh(scene)?,
            candidates: candidates.into_iter().filter(|c| c.status == Status::Ok).collect(),
            clusters: read_table(run, Some(scene)).unwrap_or_default(),
            nodes: read_table(run, Some(scene)).unwrap_or_default(),
        })
    }

    fn view(&self, x0: f64, y0: f64, px_per_m: f64) -> View {
        let (lo, hi) = self.mesh.bounds();
        View { x0, y0, lo, hi, px_per_m }
    }

    /// The map itself at `v`: floor, nodes, candidates (small dots), clusters (kept: filled and ringed;
    /// dropped: hollow).
    fn draw(&self, fig: &mut Figure, v: &View, dots: f64) {
        floor(fig, &self.mesh, v);
        for n in self.nodes.iter().filter(|n| n.floor == 0) {
            fig.disc(v.x(n.x_m), v.y(n.y_m), dots * 0.7, NODE);
        }
        for c in &self.candidates {
            if let (Some(x), Some(y), Some(z)) = (c.object_x_m, c.object_y_m, c.object_z_m)
                && on_floor0(z)
            {
                fig.disc(v.x(x), v.y(y), dots, sstg_world::topdown::category_colour(&c.category));
            }
        }
        for k in self.clusters.iter().filter(|k| on_floor0(k.object_z_m)) {
            let c = sstg_world::topdown::category_colour(&k.category);
            if k.retained {
                fig.disc(v.x(k.object_x_m), v.y(k.object_y_m), dots * 3.0, c);
                fig.ring(v.x(k.object_x_m), v.y(k.object_y_m), dots * 3.5, INK);
            } else {
                fig.ring(v.x(k.object_x_m), v.y(k.object_y_m), dots * 3.0, c);
            }
        }
    }

    /// The scene's page: title, category legend with counts, the map, symbol legend and scale bar.
    pub fn figure(&self, px_per_m: f64) -> Figure {
        let (lo, hi) = self.mesh.bounds();
        let map_w = (hi.x - lo.x) * px_per_m;
        let kept = self.clusters.iter().filter(|k| k.retained).count();
        let title = format!(
            "{}: {} grounded candidates, {} fused hypotheses ({kept} kept), {} survey nodes",
            self.scene,
            self.candidates.len(),
            self.clusters.len(),
            self.nodes.len()
        );
        let shown = self.candidates.iter().map(|c| c.category.as_str());
        let cats: Vec<(Rgb, String)> =
            legend_categories(shown.chain(self.clusters.iter().map(|k| k.category.as_str())))
                .into_iter()
                .map(|cat| (sstg_world::topdown::category_colour(cat), self.category_label(cat)))
                .collect();
        let symbols: [(Mark<'_>, &str); 5] = [
            (&|f: &mut Figure, cx, cy| f.disc(cx, cy, 2.0, INK), "candidate (H^R)"),
            (
                &|f: &mut Figure, cx, cy| {
                    f.disc(cx, cy, 5.0, NODE);
                    f.ring(cx, cy, 6.0, INK);
                },
                "kept hypothesis (H^F)",
            ),
            (&|f: &mut Figure, cx, cy| f.ring(cx, cy, 5.0, INK), "dropped hypothesis"),
            (&|f: &mut Figure, cx, cy| f.disc(cx, cy, 1.5, NODE), "survey node"),
            (&|f: &mut Figure, cx, cy| f.rect(cx - 5.0, cy - 5.0, 10.0, 10.0, BLOCKED), "not navigable"),
        ];
        let row_w = |labels: &mut dyn Iterator<Item = f64>| labels.map(|w| 26.0 + w).sum::<f64>();
        let cats_w = row_w(&mut cats.iter().map(|(_, l)| text_width(l, 10.0)));
        let symbols_w = row_w(&mut symbols.iter().map(|(_, l)| text_width(l, 10.0)));
        let w = (map_w.max(cats_w).max(symbols_w).max(text_width(&title, 12.0)) + 60.0).ceil();
        let h = ((hi.y - lo.y) * px_per_m + 150.0).ceil();
        let mut fig = Figure::new(w as usize, h as usize);
        fig.text(w / 2.0, 22.0, &title, 12.0, Anchor::Middle, INK);
        let mut x = 30.0;
        for (colour, label) in cats {
            x = legend_row(&mut fig, x, 46.0, &[(&move |f: &mut Figure, cx, cy| f.disc(cx, cy, 5.0, colour), label)]);
        }
        let v = self.view(30.0, 62.0, px_per_m);
        self.draw(&mut fig, &v, 2.0);
        let y = v.y0 + v.height() + 26.0;
        let items: Vec<LegendItem<'_>> = symbols.iter().map(|(m, l)| (*m, (*l).to_owned())).collect();
        legend_row(&mut fig, 30.0, y, &items);
        scale_bar(&mut fig, 30.0, y + 26.0, px_per_m);
        fig.text(w - 30.0, y + 30.0, "per category: candidates/kept hypotheses", 10.0, Anchor::End, INK);
        fig
    }

    fn category_label(&self, cat: &str) -> String {
        let n = self.candidates.iter().filter(|c| c.category == cat).count();
        let k = self.clusters.iter().filter(|c| c.category == cat && c.retained).count();
        format!("{cat} {n}/{k}")
    }
}

/// Every scene on one page, each at the same scale, in rows.
pub fn overview(maps: &[SceneMap]) -> Figure {
    let px = 8.0;
    let cols = (maps.len() as f64).sqrt().ceil().max(1.0) as usize;
    let (cell_w, cell_h) = maps.iter().fold((0.0f64, 0.0f64), |(w, h), m| {
        let (lo, hi) = m.mesh.bounds();
        (w.max((hi.x - lo.x) * px), h.max((hi.y - lo.y) * px))
    });
    let (cell_w, cell_h) = (cell_w.max(text_width("00000-sstg00 (000/000)", 9.0)) + 20.0, cell_h + 30.0);
    let rows = maps.len().div_ceil(cols);
    let title = format!("{} scenes: grounded candidates (dots) and kept hypotheses (filled), by category", maps.len());
    let w = (cols as f64 * cell_w + 40.0).max(text_width(&title, 12.0) + 40.0).ceil();
    let h = (rows as f64 * cell_h + 100.0).ceil();
    let mut fig = Figure::new(w as usize, h as usize);
    fig.text(w / 2.0, 22.0, &title, 12.0, Anchor::Middle, INK);
    for (i, m) in maps.iter().enumerate() {
        let (c, r) = ((i % cols) as f64, (i / cols) as f64);
        let (x0, y0) = (20.0 + c * cell_w, 50.0 + r * cell_h);
        let kept = m.clusters.iter().filter(|k| k.retained).count();
        fig.text(x0, y0 + 10.0, &format!("{} ({}/{kept})", m.scene, m.candidates.len()), 9.0, Anchor::Start, INK);
        m.draw(&mut fig, &m.view(x0, y0 + 16.0, px), 0.8);
    }
    scale_bar(&mut fig, 20.0, h - 24.0, px);
    fig
}

/// The picture of one request: the floor, the start, each visit's leg, its STOP pose (numbered in rank
/// order, with its layer, score and support), the arrow from the STOP toward the object estimate, the
/// estimates themselves, a legend and a scale bar.
pub fn request(mesh: &NavMesh, ep: &Episode, representation: &str, px_per_m: f64) -> Figure {
    let (mut lo, mut hi) = mesh.bounds();
    lo.z = 0.0;
    hi.z = 0.0;
    let map_w = (hi.x - lo.x) * px_per_m;
    let table_h = 18.0 * ep.legs.len() as f64 + 10.0;
    let w = (map_w + 60.0).max(560.0).ceil();
    let h = ((hi.y - lo.y) * px_per_m + 140.0 + table_h).ceil();
    let mut fig = Figure::new(w as usize, h as usize);
    let title = format!("\"{}\" → {} ({representation}, {} visits)", ep.request, ep.category, ep.legs.len());
    fig.text(w / 2.0, 22.0, &title, 13.0, Anchor::Middle, INK);
    let v = View { x0: 30.0, y0: 40.0, lo, hi, px_per_m };
    floor(&mut fig, mesh, &v);
    let colour = sstg_world::topdown::category_colour(&ep.category);
    // Legs first, so markers sit on top.
    for leg in ep.legs.iter().filter(|l| l.visit.reachable) {
        for seg in leg.path.windows(2) {
            fig.line(v.x(seg[0].x), v.y(seg[0].y), v.x(seg[1].x), v.y(seg[1].y), PATH, 2.0);
        }
    }
    for leg in &ep.legs {
        let stop = leg.stop();
        let (sx, sy) = (v.x(stop.x), v.y(stop.y));
        if let Some(o) = leg.object {
            let (ox, oy) = (v.x(o.x), v.y(o.y));
            fig.line(sx, sy, ox, oy, INK, 1.5);
            let (dx, dy) = (ox - sx, oy - sy);
            let len = dx.hypot(dy).max(1e-9);
            let (ux, uy) = (dx / len, dy / len);
            let tip = (ox - ux * 7.0, oy - uy * 7.0);
            fig.polygon(&[(ox, oy), (tip.0 - uy * 4.0, tip.1 + ux * 4.0), (tip.0 + uy * 4.0, tip.1 - ux * 4.0)], INK);
            fig.ring(ox, oy, 6.0, colour);
            fig.disc(ox, oy, 3.0, colour);
        }
        let fill = if leg.visit.layer == Layer::Fused { colour } else { [255, 255, 255] };
        fig.disc(sx, sy, 9.0, fill);
        fig.ring(sx, sy, 9.0, INK);
        fig.text(sx, sy + 4.0, &leg.visit.rank.to_string(), 11.0, Anchor::Middle, INK);
    }
    let start = ep.start;
    fig.rect(v.x(start.x) - 6.0, v.y(start.y) - 6.0, 12.0, 12.0, INK);
    // The visit table, rank by rank, under the map.
    let mut y = v.y0 + v.height() + 24.0;
    for leg in &ep.legs {
        let vis = &leg.visit;
        let what = match vis.layer {
            Layer::Fused => format!("H^F fused hypothesis, Q {:.2}, seen from {} nodes", vis.score, vis.support),
            Layer::Residual => format!("H^R grounded detection, confidence {:.2}", vis.score),
            Layer::Node => format!("camera node, score {:.2}", vis.score),
        };
        let leg_m = vis.leg_m.map_or_else(|| "unreachable".into(), |l| format!("leg {l:.1} m"));
        fig.text(30.0, y, &format!("{}. {what}; {leg_m}", vis.rank), 10.0, Anchor::Start, INK);
        y += 18.0;
    }
    y += 8.0;
    legend_row(
        &mut fig,
        30.0,
        y,
        &[
            (&|f: &mut Figure, cx, cy| f.rect(cx - 5.0, cy - 5.0, 10.0, 10.0, INK), "start".into()),
            (
                &move |f: &mut Figure, cx, cy| {
                    f.disc(cx, cy, 6.0, colour);
                    f.ring(cx, cy, 6.0, INK);
                },
                "STOP from H^F".into(),
            ),
            (&|f: &mut Figure, cx, cy| f.ring(cx, cy, 6.0, INK), "STOP from H^R".into()),
            (&move |f: &mut Figure, cx, cy| f.disc(cx, cy, 3.0, colour), "object estimate".into()),
            (&|f: &mut Figure, cx, cy| f.line(cx - 6.0, cy, cx + 6.0, cy, PATH, 2.0), "leg".into()),
            (&|f: &mut Figure, cx, cy| f.rect(cx - 5.0, cy - 5.0, 10.0, 10.0, BLOCKED), "not navigable".into()),
        ],
    );
    scale_bar(&mut fig, 30.0, y + 24.0, px_per_m);
    fig
}

#[cfg(test)]
mod tests {
    use super::*;
    use sstg_nav::LayerInput;
    use sstg_stages::execute::Leg;
    use sstg_tables::visits::VisitRow;

    fn visit(rank: u32, layer: Layer, x: f64) -> VisitRow {
        VisitRow {
            scene_id: "s".into(),
            variant: "request".into(),
            episode_key: "request".into(),
            rank,
            layer,
            category: "sofa".into(),
            candidate_id: None,
            cluster_id: None,
            node_id: None,
            score: 0.9,
            support: 2,
            stop_x_m: x,
            stop_y_m: 2.0,
            stop_z_m: 0.0,
            stop_yaw_rad: 0.0,
            reachable: true,
            leg_m: Some(x),
            cumulative_m: Some(x),
        }
    }

    #[test]
    fn the_legend_lists_the_six_then_a_vocabulary_of_the_runs_own() {
        let six = sstg_core::categories::CATEGORIES_SORTED.to_vec();
        assert_eq!(legend_categories(["sofa", "chair"].into_iter()), six);
        let mut want = six.clone();
        want.extend(["lamp", "toy"]);
        assert_eq!(legend_categories(["toy", "sofa", "lamp", "toy"].into_iter()), want);
    }

    /// Every visit of a request has its rank drawn, and the picture's labels stay on it without overlapping.
    #[test]
    fn every_visit_is_numbered_and_the_labels_fit() {
        let layer = LayerInput {
            floor: 0,
            z_m: 0.0,
            vertices: vec![[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 5.0, 0.0], [0.0, 5.0, 0.0]],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            has_heights: false,
        };
        let mesh = NavMesh::new(vec![layer], Vec::new()).unwrap();
        let legs = [(1, Layer::Fused, 2.0), (2, Layer::Residual, 5.0), (3, Layer::Residual, 8.0)]
            .into_iter()
            .map(|(rank, layer, x)| Leg {
                visit: visit(rank, layer, x),
                object: Some(Point3::new(x, 3.0, 0.5)),
                path: vec![Point3::new(1.0, 1.0, 0.0), Point3::new(x, 2.0, 0.0)],
                verdict: None,
            })
            .collect();
        let ep = Episode {
            key: "request".into(),
            request: "find the couch".into(),
            category: "sofa".into(),
            start: Point3::new(1.0, 1.0, 0.0),
            legs,
        };
        let fig = request(&mesh, &ep, "fusion_aware", 40.0);
        let texts: Vec<&str> = fig.texts().iter().map(|(_, t)| t.as_str()).collect();
        for rank in ["1", "2", "3"] {
            assert!(texts.contains(&rank), "rank {rank} is drawn: {texts:?}");
        }
        assert!(texts.iter().any(|t| t.contains("find the couch") && t.contains("sofa")), "{texts:?}");
        assert!(texts.iter().any(|t| t.ends_with(" m")), "a scale bar: {texts:?}");
        assert!(super::super::layout_problems(&fig).is_empty(), "{:?}", super::super::layout_problems(&fig));
    }
}
