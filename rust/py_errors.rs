//! softbody.errors' exception types as the bindings raise them, and the engine's errors
//! turned into them: a bad argument is a `ConfigError`, a bad array a `StateError`, a
//! refused allocation an `OutOfMemoryError`. Its own module so that the bindings and
//! the fair lock both use it without depending on each other.

use pyo3::prelude::*;

use crate::error::CoreError;

pyo3::import_exception!(softbody.errors, ConfigError);
pyo3::import_exception!(softbody.errors, StateError);
pyo3::import_exception!(softbody.errors, OutOfMemoryError);

impl From<CoreError> for PyErr {
    fn from(e: CoreError) -> PyErr {
        match e {
            CoreError::InvalidParam {
                field,
                value,
                allowed,
            } => ConfigError::new_err((field, value, allowed)),
            CoreError::OutOfMemory { bytes } => OutOfMemoryError::new_err((bytes, "the grid")),
            CoreError::ShapeMismatch { .. }
            | CoreError::IndexOutOfRange { .. }
            | CoreError::DuplicateIndex { .. }
            | CoreError::NoPositionsPair => StateError::new_err(e.to_string()),
        }
    }
}
