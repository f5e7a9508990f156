//! Nodes from a trajectory (`ingest.nodes = "trajectory"`): for recordings with no `/survey/node`, the nodes
//! and their views come from the `map → base` track at each colour image's stamp.
//!
//! The images, in stamp order, each with its base pose `(x, y, yaw)`, are cut into nodes by two rules:
//!
//! 1. **Stops.** A run of consecutive images that all lie within `stop_radius_m` of the run's first image and
//!    whose base yaw sweeps at least `turn_deg` (the sum of `|Δyaw|` between consecutive images) is an in-place
//!    turn: it is one node, anchored at its first image. Runs are found greedily from the earliest image, and a
//!    run is as long as the radius allows.
//! 2. **Spacing.** Outside stops, a node opens at the first image after a stop (or the first of the recording)
//!    and again whenever the path travelled since the node's anchor (the sum of the base's steps between
//!    consecutive images) reaches `spacing_m`.
//!
//! A node's pose is its anchor's base pose. Its views are, for each of the four yaw offsets 0/90/180/270° from the
//! anchor's yaw, the node's image whose base yaw is nearest that heading (the earliest on a tie), when it is
//! within `yaw_tolerance_deg`; so a stop-and-turn survey gives up to four views a node at the survey
//! convention's offsets, and a robot driving straight gives one (offset 0) every `spacing_m`. The node's other
//! images are not views; ingest counts them under `dropped.views` as `between_offsets`.
//!
//! On a capture that follows the survey convention (four views at one pose, turned 90° apart) the rule gives the
//! nodes and views `/survey/node` gives, whenever successive nodes lie farther apart than `stop_radius_m`.

use serde::{Deserialize, Serialize};

/// Where ingest's nodes come from (`ingest.nodes`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeSource {
    /// The `/survey/node` messages of the capture convention (`schemas/capture.md`).
    #[default]
    Topic,
    /// The `map → base` track (this module's rule).
    Trajectory,
}

/// The rule's parameters (`ingest.trajectory.*`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryParams {
    /// Path length between node anchors outside stops, metres.
    pub spacing_m: f64,
    /// A stop's images lie within this distance of its first, metres.
    pub stop_radius_m: f64,
    /// A stop's base yaw sweeps at least this much, degrees.
    pub turn_deg: f64,
    /// A view's base yaw lies within this of its offset's heading, degrees.
    pub yaw_tolerance_deg: f64,
}

impl Default for TrajectoryParams {
    fn default() -> Self {
        Self { spacing_m: 0.8, stop_radius_m: 0.1, turn_deg: 180.0, yaw_tolerance_deg: 20.0 }
    }
}

/// One colour image's base pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Base position in the map frame, metres.
    pub x: f64,
    /// See `x`.
    pub y: f64,
    /// Base yaw, radians.
    pub yaw: f64,
}

/// One node: the index of its anchor sample, and the sample chosen at each of the four offsets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrajectoryNode {
    /// The anchor (the node's pose).
    pub anchor: usize,
    /// The samples it spans, `anchor..end`.
    pub end: usize,
    /// The view at offset `k · 90°`, if any image is near enough.
    pub views: [Option<usize>; 4],
}

fn step(a: &Sample, b: &Sample) -> f64 {
    (b.x - a.x).hypot(b.y - a.y)
}

/// `|a − b|` on the circle, radians in [0, π].
fn turn(a: f64, b: f64) -> f64 {
    sstg_core::frames::wrap_angle(b - a).abs()
}

/// The end (exclusive) of the stop that starts at `i`, if one does.
fn stop_at(samples: &[Sample], i: usize, p: &TrajectoryParams) -> Option<usize> {
    let mut sweep = 0.0;
    let mut j = i + 1;
    while j < samples.len() && step(&samples[i], &samples[j]) <= p.stop_radius_m {
        sweep += turn(samples[j - 1].yaw, samples[j].yaw);
        j += 1;
    }
    (sweep >= p.turn_deg.to_radians()).then_some(j)
}

/// The nodes of `samples` (in stamp order) under the module's rule.
pub fn nodes(samples: &[Sample], p: &TrajectoryParams) -> Vec<TrajectoryNode> {
    let mut spans: Vec<(usize, usize)> = Vec::new();
    let mut i = 0;
    let mut open: Option<(usize, f64)> = None; // a spacing node: its anchor and the path since it
    while i < samples.len() {
        if let Some(end) = stop_at(samples, i, p) {
            if let Some((a, _)) = open.take() {
                spans.push((a, i));
            }
            spans.push((i, end));
            i = end;
            continue;
        }
        open = match open {
            None => Some((i, 0.0)),
            Some((a, path)) => {
                let path = path + step(&samples[i - 1], &samples[i]);
                if path >= p.spacing_m {
                    spans.push((a, i));
                    Some((i, 0.0))
                } else {
                    Some((a, path))
                }
            }
        };
        i += 1;
    }
    if let Some((a, _)) = open {
        spans.push((a, samples.len()));
    }
    let tolerance = p.yaw_tolerance_deg.to_radians();
    spans
        .into_iter()
        .map(|(anchor, end)| {
            let views = std::array::from_fn(|k| {
                let heading = samples[anchor].yaw + k as f64 * std::f64::consts::FRAC_PI_2;
                (anchor..end)
                    .map(|s| (turn(heading, samples[s].yaw), s))
                    .filter(|(d, _)| *d <= tolerance)
                    .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                    .map(|(_, s)| s)
            });
            TrajectoryNode { anchor, end, views }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn at(x: f64, y: f64, yaw: f64) -> Sample {
        Sample { x, y, yaw }
    }

    /// The survey convention (four views 90° apart at each stop) gives one node a stop, its views in offset order.
    #[test]
    fn stop_and_turn_gives_the_survey_nodes() {
        let mut s = Vec::new();
        for n in 0..3 {
            for v in 0..4 {
                s.push(at(f64::from(n) * 0.5, 1.0, f64::from(v) * FRAC_PI_2));
            }
        }
        let got = nodes(&s, &TrajectoryParams::default());
        assert_eq!(got.len(), 3);
        for (n, node) in got.iter().enumerate() {
            assert_eq!(node.anchor, 4 * n);
            assert_eq!(node.views, [Some(4 * n), Some(4 * n + 1), Some(4 * n + 2), Some(4 * n + 3)]);
        }
    }

    /// Driving straight at 0.25 m between images gives a node every 1.0 m (the first image at or past 0.8 m of
    /// path) with one view; a turn in place on the way is a node of its own, with the image nearest each offset.
    #[test]
    fn driving_and_a_stop() {
        let mut s: Vec<Sample> = (0..8).map(|i| at(f64::from(i) * 0.25, 0.0, 0.0)).collect();
        // At x = 2.0: a full turn in 10° steps, then on along x.
        s.extend((0..36).map(|k| at(2.0, 0.0, (f64::from(k) * 10.0).to_radians())));
        s.extend((1..10).map(|i| at(2.0 + f64::from(i) * 0.25, 0.0, 0.0)));
        let got = nodes(&s, &TrajectoryParams::default());
        let spans: Vec<(usize, usize)> = got.iter().map(|n| (n.anchor, n.end)).collect();
        assert_eq!(spans, vec![(0, 4), (4, 8), (8, 44), (44, 48), (48, 52), (52, 53)], "{got:?}");
        assert_eq!(got[0].views, [Some(0), None, None, None]);
        // The stop: 0°, then the 9th, 18th and 27th image of the turn (90°, 180°, 270°).
        assert_eq!(got[2].views, [Some(8), Some(17), Some(26), Some(35)]);
    }

    /// A yaw beyond the tolerance of every offset gives no view there; an empty track gives no nodes.
    #[test]
    fn tolerance_and_empty() {
        let s = [at(0.0, 0.0, 0.0), at(0.0, 0.0, 0.8), at(0.0, 0.0, 1.6), at(0.0, 0.0, 3.2), at(0.0, 0.0, 4.8)];
        let got = nodes(&s, &TrajectoryParams::default());
        assert_eq!(got.len(), 1);
        // 1.6 rad is 1.7° from 90°; 3.2 rad 3.4° from 180°; 4.8 rad 5.0° from 270°; 0.8 rad is nowhere near.
        assert_eq!(got[0].views, [Some(0), Some(2), Some(3), Some(4)]);
        assert!(nodes(&[], &TrajectoryParams::default()).is_empty());
    }
}
