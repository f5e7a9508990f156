//! Rust field types ↔ Arrow columns.
//!
//! Each table module lists its columns as typed Rust fields; [`ColumnType`] says how each field type is
//! stored. Reading casts a compatible column first (`LargeUtf8` or `Utf8View` written by polars, `Int32` for
//! `Int64`), so files rewritten by other tools still load.

use std::cmp::Ordering;
use std::sync::Arc;

use arrow::array::{Array, ArrayRef, BinaryArray, BooleanArray, Float64Array, Int64Array, StringArray, UInt32Array};
use arrow::compute::cast;
use arrow::datatypes::DataType;

/// A Rust type that is one Arrow column.
pub trait ColumnType: Sized {
    /// The Arrow type of the column.
    fn data_type() -> DataType;
    /// Whether the column may hold nulls (`Option<T>` fields).
    fn nullable() -> bool {
        false
    }
    /// The allowed values, for a vocabulary column (see [`crate::vocab`]).
    fn values() -> Option<&'static [&'static str]> {
        None
    }
    /// Builds the column from one value per row.
    fn build<'a>(values: impl Iterator<Item = &'a Self>) -> ArrayRef
    where
        Self: 'a;
    /// Reads every row of the column. The array has already been cast to [`Self::data_type`].
    fn extract(array: &dyn Array) -> Result<Vec<Self>, String>;
}

/// Casts `array` to `T`'s type (when it differs) and extracts it.
pub fn read_column<T: ColumnType>(array: &ArrayRef) -> Result<Vec<T>, String> {
    let target = T::data_type();
    if array.data_type() == &target {
        T::extract(array.as_ref())
    } else {
        let cast_array =
            cast(array, &target).map_err(|e| format!("has type {}, expected {target} ({e})", array.data_type()))?;
        T::extract(cast_array.as_ref())
    }
}

macro_rules! column_type {
    ($rust:ty, $arrow:ident, $array:ident, |$a:ident, $i:ident| $get:expr, |$v:ident| $put:expr) => {
        impl ColumnType for $rust {
            fn data_type() -> DataType {
                DataType::$arrow
            }
            fn build<'a>(values: impl Iterator<Item = &'a Self>) -> ArrayRef {
                Arc::new(values.map(|$v| Some($put)).collect::<$array>())
            }
            fn extract(array: &dyn Array) -> Result<Vec<Self>, String> {
                let $a = downcast::<$array>(array)?;
                (0..$a.len())
                    .map(|$i| {
                        if $a.is_null($i) {
                            Err(format!("row {} is null; the column is required", $i))
                        } else {
                            Ok($get)
                        }
                    })
                    .collect()
            }
        }

        impl ColumnType for Option<$rust> {
            fn data_type() -> DataType {
                DataType::$arrow
            }
            fn nullable() -> bool {
                true
            }
            fn build<'a>(values: impl Iterator<Item = &'a Self>) -> ArrayRef {
                Arc::new(values.map(|o| o.as_ref().map(|$v| $put)).collect::<$array>())
            }
            fn extract(array: &dyn Array) -> Result<Vec<Self>, String> {
                let $a = downcast::<$array>(array)?;
                Ok((0..$a.len()).map(|$i| if $a.is_null($i) { None } else { Some($get) }).collect())
            }
        }
    };
}

fn downcast<T: 'static>(array: &dyn Array) -> Result<&T, String> {
    array.as_any().downcast_ref::<T>().ok_or_else(|| format!("unexpected array type {}", array.data_type()))
}

column_type!(String, Utf8, StringArray, |a, i| a.value(i).to_owned(), |v| v.as_str());
column_type!(u32, UInt32, UInt32Array, |a, i| a.value(i), |v| *v);
column_type!(i64, Int64, Int64Array, |a, i| a.value(i), |v| *v);
column_type!(f64, Float64, Float64Array, |a, i| a.value(i), |v| *v);
column_type!(bool, Boolean, BooleanArray, |a, i| a.value(i), |v| *v);
column_type!(Vec<u8>, Binary, BinaryArray, |a, i| a.value(i).to_vec(), |v| v.as_slice());

/// The order of key columns. Floats use the IEEE total order; `None` sorts first.
pub trait KeyOrd {
    /// Compares two key values.
    fn key_cmp(&self, other: &Self) -> Ordering;
    /// The value as it appears in an error message.
    fn key_display(&self) -> String;
}

macro_rules! key_ord {
    ($($t:ty),*) => {$(
        impl KeyOrd for $t {
            fn key_cmp(&self, other: &Self) -> Ordering {
                self.cmp(other)
            }
            fn key_display(&self) -> String {
                format!("{self:?}")
            }
        }
    )*};
}
key_ord!(String, u32, i64, bool);

impl KeyOrd for f64 {
    fn key_cmp(&self, other: &Self) -> Ordering {
        self.total_cmp(other)
    }
    fn key_display(&self) -> String {
        format!("{self}")
    }
}

impl<T: KeyOrd> KeyOrd for Option<T> {
    fn key_cmp(&self, other: &Self) -> Ordering {
        match (self, other) {
            (None, None) => Ordering::Equal,
            (None, Some(_)) => Ordering::Less,
            (Some(_), None) => Ordering::Greater,
            (Some(a), Some(b)) => a.key_cmp(b),
        }
    }
    fn key_display(&self) -> String {
        self.as_ref().map_or_else(|| "null".to_owned(), KeyOrd::key_display)
    }
}
