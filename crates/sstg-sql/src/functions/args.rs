//! Reading function arguments as the types the statistics need, with errors naming the function.

use arrow::array::{Array, ArrayRef, Float64Array, Int64Array};
use arrow::compute::cast;
use arrow::datatypes::DataType;
use datafusion::common::{Result, exec_err};

/// `a` cast to `Float64`.
pub fn as_f64(name: &str, what: &str, a: &ArrayRef) -> Result<Float64Array> {
    let c = cast(a, &DataType::Float64)?;
    if let Some(x) = c.as_any().downcast_ref::<Float64Array>() {
        Ok(x.clone())
    } else {
        exec_err!("{name}: {what} must be numeric, got {}", a.data_type())
    }
}

/// `a` cast to `Int64`.
pub fn as_i64(name: &str, what: &str, a: &ArrayRef) -> Result<Int64Array> {
    let c = cast(a, &DataType::Int64)?;
    if let Some(x) = c.as_any().downcast_ref::<Int64Array>() {
        Ok(x.clone())
    } else {
        exec_err!("{name}: {what} must be an integer, got {}", a.data_type())
    }
}
