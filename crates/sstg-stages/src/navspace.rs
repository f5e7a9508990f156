//! Where a scene's navigable space comes from, and the navmeshes built from it.
//!
//! * `world:DIR`: the embedded world's floor plans (`DIR/scenes/<scene>.json`). The plan holds walls,
//!   rooms and furniture footprints, as Habitat's `.navmesh` is built from a scene's geometry; it holds no
//!   episodes or goals (those are in `DIR/content/`, which only the evaluator reads).
//! * `map:FILE`: one map for every scene: a map_server YAML (SLAM map) or a Habitat `.navmesh`.
//! * `capture:PATH`: the `/map` occupancy grid recorded in each scene's capture (`PATH/<scene>/`, or `PATH`
//!   itself for a single recording).
//!
//! Stages that need geodesics (ingest, topology, ground, fuse) take a [`NavSpace`]. Ingest and topology record
//! the source they used in `navspace.json` beside their tables, so later stages run on the same output
//! directory find it without being told.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use sstg_nav::NavMesh;
use sstg_nav::build::floorplan::FloorPlanParams;
use sstg_nav::build::raster::RasterParams;
use sstg_ros::msg::Message as _;

use crate::error::{Error, Result, io};

/// The file beside a stage's tables that records its navigable space.
pub const SPEC_FILE: &str = "navspace.json";

/// A source of navigable space.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", content = "path", rename_all = "snake_case")]
pub enum NavSource {
    /// The embedded world's floor plans.
    World(PathBuf),
    /// One map file for every scene (map_server YAML or Habitat `.navmesh`).
    Map(PathBuf),
    /// The `/map` topic of each scene's capture.
    Capture(PathBuf),
}

impl NavSource {
    /// Parses `world:DIR`, `map:FILE` or `capture:PATH`.
    pub fn parse(s: &str) -> Result<Self> {
        let (kind, path) = s.split_once(':').ok_or_else(|| bad_spec(s))?;
        let path = PathBuf::from(path);
        match kind {
            "world" => Ok(Self::World(path)),
            "map" => Ok(Self::Map(path)),
            "capture" => Ok(Self::Capture(path)),
            _ => Err(bad_spec(s)),
        }
    }

    /// The same source with an absolute path, so a recorded spec works from any directory.
    pub fn absolute(&self) -> Self {
        let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
        match self {
            Self::World(p) => Self::World(abs(p)),
            Self::Map(p) => Self::Map(abs(p)),
            Self::Capture(p) => Self::Capture(abs(p)),
        }
    }

    /// The `source` column of `scenes`.
    pub fn label(&self) -> &'static str {
        match self {
            Self::World(_) => "sstg_world",
            Self::Map(_) => "map_file",
            Self::Capture(_) => "robot_capture",
        }
    }

    /// Records this source in `dir/navspace.json`.
    pub fn record(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(io("creating", dir))?;
        let path = dir.join(SPEC_FILE);
        let text = serde_json::to_string_pretty(&self.absolute()).map_err(|e| Error::BadInput(e.to_string()))?;
        crate::write_atomic(&path, format!("{text}\n").as_bytes())
    }

    /// `spec` when given (`world:DIR`, `map:FILE`, `capture:PATH`), else the source recorded in `dir`.
    pub fn given_or_recorded(spec: Option<&str>, dir: &Path) -> Result<Option<Self>> {
        match spec {
            Some(s) => Self::parse(s).map(Some),
            None => Self::recorded(dir),
        }
    }

    /// The source recorded in `dir/navspace.json`, if any.
    pub fn recorded(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join(SPEC_FILE);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(io("reading", &path))?;
        serde_json::from_str(&text).map(Some).map_err(|e| Error::BadFile { path, problem: e.to_string() })
    }
}

fn bad_spec(s: &str) -> Error {
    Error::BadInput(format!(
        "navigable space {s:?}: expected world:DIR (the embedded world), map:FILE (a map_server YAML or a \
         Habitat .navmesh) or capture:PATH (the /map topic of each scene's capture)"
    ))
}

/// Navmeshes per scene, built once each, and kept on disk between processes when given a store.
#[derive(Debug)]
pub struct NavSpace {
    source: NavSource,
    meshes: Mutex<BTreeMap<String, Arc<NavMesh>>>,
    store: Option<Store>,
}

/// Where built navmeshes are kept ([`NavSpace::with_store`]): `DIR/<key>.navmesh`, the key a SHA-256 of what the
/// mesh is built from (the scene's floor plan file, or the map and its image), the builders' version and the
/// byte layout's.
#[derive(Debug)]
struct Store {
    files: sstg_core::store::Store,
    /// Scene → its key and whether the kept file holds the corner graph (`None`: nothing kept yet).
    kept: Mutex<BTreeMap<String, (String, Option<bool>)>>,
}

/// What [`NavSpace::persist`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Persisted {
    /// Meshes written (new, or now with their corner graph).
    pub written: usize,
    /// Bytes written.
    pub bytes: u64,
}

impl NavSpace {
    /// A lazily built navigable space.
    pub fn new(source: NavSource) -> Self {
        Self { source, meshes: Mutex::new(BTreeMap::new()), store: None }
    }

    /// The same space, reading built meshes from `dir` and keeping them there ([`Self::persist`]), so a process
    /// that needs a scene's mesh again reads it instead of building it (36 floor plans and their corner graphs
    /// are most of a re-fusion's time). A world's floor plans and map files are kept; a capture's `/map` is read
    /// from its recording each time (reading the recording is most of that work).
    #[must_use]
    pub fn with_store(mut self, dir: &Path) -> Self {
        let salt =
            format!("sstg navmesh format {} build {}", sstg_nav::mesh::STORE_FORMAT, sstg_nav::mesh::BUILD_VERSION);
        let files = sstg_core::store::Store::at(dir, salt, "navmesh");
        self.store = Some(Store { files, kept: Mutex::new(BTreeMap::new()) });
        self
    }

    /// A space with one prebuilt mesh (tests, and callers that already hold a mesh).
    pub fn from_mesh(scene: &str, mesh: NavMesh) -> Self {
        let space = Self::new(NavSource::Map(PathBuf::from("<in memory>")));
        if let Ok(mut m) = space.meshes.lock() {
            m.insert(scene.to_owned(), Arc::new(mesh));
        }
        space
    }

    /// Its source.
    pub fn source(&self) -> &NavSource {
        &self.source
    }

    /// The scenes it covers, with their scene indices: a world's in its order, a capture directory's in sorted
    /// order, or one map (named `scene`, else by its file stem).
    ///
    /// # Errors
    /// When the world or the captures cannot be listed.
    pub fn scenes(&self, scene: Option<&str>) -> Result<Vec<(String, u32)>> {
        Ok(match &self.source {
            NavSource::World(w) => crate::world_scenes(w)?,
            NavSource::Capture(c) => {
                crate::capture_scenes(c)?.into_iter().enumerate().map(|(i, (s, _))| (s, i as u32)).collect()
            }
            NavSource::Map(m) => {
                let stem = || m.file_stem().map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
                vec![(scene.map_or_else(stem, str::to_owned), 0)]
            }
        })
    }

    /// The navmesh of `scene`.
    pub fn mesh(&self, scene: &str) -> Result<Arc<NavMesh>> {
        if let Some(m) = self.meshes.lock().ok().and_then(|m| m.get(scene).cloned()) {
            return Ok(m);
        }
        let mesh = Arc::new(match self.kept(scene)? {
            Some(mesh) => mesh,
            None => self.build(scene)?,
        });
        if let Ok(mut m) = self.meshes.lock() {
            m.insert(scene.to_owned(), mesh.clone());
        }
        Ok(mesh)
    }

    /// The key `scene`'s mesh is kept under in `store`: a digest of what it is built from (`None`: not kept).
    fn store_key(&self, store: &Store, scene: &str) -> Result<Option<String>> {
        let mut material = Vec::new();
        let mut feed = |what: String, path: &Path| -> Result<()> {
            let bytes = std::fs::read(path).map_err(io("reading", path))?;
            material.extend_from_slice(format!("{what} {}\0", bytes.len()).as_bytes());
            material.extend_from_slice(&bytes);
            Ok(())
        };
        match &self.source {
            NavSource::World(dir) => {
                let plan = sstg_world::world::World::open(dir)?.house_path(scene)?;
                feed(format!("world floor plan {:?}", FloorPlanParams::default()), &plan)?;
            }
            NavSource::Map(path) if path.as_os_str() != "<in memory>" => {
                let files = sstg_nav::build::files_read(path)?;
                if files.is_empty() {
                    return Ok(None); // a builtin example plan: small, and built from no file
                }
                for f in files {
                    feed(format!("map {:?}", RasterParams::default()), &f)?;
                }
            }
            _ => return Ok(None),
        }
        Ok(Some(store.files.key(&[material])))
    }

    /// `scene`'s mesh from the store, when one is kept whole; a kept file that does not read back is said and
    /// rebuilt (and written again by [`Self::persist`]).
    fn kept(&self, scene: &str) -> Result<Option<NavMesh>> {
        let Some(store) = &self.store else { return Ok(None) };
        let Some(key) = self.store_key(store, scene)? else { return Ok(None) };
        let found = match store.files.get(&key) {
            Some(bytes) => match NavMesh::from_bytes(&bytes) {
                Ok(mesh) => Some(mesh),
                Err(e) => {
                    eprintln!("{}: {e}; building scene {scene}'s navmesh again", store.files.path(&key).display());
                    None
                }
            },
            None => None,
        };
        let state = found.as_ref().map(NavMesh::corner_graph_built);
        if let Ok(mut kept) = store.kept.lock() {
            kept.insert(scene.to_owned(), (key, state));
        }
        Ok(found)
    }

    /// Writes every mesh built in this process, or completed since it was read (its corner graph built), to the
    /// store. Nothing without a store.
    ///
    /// # Errors
    /// When a file cannot be written (it names the file).
    pub fn persist(&self) -> Result<Persisted> {
        let Some(store) = &self.store else { return Ok(Persisted::default()) };
        let meshes: Vec<(String, Arc<NavMesh>)> =
            self.meshes.lock().map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect()).unwrap_or_default();
        let mut done = Persisted::default();
        for (scene, mesh) in meshes {
            let Some((key, state)) = store.kept.lock().ok().and_then(|k| k.get(&scene).cloned()) else { continue };
            let complete = mesh.corner_graph_built();
            if state.is_some_and(|with_corners| with_corners || !complete) {
                continue;
            }
            let bytes = mesh.to_bytes();
            store.files.put(&key, &bytes).map_err(io("writing", &store.files.path(&key)))?;
            done.written += 1;
            done.bytes += bytes.len() as u64;
            if let Ok(mut kept) = store.kept.lock() {
                kept.insert(scene, (key, Some(complete)));
            }
        }
        Ok(done)
    }

    fn build(&self, scene: &str) -> Result<NavMesh> {
        match &self.source {
            NavSource::World(dir) => {
                let world = sstg_world::world::World::open(dir)?;
                Ok(world.house(scene)?.floor_plan().build(&FloorPlanParams::default())?)
            }
            NavSource::Map(path) => {
                if path.as_os_str() == "<in memory>" {
                    return Err(Error::BadInput(format!("no navmesh for scene {scene:?} was given")));
                }
                Ok(sstg_nav::build::load(path, &RasterParams::default())?.0)
            }
            NavSource::Capture(path) => {
                // A scene surveyed several times: the first survey's map (the one the later surveys localise in).
                let bags = crate::scene_recordings(path, scene)?;
                map_from_capture(&bags[0])
            }
        }
    }
}

/// The navmesh of the last `/map` message of a capture.
pub fn map_from_capture(bag: &Path) -> Result<NavMesh> {
    // Streamed: only the latest /map is kept, not the recording (a survey bag can be many gigabytes).
    let mut last = None;
    let rec = sstg_ros::read::read_recording_each(bag, &mut |m| {
        if m.topic == crate::ingest::topics::MAP {
            last = Some(m);
        }
    })?;
    let Some(msg) = last.as_ref() else {
        // A damaged recording first: its /map may sit past the damage, and "no /map" would send the reader to the
        // wrong cause.
        let problem = match rec.problems.first() {
            Some(p) => format!("no /map message could be read: {p} (sstg capture check lists every problem)"),
            None => "no /map message (nav_msgs/msg/OccupancyGrid); give the navigable space with --nav map:FILE".into(),
        };
        return Err(Error::BadFile { path: bag.to_path_buf(), problem });
    };
    let grid = sstg_ros::msg::OccupancyGrid::decode(&msg.data)?;
    let q = &grid.info.origin.orientation;
    let yaw = (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
    let occupancy = sstg_nav::build::occupancy::OccupancyGrid {
        width: grid.info.width as usize,
        height: grid.info.height as usize,
        resolution_m: f64::from(grid.info.resolution),
        origin: [grid.info.origin.position.x, grid.info.origin.position.y, yaw],
        data: grid.data.clone(),
    };
    Ok(occupancy.build(0.196, &RasterParams::default(), &format!("{} /map", bag.display()))?.0)
}
