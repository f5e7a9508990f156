//! The paper's evaluator-side studies (REFERENCE.md §1.4, §9): destinations made from the goals themselves
//! or labelled by the evaluator, each scored in distance mode (the nearest reachable labelled node).
//!
//! * **target-view coverage**: one node per goal instance at its highest-IoU viewpoint (`target_view`);
//! * **independent oracle**: the goal-independent topology nodes labelled with every category whose goal is
//!   within 1.0 m (`independent_oracle`), and its **density** prefixes (`density_0.25` … `density_1`) in
//!   farthest-point order, `nodes[:max(1, ceil(n·f))]`;
//! * **corruption grid** on the target-view nodes: retained fraction × dropout × false positives × seeds, with
//!   CPython's `random` in the authors' draw order (`stress_keep…_drop…_fp…_seed…`).

use std::collections::BTreeMap;

use nalgebra::Point3;
use sstg_core::categories::CATEGORIES;
use sstg_nav::NavMesh;
use sstg_stages::navspace::NavSpace;
use sstg_tables::episodes::EpisodeRow;
use sstg_tables::goals::GoalRow;
use sstg_tables::nodes::NodeRow;
use sstg_tables::outcomes::Failure;
use sstg_tables::outcomes::OutcomeRow;
use sstg_tables::variants::{Policy, Recovery, Representation, Study, VariantRow};

use crate::error::{Error, Result};
use sstg_tables::Table as _;
use sstg_tables::io::TableWriter;

fn stage_error(e: sstg_tables::Error) -> Error {
    Error::Stages(e.into())
}

/// A lock whose holder panicked (the panic itself is reported by the thread pool).
fn poisoned() -> Error {
    Error::BadInput("a thread panicked in the studies".into())
}
use crate::evaluate::{Score, missing, row};
use crate::metrics::{Goals, HABITAT, PAPER};
use crate::pyrandom::PyRandom;
use sstg_stage_api::{Ctx, Input, Port, Report, Stage};

/// The stage: the studies alone (a pipeline's `studies`; `sstg stage evaluate` runs them with the evaluation).
pub struct Studies;

impl Stage for Studies {
    type Params = Params;
    type Error = Error;
    const NAME: &'static str = "studies";
    /// 2: the variants' factors, lane and vocabularies.
    /// 3: geodesics from the corner graph (exact where polyanya was not).
    const VERSION: u32 = 3;
    const ABOUT: &'static str = "Evaluator lane: episodes, goals, nodes → outcomes, variants of target view, independent oracle, density, corruption";
    const OUTPUTS: &'static [Port] = &[Port::table::<OutcomeRow>(), Port::table::<VariantRow>()];
    const NAV: bool = true;
    const EVALUATOR: bool = true;

    fn check(p: &Params) -> Result<()> {
        Ok(p.check()?)
    }

    fn inputs(_: &Params) -> Result<Vec<Input>> {
        Ok(vec![Input::table::<EpisodeRow>(), Input::table::<GoalRow>(), Input::table::<NodeRow>()])
    }

    fn run(params: &Params, ctx: &Ctx<'_>) -> Result<Report> {
        let space = ctx.nav::<sstg_stages::navspace::NavSpace>()?;
        let (episodes, goal_rows, nodes): (Vec<EpisodeRow>, Vec<GoalRow>, Vec<NodeRow>) =
            (ctx.read()?, ctx.read()?, ctx.read()?);
        let goals = Goals::new(&goal_rows, |s| space.mesh(s).ok());
        let inputs = StudyInputs { episodes: &episodes, goal_rows: &goal_rows, goals: &goals, nodes: &nodes };
        // Each scene's outcomes are written as its partition as soon as it is scored.
        let writer = std::sync::Mutex::new((TableWriter::<OutcomeRow>::begin(ctx.out).map_err(stage_error)?, 0));
        let variants = run_streaming(&inputs, space, params, &|scene, rows| {
            let mut w = writer.lock().map_err(|_| poisoned())?;
            w.0.write_partition(scene, &rows).map_err(stage_error)?;
            w.1 += rows.len();
            Ok(())
        })?;
        let (writer, outcome_rows) = writer.into_inner().map_err(|_| poisoned())?;
        writer.finish().map_err(stage_error)?;
        let mut r = Report::default();
        r.rows.insert(OutcomeRow::NAME.to_owned(), outcome_rows);
        ctx.put(&mut r, &variants)?;
        r.summary = format!("studies: {outcome_rows} outcome rows for {} variants", variants.len());
        Ok(r)
    }
}

/// Study parameters (the authors' grids).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Density fractions.
    pub density_fractions: Vec<f64>,
    /// Run the corruption grid.
    pub corruption: bool,
    /// Retained fractions.
    pub keep: Vec<f64>,
    /// Label dropout probabilities.
    pub dropout: Vec<f64>,
    /// False-positive probabilities.
    pub false_positive: Vec<f64>,
    /// Seeds 0..n.
    pub seeds: u32,
    /// Label radius of the independent oracle, metres.
    pub label_radius_m: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            density_fractions: vec![0.25, 0.5, 0.75, 1.0],
            corruption: true,
            keep: vec![1.0, 0.75, 0.5, 0.25],
            dropout: vec![0.0, 0.1, 0.25, 0.5],
            false_positive: vec![0.0, 0.05, 0.15],
            seeds: 20,
            label_radius_m: 1.0,
        }
    }
}

impl Params {
    /// The grids within bounds: fractions and probabilities in [0, 1] (density fractions in (0, 1]), at most
    /// 10,000 seeds, a positive label radius.
    ///
    /// # Errors
    /// The first parameter out of bounds, named.
    pub fn check(&self) -> sstg_stages::Result<()> {
        use sstg_stage_api::bounded;
        for &f in &self.density_fractions {
            bounded("study.density_fractions", f, (0.0, true), 1.0)?;
        }
        for (name, list) in [
            ("study.keep", &self.keep),
            ("study.dropout", &self.dropout),
            ("study.false_positive", &self.false_positive),
        ] {
            for &x in list {
                bounded(name, x, (0.0, false), 1.0)?;
            }
        }
        bounded("study.seeds", f64::from(self.seeds), (0.0, false), 10_000.0)?;
        Ok(bounded("study.label_radius_m", self.label_radius_m, (0.0, true), 100.0)?)
    }
}

/// A labelled destination.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledNode {
    /// Id (order of the node set).
    pub id: u32,
    /// Position.
    pub position: Point3<f64>,
    /// Labels.
    pub categories: Vec<String>,
    /// The category the evaluator made it for (target-view nodes): its goal distance is 0.
    pub oracle_category: Option<String>,
}

/// The authors' `mutate_labels` (REFERENCE.md §9), leaving the input unchanged.
pub fn mutate_labels(
    nodes: &[LabelledNode],
    dropout: f64,
    false_positive: f64,
    keep: f64,
    seed: u64,
) -> Vec<LabelledNode> {
    let mut rng = PyRandom::new(seed);
    let mut out = Vec::new();
    for n in nodes {
        if rng.random() > keep {
            continue;
        }
        let mut labels: Vec<String> = n.categories.iter().filter(|_| rng.random() >= dropout).cloned().collect();
        if rng.random() < false_positive {
            let pool: Vec<&str> = CATEGORIES.iter().copied().filter(|c| !labels.iter().any(|l| l == c)).collect();
            if let Some(c) = rng.choice(&pool) {
                labels.push((*c).to_owned());
            }
        }
        out.push(LabelledNode { categories: labels, ..n.clone() });
    }
    out
}

/// One node per goal instance with viewpoints, at its highest-IoU viewpoint (the first on ties).
pub fn target_view_nodes(goals: &[GoalRow], scene: &str) -> Vec<LabelledNode> {
    let mut best: BTreeMap<(&str, i64), &GoalRow> = BTreeMap::new();
    for g in goals.iter().filter(|g| g.scene_id == scene && g.viewpoint_x_m.is_some()) {
        let e = best.entry((g.category.as_str(), g.object_id)).or_insert(g);
        if g.iou.unwrap_or(0.0) > e.iou.unwrap_or(0.0) {
            *e = g;
        }
    }
    best.values()
        .enumerate()
        .map(|(i, g)| LabelledNode {
            id: i as u32,
            position: Point3::new(
                g.viewpoint_x_m.unwrap_or(0.0),
                g.viewpoint_y_m.unwrap_or(0.0),
                g.viewpoint_z_m.unwrap_or(0.0),
            ),
            categories: vec![g.category.clone()],
            oracle_category: Some(g.category.clone()),
        })
        .collect()
}

/// The topology nodes of `scene`, labelled with every category whose goal viewpoints are within `radius_m`.
pub fn oracle_labelled(
    nodes: &[NodeRow],
    scene: &str,
    goals: &Goals<'_>,
    mesh: &NavMesh,
    radius_m: f64,
) -> Vec<LabelledNode> {
    let mut list: Vec<&NodeRow> = nodes.iter().filter(|n| n.scene_id == scene).collect();
    list.sort_by_key(|n| n.node_id);
    list.iter()
        .map(|n| {
            let p = Point3::new(n.x_m, n.y_m, n.z_m);
            let categories = CATEGORIES
                .iter()
                .filter(|c| goals.within(mesh, scene, c, &p, radius_m))
                .map(|c| (*c).to_owned())
                .collect();
            LabelledNode { id: n.node_id, position: p, categories, oracle_category: None }
        })
        .collect()
}

/// Distance mode: the nearest reachable node labelled with the episode's category (first on ties), given
/// the start's distance to each node by id. Only a node the evaluator made for the category
/// (`oracle_category`) has goal distance 0; a predicted label is measured like any other position.
pub fn score_nearest(
    nodes: &[LabelledNode],
    dist: &BTreeMap<u32, Option<f64>>,
    ep: &EpisodeRow,
    goals: &Goals<'_>,
    mesh: &NavMesh,
    protocol: &crate::metrics::Protocol,
) -> Score {
    let mut best: Option<(&LabelledNode, f64)> = None;
    for n in nodes.iter().filter(|n| n.categories.contains(&ep.category)) {
        if let Some(Some(d)) = dist.get(&n.id)
            && best.is_none_or(|(_, b)| *d < b)
        {
            best = Some((n, *d));
        }
    }
    let Some((n, planned)) = best else { return missing(ep.optimal_m) };
    let dtg = if n.oracle_category.as_deref() == Some(ep.category.as_str()) {
        Some(0.0)
    } else {
        goals.dtg(mesh, &ep.scene_id, &ep.category, &n.position)
    };
    let success = protocol.success(dtg);
    Score {
        success,
        spl: crate::metrics::spl(success, ep.optimal_m, planned),
        dtg_m: dtg,
        planned_m: planned,
        success_rank: success.then_some(1),
        attempts: 1,
        accepted_rank: None,
        failure: if success { Failure::None } else { Failure::WrongSemanticCandidate },
        confusion: [0; 4],
    }
}

fn study_variant(name: &str, study: Study, representation: Representation, description: String) -> VariantRow {
    VariantRow {
        variant: name.to_owned(),
        study,
        protocol: PAPER.name,
        lane: "main".into(),
        detector_backend: None,
        detector_profile: None,
        fov_deg: None,
        representation,
        policy: Policy::Nearest,
        depth: false,
        fusion: false,
        recovery: Recovery::None,
        distance: None,
        k_max: 1,
        separation_m: None,
        retention: None,
        decision_rule: None,
        density_fraction: None,
        keep_probability: None,
        semantic_dropout: None,
        false_positive: None,
        corruption_seed: None,
        description,
    }
}

/// What the studies produced.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// `outcomes`.
    pub outcomes: Vec<OutcomeRow>,
    /// `variants`.
    pub variants: Vec<VariantRow>,
}

fn fmt(x: f64) -> String {
    let s = format!("{x}");
    s.trim_end_matches(".0").to_owned()
}

/// Every study over `episodes`.
pub fn run(
    episodes: &[EpisodeRow],
    goal_rows: &[GoalRow],
    goals: &Goals<'_>,
    nodes: &[NodeRow],
    space: &NavSpace,
    params: &Params,
) -> Result<Output> {
    let kept = std::sync::Mutex::new(Vec::new());
    let inputs = StudyInputs { episodes, goal_rows, goals, nodes };
    let variants = run_streaming(&inputs, space, params, &|_, rows| {
        kept.lock().map_err(|_| poisoned())?.extend(rows);
        Ok(())
    })?;
    let mut outcomes = kept.into_inner().map_err(|_| poisoned())?;
    outcomes.sort_by(|a, b| a.scene_id.cmp(&b.scene_id));
    Ok(Output { outcomes, variants })
}

/// The studies' inputs.
#[derive(Clone, Copy)]
pub struct StudyInputs<'a> {
    /// `episodes`.
    pub episodes: &'a [EpisodeRow],
    /// `goals` (evaluator lane).
    pub goal_rows: &'a [GoalRow],
    /// The goals' geodesic index.
    pub goals: &'a Goals<'a>,
    /// `nodes`.
    pub nodes: &'a [NodeRow],
}

/// The studies, handing each scene's outcome rows to `outcomes` as soon as the scene is scored (the stage writes
/// them as that scene's partition, so the grid's rows are never all in memory); returns the variants.
pub fn run_streaming(
    inputs: &StudyInputs<'_>,
    space: &NavSpace,
    params: &Params,
    outcomes: &(dyn Fn(&str, Vec<OutcomeRow>) -> Result<()> + Sync),
) -> Result<Vec<VariantRow>> {
    use rayon::prelude::*;
    let StudyInputs { episodes, goal_rows, goals, nodes } = *inputs;
    let mut scenes: Vec<&str> = episodes.iter().map(|e| e.scene_id.as_str()).collect();
    scenes.sort_unstable();
    scenes.dedup();
    let mut grid: Vec<(f64, f64, f64, u32)> = Vec::new();
    if params.corruption {
        for &k in &params.keep {
            for &d in &params.dropout {
                for &f in &params.false_positive {
                    for s in 0..params.seeds {
                        grid.push((k, d, f, s));
                    }
                }
            }
        }
    }
    let stress_name =
        |(k, d, f, s): (f64, f64, f64, u32)| format!("stress_keep{}_drop{}_fp{}_seed{s}", fmt(k), fmt(d), fmt(f));
    let per_scene: Vec<Result<()>> = scenes
        .par_iter()
        .map(|scene| {
            let mesh = space.mesh(scene)?;
            let target = target_view_nodes(goal_rows, scene);
            let oracle = oracle_labelled(nodes, scene, goals, &mesh, params.label_radius_m);
            let mut sets: Vec<(String, Vec<LabelledNode>)> = vec![("target_view".into(), target.clone())];
            sets.push(("independent_oracle".into(), oracle.clone()));
            for &f in &params.density_fractions {
                let n = ((oracle.len() as f64 * f).ceil() as usize).max(1).min(oracle.len());
                sets.push((format!("density_{}", fmt(f)), oracle[..n].to_vec()));
            }
            for &g in &grid {
                sets.push((stress_name(g), mutate_labels(&target, g.1, g.2, g.0, u64::from(g.3))));
            }
            let mut out = Vec::new();
            let eps: Vec<&EpisodeRow> = episodes.iter().filter(|e| e.scene_id == *scene).collect();
            for ep in eps {
                let start = Point3::new(ep.start_x_m, ep.start_y_m, ep.start_z_m);
                // One distance field from the start serves every node (one pass over the corner graph).
                let field = mesh.snap(&start, 0.5).map(|a| mesh.distance_field(&[a]));
                let dist_to = |nodes: &[LabelledNode], all: bool| -> BTreeMap<u32, Option<f64>> {
                    nodes
                        .iter()
                        .filter(|n| all || n.categories.contains(&ep.category))
                        .map(|n| {
                            (
                                n.id,
                                field.as_ref().and_then(|f| {
                                    mesh.locate(&n.position)
                                        .or_else(|| mesh.snap(&n.position, 0.5))
                                        .and_then(|b| f.to(&mesh, &b))
                                }),
                            )
                        })
                        .collect()
                };
                // Distances to every node that could be chosen: all target-view nodes (a corrupted label can
                // make any of them a candidate for this category), and the topology nodes labelled with it.
                let target_dist = dist_to(&target, true);
                let oracle_dist = dist_to(&oracle, false);
                for (name, set) in &sets {
                    let dist =
                        if name == "target_view" || name.starts_with("stress_") { &target_dist } else { &oracle_dist };
                    for protocol in [PAPER, HABITAT] {
                        let s = score_nearest(set, dist, ep, goals, &mesh, &protocol);
                        out.push(row(scene, name, ep, 1, &protocol, &s));
                    }
                }
            }
            outcomes(scene, out)
        })
        .collect();
    for r in per_scene {
        r?;
    }
    let mut variants = vec![
        study_variant(
            "target_view",
            Study::Coverage,
            Representation::TargetView,
            "one node per goal instance at its highest-IoU viewpoint; nearest reachable".into(),
        ),
        study_variant(
            "independent_oracle",
            Study::Oracle,
            Representation::IndependentOracle,
            format!(
                "topology nodes labelled by the evaluator (goal within {} m); nearest reachable",
                params.label_radius_m
            ),
        ),
    ];
    for &f in &params.density_fractions {
        variants.push(VariantRow {
            density_fraction: Some(f),
            ..study_variant(
                &format!("density_{}", fmt(f)),
                Study::Density,
                Representation::IndependentOracle,
                format!("the first {} of the topology nodes in farthest-point order, evaluator-labelled", fmt(f)),
            )
        });
    }
    for &g in &grid {
        variants.push(VariantRow {
            keep_probability: Some(g.0),
            semantic_dropout: Some(g.1),
            false_positive: Some(g.2),
            corruption_seed: Some(i64::from(g.3)),
            ..study_variant(&stress_name(g), Study::Corruption, Representation::TargetView, format!("target-view nodes kept with p = {}, labels dropped with p = {}, a false label added with p = {}, seed {}", g.0, g.1, g.2, g.3))
        });
    }
    let mut out = Vec::with_capacity(2 * variants.len());
    for v in variants {
        out.push(crate::evaluate::habitat_copy(&v));
        out.push(v);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The authors' `test_label_mutation_is_seeded_and_non_destructive`: under CPython's RNG the output
    /// equals the input, and the input is unchanged.
    #[test]
    fn label_mutation_is_seeded_and_non_destructive() {
        let n = |id: u32, c: &str| LabelledNode {
            id,
            position: Point3::origin(),
            categories: vec![c.into()],
            oracle_category: None,
        };
        let nodes = vec![n(0, "chair"), n(1, "bed")];
        let before = nodes.clone();
        let a = mutate_labels(&nodes, 0.2, 0.5, 0.8, 11);
        assert_eq!(a, mutate_labels(&nodes, 0.2, 0.5, 0.8, 11));
        assert_eq!(nodes, before);
        assert_eq!(a, nodes);
    }
}
