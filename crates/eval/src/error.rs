//! The error type of the eval crate.

/// What can go wrong computing an error metric.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum EvalError {
    /// Two inputs that must agree in size do not.
    #[error("{what}: expected {expected}, found {found}")]
    ShapeMismatch {
        /// Which inputs.
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Size found.
        found: usize,
    },
    /// A correspondence index points outside its shape.
    #[error("correspondence pair {pair}: {side} index {index} out of range (shape has {n} vertices)")]
    IndexOutOfRange {
        /// Pair number.
        pair: usize,
        /// "source" or "target".
        side: &'static str,
        /// The index.
        index: usize,
        /// Vertex count of that shape.
        n: usize,
    },
    /// The reference function has zero norm, so a relative error is undefined.
    #[error("column {column}: the reference function has zero norm on the compared vertices")]
    ZeroReference {
        /// Column.
        column: usize,
    },
    /// A non-finite value.
    #[error("non-finite value in {what}, column {column}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Column.
        column: usize,
    },
    /// No functions or no pairs to average over.
    #[error("nothing to average: {what}")]
    Empty {
        /// What is empty.
        what: &'static str,
    },
    /// The transfer being scored failed.
    #[error("transfer by {method} failed: {why}")]
    Transfer {
        /// The transfer method's name.
        method: String,
        /// Its error, in words.
        why: String,
    },
}
