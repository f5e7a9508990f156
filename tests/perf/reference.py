#!/usr/bin/env python3
"""An independent NumPy/SciPy implementation of fuse + plan + evaluate, the yardstick for `sstg bench speed`.

It reads a run's tables (candidates, episodes, goals; Parquet through polars) and the run's navigable space as
occupancy grids (`sstg export navgrid`), and does what sstg's fuse, plan (the raw, fused and fusion-aware variants with
geodesic distances; not the camera-node baseline or the topology-graph distance) and evaluate (both protocols,
oracle feedback; not the verified variants) do, by the definitions of REFERENCE.md §5–§7, with one difference on purpose: every geodesic is a
16-connected grid Dijkstra (scipy.sparse.csgraph, no corner cutting, stairs as edges of their walking length)
where sstg's are exact navmesh geodesics. It writes what it found (clusters, and SR and SPL per variant and k)
as JSON, so its agreement with sstg can be checked (tests/interop/test_reference.py), and prints its time.

    reference.py --run RUN --grid GRID [--out reference.json] [--cluster-radius 1.2] ...

Nothing here is sstg's code: it is written from the definitions, as a researcher would write it in NumPy.
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import polars as pl
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

# Sources per SciPy Dijkstra call (each returns a row per source over every node of the scene).
BATCH = 32

CATEGORIES = ["bed", "chair", "plant", "sofa", "toilet", "tv_monitor"]

# The 16 moves and the cells each passes through (no corner cutting), as in NAVIGATION.md §1.2.
MOVES = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1),
         (1, 2), (1, -2), (-1, 2), (-1, -2), (2, 1), (2, -1), (-2, 1), (-2, -1)]


def through(dx, dy):
    """The cells (offsets) a move passes through besides its ends."""
    if abs(dx) == 1 and abs(dy) == 1:
        return [(dx, 0), (0, dy)]
    if abs(dx) == 2:
        return [(int(math.copysign(1, dx)), 0), (int(math.copysign(1, dx)), dy)]
    if abs(dy) == 2:
        return [(0, int(math.copysign(1, dy))), (dx, int(math.copysign(1, dy)))]
    return []


def read_pgm(path):
    data = path.read_bytes()
    # P5, optional comment lines, width height, maxval, then the bytes.
    fields, pos = [], 0
    while len(fields) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    if fields[0] != b"P5":
        raise SystemExit(f"{path}: not a binary PGM (P5)")
    w, h = int(fields[1]), int(fields[2])
    pixels = np.frombuffer(data[pos + 1:pos + 1 + w * h], dtype=np.uint8)
    if pixels.size != w * h:
        raise SystemExit(f"{path}: {pixels.size} pixels, expected {w}×{h}")
    # map_server's first row is the top (largest y): flip so row y is grid row y.
    return pixels.reshape(h, w)[::-1] > 127


class Scene:
    """One scene's grid graph: every free cell of every layer a node, 16-connected, stairs joining layers."""

    def __init__(self, directory):
        doc = json.loads((directory / "navgrid.json").read_text())
        self.res = doc["resolution_m"]
        self.layers = []
        offset = 0
        rows, cols, weights = [], [], []
        for layer in doc["layers"]:
            free = read_pgm(directory / layer["image"])
            h, w = free.shape
            ids = np.full(free.shape, -1, dtype=np.int64)
            n = int(free.sum())
            ids[free] = np.arange(offset, offset + n)
            padded = np.zeros((h + 4, w + 4), dtype=bool)
            padded[2:-2, 2:-2] = free

            def shifted(dx, dy, padded=padded, h=h, w=w):
                return padded[2 + dy:2 + dy + h, 2 + dx:2 + dx + w]

            pid = np.full((h + 4, w + 4), -1, dtype=np.int64)
            pid[2:-2, 2:-2] = ids
            for dx, dy in MOVES:
                ok = free & shifted(dx, dy)
                for tx, ty in through(dx, dy):
                    ok &= shifted(tx, ty)
                src = ids[ok]
                dst = pid[2 + dy:2 + dy + h, 2 + dx:2 + dx + w][ok]
                rows.append(src)
                cols.append(dst)
                weights.append(np.full(src.size, math.hypot(dx, dy) * self.res))
            # The nearest free cell of every cell, for points just off the grid.
            dist, (iy, ix) = ndimage.distance_transform_edt(~free, return_indices=True)
            self.layers.append({
                "z": layer["z_m"], "origin": layer["origin"], "free": free, "ids": ids,
                "snap_dist": dist * self.res, "snap_y": iy, "snap_x": ix,
            })
            offset += n
        self.n = offset
        for c in doc["connectors"]:
            a = self.node(c["a"], layer=c["layer_a"])
            b = self.node(c["b"], layer=c["layer_b"])
            if a >= 0 and b >= 0:
                rows.append(np.array([a, b]))
                cols.append(np.array([b, a]))
                weights.append(np.array([c["length_m"], c["length_m"]]))
        self.graph = csr_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(self.n, self.n))
        self.fields = {}

    def node(self, p, layer=None, snap=0.5):
        """The grid node of point p (x, y, z): its layer's cell, or the nearest free cell within `snap`; -1 if none."""
        order = [layer] if layer is not None else sorted(
            range(len(self.layers)), key=lambda i: abs(self.layers[i]["z"] - p[2]))
        for i in order:
            L = self.layers[i]
            if layer is None and abs(L["z"] - p[2]) > 1.0:
                continue
            x = int(math.floor((p[0] - L["origin"][0]) / self.res))
            y = int(math.floor((p[1] - L["origin"][1]) / self.res))
            h, w = L["free"].shape
            if not (0 <= x < w and 0 <= y < h):
                continue
            if L["snap_dist"][y, x] <= snap:
                return int(L["ids"][L["snap_y"][y, x], L["snap_x"][y, x]])
        return -1

    def field(self, source):
        """Distances from one node to every node (kept: STOP poses are shared by many episodes)."""
        f = self.fields.get(source)
        if f is None:
            f = dijkstra(self.graph, directed=True, indices=source)
            self.fields[source] = f
        return f


def fuse(scene, cands, args):
    """REFERENCE.md §5: single linkage within r_o, r_h and r_g (geodesic between STOP poses), noisy-OR Q."""
    clusters = []
    for cat in CATEGORIES:
        c = cands.filter(pl.col("category") == cat).sort("candidate_id")
        if c.height == 0:
            continue
        obj = c.select("object_x_m", "object_y_m", "object_z_m").to_numpy()
        stops = c.select("stop_x_m", "stop_y_m", "stop_z_m").to_numpy()
        nodes = np.array([scene.node(s, snap=0.05) for s in stops])
        n = c.height
        parent = np.arange(n)

        def find(x):
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        dxy = np.hypot(obj[:, None, 0] - obj[None, :, 0], obj[:, None, 1] - obj[None, :, 1])
        close = (dxy <= args.cluster_radius) & (np.abs(obj[:, None, 2] - obj[None, :, 2]) <= args.vertical_tolerance)
        # The balls of r_g around every STOP with a close pair, in batches (one SciPy call per batch, not per
        # pair), kept only at this category's STOP cells.
        sources = [i for i in range(n) if nodes[i] >= 0 and close[i, :i].any()]
        ball = {}
        for b in range(0, len(sources), BATCH):
            chunk = sources[b:b + BATCH]
            d = dijkstra(scene.graph, directed=True, indices=nodes[chunk], limit=args.max_stop_geodesic + 1e-9)
            for row, i in enumerate(chunk):
                ball[i] = d[row, np.maximum(nodes, 0)]
        for i in range(n):
            for j in np.flatnonzero(close[i, :i]):
                if find(i) == find(j) or nodes[i] < 0 or nodes[j] < 0:
                    continue
                if ball[i][j] <= args.max_stop_geodesic:
                    parent[find(j)] = find(i)
        roots = [find(i) for i in range(n)]
        order = list(dict.fromkeys(roots))
        conf = c["confidence"].to_numpy()
        node_id = c["node_id"].to_numpy()
        for cid, root in enumerate(order):
            members = [i for i in range(n) if roots[i] == root]
            best = members[int(np.argmax(conf[members]))]  # the first on ties
            per_source = {}
            for i in members:
                per_source[node_id[i]] = max(per_source.get(node_id[i], 0.0), conf[i])
            miss = 1.0
            for s in sorted(per_source):
                miss *= 1.0 - min(0.99, per_source[s])
            support = len(per_source)
            clusters.append({
                "category": cat, "cluster_id": cid, "q": 1.0 - miss, "support": support,
                "best_confidence": float(conf[best]), "stop": stops[best].tolist(),
                "members": sorted(int(x) for x in c["candidate_id"].to_numpy()[members]),
                "retained": bool(support >= args.min_support or conf[best] >= args.keep_single_confidence),
            })
    return clusters


def diverse(ranked, k, sep):
    out = []
    for cand in ranked:
        if len(out) >= k:
            break
        if sep > 0 and any(np.linalg.norm(cand["stop"] - s["stop"]) < sep for s in out):
            continue
        out.append(cand)
    return out


def plan_and_evaluate(scene, episodes, goals, fused, raw, args):
    """REFERENCE.md §6–§7: rank, visit with receding legs, score each visit's DTG under both protocols."""
    variants = {"raw": (1, 0.0, "raw"), "raw_top3_sep0": (3, 0.0, "raw"), "raw_top3_sep2": (3, 2.0, "raw"),
                "raw_top3_sep3": (3, 3.0, "raw"), "fused": (1, 0.0, "fused"), "fused_top3_sep0": (3, 0.0, "fused"),
                "fused_top3_sep2": (3, 2.0, "fused"), "fused_top3_sep3": (3, 3.0, "fused"),
                "fusion_aware_top3_sep2": (3, 2.0, "fusion_aware")}
    protocols = {"paper": lambda d: d <= 1.0, "habitat-lab": lambda d: d < 0.1}
    goal_field = {}
    for cat in CATEGORIES:
        g = goals.filter(pl.col("category") == cat)
        pts = g.select("viewpoint_x_m", "viewpoint_y_m", "viewpoint_z_m").to_numpy()
        src = sorted({scene.node(p) for p in pts} - {-1})
        if src:
            goal_field[cat] = dijkstra(scene.graph, directed=True, indices=src, min_only=True)
    starts = episodes.select("start_x_m", "start_y_m", "start_z_m").to_numpy()
    start_nodes = [scene.node(p) for p in starts]
    reachable = [s for s in start_nodes if s >= 0]
    start_fields = dict(zip(reachable, dijkstra(scene.graph, directed=True, indices=reachable))) if reachable else {}
    for layer in (fused, raw):
        for cands in layer.values():
            for cand in cands:
                cand["node"] = scene.node(cand["stop"], snap=0.05)
    results, plans = [], []
    for e, ep in enumerate(episodes.iter_rows(named=True)):
        cat = ep["category"]
        s = start_nodes[e]
        dist = start_fields.get(s)

        def ranked(cands, key):
            if dist is None:
                return []
            out = [(c, dist[c["node"]]) for c in cands if c["node"] >= 0 and np.isfinite(dist[c["node"]])]
            out.sort(key=lambda cd: key(cd[0], cd[1]))  # stable: ties keep map order
            return [c for c, _ in out]

        primary = ranked(fused.get(cat, []), lambda c, d: (-c["score"], d))
        by_confidence = ranked(raw.get(cat, []), lambda c, d: (-c["score"], d))
        for name, (k_max, sep, rep) in variants.items():
            if rep == "fused":
                chosen = diverse(primary, k_max, sep)
            elif rep == "raw":
                chosen = diverse(by_confidence, k_max, sep)
            else:
                fallback = ranked(raw.get(cat, []), lambda c, d: (-c["confidence"], -1, d))
                chosen = diverse(primary, 1, sep)
                for cand in fallback:
                    if len(chosen) >= k_max:
                        break
                    if any(np.linalg.norm(cand["stop"] - x["stop"]) < max(1e-4, sep) for x in chosen):
                        continue
                    chosen.append(cand)
            plans.append((ep, s, cat, name, k_max, chosen))
    # Legs after the first start at the previous STOP: every such STOP's distances in batches, kept only at the
    # STOPs they lead to. (A candidate reachable from the start is reachable from every other such candidate.)
    need = {}
    for _, s, _, _, _, chosen in plans:
        for a, b in zip(chosen, chosen[1:]):
            need.setdefault(a["node"], set()).add(b["node"])
    legs = {}
    froms = sorted(need)
    for b in range(0, len(froms), BATCH):
        chunk = froms[b:b + BATCH]
        d = dijkstra(scene.graph, directed=True, indices=chunk)
        for row, a in enumerate(chunk):
            for t in need[a]:
                legs[(a, t)] = d[row, t]
    for ep, s, cat, name, k_max, chosen in plans:
        dist = start_fields.get(s)
        current, cumulative, visits = s, 0.0, []
        for rank, cand in enumerate(chosen, 1):
            leg = dist[cand["node"]] if current == s else legs[(current, cand["node"])]
            if not np.isfinite(leg):
                continue  # skipped; the rank still advances
            cumulative += leg
            current = cand["node"]
            dtg = goal_field[cat][cand["node"]] if cat in goal_field else np.inf
            visits.append((rank, cumulative, dtg))
        for protocol, success in protocols.items():
            hit = next(((r, cum) for r, cum, dtg in visits if success(dtg)), None)
            for k in range(1, k_max + 1):
                ok = hit is not None and hit[0] <= k
                opt = ep["optimal_m"]
                spl = (opt / max(opt, hit[1]) if opt > 0 else 1.0) if ok else 0.0
                results.append((name + ("" if protocol == "paper" else "@habitat"), ep["episode_key"], k, ok, spl))
    return results


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", type=Path, required=True, help="a run directory (candidates, episodes, goals)")
    ap.add_argument("--grid", type=Path, required=True, help="`sstg export navgrid` of the run's navigable space")
    ap.add_argument("--out", type=Path, help="where to write the clusters and outcomes found (JSON)")
    ap.add_argument("--cluster-radius", type=float, default=1.2, help="r_o, metres")
    ap.add_argument("--vertical-tolerance", type=float, default=1.0, help="r_h, metres")
    ap.add_argument("--max-stop-geodesic", type=float, default=3.0, help="r_g, metres")
    ap.add_argument("--min-support", type=int, default=2)
    ap.add_argument("--keep-single-confidence", type=float, default=0.92)
    args = ap.parse_args()
    t0 = time.perf_counter()
    cands = pl.read_parquet(args.run / "candidates", hive_partitioning=True).filter(pl.col("status") == "ok")
    episodes = pl.read_parquet(args.run / "episodes", hive_partitioning=True).sort("scene_id", "episode_key")
    goals = pl.read_parquet(args.run / "goals", hive_partitioning=True)
    phases = {"read": time.perf_counter() - t0}
    all_clusters, outcomes = [], []
    t_fuse = t_plan = 0.0
    for scene_id in sorted(cands["scene_id"].unique().to_list()):
        t = time.perf_counter()
        scene = Scene(args.grid / scene_id)
        c = cands.filter(pl.col("scene_id") == scene_id)
        clusters = fuse(scene, c, args)
        t_fuse += time.perf_counter() - t
        t = time.perf_counter()
        fused, raw = {}, {}
        for k in clusters:
            if k["retained"]:
                fused.setdefault(k["category"], []).append(
                    {"stop": np.array(k["stop"]), "score": k["q"], "confidence": k["best_confidence"]})
        for row in c.sort("candidate_id").iter_rows(named=True):
            raw.setdefault(row["category"], []).append({
                "stop": np.array([row["stop_x_m"], row["stop_y_m"], row["stop_z_m"]]),
                "score": row["confidence"], "confidence": row["confidence"]})
        outcomes += plan_and_evaluate(scene, episodes.filter(pl.col("scene_id") == scene_id),
                                      goals.filter(pl.col("scene_id") == scene_id), fused, raw, args)
        t_plan += time.perf_counter() - t
        all_clusters += [dict(k, scene_id=scene_id) for k in clusters]
    phases["grid graphs + fuse"] = t_fuse
    phases["plan + evaluate"] = t_plan
    summary = {}
    for variant, _, k, ok, spl in outcomes:
        s = summary.setdefault(f"{variant} k={k}", [0, 0, 0.0])
        s[0] += 1
        s[1] += int(ok)
        s[2] += spl
    table = {key: {"episodes": n, "sr": hits / n, "spl": spl / n} for key, (n, hits, spl) in sorted(summary.items())}
    seconds = time.perf_counter() - t0
    if args.out:
        episodes_out = [{"variant": v, "episode_key": e, "k": k, "success": ok, "spl": spl}
                        for v, e, k, ok, spl in outcomes]
        args.out.write_text(json.dumps({"clusters": all_clusters, "summary": table, "outcomes": episodes_out,
                                        "phases": phases, "seconds": seconds}) + "\n")
    retained = sum(k["retained"] for k in all_clusters)
    print(f"reference: {len(all_clusters)} clusters ({retained} retained); "
          f"SR fused {table.get('fused k=1', {}).get('sr', float('nan')):.3f}; "
          + ", ".join(f"{k} {v:.2f} s" for k, v in phases.items()) + f"; {seconds:.2f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
