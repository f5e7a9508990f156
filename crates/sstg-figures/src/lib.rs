//! # sstg-figures
//!
//! The paper's figures from a run (PNG and SVG): top-down semantic maps per scene (raw
//! candidates and fused clusters over the navmesh, by category), the full-results bar chart with Wilson
//! intervals, the per-category chart, and the density and corruption plots. The chart data are the paper
//! tables' own queries (`pipelines/tables/`), so a figure and its table never disagree.

//!
//! The `figures` stage ([`stage::Figures`]) draws them in a pipeline, cached like any stage and keyed by the tables
//! they are drawn from; `sstg figures --run R --out DIR` runs it alone. The `example` stage ([`example::Example`])
//! answers the demo's example request from the run, as a Nav2 bag and its picture.

pub mod draw;
mod error;
pub mod example;
pub mod maps;
pub mod stage;

use std::path::Path;

use draw::{Anchor, Figure, Rgb};
pub use error::{Error, Result};
use sstg_sql::Session;
use sstg_sql::paper_tables::{self, Grid};
use sstg_stages::navspace::NavSpace;

const INK: Rgb = [30, 30, 30];
const GRID: Rgb = [220, 220, 220];
const SERIES: [Rgb; 4] = [[66, 103, 172], [222, 129, 46], [84, 160, 90], [190, 60, 60]];

/// Axes of a chart: the plot area and the y range.
struct Axes {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
    ymin: f64,
    ymax: f64,
}

impl Axes {
    fn y(&self, v: f64) -> f64 {
        self.y0 + self.h - (v - self.ymin) / (self.ymax - self.ymin) * self.h
    }

    fn frame(&self, fig: &mut Figure, title: &str, ylabel: &str) {
        fig.text(self.x0 + self.w / 2.0, 24.0, title, 12.0, Anchor::Middle, INK);
        for i in 0..=5 {
            let v = self.ymin + (self.ymax - self.ymin) * f64::from(i) / 5.0;
            let y = self.y(v);
            fig.line(self.x0, y, self.x0 + self.w, y, GRID, 1.0);
            fig.text(self.x0 - 6.0, y + 4.0, &format!("{v:.1}"), 10.0, Anchor::End, INK);
        }
        fig.line(self.x0, self.y0, self.x0, self.y0 + self.h, INK, 1.0);
        fig.line(self.x0, self.y0 + self.h, self.x0 + self.w, self.y0 + self.h, INK, 1.0);
        fig.text(12.0, self.y0 - 10.0, ylabel, 10.0, Anchor::Start, INK);
    }
}

fn num(s: &str) -> Option<f64> {
    s.trim().parse().ok()
}

fn interval(s: &str) -> Option<(f64, f64)> {
    let (a, b) = s.trim().trim_start_matches('[').trim_end_matches(']').split_once(',')?;
    Some((num(a)?, num(b)?))
}

/// The paper tables the charts are drawn from.
const CHARTS: [&str; 4] = ["s5_independent", "s6_category", "s8_density", "s11_corruption"];

/// The result of each chart's table the run can make (name → header and rows), through `kept` when given: after
/// the tables stage, which keeps the same queries under the same keys, no query runs again.
async fn chart_tables(
    session: &Session,
    kept: Option<&paper_tables::Kept<'_>>,
) -> Result<std::collections::BTreeMap<&'static str, Grid>> {
    let all = paper_tables::all();
    let have: Vec<String> = session.tables().iter().map(|t| t.name.clone()).collect();
    let mut names = Vec::new();
    let mut tables = Vec::new();
    for name in CHARTS {
        let t =
            all.iter().find(|t| t.name == name).ok_or_else(|| Error::Internal(format!("no paper table {name:?}")))?;
        if t.needs.iter().all(|n| have.contains(n)) {
            names.push(name);
            tables.push(t);
        }
    }
    let (grids, _, _) = paper_tables::results(session, &tables, kept).await?;
    Ok(names.into_iter().zip(grids).collect())
}

/// A labelled bar: its value and its interval.
type Bar = (String, f64, Option<(f64, f64)>);

/// Figures written, and what breaks their layout rules.
#[derive(Debug, Default)]
pub struct Rendered {
    /// Figure names, in drawing order.
    pub written: Vec<&'static str>,
    /// Layout problems (a label off its canvas or over another), each naming its figure.
    pub problems: Vec<String>,
    /// Where the time went: `charts` (their queries and drawing) and `maps`.
    pub phases: Vec<(&'static str, f64)>,
}

impl Rendered {
    /// Saves `fig` as `out` (.png and .svg) under `name`, noting which layout rules it breaks.
    fn save(&mut self, fig: Figure, out: &Path) -> Result<()> {
        for p in layout_problems(&fig) {
            eprintln!("note: figure {}: {p}", out.display());
            self.problems.push(format!("{}: {p}", out.display()));
        }
        fig.save(out)
    }
}

/// The bar chart: each bar's value label sits above the higher of the bar and its interval, so the two never
/// cross.
fn bars_figure(title: &str, items: &[Bar]) -> Figure {
    let (w, h) = (120 + 160 * items.len().max(1), 420);
    let mut fig = Figure::new(w, h);
    let ax = Axes { x0: 70.0, y0: 50.0, w: w as f64 - 100.0, h: 280.0, ymin: 0.0, ymax: 1.0 };
    ax.frame(&mut fig, title, "SR");
    let slot = ax.w / items.len().max(1) as f64;
    for (i, (label, v, ci)) in items.iter().enumerate() {
        let cx = ax.x0 + slot * (i as f64 + 0.5);
        fig.rect(cx - slot * 0.3, ax.y(*v), slot * 0.6, ax.y(0.0) - ax.y(*v), SERIES[i % SERIES.len()]);
        if let Some((lo, hi)) = ci {
            fig.line(cx, ax.y(*lo), cx, ax.y(*hi), INK, 2.0);
            fig.line(cx - 8.0, ax.y(*lo), cx + 8.0, ax.y(*lo), INK, 2.0);
            fig.line(cx - 8.0, ax.y(*hi), cx + 8.0, ax.y(*hi), INK, 2.0);
        }
        let top = ci.map_or(*v, |(_, hi)| hi.max(*v));
        fig.text(cx, ax.y(top) - 7.0, &format!("{v:.3}"), 11.0, Anchor::Middle, INK);
        for (j, part) in label.split('\n').enumerate() {
            fig.text(cx, ax.y0 + ax.h + 20.0 + 14.0 * j as f64, part, 11.0, Anchor::Middle, INK);
        }
    }
    fig
}

/// What breaks the layout rules of a figure: a text that leaves the canvas, or two texts that overlap.
pub fn layout_problems(fig: &Figure) -> Vec<String> {
    let (w, h) = fig.size();
    let texts = fig.texts();
    let mut out = Vec::new();
    for (b, t) in texts {
        if b[0] < 0.0 || b[1] < 0.0 || b[2] > w as f64 || b[3] > h as f64 {
            out.push(format!("{t:?} leaves the {w}x{h} canvas: {b:?}"));
        }
    }
    for (i, (a, ta)) in texts.iter().enumerate() {
        for (b, tb) in &texts[i + 1..] {
            if a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3] {
                out.push(format!("{ta:?} overlaps {tb:?}"));
            }
        }
    }
    out
}

fn grouped(title: &str, groups: &[String], series: &[&str], values: &[Vec<Option<f64>>]) -> Figure {
    let legend_w: f64 = series.iter().map(|n| 32.0 + draw::text_width(n, 10.0)).sum();
    let w = (240 + 130 * groups.len().max(1)).max((legend_w + 110.0).ceil() as usize);
    let h = 440;
    let mut fig = Figure::new(w, h);
    let ax = Axes { x0: 70.0, y0: 50.0, w: w as f64 - 100.0, h: 280.0, ymin: 0.0, ymax: 1.0 };
    ax.frame(&mut fig, title, "SR");
    let slot = ax.w / groups.len().max(1) as f64;
    let bw = slot * 0.8 / series.len() as f64;
    for (g, name) in groups.iter().enumerate() {
        for (s, vals) in values.iter().enumerate() {
            if let Some(v) = vals[g] {
                let x = ax.x0 + slot * g as f64 + slot * 0.1 + bw * s as f64;
                fig.rect(x, ax.y(v), bw * 0.9, ax.y(0.0) - ax.y(v), SERIES[s % SERIES.len()]);
            }
        }
        fig.text(ax.x0 + slot * (g as f64 + 0.5), ax.y0 + ax.h + 20.0, name, 10.0, Anchor::Middle, INK);
    }
    legend(&mut fig, ax.x0 + 10.0, ax.y0 + ax.h + 45.0, series);
    fig
}

fn legend(fig: &mut Figure, x: f64, y: f64, names: &[&str]) {
    let mut cx = x;
    for (i, n) in names.iter().enumerate() {
        fig.rect(cx, y - 9.0, 12.0, 12.0, SERIES[i % SERIES.len()]);
        fig.text(cx + 18.0, y + 1.0, n, 10.0, Anchor::Start, INK);
        cx += 32.0 + draw::text_width(n, 10.0);
    }
}

fn lines(title: &str, xlabel: &str, ylabel: &str, series: &[(String, Vec<(f64, f64)>)]) -> Figure {
    let (w, h) = (560, 420);
    let mut fig = Figure::new(w, h);
    let ax = Axes { x0: 70.0, y0: 50.0, w: 440.0, h: 280.0, ymin: 0.0, ymax: 1.0 };
    ax.frame(&mut fig, title, ylabel);
    let xs: Vec<f64> = series.iter().flat_map(|(_, p)| p.iter().map(|q| q.0)).collect();
    let (xmin, xmax) = xs.iter().fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
    let span = if xmax > xmin { xmax - xmin } else { 1.0 };
    let px = |x: f64| ax.x0 + (x - xmin) / span * ax.w;
    let mut ticks: Vec<f64> = xs.clone();
    ticks.sort_by(f64::total_cmp);
    ticks.dedup();
    for t in &ticks {
        fig.text(px(*t), ax.y0 + ax.h + 18.0, &format!("{t}"), 10.0, Anchor::Middle, INK);
    }
    fig.text(ax.x0 + ax.w / 2.0, ax.y0 + ax.h + 40.0, xlabel, 10.0, Anchor::Middle, INK);
    for (i, (_, pts)) in series.iter().enumerate() {
        let c = SERIES[i % SERIES.len()];
        for w2 in pts.windows(2) {
            fig.line(px(w2[0].0), ax.y(w2[0].1), px(w2[1].0), ax.y(w2[1].1), c, 2.0);
        }
        for (x, y) in pts {
            fig.disc(px(*x), ax.y(*y), 4.0, c);
        }
    }
    let names: Vec<&str> = series.iter().map(|(n, _)| n.as_str()).collect();
    legend(&mut fig, ax.x0 + 10.0, ax.y0 + ax.h + 65.0, &names);
    fig
}

/// Draws every figure the run's tables allow into `out`, the semantic maps over `space` (none without it), the
/// charts' queries through `kept` when given (the tables stage's store); returns their names, layout problems and
/// where the time went. The `figures` stage calls it with the pipeline's navigable space, whose store keeps the
/// navmeshes it builds.
pub fn render_with(
    run: &Path,
    out: &Path,
    space: Option<&NavSpace>,
    kept: Option<&paper_tables::Kept<'_>>,
) -> Result<Rendered> {
    let created = sstg_core::fsx::OutputDir::create(out).map_err(sstg_core::fsx::io("creating", out))?;
    let mut r = Rendered::default();
    let t = std::time::Instant::now();
    charts(run, out, kept, &mut r)?;
    r.phases.push(("charts", t.elapsed().as_secs_f64()));
    let t = std::time::Instant::now();
    if let Some(space) = space {
        scene_maps(run, out, space, &mut r)?;
    }
    r.phases.push(("maps", t.elapsed().as_secs_f64()));
    created.keep();
    Ok(r)
}

/// The charts: results, per category, density and corruption, each when the run's tables allow it.
fn charts(run: &Path, out: &Path, kept: Option<&paper_tables::Kept<'_>>, r: &mut Rendered) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(sstg_core::fsx::io("starting the async runtime", Path::new(".")))?;
    let mut grids = rt.block_on(async { chart_tables(&Session::open_run(run)?, kept).await })?;
    if let Some((_, rows)) = grids.remove("s5_independent") {
        let items: Vec<Bar> =
            rows.iter().filter_map(|r| Some((format!("{}\n{}", r[1], r[0]), num(&r[3])?, interval(&r[4])))).collect();
        r.save(bars_figure("SR with Wilson 95% intervals (paper protocol, k = 1)", &items), &out.join("results"))?;
        r.written.push("results");
    }
    if let Some((head, rows)) = grids.remove("s6_category") {
        let groups: Vec<String> = rows.iter().map(|r| r[0].clone()).collect();
        let series: Vec<&str> = head[1..].iter().map(String::as_str).collect();
        let values: Vec<Vec<Option<f64>>> =
            (1..head.len()).map(|c| rows.iter().map(|r| r[c].split('/').next().and_then(num)).collect()).collect();
        r.save(grouped("SR per category", &groups, &series, &values), &out.join("per_category"))?;
        r.written.push("per_category");
    }
    if let Some((_, rows)) = grids.remove("s8_density") {
        let sr: Vec<(f64, f64)> = rows.iter().filter_map(|r| Some((num(&r[0])?, num(&r[2])?))).collect();
        let spl: Vec<(f64, f64)> = rows.iter().filter_map(|r| Some((num(&r[0])?, num(&r[3])?))).collect();
        let fig = lines(
            "Oracle semantics on nested topologies",
            "node fraction",
            "SR, SPL",
            &[("SR".into(), sr), ("SPL".into(), spl)],
        );
        r.save(fig, &out.join("density"))?;
        r.written.push("density");
    }
    if let Some((head, rows)) = grids.remove("s11_corruption")
        && let Some(full) = rows.iter().find(|r| num(&r[0]) == Some(1.0))
    {
        let mut series = Vec::new();
        for (fp, label) in [("FP0", "fp 0"), ("FP0.05", "fp 0.05"), ("FP0.15", "fp 0.15")] {
            let pts: Vec<(f64, f64)> = head
                .iter()
                .enumerate()
                .filter(|(_, h)| h.ends_with(&format!(" {fp}")))
                .filter_map(|(i, h)| Some((num(h.trim_start_matches('D').split(' ').next()?)?, num(&full[i])?)))
                .collect();
            series.push((label.to_owned(), pts));
        }
        let fig = lines("Mean SR over corrupted oracle labels, all nodes kept", "label dropout", "SR", &series);
        r.save(fig, &out.join("corruption"))?;
        r.written.push("corruption");
    }
    Ok(())
}

/// The semantic map of every scene with candidates (drawn on rayon's threads, saved in scene order) and their
/// overview page.
fn scene_maps(run: &Path, out: &Path, space: &NavSpace, r: &mut Rendered) -> Result<()> {
    use rayon::prelude::*;
    if !run.join("candidates").is_dir() {
        return Ok(());
    }
    let scenes = sstg_tables::io::partitions::<sstg_tables::candidates::CandidateRow>(run)?;
    let drawn: Vec<(maps::SceneMap, Vec<String>)> = scenes
        .par_iter()
        .map(|scene| {
            let m = maps::SceneMap::read(run, scene, space)?;
            let mut one = Rendered::default();
            one.save(m.figure(40.0), &out.join(format!("map_{scene}")))?;
            Ok((m, one.problems))
        })
        .collect::<Result<_>>()?;
    let mut maps = Vec::with_capacity(drawn.len());
    for (m, problems) in drawn {
        r.problems.extend(problems);
        maps.push(m);
    }
    r.written.push("map_<scene>");
    if maps.len() > 1 {
        r.save(maps::overview(&maps), &out.join("maps_overview"))?;
        r.written.push("maps_overview");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The demo's results chart (minival, its SR and Wilson intervals): every label inside the canvas, none
    /// over another. The old layout put 0.933 on its own error bar; this one cannot.
    #[test]
    fn the_demo_chart_labels_fit_and_do_not_overlap() {
        let items: Vec<Bar> = vec![
            ("evaluator geometry\nOracle".into(), 1.0, Some((0.886, 1.0))),
            ("camera node\nsim-gpt54".into(), 0.733, Some((0.556, 0.858))),
            ("raw RGB-D\nsim-gpt54".into(), 0.933, Some((0.787, 0.982))),
            ("soft fusion\nsim-gpt54".into(), 0.933, Some((0.787, 0.982))),
        ];
        let fig = bars_figure("SR with Wilson 95% intervals (paper protocol, k = 1)", &items);
        assert!(layout_problems(&fig).is_empty(), "{:?}", layout_problems(&fig));
        // And the rule bites: a label drawn over another is reported.
        let mut bad = Figure::new(100, 40);
        bad.text(10.0, 20.0, "0.933", 11.0, Anchor::Start, INK);
        bad.text(20.0, 22.0, "0.787", 11.0, Anchor::Start, INK);
        bad.text(90.0, 20.0, "outside", 11.0, Anchor::Start, INK);
        assert_eq!(layout_problems(&bad).len(), 2, "{:?}", layout_problems(&bad));
    }

    /// Every chart the paper-tables fixture allows (results, per category, density, corruption) keeps its labels
    /// on the canvas and apart.
    #[test]
    fn every_chart_of_the_fixture_keeps_its_layout() {
        let dir = tempfile::tempdir().unwrap();
        sstg_tables::sample::write_tables_fixture(&dir.path().join("run")).unwrap();
        let r = render_with(&dir.path().join("run"), &dir.path().join("figures"), None, None).unwrap();
        assert!(r.written.len() >= 4, "{:?}", r.written);
        assert!(r.problems.is_empty(), "{:?}", r.problems);
    }

    #[test]
    fn text_is_drawn_in_the_embedded_typeface() {
        assert!(draw::text_width("0.933", 11.0) > 20.0, "the font is embedded and has digits");
        assert!(draw::text_width("✓ ✗ Δ ℓ °", 11.0) > 30.0, "and the symbols the tables use");
    }
}
