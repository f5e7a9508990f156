//! What the corner graph keeps about fixed points between queries: the corners each one sees, and, with hub
//! labels, its distance to each hub through them. A method asks about the same candidates, viewpoints and nodes
//! again and again, so what a point sees is found once.

use std::collections::HashMap;
use std::hash::{BuildHasher, Hasher};
use std::sync::Arc;

/// The corners a point sees, with the plan-view distance to each.
pub(super) type Sight = Arc<[(u32, f64)]>;

/// A point's virtual hub label: its least distance to each hub (by rank, ascending) through the corners it
/// sees.
pub(super) type Hubs = Arc<[(u32, f64)]>;

/// One end of a labelled query, as kept: its virtual label, or its sight.
pub(super) enum Kept {
    Hubs(Hubs),
    Sees(Sight),
}

impl Kept {
    pub(super) fn end(&self) -> super::hubs::End<'_> {
        match self {
            Self::Hubs(h) => super::hubs::End::Hubs(h),
            Self::Sees(s) => super::hubs::End::Sees(s),
        }
    }
}

/// Where a point is: its layer and the bits of its plan position.
pub(super) type PointKey = (usize, u64, u64);

/// The key of a located point.
pub(super) fn key_of(loc: &super::Location) -> PointKey {
    (loc.layer, loc.point.x.to_bits(), loc.point.y.to_bits())
}

/// Values kept per point in two generations, each of at most a capacity's weight: a full current generation
/// becomes the old one, and a point found in the old one moves back to the current. So a sweep over more
/// points than one generation holds (one source's field to twenty thousand targets, then the next source's)
/// keeps finding them, where clearing everything when full would find none. Each value is kept with the
/// radius it was found within, and answers for any radius up to that.
#[derive(Debug)]
pub(super) struct Generations<V> {
    /// Each point's radius, value and weight.
    current: HashMap<PointKey, Entry<V>, PointHash>,
    old: HashMap<PointKey, Entry<V>, PointHash>,
    /// The weight the current generation holds, and the most it may.
    weight: usize,
    capacity: usize,
}

/// A kept value: the radius it was found within, the value and its weight.
type Entry<V> = (f64, V, usize);

impl<V: Clone> Generations<V> {
    pub(super) fn new(capacity: usize) -> Self {
        Self { current: HashMap::default(), old: HashMap::default(), weight: 0, capacity }
    }

    /// The value of `key` found within at least `radius`.
    pub(super) fn get(&mut self, key: PointKey, radius: f64) -> Option<V> {
        if let Some((_, v, _)) = self.current.get(&key).filter(|k| k.0 >= radius) {
            return Some(v.clone());
        }
        let (r, v, weight) = self.old.remove(&key).filter(|k| k.0 >= radius)?;
        self.put(key, r, v.clone(), weight);
        Some(v)
    }

    /// Keeps `value`, found within `radius`, at a weight of `weight`.
    pub(super) fn put(&mut self, key: PointKey, radius: f64, value: V, weight: usize) {
        if self.weight + weight > self.capacity && !self.current.contains_key(&key) {
            self.old = std::mem::take(&mut self.current);
            self.weight = 0;
        }
        self.weight += weight;
        if let Some(replaced) = self.current.insert(key, (radius, value, weight)) {
            self.weight -= replaced.2;
        }
    }
}

/// A hasher for point keys (a multiply and a rotate a word, as rustc's own hasher): the keys are a table's
/// own positions, never an adversary's, and SipHash cost a query more than some of its geometry.
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct PointHash;

impl BuildHasher for PointHash {
    type Hasher = PointHasher;

    fn build_hasher(&self) -> PointHasher {
        PointHasher(0)
    }
}

pub(super) struct PointHasher(u64);

impl PointHasher {
    fn add(&mut self, word: u64) {
        self.0 = (self.0.rotate_left(5) ^ word).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

impl Hasher for PointHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.add(u64::from_le_bytes(word));
        }
    }

    fn write_u64(&mut self, word: u64) {
        self.add(word);
    }

    fn write_usize(&mut self, word: usize) {
        self.add(word as u64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sweeping more points than one generation holds, again and again, still finds most of them; a value
    /// kept within a smaller radius does not answer for a larger one.
    #[test]
    fn a_sweep_over_more_points_than_a_generation_keeps_finding_them() {
        let capacity = 1 << 10;
        let mut kept: Generations<Sight> = Generations::new(capacity);
        let n = capacity + capacity / 4;
        let sight: Sight = Arc::from(vec![(1, 2.0)]);
        let key = |i: usize| (0, i as u64, 0);
        for i in 0..n {
            kept.put(key(i), f64::INFINITY, sight.clone(), 1);
        }
        for _ in 0..3 {
            let mut found = 0;
            for i in 0..n {
                if kept.get(key(i), f64::INFINITY).is_some() {
                    found += 1;
                } else {
                    kept.put(key(i), f64::INFINITY, sight.clone(), 1);
                }
            }
            assert!(found * 10 >= n * 7, "{found} of {n} found");
        }
        kept.put(key(0), 3.0, sight.clone(), 1);
        assert!(kept.get(key(0), 2.0).is_some() && kept.get(key(0), 5.0).is_none());
    }

    /// A generation rolls over by weight, not by count: heavy values make room sooner.
    #[test]
    fn a_generation_holds_its_capacity_in_weight() {
        let mut kept: Generations<u32> = Generations::new(100);
        for i in 0..10 {
            kept.put((0, i, 0), 1.0, 7, 10);
        }
        assert!(kept.get((0, 0, 0), 1.0).is_some(), "ten of weight ten fit");
        kept.put((0, 99, 0), 1.0, 7, 10);
        assert_eq!(kept.current.len(), 1, "the eleventh starts a new generation");
        assert!(kept.get((0, 5, 0), 1.0).is_some(), "the old generation still answers");
    }
}
