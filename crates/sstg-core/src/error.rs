//! The one error type of `sstg-core`.

/// Everything in `sstg-core` that can be rejected. Each variant says what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A value that must be a finite number was NaN or infinite.
    #[error("{what} must be a finite number, got {value}")]
    NotFinite {
        /// Which quantity.
        what: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A value lies outside the range it must lie in.
    #[error("{what} = {value} is outside {expected}")]
    OutOfRange {
        /// Which quantity.
        what: &'static str,
        /// The offending value.
        value: f64,
        /// The valid range, in words.
        expected: &'static str,
    },
    /// A normalised box that is not `0 <= x1 < x2 <= 1 and 0 <= y1 < y2 <= 1`.
    #[error("box [{x1}, {y1}, {x2}, {y2}] is invalid: expected 0 <= x1 < x2 <= 1 and 0 <= y1 < y2 <= 1")]
    InvalidBox {
        /// Left edge.
        x1: f64,
        /// Top edge.
        y1: f64,
        /// Right edge.
        x2: f64,
        /// Bottom edge.
        y2: f64,
    },
    /// An image buffer whose length does not match its size.
    #[error("image is {width}x{height} but holds {len} values; expected {}", width * height)]
    ImageSize {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// Number of values found.
        len: usize,
    },
    /// The standoff direction is undefined (paper Eq. 3; the code's `norm < 0.2` rule).
    #[error(
        "object estimate is {distance_m:.3} m from the source base in the ground plane; \
         at least {min_m} m is needed to define the standoff direction"
    )]
    DegenerateDirection {
        /// Horizontal distance between object estimate and source base.
        distance_m: f64,
        /// The minimum required.
        min_m: f64,
    },
    /// A statistic asked of no data.
    #[error("{what}: needs at least one {unit}, got none")]
    Empty {
        /// Which statistic.
        what: &'static str,
        /// What it counts.
        unit: &'static str,
    },
    /// More successes than trials.
    #[error("{successes} successes out of {trials} trials: successes cannot exceed trials")]
    SuccessesExceedTrials {
        /// Successes.
        successes: u64,
        /// Trials.
        trials: u64,
    },
    /// Two inputs that must have the same length do not.
    #[error("{what}: lengths differ ({left} vs {right})")]
    LengthMismatch {
        /// Which operation.
        what: &'static str,
        /// First length.
        left: usize,
        /// Second length.
        right: usize,
    },
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Rejects NaN and infinities, naming the quantity.
pub(crate) fn finite(what: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() { Ok(value) } else { Err(Error::NotFinite { what, value }) }
}
