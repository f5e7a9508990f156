//! Fixed vocabularies: a column whose values come from a closed list is a Rust enum with one string mapping.
//!
//! [`vocabulary!`](crate::vocabulary) defines the enum, its string mapping (serde, `Display`, `FromStr`) and
//! its column type (stored as `Utf8`, so SQL, polars and DuckDB read plain strings). The table macro takes the
//! allowed values from the enum into `schemas/` (the JSON's `values`, the README's "One of"), and a test checks that no column
//! description names a value the enum does not have. Reading a file with a value outside the list is an
//! error naming the column, the row and the allowed values.

/// Whether `T` is a vocabulary, and its values.
pub trait Vocabulary: Sized + Copy + 'static {
    /// Every value, in declaration order.
    const ALL: &'static [Self];
    /// Every value's string, in declaration order.
    const VALUES: &'static [&'static str];
    /// The value's string.
    fn as_str(self) -> &'static str;
    /// The value of `s`, if it is one.
    fn parse(s: &str) -> Option<Self>;
}

/// The refusal of `value` for a vocabulary with `values`.
pub fn unknown(what: &str, value: &str, values: &[&str]) -> String {
    format!("{what} {value:?} is not one of {}", values.iter().map(|v| format!("`{v}`")).collect::<Vec<_>>().join(", "))
}

/// Defines a vocabulary enum outside a table (a parameter, a backend, an output format): the enum, serde, `Display`,
/// `FromStr` and [`Vocabulary`], one string per value. [`vocabulary!`](crate::vocabulary) adds the column type.
#[macro_export]
macro_rules! vocabulary_enum {
    (
        $(#[doc = $doc:literal])*
        pub enum $name:ident {
            $(
                $(#[doc = $vdoc:literal])*
                $variant:ident = $value:literal
            ),+ $(,)?
        }
    ) => {
        $(#[doc = $doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
        pub enum $name {
            $(
                $(#[doc = $vdoc])*
                #[serde(rename = $value)]
                $variant,
            )+
        }

        impl $crate::vocab::Vocabulary for $name {
            const ALL: &'static [Self] = &[$(Self::$variant),+];
            const VALUES: &'static [&'static str] = &[$($value),+];
            fn as_str(self) -> &'static str {
                match self {
                    $(Self::$variant => $value,)+
                }
            }
            fn parse(s: &str) -> Option<Self> {
                match s {
                    $($value => Some(Self::$variant),)+
                    _ => None,
                }
            }
        }

        impl $name {
            /// The value's string (as stored in the column).
            pub fn as_str(self) -> &'static str {
                <Self as $crate::vocab::Vocabulary>::as_str(self)
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.pad(self.as_str())
            }
        }

        impl std::str::FromStr for $name {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                <Self as $crate::vocab::Vocabulary>::parse(s).ok_or_else(|| {
                    $crate::vocab::unknown(stringify!($name), s, <Self as $crate::vocab::Vocabulary>::VALUES)
                })
            }
        }
    };
}

/// Defines a vocabulary enum: `pub enum Status { /// doc  Ok = "ok", … }`.
#[macro_export]
macro_rules! vocabulary {
    (
        $(#[doc = $doc:literal])*
        pub enum $name:ident {
            $(
                $(#[doc = $vdoc:literal])*
                $variant:ident = $value:literal
            ),+ $(,)?
        }
    ) => {
        $crate::vocabulary_enum! {
            $(#[doc = $doc])*
            pub enum $name {
                $(
                    $(#[doc = $vdoc])*
                    $variant = $value
                ),+
            }
        }

        impl $crate::column::ColumnType for $name {
            fn data_type() -> arrow::datatypes::DataType {
                arrow::datatypes::DataType::Utf8
            }
            fn values() -> Option<&'static [&'static str]> {
                Some(<Self as $crate::vocab::Vocabulary>::VALUES)
            }
            fn build<'a>(values: impl Iterator<Item = &'a Self>) -> arrow::array::ArrayRef {
                std::sync::Arc::new(values.map(|v| Some(v.as_str())).collect::<arrow::array::StringArray>())
            }
            fn extract(array: &dyn arrow::array::Array) -> Result<Vec<Self>, String> {
                let strings = <String as $crate::column::ColumnType>::extract(array)?;
                strings.iter().enumerate().map(|(i, s)| s.parse().map_err(|e| format!("row {i}: {e}"))).collect()
            }
        }

        impl $crate::column::ColumnType for Option<$name> {
            fn data_type() -> arrow::datatypes::DataType {
                arrow::datatypes::DataType::Utf8
            }
            fn nullable() -> bool {
                true
            }
            fn values() -> Option<&'static [&'static str]> {
                Some(<$name as $crate::vocab::Vocabulary>::VALUES)
            }
            fn build<'a>(values: impl Iterator<Item = &'a Self>) -> arrow::array::ArrayRef {
                std::sync::Arc::new(values.map(|v| v.map($name::as_str)).collect::<arrow::array::StringArray>())
            }
            fn extract(array: &dyn arrow::array::Array) -> Result<Vec<Self>, String> {
                let strings = <Option<String> as $crate::column::ColumnType>::extract(array)?;
                strings
                    .iter()
                    .enumerate()
                    .map(|(i, s)| s.as_deref().map(str::parse).transpose().map_err(|e| format!("row {i}: {e}")))
                    .collect()
            }
        }
    };
}
