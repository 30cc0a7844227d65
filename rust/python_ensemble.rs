//! `softbody._core.Ensemble`: the bindings of `ensemble::Ensemble` (conversions only).
//!
//! Arguments are validated by `softbody.Ensemble` first and checked again here; an
//! error names the member (`configs[b].field`, `member b: ...`).

use std::sync::{Mutex, MutexGuard};

use glam::Vec2;
use numpy::{Ix2, Ix3};
use numpy::{PyArray1, PyArray3, PyArray4, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::alloc::try_with_capacity;
use crate::contract::MAX_STEPS_PER_PASS;
use crate::ensemble::{Ensemble, Member};
use crate::error::CoreError;
use crate::params::Params;
use crate::py_errors::{ConfigError, StateError};
use crate::python::{array, check_shape, force_list, locked, params_of, points, scalar};

/// Point-steps one uninterruptible chunk of `step` may take per thread (about a tenth
/// of a second of one core): Ctrl-C is answered between chunks.
const CHUNK_POINT_STEPS_PER_THREAD: u64 = 1 << 26;

/// B grids of one shape stepped together (driven by `softbody.Ensemble`).
#[pyclass(name = "Ensemble", module = "softbody._core", frozen)]
pub struct PyEnsemble {
    ensemble: Mutex<Ensemble>,
    members: usize,
    rows: usize,
    cols: usize,
    threads: usize,
}

/// An engine error about member `b`, saying so.
fn about(b: usize, e: CoreError) -> PyErr {
    match e {
        CoreError::InvalidParam {
            field,
            value,
            allowed,
        } => ConfigError::new_err((format!("configs[{b}].{field}"), value, allowed)),
        CoreError::OutOfMemory { .. } => e.into(),
        other => StateError::new_err(format!("member {b}: {other}")),
    }
}

impl PyEnsemble {
    fn ensemble(&self) -> PyResult<MutexGuard<'_, Ensemble>> {
        locked(&self.ensemble, "ensemble", "Ensemble", "Ensemble")
    }

    /// The member index `b`, checked.
    fn index(&self, b: &Bound<'_, PyAny>) -> PyResult<usize> {
        let allowed = format!("an integer in [0, {})", self.members);
        match b.extract::<usize>() {
            Ok(i) if i < self.members => Ok(i),
            _ => Err(ConfigError::new_err((
                "member",
                b.clone().unbind(),
                allowed,
            ))),
        }
    }

    /// Runs `f` on member `b`, its errors naming it.
    fn with_member<T>(
        &self,
        b: &Bound<'_, PyAny>,
        f: impl FnOnce(&mut Member) -> Result<T, CoreError>,
    ) -> PyResult<T> {
        let i = self.index(b)?;
        let mut ens = self.ensemble()?;
        f(&mut ens.members_mut()[i]).map_err(|e| about(i, e))
    }

    fn grid<'py>(
        &self,
        what: &'static str,
        obj: &Bound<'py, PyAny>,
    ) -> PyResult<numpy::PyReadonlyArray<'py, f32, Ix3>> {
        let a = array::<f32, Ix3>(what, obj, "float32 (rows, cols, 2)")?;
        check_shape(what, a.shape(), &[self.rows, self.cols, 2])?;
        Ok(a)
    }

    fn stack<'py>(
        &self,
        py: Python<'py>,
        grids: impl Iterator<Item = Result<Vec<Vec2>, CoreError>>,
    ) -> PyResult<Bound<'py, PyArray4<f32>>> {
        let mut flat = try_with_capacity(self.members * self.rows * self.cols * 2)?;
        for g in grids {
            flat.extend(g?.iter().flat_map(|p| [p.x, p.y]));
        }
        PyArray1::from_vec(py, flat).reshape([self.members, self.rows, self.cols, 2])
    }
}

#[pymethods]
impl PyEnsemble {
    /// `configs`: one object per member with the specification's fields as attributes
    /// (`softbody.Config`), all of one grid shape. Members start with every point at
    /// the origin, gravity on, no random force.
    #[new]
    #[pyo3(signature = (configs, threads=None))]
    fn new(configs: Vec<Bound<'_, PyAny>>, threads: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let params = configs
            .iter()
            .enumerate()
            .map(|(b, c)| {
                let p = params_of(c)?;
                p.validate().map_err(|e| about(b, e))?;
                Ok(p)
            })
            .collect::<PyResult<Vec<Params>>>()?;
        let count = threads
            .map(|t| scalar("threads", t, "None or an integer >= 1"))
            .transpose()?;
        let ensemble = Ensemble::new(&params, count)?;
        let first = params[0];
        Ok(PyEnsemble {
            members: params.len(),
            rows: first.rows,
            cols: first.cols,
            threads: ensemble.threads(),
            ensemble: Mutex::new(ensemble),
        })
    }

    fn __len__(&self) -> usize {
        self.members
    }

    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// "lanes" or "engines": how `step` runs the members (rust/ensemble.rs).
    #[getter]
    fn stepping(&self) -> PyResult<&'static str> {
        Ok(self.ensemble()?.stepping())
    }

    /// float32 (B, rows, cols, 2): every member's positions.
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray4<f32>>> {
        let ens = self.ensemble()?;
        self.stack(
            py,
            ens.members()
                .iter()
                .map(|m| Ok(m.engine.positions().to_vec())),
        )
    }

    /// float32 (B, rows, cols, 2): every member's velocities.
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray4<f32>>> {
        let ens = self.ensemble()?;
        self.stack(py, ens.members().iter().map(|m| m.engine.velocities()))
    }

    /// Member b's positions one step ago, or None right after its state was set.
    fn previous_positions<'py>(
        &self,
        py: Python<'py>,
        member: &Bound<'py, PyAny>,
    ) -> PyResult<Option<Bound<'py, PyArray3<f32>>>> {
        let prev = self.with_member(member, |m| {
            Ok(m.engine.previous_positions().map(<[Vec2]>::to_vec))
        })?;
        prev.map(|p| {
            let flat: Vec<f32> = p.iter().flat_map(|q| [q.x, q.y]).collect();
            PyArray1::from_vec(py, flat).reshape([self.rows, self.cols, 2])
        })
        .transpose()
    }

    fn set_state(
        &self,
        member: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
        velocities: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let (pos, vel) = (
            self.grid("positions", positions)?,
            self.grid("velocities", velocities)?,
        );
        let (p, v) = (points(&pos)?, points(&vel)?);
        self.with_member(member, |m| m.engine.set_state(p, v))
    }

    fn set_positions_pair(
        &self,
        member: &Bound<'_, PyAny>,
        previous: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let (prev, pos) = (
            self.grid("previous_positions", previous)?,
            self.grid("positions", positions)?,
        );
        let (q, p) = (points(&prev)?, points(&pos)?);
        self.with_member(member, |m| m.engine.set_positions_pair(q, p))
    }

    fn set_pinned(&self, member: &Bound<'_, PyAny>, pinned: &Bound<'_, PyAny>) -> PyResult<()> {
        let a = array::<bool, Ix2>("pinned", pinned, "bool (rows, cols)")?;
        check_shape("pinned", a.shape(), &[self.rows, self.cols])?;
        let mask: Vec<bool> = a.as_array().iter().copied().collect();
        self.with_member(member, |m| m.engine.set_pinned(&mask))
    }

    /// Replaces member b's user forces: `forces[k]` (N) on point `indices[k]`.
    fn set_forces(
        &self,
        member: &Bound<'_, PyAny>,
        indices: &Bound<'_, PyAny>,
        forces: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let (idx, f) = force_list(indices, forces)?;
        self.with_member(member, |m| m.engine.set_forces(&idx, &f))
    }

    /// Sets what member b's next steps run with: its step count (the next step's
    /// global number), gravity switch, random-force scale and the step it diverged at
    /// (None: it runs).
    #[pyo3(signature = (member, step_count, gravity_enabled, external_magnitude, diverged))]
    fn set_controls(
        &self,
        member: &Bound<'_, PyAny>,
        step_count: &Bound<'_, PyAny>,
        gravity_enabled: &Bound<'_, PyAny>,
        external_magnitude: &Bound<'_, PyAny>,
        diverged: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        const STEP: &str = "an integer in [0, 2^64)";
        let count: u64 = scalar("step_count", step_count, STEP)?;
        let gravity: bool = scalar("gravity_enabled", gravity_enabled, "True or False")?;
        const EXT: &str = "a finite number >= 0";
        let ext: f64 = scalar("external_magnitude", external_magnitude, EXT)?;
        if !(ext >= 0.0 && ext.is_finite()) {
            return Err(ConfigError::new_err((
                "external_magnitude",
                external_magnitude.clone().unbind(),
                EXT,
            )));
        }
        let diverged: Option<u64> = diverged.map(|d| scalar("diverged", d, STEP)).transpose()?;
        self.with_member(member, |m| {
            m.step_count = count;
            m.gravity_enabled = gravity;
            m.external_magnitude = ext;
            m.diverged = diverged;
            Ok(())
        })
    }

    /// uint64 (B,): steps each member has completed.
    fn step_counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u64>>> {
        let ens = self.ensemble()?;
        let counts: Vec<u64> = ens.members().iter().map(|m| m.step_count).collect();
        Ok(PyArray1::from_vec(py, counts))
    }

    /// [(member, step)]: every member that diverged, and at which step (counted from 0).
    fn diverged(&self) -> PyResult<Vec<(usize, u64)>> {
        let ens = self.ensemble()?;
        Ok(ens
            .members()
            .iter()
            .enumerate()
            .filter_map(|(b, m)| m.diverged.map(|s| (b, s)))
            .collect())
    }

    /// Up to n steps of every member that has not diverged, with the GIL released, in
    /// chunks with Ctrl-C answered between them; returns [(member, step)] for the
    /// members this call froze.
    fn step(&self, py: Python<'_>, n: &Bound<'_, PyAny>) -> PyResult<Vec<(usize, u64)>> {
        let n: u64 = scalar("n", n, "an integer in [0, 2^64)")?;
        let points = (self.members * self.rows * self.cols) as u64;
        let depth = MAX_STEPS_PER_PASS as u64;
        let fit = CHUNK_POINT_STEPS_PER_THREAD * self.threads as u64 / points.max(1);
        let chunk = (fit / depth).max(1) * depth; // whole passes at the deepest blocking
        let mut guard = self.ensemble()?;
        let ens: &mut Ensemble = &mut guard;
        let mut froze = Vec::new();
        let mut left = n;
        while left > 0 {
            let m = left.min(chunk);
            froze.extend(py.detach(|| ens.step(m)));
            left -= m;
            if left > 0 {
                py.check_signals()?;
            }
        }
        let members = ens.members();
        Ok(froze
            .into_iter()
            .filter_map(|b| members[b].diverged.map(|s| (b, s)))
            .collect())
    }
}
