//! Pipeline files (`pipelines/*.toml`): the inputs, every stage's parameters and the variants, in TOML.
//!
//! Each section is one stage's parameter struct (the paper's values as defaults, unknown keys refused), so a
//! pipeline file reads like the paper's parameter list and `sstg stage NAME --show-params` shows the same keys.
//! `--set section.key=value` changes one value after the file is read.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;
use sstg_stage_api::params;
use sstg_stages::{detect, fuse, ground, ingest, plan, topology, verify};

use crate::error::{Error, Result, io};
pub use sstg_episodes::rearrange::RearrangeSection;
pub use sstg_episodes::world::WorldSection;
pub use sstg_world::survey::SurveySection;

/// A pipeline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// Name; the default run directory is `data/runs/<name>`.
    pub name: String,
    /// One line for people.
    #[serde(default)]
    pub description: String,
    /// The embedded world to generate (or an existing world directory). Absent with `[capture]`.
    #[serde(default)]
    pub world: Option<WorldSection>,
    /// The survey of the embedded world (camera).
    #[serde(default)]
    pub survey: SurveySection,
    /// A recorded survey (a robot's own bags) instead of the embedded world's.
    #[serde(default)]
    pub capture: Option<CaptureSection>,
    /// Recorded model answers for the replay backends.
    #[serde(default)]
    pub replay: ReplaySection,
    /// Topology over the navmesh (farthest-point cover).
    #[serde(default)]
    pub topology: topology::Params,
    /// Survey capture → views.
    #[serde(default)]
    pub ingest: ingest::Params,
    /// Views → detections.
    #[serde(default)]
    pub detect: detect::Params,
    /// Detections → candidates (H^R).
    #[serde(default)]
    pub ground: ground::Params,
    /// Candidates → fused hypotheses (H^F).
    #[serde(default)]
    pub fuse: fuse::Params,
    /// Which of the paper's variants to plan.
    #[serde(default)]
    pub plan: PlanSection,
    /// Arrival verification.
    #[serde(default)]
    pub verify: verify::Params,
    /// The evaluator and its studies.
    #[serde(default)]
    pub evaluate: EvaluateParams,
    /// Table 5's controls: other detectors and cameras on the controls world, scored single-shot.
    #[serde(default, rename = "control")]
    pub controls: Vec<Control>,
    /// The world the controls run on (the paper's: minival).
    #[serde(default)]
    pub controls_world: Option<WorldSection>,
    /// A map-maintenance study instead of the paper's lanes: the world changed, re-surveyed in part, and the
    /// stale, updated and fresh maps scored on the changed world's episodes.
    #[serde(default)]
    pub maintenance: Option<MaintenanceSection>,
    /// What the run renders.
    #[serde(default)]
    pub outputs: Outputs,
}

/// `[maintenance]`: how the world changes (`sstg world rearrange`'s settings), the re-surveys folded into the
/// first survey's map, and the variants scored on each map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaintenanceSection {
    /// The rearrangement's seed.
    pub seed: u64,
    /// Fraction of benchmark objects moved.
    pub moved: f64,
    /// Fraction removed.
    pub removed: f64,
    /// Fraction added.
    pub added: f64,
    /// Re-survey fractions of the first survey's places, each folded into the first survey's map (1.0 is also
    /// the fresh map's survey).
    pub resurvey: Vec<f64>,
    /// The plan variants scored on each map (the paper's names).
    pub variants: Vec<String>,
}

impl Default for MaintenanceSection {
    fn default() -> Self {
        Self {
            seed: 1,
            moved: 0.2,
            removed: 0.1,
            added: 0.1,
            resurvey: vec![0.25, 0.5, 1.0],
            variants: vec!["fused".into()],
        }
    }
}

impl MaintenanceSection {
    /// What the `rearrange` stage needs.
    pub fn rearrange(&self) -> RearrangeSection {
        RearrangeSection { seed: self.seed, moved: self.moved, removed: self.removed, added: self.added }
    }

    /// The checks before anything runs.
    ///
    /// # Errors
    /// [`Error::Spec`] naming the key.
    pub fn check(&self) -> Result<()> {
        for (name, v) in [("moved", self.moved), ("removed", self.removed), ("added", self.added)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::Spec(format!(
                    "maintenance.{name} = {}: expected a fraction in [0, 1]",
                    sstg_core::text::number(v)
                )));
            }
        }
        if self.moved + self.removed > 1.0 {
            return Err(Error::Spec("maintenance.moved + maintenance.removed is more than every object".into()));
        }
        if let Some(f) = self.resurvey.iter().find(|f| !(**f > 0.0 && **f <= 1.0)) {
            return Err(Error::Spec(format!("maintenance.resurvey: {f} is not a fraction in (0, 1]")));
        }
        let mut sorted = self.resurvey.clone();
        sorted.sort_by(f64::total_cmp);
        sorted.dedup();
        if sorted.len() != self.resurvey.len() {
            return Err(Error::Spec("maintenance.resurvey: a fraction is given twice".into()));
        }
        if self.variants.is_empty() {
            return Err(Error::Spec("maintenance.variants: name at least one plan variant".into()));
        }
        policies(&self.variants).map(|_| ())
    }
}

/// `[capture]`: a recorded survey (schemas/capture.md), e.g. a robot's own bags.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaptureSection {
    /// A directory of per-scene recordings, one rosbag2 directory or one `.mcap`; relative to the pipeline file.
    pub path: PathBuf,
    /// Navigable space: `map:FILE` (map_server YAML or Habitat `.navmesh`) or `capture:PATH`; default: the
    /// capture's own `/map`.
    #[serde(default)]
    pub nav: Option<String>,
}

/// `[replay]`: recorded answers (JSON Lines) for `detect.backend = "replay"` and `verify.backend = "replay"`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplaySection {
    /// The detector's answers, one line per node; relative to the pipeline file.
    pub detect: Option<PathBuf>,
    /// The verifier's answers, keyed by candidate signature; relative to the pipeline file.
    pub verify: Option<PathBuf>,
}

/// `[plan]`: the variants, by name, from the paper's set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanSection {
    /// Variant names (`sstg stage plan --show-params` lists the paper's 11).
    pub variants: Vec<String>,
}

impl Default for PlanSection {
    fn default() -> Self {
        Self { variants: plan::paper_policies().into_iter().map(|p| p.name).collect() }
    }
}

/// `[evaluate]`: the evaluator, and whether to run its studies (`sstg stage evaluate` takes the same keys).
pub use sstg_eval::evaluate::Params as EvaluateParams;

/// `[[control]]`: one Table 5 control, its own lane from survey to single-shot scores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Control {
    /// Name; its variants are `<name>/camera_node`, `<name>/raw` and `<name>/fused`.
    pub name: String,
    /// Survey camera FoV, degrees (default: `[survey]`'s).
    #[serde(default)]
    pub fov_deg: Option<f64>,
    /// The detector (default: `[detect]`'s).
    #[serde(default)]
    pub detect: Option<detect::Params>,
    /// Fusion (default: `[fuse]`'s).
    #[serde(default)]
    pub fuse: Option<fuse::Params>,
    /// The survey's pose error (default: `[survey]`'s): a lane per drift gives SR against drift.
    #[serde(default)]
    pub pose_noise: Option<sstg_world::survey::PoseNoise>,
}

/// `[outputs]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Outputs {
    /// Formats of the paper tables in `RUN/tables/`: `md`, `tex`, `csv`.
    pub tables: Vec<sstg_sql::paper_tables::Format>,
    /// Render the figures into `RUN/figures/`.
    pub figures: bool,
    /// Answer the first episode's request from the run into `RUN/example/` (a Nav2 bag and its picture; the
    /// demo sets it).
    pub example: bool,
}

impl Default for Outputs {
    fn default() -> Self {
        use sstg_sql::paper_tables::Format;
        Self { tables: vec![Format::Md, Format::Tex, Format::Csv], figures: true, example: false }
    }
}

/// The plan variants of the paper's set named `names`, in the set's order.
pub fn policies(names: &[String]) -> Result<Vec<plan::Policy>> {
    let all = plan::paper_policies();
    for n in names {
        if !all.iter().any(|p| &p.name == n) {
            return Err(Error::Spec(format!(
                "plan.variants: no variant {n:?}; the paper's are {}",
                all.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", ")
            )));
        }
    }
    Ok(all.into_iter().filter(|p| names.contains(&p.name)).collect())
}

impl Pipeline {
    /// Reads a pipeline file; relative paths in it are made relative to its directory.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(io("reading pipeline file", path))?;
        let mut p = Self::parse(&text).map_err(|e| Error::Spec(format!("{}: {e}", path.display())))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let rebase = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        };
        for w in [&mut p.world, &mut p.controls_world].into_iter().flatten() {
            if let Some(d) = &mut w.dir {
                rebase(d);
            }
        }
        if let Some(c) = &mut p.capture {
            rebase(&mut c.path);
        }
        for f in [&mut p.replay.detect, &mut p.replay.verify].into_iter().flatten() {
            rebase(f);
        }
        Ok(p)
    }

    /// Parses pipeline TOML (paths stay as written).
    pub fn parse(text: &str) -> Result<Self> {
        let p: Self = toml::from_str(text).map_err(|e| Error::Spec(e.to_string()))?;
        p.check()?;
        Ok(p)
    }

    /// Applies `section.key=value` (nested keys with dots; the value is JSON when it parses as JSON).
    pub fn set(&mut self, setting: &str) -> Result<()> {
        let (key, raw) = params::parse_setting(setting)?;
        let mut root = serde_json::to_value(&*self).map_err(|e| Error::Spec(e.to_string()))?;
        let sections: Vec<String> = root.as_object().map(|m| m.keys().cloned().collect()).unwrap_or_default();
        let Some((section, rest)) = key.split_once('.') else {
            return Err(Error::Spec(format!(
                "--set {setting}: expected section.key=value, e.g. fuse.cluster_radius_m=1.5; the sections are {}",
                sections.join(", ")
            )));
        };
        let slot = root.get_mut(section).filter(|v| v.is_object()).ok_or_else(|| {
            Error::Spec(format!("--set {setting}: no section {section:?}; the sections are {}", sections.join(", ")))
        })?;
        let valid =
            params::listing(&*slot).iter().map(|(k, v)| format!("{k} (now {v})")).collect::<Vec<_>>().join(", ");
        let updated = params::apply(section, &*slot, &[(rest.to_owned(), raw.clone())])?;
        *slot = updated;
        if let Some(text) = params::as_text::<Self>(&root, &format!("{section}.{rest}"), &raw) {
            root = text;
        }
        // A key the section leaves out at its default is still a key (`survey.epoch`); the typed section decides,
        // refusing an unknown one with the keys it has.
        let next: Self = serde_json::from_value(root).map_err(|e| {
            if e.to_string().contains("unknown field") {
                Error::Spec(format!(
                    "--set {setting}: {section} has no parameter {rest:?}; its parameters are: {valid}"
                ))
            } else {
                Error::Spec(format!("--set {setting}: {e}"))
            }
        })?;
        next.check()?;
        *self = next;
        Ok(())
    }

    /// The checks a pipeline must pass before anything runs.
    fn check(&self) -> Result<()> {
        if self.name.is_empty() || !sstg_tables::io::is_valid_scene_id(&self.name) {
            return Err(Error::Spec(format!(
                "name {:?}: expected letters, digits, '.', '_' or '-' (it names the run directory)",
                self.name
            )));
        }
        match (&self.world, &self.capture) {
            (None, None) => {
                return Err(Error::Spec(
                    "the pipeline has no input: give [world] (the embedded world) or [capture] (recorded bags)".into(),
                ));
            }
            (Some(_), Some(_)) => {
                return Err(Error::Spec("give [world] or [capture], not both".into()));
            }
            _ => {}
        }
        if self.controls.len() > MAX_CONTROLS {
            return Err(Error::Spec(format!(
                "{} [[control]] lanes: a pipeline holds at most {MAX_CONTROLS} (Table 5 has five; each is a survey and a \
                 mapping lane)",
                self.controls.len()
            )));
        }
        for w in [&self.world, &self.controls_world].into_iter().flatten() {
            if let Some(scenes) = w.scenes
                && scenes > sstg_episodes::world::MAX_SCENES
            {
                return Err(Error::Spec(format!(
                    "world.scenes = {scenes}: at most {} scenes (the full split has 36)",
                    sstg_episodes::world::MAX_SCENES
                )));
            }
            // A world directory is hashed for the cache key: it must be a world, not any directory (`/`).
            if let Some(dir) = &w.dir
                && !dir.join("world.json").is_file()
            {
                return Err(Error::Spec(format!(
                    "world.dir {}: not an sstg world (no world.json); make one with `sstg world generate --out DIR`",
                    dir.display()
                )));
            }
        }
        for fov in std::iter::once(self.survey.fov_deg).chain(self.controls.iter().filter_map(|c| c.fov_deg)) {
            if fov != 90.0 && fov != 120.0 {
                return Err(Error::Spec(format!(
                    "survey FoV {fov}: the paper's cameras are 90 (640×360) and 120 (640×640) degrees"
                )));
            }
        }
        if !(self.survey.scale > 0.0 && self.survey.scale <= 1.0) {
            return Err(Error::Spec(format!("survey.scale {}: expected a value in (0, 1]", self.survey.scale)));
        }
        sstg_world::survey::NodeSubset::parse(&self.survey.nodes)
            .map_err(|e| Error::Spec(format!("survey.nodes {e}")))?;
        let planned = policies(&self.plan.variants)?;
        for v in &self.verify.variants {
            if !planned.iter().any(|p| &p.name == v) {
                return Err(Error::Spec(format!(
                    "verify.variants: {v:?} is not planned; plan.variants are {}",
                    self.plan.variants.join(", ")
                )));
            }
        }
        let mut names: Vec<&str> = self.controls.iter().map(|c| c.name.as_str()).collect();
        names.sort_unstable();
        if let Some([a, _]) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(Error::Spec(format!("two controls are named {a:?}")));
        }
        for n in &names {
            if !sstg_tables::io::is_valid_scene_id(n) {
                return Err(Error::Spec(format!("control name {n:?}: expected letters, digits, '.', '_' or '-'")));
            }
        }
        if !self.controls.is_empty() && self.capture.is_some() {
            return Err(Error::Spec(
                "[[control]] lanes survey the embedded world; they cannot run with [capture]".into(),
            ));
        }
        if let Some(m) = &self.maintenance {
            m.check()?;
            if self.world.is_none() {
                return Err(Error::Spec("[maintenance] rearranges the embedded world: give [world]".into()));
            }
            if !self.controls.is_empty() {
                return Err(Error::Spec("[maintenance] runs its own lanes; it cannot run with [[control]]".into()));
            }
        }
        Ok(())
    }
}

/// The differences between two JSON values, as `key: old → new` lines (keys dotted).
pub fn diff(old: &Value, new: &Value) -> Vec<String> {
    let (a, b) = (params::listing(old), params::listing(new));
    let mut out = Vec::new();
    for (k, v) in &b {
        match a.iter().find(|(ka, _)| ka == k) {
            Some((_, va)) if va == v => {}
            Some((_, va)) => out.push(format!("{k}: {va} → {v}")),
            None => out.push(format!("{k}: (new) {v}")),
        }
    }
    for (k, v) in &a {
        if !b.iter().any(|(kb, _)| kb == k) {
            out.push(format!("{k}: {v} → (removed)"));
        }
    }
    out
}

/// The most `[[control]]` lanes a pipeline may have.
pub const MAX_CONTROLS: usize = 64;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_keys_name_the_valid_ones() {
        let err = Pipeline::parse("name = \"x\"\n[world]\n[fuse]\nradius = 1\n").unwrap_err().to_string();
        assert!(err.contains("radius") && err.contains("cluster_radius_m"), "{err}");
        let err = Pipeline::parse("name = \"x\"\n[world]\n[fusion]\n").unwrap_err().to_string();
        assert!(err.contains("fusion") && err.contains("fuse"), "{err}");
        let err = Pipeline::parse("name = \"x\"\n").unwrap_err().to_string();
        assert!(err.contains("no input"), "{err}");
    }

    #[test]
    fn set_changes_one_value_and_refuses_unknown_keys() {
        let mut p = Pipeline::parse("name = \"x\"\n[world]\n").unwrap();
        p.set("fuse.cluster_radius_m=1.5").unwrap();
        assert_eq!(p.fuse.cluster_radius_m, 1.5);
        p.set("evaluate.study.seeds=3").unwrap();
        assert_eq!(p.evaluate.study.seeds, 3);
        let err = p.set("fuse.radius=1").unwrap_err().to_string();
        assert!(err.contains("cluster_radius_m (now 1.5)"), "{err}");
        let err = p.set("fusion.radius=1").unwrap_err().to_string();
        assert!(err.contains("no section \"fusion\""), "{err}");
        assert!(p.set("plan.variants=[\"nope\"]").unwrap_err().to_string().contains("no variant \"nope\""));
        assert_eq!(p.plan, PlanSection::default(), "a refused --set changes nothing");
        // Bounds that keep a typo from running for hours or hashing the filesystem.
        let err = p.set("world.scenes=1000000").unwrap_err().to_string();
        assert!(err.contains("at most 1000 scenes"), "{err}");
        let err = p.set("world.dir=\"/\"").unwrap_err().to_string();
        assert!(err.contains("not an sstg world"), "{err}");
        // Every valid key can be set, a number-looking value of a text key included.
        for setting in ["survey.nodes=0.5", "survey.nodes=rooms:1,2", "survey.epoch=2", "survey.nodes=all"] {
            p.set(setting).unwrap_or_else(|e| panic!("{setting}: {e}"));
        }
    }

    #[test]
    fn the_shipped_pipelines_parse() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../pipelines");
        for name in ["minival", "full", "paper"] {
            let p = Pipeline::read(&dir.join(format!("{name}.toml"))).unwrap();
            assert_eq!(p.name, name);
        }
    }

    #[test]
    fn diff_names_changed_keys() {
        let a = serde_json::json!({"r": 1.2, "s": {"k": 2}});
        let b = serde_json::json!({"r": 1.5, "s": {"k": 2}});
        assert_eq!(diff(&a, &b), vec!["r: 1.2 → 1.5".to_owned()]);
    }
}
