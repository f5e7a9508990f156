//! **evaluate** → `outcomes`, `variants`: every planned variant scored per episode and per k, with oracle
//! feedback (the evaluator says after each visit whether it succeeded) and, for verified variants, autonomous
//! (the first accepted visit ends the episode), under the paper's protocol and habitat-lab's.

use std::collections::BTreeMap;

use nalgebra::Point3;
use sstg_nav::NavMesh;
use sstg_stages::navspace::NavSpace;
use sstg_stages::verify::split_verified;
use sstg_tables::episodes::EpisodeRow;
use sstg_tables::outcomes::Failure;
use sstg_tables::outcomes::OutcomeRow;
use sstg_tables::variants::{Study, VariantRow};
use sstg_tables::verdicts::DecisionRule;
use sstg_tables::verdicts::VerdictRow;
use sstg_tables::visits::VisitRow;

use crate::error::{Error, Result};
use crate::metrics::{Goals, HABITAT, PAPER, Protocol, spl};
use sstg_stage_api::{Ctx, Input, Port, Report, Stage};
use sstg_tables::goals::GoalRow;
use sstg_tables::nodes::NodeRow;

/// Stage name.
pub const NAME: &str = <Evaluate as Stage>::NAME;

/// `[evaluate]`: the evaluator, and whether to run its studies as well.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Run the evaluator-side studies (target view, independent oracle, density, corruption) too. A pipeline
    /// runs them as their own stage (`studies`), so its evaluate stages have this off.
    pub studies: bool,
    /// The studies' grids.
    pub study: crate::studies::Params,
}

impl Default for Params {
    fn default() -> Self {
        Self { studies: true, study: crate::studies::Params::default() }
    }
}

/// The stage.
pub struct Evaluate;

impl Stage for Evaluate {
    type Params = Params;
    type Error = Error;
    const NAME: &'static str = "evaluate";
    /// 2: the variants' factors, lane and vocabularies.
    /// 3: geodesics from the corner graph (exact where polyanya was not).
    const VERSION: u32 = 3;
    const ABOUT: &'static str = "Evaluator lane: visits, verdicts, goals → outcomes (SR, SPL, DTG per k; both \
                                 protocols) and, with studies = true, the studies";
    const OUTPUTS: &'static [Port] = &[Port::table::<OutcomeRow>(), Port::table::<VariantRow>()];
    const NAV: bool = true;
    const EVALUATOR: bool = true;

    fn check(p: &Params) -> Result<()> {
        Ok(p.study.check()?)
    }

    fn inputs(params: &Params) -> Result<Vec<Input>> {
        let mut v = vec![
            Input::table::<EpisodeRow>(),
            Input::table::<GoalRow>(),
            Input::table::<VisitRow>(),
            Input::table::<VariantRow>(),
            Input::table::<VerdictRow>().optional(),
        ];
        if params.studies {
            v.push(Input::table::<NodeRow>());
        }
        Ok(v)
    }

    fn run(params: &Params, ctx: &Ctx<'_>) -> Result<Report> {
        let space = ctx.nav::<sstg_stages::navspace::NavSpace>()?;
        let (episodes, goal_rows, visits): (Vec<EpisodeRow>, Vec<GoalRow>, Vec<VisitRow>) =
            (ctx.read()?, ctx.read()?, ctx.read()?);
        let mut r = Report::default();
        let verdicts: Vec<VerdictRow> = ctx.read_optional()?;
        if !ctx.has(<VerdictRow as sstg_tables::Table>::NAME) {
            r.notes.push("no verdicts table (the verify stage makes it): scoring with oracle feedback only".into());
        }
        let plan_variants: Vec<VariantRow> = ctx
            .read::<VariantRow>()?
            .into_iter()
            .filter(|v| {
                v.protocol == sstg_tables::outcomes::Protocol::Paper && matches!(v.study, Study::Single | Study::Topk)
            })
            .collect();
        let goals = Goals::new(&goal_rows, |s| space.mesh(s).ok());
        // Goal distances computed by earlier runs on the same goals and navigable space (a re-fusion's STOP poses
        // are mostly its candidates'): read back, and the new ones kept.
        let nav_digest = ctx.digests.get("world").or_else(|| ctx.digests.get("nav")).map(String::as_str);
        let kept =
            crate::dtg_store::path(ctx.answers.as_deref(), ctx.digests.get("goals").map(String::as_str), nav_digest);
        let had = kept.as_deref().map(crate::dtg_store::read).unwrap_or_default();
        goals.remember(had.iter().cloned());
        let mut o = run(&episodes, &goals, &visits, &verdicts, &plan_variants, space)?;
        if params.studies {
            let nodes: Vec<NodeRow> = ctx.read()?;
            let s = crate::studies::run(&episodes, &goal_rows, &goals, &nodes, space, &params.study)?;
            o.outcomes.extend(s.outcomes);
            o.variants.extend(s.variants);
        }
        ctx.put(&mut r, &o.outcomes)?;
        ctx.put(&mut r, &o.variants)?;
        if let Some(path) = &kept
            && let Err(e) = crate::dtg_store::write(path, &had, &goals.known())
        {
            // Keeping them is an optimisation: said, and the stage goes on.
            r.notes.push(format!("{}: keeping the goal distances: {e}", path.display()));
        }
        r.figure("goal_distance_queries", goals.queries());
        r.summary = format!(
            "evaluate: {} outcome rows for {} variants over {} episodes ({} goal-distance queries)",
            o.outcomes.len(),
            o.variants.len(),
            episodes.len(),
            goals.queries(),
        );
        goals.free_later();
        sstg_core::drop_later((o, episodes, goal_rows, visits, verdicts));
        Ok(r)
    }
}

/// One visit as the evaluator sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attempt {
    /// Rank in the candidate list (1-based; skipped legs keep theirs).
    pub rank: u32,
    /// Whether the leg was driven.
    pub reachable: bool,
    /// Cumulative planned length after this leg.
    pub cumulative_m: f64,
    /// DTG at the STOP.
    pub dtg_m: Option<f64>,
    /// The verifier's decision, for verified variants.
    pub accept: Option<bool>,
}

/// The outcome fields of one episode at one k.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    /// Success.
    pub success: bool,
    /// SPL.
    pub spl: f64,
    /// DTG where the episode ended.
    pub dtg_m: Option<f64>,
    /// Planned length.
    pub planned_m: f64,
    /// Rank of the first success (oracle) or of the accepted success.
    pub success_rank: Option<u32>,
    /// Legs driven.
    pub attempts: u32,
    /// Rank of the accepted visit (autonomous).
    pub accepted_rank: Option<u32>,
    /// Why it failed.
    pub failure: Failure,
    /// Verifier confusion counts over the attempts.
    pub confusion: [u32; 4],
}

/// Scores one episode at `k` with oracle feedback (REFERENCE.md §6.4): visits recede until one succeeds.
pub fn score_oracle(attempts: &[Attempt], k: u32, optimal_m: f64, protocol: &Protocol) -> Score {
    if attempts.is_empty() {
        return missing(optimal_m);
    }
    let mut last: Option<&Attempt> = None;
    let mut count = 0;
    for a in attempts.iter().filter(|a| a.rank <= k && a.reachable) {
        count += 1;
        last = Some(a);
        if protocol.success(a.dtg_m) {
            return ended_at(a, count, true, None, optimal_m, Failure::None, [0; 4]);
        }
    }
    unfinished(last, count, Failure::WrongSemanticCandidate, [0; 4])
}

/// Scores one episode at `k` autonomously (REFERENCE.md §8): the first accepted visit ends it.
pub fn score_autonomous(attempts: &[Attempt], k: u32, optimal_m: f64, protocol: &Protocol) -> Score {
    if attempts.is_empty() {
        return missing(optimal_m);
    }
    let mut confusion = [0u32; 4]; // TA, FA, FR, TR
    let mut last: Option<&Attempt> = None;
    let mut count = 0;
    for a in attempts.iter().filter(|a| a.rank <= k && a.reachable) {
        count += 1;
        last = Some(a);
        let ok = protocol.success(a.dtg_m);
        let accept = a.accept.unwrap_or(false);
        confusion[match (accept, ok) {
            (true, true) => 0,
            (true, false) => 1,
            (false, true) => 2,
            (false, false) => 3,
        }] += 1;
        if accept {
            return ended_at(
                a,
                count,
                ok,
                Some(a.rank),
                optimal_m,
                if ok { Failure::None } else { Failure::FalseAccept },
                confusion,
            );
        }
    }
    unfinished(last, count, Failure::NoVerifierAccept, confusion)
}

/// The episode ends at attempt `a` (the evaluator's success, or the verifier's accept).
fn ended_at(
    a: &Attempt,
    attempts: u32,
    success: bool,
    accepted_rank: Option<u32>,
    optimal_m: f64,
    failure: Failure,
    confusion: [u32; 4],
) -> Score {
    Score {
        success,
        spl: spl(success, optimal_m, a.cumulative_m),
        dtg_m: a.dtg_m,
        planned_m: a.cumulative_m,
        success_rank: success.then_some(a.rank),
        attempts,
        accepted_rank,
        failure,
        confusion,
    }
}

/// No visit within k ended the episode: it stands where its last driven leg left it.
fn unfinished(last: Option<&Attempt>, attempts: u32, failure: Failure, confusion: [u32; 4]) -> Score {
    Score {
        success: false,
        spl: 0.0,
        dtg_m: last.and_then(|a| a.dtg_m),
        planned_m: last.map_or(0.0, |a| a.cumulative_m),
        success_rank: None,
        attempts,
        accepted_rank: None,
        failure,
        confusion,
    }
}

/// The missing-candidate rule: no candidate of the category was reachable.
pub fn missing(optimal_m: f64) -> Score {
    Score {
        success: false,
        spl: 0.0,
        dtg_m: Some(optimal_m),
        planned_m: 0.0,
        success_rank: None,
        attempts: 0,
        accepted_rank: None,
        failure: Failure::NoSemanticCandidate,
        confusion: [0; 4],
    }
}

/// An outcome row from a score.
pub fn row(scene: &str, variant: &str, ep: &EpisodeRow, k: u32, protocol: &Protocol, s: &Score) -> OutcomeRow {
    OutcomeRow {
        scene_id: scene.to_owned(),
        variant: format!("{variant}{}", protocol.suffix),
        episode_key: ep.episode_key.clone(),
        k,
        category: ep.category.clone(),
        protocol: protocol.name,
        success: s.success,
        spl: s.spl,
        dtg_m: s.dtg_m,
        planned_m: s.planned_m,
        optimal_m: ep.optimal_m,
        success_rank: s.success_rank,
        attempts: s.attempts,
        accepted_rank: s.accepted_rank,
        failure: s.failure,
        true_accepts: s.confusion[0],
        false_accepts: s.confusion[1],
        false_rejects: s.confusion[2],
        true_rejects: s.confusion[3],
    }
}

/// A variant row for the habitat-lab protocol copy of `v`.
pub fn habitat_copy(v: &VariantRow) -> VariantRow {
    VariantRow {
        variant: format!("{}{}", v.variant, HABITAT.suffix),
        protocol: HABITAT.name,
        description: format!("{} (habitat-lab protocol: success below 0.1 m of a viewpoint)", v.description),
        ..v.clone()
    }
}

/// What evaluate produced.
#[derive(Debug, Clone, Default)]
pub struct Output {
    /// `outcomes`.
    pub outcomes: Vec<OutcomeRow>,
    /// `variants`.
    pub variants: Vec<VariantRow>,
    /// DTG computations (goal-distance cache misses).
    pub dtg_queries: usize,
}

/// Scores every planned and verified variant.
pub fn run(
    episodes: &[EpisodeRow],
    goals: &Goals<'_>,
    visits: &[VisitRow],
    verdicts: &[VerdictRow],
    plan_variants: &[VariantRow],
    space: &NavSpace,
) -> Result<Output> {
    use rayon::prelude::*;
    let mut by_variant: BTreeMap<&str, BTreeMap<&str, Vec<&VisitRow>>> = BTreeMap::new();
    for v in visits {
        by_variant.entry(v.variant.as_str()).or_default().entry(v.episode_key.as_str()).or_default().push(v);
    }
    let mut verdict_of: BTreeMap<(&str, &str, u32), bool> = BTreeMap::new();
    let mut verified: BTreeMap<&str, &str> = BTreeMap::new();
    for v in verdicts {
        let Some((base, _)) = split_verified(&v.variant) else {
            return Err(Error::BadInput(format!(
                "verdicts: variant {:?} is not <plan variant>+verify:<rule>",
                v.variant
            )));
        };
        verdict_of.insert((v.variant.as_str(), v.episode_key.as_str(), v.rank), v.accept);
        verified.insert(v.variant.as_str(), base);
    }
    let meshes: BTreeMap<&str, std::sync::Arc<NavMesh>> = {
        let mut scenes: Vec<&str> = episodes.iter().map(|e| e.scene_id.as_str()).collect();
        scenes.sort_unstable();
        scenes.dedup();
        scenes.into_iter().map(|s| Ok((s, space.mesh(s)?))).collect::<Result<_>>()?
    };
    let episode_of: BTreeMap<&str, &EpisodeRow> = episodes.iter().map(|e| (e.episode_key.as_str(), e)).collect();
    goals.prepare(
        visits.iter().filter(|v| v.reachable).filter_map(|v| {
            let ep = episode_of.get(v.episode_key.as_str())?;
            Some((ep.scene_id.as_str(), ep.category.as_str(), Point3::new(v.stop_x_m, v.stop_y_m, v.stop_z_m)))
        }),
        |s| meshes.get(s).cloned(),
    );
    // (variant name, plan variant, autonomous?, k_max)
    let mut jobs: Vec<(String, &str, bool, u32)> = Vec::new();
    let k_of = |name: &str| plan_variants.iter().find(|p| p.variant == name).map_or(1, |p| p.k_max);
    for name in by_variant.keys() {
        jobs.push(((*name).to_owned(), name, false, k_of(name)));
    }
    for (name, base) in &verified {
        if !by_variant.contains_key(base) {
            return Err(Error::BadInput(format!("verdicts for {name} but no visits of plan variant {base}")));
        }
        jobs.push(((*name).to_owned(), base, true, k_of(base)));
    }
    let empty = BTreeMap::new();
    let rows: Vec<Vec<OutcomeRow>> = jobs
        .par_iter()
        .map(|(name, base, autonomous, k_max)| {
            let per_ep = by_variant.get(base).unwrap_or(&empty);
            let mut out = Vec::new();
            for ep in episodes {
                let mesh = &meshes[ep.scene_id.as_str()];
                let attempts: Vec<Attempt> = per_ep
                    .get(ep.episode_key.as_str())
                    .into_iter()
                    .flatten()
                    .map(|v| Attempt {
                        rank: v.rank,
                        reachable: v.reachable,
                        cumulative_m: v.cumulative_m.unwrap_or(0.0),
                        dtg_m: if v.reachable {
                            goals.dtg(
                                mesh,
                                &ep.scene_id,
                                &ep.category,
                                &Point3::new(v.stop_x_m, v.stop_y_m, v.stop_z_m),
                            )
                        } else {
                            None
                        },
                        accept: verdict_of.get(&(name.as_str(), ep.episode_key.as_str(), v.rank)).copied(),
                    })
                    .collect();
                for protocol in [PAPER, HABITAT] {
                    for k in 1..=*k_max {
                        let s = if *autonomous {
                            score_autonomous(&attempts, k, ep.optimal_m, &protocol)
                        } else {
                            score_oracle(&attempts, k, ep.optimal_m, &protocol)
                        };
                        out.push(row(&ep.scene_id, name, ep, k, &protocol, &s));
                    }
                }
            }
            out
        })
        .collect();
    let mut outcomes = Vec::with_capacity(rows.iter().map(Vec::len).sum());
    for r in rows {
        outcomes.extend(r);
    }
    let mut out = Output { outcomes, ..Default::default() };
    for v in plan_variants {
        out.variants.push(v.clone());
        out.variants.push(habitat_copy(v));
    }
    for (name, base) in &verified {
        if let Some(p) = plan_variants.iter().find(|p| p.variant == *base) {
            let rule = split_verified(name).map_or("", |(_, r)| r);
            let v = VariantRow {
                variant: (*name).to_owned(),
                study: Study::Verification,
                decision_rule: Some(rule.parse::<DecisionRule>().map_err(Error::BadInput)?),
                description: format!(
                    "{}, autonomous: the first visit the verifier accepts ({rule}) ends the episode",
                    p.description
                ),
                ..p.clone()
            };
            out.variants.push(habitat_copy(&v));
            out.variants.push(v);
        }
    }
    out.dtg_queries = goals.queries();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(rank: u32, cum: f64, dtg: f64, accept: Option<bool>) -> Attempt {
        Attempt { rank, reachable: true, cumulative_m: cum, dtg_m: Some(dtg), accept }
    }

    /// A hand-worked episode: ℓ = 4 m; visit 1 after 5 m misses (DTG 3 m), visit 2 after 8 m succeeds
    /// (DTG 0.5 m). S@1 = 0, S@2 = S@3 = 1, SPL@2 = 4/8 = 0.5; DTG@1 = 3.
    #[test]
    fn oracle_feedback_recedes_until_success() {
        let a = [at(1, 5.0, 3.0, None), at(2, 8.0, 0.5, None), at(3, 12.0, 0.2, None)];
        let s1 = score_oracle(&a, 1, 4.0, &PAPER);
        assert_eq!(
            (s1.success, s1.spl, s1.dtg_m, s1.failure.as_str()),
            (false, 0.0, Some(3.0), "wrong_semantic_candidate")
        );
        let s2 = score_oracle(&a, 2, 4.0, &PAPER);
        assert_eq!((s2.success, s2.spl, s2.success_rank, s2.attempts), (true, 0.5, Some(2), 2));
        assert_eq!(score_oracle(&a, 3, 4.0, &PAPER), s2);
        // habitat-lab's 0.1 m: nothing succeeds.
        assert!(!score_oracle(&a, 3, 4.0, &HABITAT).success);
        // A skipped leg keeps its rank: success is at rank 3 even though only two legs were driven.
        let skipped =
            [Attempt { reachable: false, ..at(1, 0.0, 3.0, None) }, at(2, 5.0, 3.0, None), at(3, 6.0, 0.9, None)];
        let s = score_oracle(&skipped, 3, 4.0, &PAPER);
        assert_eq!((s.success_rank, s.attempts), (Some(3), 2));
        assert_eq!(score_oracle(&[], 1, 4.0, &PAPER), missing(4.0));
        assert_eq!(missing(4.0).dtg_m, Some(4.0));
    }

    #[test]
    fn autonomous_stops_at_the_first_accept() {
        // Visit 1 is right but rejected (FR), visit 2 wrong and accepted (FA): a false accept at rank 2.
        let a = [at(1, 5.0, 0.5, Some(false)), at(2, 8.0, 3.0, Some(true)), at(3, 9.0, 0.1, Some(true))];
        let s = score_autonomous(&a, 3, 4.0, &PAPER);
        assert_eq!(
            (s.success, s.accepted_rank, s.failure.as_str(), s.confusion),
            (false, Some(2), "false_accept", [0, 1, 1, 0])
        );
        assert_eq!(s.dtg_m, Some(3.0));
        let s1 = score_autonomous(&a, 1, 4.0, &PAPER);
        assert_eq!((s1.failure.as_str(), s1.planned_m, s1.confusion), ("no_verifier_accept", 5.0, [0, 0, 1, 0]));
        let good = [at(1, 5.0, 3.0, Some(false)), at(2, 8.0, 0.5, Some(true))];
        let s = score_autonomous(&good, 2, 4.0, &PAPER);
        assert_eq!((s.success, s.spl, s.confusion), (true, 0.5, [1, 0, 0, 1]));
    }
}
