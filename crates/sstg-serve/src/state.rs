//! The interaction state: every request, its legs, the robot's arrivals and their verdicts. It changes only by
//! [`Event`]s, each journalled before it is applied, so replaying the journal rebuilds it exactly.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A pose in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Metres.
    pub x: f64,
    /// Metres.
    pub y: f64,
    /// Metres (the floor's height; 0 on one floor).
    #[serde(default)]
    pub z: f64,
    /// Heading, degrees (0 along +x, counter-clockwise).
    #[serde(default)]
    pub yaw_deg: f64,
}

/// One goal: a STOP pose with what it stands for, as `sstg nav` prints it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// Its rank in the plan it came from (1 = first).
    pub rank: u32,
    /// `fused`, `residual` or `node`.
    pub layer: String,
    /// STOP position, metres.
    pub x: f64,
    /// STOP position, metres.
    pub y: f64,
    /// STOP position, metres.
    pub z: f64,
    /// STOP heading, degrees.
    pub yaw_deg: f64,
    /// Q for a fused hypothesis, the detection's confidence otherwise.
    pub score: f64,
    /// Observing nodes.
    pub support: u32,
    /// Geodesic from where the robot was to here, metres (`None`: unreachable).
    pub leg_m: Option<f64>,
    /// The grounded candidate (H^R) it stands for.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub candidate_id: Option<u32>,
    /// The fused cluster (H^F) it stands for.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub cluster_id: Option<u32>,
    /// The camera node it stands for.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub node_id: Option<u32>,
}

impl Goal {
    /// Whether two goals stand for the same hypothesis.
    pub fn same_hypothesis(&self, other: &Self) -> bool {
        self.layer == other.layer
            && self.candidate_id == other.candidate_id
            && self.cluster_id == other.cluster_id
            && self.node_id == other.node_id
    }
}

/// What the robot reported on arriving at a goal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Arrival {
    /// Where it stopped.
    pub pose: Pose,
    /// Whether the goal was accepted (the object is there).
    pub accepted: bool,
    /// Who decided: `client` (a verdict in the request) or the verifier backend's name.
    pub decided_by: String,
    /// The verifier's answer or the client's note, if any.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub detail: Option<String>,
    /// When it was recorded, milliseconds since the Unix epoch.
    pub at_ms: u64,
}

/// One leg: a goal sent to the robot and, once it got there, its arrival.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Leg {
    /// The goal.
    pub goal: Goal,
    /// The arrival, once reported.
    pub arrival: Option<Arrival>,
}

/// Where a request stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// The robot is on its way to the last leg's goal.
    Navigating,
    /// A goal was accepted.
    Accepted,
    /// Every goal was rejected and no other is left (or K were visited).
    Exhausted,
}

/// A request as kept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// `r` and six or more digits.
    pub id: String,
    /// The scene.
    pub scene_id: String,
    /// The words, or the category asked for.
    pub text: String,
    /// The category they resolved to.
    pub category: String,
    /// The ranking policy.
    pub policy: String,
    /// Visits at most.
    pub k: u32,
    /// Smallest distance between two visits' STOP poses, metres.
    pub separation_m: f64,
    /// Where the robot was, snapped onto the navmesh.
    pub start: Pose,
    /// The ranked goals as first planned.
    pub goals: Vec<Goal>,
    /// The goals sent, in order, with their arrivals.
    pub legs: Vec<Leg>,
    /// Where it stands.
    pub status: Status,
    /// When it was made, milliseconds since the Unix epoch.
    pub created_ms: u64,
}

/// A change of state: the unit of the journal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// A request was answered; its first leg goes to its first goal.
    Request {
        /// The request, with one leg.
        record: Record,
    },
    /// The robot arrived at leg `leg`'s goal.
    Arrival {
        /// The request.
        id: String,
        /// Which leg (0 = the first).
        leg: u32,
        /// What it reported and what was decided.
        arrival: Arrival,
        /// After a rejection, the next goal planned from where the robot stands (`None`: exhausted).
        next: Option<Goal>,
    },
}

/// Every request, by id.
#[derive(Debug, Default)]
pub struct State {
    /// By the number in the id, so r1000000 sorts after r999999.
    requests: BTreeMap<u64, Record>,
}

impl State {
    /// Applies one event (as when it happened, or when replaying the journal).
    pub fn apply(&mut self, event: Event) -> Result<()> {
        match event {
            Event::Request { record } => {
                let n = number(&record.id)
                    .ok_or_else(|| Error::Journal(format!("request id {:?} is not r and digits", record.id)))?;
                if self.requests.contains_key(&n) {
                    return Err(Error::Journal(format!("request {} recorded twice", record.id)));
                }
                self.requests.insert(n, record);
            }
            Event::Arrival { id, leg, arrival, next } => {
                let r = self
                    .requests
                    .get_mut(&number(&id).unwrap_or(u64::MAX))
                    .ok_or_else(|| Error::Journal(format!("arrival for unknown {id}")))?;
                if r.status != Status::Navigating || leg as usize + 1 != r.legs.len() {
                    return Err(Error::Journal(format!("arrival for leg {leg} of {id}, which is not its open leg")));
                }
                let accepted = arrival.accepted;
                if let Some(last) = r.legs.last_mut() {
                    last.arrival = Some(arrival);
                }
                r.status = match (accepted, next) {
                    (true, _) => Status::Accepted,
                    (false, Some(goal)) => {
                        r.legs.push(Leg { goal, arrival: None });
                        Status::Navigating
                    }
                    (false, None) => Status::Exhausted,
                };
            }
        }
        Ok(())
    }

    /// One request.
    pub fn get(&self, id: &str) -> Option<&Record> {
        self.requests.get(&number(id)?)
    }

    /// Every request, oldest first, of one scene or of all.
    pub fn list(&self, scene: Option<&str>) -> Vec<&Record> {
        self.requests.values().filter(|r| scene.is_none_or(|s| r.scene_id == s)).collect()
    }

    /// How many requests there are.
    pub fn len(&self) -> usize {
        self.requests.len()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.requests.is_empty()
    }
}

/// The id of the `n`-th request (from 1).
pub fn request_id(n: usize) -> String {
    format!("r{n:06}")
}

fn number(id: &str) -> Option<u64> {
    id.strip_prefix('r')?.parse().ok()
}

/// Whether request `a` was made before request `b` (both ids).
pub fn is_before(a: &str, b: &str) -> bool {
    matches!((number(a), number(b)), (Some(x), Some(y)) if x < y)
}

/// Whether `s` is a request id.
pub fn is_request_id(s: &str) -> bool {
    s.len() >= 7 && s.len() <= 20 && s.starts_with('r') && s[1..].bytes().all(|b| b.is_ascii_digit())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_order_by_their_number() {
        assert!(is_before(&request_id(999_999), &request_id(1_000_000)));
        assert!(!is_before("r000002", "r000002") && !is_before("x", "r000002"));
        assert!(is_request_id(&request_id(1)) && is_request_id(&request_id(12_345_678)));
        assert!(!is_request_id("r12") && !is_request_id("r00000a") && !is_request_id("q000001"));
    }
}
