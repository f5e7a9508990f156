//! Geodesics between two points on a graph with hub labels (above [`super::MAX_CORNER_NODES`] corners).
//!
//! Each end contributes the corners it sees, or, from the second time it is asked about, its virtual label (its
//! least distance to each hub through those corners: a few hundred hubs where the corners' labels hold tens of
//! thousands of entries). Two sights are joined by spreading the first's corners' labels over a scratch
//! array and reading the second's against it; a virtual label is spread directly.
//!
//! First through the corners each end sees within r (1.5 times the straight line and a little, or the limit): a
//! path of length d <= r turns first and last at corners within d of its ends, so a best of at most r is the
//! geodesic, and most paths are shorter than that. A longer best is still a path, so the geodesic is no
//! longer: a second round within that length is exact.

use super::{CornerGraph, Layer, Location, Node, Reach, dist, starts_of};
use crate::mesh::hubs::{End, HubLabels};
use crate::mesh::kept::{Kept, Sight, key_of};

/// What a labelled graph's first round adds to 1.5 times the straight line as the radius of the corners it
/// reads (free: any value is exact; a larger one needs the second round less often, a smaller one reads fewer
/// corners for a short pair).
const SIGHT_SLACK_M: f64 = 4.0;

/// The relative margin by which a bound must be passed before a corner is skipped, and that the second round
/// adds to the first round's best as its radius: far above the rounding of a sum of a few hundred segments,
/// far below any difference between two paths.
const SLACK: f64 = 1e-9;

/// The lesser of two lengths.
fn least(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// Whether every edge (connectors included) is at least as long as the straight plan-view line between its
/// ends, so that no path between two points is shorter than the straight line between them, and a corner `c`
/// can be skipped when `|a c| + |c b|` passes a known path. A connector shorter than its ends' plan distance
/// (a lift drawn between two places) would break that.
pub(super) fn no_shortcuts(nodes: &[Node], adjacency: &[Vec<(u32, f64)>]) -> bool {
    adjacency
        .iter()
        .zip(nodes)
        .all(|(list, node)| list.iter().all(|&(j, w)| w >= dist(node.point, nodes[j as usize].point) * (1.0 - SLACK)))
}

impl CornerGraph {
    /// The geodesic between `a` and `b` (not in sight of each other) through the labels, infinite when
    /// nothing joins them within `limit`.
    pub(super) fn through_labels(
        &self,
        labels: &HubLabels,
        layers: &[Layer],
        (a, b): (&Location, &Location),
        straight: f64,
        limit: f64,
    ) -> f64 {
        let r = if limit.is_finite() { limit } else { 1.5 * straight + SIGHT_SLACK_M };
        let (pa, pb) = ([a.point.x, a.point.y], [b.point.x, b.point.y]);
        let end = |loc: &Location, other, r: f64| self.end_within(labels, &layers[loc.layer], (loc, other), r);
        let (ea, eb) = (end(a, pb, r), end(b, pa, r));
        if let (Kept::Sees(sa), Kept::Sees(sb)) = (&ea, &eb) {
            return self.through_sights(labels, layers, (a, b), (sa, sb), (r, limit));
        }
        let join = |ea: &Kept, eb: &Kept, r: f64| {
            let (fa, fb) = (self.toward(ea, pb, r), self.toward(eb, pa, r));
            labels
                .between(fa.as_ref().map_or(ea.end(), |f| End::Sees(f)), fb.as_ref().map_or(eb.end(), |f| End::Sees(f)))
        };
        let best = join(&ea, &eb, r);
        if best > r && r < limit {
            // Every corner within the best, or all of them.
            let r = best * (1.0 + SLACK);
            return least(best, join(&end(a, pb, r), &end(b, pa, r), r));
        }
        best
    }

    /// A sight's corners through which a path of at most `r` to `other` can pass (`|p c| + |c other| <= r`),
    /// when no edge is a shortcut; `None` for a virtual label, or when every corner must be read.
    fn toward(&self, end: &Kept, other: [f64; 2], r: f64) -> Option<Vec<(u32, f64)>> {
        let Kept::Sees(sight) = end else { return None };
        self.bounded.then(|| {
            let bound = r * (1.0 + SLACK);
            sight.iter().filter(|&&(i, d)| d + dist(self.nodes[i as usize].point, other) <= bound).copied().collect()
        })
    }

    /// One end of a query toward `other` within `radius`: the point's virtual label when it is kept, or made
    /// from its kept sight, or, for a point asked about before, made from its sight within `radius` (then both
    /// kept: a point asked about twice is likely asked about again, and its label costs about two joins of its
    /// sight to make, then a few hundred entries a query). A point asked about for the first time may never be
    /// asked about again: it is marked, and gets only the corners on a path of at most `radius` to `other`
    /// (`|p c| + |c other| <= radius`, an ellipse where the kept sight is a disk, often a quarter of it), not
    /// kept.
    fn end_within(&self, labels: &HubLabels, layer: &Layer, (loc, other): (&Location, [f64; 2]), radius: f64) -> Kept {
        let key = key_of(loc);
        if let Some(h) = self.hubs.lock().ok().and_then(|mut c| c.get(key, radius)) {
            return Kept::Hubs(h);
        }
        let kept = self.sights.lock().ok().and_then(|mut c| c.get(key, radius));
        let asked_before = kept.is_some()
            || self.asked.lock().map_or(true, |mut c| {
                let before = c.get(key, 0.0).is_some();
                if !before {
                    c.put(key, 0.0, (), 1);
                }
                before
            });
        if !asked_before {
            return Kept::Sees(self.sight_on_way(layer, (loc, other), radius));
        }
        let sight = kept.unwrap_or_else(|| self.sight_within(layer, loc, radius));
        let hubs = labels.virtual_label(&sight);
        if let Ok(mut c) = self.hubs.lock() {
            c.put(key, radius, hubs.clone(), hubs.len());
        }
        Kept::Hubs(hubs)
    }

    /// The corners `loc` sees on a path of at most `r` to `other`: from its kept sight when that reaches `r`,
    /// else an ellipse found for this query alone (a second round's, whose radius is that query's own).
    fn sight_on_way(&self, layer: &Layer, (loc, other): (&Location, [f64; 2]), r: f64) -> Sight {
        let key = key_of(loc);
        if let Some(s) = self.sights.lock().ok().and_then(|mut c| c.get(key, r)) {
            return s;
        }
        let p = [loc.point.x, loc.point.y];
        self.sight_from(loc.layer, p, &starts_of(layer, loc), Reach::ellipse(other, r))
    }

    /// [`Self::through_labels`] when both ends are sights. When no edge is a shortcut
    /// ([`no_shortcuts`]), the first round reads only the corners through which a path of at most r can
    /// pass (`|a c| + |c b| <= r`), and the second only the corners the first did not read, and none through
    /// which no path can be shorter than the best so far.
    fn through_sights(
        &self,
        labels: &HubLabels,
        layers: &[Layer],
        (a, b): (&Location, &Location),
        (sa, sb): (&Sight, &Sight),
        (r, limit): (f64, f64),
    ) -> f64 {
        let (pa, pb) = ([a.point.x, a.point.y], [b.point.x, b.point.y]);
        // Each corner with the least length of a path through it (0 when edges may be shortcuts).
        let with_least = |p: [f64; 2]| {
            move |&(i, d): &(u32, f64)| {
                (if self.bounded { d + dist(self.nodes[i as usize].point, p) } else { 0.0 }, i, d)
            }
        };
        let within = |bound: f64| move |x: &(f64, u32, f64)| x.0 <= bound * (1.0 + SLACK);
        let first: Vec<(u32, f64)> = sa.iter().map(with_least(pb)).filter(within(r)).map(|(_, i, d)| (i, d)).collect();
        let last: Vec<(u32, f64)> = sb.iter().map(with_least(pa)).filter(within(r)).map(|(_, i, d)| (i, d)).collect();
        let best = labels.between(End::Sees(&first), End::Sees(&last));
        if best <= r || r >= limit {
            return best;
        }
        let (wa, wb) =
            (self.sight_on_way(&layers[a.layer], (a, pb), best), self.sight_on_way(&layers[b.layer], (b, pa), best));
        let unread = |read: &[(u32, f64)]| {
            let mut ids: Vec<u32> = read.iter().map(|x| x.0).collect();
            ids.sort_unstable();
            move |x: &(f64, u32, f64)| ids.binary_search(&x.1).is_err()
        };
        let drop_least = |(_, i, d): (f64, u32, f64)| (i, d);
        let near_b: Vec<(f64, u32, f64)> = wb.iter().map(with_least(pa)).filter(within(best)).collect();
        let all_b: Vec<(u32, f64)> = near_b.iter().copied().map(drop_least).collect();
        let new_a: Vec<(u32, f64)> =
            wa.iter().map(with_least(pb)).filter(within(best)).filter(unread(&first)).map(drop_least).collect();
        let new_b: Vec<(u32, f64)> = near_b.into_iter().filter(unread(&last)).map(drop_least).collect();
        // What `a` read first against what `b` sees now and did not before, then what `a` sees now and did not
        // before against everything `b` sees: together, every pair the first round did not join.
        let mut best = least(best, labels.between(End::Sees(&first), End::Sees(&new_b)));
        if !new_a.is_empty() {
            best = least(best, labels.between(End::Sees(&new_a), End::Sees(&all_b)));
        }
        best
    }
}
