//! The cloth terms beyond the specification: shear and bend springs, tearing, wind with
//! drag, and obstacles (a floor and circles) with friction. All off by default; the
//! specification's model then runs its own fast path, bit for bit as before.

use crate::error::CoreError;

/// A circle the cloth cannot enter: centre (x, y) and radius, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    pub x: f64,
    pub y: f64,
    pub radius: f64,
}

/// The extra terms, in SI units (float64, as given).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Extras {
    /// Stiffness of the springs along both diagonals of every quad, N/m (rest length
    /// rest_length·√2).
    pub shear_coeff: f64,
    /// Stiffness of the springs to the second neighbour along rows and columns, N/m
    /// (rest length 2·rest_length).
    pub bend_coeff: f64,
    /// A spring whose strain (|d| - rest) / rest exceeds this breaks for good.
    pub tear_strain: Option<f64>,
    /// Air velocity, m/s.
    pub wind: (f64, f64),
    /// Drag on each point's velocity relative to the air, N s/m.
    pub wind_drag: f64,
    /// Height of a floor, m (points stay at or above it).
    pub floor: Option<f64>,
    pub circles: Vec<Circle>,
    /// Share of a contact step's motion lost to friction, in [0, 1].
    pub friction: f64,
}

use crate::contract::range_of;
pub use crate::contract::MAX_CIRCLES;
use crate::params::{check, check_in};

impl Extras {
    /// True when any term is on (the engine then takes the extended path).
    pub fn any(&self) -> bool {
        self.shear_coeff != 0.0
            || self.bend_coeff != 0.0
            || self.tear_strain.is_some()
            || self.wind_drag != 0.0
            || self.floor.is_some()
            || !self.circles.is_empty()
    }

    pub fn has_obstacles(&self) -> bool {
        self.floor.is_some() || !self.circles.is_empty()
    }

    /// Checks every field against the contract's ranges (contract::RANGES); the error
    /// names the first bad one.
    pub fn validate(&self) -> Result<(), CoreError> {
        for (field, v) in [
            ("shear_coeff", self.shear_coeff),
            ("bend_coeff", self.bend_coeff),
            ("wind_drag", self.wind_drag),
            ("wind_velocity", self.wind.0),
            ("wind_velocity", self.wind.1),
            ("friction", self.friction),
        ] {
            check(field, v)?;
        }
        if let Some(t) = self.tear_strain {
            check("tear_strain", t)?;
        }
        if let Some(f) = self.floor {
            check("floor", f)?;
        }
        if self.circles.len() > MAX_CIRCLES {
            return Err(CoreError::InvalidParam {
                field: "circles",
                value: self.circles.len().to_string(),
                allowed: format!("at most {MAX_CIRCLES} circles"),
            });
        }
        for c in &self.circles {
            check_in("circles", range_of("circle_centre"), c.x)?;
            check_in("circles", range_of("circle_centre"), c.y)?;
            check_in("circles", range_of("circle_radius"), c.radius)?;
        }
        Ok(())
    }
}
