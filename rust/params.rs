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

/// Largest grid, so that every index fits in an i32 on the GPU.
pub const MAX_POINTS: usize = 1 << 30;

impl Params {
    pub fn points(&self) -> usize {
        self.rows * self.cols
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), CoreError> {
        let bad = |field, value: String, allowed| {
            Err(CoreError::InvalidParam {
                field,
                value,
                allowed,
            })
        };
        if self.rows == 0 || self.cols == 0 || self.rows.saturating_mul(self.cols) > MAX_POINTS {
            return bad(
                "rows*cols",
                format!("{}x{}", self.rows, self.cols),
                "at least 1x1 and at most 2^30 points",
            );
        }
        let reals = [
            ("spring_coeff", self.spring_coeff, false),
            ("rest_length", self.rest_length, false),
            ("damping_coeff", self.damping_coeff, false),
            ("mass", self.mass, true),
            ("gravity", self.gravity, false),
            ("dt", self.dt, true),
        ];
        for (field, value, positive) in reals {
            // Every derived float32 constant must be finite too (consts.rs).
            let ok = value.is_finite()
                && (value as f32).is_finite()
                && if positive { value > 0.0 } else { value >= 0.0 };
            if !ok {
                let allowed = if positive {
                    "a finite float32 > 0"
                } else {
                    "a finite float32 >= 0"
                };
                return bad(field, value.to_string(), allowed);
            }
        }
        Ok(())
    }
}
