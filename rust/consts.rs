//! The float32 constants of a step, derived once from the float64 parameters.
//!
//! This is the one place they are computed: the Rust engine uses them directly, the CUDA
//! host code and the NumPy baseline get them through `softbody._core.step_constants`.
//! docs/step-contract.md gives their meaning; each is computed in float64 from the
//! parameters and rounded once to float32.

use crate::extras::Extras;
use crate::params::Params;

/// What one step multiplies by. Forces (N) enter a step as displacement increments (m):
/// `a dt^2 / 2 = f * dt^2 / (2 m)`, so every force coefficient is pre-multiplied by
/// `gain = dt^2 / (2 m)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepConsts {
    pub rows: usize,
    pub cols: usize,
    /// dt, s: turns an explicit velocity into a displacement (`d = v * dt`).
    pub dt: f32,
    /// dt^2 / (2 m), m/N: a user force's displacement per step.
    pub gain: f32,
    /// spring_coeff * dt^2 / (2 m), 1: a spring's displacement per metre of stretch.
    pub spring_gain: f32,
    /// Spring rest length, m.
    pub rest_length: f32,
    /// -spring_coeff * rest_length * dt^2 / (2 m), m.
    pub neg_spring_gain_rest: f32,
    /// -damping_coeff * dt / (2 m), 1: the damper's share of the last displacement.
    pub neg_damp_gain: f32,
    /// -gravity * dt^2 / 2 when gravity is on, else 0, m.
    pub gravity_step: f32,
    /// external_magnitude * dt^2 / (2 m), m: scale of the random displacement.
    pub external_gain: f32,
    /// The least |p_t - p_{t-1}| (m) whose velocity (p_t - p_{t-1}) / dt overflows
    /// float32: a step that moves a coordinate this far diverges, like a non-finite one.
    pub velocity_limit: f32,
    pub seed: u64,
}

impl StepConsts {
    pub fn new(p: &Params, gravity_enabled: bool, external_magnitude: f64) -> Self {
        let gain = p.dt * p.dt / (2.0 * p.mass);
        StepConsts {
            rows: p.rows,
            cols: p.cols,
            dt: p.dt as f32,
            gain: gain as f32,
            spring_gain: (p.spring_coeff * gain) as f32,
            rest_length: p.rest_length as f32,
            neg_spring_gain_rest: (-p.spring_coeff * p.rest_length * gain) as f32,
            neg_damp_gain: (-p.damping_coeff * p.dt / (2.0 * p.mass)) as f32,
            gravity_step: if gravity_enabled {
                (-p.gravity * p.dt * p.dt / 2.0) as f32
            } else {
                0.0
            },
            external_gain: (external_magnitude * gain) as f32,
            velocity_limit: velocity_limit(p.dt as f32),
            seed: p.seed,
        }
    }

    /// The named float32 values, in a fixed order (for the Python side).
    pub fn named(&self) -> [(&'static str, f32); 9] {
        [
            ("dt", self.dt),
            ("gain", self.gain),
            ("spring_gain", self.spring_gain),
            ("rest_length", self.rest_length),
            ("neg_spring_gain_rest", self.neg_spring_gain_rest),
            ("neg_damp_gain", self.neg_damp_gain),
            ("gravity_step", self.gravity_step),
            ("external_gain", self.external_gain),
            ("velocity_limit", self.velocity_limit),
        ]
    }
}

/// The smallest float32 d with d / dt = infinity in float32 (correctly rounded): d / dt
/// rounds to infinity exactly when d / dt >= 2^128 - 2^103 (halfway between the largest
/// float32 and 2^128), so the limit is that bound times dt (exact in float64), rounded
/// up to a float32; infinity when no finite d gets there (dt >= 1).
pub fn velocity_limit(dt: f32) -> f32 {
    let overflow = (2f64.powi(25) - 1.0) * 2f64.powi(103);
    let bound = overflow * f64::from(dt);
    if bound > f64::from(f32::MAX) {
        return f32::INFINITY;
    }
    let t = bound as f32;
    if f64::from(t) < bound {
        t.next_up()
    } else {
        t
    }
}

/// The float32 constants of the extra terms (extras.rs), derived once like
/// `StepConsts`; read by the extended step only.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraConsts {
    /// shear_coeff * gain, and -shear_coeff * rest_length * sqrt(2) * gain.
    pub shear_gain: f32,
    pub neg_shear_gain_rest: f32,
    /// bend_coeff * gain, and -bend_coeff * 2 rest_length * gain.
    pub bend_gain: f32,
    pub neg_bend_gain_rest: f32,
    /// Squared length above which a structural, shear or bend spring breaks:
    /// (rest * (1 + tear_strain))^2, or infinity when nothing tears.
    pub tear_d2: [f32; 3],
    /// -(damping_coeff + wind_drag) * dt / (2 m): damper and drag on the displacement.
    pub neg_drag_gain: f32,
    /// wind_drag * wind * dt^2 / (2 m) in x; in y plus gravity_step (one rounding).
    pub wind_x: f32,
    pub drift_y: f32,
    /// The floor's height (negative infinity: none).
    pub floor: f32,
    /// Circles as (x, y, radius, radius^2).
    pub circles: Vec<[f32; 4]>,
    /// 1 - friction: the share of a contact step's motion kept.
    pub keep: f32,
}

impl ExtraConsts {
    pub fn new(p: &Params, x: &Extras, gravity_enabled: bool) -> Self {
        let gain = p.dt * p.dt / (2.0 * p.mass);
        let rests = [
            p.rest_length,
            p.rest_length * std::f64::consts::SQRT_2,
            2.0 * p.rest_length,
        ];
        let tear_d2 = rests.map(|rest| match x.tear_strain {
            Some(t) => ((rest * (1.0 + t)) * (rest * (1.0 + t))) as f32,
            None => f32::INFINITY,
        });
        let gravity = if gravity_enabled {
            -p.gravity * p.dt * p.dt / 2.0
        } else {
            0.0
        };
        ExtraConsts {
            shear_gain: (x.shear_coeff * gain) as f32,
            neg_shear_gain_rest: (-x.shear_coeff * rests[1] * gain) as f32,
            bend_gain: (x.bend_coeff * gain) as f32,
            neg_bend_gain_rest: (-x.bend_coeff * rests[2] * gain) as f32,
            tear_d2,
            neg_drag_gain: (-(p.damping_coeff + x.wind_drag) * p.dt / (2.0 * p.mass)) as f32,
            wind_x: (x.wind_drag * x.wind.0 * gain) as f32,
            drift_y: (gravity + x.wind_drag * x.wind.1 * gain) as f32,
            floor: x.floor.map_or(f32::NEG_INFINITY, |f| f as f32),
            circles: x
                .circles
                .iter()
                .map(|c| {
                    [
                        c.x as f32,
                        c.y as f32,
                        c.radius as f32,
                        (c.radius * c.radius) as f32,
                    ]
                })
                .collect(),
            keep: (1.0 - x.friction) as f32,
        }
    }

    /// The named float32 scalars, in a fixed order (for the Python side: the CUDA
    /// engine's `Extended` struct); the circles are `circles`.
    pub fn named(&self) -> [(&'static str, f32); 12] {
        let [t_struct, t_shear, t_bend] = self.tear_d2;
        [
            ("shear_gain", self.shear_gain),
            ("neg_shear_gain_rest", self.neg_shear_gain_rest),
            ("bend_gain", self.bend_gain),
            ("neg_bend_gain_rest", self.neg_bend_gain_rest),
            ("tear_d2_structural", t_struct),
            ("tear_d2_shear", t_shear),
            ("tear_d2_bend", t_bend),
            ("neg_drag_gain", self.neg_drag_gain),
            ("wind_x", self.wind_x),
            ("drift_y", self.drift_y),
            ("floor", self.floor),
            ("keep", self.keep),
        ]
    }
}
