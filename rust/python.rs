//! The pyo3 bindings: conversions only, physics lives in the other modules.
//!
//! Arguments are validated by the Python facade first; what reaches here is checked
//! again for shape (a mismatch is a `ValueError`, never a panic).

use glam::Vec2;
use numpy::{
    PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::consts::StepConsts;
use crate::engine::{Engine, StepControls};
use crate::error::CoreError;
use crate::params::Params;

impl From<CoreError> for PyErr {
    fn from(e: CoreError) -> PyErr {
        PyValueError::new_err(e.to_string())
    }
}

/// The CPU engine of one grid (driven by `softbody.Simulation`).
#[pyclass(name = "Engine", module = "softbody._core")]
struct PyEngine {
    engine: Engine,
}

fn as_vec2(
    what: &'static str,
    a: &PyReadonlyArray3<'_, f32>,
    rows: usize,
    cols: usize,
) -> PyResult<Vec<Vec2>> {
    let shape = a.shape();
    if shape != [rows, cols, 2] {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape ({rows}, {cols}, 2), got {shape:?}"
        )));
    }
    let flat = a
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("{what} must be C-contiguous")))?;
    Ok(flat
        .chunks_exact(2)
        .map(|p| Vec2::new(p[0], p[1]))
        .collect())
}

fn to_array<'py>(
    py: Python<'py>,
    points: &[Vec2],
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, PyArray3<f32>>> {
    let flat: Vec<f32> = points.iter().flat_map(|p| [p.x, p.y]).collect();
    PyArray1::from_vec(py, flat).reshape([rows, cols, 2])
}

#[pymethods]
impl PyEngine {
    #[new]
    #[pyo3(signature = (rows, cols, spring_coeff, rest_length, damping_coeff, mass, gravity, dt, seed, threads=None, steps_per_pass=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        rows: usize,
        cols: usize,
        spring_coeff: f64,
        rest_length: f64,
        damping_coeff: f64,
        mass: f64,
        gravity: f64,
        dt: f64,
        seed: u64,
        threads: Option<usize>,
        steps_per_pass: Option<usize>,
    ) -> PyResult<Self> {
        let params = params(
            rows,
            cols,
            [spring_coeff, rest_length, damping_coeff, mass, gravity, dt],
            seed,
        );
        Ok(PyEngine {
            engine: Engine::new(params, threads, steps_per_pass)?,
        })
    }

    #[getter]
    fn threads(&self) -> usize {
        self.engine.threads()
    }

    /// Steps per pass over memory (the temporal-blocking depth).
    #[getter]
    fn steps_per_pass(&self) -> usize {
        self.engine.steps_per_pass()
    }

    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let p = self.engine.params();
        to_array(py, self.engine.positions(), p.rows, p.cols)
    }

    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let p = self.engine.params();
        to_array(py, &self.engine.velocities(), p.rows, p.cols)
    }

    /// Positions one step ago, or None right after a state was set with velocities.
    fn previous_positions<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<Bound<'py, PyArray3<f32>>>> {
        let p = self.engine.params();
        self.engine
            .previous_positions()
            .map(|prev| to_array(py, prev, p.rows, p.cols))
            .transpose()
    }

    /// Replaces the state with positions now and one step ago (bit-exact continuation).
    fn set_positions_pair(
        &mut self,
        previous: PyReadonlyArray3<'_, f32>,
        positions: PyReadonlyArray3<'_, f32>,
    ) -> PyResult<()> {
        let p = *self.engine.params();
        let prev = as_vec2("previous_positions", &previous, p.rows, p.cols)?;
        let cur = as_vec2("positions", &positions, p.rows, p.cols)?;
        Ok(self.engine.set_positions_pair(&prev, &cur)?)
    }

    fn set_state(
        &mut self,
        positions: PyReadonlyArray3<'_, f32>,
        velocities: PyReadonlyArray3<'_, f32>,
    ) -> PyResult<()> {
        let p = *self.engine.params();
        let pos = as_vec2("positions", &positions, p.rows, p.cols)?;
        let vel = as_vec2("velocities", &velocities, p.rows, p.cols)?;
        Ok(self.engine.set_state(&pos, &vel)?)
    }

    fn set_pinned(&mut self, pinned: PyReadonlyArray2<'_, bool>) -> PyResult<()> {
        let mask: Vec<bool> = pinned.as_array().iter().copied().collect();
        let p = *self.engine.params();
        if pinned.shape() != [p.rows, p.cols] {
            return Err(PyValueError::new_err(format!(
                "pinned must have shape ({}, {}), got {:?}",
                p.rows,
                p.cols,
                pinned.shape()
            )));
        }
        Ok(self.engine.set_pinned(&mask)?)
    }

    fn set_forces(
        &mut self,
        indices: PyReadonlyArray1<'_, i64>,
        forces: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<()> {
        let idx = indices
            .as_array()
            .iter()
            .map(|&i| {
                usize::try_from(i)
                    .map_err(|_| PyValueError::new_err(format!("point index {i} is negative")))
            })
            .collect::<PyResult<Vec<usize>>>()?;
        let f = forces.as_array();
        if f.ncols() != 2 {
            return Err(PyValueError::new_err("forces must have shape (k, 2)"));
        }
        let f: Vec<Vec2> = f
            .rows()
            .into_iter()
            .map(|r| Vec2::new(r[0], r[1]))
            .collect();
        Ok(self.engine.set_forces(&idx, &f)?)
    }

    /// Runs up to n steps with the GIL released; returns how many completed.
    fn step(
        &mut self,
        py: Python<'_>,
        n: u64,
        first_step: u64,
        gravity_enabled: bool,
        external_magnitude: f64,
    ) -> u64 {
        let controls = StepControls {
            first_step,
            gravity_enabled,
            external_magnitude,
        };
        let engine = &mut self.engine;
        py.detach(|| engine.step(n, controls))
    }
}

/// The CUDA kernel source shipped inside this module.
#[pyfunction]
fn cuda_source() -> &'static str {
    crate::CUDA_SOURCE
}

/// Which vector instruction set the step runs with on this CPU.
#[pyfunction]
fn simd_level() -> &'static str {
    crate::engine::simd_level()
}

/// The float32 constants of a step (docs/step-contract.md), derived once from the
/// float64 parameters: the one place the Rust engine, the CUDA engine and the NumPy
/// baseline take them from. Returns {name: float32 value as a Python float}.
#[pyfunction]
#[pyo3(signature = (rows, cols, spring_coeff, rest_length, damping_coeff, mass, gravity, dt, seed, gravity_enabled, external_magnitude))]
#[allow(clippy::too_many_arguments)]
fn step_constants(
    rows: usize,
    cols: usize,
    spring_coeff: f64,
    rest_length: f64,
    damping_coeff: f64,
    mass: f64,
    gravity: f64,
    dt: f64,
    seed: u64,
    gravity_enabled: bool,
    external_magnitude: f64,
) -> PyResult<Vec<(&'static str, f32)>> {
    let p = params(
        rows,
        cols,
        [spring_coeff, rest_length, damping_coeff, mass, gravity, dt],
        seed,
    );
    p.validate()?;
    let k = StepConsts::new(&p, gravity_enabled, external_magnitude);
    Ok(k.named().to_vec())
}

fn params(rows: usize, cols: usize, reals: [f64; 6], seed: u64) -> Params {
    let [spring_coeff, rest_length, damping_coeff, mass, gravity, dt] = reals;
    Params {
        rows,
        cols,
        spring_coeff,
        rest_length,
        damping_coeff,
        mass,
        gravity,
        dt,
        seed,
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEngine>()?;
    m.add_function(wrap_pyfunction!(cuda_source, m)?)?;
    m.add_function(wrap_pyfunction!(simd_level, m)?)?;
    m.add_function(wrap_pyfunction!(step_constants, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The commit this module was built from ("+dirty" when the tree had changes), so a
    // device script can refuse an engine that does not match its checkout.
    m.add("build_commit", env!("SOFTBODY_BUILD_COMMIT"))?;
    m.add("source_hash", env!("SOFTBODY_SOURCE_HASH"))?;
    Ok(())
}
