//! A navmesh as bytes, so a built mesh (and its corner graph, the all-pairs table that is most of a flat mesh's
//! build time) can be kept on disk and read back instead of rebuilt.
//!
//! The bytes hold what the builders computed: each layer's kept vertices and triangles, the connectors, the
//! islands, the connector ends and their distances, and the corner graph when it has been built. What is derived
//! from those alone and cheaply (the path engine's polygons, the triangle grid, the corner graph's triangle
//! adjacency) is derived again on reading, by the same code as when the mesh was built, so a mesh read back
//! answers every query with the same bits as the one written.
//!
//! Layout (little-endian): the 8-byte magic `sstgnav\0`, the format ([`FORMAT`], u32), the payload's length
//! (u64) and CRC-32, then the payload. Every count is checked against the bytes left before anything is sized by
//! it, and every index against what it indexes, so damaged bytes give an error, never a panic or a mesh that
//! indexes out of bounds.

use nalgebra::Point3;

use super::corners::CornerGraph;
use super::layer::Layer;
use super::{Connector, LayerInput, Location, NavMesh};
use crate::error::{Error, Result};

const MAGIC: &[u8; 8] = b"sstgnav\0";

/// The byte layout's version; bumped whenever the layout changes.
pub const FORMAT: u32 = 1;

/// The builders' version: bumped whenever building the same input could give another mesh (the floor-plan and
/// occupancy rasterisers, triangulation, islands, the corner graph), so a kept mesh is never served for code that
/// would build another. `tests/store.rs` fingerprints meshes built from fixed inputs against this number and
/// fails until it is bumped.
pub const BUILD_VERSION: u32 = 3;

/// Writes the payload.
pub(super) struct Writer(Vec<u8>);

impl Writer {
    pub(super) fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    pub(super) fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(super) fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(super) fn len(&mut self, n: usize) {
        self.u64(n as u64);
    }
    pub(super) fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    pub(super) fn f64s(&mut self, v: &[f64]) {
        self.len(v.len());
        self.0.reserve(v.len() * 8);
        for x in v {
            self.f64(*x);
        }
    }
    pub(super) fn u32s(&mut self, v: &[u32]) {
        self.len(v.len());
        self.0.reserve(v.len() * 4);
        for x in v {
            self.u32(*x);
        }
    }
    fn str(&mut self, s: &str) {
        self.len(s.len());
        self.0.extend_from_slice(s.as_bytes());
    }
    pub(super) fn point(&mut self, p: &Point3<f64>) {
        for k in 0..3 {
            self.f64(p[k]);
        }
    }
}

/// Reads the payload, every read checked against the bytes left.
pub(super) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|e| *e <= self.bytes.len()).ok_or_else(|| {
            damaged(format!("{n} bytes wanted at byte {} of a {}-byte payload", self.at, self.bytes.len()))
        })?;
        let out = &self.bytes[self.at..end];
        self.at = end;
        Ok(out)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N]> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    pub(super) fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    pub(super) fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    pub(super) fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.array()?))
    }
    pub(super) fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// A count of items of at least `item_bytes` each, refused when the bytes left cannot hold that many.
    pub(super) fn len(&mut self, item_bytes: usize) -> Result<usize> {
        let n = self.u64()?;
        let left = (self.bytes.len() - self.at) as u64;
        if n.saturating_mul(item_bytes.max(1) as u64) > left {
            return Err(damaged(format!("a count of {n} at byte {} exceeds the {left} bytes left", self.at - 8)));
        }
        Ok(n as usize)
    }
    /// A count that must equal `expected`.
    pub(super) fn len_of(&mut self, item_bytes: usize, expected: usize, what: &str) -> Result<usize> {
        let n = self.len(item_bytes)?;
        if n != expected {
            return Err(damaged(format!("{what}: {n} entries, expected {expected}")));
        }
        Ok(n)
    }
    /// A counted run of `f64`s, taken in one piece (the all-pairs table is most of a kept mesh).
    pub(super) fn f64s(&mut self) -> Result<Vec<f64>> {
        let n = self.len(8)?;
        let bytes = self.take(n * 8)?;
        Ok(bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
            .collect())
    }
    pub(super) fn u32s(&mut self) -> Result<Vec<u32>> {
        let n = self.len(4)?;
        let bytes = self.take(n * 4)?;
        Ok(bytes.chunks_exact(4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
    }
    fn str(&mut self) -> Result<String> {
        let n = self.len(1)?;
        String::from_utf8(self.take(n)?.to_vec()).map_err(|_| damaged("a connector kind is not UTF-8"))
    }
    pub(super) fn point(&mut self) -> Result<Point3<f64>> {
        Ok(Point3::new(self.f64()?, self.f64()?, self.f64()?))
    }
    /// An index below `bound`.
    pub(super) fn index(&mut self, bound: usize, what: &str) -> Result<usize> {
        let i = self.u64()?;
        if i >= bound as u64 {
            return Err(damaged(format!("{what} {i} is out of range (there are {bound})")));
        }
        Ok(i as usize)
    }
}

pub(super) fn damaged(problem: impl std::fmt::Display) -> Error {
    Error::BadInput(format!("kept navmesh: {problem}"))
}

impl NavMesh {
    /// The mesh as bytes, with its corner graph when it has been built ([`Self::corner_graph_built`]); read
    /// back with [`Self::from_bytes`].
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer(Vec::new());
        w.f64(self.vertical_tolerance_m);
        w.len(self.layers.len());
        for l in &self.layers {
            w.u32(l.floor);
            w.f64(l.z_m);
            w.u8(u8::from(l.has_heights));
            w.len(l.vertices.len());
            for v in &l.vertices {
                for c in v {
                    w.f64(*c);
                }
            }
            w.len(l.triangles.len());
            for t in &l.triangles {
                for i in t {
                    w.u32(*i);
                }
            }
        }
        w.len(self.connectors.len());
        for c in &self.connectors {
            w.str(&c.kind);
            w.len(c.layer_a);
            w.point(&c.a);
            w.len(c.layer_b);
            w.point(&c.b);
            w.f64(c.length_m);
        }
        w.len(self.island_of.len());
        for ids in &self.island_of {
            w.u32s(ids);
        }
        w.f64s(&self.island_areas);
        w.len(self.nodes.len());
        for n in &self.nodes {
            w.len(n.layer);
            w.u32(n.triangle);
            w.point(&n.point);
        }
        w.len(self.node_dist.len());
        for row in &self.node_dist {
            w.f64s(row);
        }
        match self.corners.get() {
            Some(Some(g)) => {
                w.u8(1);
                g.write(&mut w);
            }
            Some(None) => w.u8(2),
            None => w.u8(0),
        }
        let payload = w.0;
        let mut out = Vec::with_capacity(payload.len() + 24);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        out
    }

    /// Whether the corner graph has been built (or found not to apply), so [`Self::to_bytes`] holds it.
    pub fn corner_graph_built(&self) -> bool {
        self.corners.get().is_some()
    }

    /// A mesh from [`Self::to_bytes`].
    ///
    /// # Errors
    /// [`Error::BadInput`] naming what is wrong when the bytes are not a whole kept mesh of this [`FORMAT`]
    /// (truncated, damaged, or an index out of range).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        if bytes.len() < 24 || &bytes[..8] != MAGIC {
            return Err(damaged("not a kept navmesh (no sstgnav header)"));
        }
        let word = |at: usize| u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
        let format = word(8);
        if format != FORMAT {
            return Err(damaged(format!("format {format}, this build reads {FORMAT}")));
        }
        let mut len = [0u8; 8];
        len.copy_from_slice(&bytes[12..20]);
        let payload = &bytes[24..];
        if u64::from_le_bytes(len) != payload.len() as u64 {
            return Err(damaged(format!(
                "{} payload bytes, the header says {}",
                payload.len(),
                u64::from_le_bytes(len)
            )));
        }
        if crc32fast::hash(payload) != word(20) {
            return Err(damaged("the payload's CRC-32 does not match its header"));
        }
        let mut r = Reader { bytes: payload, at: 0 };
        let mesh = Self::read(&mut r)?;
        if r.at != payload.len() {
            return Err(damaged(format!("{} bytes left over after the mesh", payload.len() - r.at)));
        }
        Ok(mesh)
    }

    fn read(r: &mut Reader<'_>) -> Result<Self> {
        let vertical_tolerance_m = r.f64()?;
        let n_layers = r.len(21)?;
        let mut layers = Vec::with_capacity(n_layers);
        for _ in 0..n_layers {
            let floor = r.u32()?;
            let z_m = r.f64()?;
            let has_heights = r.u8()? != 0;
            let nv = r.len(24)?;
            let mut vertices = Vec::with_capacity(nv);
            for _ in 0..nv {
                vertices.push([r.f64()?, r.f64()?, r.f64()?]);
            }
            let nt = r.len(12)?;
            let mut triangles = Vec::with_capacity(nt);
            for _ in 0..nt {
                triangles.push([r.u32()?, r.u32()?, r.u32()?]);
            }
            let input = LayerInput { floor, z_m, vertices, triangles, has_heights };
            input.check()?;
            let (kept_v, kept_t) = (input.vertices.clone(), input.triangles.clone());
            let layer = Layer::deferred(input)?;
            // The kept vertices and triangles were Layer::new's own output: it keeps them as they are.
            if layer.vertices != kept_v || layer.triangles != kept_t {
                return Err(damaged(format!("layer {floor}: its triangles are not as the builder keeps them")));
            }
            layers.push(layer);
        }
        let n_connectors = r.len(8)?;
        let mut connectors = Vec::with_capacity(n_connectors);
        for _ in 0..n_connectors {
            let kind = r.str()?;
            let layer_a = r.index(layers.len(), "connector layer")?;
            let a = r.point()?;
            let layer_b = r.index(layers.len(), "connector layer")?;
            let b = r.point()?;
            connectors.push(Connector { kind, layer_a, a, layer_b, b, length_m: r.f64()? });
        }
        r.len_of(8, layers.len(), "island ids per layer")?;
        let mut island_of = Vec::with_capacity(layers.len());
        for l in &layers {
            let ids = r.u32s()?;
            if ids.len() != l.triangles.len() {
                return Err(damaged(format!("{} island ids for {} triangles", ids.len(), l.triangles.len())));
            }
            island_of.push(ids);
        }
        let island_areas = r.f64s()?;
        if island_of.iter().flatten().any(|i| *i as usize >= island_areas.len()) {
            return Err(damaged(format!("an island id is out of range (there are {})", island_areas.len())));
        }
        let n_nodes = r.len_of(36, 2 * connectors.len(), "connector ends")?;
        let mut nodes = Vec::with_capacity(n_nodes);
        for _ in 0..n_nodes {
            let layer = r.index(layers.len(), "connector end layer")?;
            let triangle = r.u32()?;
            if triangle as usize >= layers[layer].triangles.len() {
                return Err(damaged(format!("connector end triangle {triangle} is out of range")));
            }
            nodes.push(Location { layer, triangle, point: r.point()? });
        }
        r.len_of(8, nodes.len(), "connector-end distance rows")?;
        let mut node_dist = Vec::with_capacity(nodes.len());
        for _ in 0..nodes.len() {
            let row = r.f64s()?;
            if row.len() != nodes.len() {
                return Err(damaged(format!("a connector-end distance row of {} for {} ends", row.len(), nodes.len())));
            }
            node_dist.push(row);
        }
        let corners = std::sync::OnceLock::new();
        match r.u8()? {
            0 => {}
            1 => {
                let _ = corners.set(Some(CornerGraph::read(r, &layers)?));
            }
            2 => {
                let _ = corners.set(None);
            }
            other => return Err(damaged(format!("corner graph tag {other}"))),
        }
        Ok(Self { layers, connectors, island_of, island_areas, vertical_tolerance_m, nodes, node_dist, corners })
    }
}
