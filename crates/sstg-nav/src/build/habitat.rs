//! Habitat-Sim `.navmesh` files (Detour tile data in an `MSET` container, versions 1 and 2).
//!
//! `dtPoly` is 32 bytes: firstLink u32, verts u16[6], neis u16[6], flags u16, vertCount u8, areaAndType u8.
//!
//! Layout (NAVIGATION.md §2, from habitat-sim `PathFinder.cpp` and Detour `DetourNavMesh.cpp`), little-endian:
//! a 40-byte set header (`MSET`, version, tile count, `dtNavMeshParams`), in version 2 a 56-byte
//! `NavMeshSettings` block, then per tile `{tileRef, dataSize}` and the Detour tile (`DNAV` version 7):
//! header, vertices, polygons, links, detail meshes, detail vertices, detail triangles, BV tree, off-mesh
//! connections, whose sizes must add up to `dataSize`.
//!
//! Polygons (convex, up to 6 vertices) are fan-triangulated on their shared vertices and converted from
//! Habitat's frame (y up) to the map frame: (x, y, z)_map = (−z, −x, y)_habitat. All polygons go into one
//! layer with per-vertex heights, so stairs are ramps inside the layer and floors above one another are
//! told apart by height. Polygon heights are Detour's polygon vertices (the detail mesh is not used).

use std::path::Path;

use crate::error::{Error, Result, bad_file, within};
use crate::mesh::{LayerInput, NavMesh};

const MSET: i32 = 0x4D53_4554;
const DNAV: i32 = 0x444E_4156;
const DETOUR_VERSION: i32 = 7;
const SET_HEADER: usize = 40;
const SETTINGS: usize = 56;
const TILE_HEADER: usize = 100;

/// What a `.navmesh` file held.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HabitatReport {
    /// MSET version (1 or 2).
    pub version: i32,
    /// Tiles read.
    pub tiles: usize,
    /// Polygons read (ground polygons kept).
    pub polygons: usize,
    /// Off-mesh connection polygons skipped.
    pub off_mesh_skipped: usize,
    /// Agent radius from the settings block (version 2), metres.
    pub agent_radius_m: Option<f32>,
}

struct Reader<'a> {
    path: &'a Path,
    bytes: &'a [u8],
}

impl Reader<'_> {
    fn i32(&self, at: usize) -> Result<i32> {
        self.bytes.get(at..at + 4).map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]])).ok_or_else(|| {
            bad_file(self.path, format!("truncated: needs 4 bytes at offset {at}, file has {}", self.bytes.len()))
        })
    }
    fn f32(&self, at: usize) -> Result<f32> {
        Ok(f32::from_bits(self.i32(at)? as u32))
    }
    fn u16(&self, at: usize) -> Result<u16> {
        self.bytes
            .get(at..at + 2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .ok_or_else(|| bad_file(self.path, format!("truncated at offset {at}")))
    }
    fn u8(&self, at: usize) -> Result<u8> {
        self.bytes.get(at).copied().ok_or_else(|| bad_file(self.path, format!("truncated at offset {at}")))
    }
}

/// Parses a `.navmesh` file's bytes into one layer with heights.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<(LayerInput, HabitatReport)> {
    let r = Reader { path, bytes };
    let magic = r.i32(0)?;
    if magic != MSET {
        return Err(bad_file(
            path,
            format!("bad magic 0x{magic:08x}: expected 'MSET' (0x{MSET:08x}), a Habitat/Recast navmesh set"),
        ));
    }
    let version = r.i32(4)?;
    if !(1..=2).contains(&version) {
        return Err(bad_file(path, format!("MSET version {version}: expected 1 or 2")));
    }
    let num_tiles = r.i32(8)?;
    if num_tiles < 0 {
        return Err(bad_file(path, format!("negative tile count {num_tiles}")));
    }
    let mut report = HabitatReport { version, ..Default::default() };
    let mut at = SET_HEADER;
    if version >= 2 {
        report.agent_radius_m = Some(r.f32(at + 12)?);
        at += SETTINGS;
    }
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    for tile in 0..num_tiles as usize {
        let tile_ref = r.i32(at)? as u32;
        let data_size = r.i32(at + 4)?;
        at += 8;
        if tile_ref == 0 || data_size == 0 {
            break;
        }
        if data_size < 0 || at + data_size as usize > bytes.len() {
            return Err(bad_file(
                path,
                format!("tile {tile}: data size {data_size} runs past the end of the file ({} bytes)", bytes.len()),
            ));
        }
        let t = at;
        let tile_magic = r.i32(t)?;
        if tile_magic != DNAV {
            return Err(bad_file(path, format!("tile {tile}: bad magic 0x{tile_magic:08x}, expected 'DNAV'")));
        }
        let tile_version = r.i32(t + 4)?;
        if tile_version != DETOUR_VERSION {
            return Err(bad_file(
                path,
                format!("tile {tile}: Detour version {tile_version}, expected {DETOUR_VERSION}"),
            ));
        }
        let count = |k: usize| -> Result<usize> {
            let v = r.i32(t + 4 * k)?;
            usize::try_from(v)
                .map_err(|_| bad_file(path, format!("tile {tile}: negative count {v} in header field {k}")))
        };
        let (polys, verts, links, detail_meshes, detail_verts, detail_tris, bv_nodes, off_mesh) =
            (count(6)?, count(7)?, count(8)?, count(9)?, count(10)?, count(11)?, count(12)?, count(13)?);
        let pad4 = |n: usize| (n + 3) & !3;
        let expected = TILE_HEADER
            + pad4(12 * verts)
            + pad4(32 * polys)
            + pad4(12 * links)
            + pad4(12 * detail_meshes)
            + pad4(12 * detail_verts)
            + pad4(4 * detail_tris)
            + pad4(16 * bv_nodes)
            + pad4(36 * off_mesh);
        if expected != data_size as usize {
            return Err(bad_file(
                path,
                format!(
                    "tile {tile}: sections add up to {expected} bytes but dataSize is {data_size} \
                     ({polys} polys, {verts} verts, {links} links, {detail_meshes} detail meshes, \
                     {detail_verts} detail verts, {detail_tris} detail tris, {bv_nodes} BV nodes, {off_mesh} off-mesh)"
                ),
            ));
        }
        let vbase = vertices.len() as u32;
        let vstart = t + TILE_HEADER;
        for i in 0..verts {
            let p = [r.f32(vstart + 12 * i)?, r.f32(vstart + 12 * i + 4)?, r.f32(vstart + 12 * i + 8)?];
            let [x, y, z] = p.map(f64::from);
            vertices.push([-z, -x, y]);
        }
        let pstart = vstart + pad4(12 * verts);
        for i in 0..polys {
            let p = pstart + 32 * i;
            let vert_count = usize::from(r.u8(p + 30)?);
            let area_and_type = r.u8(p + 31)?;
            if area_and_type >> 6 == 1 {
                report.off_mesh_skipped += 1;
                continue;
            }
            if !(3..=6).contains(&vert_count) {
                return Err(bad_file(
                    path,
                    format!("tile {tile}: polygon {i} has {vert_count} vertices, expected 3 to 6"),
                ));
            }
            let mut idx = Vec::with_capacity(vert_count);
            for k in 0..vert_count {
                let v = usize::from(r.u16(p + 4 + 2 * k)?);
                if v >= verts {
                    return Err(bad_file(path, format!("tile {tile}: polygon {i} names vertex {v} of {verts}")));
                }
                idx.push(vbase + v as u32);
            }
            for k in 1..vert_count - 1 {
                triangles.push([idx[0], idx[k], idx[k + 1]]);
            }
            report.polygons += 1;
        }
        report.tiles += 1;
        at += data_size as usize;
    }
    if triangles.is_empty() {
        return Err(Error::NoFreeSpace { what: path.display().to_string(), hint: " (no walkable polygons)".into() });
    }
    let z_m = vertices.iter().map(|v| v[2]).fold(f64::INFINITY, f64::min);
    Ok((LayerInput { floor: 0, z_m, vertices, triangles, has_heights: true }, report))
}

fn put_i32(out: &mut Vec<u8>, v: i32) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_f32(out: &mut Vec<u8>, v: f32) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// One Detour tile (version 7) with the given Habitat-frame vertices and polygons (3 to 6 vertex indices each),
/// walkable ground, no links, detail meshes or BV tree: a minimal file for tests and fuzzing.
pub fn encode_tile(verts: &[[f32; 3]], polys: &[Vec<u16>]) -> Vec<u8> {
    let mut t = Vec::new();
    for v in [DNAV, DETOUR_VERSION, 0, 0, 0, 0, polys.len() as i32, verts.len() as i32, 0, 0, 0, 0, 0, 0, 0] {
        put_i32(&mut t, v);
    }
    for v in [1.5, 0.1, 0.2, 0.0, 0.0, 0.0, 10.0, 4.0, 10.0, 1.0] {
        put_f32(&mut t, v);
    }
    debug_assert_eq!(t.len(), TILE_HEADER);
    for v in verts {
        for c in v {
            put_f32(&mut t, *c);
        }
    }
    for p in polys {
        put_i32(&mut t, 0); // firstLink
        for k in 0..6 {
            t.extend_from_slice(&p.get(k).copied().unwrap_or(0).to_le_bytes());
        }
        t.extend_from_slice(&[0u8; 12]); // neis
        t.extend_from_slice(&1u16.to_le_bytes()); // flags: walkable
        t.push(p.len() as u8);
        t.push(0); // area 0, ground type
    }
    t
}

/// An `MSET` container (version 1 or 2) around `tiles`.
pub fn encode_navmesh(version: i32, tiles: &[Vec<u8>]) -> Vec<u8> {
    let mut out = Vec::new();
    for v in [MSET, version, tiles.len() as i32] {
        put_i32(&mut out, v);
    }
    for v in [0.0f32, 0.0, 0.0, 10.0, 10.0] {
        put_f32(&mut out, v);
    }
    put_i32(&mut out, 1);
    put_i32(&mut out, 1024);
    if version >= 2 {
        for v in [0.05f32, 0.2, 1.5, 0.1, 0.2, 45.0, 20.0, 20.0, 12.0, 1.3, 6.0, 6.0, 1.0] {
            put_f32(&mut out, v);
        }
        out.extend_from_slice(&[1, 1, 1, 0]);
    }
    for (i, t) in tiles.iter().enumerate() {
        put_i32(&mut out, i as i32 + 1);
        put_i32(&mut out, t.len() as i32);
        out.extend_from_slice(t);
    }
    out
}

/// A tile of three quads: a floor at y = 0 (x 0–4), a ramp up to y = 3 (x 4–7) and a landing (x 7–9), all
/// z 0–2, Habitat frame; from (1, 0, 1) to (8, 3, 1) is 3 + √18 + 1 m. For tests and fuzzing.
pub fn example_ramp_tile() -> Vec<u8> {
    let verts = [
        [0.0, 0.0, 0.0],
        [4.0, 0.0, 0.0],
        [4.0, 0.0, 2.0],
        [0.0, 0.0, 2.0],
        [7.0, 3.0, 0.0],
        [7.0, 3.0, 2.0],
        [9.0, 3.0, 0.0],
        [9.0, 3.0, 2.0],
    ];
    encode_tile(&verts, &[vec![0, 3, 2, 1], vec![1, 2, 5, 4], vec![4, 5, 7, 6]])
}

/// Reads a `.navmesh` file into a navmesh.
pub fn read(path: &Path) -> Result<(NavMesh, HabitatReport)> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let (layer, report) = parse(path, &bytes)?;
    let mesh = NavMesh::new(vec![layer], vec![]).map_err(|e| within(&path.display().to_string(), e))?;
    Ok((mesh, report))
}
