//! softbody: a 2D mass-spring cloth engine (the CPU engine of the `softbody` package).
//!
//! The physics modules know nothing of Python; `python` (behind the `python` feature)
//! is the only module that touches pyo3.

pub mod alloc;
pub mod consts;
pub mod contract;
pub mod engine;
pub mod ensemble;
mod ensemble_lanes;
pub mod error;
mod extended;
pub mod extras;
#[cfg(feature = "python")]
mod fair_lock;
mod float32;
mod lane_pass;
mod lane_step;
pub mod params;
pub mod rng;
mod row;
mod simd;
pub mod source_hash;
mod special;
pub mod step;
mod wavefront;

#[cfg(feature = "python")]
mod py_errors;
#[cfg(feature = "python")]
mod python;
#[cfg(feature = "python")]
mod python_ensemble;

#[cfg(test)]
mod lane_tests;
#[cfg(test)]
mod tests;

pub use consts::StepConsts;
pub use engine::{Engine, StepControls};
pub use ensemble::Ensemble;
pub use error::CoreError;
pub use extras::{Circle, Extras};
pub use params::Params;

/// The CUDA kernel source, embedded so that every wheel carries it.
pub const CUDA_SOURCE: &str = include_str!("../cuda/softbody.cu");
