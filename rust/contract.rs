//! The engine contract between the CPU engine, the CUDA kernels and the Python side, in
//! one place: the by-value structs the kernels take, the flag bits, the limits and the
//! arithmetic constants of docs/step-contract.md.
//!
//! `cuda_header()` writes them as C++ for `cuda/contract.h` (the kernels include it; a
//! test fails when the committed file differs), and `softbody._core.contract()` gives the
//! Python side the same values, the struct layouts and the validation ranges.

use std::fmt::Write;
use std::marker::PhantomData;
use std::mem::offset_of;

use crate::consts::{ExtraConsts, StepConsts};
use crate::extras::Extras;
use crate::params::Params;

/// Largest grid, so that every index fits in an i32 on the GPU.
pub const MAX_POINTS: usize = 1 << 30;
/// Most points along one side of the grid.
pub const MAX_SIDE: usize = 1 << 16;
/// Most circles an engine takes (each is checked for every point and step).
pub const MAX_CIRCLES: usize = 16;
/// Most steps one pass of the fused CPU engine, or one launch of a fused kernel, runs.
pub const MAX_STEPS_PER_PASS: usize = 32;
/// Largest user force component on one point, N (float32 overflows a little above 3.4e38).
pub const MAX_FORCE: f64 = 1e30;

/// Bits of the one-byte-per-point special mask of the CUDA engine.
pub const SPECIAL_PINNED: u8 = 1;
pub const SPECIAL_FORCED: u8 = 2;

/// Bits of a CUDA ensemble member's flag byte: its random force is on; its first step of
/// the batch reads explicit velocities (the first after set_state).
pub const MEMBER_EXT: u8 = 1;
pub const MEMBER_VEL: u8 = 2;

/// Bits of the extended step's `features` word: which terms beyond the specification run.
pub const TERM_SHEAR: i32 = 1;
pub const TERM_BEND: i32 = 2;
pub const TERM_TEAR: i32 = 4;
pub const TERM_OBSTACLES: i32 = 8;

/// The springs a point owns, one bit each of its byte of broken-spring state: to the
/// right, down, down-right, down-left, two to the right, two down.
pub const TORN_RIGHT: u8 = 1;
pub const TORN_DOWN: u8 = 2;
pub const TORN_DOWN_RIGHT: u8 = 4;
pub const TORN_DOWN_LEFT: u8 = 8;
pub const TORN_RIGHT2: u8 = 16;
pub const TORN_DOWN2: u8 = 32;

/// The bit-pattern first guess of the contract's 1/sqrt.
pub const RSQRT_MAGIC: u32 = 0x5f37_59df;
/// 2^-100 m^2: a spring shorter than this exerts no force (its direction is undefined).
pub const MIN_LENGTH2: f32 = 7.888_609e-31;

/// The counter-based random force (rng.rs): splitmix64 of seed, step and index.
pub const RNG_GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;
pub const RNG_STEP_MUL: u64 = 0xD1B5_4A32_D192_ED03;
pub const RNG_INDEX_MUL: u64 = 0x8CB9_2BA7_2F3D_8DD7;
pub const RNG_MIX1: u64 = 0xBF58_476D_1CE4_E5B9;
pub const RNG_MIX2: u64 = 0x94D0_49BB_1331_11EB;

/// A contract constant as the header and the Python side see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Int(i128),
    F32(f32),
    F64(f64),
}

/// Every constant above: (name, value, C++ type, what it is).
pub fn constants() -> Vec<(&'static str, Value, &'static str)> {
    use Value::*;
    vec![
        ("MAX_POINTS", Int(MAX_POINTS as i128), "long long"),
        ("MAX_SIDE", Int(MAX_SIDE as i128), "int"),
        ("MAX_CIRCLES", Int(MAX_CIRCLES as i128), "int"),
        ("MAX_STEPS_PER_PASS", Int(MAX_STEPS_PER_PASS as i128), "int"),
        ("MAX_FORCE", F64(MAX_FORCE), "double"),
        (
            "SPECIAL_PINNED",
            Int(SPECIAL_PINNED.into()),
            "unsigned char",
        ),
        (
            "SPECIAL_FORCED",
            Int(SPECIAL_FORCED.into()),
            "unsigned char",
        ),
        ("MEMBER_EXT", Int(MEMBER_EXT.into()), "unsigned char"),
        ("MEMBER_VEL", Int(MEMBER_VEL.into()), "unsigned char"),
        ("TERM_SHEAR", Int(TERM_SHEAR.into()), "int"),
        ("TERM_BEND", Int(TERM_BEND.into()), "int"),
        ("TERM_TEAR", Int(TERM_TEAR.into()), "int"),
        ("TERM_OBSTACLES", Int(TERM_OBSTACLES.into()), "int"),
        ("TORN_RIGHT", Int(TORN_RIGHT.into()), "unsigned char"),
        ("TORN_DOWN", Int(TORN_DOWN.into()), "unsigned char"),
        (
            "TORN_DOWN_RIGHT",
            Int(TORN_DOWN_RIGHT.into()),
            "unsigned char",
        ),
        (
            "TORN_DOWN_LEFT",
            Int(TORN_DOWN_LEFT.into()),
            "unsigned char",
        ),
        ("TORN_RIGHT2", Int(TORN_RIGHT2.into()), "unsigned char"),
        ("TORN_DOWN2", Int(TORN_DOWN2.into()), "unsigned char"),
        ("RSQRT_MAGIC", Int(RSQRT_MAGIC.into()), "unsigned int"),
        ("MIN_LENGTH2", F32(MIN_LENGTH2), "float"),
        ("RNG_GOLDEN", Int(RNG_GOLDEN.into()), "unsigned long long"),
        (
            "RNG_STEP_MUL",
            Int(RNG_STEP_MUL.into()),
            "unsigned long long",
        ),
        (
            "RNG_INDEX_MUL",
            Int(RNG_INDEX_MUL.into()),
            "unsigned long long",
        ),
        ("RNG_MIX1", Int(RNG_MIX1.into()), "unsigned long long"),
        ("RNG_MIX2", Int(RNG_MIX2.into()), "unsigned long long"),
    ]
}

// --- the validation ranges ----------------------------------------------------------------

/// The allowed range of a real field of a configuration: finite, in [low, high].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub field: &'static str,
    pub low: f64,
    pub high: f64,
}

/// The smallest positive normal float32: the least a step can divide by.
pub const F32_TINY: f64 = f32::MIN_POSITIVE as f64;

/// The one set of ranges of the real fields (the Python Config checks them with its
/// friendlier type handling; the engines assert them again, from this table).
pub const RANGES: &[Range] = &[
    range("spacing", F32_TINY, 1e6),
    range("spring_coeff", 0.0, 1e9),
    range("rest_length", 0.0, 1e6),
    range("damping_coeff", 0.0, 1e9),
    range("mass", F32_TINY, 1e9),
    range("gravity", 0.0, 1e6),
    range("external_magnitude", 0.0, 1e9),
    range("dt", F32_TINY, 1.0),
    range("shear_coeff", 0.0, 1e9),
    range("bend_coeff", 0.0, 1e9),
    range("wind_drag", 0.0, 1e9),
    range("tear_strain", 1e-6, 1e6),
    range("wind_velocity", -1e6, 1e6),
    range("floor", -1e9, 1e9),
    range("circle_centre", -1e9, 1e9),
    range("circle_radius", F32_TINY, 1e9),
    range("friction", 0.0, 1.0),
];

const fn range(field: &'static str, low: f64, high: f64) -> Range {
    Range { field, low, high }
}

/// The range of `field` (a name of `RANGES`).
pub fn range_of(field: &str) -> Range {
    match RANGES.iter().find(|r| r.field == field) {
        Some(r) => *r,
        None => panic!("no range for {field}"),
    }
}

impl Range {
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && self.low <= v && v <= self.high
    }

    /// "a finite number in [low, high]", as the errors say it.
    pub fn allowed(&self) -> String {
        format!("a finite number in [{}, {}]", g(self.low), g(self.high))
    }
}

/// A number as Python's `{:g}` writes it (1e+06, 1.17549e-38, 0.5).
pub fn g(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let exp = v.abs().log10().floor() as i32;
    if (-5..6).contains(&exp) {
        let s = format!("{:.*}", (5 - exp).max(0) as usize, v);
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        return s;
    }
    let m = v / 10f64.powi(exp);
    let m = format!("{m:.5}");
    let m = m.trim_end_matches('0').trim_end_matches('.');
    let sign = if exp < 0 { '-' } else { '+' };
    format!("{m}e{sign}{:02}", exp.abs())
}

// --- the by-value structs -------------------------------------------------------------------

/// A device address as a kernel argument: 8 bytes, a `const T* __restrict__` in C++.
#[repr(transparent)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DevicePtr<T>(pub u64, PhantomData<T>);

/// How a field type is spelled in C++ and in NumPy.
pub trait CType {
    /// The C++ type and the array extents after the name (`""` for none).
    fn c() -> (String, String);
    /// NumPy's base format and shape.
    fn numpy() -> (&'static str, Vec<usize>);
}

macro_rules! scalar_ctype {
    ($t:ty, $c:literal, $np:literal) => {
        impl CType for $t {
            fn c() -> (String, String) {
                ($c.into(), String::new())
            }
            fn numpy() -> (&'static str, Vec<usize>) {
                ($np, vec![])
            }
        }
    };
}
scalar_ctype!(u64, "unsigned long long", "<u8");
scalar_ctype!(i32, "int", "<i4");
scalar_ctype!(f32, "float", "<f4");
scalar_ctype!(DevicePtr<u8>, "const unsigned char* __restrict__", "<u8");
scalar_ctype!(DevicePtr<i32>, "const int* __restrict__", "<u8");
scalar_ctype!(DevicePtr<[f32; 2]>, "const float2* __restrict__", "<u8");

impl<T: CType, const N: usize> CType for [T; N] {
    fn c() -> (String, String) {
        let (base, dims) = T::c();
        (base, format!("[{N}]{dims}"))
    }
    fn numpy() -> (&'static str, Vec<usize>) {
        let (base, mut shape) = T::numpy();
        shape.insert(0, N);
        (base, shape)
    }
}

/// One field of a contract struct.
#[derive(Debug, Clone)]
pub struct Field {
    pub name: &'static str,
    pub c_type: String,
    pub c_dims: String,
    pub numpy: &'static str,
    pub shape: Vec<usize>,
    pub offset: usize,
    pub doc: &'static str,
}

/// A struct the kernels take by value: its layout, for the header and for NumPy.
pub trait CStruct: Sized + Copy {
    const NAME: &'static str;
    const DOC: &'static str;
    fn fields() -> Vec<Field>;

    /// The struct's bytes, as the kernel receives them (the structs have no padding:
    /// `layout_has_no_padding` checks it).
    fn bytes(&self) -> Vec<u8> {
        // SAFETY: Self is #[repr(C)] plain data without padding (checked by a test), so
        // every byte of it is initialised.
        let p = (self as *const Self).cast::<u8>();
        unsafe { std::slice::from_raw_parts(p, std::mem::size_of::<Self>()) }.to_vec()
    }
}

macro_rules! contract_struct {
    ($doc:literal $name:ident { $( $(#[doc = $fdoc:literal])? $field:ident : $t:ty ),* $(,)? }) => {
        #[doc = $doc]
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $name { $( $(#[doc = $fdoc])? pub $field: $t ),* }

        impl CStruct for $name {
            const NAME: &'static str = stringify!($name);
            const DOC: &'static str = $doc;
            fn fields() -> Vec<Field> {
                vec![$({
                    let (c_type, c_dims) = <$t as CType>::c();
                    let (numpy, shape) = <$t as CType>::numpy();
                    Field {
                        name: stringify!($field),
                        c_type,
                        c_dims,
                        numpy,
                        shape,
                        offset: offset_of!($name, $field),
                        doc: concat!("" $(, $fdoc)?).trim_start(),
                    }
                }),*]
            }
        }
    };
}

contract_struct!(
    " The float32 constants of a run (StepConsts), passed by value to every step kernel."
    Phys {
        seed: u64,
        rows: i32,
        cols: i32,
        /// v -> displacement for the first step after a state was set
        dt: f32,
        /// dt^2 / (2 m): user force (N) -> displacement
        gain: f32,
        /// spring_coeff * gain
        spring_gain: f32,
        rest_length: f32,
        /// -damping_coeff * dt / (2 m)
        neg_damp_gain: f32,
        /// -spring_coeff * rest_length * gain
        neg_spring_gain_rest: f32,
        /// the least |n - m| whose velocity (n - m) / dt overflows float32
        velocity_limit: f32,
        reserved: i32,
    }
);

contract_struct!(
    " What changes between batches, in device memory so that a captured graph replays for any step number, gravity switch, force scale and buffer rotation."
    Control {
        /// global number of the batch's first step
        step0: u64,
        /// -gravity dt^2 / 2, or 0 when gravity is off
        gravity_step: f32,
        /// external_magnitude * gain
        external_gain: f32,
        /// buffer holding each logical slot of the batch
        perm: [i32; 4],
    }
);

contract_struct!(
    " The special points (pinned or pushed) of the CUDA engine, in device memory."
    Specials {
        /// per point: SPECIAL_* bits
        mask: DevicePtr<u8>,
        /// per row: any special point in it
        row_flags: DevicePtr<u8>,
        /// the sorted special list
        index: DevicePtr<i32>,
        /// their user forces, N
        force: DevicePtr<[f32; 2]>,
        count: i32,
        reserved: i32,
    }
);

contract_struct!(
    " The float32 constants of the extended step (StepConsts' and ExtraConsts'), passed by value."
    Extended {
        seed: u64,
        rows: i32,
        cols: i32,
        /// TERM_* bits: which terms run
        features: i32,
        /// circles[0, circle_count) are used
        circle_count: i32,
        dt: f32,
        gain: f32,
        spring_gain: f32,
        neg_spring_gain_rest: f32,
        /// external_magnitude * gain (the random force runs when its kernel flag is on)
        external_gain: f32,
        shear_gain: f32,
        neg_shear_gain_rest: f32,
        bend_gain: f32,
        neg_bend_gain_rest: f32,
        /// structural, shear, bend: squared length above which one breaks
        tear_d2: [f32; 3],
        /// -(damping_coeff + wind_drag) dt / (2 m)
        neg_drag_gain: f32,
        /// wind_drag * wind.x * gain
        wind_x: f32,
        /// gravity_step + wind_drag * wind.y * gain
        drift_y: f32,
        /// the floor's height, or -infinity
        floor_y: f32,
        /// 1 - friction
        keep: f32,
        /// the least |n - m| whose velocity (n - m) / dt overflows float32
        velocity_limit: f32,
        /// x, y, radius, radius^2
        circles: [[f32; 4]; MAX_CIRCLES],
    }
);

impl Phys {
    pub fn new(p: &Params) -> Self {
        let k = StepConsts::new(p, false, 0.0);
        Phys {
            seed: p.seed,
            rows: p.rows as i32,
            cols: p.cols as i32,
            dt: k.dt,
            gain: k.gain,
            spring_gain: k.spring_gain,
            rest_length: k.rest_length,
            neg_damp_gain: k.neg_damp_gain,
            neg_spring_gain_rest: k.neg_spring_gain_rest,
            velocity_limit: k.velocity_limit,
            reserved: 0,
        }
    }
}

/// The TERM_* bits of the terms `x` switches on.
pub fn features(x: &Extras) -> i32 {
    let mut f = 0;
    if x.shear_coeff != 0.0 {
        f |= TERM_SHEAR;
    }
    if x.bend_coeff != 0.0 {
        f |= TERM_BEND;
    }
    if x.tear_strain.is_some() {
        f |= TERM_TEAR;
    }
    if x.floor.is_some() || !x.circles.is_empty() {
        f |= TERM_OBSTACLES;
    }
    f
}

impl Extended {
    pub fn new(p: &Params, x: &Extras, gravity_enabled: bool, external_magnitude: f64) -> Self {
        let k = StepConsts::new(p, gravity_enabled, external_magnitude);
        let e = ExtraConsts::new(p, x, gravity_enabled);
        let mut circles = [[0.0f32; 4]; MAX_CIRCLES];
        circles[..e.circles.len()].copy_from_slice(&e.circles);
        Extended {
            seed: p.seed,
            rows: p.rows as i32,
            cols: p.cols as i32,
            features: features(x),
            circle_count: e.circles.len() as i32,
            dt: k.dt,
            gain: k.gain,
            spring_gain: k.spring_gain,
            neg_spring_gain_rest: k.neg_spring_gain_rest,
            external_gain: k.external_gain,
            shear_gain: e.shear_gain,
            neg_shear_gain_rest: e.neg_shear_gain_rest,
            bend_gain: e.bend_gain,
            neg_bend_gain_rest: e.neg_bend_gain_rest,
            tear_d2: e.tear_d2,
            neg_drag_gain: e.neg_drag_gain,
            wind_x: e.wind_x,
            drift_y: e.drift_y,
            floor_y: e.floor,
            keep: e.keep,
            velocity_limit: k.velocity_limit,
            circles,
        }
    }
}

/// (name, size, fields) of every contract struct.
pub fn structs() -> Vec<(&'static str, usize, &'static str, Vec<Field>)> {
    fn one<S: CStruct>() -> (&'static str, usize, &'static str, Vec<Field>) {
        (S::NAME, std::mem::size_of::<S>(), S::DOC, S::fields())
    }
    vec![
        one::<Phys>(),
        one::<Control>(),
        one::<Specials>(),
        one::<Extended>(),
    ]
}

// --- the generated header ---------------------------------------------------------------------

fn c_value(v: Value, ty: &str) -> String {
    match v {
        Value::Int(i) if ty == "unsigned long long" => format!("0x{i:X}ull"),
        Value::Int(i) if ty == "unsigned int" => format!("0x{i:x}u"),
        Value::Int(i) if ty == "long long" => format!("{i}ll"),
        Value::Int(i) => format!("{i}"),
        Value::F32(f) => format!("{f:e}f"),
        Value::F64(f) => format!("{f:e}"),
    }
}

/// cuda/contract.h: the contract as C++ for the kernels.
pub fn cuda_header() -> String {
    let mut h = String::new();
    h.push_str(
        "// Generated from rust/contract.rs by softbody._core.cuda_contract_header(): do not edit.\n\
         // Regenerate with `SOFTBODY_WRITE_HEADER=1 cargo test contract` (a test fails while\n\
         // this file differs from what the Rust engine would write).\n\
         #pragma once\n\nnamespace softbody {\n\n",
    );
    for (name, value, ty) in constants() {
        let _ = writeln!(h, "constexpr {ty} {name} = {};", c_value(value, ty));
    }
    for (name, size, doc, fields) in structs() {
        let _ = writeln!(h, "\n//{doc}");
        let _ = writeln!(h, "struct {name} {{");
        for f in &fields {
            let comment = if f.doc.is_empty() {
                String::new()
            } else {
                format!("  // {}", f.doc)
            };
            let _ = writeln!(h, "    {} {}{};{comment}", f.c_type, f.name, f.c_dims);
        }
        let _ = writeln!(h, "}};");
        let _ = writeln!(
            h,
            "static_assert(sizeof({name}) == {size}, \"{name}: rust/contract.rs\");"
        );
        // NVRTC has no offsetof; the host emulation's g++ checks every offset.
        h.push_str("#ifndef __CUDACC_RTC__\n");
        for f in &fields {
            let _ = writeln!(
                h,
                "static_assert(__builtin_offsetof({name}, {}) == {}, \"{name}::{}\");",
                f.name, f.offset, f.name
            );
        }
        h.push_str("#endif\n");
    }
    h.push_str("\n}  // namespace softbody\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_has_no_padding() {
        for (name, size, _, fields) in structs() {
            let mut end = 0;
            for f in &fields {
                assert_eq!(f.offset, end, "{name}::{} follows a gap", f.name);
                let width: usize = match f.numpy {
                    "<u8" => 8,
                    _ => 4,
                };
                end += width * f.shape.iter().product::<usize>();
            }
            assert_eq!(end, size, "{name} has trailing padding");
        }
    }

    #[test]
    fn generated_header_is_current() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/cuda/contract.h");
        let want = cuda_header();
        if std::env::var_os("SOFTBODY_WRITE_HEADER").is_some() {
            std::fs::write(path, &want).unwrap();
        }
        let have = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            have == want,
            "cuda/contract.h is stale: regenerate it with SOFTBODY_WRITE_HEADER=1 cargo test contract"
        );
    }

    #[test]
    fn g_writes_like_python() {
        for (v, s) in [
            (0.0, "0"),
            (1.0, "1"),
            (0.5, "0.5"),
            (1e6, "1e+06"),
            (1e9, "1e+09"),
            (1e-6, "1e-06"),
            (F32_TINY, "1.17549e-38"),
            (-1e9, "-1e+09"),
            (100000.0, "100000"),
        ] {
            assert_eq!(g(v), s);
        }
    }
}
