//! What does not change during a run: the grid and the physical constants.

use crate::error::CoreError;

/// Physical parameters, in SI units, as the user gave them (float64). Field names follow
/// the specification. The float32 constants a step uses are derived from these once, in
/// `consts::StepConsts`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Grid rows (points along -y).
    pub rows: usize,
    /// Grid columns (points along +x).
    pub cols: usize,
    /// Spring stiffness, N/m.
    pub spring_coeff: f64,
    /// Spring rest length (springRelaxDistance), m.
    pub rest_length: f64,
    /// Damper coefficient, N s/m.
    pub damping_coeff: f64,
    /// Mass of each point, kg.
    pub mass: f64,
    /// Gravitational acceleration toward -y, m/s^2.
    pub gravity: f64,
    /// Fixed time step, s.
    pub dt: f64,
    /// Seed of the counter-based random external force.
    pub seed: u64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            rows: 32,
            cols: 32,
            spring_coeff: 10.0,
            rest_length: 1.0,
            damping_coeff: 0.03,
            mass: 0.01,
            gravity: 9.81,
            dt: 0.01,
            seed: 0,
        }
    }
}

use crate::contract::{range_of, Range};
pub use crate::contract::{MAX_POINTS, MAX_SIDE};

impl Params {
    pub fn points(&self) -> usize {
        self.rows * self.cols
    }

    /// Checks every field against the contract's ranges (contract::RANGES, the ones the
    /// Python Config applies); the error names the first bad one.
    pub fn validate(&self) -> Result<(), CoreError> {
        let side = 1..=MAX_SIDE;
        if !(side.contains(&self.rows) && side.contains(&self.cols))
            || self.rows * self.cols > MAX_POINTS
        {
            return Err(CoreError::InvalidParam {
                field: "rows*cols",
                value: format!("{}x{}", self.rows, self.cols),
                allowed: format!("1 to {MAX_SIDE} rows and columns, at most {MAX_POINTS} points"),
            });
        }
        let reals = [
            ("spring_coeff", self.spring_coeff),
            ("rest_length", self.rest_length),
            ("damping_coeff", self.damping_coeff),
            ("mass", self.mass),
            ("gravity", self.gravity),
            ("dt", self.dt),
        ];
        reals.into_iter().try_for_each(|(field, v)| check(field, v))
    }
}

/// `v` within the contract's range for `field`, or the error naming both.
pub fn check(field: &'static str, v: f64) -> Result<(), CoreError> {
    check_in(field, range_of(field), v)
}

/// `v` within `range`, or the error naming `field`.
pub fn check_in(field: &'static str, range: Range, v: f64) -> Result<(), CoreError> {
    if range.contains(v) {
        return Ok(());
    }
    Err(CoreError::InvalidParam {
        field,
        value: v.to_string(),
        allowed: range.allowed(),
    })
}
