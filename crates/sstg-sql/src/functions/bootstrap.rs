//! The accumulator shared by the bootstrap aggregates.
//!
//! The authors' bootstrap draws depend on the order of the values (NumPy resamples indices). SQL has no row
//! order, so the accumulator sorts before drawing: by the optional `order_key` argument (pass
//! `episode_key` to fix the order the way the paper tables do), then by value. The same rows therefore give
//! the same interval however DataFusion partitions the input.

use std::sync::Arc;

use super::args::{as_f64, as_i64};
use arrow::array::{Array, ArrayRef, Float64Array, ListArray, StringArray};
use arrow::compute::cast;
use arrow::datatypes::{DataType, Field, FieldRef};
use datafusion::common::{Result, ScalarValue, exec_err};
use datafusion::logical_expr::function::{AccumulatorArgs, StateFieldsArgs};
use datafusion::logical_expr::{Accumulator, AggregateUDFImpl, Documentation, Signature, TypeSignature, Volatility};
use sstg_core::stats::Interval;
use sstg_core::store::Store;

/// Which bound an aggregate returns.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum Bound {
    /// The 2.5 % quantile.
    #[default]
    Lo,
    /// The 97.5 % quantile.
    Hi,
}

/// `name(x, seed, n_boot [, key])` or, paired, `name(a, b, seed, n_boot [, key])` resampling `b − a`.
#[derive(Debug, PartialEq, Eq, Hash)]
pub struct BootstrapAggregate {
    name: &'static str,
    bound: Bound,
    paired: bool,
    signature: Signature,
    doc: &'static Documentation,
}

impl BootstrapAggregate {
    pub fn new(name: &'static str, bound: Bound, paired: bool, doc: &'static Documentation) -> Self {
        let base = if paired { 4 } else { 3 };
        let signature =
            Signature::one_of(vec![TypeSignature::Any(base), TypeSignature::Any(base + 1)], Volatility::Immutable);
        Self { name, bound, paired, signature, doc }
    }
}

impl AggregateUDFImpl for BootstrapAggregate {
    fn name(&self) -> &str {
        self.name
    }

    fn signature(&self) -> &Signature {
        &self.signature
    }

    fn return_type(&self, _arg_types: &[DataType]) -> Result<DataType> {
        Ok(DataType::Float64)
    }

    fn accumulator(&self, _args: AccumulatorArgs) -> Result<Box<dyn Accumulator>> {
        Ok(Box::new(BootstrapAccumulator {
            name: self.name,
            bound: self.bound,
            paired: self.paired,
            ..Default::default()
        }))
    }

    fn state_fields(&self, args: StateFieldsArgs) -> Result<Vec<FieldRef>> {
        let item = |t: DataType| Arc::new(Field::new_list_field(t, true));
        Ok(vec![
            Arc::new(Field::new(format!("{}[values]", args.name), DataType::List(item(DataType::Float64)), true)),
            Arc::new(Field::new(format!("{}[keys]", args.name), DataType::List(item(DataType::Utf8)), true)),
            Arc::new(Field::new(format!("{}[seed]", args.name), DataType::Int64, true)),
            Arc::new(Field::new(format!("{}[n_boot]", args.name), DataType::Int64, true)),
        ])
    }

    fn documentation(&self) -> Option<&Documentation> {
        Some(self.doc)
    }
}

#[derive(Debug, Default)]
struct BootstrapAccumulator {
    name: &'static str,
    bound: Bound,
    paired: bool,
    values: Vec<f64>,
    keys: Vec<String>,
    seed: Option<i64>,
    n_boot: Option<i64>,
}

/// An order-preserving text form of a key: integers as offset fixed-width decimals, floats by their total
/// order bits, text as is.
fn sort_keys(name: &str, a: &ArrayRef) -> Result<Vec<Option<String>>> {
    let t = a.data_type();
    if t.is_integer() {
        let v = as_i64(name, "order_key", a)?;
        Ok((0..v.len())
            .map(|i| (!v.is_null(i)).then(|| format!("{:020}", i128::from(v.value(i)) - i128::from(i64::MIN))))
            .collect())
    } else if t.is_floating() {
        let v = as_f64(name, "order_key", a)?;
        Ok((0..v.len())
            .map(|i| {
                (!v.is_null(i)).then(|| {
                    let bits = v.value(i).to_bits() as i64;
                    let ordered = bits ^ ((((bits >> 63) as u64) >> 1) as i64);
                    format!("{:020}", i128::from(ordered) - i128::from(i64::MIN))
                })
            })
            .collect())
    } else {
        let c = cast(a, &DataType::Utf8)?;
        if let Some(s) = c.as_any().downcast_ref::<StringArray>() {
            Ok((0..s.len()).map(|i| (!s.is_null(i)).then(|| s.value(i).to_owned())).collect())
        } else {
            exec_err!("{name}: order_key of type {t} cannot be ordered")
        }
    }
}

impl BootstrapAccumulator {
    fn set_constant(name: &str, slot: &mut Option<i64>, what: &str, value: i64) -> Result<()> {
        match *slot {
            Some(prev) if prev != value => {
                exec_err!("{name}: {what} must be the same for every row of a group, got {prev} and {value}")
            }
            _ => {
                *slot = Some(value);
                Ok(())
            }
        }
    }
}

impl Accumulator for BootstrapAccumulator {
    fn update_batch(&mut self, values: &[ArrayRef]) -> Result<()> {
        let name = self.name;
        let (data, rest) = if self.paired {
            let a = as_f64(name, "a", &values[0])?;
            let b = as_f64(name, "b", &values[1])?;
            let d: Float64Array =
                (0..a.len()).map(|i| (!a.is_null(i) && !b.is_null(i)).then(|| b.value(i) - a.value(i))).collect();
            (d, &values[2..])
        } else {
            (as_f64(name, "x", &values[0])?, &values[1..])
        };
        let seeds = as_i64(name, "seed", &rest[0])?;
        let n_boots = as_i64(name, "n_boot", &rest[1])?;
        let keys = rest.get(2).map(|k| sort_keys(name, k)).transpose()?;
        for i in 0..data.len() {
            if data.is_null(i) {
                continue;
            }
            let x = data.value(i);
            if !x.is_finite() {
                return exec_err!("{name}: value {x} at row {i} is not finite");
            }
            if seeds.is_null(i) || n_boots.is_null(i) {
                return exec_err!("{name}: seed and n_boot must not be NULL");
            }
            Self::set_constant(name, &mut self.seed, "seed", seeds.value(i))?;
            Self::set_constant(name, &mut self.n_boot, "n_boot", n_boots.value(i))?;
            self.values.push(x);
            self.keys.push(keys.as_ref().and_then(|k| k[i].clone()).unwrap_or_default());
        }
        Ok(())
    }

    fn evaluate(&mut self) -> Result<ScalarValue> {
        if self.values.is_empty() {
            return Ok(ScalarValue::Float64(None));
        }
        let name = self.name;
        let (Some(seed), Some(n_boot)) = (self.seed, self.n_boot) else {
            return exec_err!("{name}: missing seed or n_boot");
        };
        if seed < 0 {
            return exec_err!("{name}: seed must be non-negative, got {seed}");
        }
        if n_boot < 1 {
            return exec_err!("{name}: n_boot must be at least 1, got {n_boot}");
        }
        let mut order: Vec<usize> = (0..self.values.len()).collect();
        order.sort_by(|&a, &b| self.keys[a].cmp(&self.keys[b]).then(self.values[a].total_cmp(&self.values[b])));
        let sorted: Vec<f64> = order.iter().map(|&i| self.values[i]).collect();
        match interval(&sorted, seed as u64, n_boot as usize) {
            Ok(ci) => Ok(ScalarValue::Float64(Some(match self.bound {
                Bound::Lo => ci.lo,
                Bound::Hi => ci.hi,
            }))),
            Err(e) => exec_err!("{name}: {e}"),
        }
    }

    fn size(&self) -> usize {
        std::mem::size_of_val(self)
            + self.values.capacity() * 8
            + self.keys.iter().map(|k| k.capacity() + 24).sum::<usize>()
    }

    fn state(&mut self) -> Result<Vec<ScalarValue>> {
        let values: Vec<ScalarValue> = self.values.iter().map(|v| ScalarValue::Float64(Some(*v))).collect();
        let keys: Vec<ScalarValue> = self.keys.iter().map(|k| ScalarValue::Utf8(Some(k.clone()))).collect();
        Ok(vec![
            ScalarValue::List(ScalarValue::new_list_nullable(&values, &DataType::Float64)),
            ScalarValue::List(ScalarValue::new_list_nullable(&keys, &DataType::Utf8)),
            ScalarValue::Int64(self.seed),
            ScalarValue::Int64(self.n_boot),
        ])
    }

    fn merge_batch(&mut self, states: &[ArrayRef]) -> Result<()> {
        let name = self.name;
        let (Some(values), Some(keys)) =
            (states[0].as_any().downcast_ref::<ListArray>(), states[1].as_any().downcast_ref::<ListArray>())
        else {
            return exec_err!("{name}: unexpected intermediate state");
        };
        let seeds = as_i64(name, "seed", &states[2])?;
        let n_boots = as_i64(name, "n_boot", &states[3])?;
        for row in 0..values.len() {
            if values.is_null(row) {
                continue;
            }
            let v = as_f64(name, "state", &values.value(row))?;
            let k = cast(&keys.value(row), &DataType::Utf8)?;
            let Some(k) = k.as_any().downcast_ref::<StringArray>() else {
                return exec_err!("{name}: unexpected key state");
            };
            if !seeds.is_null(row) {
                Self::set_constant(name, &mut self.seed, "seed", seeds.value(row))?;
            }
            if !n_boots.is_null(row) {
                Self::set_constant(name, &mut self.n_boot, "n_boot", n_boots.value(row))?;
            }
            for i in 0..v.len() {
                self.values.push(v.value(i));
                self.keys.push(k.value(i).to_owned());
            }
        }
        Ok(())
    }
}

/// What one interval is keyed on: its seed, resample count and the values' bits in resampling order.
type IntervalKey = (u64, usize, Vec<u64>);

/// Intervals computed in this process, so `*_lo` and `*_hi` over the same group (a table asks for both) draw
/// the resamples once. Keyed exactly (no hash stands for the values), and bounded.
static INTERVALS: std::sync::LazyLock<std::sync::Mutex<std::collections::HashMap<IntervalKey, Interval>>> =
    std::sync::LazyLock::new(Default::default);

/// The most intervals [`INTERVALS`] keeps; when full it starts again.
const MAX_REMEMBERED: usize = 256;

/// Where intervals are kept between processes (`None`: this process only). See [`keep_intervals_in`].
static STORE: std::sync::RwLock<Option<Store>> = std::sync::RwLock::new(None);

/// Keeps every bootstrap interval computed from now on in `dir` (`None`: in this process only), a side cache
/// (`sstg_core::store`) with one small file per interval keyed by what it is computed from (the resampler's
/// version as the salt, the seed, the resample count and the values' bits in resampling order), and serves it
/// from there the next time: the pipeline's tables stage points this at the stage cache, so a table re-rendered
/// after one parameter changed redraws only the intervals whose rows changed (10,000 resamples of 1,000 episodes
/// is 10⁷ draws each). The stored bounds are the computed ones to the bit; a file that does not read back as two
/// bounds is ignored and rewritten.
pub fn keep_intervals_in(dir: Option<std::path::PathBuf>) {
    if let Ok(mut store) = STORE.write() {
        *store = dir.map(|d| Store::at(&d, RESAMPLER, "ci"));
    }
}

/// Bumped whenever [`sstg_core::stats::bootstrap_mean_ci`] could give another interval for the same inputs.
const RESAMPLER: &str = "sstg bootstrap_mean_ci 1 (numpy default_rng choice, pairwise mean, percentile)";

fn stored_name(store: &Store, seed: u64, n_boot: usize, values: &[f64]) -> String {
    let bits: Vec<u8> = values.iter().flat_map(|v| v.to_bits().to_le_bytes()).collect();
    store.key(&[seed.to_le_bytes().as_slice(), &(n_boot as u64).to_le_bytes(), &bits])
}

/// The interval stored under `name`, if one reads back whole.
fn read_stored(store: &Store, name: &str) -> Option<Interval> {
    let text = String::from_utf8(store.get(name)?).ok()?;
    let mut bounds = text.split_whitespace().map(|w| u64::from_str_radix(w, 16).ok().map(f64::from_bits));
    let (lo, hi) = (bounds.next()??, bounds.next()??);
    (bounds.next().is_none() && lo.is_finite() && hi.is_finite() && lo <= hi).then_some(Interval { lo, hi })
}

/// Stores `ci` under `name` (atomically; a failure only means it is computed again next time).
fn store(store: &Store, name: &str, ci: Interval) {
    let text = format!("{:016x} {:016x}\n", ci.lo.to_bits(), ci.hi.to_bits());
    let _ = store.put(name, text.as_bytes());
}

/// [`sstg_core::stats::bootstrap_mean_ci`], remembered in this process and, when [`keep_intervals_in`] names a
/// directory, across processes.
fn interval(values: &[f64], seed: u64, n_boot: usize) -> sstg_core::Result<Interval> {
    let key = (seed, n_boot, values.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
    if let Some(ci) = INTERVALS.lock().ok().and_then(|m| m.get(&key).copied()) {
        return Ok(ci);
    }
    let dir = STORE.read().ok().and_then(|d| d.clone());
    let name = dir.as_ref().map(|d| stored_name(d, seed, n_boot, values));
    let stored = dir.as_ref().zip(name.as_deref()).and_then(|(d, n)| read_stored(d, n));
    let ci = if let Some(ci) = stored {
        ci
    } else {
        let ci = sstg_core::stats::bootstrap_mean_ci(values, seed, n_boot)?;
        if let (Some(d), Some(n)) = (dir.as_ref(), name.as_deref()) {
            store(d, n, ci);
        }
        ci
    };
    if let Ok(mut m) = INTERVALS.lock() {
        if m.len() >= MAX_REMEMBERED {
            m.clear();
        }
        m.insert(key, ci);
    }
    Ok(ci)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// An interval kept in a directory reads back to the bit, a damaged file is recomputed and rewritten, and
    /// other values, seeds or resample counts are other files.
    #[test]
    fn kept_intervals_read_back_exactly_and_damaged_ones_are_recomputed() {
        let dir = tempfile::tempdir().unwrap();
        let kept = Store::at(dir.path(), RESAMPLER, "ci");
        let values = [0.1, 0.5, 0.9, 0.0, 1.0];
        let want = sstg_core::stats::bootstrap_mean_ci(&values, 0, 10_000).unwrap();
        let name = stored_name(&kept, 0, 10_000, &values);
        store(&kept, &name, want);
        let got = read_stored(&kept, &name).unwrap();
        assert_eq!((got.lo.to_bits(), got.hi.to_bits()), (want.lo.to_bits(), want.hi.to_bits()));
        assert_ne!(name, stored_name(&kept, 1, 10_000, &values));
        assert_ne!(name, stored_name(&kept, 0, 9_999, &values));
        assert_ne!(name, stored_name(&kept, 0, 10_000, &values[..4]));
        for damaged in ["", "3fc1 ", "zz 3ff0000000000000", "3ff0000000000000 3fe0000000000000", "1 2 3"] {
            kept.put(&name, damaged.as_bytes()).unwrap();
            assert!(read_stored(&kept, &name).is_none(), "{damaged:?} was read as an interval");
        }
    }
}
