// softbody GPU engine: the mass-spring step of docs/step-contract.md as CUDA kernels.
//
// Compiled at run time by NVRTC through CuPy (python/softbody/backends/cuda_loader.py)
// in one of two modes, chosen by SOFTBODY_FAST:
//   0 (parity): -fmad=false, IEEE sqrt and division, no flush to zero. Every point
//     evaluates the contract's expressions in the contract's order, so the result is
//     bit-identical to the Rust engine (rust/step.rs) after any number of steps.
//   1 (fast): --use_fast_math. The same physics rearranged for speed (reciprocals,
//     rsqrt, the damper folded into one constant); checked against a float64 reference.
//
// Kernels (every one reads only the previous state and writes a buffer nobody reads
// in the same launch, so threads never race and no locks or atomics are needed):
//   step_kernel    one thread per point on a 2D grid of 32x8 blocks; one step, with
//                  pins and user forces ignored.
//   fixup_kernel   one thread per special point (pinned or pushed by the user): the
//                  full formula, written over step_kernel's value. Launched after it.
//   fused_kernel   one block per tile: loads the tile plus a halo of K points into
//                  shared memory and advances it K steps there (pins and user forces
//                  included), then writes the last two states of the tile's interior.
//   velocity_kernel  v = (cur - prev) / dt, IEEE-rounded in both modes.
//
// Divergence: a kernel that produces a non-finite coordinate for a real point stores
// op+1 in status[0] and 1 in status[1 + inner_step]; every later op sees status[0]
// naming an earlier op and writes nothing, so the buffers holding the state before
// the diverging op are left intact. All writers store the same values.

#ifndef SOFTBODY_FAST
#define SOFTBODY_FAST 0
#endif

namespace softbody {

// --- counter-based random force (DESIGN.md) -------------------------------------------
constexpr unsigned long long RNG_GOLDEN = 0x9E3779B97F4A7C15ull;
constexpr unsigned long long RNG_STEP_MUL = 0xD1B54A32D192ED03ull;
constexpr unsigned long long RNG_INDEX_MUL = 0x8CB92BA72F3D8DD7ull;
constexpr unsigned long long RNG_MIX1 = 0xBF58476D1CE4E5B9ull;
constexpr unsigned long long RNG_MIX2 = 0x94D049BB133111EBull;

// Special-point flags (one byte per point in the mask, one per entry in the list).
constexpr unsigned char SPECIAL_PINNED = 1;
constexpr unsigned char SPECIAL_FORCED = 2;

// Step-block shape of step_kernel (the launch wrapper uses the same numbers).
constexpr int STEP_BLOCK_X = 32;
constexpr int STEP_BLOCK_Y = 8;
constexpr int FIXUP_BLOCK = 128;
constexpr int VELOCITY_BLOCK = 256;

// The part of the random draw that depends on (seed, step) only.
__device__ __forceinline__ unsigned long long rng_base(unsigned long long seed,
                                                       unsigned long long step) {
    return seed * RNG_GOLDEN + step * RNG_STEP_MUL + RNG_GOLDEN;
}

// Uniform in [-1, 1) for point `index`, component `comp` (0 = x, 1 = y).
__device__ __forceinline__ float uniform_pm1(unsigned long long base, int index, int comp) {
    unsigned long long z =
        base + (2ull * (unsigned long long)index + (unsigned long long)comp) * RNG_INDEX_MUL;
    z ^= z >> 30;
    z *= RNG_MIX1;
    z ^= z >> 27;
    z *= RNG_MIX2;
    z ^= z >> 31;
    // 24 random bits, scaled exactly: every operation below is exact in float32.
    return (float)(unsigned int)(z >> 40) * 5.9604644775390625e-8f * 2.0f - 1.0f;
}

__device__ __forceinline__ bool finite2(float2 v) {
    // A bit test rather than isfinite(): correct under any fast-math setting.
    const unsigned int exp = 0x7f800000u;
    return ((__float_as_uint(v.x) & exp) != exp) && ((__float_as_uint(v.y) & exp) != exp);
}

// --- the physics, shared by every kernel ------------------------------------------------
// The constants of one run. Kernels take them as scalar arguments and build this.
struct Phys {
    int rows, cols;
    float spring_coeff, rest_length, neg_damping, mass, dt;
    float gravity_force;  // -(gravity * mass)
    float half_dt2;       // (0.5 * dt) * dt
    // Fast mode only (computed on the host in float64, rounded once):
    float inv_dt;     // 1 / dt
    float keep;       // 1 - damping * half_dt2 / (mass * dt): the damped share of p - p_prev
    float force_gain; // half_dt2 / mass
    float spring_kl;  // spring_coeff * rest_length
    unsigned long long seed;
};

#define SOFTBODY_PHYS_PARAMS                                                           \
    int rows, int cols, float spring_coeff, float rest_length, float neg_damping,      \
        float mass, float dt, float gravity_force, float half_dt2, float inv_dt,       \
        float keep, float force_gain, float spring_kl, unsigned long long seed
#define SOFTBODY_PHYS_INIT                                                             \
    Phys P{rows,  cols,     spring_coeff,  rest_length, neg_damping,                  \
           mass,  dt,       gravity_force, half_dt2,    inv_dt,                       \
           keep,  force_gain, spring_kl,   seed}

// "Motion" is what a point carries from the previous state: its velocity in parity
// mode (v = (p - p_prev) / dt, exactly the contract's expression), its displacement
// p - p_prev in fast mode.
__device__ __forceinline__ float2 motion_from_prev(const Phys& P, float2 p, float2 prev) {
#if SOFTBODY_FAST
    return make_float2(p.x - prev.x, p.y - prev.y);
#else
    return make_float2((p.x - prev.x) / P.dt, (p.y - prev.y) / P.dt);
#endif
}

__device__ __forceinline__ float2 motion_from_velocity(const Phys& P, float2 v) {
#if SOFTBODY_FAST
    return make_float2(v.x * P.dt, v.y * P.dt);
#else
    return v;
#endif
}

// Damper (parity mode only: fast mode folds it into Phys::keep), gravity, random force.
template <bool GRAVITY, bool EXTERNAL>
__device__ __forceinline__ float2 body_force(const Phys& P, float2 motion,
                                             unsigned long long base, float ext, int index) {
#if SOFTBODY_FAST
    float fx = 0.0f;
    float fy = 0.0f;
#else
    float fx = P.neg_damping * motion.x;
    float fy = P.neg_damping * motion.y;
#endif
    if (GRAVITY) fy = fy + P.gravity_force;
    if (EXTERNAL) {
        fx = fx + ext * uniform_pm1(base, index, 0);
        fy = fy + ext * uniform_pm1(base, index, 1);
    }
    return make_float2(fx, fy);
}

// Adds the spring from p to its neighbour q. A zero-length spring adds 0 * d.
__device__ __forceinline__ void add_spring(const Phys& P, float2 p, float2 q, float2& f) {
    const float dx = q.x - p.x;
    const float dy = q.y - p.y;
#if SOFTBODY_FAST
    const float d2 = dx * dx + dy * dy;
    const float s = d2 > 0.0f ? P.spring_coeff - P.spring_kl * rsqrtf(d2) : 0.0f;
#else
    const float dist = sqrtf(dx * dx + dy * dy);
    const float s = dist > 0.0f ? (P.spring_coeff * (dist - P.rest_length)) / dist : 0.0f;
#endif
    f.x = f.x + s * dx;
    f.y = f.y + s * dy;
}

// p' = p + v dt + (f / m) dt^2 / 2.
__device__ __forceinline__ float2 integrate(const Phys& P, float2 p, float2 motion, float2 f) {
#if SOFTBODY_FAST
    // The two small increments first, then one rounding at the scale of p: adding them
    // to p one after the other loses ~5x more accuracy over a long run.
    return make_float2(p.x + (motion.x * P.keep + f.x * P.force_gain),
                       p.y + (motion.y * P.keep + f.y * P.force_gain));
#else
    const float ax = f.x / P.mass;
    const float ay = f.y / P.mass;
    return make_float2((p.x + motion.x * P.dt) + ax * P.half_dt2,
                       (p.y + motion.y * P.dt) + ay * P.half_dt2);
#endif
}

// The full formula for point (r, c) of `cur`, without pins, with an optional user force.
template <bool GRAVITY, bool EXTERNAL>
__device__ __forceinline__ float2 point_from_global(const Phys& P, const float2* __restrict__ cur,
                                                    int r, int c, int i, float2 p, float2 motion,
                                                    unsigned long long base, float ext,
                                                    bool forced, float2 user) {
    float2 f = body_force<GRAVITY, EXTERNAL>(P, motion, base, ext, i);
    if (c > 0) add_spring(P, p, cur[i - 1], f);
    if (c + 1 < P.cols) add_spring(P, p, cur[i + 1], f);
    if (r > 0) add_spring(P, p, cur[i - P.cols], f);
    if (r + 1 < P.rows) add_spring(P, p, cur[i + P.cols], f);
    if (forced) {
        f.x = f.x + user.x;
        f.y = f.y + user.y;
    }
    return integrate(P, p, motion, f);
}

// --- divergence bookkeeping ---------------------------------------------------------------
// status[0] as this op sees it. Written only by earlier ops (complete before this launch)
// and by this op's own threads (always op+1), so a plain L2 load is enough; the one-step
// kernels issue it together with their data loads and test it only before their store.
__device__ __forceinline__ int read_status(const int* status) { return __ldcg(status); }

// True when an earlier op of this batch diverged: this op must leave every buffer alone.
__device__ __forceinline__ bool earlier_op_diverged(int seen, int op) {
    return seen != 0 && seen != op + 1;
}

__device__ __forceinline__ void report_divergence(int* status, int op, int inner_step) {
    status[0] = op + 1;
    status[1 + inner_step] = 1;
}

// Control block in device memory, written before each graph launch:
// ctrl[0] = global number of the batch's first step; ctrl[1] low 32 bits = float32
// bits of external_magnitude. Kept out of the kernel arguments so a captured graph
// can be replayed for any step number and any force scale.
__device__ __forceinline__ unsigned long long ctrl_step(const unsigned long long* ctrl) {
    return ctrl[0];
}
__device__ __forceinline__ float ctrl_ext(const unsigned long long* ctrl) {
    return __uint_as_float((unsigned int)(ctrl[1] & 0xffffffffull));
}

// --- one step, one thread per point ----------------------------------------------------
// `special` is read only on the rare non-finite path: a pinned or pushed point's value
// here is provisional (fixup_kernel rewrites it), so it must not report divergence.
template <bool VELOCITY, bool GRAVITY, bool EXTERNAL>
__global__ void __launch_bounds__(STEP_BLOCK_X* STEP_BLOCK_Y)
    step_kernel(const float2* __restrict__ prev, const float2* __restrict__ cur,
                const float2* __restrict__ vel, float2* __restrict__ next,
                const unsigned char* __restrict__ special, SOFTBODY_PHYS_PARAMS,
                const unsigned long long* __restrict__ ctrl, int step_offset, int op,
                int* status) {
    const int c = blockIdx.x * STEP_BLOCK_X + threadIdx.x;
    const int r = blockIdx.y * STEP_BLOCK_Y + threadIdx.y;
    if (r >= rows || c >= cols) return;
    const int seen = read_status(status);
    SOFTBODY_PHYS_INIT;
    const int i = r * cols + c;
    const float2 p = cur[i];
    const float2 motion = VELOCITY ? motion_from_velocity(P, vel[i]) : motion_from_prev(P, p, prev[i]);
    unsigned long long base = 0;
    float ext = 0.0f;
    if (EXTERNAL) {
        base = rng_base(seed, ctrl_step(ctrl) + (unsigned long long)step_offset);
        ext = ctrl_ext(ctrl);
    }
    const float2 out = point_from_global<GRAVITY, EXTERNAL>(P, cur, r, c, i, p, motion, base, ext,
                                                            false, make_float2(0.0f, 0.0f));
    if (earlier_op_diverged(seen, op)) return;
    next[i] = out;
    if (!finite2(out) && special[i] == 0) report_divergence(status, op, 0);
}

// --- the special points of one step ----------------------------------------------------
template <bool VELOCITY, bool GRAVITY, bool EXTERNAL>
__global__ void __launch_bounds__(FIXUP_BLOCK)
    fixup_kernel(const float2* __restrict__ prev, const float2* __restrict__ cur,
                 const float2* __restrict__ vel, float2* __restrict__ next,
                 const int* __restrict__ spec_index, const float2* __restrict__ spec_force,
                 const unsigned char* __restrict__ spec_flags, int count, SOFTBODY_PHYS_PARAMS,
                 const unsigned long long* __restrict__ ctrl, int step_offset, int op,
                 int* status) {
    const int s = blockIdx.x * FIXUP_BLOCK + threadIdx.x;
    if (s >= count) return;
    const int seen = read_status(status);
    SOFTBODY_PHYS_INIT;
    const int i = spec_index[s];
    const unsigned char flags = spec_flags[s];
    const float2 p = cur[i];
    float2 out = p;
    if (!(flags & SPECIAL_PINNED)) {
        const int r = i / cols;
        const int c = i - r * cols;
        const float2 motion =
            VELOCITY ? motion_from_velocity(P, vel[i]) : motion_from_prev(P, p, prev[i]);
        unsigned long long base = 0;
        float ext = 0.0f;
        if (EXTERNAL) {
            base = rng_base(seed, ctrl_step(ctrl) + (unsigned long long)step_offset);
            ext = ctrl_ext(ctrl);
        }
        out = point_from_global<GRAVITY, EXTERNAL>(P, cur, r, c, i, p, motion, base, ext,
                                                   (flags & SPECIAL_FORCED) != 0, spec_force[s]);
    }
    if (earlier_op_diverged(seen, op)) return;
    next[i] = out;
    if (!finite2(out)) report_divergence(status, op, 0);
}

// The user force on point i: binary search of the sorted special list (forced points
// are rare, so this runs for a handful of threads at most).
__device__ __forceinline__ float2 lookup_force(const int* __restrict__ spec_index,
                                               const float2* __restrict__ spec_force, int count,
                                               int i) {
    int lo = 0;
    int hi = count;
    while (lo < hi) {
        const int mid = (lo + hi) >> 1;
        if (spec_index[mid] < i) lo = mid + 1;
        else hi = mid;
    }
    return (lo < count && spec_index[lo] == i) ? spec_force[lo] : make_float2(0.0f, 0.0f);
}

// --- K steps per launch through a shared-memory tile -------------------------------------
// A block owns an interior tile of TX x TY points and loads it with a halo of K points on
// every side: (TX+2K) x (TY+2K) positions in shared memory. Step t (0-based) is exact on
// the window shrunk by t+1 on each side, so after K steps the interior is exact. Each of
// the NT threads keeps PER points (its own positions, previous positions and flags) in
// registers and publishes its positions to shared memory between two barriers per step.
// Interior points are checked for finiteness at every inner step.
constexpr unsigned int E_ACTIVE = 1u;    // inside the grid and not on the tile's outer ring
constexpr unsigned int E_INTERIOR = 2u;  // written back to global memory
constexpr unsigned int E_PINNED = 4u;
constexpr unsigned int E_FORCED = 8u;
constexpr unsigned int E_LEFT = 16u;  // neighbour exists in the grid
constexpr unsigned int E_RIGHT = 32u;
constexpr unsigned int E_UP = 64u;
constexpr unsigned int E_DOWN = 128u;

template <int K, int TX, int TY, int NT, bool GRAVITY, bool EXTERNAL>
__global__ void __launch_bounds__(NT)
    fused_kernel(const float2* __restrict__ prev, const float2* __restrict__ cur,
                 float2* __restrict__ out_prev, float2* __restrict__ out_cur,
                 const unsigned char* __restrict__ special, const int* __restrict__ spec_index,
                 const float2* __restrict__ spec_force, int count, SOFTBODY_PHYS_PARAMS,
                 const unsigned long long* __restrict__ ctrl, int step_offset, int op,
                 int* status) {
    constexpr int W = TX + 2 * K;
    constexpr int H = TY + 2 * K;
    constexpr int R = W * H;
    constexpr int PER = (R + NT - 1) / NT;
    __shared__ float2 tile[R];

    // A long-lived block: test at once and skip the whole pass after a divergence.
    if (earlier_op_diverged(read_status(status), op)) return;
    SOFTBODY_PHYS_INIT;
    const int x0 = (int)blockIdx.x * TX - K;
    const int y0 = (int)blockIdx.y * TY - K;

    float2 p[PER];
    float2 q[PER];  // previous position
    unsigned int info[PER];
#pragma unroll
    for (int e = 0; e < PER; ++e) {
        const int s = (int)threadIdx.x + e * NT;
        info[e] = 0u;
        p[e] = make_float2(0.0f, 0.0f);
        q[e] = p[e];
        if (s < R) {
            const int lx = s % W;
            const int ly = s / W;
            const int gx = x0 + lx;
            const int gy = y0 + ly;
            if (gx >= 0 && gx < cols && gy >= 0 && gy < rows) {
                const int gi = gy * cols + gx;
                p[e] = cur[gi];
                q[e] = prev[gi];
                unsigned int f = 0u;
                if (lx > 0 && lx < W - 1 && ly > 0 && ly < H - 1) f |= E_ACTIVE;
                if (lx >= K && lx < K + TX && ly >= K && ly < K + TY) f |= E_INTERIOR;
                const unsigned char m = special[gi];
                if (m & SPECIAL_PINNED) f |= E_PINNED;
                if (m & SPECIAL_FORCED) f |= E_FORCED;
                if (gx > 0) f |= E_LEFT;
                if (gx + 1 < cols) f |= E_RIGHT;
                if (gy > 0) f |= E_UP;
                if (gy + 1 < rows) f |= E_DOWN;
                info[e] = f;
            }
            tile[s] = p[e];
        }
    }
    __syncthreads();

    const unsigned long long step0 = EXTERNAL ? ctrl_step(ctrl) + (unsigned long long)step_offset : 0ull;
    const float ext = EXTERNAL ? ctrl_ext(ctrl) : 0.0f;
#pragma unroll 1
    for (int t = 0; t < K; ++t) {
        const unsigned long long base = EXTERNAL ? rng_base(seed, step0 + (unsigned long long)t) : 0ull;
#pragma unroll
        for (int e = 0; e < PER; ++e) {
            const unsigned int f = info[e];
            if (f & E_ACTIVE) {
                const int s = (int)threadIdx.x + e * NT;
                float2 np = p[e];
                if (!(f & E_PINNED)) {
                    const int gi = (y0 + s / W) * cols + (x0 + s % W);
                    const float2 motion = motion_from_prev(P, p[e], q[e]);
                    float2 force = body_force<GRAVITY, EXTERNAL>(P, motion, base, ext, gi);
                    if (f & E_LEFT) add_spring(P, p[e], tile[s - 1], force);
                    if (f & E_RIGHT) add_spring(P, p[e], tile[s + 1], force);
                    if (f & E_UP) add_spring(P, p[e], tile[s - W], force);
                    if (f & E_DOWN) add_spring(P, p[e], tile[s + W], force);
                    if (f & E_FORCED) {
                        const float2 u = lookup_force(spec_index, spec_force, count, gi);
                        force.x = force.x + u.x;
                        force.y = force.y + u.y;
                    }
                    np = integrate(P, p[e], motion, force);
                }
                if ((f & E_INTERIOR) && !finite2(np)) report_divergence(status, op, t);
                q[e] = p[e];
                p[e] = np;
            }
        }
        if (t + 1 < K) {
            __syncthreads();  // every neighbour read of step t is done
#pragma unroll
            for (int e = 0; e < PER; ++e) {
                if (info[e] & E_ACTIVE) tile[(int)threadIdx.x + e * NT] = p[e];
            }
            __syncthreads();  // step t's positions are visible to step t+1
        }
    }

#pragma unroll
    for (int e = 0; e < PER; ++e) {
        if (info[e] & E_INTERIOR) {
            const int s = (int)threadIdx.x + e * NT;
            const int gi = (y0 + s / W) * cols + (x0 + s % W);
            out_prev[gi] = q[e];
            out_cur[gi] = p[e];
        }
    }
}

// --- reading the velocity ------------------------------------------------------------------
// v = (cur - prev) / dt with IEEE-rounded subtraction and division in either mode, so
// the same state reads the same bits as on the CPU.
__global__ void __launch_bounds__(VELOCITY_BLOCK)
    velocity_kernel(const float2* __restrict__ prev, const float2* __restrict__ cur,
                    float2* __restrict__ out, int n, float dt) {
    const int i = blockIdx.x * VELOCITY_BLOCK + threadIdx.x;
    if (i >= n) return;
    const float2 a = cur[i];
    const float2 b = prev[i];
    out[i] = make_float2(__fdiv_rn(__fsub_rn(a.x, b.x), dt), __fdiv_rn(__fsub_rn(a.y, b.y), dt));
}

// Writes the control block (one thread), so the host needs no copy before a graph launch.
__global__ void set_control(unsigned long long* ctrl, unsigned long long step,
                            unsigned int ext_bits) {
    if (threadIdx.x == 0 && blockIdx.x == 0) {
        ctrl[0] = step;
        ctrl[1] = (unsigned long long)ext_bits;
    }
}

}  // namespace softbody
