//! Arrivals: the robot's verdict, or its views judged by the configured verifier, and after a rejection the next
//! goal planned from where the robot stands.

use std::path::PathBuf;

use nalgebra::Point3;
use serde::Deserialize;
use serde_json::{Value, json};
use sstg_stages::chat::ChatParams;
use sstg_stages::verify::openai::ViewsVerifier;
use sstg_stages::verify::{self as verification, ReplayVerifier, SimVerifier, Verifier as _};
use sstg_tables::variants::Representation;

use super::{Service, goal_of, now_ms, parse_body, request_json, status_word};
use crate::http::{Request, Response};
use crate::state::{Arrival, Event, Goal, Pose, Record, Status};
use crate::views::{self, ViewIn};

/// The verifier backend of arrivals that carry views instead of a verdict.
#[derive(Debug, Clone, Default)]
pub enum VerifierChoice {
    /// None: an arrival carries the client's verdict.
    #[default]
    None,
    /// The embedded world's simulated verifier (a run of the embedded world): it renders the four views at the
    /// robot's pose itself, so an arrival says `"views": "simulated"`.
    Sim {
        /// `gpt54`, `mimo` or `qwen3b`.
        profile: String,
        /// Its seed.
        seed: u64,
    },
    /// Recorded verifier answers (`verify.backend = "replay"`'s JSON Lines), keyed by the goal's candidate
    /// signature, so a goal that was verified in a batch run is judged as it was then: `"views": "recorded"`.
    Replay {
        /// The answers file.
        answers: PathBuf,
    },
    /// A live OpenAI-compatible endpoint, shown the four views the robot posts.
    Live {
        /// The endpoint.
        chat: ChatParams,
        /// The arrival prompt's version.
        prompt: String,
    },
}

/// The verifier, built.
pub(super) enum Verifier {
    None,
    Sim(SimVerifier),
    Replay(ReplayVerifier),
    Live(ViewsVerifier),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum Verdict {
    Accept,
    Reject,
}

/// The body of `POST /v1/requests/{id}/arrival`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArrivalBody {
    leg: Option<u32>,
    pose: Pose,
    verdict: Option<Verdict>,
    note: Option<String>,
    views: Option<Value>,
}

impl Service {
    pub(super) fn arrival(&self, id: &str, req: &Request) -> Response {
        let body: ArrivalBody = match parse_body(req) {
            Ok(b) => b,
            Err(r) => return r,
        };
        if let Err(m) = body.pose.check("pose") {
            return Response::error(422, &m);
        }
        let record = match self.record(id) {
            Ok(r) => r,
            Err(r) => return r,
        };
        let open = record.legs.len() as u32 - 1;
        if record.status != Status::Navigating {
            let said = format!("request {id} is {}; it takes no more arrivals", status_word(record.status));
            return Response::json(409, &json!({"error": said, "status": 409, "request": request_json(&record)}));
        }
        if let Some(leg) = body.leg
            && leg != open
        {
            let said = format!("leg {leg} of {id} is not its open leg ({open}): it was reported already");
            return Response::json(409, &json!({"error": said, "status": 409, "request": request_json(&record)}));
        }
        if body.note.as_ref().is_some_and(|d| d.chars().count() > 1000) {
            return Response::error(422, "\"note\": at most 1000 characters");
        }
        let (accepted, decided_by, detail) = match (&body.verdict, &body.views) {
            (Some(v), None) => (*v == Verdict::Accept, "client".to_owned(), body.note.clone()),
            (None, Some(views)) => match self.verify(&record, body.pose, views) {
                Ok(decided) => decided,
                Err(r) => return r,
            },
            _ => return Response::error(422, "give one of \"verdict\" (\"accept\" or \"reject\") or \"views\""),
        };
        let next = if accepted { None } else { self.next_goal(&record, body.pose) };
        let arrival = Arrival { pose: body.pose, accepted, decided_by, detail, at_ms: now_ms() };
        let mut journal = match self.book.writer() {
            Ok(j) => j,
            Err(r) => return r,
        };
        if self.book.read().ok().and_then(|s| s.get(id).map(|r| r.legs.len())) != Some(record.legs.len()) {
            return Response::error(409, &format!("another arrival for {id} was recorded meanwhile; GET it and retry"));
        }
        if let Err(r) = self.book.commit(&mut journal, Event::Arrival { id: id.to_owned(), leg: open, arrival, next }) {
            return r;
        }
        drop(journal);
        let Some(now) = self.book.read().ok().and_then(|s| s.get(id).cloned()) else {
            return Response::error(500, "the request vanished");
        };
        let mut out = json!({"id": id, "leg": open, "accepted": accepted, "status": now.status});
        match now.status {
            Status::Navigating => {
                out["next"] = serde_json::to_value(&now.legs[now.legs.len() - 1].goal).unwrap_or(Value::Null);
                out["leg"] = json!(now.legs.len() - 1);
            }
            Status::Exhausted => out["exhausted"] = json!(true),
            Status::Accepted => {}
        }
        Response::json(200, &out)
    }

    /// The verifier's decision on an arrival's views: accepted, who decided, and what it saw.
    fn verify(
        &self,
        record: &Record,
        pose: Pose,
        views: &Value,
    ) -> std::result::Result<(bool, String, Option<String>), Response> {
        let category = record.category.as_str();
        let (name, response) = match (&self.verifier, views) {
            (Verifier::Live(v), Value::Array(_)) => {
                let list: Vec<ViewIn> = serde_json::from_value(views.clone())
                    .map_err(|e| Response::error(422, &format!("\"views\": {e}")))?;
                let posted = views::decode(&list).map_err(|m| Response::error(422, &m))?;
                let (response, failed) = v.verify_views(category, &posted);
                if let Some(why) = failed {
                    self.metrics.verifier_call("openai", "error");
                    return Err(Response::error(
                        502,
                        &format!("the verifier at {} failed: {why}; nothing was recorded, retry", v.endpoint()),
                    ));
                }
                ("openai", response)
            }
            (Verifier::Sim(v), Value::String(s)) if s == "simulated" => {
                let goal = &record.legs[record.legs.len() - 1].goal;
                let stop = Point3::new(pose.x, pose.y, pose.z);
                let object = self.object_of(record, goal).unwrap_or_else(|| {
                    let yaw = pose.yaw_deg.to_radians();
                    stop + nalgebra::Vector3::new(yaw.cos(), yaw.sin(), 0.0)
                });
                let request = verification::Request {
                    scene_id: record.scene_id.clone(),
                    category: category.to_owned(),
                    stop,
                    object,
                    signature: verification::signature(&record.scene_id, category, &stop, &object, None),
                };
                let response = v.verify(&request).map_err(|e| {
                    self.metrics.verifier_call("sim", "error");
                    Response::error(500, &format!("the simulated verifier: {e}"))
                })?;
                ("sim", response)
            }
            (Verifier::Replay(v), Value::String(s)) if s == "recorded" => {
                let goal = &record.legs[record.legs.len() - 1].goal;
                let request = self.goal_request(record, goal);
                let response =
                    v.verify(&request).map_err(|e| Response::error(500, &format!("the replay verifier: {e}")))?;
                if response.status == sstg_tables::responses::Status::Missing {
                    self.metrics.verifier_call("replay", "missing");
                    return Err(Response::error(
                        422,
                        &format!(
                            "no recorded answer for this goal (signature {:?}); add it to the answers file, or send \
                             a verdict",
                            request.signature
                        ),
                    ));
                }
                ("replay", response)
            }
            (Verifier::None, _) => {
                return Err(Response::error(
                    422,
                    "this server has no verifier (start it with --verifier sim or openai); send \"verdict\": \"accept\" \
                     or \"reject\"",
                ));
            }
            (Verifier::Sim(_), _) => {
                return Err(Response::error(422, "this server's verifier is simulated: send \"views\": \"simulated\""));
            }
            (Verifier::Replay(_), _) => {
                return Err(Response::error(
                    422,
                    "this server's verifier replays recorded answers: send \"views\": \"recorded\"",
                ));
            }
            (Verifier::Live(_), _) => {
                return Err(Response::error(422, "\"views\": expected the four arrival views, an array"));
            }
        };
        self.metrics.verifier_call(name, "ok");
        let judged = verification::judge(&response, category);
        let accepted = judged.accepts(self.rule);
        let c = judged.checks;
        let detail = json!({
            "rule": self.rule.as_str(), "status": judged.status.as_str(), "visible": c.visible,
            "confidence": judged.answer.as_ref().map(|a| a.confidence), "depth_m": judged.depth,
            "checks": {"visible": c.visible, "confidence": c.confidence, "depth": c.depth, "geometry": c.geometry},
            "answer": response.raw.as_deref().map(|r| r.chars().take(2000).collect::<String>()),
        });
        Ok((accepted, name.to_owned(), Some(detail.to_string())))
    }

    /// What the batch verify stage asks for a goal: its planned stop, its candidate's object estimate and the
    /// candidate's signature (so recorded answers match).
    fn goal_request(&self, record: &Record, goal: &Goal) -> verification::Request {
        let stop = Point3::new(goal.x, goal.y, goal.z);
        let source = self.scenes.get(&record.scene_id).and_then(|s| {
            let id = goal.candidate_id?;
            s.map.candidates.iter().find(|c| c.candidate_id == id)
        });
        let object =
            source.and_then(|c| Some(Point3::new(c.object_x_m?, c.object_y_m?, c.object_z_m?))).unwrap_or_else(|| {
                let yaw = goal.yaw_deg.to_radians();
                stop + nalgebra::Vector3::new(yaw.cos(), yaw.sin(), 0.0)
            });
        verification::Request {
            scene_id: record.scene_id.clone(),
            category: record.category.clone(),
            stop,
            object,
            signature: verification::signature(&record.scene_id, &record.category, &stop, &object, source),
        }
    }

    /// The object estimate behind a goal: its candidate's, else its cluster's.
    fn object_of(&self, record: &Record, goal: &Goal) -> Option<Point3<f64>> {
        let scene = self.scenes.get(&record.scene_id)?;
        if let Some(id) = goal.cluster_id
            && let Some(c) = scene.map.clusters.iter().find(|c| c.cluster_id == id && c.category == record.category)
        {
            return Some(Point3::new(c.object_x_m, c.object_y_m, c.object_z_m));
        }
        let id = goal.candidate_id?;
        let c = scene.map.candidates.iter().find(|c| c.candidate_id == id)?;
        Some(Point3::new(c.object_x_m?, c.object_y_m?, c.object_z_m?))
    }

    /// After a rejection: the best goal not yet visited, planned from where the robot stands (the paper's
    /// recovery: the same ranking, distances from the current pose), at least the request's separation from every
    /// goal already sent (when its policy keeps several). `None` once K goals were sent or none is left.
    fn next_goal(&self, record: &Record, pose: Pose) -> Option<Goal> {
        if record.legs.len() >= record.k as usize {
            return None;
        }
        let scene = self.scenes.get(&record.scene_id)?;
        let representation: Representation = record.policy.parse().ok()?;
        let sent: Vec<&Goal> = record.legs.iter().map(|l| &l.goal).collect();
        let k = (record.k as usize + sent.len()).min(64) as u32;
        let planned =
            self.plan(scene, &record.scene_id, pose, &record.category, representation, k, record.separation_m).ok()?;
        let keeps_several = matches!(representation, Representation::FusionAware | Representation::Raw);
        let far = |g: &Goal, s: &Goal| {
            !keeps_several || ((g.x - s.x).powi(2) + (g.y - s.y).powi(2)).sqrt() >= record.separation_m
        };
        let mut next =
            planned.visits.iter().map(goal_of).find(|g| sent.iter().all(|s| !g.same_hypothesis(s) && far(g, s)))?;
        next.rank = sent.len() as u32 + 1;
        next.leg_m = scene.mesh.geodesic(&planned.start, &Point3::new(next.x, next.y, next.z)).ok().flatten();
        Some(next)
    }
}
