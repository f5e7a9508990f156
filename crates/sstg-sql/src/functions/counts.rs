//! Scalar functions of two non-negative counts returning a float (Wilson bounds, McNemar).

use std::sync::Arc;

use arrow::array::{Array, ArrayRef, Float64Array};

use super::args::as_i64;
use arrow::datatypes::DataType;
use datafusion::common::{Result, exec_err};
use datafusion::logical_expr::{
    ColumnarValue, Documentation, ScalarFunctionArgs, ScalarUDFImpl, Signature, Volatility,
};

/// A scalar function `name(a, b)` over two integer counts, computed row by row by `f`.
///
/// Equality and hashing go by name: function names are unique in a session.
#[derive(Debug)]
pub struct CountsFunction {
    name: &'static str,
    signature: Signature,
    doc: &'static Documentation,
    f: fn(u64, u64) -> std::result::Result<f64, String>,
}

impl PartialEq for CountsFunction {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}

impl Eq for CountsFunction {}

impl std::hash::Hash for CountsFunction {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.name.hash(state);
    }
}

impl CountsFunction {
    pub fn new(
        name: &'static str,
        doc: &'static Documentation,
        f: fn(u64, u64) -> std::result::Result<f64, String>,
    ) -> Self {
        Self { name, signature: Signature::uniform(2, vec![DataType::Int64], Volatility::Immutable), doc, f }
    }
}

impl ScalarUDFImpl for CountsFunction {
    fn name(&self) -> &str {
        self.name
    }

    fn signature(&self) -> &Signature {
        &self.signature
    }

    fn return_type(&self, _arg_types: &[DataType]) -> Result<DataType> {
        Ok(DataType::Float64)
    }

    fn invoke_with_args(&self, args: ScalarFunctionArgs) -> Result<ColumnarValue> {
        let arrays = ColumnarValue::values_to_arrays(&args.args)?;
        let (a, b) = (as_i64(self.name, "argument 1", &arrays[0])?, as_i64(self.name, "argument 2", &arrays[1])?);
        let mut out = Vec::with_capacity(a.len());
        for i in 0..a.len() {
            if a.is_null(i) || b.is_null(i) {
                out.push(None);
                continue;
            }
            let (x, y) = (a.value(i), b.value(i));
            if x < 0 || y < 0 {
                return exec_err!("{}({x}, {y}) at row {i}: counts must be non-negative", self.name);
            }
            match (self.f)(x as u64, y as u64) {
                Ok(v) => out.push(Some(v)),
                Err(e) => return exec_err!("{}({x}, {y}) at row {i}: {e}", self.name),
            }
        }
        let array: ArrayRef = Arc::new(Float64Array::from(out));
        Ok(if args.args.iter().all(|a| matches!(a, ColumnarValue::Scalar(_))) {
            ColumnarValue::Scalar(datafusion::common::ScalarValue::try_from_array(&array, 0)?)
        } else {
            ColumnarValue::Array(array)
        })
    }

    fn documentation(&self) -> Option<&Documentation> {
        Some(self.doc)
    }
}
