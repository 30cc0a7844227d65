// Generated from rust/contract.rs by softbody._core.cuda_contract_header(): do not edit.
// Regenerate with `SOFTBODY_WRITE_HEADER=1 cargo test contract` (a test fails while
// this file differs from what the Rust engine would write).
#pragma once

namespace softbody {

constexpr long long MAX_POINTS = 1073741824ll;
constexpr int MAX_SIDE = 65536;
constexpr int MAX_CIRCLES = 16;
constexpr int MAX_STEPS_PER_PASS = 32;
constexpr double MAX_FORCE = 1e30;
constexpr unsigned char SPECIAL_PINNED = 1;
constexpr unsigned char SPECIAL_FORCED = 2;
constexpr unsigned char MEMBER_EXT = 1;
constexpr unsigned char MEMBER_VEL = 2;
constexpr int TERM_SHEAR = 1;
constexpr int TERM_BEND = 2;
constexpr int TERM_TEAR = 4;
constexpr int TERM_OBSTACLES = 8;
constexpr unsigned char TORN_RIGHT = 1;
constexpr unsigned char TORN_DOWN = 2;
constexpr unsigned char TORN_DOWN_RIGHT = 4;
constexpr unsigned char TORN_DOWN_LEFT = 8;
constexpr unsigned char TORN_RIGHT2 = 16;
constexpr unsigned char TORN_DOWN2 = 32;
constexpr unsigned int RSQRT_MAGIC = 0x5f3759dfu;
constexpr float MIN_LENGTH2 = 7.888609e-31f;
constexpr unsigned long long RNG_GOLDEN = 0x9E3779B97F4A7C15ull;
constexpr unsigned long long RNG_STEP_MUL = 0xD1B54A32D192ED03ull;
constexpr unsigned long long RNG_INDEX_MUL = 0x8CB92BA72F3D8DD7ull;
constexpr unsigned long long RNG_MIX1 = 0xBF58476D1CE4E5B9ull;
constexpr unsigned long long RNG_MIX2 = 0x94D049BB133111EBull;

// The float32 constants of a run (StepConsts), passed by value to every step kernel.
struct Phys {
    unsigned long long seed;
    int rows;
    int cols;
    float dt;  // v -> displacement for the first step after a state was set
    float gain;  // dt^2 / (2 m): user force (N) -> displacement
    float spring_gain;  // spring_coeff * gain
    float rest_length;
    float neg_damp_gain;  // -damping_coeff * dt / (2 m)
    float neg_spring_gain_rest;  // -spring_coeff * rest_length * gain
    float velocity_limit;  // the least |n - m| whose velocity (n - m) / dt overflows float32
    int reserved;
};
static_assert(sizeof(Phys) == 48, "Phys: rust/contract.rs");
#ifndef __CUDACC_RTC__
static_assert(__builtin_offsetof(Phys, seed) == 0, "Phys::seed");
static_assert(__builtin_offsetof(Phys, rows) == 8, "Phys::rows");
static_assert(__builtin_offsetof(Phys, cols) == 12, "Phys::cols");
static_assert(__builtin_offsetof(Phys, dt) == 16, "Phys::dt");
static_assert(__builtin_offsetof(Phys, gain) == 20, "Phys::gain");
static_assert(__builtin_offsetof(Phys, spring_gain) == 24, "Phys::spring_gain");
static_assert(__builtin_offsetof(Phys, rest_length) == 28, "Phys::rest_length");
static_assert(__builtin_offsetof(Phys, neg_damp_gain) == 32, "Phys::neg_damp_gain");
static_assert(__builtin_offsetof(Phys, neg_spring_gain_rest) == 36, "Phys::neg_spring_gain_rest");
static_assert(__builtin_offsetof(Phys, velocity_limit) == 40, "Phys::velocity_limit");
static_assert(__builtin_offsetof(Phys, reserved) == 44, "Phys::reserved");
#endif

// What changes between batches, in device memory so that a captured graph replays for any step number, gravity switch, force scale and buffer rotation.
struct Control {
    unsigned long long step0;  // global number of the batch's first step
    float gravity_step;  // -gravity dt^2 / 2, or 0 when gravity is off
    float external_gain;  // external_magnitude * gain
    int perm[4];  // buffer holding each logical slot of the batch
};
static_assert(sizeof(Control) == 32, "Control: rust/contract.rs");
#ifndef __CUDACC_RTC__
static_assert(__builtin_offsetof(Control, step0) == 0, "Control::step0");
static_assert(__builtin_offsetof(Control, gravity_step) == 8, "Control::gravity_step");
static_assert(__builtin_offsetof(Control, external_gain) == 12, "Control::external_gain");
static_assert(__builtin_offsetof(Control, perm) == 16, "Control::perm");
#endif

// The special points (pinned or pushed) of the CUDA engine, in device memory.
struct Specials {
    const unsigned char* __restrict__ mask;  // per point: SPECIAL_* bits
    const unsigned char* __restrict__ row_flags;  // per row: any special point in it
    const int* __restrict__ index;  // the sorted special list
    const float2* __restrict__ force;  // their user forces, N
    int count;
    int reserved;
};
static_assert(sizeof(Specials) == 40, "Specials: rust/contract.rs");
#ifndef __CUDACC_RTC__
static_assert(__builtin_offsetof(Specials, mask) == 0, "Specials::mask");
static_assert(__builtin_offsetof(Specials, row_flags) == 8, "Specials::row_flags");
static_assert(__builtin_offsetof(Specials, index) == 16, "Specials::index");
static_assert(__builtin_offsetof(Specials, force) == 24, "Specials::force");
static_assert(__builtin_offsetof(Specials, count) == 32, "Specials::count");
static_assert(__builtin_offsetof(Specials, reserved) == 36, "Specials::reserved");
#endif

// The float32 constants of the extended step (StepConsts' and ExtraConsts'), passed by value.
struct Extended {
    unsigned long long seed;
    int rows;
    int cols;
    int features;  // TERM_* bits: which terms run
    int circle_count;  // circles[0, circle_count) are used
    float dt;
    float gain;
    float spring_gain;
    float neg_spring_gain_rest;
    float external_gain;  // external_magnitude * gain (the random force runs when its kernel flag is on)
    float shear_gain;
    float neg_shear_gain_rest;
    float bend_gain;
    float neg_bend_gain_rest;
    float tear_d2[3];  // structural, shear, bend: squared length above which one breaks
    float neg_drag_gain;  // -(damping_coeff + wind_drag) dt / (2 m)
    float wind_x;  // wind_drag * wind.x * gain
    float drift_y;  // gravity_step + wind_drag * wind.y * gain
    float floor_y;  // the floor's height, or -infinity
    float keep;  // 1 - friction
    float velocity_limit;  // the least |n - m| whose velocity (n - m) / dt overflows float32
    float circles[16][4];  // x, y, radius, radius^2
};
static_assert(sizeof(Extended) == 352, "Extended: rust/contract.rs");
#ifndef __CUDACC_RTC__
static_assert(__builtin_offsetof(Extended, seed) == 0, "Extended::seed");
static_assert(__builtin_offsetof(Extended, rows) == 8, "Extended::rows");
static_assert(__builtin_offsetof(Extended, cols) == 12, "Extended::cols");
static_assert(__builtin_offsetof(Extended, features) == 16, "Extended::features");
static_assert(__builtin_offsetof(Extended, circle_count) == 20, "Extended::circle_count");
static_assert(__builtin_offsetof(Extended, dt) == 24, "Extended::dt");
static_assert(__builtin_offsetof(Extended, gain) == 28, "Extended::gain");
static_assert(__builtin_offsetof(Extended, spring_gain) == 32, "Extended::spring_gain");
static_assert(__builtin_offsetof(Extended, neg_spring_gain_rest) == 36, "Extended::neg_spring_gain_rest");
static_assert(__builtin_offsetof(Extended, external_gain) == 40, "Extended::external_gain");
static_assert(__builtin_offsetof(Extended, shear_gain) == 44, "Extended::shear_gain");
static_assert(__builtin_offsetof(Extended, neg_shear_gain_rest) == 48, "Extended::neg_shear_gain_rest");
static_assert(__builtin_offsetof(Extended, bend_gain) == 52, "Extended::bend_gain");
static_assert(__builtin_offsetof(Extended, neg_bend_gain_rest) == 56, "Extended::neg_bend_gain_rest");
static_assert(__builtin_offsetof(Extended, tear_d2) == 60, "Extended::tear_d2");
static_assert(__builtin_offsetof(Extended, neg_drag_gain) == 72, "Extended::neg_drag_gain");
static_assert(__builtin_offsetof(Extended, wind_x) == 76, "Extended::wind_x");
static_assert(__builtin_offsetof(Extended, drift_y) == 80, "Extended::drift_y");
static_assert(__builtin_offsetof(Extended, floor_y) == 84, "Extended::floor_y");
static_assert(__builtin_offsetof(Extended, keep) == 88, "Extended::keep");
static_assert(__builtin_offsetof(Extended, velocity_limit) == 92, "Extended::velocity_limit");
static_assert(__builtin_offsetof(Extended, circles) == 96, "Extended::circles");
#endif

}  // namespace softbody
