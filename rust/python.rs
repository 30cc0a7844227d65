//! The pyo3 bindings: conversions only, physics lives in the other modules.
//!
//! Arguments are validated by the Python facade first; what reaches here is checked
//! again, and every error is one of `softbody.errors`' own types (`py_errors.rs`): a bad
//! argument is a `ConfigError` naming it and its allowed range, a bad array a
//! `StateError`, a refused allocation an `OutOfMemoryError` (a `MemoryError`) naming the
//! bytes asked for. Never a panic, never PyO3's own errors.
//!
//! The engine sits behind a mutex: a call while another thread is inside `step` raises
//! `StateError` ("busy") at once. `softbody.Simulation` serialises its calls, so it
//! waits instead and never sees that error.

use std::sync::{Mutex, MutexGuard, TryLockError};

use glam::Vec2;
use numpy::{
    Element, PyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray,
    PyUntypedArrayMethods,
};
use numpy::{Ix1, Ix2, Ix3};
use pyo3::conversion::FromPyObjectOwned;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::alloc::try_with_capacity;
use crate::consts::{ExtraConsts, StepConsts};
use crate::contract::{self as terms, CStruct};
use crate::engine::{Engine, StepControls};
use crate::error::CoreError;
use crate::extras::{Circle, Extras};
use crate::params::Params;

use crate::py_errors::{ConfigError, StateError};

/// A scalar argument, or a `ConfigError` naming it (instead of PyO3's `TypeError` or
/// `OverflowError`).
pub(crate) fn scalar<'py, T: FromPyObjectOwned<'py>>(
    name: &'static str,
    obj: &Bound<'py, PyAny>,
    allowed: &'static str,
) -> PyResult<T> {
    obj.extract::<T>()
        .map_err(|_| ConfigError::new_err((name, obj.clone().unbind(), allowed)))
}

/// A NumPy array argument of exactly this dtype and dimension count, or a `StateError`.
pub(crate) fn array<'py, T: Element, D: numpy::ndarray::Dimension>(
    what: &'static str,
    obj: &Bound<'py, PyAny>,
    expected: &'static str,
) -> PyResult<PyReadonlyArray<'py, T, D>> {
    let arr = obj
        .cast::<PyArray<T, D>>()
        .map_err(|_| StateError::new_err(format!("{what} must be a NumPy array of {expected}")))?;
    arr.try_readonly()
        .map_err(|_| StateError::new_err(format!("{what} is being written elsewhere")))
}

/// User forces as the engines take them: the points' indices (int64, none negative) and
/// their forces (float32 rows of two).
pub(crate) fn force_list(
    indices: &Bound<'_, PyAny>,
    forces: &Bound<'_, PyAny>,
) -> PyResult<(Vec<usize>, Vec<Vec2>)> {
    let idx = array::<i64, Ix1>("indices", indices, "int64 (k,)")?;
    let f = array::<f32, Ix2>("forces", forces, "float32 (k, 2)")?;
    check_shape("forces", f.shape(), &[idx.len(), 2])?;
    let idx = idx
        .as_array()
        .iter()
        .map(|&i| {
            usize::try_from(i)
                .map_err(|_| StateError::new_err(format!("point index {i} is negative")))
        })
        .collect::<PyResult<Vec<usize>>>()?;
    let f = f.as_array();
    Ok((
        idx,
        f.rows()
            .into_iter()
            .map(|r| Vec2::new(r[0], r[1]))
            .collect(),
    ))
}

/// `mutex` taken without waiting, or `StateError`: busy while another thread is inside
/// `step` (the facade class waits for it, the bare `_core` class does not), unknown
/// after a panic inside an earlier call.
pub(crate) fn locked<'a, T>(
    mutex: &'a Mutex<T>,
    noun: &str,
    facade: &str,
    bare: &str,
) -> PyResult<MutexGuard<'a, T>> {
    mutex.try_lock().map_err(|e| match e {
        TryLockError::WouldBlock => StateError::new_err(format!(
            "the {noun} is busy: another thread is inside step() \
             (softbody.{facade} waits for it; a bare softbody._core.{bare} does not)"
        )),
        TryLockError::Poisoned(_) => StateError::new_err(format!(
            "the {noun} failed inside an earlier call and its state is unknown: \
             create a new one"
        )),
    })
}

pub(crate) fn check_shape(what: &'static str, got: &[usize], want: &[usize]) -> PyResult<()> {
    if got == want {
        Ok(())
    } else {
        Err(StateError::new_err(format!(
            "{what} must have shape {want:?}, got {got:?}"
        )))
    }
}

/// The CPU engine of one grid (driven by `softbody.Simulation`).
#[pyclass(name = "Engine", module = "softbody._core", frozen)]
struct PyEngine {
    engine: Mutex<Engine>,
    rows: usize,
    cols: usize,
    threads: usize,
}

/// The points of a checked grid array, without a copy (`Vec2` is two `f32`s).
pub(crate) fn points<'a>(a: &'a PyReadonlyArray<'_, f32, Ix3>) -> PyResult<&'a [Vec2]> {
    let flat = a
        .as_slice()
        .map_err(|_| StateError::new_err("the array must be C-contiguous"))?;
    Ok(bytemuck::cast_slice(flat))
}

impl PyEngine {
    /// The engine, or `StateError` while another thread is inside `step`.
    fn engine(&self) -> PyResult<MutexGuard<'_, Engine>> {
        locked(&self.engine, "engine", "Simulation", "Engine")
    }

    /// A float32 (rows, cols, 2) array argument, checked; `points` views it as `Vec2`s.
    fn grid_array<'py>(
        &self,
        what: &'static str,
        obj: &Bound<'py, PyAny>,
    ) -> PyResult<PyReadonlyArray<'py, f32, Ix3>> {
        let a = array::<f32, Ix3>(what, obj, "float32 (rows, cols, 2)")?;
        check_shape(what, a.shape(), &[self.rows, self.cols, 2])?;
        if !a.is_c_contiguous() {
            return Err(StateError::new_err(format!("{what} must be C-contiguous")));
        }
        Ok(a)
    }

    fn to_array<'py>(
        &self,
        py: Python<'py>,
        points: &[Vec2],
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        rows_array(py, points, self.rows, self.cols)
    }
}

/// Rows of points as a float32 (rows, cols, 2) array.
fn rows_array<'py>(
    py: Python<'py>,
    points: &[Vec2],
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, PyArray3<f32>>> {
    let mut flat = try_with_capacity(points.len() * 2)?;
    flat.extend(points.iter().flat_map(|p| [p.x, p.y]));
    PyArray1::from_vec(py, flat).reshape([rows, cols, 2])
}

#[pymethods]
impl PyEngine {
    /// `config`: any object with the specification's fields as attributes (a
    /// `softbody.Config`): rows, cols, spring_coeff, rest_length, damping_coeff, mass,
    /// gravity, dt, seed.
    #[new]
    #[pyo3(signature = (config, threads=None, steps_per_pass=None))]
    fn new(
        config: &Bound<'_, PyAny>,
        threads: Option<&Bound<'_, PyAny>>,
        steps_per_pass: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let params = params_of(config)?;
        let count = threads
            .map(|t| scalar("threads", t, "None or an integer >= 1"))
            .transpose()?;
        let depth = steps_per_pass
            .map(|d| scalar("steps_per_pass", d, "None or a positive integer"))
            .transpose()?;
        let engine = Engine::new(params, count, depth).map_err(|e| match e {
            // Name the value as the caller passed it, not as its float32 rounding.
            CoreError::InvalidParam {
                field, ref allowed, ..
            } => {
                let given = match field {
                    "threads" => threads.cloned(),
                    "steps_per_pass" => steps_per_pass.cloned(),
                    _ => config.getattr(field).ok(),
                };
                match given {
                    Some(obj) => ConfigError::new_err((field, obj.unbind(), allowed.clone())),
                    None => e.into(),
                }
            }
            other => other.into(),
        })?;
        Ok(PyEngine {
            rows: params.rows,
            cols: params.cols,
            threads: engine.threads(),
            engine: Mutex::new(engine),
        })
    }

    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// Steps per pass over memory (the temporal-blocking depth; 1 on the extended path).
    #[getter]
    fn steps_per_pass(&self) -> PyResult<usize> {
        Ok(self.engine()?.steps_per_pass())
    }

    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let engine = self.engine()?;
        self.to_array(py, engine.positions())
    }

    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let engine = self.engine()?;
        self.to_array(py, &engine.velocities()?)
    }

    /// Turns on the terms beyond the specification (rust/extras.rs); validated there.
    /// `config`: any object with their fields as attributes (a `softbody.Config`).
    fn set_extras(&self, config: &Bound<'_, PyAny>) -> PyResult<()> {
        let extras = extras_of(config)?;
        Ok(self.engine()?.set_extras(extras)?)
    }

    /// Broken-spring bits per point, uint8 (rows, cols), or None when nothing can tear.
    fn broken_springs<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<u8>>>> {
        let engine = self.engine()?;
        let bits = engine.broken_springs();
        if engine.extras().tear_strain.is_none() {
            return Ok(None);
        }
        let mut out = try_with_capacity(bits.len())?;
        out.extend_from_slice(bits);
        Ok(Some(
            PyArray1::from_vec(py, out).reshape([self.rows, self.cols])?,
        ))
    }

    fn set_broken_springs(&self, bits: &Bound<'_, PyAny>) -> PyResult<()> {
        let a = array::<u8, Ix2>("broken_springs", bits, "uint8 (rows, cols)")?;
        check_shape("broken_springs", a.shape(), &[self.rows, self.cols])?;
        let flat = a
            .as_slice()
            .map_err(|_| StateError::new_err("broken_springs must be C-contiguous"))?;
        Ok(self.engine()?.set_broken_springs(flat)?)
    }

    /// Positions one step ago, or None right after a state was set with velocities.
    fn previous_positions<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<Bound<'py, PyArray3<f32>>>> {
        let engine = self.engine()?;
        engine
            .previous_positions()
            .map(|prev| self.to_array(py, prev))
            .transpose()
    }

    /// Replaces the state with positions now and one step ago (bit-exact continuation).
    fn set_positions_pair(
        &self,
        previous: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let prev = self.grid_array("previous_positions", previous)?;
        let cur = self.grid_array("positions", positions)?;
        Ok(self
            .engine()?
            .set_positions_pair(points(&prev)?, points(&cur)?)?)
    }

    /// Rows [r0, r1) as (previous positions, positions), float32 (r1 - r0, cols, 2)
    /// copies: a distributed run's halo rows, without copying the grid.
    #[allow(clippy::type_complexity)]
    fn rows_pair<'py>(
        &self,
        py: Python<'py>,
        r0: usize,
        r1: usize,
    ) -> PyResult<(Bound<'py, PyArray3<f32>>, Bound<'py, PyArray3<f32>>)> {
        let engine = self.engine()?;
        let (prev, cur) = engine.rows_pair(r0, r1)?;
        let rows = r1 - r0;
        Ok((
            rows_array(py, prev, rows, self.cols)?,
            rows_array(py, cur, rows, self.cols)?,
        ))
    }

    /// Overwrites rows [r0, r0 + n) with float32 (n, cols, 2) previous positions and
    /// positions (the halo a distributed run receives).
    fn set_rows_pair(
        &self,
        r0: usize,
        previous: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        const KIND: &str = "float32 (rows, cols, 2)";
        let prev = array::<f32, Ix3>("previous_positions", previous, KIND)?;
        let cur = array::<f32, Ix3>("positions", positions, KIND)?;
        let n = prev.shape()[0];
        check_shape("previous_positions", prev.shape(), &[n, self.cols, 2])?;
        check_shape("positions", cur.shape(), &[n, self.cols, 2])?;
        Ok(self
            .engine()?
            .set_rows_pair(r0, points(&prev)?, points(&cur)?)?)
    }

    fn set_state(
        &self,
        positions: &Bound<'_, PyAny>,
        velocities: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let pos = self.grid_array("positions", positions)?;
        let vel = self.grid_array("velocities", velocities)?;
        Ok(self.engine()?.set_state(points(&pos)?, points(&vel)?)?)
    }

    fn set_pinned(&self, pinned: &Bound<'_, PyAny>) -> PyResult<()> {
        let a = array::<bool, Ix2>("pinned", pinned, "bool (rows, cols)")?;
        check_shape("pinned", a.shape(), &[self.rows, self.cols])?;
        let mut mask = try_with_capacity(self.rows * self.cols)?;
        mask.extend(a.as_array().iter().copied());
        Ok(self.engine()?.set_pinned(&mask)?)
    }

    fn set_forces(&self, indices: &Bound<'_, PyAny>, forces: &Bound<'_, PyAny>) -> PyResult<()> {
        let (idx, f) = force_list(indices, forces)?;
        Ok(self.engine()?.set_forces(&idx, &f)?)
    }

    /// Runs up to n steps with the GIL released; returns how many completed.
    fn step(
        &self,
        py: Python<'_>,
        n: &Bound<'_, PyAny>,
        first_step: &Bound<'_, PyAny>,
        gravity_enabled: &Bound<'_, PyAny>,
        external_magnitude: &Bound<'_, PyAny>,
    ) -> PyResult<u64> {
        const STEP: &str = "an integer in [0, 2^64)";
        let n: u64 = scalar("n", n, STEP)?;
        let controls = StepControls {
            first_step: scalar("first_step", first_step, STEP)?,
            gravity_enabled: scalar("gravity_enabled", gravity_enabled, "True or False")?,
            external_magnitude: scalar(
                "external_magnitude",
                external_magnitude,
                "a finite number >= 0",
            )?,
        };
        if !(controls.external_magnitude >= 0.0 && controls.external_magnitude.is_finite()) {
            return Err(ConfigError::new_err((
                "external_magnitude",
                external_magnitude.clone().unbind(),
                "a finite number >= 0",
            )));
        }
        let mut guard = self.engine()?;
        let engine: &mut Engine = &mut guard;
        Ok(py.detach(|| engine.step(n, controls)))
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

/// A field of a configuration object by its name, checked for its type, or a
/// `ConfigError` naming it.
fn field<'py, T: FromPyObjectOwned<'py>>(
    config: &Bound<'py, PyAny>,
    name: &'static str,
    allowed: &'static str,
) -> PyResult<T> {
    let value = config
        .getattr(name)
        .map_err(|_| ConfigError::new_err((name, config.py().None(), allowed)))?;
    scalar(name, &value, allowed)
}

/// The specification's parameters, read by name from a configuration object.
pub(crate) fn params_of(config: &Bound<'_, PyAny>) -> PyResult<Params> {
    const SIDE: &str = "a positive integer";
    const REAL: &str = "a finite float32 number";
    Ok(Params {
        rows: field(config, "rows", SIDE)?,
        cols: field(config, "cols", SIDE)?,
        spring_coeff: field(config, "spring_coeff", REAL)?,
        rest_length: field(config, "rest_length", REAL)?,
        damping_coeff: field(config, "damping_coeff", REAL)?,
        mass: field(config, "mass", REAL)?,
        gravity: field(config, "gravity", REAL)?,
        dt: field(config, "dt", REAL)?,
        seed: field(config, "seed", "an integer in [0, 2^64)")?,
    })
}

/// The terms beyond the specification, read by name from a configuration object
/// (validated by `Extras::validate`).
fn extras_of(config: &Bound<'_, PyAny>) -> PyResult<Extras> {
    const REAL: &str = "a finite number";
    let circles: Vec<(f64, f64, f64)> =
        field(config, "circles", "a sequence of (x, y, radius) triples")?;
    Ok(Extras {
        shear_coeff: field(config, "shear_coeff", REAL)?,
        bend_coeff: field(config, "bend_coeff", REAL)?,
        tear_strain: field(config, "tear_strain", "None or a finite number")?,
        wind: field(config, "wind_velocity", "a pair of finite numbers")?,
        wind_drag: field(config, "wind_drag", REAL)?,
        floor: field(config, "floor", "None or a finite number")?,
        circles: circles
            .into_iter()
            .map(|(x, y, radius)| Circle { x, y, radius })
            .collect(),
        friction: field(config, "friction", REAL)?,
    })
}

/// The float32 constants of a step (docs/step-contract.md), derived once from the
/// float64 parameters: the one place the Rust engine, the CUDA engine and the NumPy
/// baseline take them from. Returns [(name, float32 value as a Python float)].
#[pyfunction]
fn step_constants(
    config: &Bound<'_, PyAny>,
    gravity_enabled: bool,
    external_magnitude: f64,
) -> PyResult<Vec<(&'static str, f32)>> {
    let p = params_of(config)?;
    p.validate()?;
    if !(external_magnitude >= 0.0 && external_magnitude.is_finite()) {
        return Err(ConfigError::new_err((
            "external_magnitude",
            external_magnitude,
            "a finite number >= 0",
        )));
    }
    Ok(StepConsts::new(&p, gravity_enabled, external_magnitude)
        .named()
        .to_vec())
}

/// The float32 constants of the extended step (docs/step-contract.md, "Extended
/// step"; `ExtraConsts` in rust/consts.rs), derived once from the float64 parameters:
/// the CUDA engine takes them from here. Returns ([(name, float32 value)], [(x, y,
/// radius, radius^2) per circle]); the parameters and extras are validated first.
#[pyfunction]
fn extra_constants(config: &Bound<'_, PyAny>, gravity_enabled: bool) -> PyResult<ExtraConstants> {
    let p = params_of(config)?;
    p.validate()?;
    let extras = extras_of(config)?;
    extras.validate()?;
    let x = ExtraConsts::new(&p, &extras, gravity_enabled);
    Ok((x.named().to_vec(), x.circles.clone()))
}

/// What `extra_constants` returns: the named scalars and the circles.
type ExtraConstants = (Vec<(&'static str, f32)>, Vec<[f32; 4]>);

/// The engine contract (rust/contract.rs) for the Python side: {"constants": {name:
/// value}, "structs": {name: {"size", "fields": [(name, numpy format, shape, offset)]}},
/// "ranges": {field: (low, high)}}.
#[pyfunction]
fn contract(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    let constants = PyDict::new(py);
    for (name, value, _) in terms::constants() {
        match value {
            terms::Value::Int(i) => constants.set_item(name, i)?,
            terms::Value::F32(f) => constants.set_item(name, f)?,
            terms::Value::F64(f) => constants.set_item(name, f)?,
        }
    }
    out.set_item("constants", constants)?;
    let structs = PyDict::new(py);
    for (name, size, _, fields) in terms::structs() {
        let s = PyDict::new(py);
        s.set_item("size", size)?;
        let f: Vec<_> = fields
            .iter()
            .map(|f| (f.name, f.numpy, f.shape.clone(), f.offset))
            .collect();
        s.set_item("fields", f)?;
        structs.set_item(name, s)?;
    }
    out.set_item("structs", structs)?;
    let ranges = PyDict::new(py);
    for r in terms::RANGES {
        ranges.set_item(r.field, (r.low, r.high))?;
    }
    out.set_item("ranges", ranges)?;
    Ok(out)
}

/// The hash of the engine sources of the checkout at `root`, as build.rs computed
/// `source_hash` for the sources this module was built from.
#[pyfunction]
fn hash_checkout(root: std::path::PathBuf) -> String {
    crate::source_hash::source_hash(&root)
}

/// uint8 (rows, cols): the bits of the springs each point owns with these spring
/// families on (the torn-spring bits a grid can have).
#[pyfunction]
fn possible_broken_bits(
    py: Python<'_>,
    rows: usize,
    cols: usize,
    shear: bool,
    bend: bool,
) -> PyResult<Bound<'_, PyArray2<u8>>> {
    let probe = Params {
        rows,
        cols,
        ..Params::default()
    };
    probe.validate()?;
    let bits: Vec<u8> = (0..rows * cols)
        .map(|i| crate::extended::possible(rows, cols, i, shear, bend))
        .collect();
    PyArray1::from_vec(py, bits).reshape([rows, cols])
}

/// cuda/contract.h as the Rust engine writes it (the kernels' structs and constants).
#[pyfunction]
fn cuda_contract_header() -> String {
    terms::cuda_header()
}

/// The bytes of the kernels' `Phys` struct for a configuration (validated first).
#[pyfunction]
fn phys_struct<'py>(py: Python<'py>, config: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyBytes>> {
    let p = params_of(config)?;
    p.validate()?;
    Ok(PyBytes::new(py, &terms::Phys::new(&p).bytes()))
}

/// The bytes of the extended step's `Extended` struct for a configuration, gravity
/// switch and random-force scale (validated first).
#[pyfunction]
fn extended_struct<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    gravity_enabled: bool,
    external_magnitude: f64,
) -> PyResult<Bound<'py, PyBytes>> {
    let p = params_of(config)?;
    p.validate()?;
    crate::params::check("external_magnitude", external_magnitude)?;
    let extras = extras_of(config)?;
    extras.validate()?;
    let x = terms::Extended::new(&p, &extras, gravity_enabled, external_magnitude);
    Ok(PyBytes::new(py, &x.bytes()))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEngine>()?;
    m.add_class::<crate::python_ensemble::PyEnsemble>()?;
    m.add_class::<crate::fair_lock::FairLock>()?;
    m.add_function(wrap_pyfunction!(cuda_source, m)?)?;
    m.add_function(wrap_pyfunction!(simd_level, m)?)?;
    m.add_function(wrap_pyfunction!(step_constants, m)?)?;
    m.add_function(wrap_pyfunction!(extra_constants, m)?)?;
    m.add_function(wrap_pyfunction!(contract, m)?)?;
    m.add_function(wrap_pyfunction!(cuda_contract_header, m)?)?;
    m.add_function(wrap_pyfunction!(hash_checkout, m)?)?;
    m.add_function(wrap_pyfunction!(possible_broken_bits, m)?)?;
    m.add_function(wrap_pyfunction!(phys_struct, m)?)?;
    m.add_function(wrap_pyfunction!(extended_struct, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // What the module was built from, so a device script can refuse an engine that
    // does not match its checkout (scripts/source_hash.py).
    m.add("build_commit", env!("SOFTBODY_BUILD_COMMIT"))?;
    m.add("source_hash", env!("SOFTBODY_SOURCE_HASH"))?;
    Ok(())
}
