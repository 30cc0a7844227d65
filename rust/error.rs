//! The engine's one error type.

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum CoreError {
    /// A parameter outside its allowed range.
    InvalidParam {
        field: &'static str,
        value: String,
        allowed: String,
    },
    /// An array whose length does not match the grid.
    ShapeMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// A point index outside the grid.
    IndexOutOfRange { index: usize, points: usize },
    /// A point index given twice in one call.
    DuplicateIndex { index: usize },
    /// An allocation the operating system refused.
    OutOfMemory { bytes: usize },
    /// The state holds explicit velocities (set, not yet stepped): no positions pair.
    NoPositionsPair,
}

impl fmt::Display for CoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CoreError::InvalidParam {
                field,
                value,
                allowed,
            } => write!(f, "{field}={value} is not allowed: expected {allowed}"),
            CoreError::ShapeMismatch {
                what,
                expected,
                got,
            } => write!(f, "{what} has {got} elements, expected {expected}"),
            CoreError::IndexOutOfRange { index, points } => {
                write!(
                    f,
                    "point index {index} is outside the grid of {points} points"
                )
            }
            CoreError::DuplicateIndex { index } => {
                write!(f, "point index {index} is given more than once")
            }
            CoreError::OutOfMemory { bytes } => {
                write!(f, "could not allocate {bytes} bytes for the grid")
            }
            CoreError::NoPositionsPair => write!(
                f,
                "the state was set with velocities and not stepped since: it has no \
                 positions one step ago"
            ),
        }
    }
}

impl std::error::Error for CoreError {}
