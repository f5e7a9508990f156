//! `sstg figures`: the paper's figures from a run (PNG and SVG): top-down semantic maps per scene (raw
//! candidates and fused clusters over the navmesh, by category), the full-results bar chart with Wilson
//! intervals, the per-category chart, and the density and corruption plots. The chart data are the paper
//! tables' own queries (`pipelines/tables/`), so a figure and its table never disagree.

pub mod draw;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use draw::{Anchor, Figure, Rgb};
use sstg_sql::Session;
use sstg_sql::paper_tables::{self, Grid};
use sstg_stages::navspace::{NavSource, NavSpace};
use sstg_tables::io::read_table;

#[derive(Debug, Args)]
pub struct FiguresArgs {
    /// The run directory.
    #[arg(long)]
    pub run: PathBuf,
    /// Output directory (one .png and one .svg per figure).
    #[arg(long)]
    pub out: PathBuf,
    /// Navigable space for the semantic maps (default: what the run recorded).
    #[arg(long)]
    pub nav: Option<String>,
}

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

async fn table(session: &Session, name: &str) -> Result<Option<Grid>> {
    let t = paper_tables::all().into_iter().find(|t| t.name == name).context("unknown paper table")?;
    let have: Vec<String> = session.tables().iter().map(|t| t.name.clone()).collect();
    if t.needs.iter().any(|n| !have.contains(n)) {
        return Ok(None);
    }
    Ok(Some(paper_tables::grid(session, &t).await?))
}

/// A labelled bar: its value and its interval.
type Bar = (String, f64, Option<(f64, f64)>);

fn bars_with_ci(out: &Path, title: &str, items: &[Bar]) -> Result<()> {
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
        fig.text(cx, ax.y(*v) - 6.0, &format!("{v:.3}"), 10.0, Anchor::Middle, INK);
        for (j, part) in label.split('\n').enumerate() {
            fig.text(cx, ax.y0 + ax.h + 20.0 + 14.0 * j as f64, part, 10.0, Anchor::Middle, INK);
        }
    }
    fig.save(out)
}

fn grouped(out: &Path, title: &str, groups: &[String], series: &[&str], values: &[Vec<Option<f64>>]) -> Result<()> {
    let (w, h) = (240 + 130 * groups.len().max(1), 440);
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
    fig.save(out)
}

fn legend(fig: &mut Figure, x: f64, y: f64, names: &[&str]) {
    let mut cx = x;
    for (i, n) in names.iter().enumerate() {
        fig.rect(cx, y - 9.0, 12.0, 12.0, SERIES[i % SERIES.len()]);
        fig.text(cx + 18.0, y + 1.0, n, 10.0, Anchor::Start, INK);
        cx += 30.0 + 8.0 * n.chars().count() as f64;
    }
}

fn lines(out: &Path, title: &str, xlabel: &str, ylabel: &str, series: &[(String, Vec<(f64, f64)>)]) -> Result<()> {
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
    fig.save(out)
}

fn semantic_map(out: &Path, scene: &str, run: &Path, space: &NavSpace) -> Result<()> {
    let mesh = space.mesh(scene)?;
    let cands: Vec<sstg_tables::candidates::CandidateRow> = read_table(run, Some(scene))?;
    let clusters: Vec<sstg_tables::clusters::ClusterRow> = read_table(run, Some(scene)).unwrap_or_default();
    let (lo, hi) = mesh.bounds();
    let s = 40.0;
    let (w, h) = (((hi.x - lo.x) * s + 60.0) as usize, ((hi.y - lo.y) * s + 100.0) as usize);
    let mut fig = Figure::new(w, h);
    let tx = |x: f64| 30.0 + (x - lo.x) * s;
    let ty = |y: f64| 70.0 + (hi.y - y) * s;
    for layer in mesh.layers().iter().filter(|l| l.floor == 0) {
        let v = layer.vertices();
        for t in layer.triangles() {
            let pts: Vec<(f64, f64)> = t.iter().map(|&i| (tx(v[i as usize][0]), ty(v[i as usize][1]))).collect();
            fig.polygon(&pts, [232, 236, 241]);
        }
    }
    let floor0 = |z: f64| z < 1.5;
    for c in cands.iter().filter(|c| c.status == sstg_tables::candidates::Status::Ok) {
        if let (Some(x), Some(y), Some(z)) = (c.object_x_m, c.object_y_m, c.object_z_m)
            && floor0(z)
        {
            fig.disc(tx(x), ty(y), 2.0, sstg_world::topdown::category_colour(&c.category));
        }
    }
    for k in clusters.iter().filter(|k| floor0(k.object_z_m)) {
        let c = sstg_world::topdown::category_colour(&k.category);
        if k.retained {
            fig.disc(tx(k.object_x_m), ty(k.object_y_m), 6.0, c);
            fig.ring(tx(k.object_x_m), ty(k.object_y_m), 7.0, INK);
        } else {
            fig.ring(tx(k.object_x_m), ty(k.object_y_m), 6.0, c);
        }
    }
    fig.text(
        w as f64 / 2.0,
        24.0,
        &format!("{scene}: candidates (dots), clusters (rings, filled: kept)"),
        10.0,
        Anchor::Middle,
        INK,
    );
    let mut x = 30.0;
    for cat in sstg_core::categories::CATEGORIES_SORTED {
        fig.disc(x + 5.0, 48.0, 5.0, sstg_world::topdown::category_colour(cat));
        fig.text(x + 14.0, 52.0, cat, 10.0, Anchor::Start, INK);
        x += 24.0 + 8.0 * cat.len() as f64;
    }
    fig.save(out)
}

pub fn run(args: &FiguresArgs) -> Result<ExitCode> {
    let written = render(&args.run, &args.out, args.nav.as_deref())?;
    println!("wrote {} figures ({}) as PNG and SVG to {}", written.len(), written.join(", "), args.out.display());
    Ok(ExitCode::SUCCESS)
}

/// Draws every figure the run's tables allow into `out`; returns their names.
pub fn render(run: &Path, out: &Path, nav: Option<&str>) -> Result<Vec<&'static str>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let mut written = Vec::new();
    rt.block_on(async {
        let session = Session::open_run(run).with_context(|| format!("opening run {}", run.display()))?;
        if let Some((_, rows)) = table(&session, "s5_independent").await? {
            let items: Vec<Bar> = rows
                .iter()
                .filter_map(|r| Some((format!("{}\n{}", r[1], r[0]), num(&r[3])?, interval(&r[4]))))
                .collect();
            bars_with_ci(&out.join("results"), "SR with Wilson 95% intervals (paper protocol, k = 1)", &items)?;
            written.push("results");
        }
        if let Some((head, rows)) = table(&session, "s6_category").await? {
            let groups: Vec<String> = rows.iter().map(|r| r[0].clone()).collect();
            let series: Vec<&str> = head[1..].iter().map(String::as_str).collect();
            let values: Vec<Vec<Option<f64>>> =
                (1..head.len()).map(|c| rows.iter().map(|r| r[c].split('/').next().and_then(num)).collect()).collect();
            grouped(&out.join("per_category"), "SR per category", &groups, &series, &values)?;
            written.push("per_category");
        }
        if let Some((_, rows)) = table(&session, "s8_density").await? {
            let sr: Vec<(f64, f64)> = rows.iter().filter_map(|r| Some((num(&r[0])?, num(&r[2])?))).collect();
            let spl: Vec<(f64, f64)> = rows.iter().filter_map(|r| Some((num(&r[0])?, num(&r[3])?))).collect();
            lines(
                &out.join("density"),
                "Oracle semantics on nested topologies",
                "node fraction",
                "SR, SPL",
                &[("SR".into(), sr), ("SPL".into(), spl)],
            )?;
            written.push("density");
        }
        if let Some((head, rows)) = table(&session, "s11_corruption").await?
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
            lines(
                &out.join("corruption"),
                "Mean SR over corrupted oracle labels, all nodes kept",
                "label dropout",
                "SR",
                &series,
            )?;
            written.push("corruption");
        }
        Ok::<_, anyhow::Error>(())
    })?;
    let have_maps = run.join("candidates").is_dir();
    if have_maps {
        let source = NavSource::given_or_recorded(nav, run)?;
        if let Some(source) = source {
            let space = NavSpace::new(source);
            let cands: Vec<sstg_tables::candidates::CandidateRow> = read_table(run, None)?;
            let mut scenes: Vec<&str> = cands.iter().map(|c| c.scene_id.as_str()).collect();
            scenes.sort_unstable();
            scenes.dedup();
            for scene in scenes {
                semantic_map(&out.join(format!("map_{scene}")), scene, run, &space)?;
            }
            written.push("map_<scene>");
        } else {
            eprintln!("note: no navigable space recorded in the run (give --nav): semantic maps skipped");
        }
    }
    Ok(written)
}
