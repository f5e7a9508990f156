//! Perception against the paper: the detection-level statistics the embedded world is checked against (Table S4:
//! items per request, valid-depth fraction, fused/valid ratio; Table S6: per-category difficulty), measured on a
//! run and printed beside the paper's published values, and the outcome checks that say whether the benchmark
//! saturates (SR per variant, the grounding and recovery gains with exact McNemar p).
//!
//! The paper's values are data here, labelled as such; nothing in the world is tuned toward SR or SPL.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use sstg_tables::candidates::CandidateRow;
use sstg_tables::clusters::ClusterRow;
use sstg_tables::detections::DetectionRow;
use sstg_tables::io::read_table;
use sstg_tables::outcomes::OutcomeRow;
use sstg_tables::responses::ResponseRow;

use crate::Result;

/// One row of the paper's Table S4 (supplement), with the retained-cluster count it reports.
#[derive(Debug, Clone, Copy)]
pub struct PaperS4 {
    /// The backend and split, as the paper names it.
    pub label: &'static str,
    /// Our profile that stands in for it.
    pub profile: &'static str,
    /// Camera FoV, degrees.
    pub fov_deg: f64,
    /// Whether the row is the full split (else minival).
    pub full: bool,
    /// Requests.
    pub requests: u32,
    /// Parsed detections.
    pub detections: u32,
    /// Valid-depth candidates.
    pub valid: u32,
    /// Retained fused candidates.
    pub fused: u32,
}

/// Table S4 of the paper (PERCEPTION.md §2).
pub const PAPER_S4: [PaperS4; 6] = [
    PaperS4 {
        label: "GPT-5.4 full",
        profile: "gpt54",
        fov_deg: 120.0,
        full: true,
        requests: 6642,
        detections: 21579,
        valid: 20107,
        fused: 1329,
    },
    PaperS4 {
        label: "GPT-5.4 minival",
        profile: "gpt54",
        fov_deg: 90.0,
        full: false,
        requests: 339,
        detections: 746,
        valid: 674,
        fused: 129,
    },
    PaperS4 {
        label: "GPT-5.4 minival",
        profile: "gpt54",
        fov_deg: 120.0,
        full: false,
        requests: 339,
        detections: 971,
        valid: 922,
        fused: 130,
    },
    PaperS4 {
        label: "MiMo-v2.5 minival",
        profile: "mimo",
        fov_deg: 90.0,
        full: false,
        requests: 339,
        detections: 794,
        valid: 735,
        fused: 125,
    },
    PaperS4 {
        label: "MiMo-v2.5 minival",
        profile: "mimo",
        fov_deg: 120.0,
        full: false,
        requests: 339,
        detections: 1022,
        valid: 969,
        fused: 108,
    },
    PaperS4 {
        label: "Qwen2.5-VL-3B minival",
        profile: "qwen3b",
        fov_deg: 90.0,
        full: false,
        requests: 339,
        detections: 1064,
        valid: 959,
        fused: 315,
    },
];

/// Table S6 of the paper (GPT-5.4, full): SR of camera node, raw and fused per category.
pub const PAPER_S6: [(&str, [f64; 3]); 6] = [
    ("chair", [0.841, 0.974, 0.995]),
    ("bed", [0.891, 0.988, 0.976]),
    ("plant", [0.862, 0.868, 0.941]),
    ("toilet", [0.934, 0.940, 0.940]),
    ("tv_monitor", [0.644, 0.800, 0.778]),
    ("sofa", [0.807, 0.914, 0.893]),
];

/// The paper's SR for the variants we report (GPT-5.4 full, Tables 4, 6 and S5), where it gives one.
const PAPER_SR: [(&str, u32, f64); 7] = [
    ("camera_node", 1, 0.835),
    ("raw", 1, 0.920),
    ("fused", 1, 0.926),
    ("raw_top3_sep2", 3, 0.975),
    ("raw_top3_sep3", 3, 0.975),
    ("fused_top3_sep2", 3, 0.964),
    ("fusion_aware_top3_sep2", 3, 0.975),
];

/// A variant at a visit budget k.
pub type VariantAtK = (&'static str, u32);

/// The paired effects reported for a run: a name, the better (variant, k) and the baseline (variant, k).
pub const EFFECTS: [(&str, VariantAtK, VariantAtK); 3] = [
    ("metric grounding: raw over camera node (k = 1)", ("raw", 1), ("camera_node", 1)),
    ("source-aware fusion: fused over raw (k = 1)", ("fused", 1), ("raw", 1)),
    ("residual recovery: fusion-aware Top-3 S@3 over fused S@1", ("fusion_aware_top3_sep2", 3), ("fused", 1)),
];

/// Whether the statistics report `variant`: those the paper gives an SR for, and those of the paired effects.
fn reported(variant: &str) -> bool {
    PAPER_SR.iter().any(|(v, _, _)| *v == variant) || EFFECTS.iter().any(|(_, a, b)| a.0 == variant || b.0 == variant)
}

/// What a run's perception measured.
#[derive(Debug, Clone, Default)]
pub struct Perception {
    /// Detector requests.
    pub requests: usize,
    /// Parsed (kept) detections.
    pub detections: usize,
    /// Grounded candidates with valid depth and a reachable STOP.
    pub valid: usize,
    /// Candidates with no valid depth in the patch.
    pub no_depth: usize,
    /// Retained clusters.
    pub fused: usize,
    /// SR per (variant, k) of the variants reported (the paper's Tables 4, 6 and S5 rows, and the paired
    /// effects'), protocol `paper`, with episodes.
    pub sr: BTreeMap<(String, u32), (usize, usize)>,
    /// Per category: successes and episodes of camera node, raw, fused (k = 1).
    pub per_category: BTreeMap<String, [(usize, usize); 3]>,
    /// Success per (variant, k) per episode, for the paired tests.
    successes: BTreeMap<(String, u32), BTreeMap<(String, String), bool>>,
}

impl Perception {
    /// Reads the statistics of the run in `run`. Outcomes are optional (a mapping-only run has none).
    pub fn measure(run: &Path) -> Result<Self> {
        let responses: Vec<ResponseRow> = read_table(run, None)?;
        let detections: Vec<DetectionRow> = read_table(run, None)?;
        let candidates: Vec<CandidateRow> = read_table(run, None)?;
        let clusters: Vec<ClusterRow> = read_table(run, None)?;
        let mut p = Self {
            requests: responses.len(),
            detections: detections.iter().filter(|d| d.status == sstg_tables::detections::Status::Ok).count(),
            valid: candidates.iter().filter(|c| c.status == sstg_tables::candidates::Status::Ok).count(),
            no_depth: candidates.iter().filter(|c| c.status == sstg_tables::candidates::Status::NoDepth).count(),
            fused: clusters.iter().filter(|c| c.retained).count(),
            ..Self::default()
        };
        // Only the rows of the variants reported are decoded: the others (the studies', most of the table's two
        // million rows) are dropped by the reader on their variant name alone.
        let mut outcomes: Vec<OutcomeRow> = if sstg_tables::io::table_path::<OutcomeRow>(run).is_dir() {
            sstg_tables::io::read_table_where(run, None, "variant", reported)?
        } else {
            Vec::new()
        };
        outcomes.retain(|o| o.protocol == sstg_tables::outcomes::Protocol::Paper);
        for o in &outcomes {
            let e = p.sr.entry((o.variant.clone(), o.k)).or_default();
            e.0 += usize::from(o.success);
            e.1 += 1;
            p.successes
                .entry((o.variant.clone(), o.k))
                .or_default()
                .insert((o.scene_id.clone(), o.episode_key.clone()), o.success);
            if o.k == 1
                && let Some(i) = ["camera_node", "raw", "fused"].iter().position(|v| *v == o.variant)
            {
                let c = &mut p.per_category.entry(o.category.clone()).or_default()[i];
                c.0 += usize::from(o.success);
                c.1 += 1;
            }
        }
        Ok(p)
    }

    /// Gains, losses and the exact McNemar p of `better` over `base`, paired by episode.
    pub fn paired(&self, better: (&str, u32), base: (&str, u32)) -> Option<(u64, u64, f64)> {
        let a = self.successes.get(&(better.0.to_owned(), better.1))?;
        let b = self.successes.get(&(base.0.to_owned(), base.1))?;
        let (mut gains, mut losses) = (0u64, 0u64);
        for (ep, s) in a {
            match (s, b.get(ep)) {
                (true, Some(false)) => gains += 1,
                (false, Some(true)) => losses += 1,
                _ => {}
            }
        }
        Some((gains, losses, sstg_core::stats::mcnemar_exact(gains, losses)))
    }

    /// SR of one variant at one k.
    pub fn success_rate(&self, variant: &str, k: u32) -> Option<f64> {
        self.sr.get(&(variant.to_owned(), k)).map(|(s, n)| *s as f64 / (*n).max(1) as f64)
    }

    /// The paper's Table S4 row this run stands beside: same profile, FoV and split.
    pub fn paper_row(profile: &str, fov_deg: f64, full: bool) -> Option<&'static PaperS4> {
        PAPER_S4.iter().find(|r| r.profile == profile && r.fov_deg == fov_deg && r.full == full)
    }

    /// The Table S4 row for the run in `run`, from its `run.lock` (profile, FoV, preset of the main lane).
    pub fn paper_row_of_run(run: &Path) -> Option<&'static PaperS4> {
        let lock = crate::run::RunLock::read(run).ok()??;
        let p = &lock.parameters;
        let profile = p.get("detect")?.get("profile")?.as_str()?;
        let fov = p.get("survey")?.get("fov_deg")?.as_f64()?;
        let full = p.get("world")?.get("preset")?.as_str()? == "full";
        Self::paper_row(profile, fov, full)
    }

    /// The statistics as Markdown, beside `paper` when given (±15 % bands marked).
    pub fn markdown(&self, paper: Option<&PaperS4>) -> String {
        let mut md = String::new();
        let ratio = |a: usize, b: usize| a as f64 / b.max(1) as f64;
        let ours = [
            ("items per request", ratio(self.detections, self.requests), 2),
            ("valid-depth fraction (of parsed detections)", ratio(self.valid, self.detections), 3),
            ("fused / valid", ratio(self.fused, self.valid), 3),
        ];
        let _ = writeln!(
            md,
            "Detection level ({} requests, {} parsed detections, {} valid-depth candidates ({} no depth), {} retained \
             clusters):\n",
            self.requests, self.detections, self.valid, self.no_depth, self.fused
        );
        if let Some(r) = paper {
            let theirs = [
                f64::from(r.detections) / f64::from(r.requests),
                f64::from(r.valid) / f64::from(r.detections),
                f64::from(r.fused) / f64::from(r.valid),
            ];
            let _ = writeln!(
                md,
                "| statistic | sstg | paper ({}, {}°) | ratio | within ±15 % |\n|---|---:|---:|---:|---|",
                r.label, r.fov_deg
            );
            for ((name, v, d), t) in ours.iter().zip(theirs) {
                let q = v / t;
                let ok = if (0.85..=1.15).contains(&q) { "yes" } else { "no" };
                let _ = writeln!(md, "| {name} | {v:.d$} | {t:.d$} | {q:.2} | {ok} |", d = *d);
            }
        } else {
            let _ = writeln!(md, "| statistic | sstg |\n|---|---:|");
            for (name, v, d) in ours {
                let _ = writeln!(md, "| {name} | {v:.d$} |");
            }
        }
        if !self.per_category.is_empty() {
            let _ = writeln!(
                md,
                "\nSR per category, k = 1 (paper: GPT-5.4 full, Table S6):\n\n| category | episodes | camera node | raw \
                 | fused | paper camera / raw / fused |\n|---|---:|---:|---:|---:|---|"
            );
            for (cat, paper_sr) in PAPER_S6 {
                let Some(c) = self.per_category.get(cat) else { continue };
                let sr = |(s, n): (usize, usize)| s as f64 / n.max(1) as f64;
                let _ = writeln!(
                    md,
                    "| {cat} | {} | {:.3} | {:.3} | {:.3} | {:.3} / {:.3} / {:.3} |",
                    c[2].1,
                    sr(c[0]),
                    sr(c[1]),
                    sr(c[2]),
                    paper_sr[0],
                    paper_sr[1],
                    paper_sr[2]
                );
            }
        }
        if !self.sr.is_empty() {
            let _ = writeln!(
                md,
                "\nOutcomes (protocol paper; measured, never calibrated; paper: GPT-5.4 full):\n\n| variant | k | SR | \
                 episodes | paper SR |\n|---|---:|---:|---:|---:|"
            );
            for (v, k, paper_sr) in PAPER_SR {
                if let Some((s, n)) = self.sr.get(&(v.to_owned(), k)) {
                    let _ = writeln!(md, "| {v} | {k} | {:.3} | {n} | {paper_sr:.3} |", *s as f64 / (*n).max(1) as f64);
                }
            }
            let _ = writeln!(md, "\n| effect | gains | losses | exact McNemar p |\n|---|---:|---:|---:|");
            for (name, a, b) in EFFECTS {
                if let Some((g, l, p)) = self.paired(a, b) {
                    let _ = writeln!(md, "| {name} | {g} | {l} | {p:.2e} |");
                }
            }
        }
        md
    }
}

/// The sensitivity study's table: for the baseline and each variant (a knob and its factor), the Table S4
/// statistics, SR of camera node, raw and fused, and each paired effect's gains, losses and exact McNemar p;
/// then, per effect, whether its sign and its significance at p < 0.05 hold in every variant, and which knobs
/// move them.
pub fn sensitivity_markdown(baseline: &Perception, variants: &[(String, f64, Perception)]) -> String {
    let mut md = String::new();
    let ratio = |a: usize, b: usize| a as f64 / b.max(1) as f64;
    let effect = |p: &Perception, i: usize| {
        let (_, a, b) = EFFECTS[i];
        p.paired(a, b)
    };
    let cell = |e: Option<(u64, u64, f64)>| e.map_or_else(|| "–".to_owned(), |(g, l, p)| format!("{g}/{l} ({p:.1e})"));
    let sr = |p: &Perception| {
        ["camera_node", "raw", "fused"]
            .iter()
            .map(|v| p.success_rate(v, 1).map_or_else(|| "–".to_owned(), |x| format!("{x:.3}")))
            .collect::<Vec<_>>()
            .join(" / ")
    };
    let _ = writeln!(
        md,
        "| knob | × | items / request | valid-depth | fused / valid | SR camera / raw / fused | grounding gains/losses \
         (p) | fusion | recovery |\n|---|---:|---:|---:|---:|---|---|---|---|"
    );
    let row = |md: &mut String, knob: &str, factor: &str, p: &Perception| {
        let _ = writeln!(
            md,
            "| {knob} | {factor} | {:.2} | {:.3} | {:.3} | {} | {} | {} | {} |",
            ratio(p.detections, p.requests),
            ratio(p.valid, p.detections),
            ratio(p.fused, p.valid),
            sr(p),
            cell(effect(p, 0)),
            cell(effect(p, 1)),
            cell(effect(p, 2)),
        );
    };
    row(&mut md, "(baseline)", "1", baseline);
    for (knob, factor, p) in variants {
        row(&mut md, knob, &format!("{factor}"), p);
    }
    let _ = writeln!(
        md,
        "\n| effect | baseline | sign holds in | significant (p < 0.05) in | moved by |\n|---|---|---:|---:|---|"
    );
    for (i, (name, _, _)) in EFFECTS.iter().enumerate() {
        let Some((g, l, p)) = effect(baseline, i) else { continue };
        let sign = |g: u64, l: u64| (g as i64 - l as i64).signum();
        let (base_sign, base_sig) = (sign(g, l), p < 0.05);
        let (mut same_sign, mut same_sig, mut moved) = (0, 0, Vec::new());
        for (knob, factor, v) in variants {
            let Some((vg, vl, vp)) = effect(v, i) else { continue };
            let (s_ok, p_ok) = (sign(vg, vl) == base_sign, (vp < 0.05) == base_sig);
            same_sign += usize::from(s_ok);
            same_sig += usize::from(s_ok && p_ok);
            if !(s_ok && p_ok) {
                moved.push(format!("{knob} ×{factor}"));
            }
        }
        let verdict = if moved.is_empty() { "robust: no knob moves it".to_owned() } else { moved.join(", ") };
        let direction = match base_sign {
            1 => "gain",
            -1 => "loss",
            _ => "none",
        };
        let _ = writeln!(
            md,
            "| {name} | {direction}, {g}/{l} (p {p:.1e}) | {same_sign} of {n} | {same_sig} of {n} | {verdict} |",
            n = variants.len()
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On the hand-countable tables fixture (tests/sql/paper_tables.slt): 6 requests, 4 kept detections, 4
    /// grounded, 2 retained clusters; camera node 1 0 0 0, raw 1 1 0 0, fused 1 1 1 0 on four chair episodes.
    #[test]
    fn statistics_and_paired_gains_on_the_fixture() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        sstg_tables::sample::write_tables_fixture(dir.path()).unwrap_or_else(|e| panic!("{e}"));
        let p = Perception::measure(dir.path()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((p.requests, p.detections, p.valid, p.fused), (6, 4, 4, 2));
        assert_eq!(p.success_rate("raw", 1), Some(0.5));
        assert_eq!(p.paired(("raw", 1), ("camera_node", 1)).map(|x| (x.0, x.1)), Some((1, 0)));
        assert_eq!(p.paired(("fused", 1), ("raw", 1)).map(|x| (x.0, x.1)), Some((1, 0)));
        assert_eq!(p.per_category["chair"], [(1, 4), (2, 4), (3, 4)]);
        let row = Perception::paper_row("gpt54", 120.0, true).unwrap_or_else(|| panic!("no row"));
        let md = p.markdown(Some(row));
        assert!(md.contains("| items per request | 0.67 | 3.25 | 0.21 | no |"), "{md}");
        assert!(md.contains("| chair | 4 | 0.250 | 0.500 | 0.750 |"), "{md}");
        assert!(Perception::paper_row("qwen3b", 120.0, true).is_none());
    }

    /// The sensitivity table: a variant whose fusion gain turns into a loss is named under that effect, and an
    /// effect no variant moves is called robust.
    #[test]
    fn the_sensitivity_table_names_the_knobs_that_move_an_effect() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        sstg_tables::sample::write_tables_fixture(dir.path()).unwrap_or_else(|e| panic!("{e}"));
        let base = Perception::measure(dir.path()).unwrap_or_else(|e| panic!("{e}"));
        // The same run with fused's one gain over raw turned into a loss.
        let mut flipped = base.clone();
        let fused = flipped.successes.get_mut(&("fused".to_owned(), 1)).unwrap_or_else(|| panic!("no fused"));
        let raw = &base.successes[&("raw".to_owned(), 1)];
        let gained = fused.iter().find(|(ep, s)| **s && raw.get(*ep) == Some(&false)).map(|(ep, _)| ep.clone());
        let lost = fused.iter().find(|(ep, s)| !**s && raw.get(*ep) == Some(&true)).map(|(ep, _)| ep.clone());
        assert!(lost.is_none());
        fused.insert(gained.unwrap_or_else(|| panic!("no gain")), false);
        let ok = raw.iter().find(|(_, s)| **s).map_or_else(|| panic!("no raw success"), |(ep, _)| ep.clone());
        fused.insert(ok, false);
        let md =
            sensitivity_markdown(&base, &[("phantoms".into(), 2.0, flipped), ("jitter".into(), 0.5, base.clone())]);
        assert!(md.contains("| (baseline) | 1 | 0.67 |"), "{md}");
        let fusion = md.lines().find(|l| l.starts_with("| source-aware fusion")).unwrap_or_else(|| panic!("{md}"));
        assert!(fusion.contains("| 1 of 2 |") && fusion.ends_with("| phantoms ×2 |"), "{fusion}");
        let grounding = md.lines().find(|l| l.starts_with("| metric grounding")).unwrap_or_else(|| panic!("{md}"));
        assert!(grounding.ends_with("| robust: no knob moves it |"), "{grounding}");
    }
}
