// softbody GPU engine: the mass-spring step of docs/step-contract.md (v2) as CUDA kernels.
//
// Compiled at run time by NVRTC through CuPy (python/softbody/backends/cuda_loader.py),
// which also passes every shape and flag constant below as -D options or template
// arguments from its one table. Two arithmetic modes, chosen by SOFTBODY_FAST:
//   0 (exact): -fmad=false; only the contract's explicit fused multiply-adds
//     (__fmaf_rn), every other operation a correctly rounded IEEE add/sub/mul, the
//     contract's 1/sqrt from its bit-pattern guess. Bit-identical to rust/step.rs.
//   1 (fast): --use_fast_math and the hardware rsqrt; checked against a float64
//     reference instead.
//
// Kernels (each reads only its input state and writes buffers nobody reads during it,
// so threads never race and need no locks or atomics for the physics):
//   point_kernel     one step per launch, one thread per mass (the specification's
//                    design): each point reads its neighbours and evaluates its springs.
//   fused_kernel     K steps per launch over strips of the grid. A warp owns a strip
//                    of 32*P columns and a segment of rows; each lane keeps P columns
//                    and sweeps the rows, computing step t of row w-t when row w
//                    arrives (a wavefront), with three rows per step level in
//                    registers. Row neighbours come from the next lanes by warp
//                    shuffles: no shared memory, no barriers. Strips overlap by K
//                    columns on each side and segments by K rows (the halo, recomputed).
//   resident_kernel  all n steps of a small grid in one launch: one block per tile
//                    (at most one per multiprocessor), K steps per pass in shared
//                    memory, a grid-wide barrier between passes.
//   ensemble_kernel  one step of many grids of one shape (an Ensemble's members), each
//                    with its own constants, in one launch: point_kernel's arithmetic.
//   velocity_kernel  v = (cur - prev) / dt for reading, IEEE-rounded in both modes.
//   set_control      writes the control block and resets the status words before a
//                    batch (one thread).
//   extended_kernel  the extended step (shear, bend, tearing, wind, obstacles): one
//                    step per launch, one thread per point; exact arithmetic only.
//
// Template flags: EXT, the random external force is on (its scale is not zero); VEL, the
// step is the first after set_state and reads explicit velocities. The extended step's
// terms (shear, bend, tearing, wind, obstacles) are TERM_* bits of Extended::features.
//
// Divergence: a kernel that produces a non-finite coordinate or velocity for a point it
// owns (step_finite) records it in `status` (see each kernel); later work of the batch then writes
// nothing, so the buffers holding the state before the failed step stay intact.

#ifndef SOFTBODY_FAST
#define SOFTBODY_FAST 0
#endif
#if !defined(SOFTBODY_VELOCITY_BLOCK) || !defined(SOFTBODY_BARRIER_SPINS) || \
    !defined(SOFTBODY_POINT_BLOCK)
#error "the loader passes the block sizes as -D options"
#endif

// What every kernel is given (the structs Phys, Control, Specials, Extended), the flag
// bits, limits and arithmetic constants: generated from rust/contract.rs.
#include "contract.h"

namespace softbody {

// --- counter-based random force (docs/step-contract.md) -------------------------------------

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

// True when the step from m (finite) to n keeps every coordinate and the velocity
// (n - m) / dt finite: |n - m| < limit (Phys::velocity_limit, the least difference whose
// velocity overflows float32), which a non-finite n fails too. The magnitudes are
// compared as bit patterns (NaN's lie above infinity's), correct under any fast-math
// setting.
__device__ __forceinline__ bool step_finite(float2 n, float2 m, float limit) {
    const unsigned int lim = __float_as_uint(limit);
    return ((__float_as_uint(n.x - m.x) & 0x7fffffffu) < lim) &
           ((__float_as_uint(n.y - m.y) & 0x7fffffffu) < lim);
}

// --- the contract's arithmetic (rust/step.rs, term for term) --------------------------------

__device__ __forceinline__ float inv_length(float d2) {
#if SOFTBODY_FAST
    return rsqrtf(d2);
#else
    const float h = 0.5f * d2;
    float y = __uint_as_float(RSQRT_MAGIC - (__float_as_uint(d2) >> 1));
    y = y * __fmaf_rn(-(h * y), y, 1.5f);
    y = y * __fmaf_rn(-(h * y), y, 1.5f);
    return __fmaf_rn(y, __fmaf_rn(-(h * y), y, 0.5f), y);
#endif
}

// The squared length of (dx, dy): from dx*dx and dy*dy only, so a spring has the same
// bits from either end.
__device__ __forceinline__ float length2(float dx, float dy) {
    return __fmaf_rn(dx, dx, dy * dy);
}

// The scale of a spring of one family (gain, -gain*rest_length) whose squared length is d2
// (rust/step.rs scale).
__device__ __forceinline__ float family_scale(float gain, float neg_gain_rest, float d2) {
    const float s = __fmaf_rn(neg_gain_rest, inv_length(d2), gain);
    return d2 > MIN_LENGTH2 ? s : 0.0f;
}

// The scale of the structural spring whose ends differ by (dx, dy).
__device__ __forceinline__ float spring_scale(const Phys& P, float dx, float dy) {
    return family_scale(P.spring_gain, P.neg_spring_gain_rest, length2(dx, dy));
}

// e += s * (q - p), the spring's pull toward its other end q.
__device__ __forceinline__ void pull(float s, float2 q, float2 p, float2& e) {
    e.x = __fmaf_rn(s, q.x - p.x, e.x);
    e.y = __fmaf_rn(s, q.y - p.y, e.y);
}

// The spring from p to q evaluated at p, and its pull on p (rust/step.rs spring_from).
__device__ __forceinline__ void spring_from(const Phys& P, float2 q, float2 p, float2& e) {
    pull(spring_scale(P, q.x - p.x, q.y - p.y), q, p, e);
}

// e += point index's random force (base: rng_base of the run's seed and the step).
__device__ __forceinline__ void random_force(float ext_gain, unsigned long long base, int index,
                                             float2& e) {
    e.x = __fmaf_rn(ext_gain, uniform_pm1(base, index, 0), e.x);
    e.y = __fmaf_rn(ext_gain, uniform_pm1(base, index, 1), e.y);
}

// Damper, gravity and random force, from the last displacement d.
template <bool EXT>
__device__ __forceinline__ float2 body(const Phys& P, float gravity_step, float ext_gain,
                                       unsigned long long base, int index, float2 d) {
    float2 e = make_float2(P.neg_damp_gain * d.x, __fmaf_rn(P.neg_damp_gain, d.y, gravity_step));
    if (EXT) random_force(ext_gain, base, index, e);
    return e;
}

// The last displacement: p - prev, or an explicit velocity times dt (VEL); K is Phys or
// Extended (both have dt).
template <bool VEL, class K>
__device__ __forceinline__ float2 displacement(const K& k, float2 p, float2 q) {
    return VEL ? make_float2(q.x * k.dt, q.y * k.dt) : make_float2(p.x - q.x, p.y - q.y);
}

// p + (d + e): the two small terms first, then one rounding at the scale of p.
__device__ __forceinline__ float2 advance(float2 p, float2 d, float2 e) {
    return make_float2(p.x + (d.x + e.x), p.y + (d.y + e.y));
}

// The user force on point i: binary search of the sorted special list (rare points).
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

// The special points of one step: pinned keep p, pushed add their force last.

__device__ __forceinline__ bool earlier_op_diverged(const int* status, int op) {
    const int seen = __ldcg(status);
    return seen != 0 && seen != op + 1;
}

// --- K steps per launch, one warp per strip and segment ---------------------------------------
// Lane l of a warp owns columns x0 + l*P + j (j < P) of the strip starting at x0; strip s
// starts at s*(32P - 2K) - K and owns its middle 32P - 2K columns; segment g owns rows
// [g*seg_rows, (g+1)*seg_rows) and reads K rows more on each side. Level t (the state
// after t steps of this launch) is computed for row w - t when the wavefront is at row
// w, from rows r-1, r, r+1 of level t-1 and row r of level t-2 (its previous position).
// Each level keeps its last three rows in a ring of registers indexed by the
// iteration's phase (w mod 3, the loop unrolled three times), so no row is copied.
//
// The work has two paths. An iteration whose K rows are all live, inside the grid and
// free of special points (most of them) runs fused_steady: no branch and no per-level
// test; a lane's edge columns are predicates; one finiteness test per point of the
// last level. The others (a segment's first 2K rows, the grid's edges, rows with
// pinned or pushed points) run fused_general, which tests everything.
//
// Divergence: status[0] = op + 1 of a diverging launch, status[1 + t] = 1 for its step
// t. fused_general flags the step of a diverging point exactly; fused_steady tests every
// level's owned points but flags the launch's last step, and the host replays the steps
// before the flagged one one at a time, so it still finds the exact step.
template <int K, int P>
struct FusedRing {
    float2 row[K][3][P];      // level L < K: rows by the phase of the iteration that made them
    float carried[K + 1][P];  // level t: scale of the spring below its last row
};

struct FusedArgs {
    const float2* __restrict__ prev;  // or the velocities (VEL)
    const float2* __restrict__ cur;
    float2* out_prev;
    float2* out_cur;
    Specials sp;
    unsigned long long step0;
    float gravity_step;
    float external_gain;
    int R0, R1, x0;
    unsigned in_grid, owned, has_left, has_right;  // bit j: column x0 + j of this lane
    int op;
    int* status;
};

// Row neighbours of a lane's P points at one level: from its own registers and, at its
// ends, from the next lanes.
template <int P>
__device__ __forceinline__ void row_springs(const Phys& Ph, const float2 (&m)[P], float2 (&left)[P],
                                            float2 (&right)[P], float (&shl)[P], float (&sh)[P]) {
#pragma unroll
    for (int j = 0; j < P; ++j) {
        if (j + 1 < P) {
            right[j] = m[j + 1];
        } else {
            right[j].x = __shfl_down_sync(0xffffffffu, m[0].x, 1);
            right[j].y = __shfl_down_sync(0xffffffffu, m[0].y, 1);
        }
        sh[j] = spring_scale(Ph, right[j].x - m[j].x, right[j].y - m[j].y);
    }
#pragma unroll
    for (int j = 0; j < P; ++j) {
        if (j > 0) {
            left[j] = m[j - 1];
            shl[j] = sh[j - 1];
        } else {
            left[j].x = __shfl_up_sync(0xffffffffu, m[P - 1].x, 1);
            left[j].y = __shfl_up_sync(0xffffffffu, m[P - 1].y, 1);
            shl[j] = __shfl_up_sync(0xffffffffu, sh[P - 1], 1);
        }
    }
}

template <int Q, int K, int P, bool EXT>
__device__ __forceinline__ void fused_steady(const Phys& Ph, FusedRing<K, P>& s, const FusedArgs& a,
                                             int w, bool& bad) {
    constexpr int Q0 = Q, Q1 = (Q + 2) % 3, Q2 = (Q + 1) % 3;  // this, the last, the one before
    const int cols = Ph.cols;
    float2 pv[P];
#pragma unroll
    for (int j = 0; j < P; ++j) {
        const bool in = (a.in_grid >> j) & 1u;
        s.row[0][Q0][j] = in ? a.cur[w * cols + a.x0 + j] : make_float2(0.0f, 0.0f);
        pv[j] = in ? a.prev[(w - 1) * cols + a.x0 + j] : make_float2(0.0f, 0.0f);
    }
    bool hit = false;
#pragma unroll
    for (int t = 1; t <= K; ++t) {
        const int r = w - t;
        const float2(&um)[P] = s.row[t - 1][Q2];  // level t-1: rows r-1, r, r+1
        const float2(&mm)[P] = s.row[t - 1][Q1];
        const float2(&dm)[P] = s.row[t - 1][Q0];
        const unsigned long long base =
            EXT ? rng_base(Ph.seed, a.step0 + (unsigned long long)(t - 1)) : 0ull;
        float2 left[P], right[P];
        float shl[P], sh[P];
        row_springs<P>(Ph, mm, left, right, shl, sh);
#pragma unroll
        for (int j = 0; j < P; ++j) {
            const float2 m = mm[j];
            const float2 dn = dm[j];
            const float2 q = t == 1 ? pv[j] : s.row[t >= 2 ? t - 2 : 0][Q2][j];  // level t-2: row r
            const float below = spring_scale(Ph, dn.x - m.x, dn.y - m.y);
            const float2 d = displacement<false>(Ph, m, q);
            float2 e = body<EXT>(Ph, a.gravity_step, a.external_gain, base, r * cols + a.x0 + j, d);
            if ((a.has_left >> j) & 1u) pull(shl[j], left[j], m, e);
            if ((a.has_right >> j) & 1u) pull(sh[j], right[j], m, e);
            pull(s.carried[t][j], um[j], m, e);
            pull(below, dn, m, e);
            const float2 n = advance(m, d, e);
            s.carried[t][j] = below;
            const bool owned = ((a.owned >> j) & 1u) && r >= a.R0 && r < a.R1;
            if (owned && !step_finite(n, m, Ph.velocity_limit)) hit = true;
            if (t < K) {
                s.row[t < K ? t : 0][Q0][j] = n;
            } else if ((a.owned >> j) & 1u) {
                const int gi = r * cols + a.x0 + j;
                if (!bad) {
                    a.out_cur[gi] = n;
                    if (K > 1) a.out_prev[gi] = m;
                }
            }
        }
    }
    if (hit) {
        a.status[0] = a.op + 1;
        a.status[1 + (K - 1)] = 1;
        bad = true;
    }
}

template <int Q, int K, int P, bool EXT, bool VEL>
__device__ __forceinline__ void fused_general(const Phys& Ph, FusedRing<K, P>& s,
                                              const FusedArgs& a, int w, bool& bad) {
    constexpr int Q0 = Q, Q1 = (Q + 2) % 3, Q2 = (Q + 1) % 3;
    const int rows = Ph.rows;
    const int cols = Ph.cols;
    float2 pv[P];
#pragma unroll
    for (int j = 0; j < P; ++j) {
        const bool in = (a.in_grid >> j) & 1u;
        float2 v = make_float2(0.0f, 0.0f);
        float2 q = v;
        if (in && w < min(rows, a.R1 + K)) v = a.cur[w * cols + a.x0 + j];
        if (in && w >= 1 && w - 1 < rows) q = a.prev[(w - 1) * cols + a.x0 + j];
        s.row[0][Q0][j] = v;
        pv[j] = q;
    }
#pragma unroll
    for (int t = 1; t <= K; ++t) {
        const int r = w - t;
        const int lo = max(0, a.R0 - (K - t));
        const int hi = min(rows, a.R1 + (K - t));
        const bool live = r >= lo && r < hi;
        float2 out[P];
        float below[P];
        const float2(&mm)[P] = s.row[t - 1][Q1];
        if (live) {
            const float2(&um)[P] = s.row[t - 1][Q2];
            const float2(&dm)[P] = s.row[t - 1][Q0];
            const bool up = r > 0;
            const bool down = r + 1 < rows;
            const unsigned long long base =
                EXT ? rng_base(Ph.seed, a.step0 + (unsigned long long)(t - 1)) : 0ull;
            float2 left[P], right[P];
            float shl[P], sh[P];
            row_springs<P>(Ph, mm, left, right, shl, sh);
            const bool carry = up && r - 1 >= lo;
            const bool specials = a.sp.row_flags[r] != 0;
#pragma unroll
            for (int j = 0; j < P; ++j) {
                const float2 m = mm[j];
                const float2 u = um[j];
                const float2 dn = dm[j];
                const float2 q = t == 1 ? pv[j] : s.row[t >= 2 ? t - 2 : 0][Q2][j];
                const float su =
                    carry ? s.carried[t][j] : (up ? spring_scale(Ph, u.x - m.x, u.y - m.y) : 0.0f);
                below[j] = down ? spring_scale(Ph, dn.x - m.x, dn.y - m.y) : 0.0f;
                const float2 d =
                    (VEL && t == 1) ? displacement<true>(Ph, m, q) : displacement<false>(Ph, m, q);
                const int gi = r * cols + a.x0 + j;
                float2 e = body<EXT>(Ph, a.gravity_step, a.external_gain, base, gi, d);
                if ((a.has_left >> j) & 1u) pull(shl[j], left[j], m, e);
                if ((a.has_right >> j) & 1u) pull(sh[j], right[j], m, e);
                if (up) pull(su, u, m, e);
                if (down) pull(below[j], dn, m, e);
                unsigned char flags = 0;
                if (specials && ((a.in_grid >> j) & 1u)) flags = a.sp.mask[gi];
                if (flags & SPECIAL_FORCED) {
                    const float2 f = lookup_force(a.sp.index, a.sp.force, a.sp.count, gi);
                    e.x = __fmaf_rn(Ph.gain, f.x, e.x);
                    e.y = __fmaf_rn(Ph.gain, f.y, e.y);
                }
                out[j] = (flags & SPECIAL_PINNED) ? m : advance(m, d, e);
                if (((a.owned >> j) & 1u) && r >= a.R0 && r < a.R1 &&
                    !step_finite(out[j], m, Ph.velocity_limit)) {
                    a.status[0] = a.op + 1;
                    a.status[1 + (t - 1)] = 1;
                    bad = true;
                }
            }
        } else {
#pragma unroll
            for (int j = 0; j < P; ++j) {
                out[j] = make_float2(0.0f, 0.0f);
                below[j] = 0.0f;
            }
        }
#pragma unroll
        for (int j = 0; j < P; ++j) s.carried[t][j] = below[j];
        if (t < K) {
#pragma unroll
            for (int j = 0; j < P; ++j) s.row[t < K ? t : 0][Q0][j] = out[j];
        } else if (live && r >= a.R0 && r < a.R1 && !bad) {
#pragma unroll
            for (int j = 0; j < P; ++j) {
                if ((a.owned >> j) & 1u) {
                    const int gi = r * cols + a.x0 + j;
                    a.out_cur[gi] = out[j];
                    if (K > 1) a.out_prev[gi] = mm[j];
                }
            }
        }
    }
}

// Iteration w computes rows w-K .. w-1; `recent` has bit i set when row w-1-i holds
// special points (pinned or pushed), so the steady path needs recent == 0.
template <int Q, int K, int P, bool EXT, bool VEL>
__device__ __forceinline__ void fused_row(const Phys& Ph, FusedRing<K, P>& s, const FusedArgs& a,
                                          int w, int w_lo, int w_hi, unsigned& recent, bool& bad) {
    const int newest = w - 1;
    const bool flagged = newest >= 0 && newest < Ph.rows && a.sp.row_flags[newest] != 0;
    recent = ((recent << 1) | (flagged ? 1u : 0u)) & ((1u << K) - 1u);
    if (!VEL && w >= w_lo && w < w_hi && recent == 0u) {
        fused_steady<Q, K, P, EXT>(Ph, s, a, w, bad);
    } else {
        fused_general<Q, K, P, EXT, VEL>(Ph, s, a, w, bad);
    }
}

template <int K, int P, int WARPS, bool EXT, bool VEL>
__global__ void __launch_bounds__(32 * WARPS)
    fused_kernel(const Phys phys, float2* const* __restrict__ bufs, const float2* __restrict__ vel,
                 int slot_prev, int slot_cur, int slot_out_prev, int slot_out_cur,
                 const Specials sp, const Control* __restrict__ ctrl, int step_offset, int op,
                 int* status, int seg_rows) {
    constexpr int OWNED = 32 * P - 2 * K;
    static_assert(OWNED > 0, "a strip must own some columns");
    static_assert(!VEL || K == 1, "explicit velocities feed a single step");
    static_assert(P <= 32, "column bits are one word");
    const Phys& Ph = phys;
    const int rows = Ph.rows;
    const int cols = Ph.cols;
    const int lane = threadIdx.x & 31;
    const int warp = blockIdx.x * WARPS + (threadIdx.x >> 5);
    const int strips = (cols + OWNED - 1) / OWNED;
    const int segs = (rows + seg_rows - 1) / seg_rows;
    if (warp >= strips * segs) return;
    if (earlier_op_diverged(status, op)) return;
    const int strip = warp % strips;
    FusedArgs a;
    a.R0 = (warp / strips) * seg_rows;
    a.R1 = min(rows, a.R0 + seg_rows);
    const int owned_lo = strip * OWNED;
    const int owned_hi = min(cols, owned_lo + OWNED);
    a.x0 = owned_lo - K + lane * P;
    a.prev = VEL ? vel : bufs[ctrl->perm[slot_prev]];
    a.cur = bufs[ctrl->perm[slot_cur]];
    a.out_prev = bufs[ctrl->perm[slot_out_prev]];
    a.out_cur = bufs[ctrl->perm[slot_out_cur]];
    a.sp = sp;
    a.step0 = ctrl->step0 + (unsigned long long)step_offset;
    a.gravity_step = ctrl->gravity_step;
    a.external_gain = ctrl->external_gain;
    a.in_grid = a.owned = a.has_left = a.has_right = 0u;
#pragma unroll
    for (int j = 0; j < P; ++j) {
        const int col = a.x0 + j;
        if (col >= 0 && col < cols) a.in_grid |= 1u << j;
        if (col >= owned_lo && col < owned_hi) a.owned |= 1u << j;
        if (col > 0) a.has_left |= 1u << j;
        if (col + 1 < cols) a.has_right |= 1u << j;
    }
    a.op = op;
    a.status = status;

    // The steady state: every level's row live, inside the grid and with an upper and a
    // lower neighbour (and, fused_row checks, none with special points).
    const int w_begin = max(0, a.R0 - K);
    const int w_end = min(rows, a.R1) + K;
    const int w_lo = max(a.R0 + K + 1, K + 1);  // each level carries a spring from above
    const int w_hi = min(rows, a.R1 + K);
    unsigned recent = 0u;

    FusedRing<K, P> s;
#pragma unroll
    for (int l = 0; l < K; ++l)
#pragma unroll
        for (int q = 0; q < 3; ++q)
#pragma unroll
            for (int j = 0; j < P; ++j) s.row[l][q][j] = make_float2(0.0f, 0.0f);
#pragma unroll
    for (int t = 0; t <= K; ++t)
#pragma unroll
        for (int j = 0; j < P; ++j) s.carried[t][j] = 0.0f;

    bool bad = false;
    int w = w_begin;
#pragma unroll 1
    while (true) {
        fused_row<0, K, P, EXT, VEL>(Ph, s, a, w, w_lo, w_hi, recent, bad);
        if (++w >= w_end) break;
        fused_row<1, K, P, EXT, VEL>(Ph, s, a, w, w_lo, w_hi, recent, bad);
        if (++w >= w_end) break;
        fused_row<2, K, P, EXT, VEL>(Ph, s, a, w, w_lo, w_hi, recent, bad);
        if (++w >= w_end) break;
    }
}

// --- the specification's design: one thread per mass, one step per launch ----------------------
// Each point reads its neighbours and evaluates its four springs from its own side (the
// same bits as sharing them: a spring's scale depends on its squared length only).

// Point i (row r, column c) of a grid whose positions are cur: m = cur[i], d its last
// displacement, `flags` its SPECIAL_* bits and u its user force (read where it has one).
// The next position, before the divergence check.
template <bool EXT>
__device__ __forceinline__ float2 point_step(const Phys& Ph, const float2* __restrict__ cur, int i,
                                             int r, int c, float2 m, float2 d, float gravity_step,
                                             float ext_gain, unsigned long long base,
                                             unsigned char flags, float2 u) {
    float2 e = body<EXT>(Ph, gravity_step, ext_gain, base, i, d);
    if (c > 0) spring_from(Ph, cur[i - 1], m, e);
    if (c + 1 < Ph.cols) spring_from(Ph, cur[i + 1], m, e);
    if (r > 0) spring_from(Ph, cur[i - Ph.cols], m, e);
    if (r + 1 < Ph.rows) spring_from(Ph, cur[i + Ph.cols], m, e);
    if (flags & SPECIAL_FORCED) {
        e.x = __fmaf_rn(Ph.gain, u.x, e.x);
        e.y = __fmaf_rn(Ph.gain, u.y, e.y);
    }
    return (flags & SPECIAL_PINNED) ? m : advance(m, d, e);
}

// The arguments are fused_kernel's for one step (out_prev is the input's cur).
template <bool EXT, bool VEL>
__global__ void __launch_bounds__(SOFTBODY_POINT_BLOCK)
    point_kernel(const Phys phys, float2* const* __restrict__ bufs, const float2* __restrict__ vel,
                 int slot_prev, int slot_cur, int slot_out_prev, int slot_out_cur,
                 const Specials sp, const Control* __restrict__ ctrl, int step_offset, int op,
                 int* status, int unused) {
    const Phys& Ph = phys;
    const int cols = Ph.cols;
    const int i = (int)blockIdx.x * SOFTBODY_POINT_BLOCK + (int)threadIdx.x;
    if (i >= Ph.rows * cols) return;
    if (earlier_op_diverged(status, op)) return;
    const int r = i / cols;
    const int c = i - r * cols;
    const float2* __restrict__ cur = bufs[ctrl->perm[slot_cur]];
    const float2* __restrict__ prev = VEL ? vel : bufs[ctrl->perm[slot_prev]];
    float2* out = bufs[ctrl->perm[slot_out_cur]];
    const unsigned long long step = ctrl->step0 + (unsigned long long)step_offset;
    const float2 m = cur[i];
    const float2 d = displacement<VEL>(Ph, m, prev[i]);
    const unsigned long long base = EXT ? rng_base(Ph.seed, step) : 0ull;
    const unsigned char flags = sp.row_flags[r] ? sp.mask[i] : 0;
    const float2 u = (flags & SPECIAL_FORCED) ? lookup_force(sp.index, sp.force, sp.count, i)
                                              : make_float2(0.0f, 0.0f);
    const float2 n = point_step<EXT>(Ph, cur, i, r, c, m, d, ctrl->gravity_step,
                                     ctrl->external_gain, base, flags, u);
    if (!step_finite(n, m, Ph.velocity_limit)) {
        status[0] = op + 1;
        status[1] = 1;
        return;  // the step is not committed: nothing it wrote is read
    }
    out[i] = n;
}

// --- many grids of one shape, one launch per step for all of them (an Ensemble) ---------------
// Block x steps member b = x / blocks_per_member, one thread per point, with the member's
// own Phys, Control (step0, gravity, random force), MEMBER_* flags, special mask and user
// forces (dense: members x points). Its positions rotate through three slots of `pos`
// ([3][members][points]) by its own step count s: prev in slot s mod 3, cur in s+1, the
// step writes s+2. A frozen member's count stops, so its last finite pair stays where it
// is and nothing writes it again. status[b]: 0 while member b runs, -1 when it was frozen
// before the batch, op + 1 when launch op found a step of it not finite (every thread that
// finds one stores the same value; a thread of the same launch that sees it early writes
// nothing, as the step is not committed anyway).
__global__ void __launch_bounds__(SOFTBODY_POINT_BLOCK)
    ensemble_kernel(const Phys* __restrict__ phys, const Control* __restrict__ ctrl,
                    const unsigned char* __restrict__ member_flags, float2* pos,
                    const float2* __restrict__ vel, const unsigned char* __restrict__ mask,
                    const float2* __restrict__ force, int* status, int members,
                    int blocks_per_member, int op) {
    const int b = (int)blockIdx.x / blocks_per_member;
    const Phys& Ph = phys[b];
    const int cols = Ph.cols;
    const int points = Ph.rows * cols;
    const int i =
        ((int)blockIdx.x - b * blocks_per_member) * SOFTBODY_POINT_BLOCK + (int)threadIdx.x;
    if (i >= points) return;
    if (*(volatile const int*)(status + b) != 0) return;
    const int r = i / cols;
    const int c = i - r * cols;
    const Control& k = ctrl[b];
    const unsigned long long step = k.step0 + (unsigned long long)op;
    const size_t slot = (size_t)members * (size_t)points;
    const size_t at = (size_t)b * (size_t)points;
    const float2* __restrict__ cur = pos + (size_t)((step + 1ull) % 3ull) * slot + at;
    const float2* __restrict__ prev = pos + (size_t)(step % 3ull) * slot + at;
    float2* out = pos + (size_t)((step + 2ull) % 3ull) * slot + at;
    const unsigned char mf = member_flags[b];
    const float2 m = cur[i];
    const float2 d = (op == 0 && (mf & MEMBER_VEL)) ? displacement<true>(Ph, m, vel[at + i])
                                                    : displacement<false>(Ph, m, prev[i]);
    const unsigned char flags = mask[at + i];
    const float2 u = (flags & SPECIAL_FORCED) ? force[at + i] : make_float2(0.0f, 0.0f);
    const float2 n = (mf & MEMBER_EXT)
                         ? point_step<true>(Ph, cur, i, r, c, m, d, k.gravity_step, k.external_gain,
                                            rng_base(Ph.seed, step), flags, u)
                         : point_step<false>(Ph, cur, i, r, c, m, d, k.gravity_step,
                                             k.external_gain, 0ull, flags, u);
    if (!step_finite(n, m, Ph.velocity_limit)) {
        status[b] = op + 1;
        return;
    }
    out[i] = n;
}

// --- all steps of a small grid in one launch ---------------------------------------------------
// One block per tile of TX x TY points (at most one block per multiprocessor, so every
// block is resident and the grid-wide barrier below cannot wait for a block that never
// starts). A pass loads the tile with a halo of K points into shared memory and
// registers, advances it up to K steps there (two block barriers per step: a tile
// double-buffered to need one took more registers and ran slower), writes the tile's
// interior to the next buffer pair, and meets every other block at the grid barrier.
// Pass p reads pair (p == 0 ? in : p odd ? A : B) and writes (p even ? A : B).
// status[0] = 1 when a step diverged, status[1] = the first such step (atomicMin),
// status[2] = 1 when the grid barrier timed out (the host then takes the other path).
// ([[maybe_unused]]: the extended step's module compiles this file without this kernel.)
// E_ACTIVE: inside the grid and not on the tile's outer ring.
[[maybe_unused]] constexpr unsigned int E_ACTIVE = 1u;
[[maybe_unused]] constexpr unsigned int E_INTERIOR = 2u;  // owned: checked and written back
[[maybe_unused]] constexpr unsigned int E_PINNED = 4u;
[[maybe_unused]] constexpr unsigned int E_FORCED = 8u;
[[maybe_unused]] constexpr unsigned int E_LEFT = 16u;  // neighbour exists in the grid
[[maybe_unused]] constexpr unsigned int E_RIGHT = 32u;
[[maybe_unused]] constexpr unsigned int E_UP = 64u;
[[maybe_unused]] constexpr unsigned int E_DOWN = 128u;

// The flags of grid point gi at column x, row y that its step reads: special points,
// and which neighbours exist.
__device__ __forceinline__ unsigned int point_flags(const Specials& sp, int gi, int x, int y,
                                                    int rows, int cols) {
    unsigned int f = 0u;
    const unsigned char m = sp.mask[gi];
    if (m & SPECIAL_PINNED) f |= E_PINNED;
    if (m & SPECIAL_FORCED) f |= E_FORCED;
    if (x > 0) f |= E_LEFT;
    if (x + 1 < cols) f |= E_RIGHT;
    if (y > 0) f |= E_UP;
    if (y + 1 < rows) f |= E_DOWN;
    return f;
}

// One point's step from positions in shared memory: point s of a layout `width` points
// wide (neighbours at s +- 1 and s +- width, where its flags f say they exist), grid
// index gi, position m, previous position q. The operations of point_kernel's step.
template <bool EXT>
__device__ __forceinline__ float2 shared_step(const Phys& Ph, const Control& c, const Specials& sp,
                                              unsigned long long base,
                                              const float2* __restrict__ tile, int s, int width,
                                              int gi, unsigned int f, float2 m, float2 q) {
    const float2 d = displacement<false>(Ph, m, q);
    float2 acc = body<EXT>(Ph, c.gravity_step, c.external_gain, base, gi, d);
    if (f & E_LEFT) spring_from(Ph, tile[s - 1], m, acc);
    if (f & E_RIGHT) spring_from(Ph, tile[s + 1], m, acc);
    if (f & E_UP) spring_from(Ph, tile[s - width], m, acc);
    if (f & E_DOWN) spring_from(Ph, tile[s + width], m, acc);
    if (f & E_FORCED) {
        const float2 u = lookup_force(sp.index, sp.force, sp.count, gi);
        acc.x = __fmaf_rn(Ph.gain, u.x, acc.x);
        acc.y = __fmaf_rn(Ph.gain, u.y, acc.y);
    }
    return advance(m, d, acc);
}

// Every block arrives, the last one releases them; false when the wait timed out.
__device__ bool grid_barrier(unsigned int* bar, unsigned int blocks) {
    __threadfence();  // this thread's writes are visible device-wide before arriving
    __syncthreads();
    __shared__ int ok;
    if (threadIdx.x == 0) {
        volatile unsigned int* generation = bar + 1;
        const unsigned int seen = *generation;
        __threadfence();
        ok = 1;
        if (atomicAdd(bar, 1u) == blocks - 1) {
            atomicExch(bar, 0u);
            __threadfence();
            atomicAdd(bar + 1, 1u);
        } else {
            unsigned int spins = 0;
            while (*generation == seen) {
                if (++spins > SOFTBODY_BARRIER_SPINS) {
                    ok = 0;
                    break;
                }
                __nanosleep(64);
            }
        }
        __threadfence();
    }
    __syncthreads();
    return ok != 0;
}

template <int K, int TX, int TY, int NT, bool EXT>
__global__ void __launch_bounds__(NT)
    resident_kernel(const Phys phys, const float2* in_prev, const float2* in_cur, float2* a_prev,
                    float2* a_cur, float2* b_prev, float2* b_cur, const Specials sp,
                    const Control* __restrict__ ctrl, long long n_steps, int* status,
                    unsigned int* barrier) {
    constexpr int W = TX + 2 * K;
    constexpr int H = TY + 2 * K;
    constexpr int R = W * H;
    constexpr int PER = (R + NT - 1) / NT;
    __shared__ float2 tile[R];
    const Phys& Ph = phys;
    const int rows = Ph.rows;
    const int cols = Ph.cols;
    const int tiles_x = (cols + TX - 1) / TX;
    const int x0 = (int)(blockIdx.x % tiles_x) * TX - K;
    const int y0 = (int)(blockIdx.x / tiles_x) * TY - K;
    const Control c = *ctrl;
    const long long passes = (n_steps + K - 1) / K;

#pragma unroll 1
    for (long long pass = 0; pass < passes; ++pass) {
        const float2* src_prev = pass == 0 ? in_prev : (pass & 1) ? a_prev : b_prev;
        const float2* src_cur = pass == 0 ? in_cur : (pass & 1) ? a_cur : b_cur;
        float2* dst_prev = (pass & 1) ? b_prev : a_prev;
        float2* dst_cur = (pass & 1) ? b_cur : a_cur;
        const int steps = (int)min((long long)K, n_steps - pass * K);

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
                    // Written by other blocks in the last pass: read past L1.
                    p[e] = __ldcg(src_cur + gi);
                    q[e] = __ldcg(src_prev + gi);
                    unsigned int f = 0u;
                    if (lx > 0 && lx < W - 1 && ly > 0 && ly < H - 1) f |= E_ACTIVE;
                    if (lx >= K && lx < K + TX && ly >= K && ly < K + TY) f |= E_INTERIOR;
                    info[e] = f | point_flags(sp, gi, gx, gy, rows, cols);
                }
                tile[s] = p[e];
            }
        }
        __syncthreads();

#pragma unroll 1
        for (int t = 0; t < steps; ++t) {
            const unsigned long long step = c.step0 + (unsigned long long)(pass * K + t);
            const unsigned long long base = EXT ? rng_base(Ph.seed, step) : 0ull;
            bool bad = false;
            float2 np[PER];
#pragma unroll
            for (int e = 0; e < PER; ++e) {
                const unsigned int f = info[e];
                np[e] = p[e];
                if ((f & E_ACTIVE) && !(f & E_PINNED)) {
                    const int s = (int)threadIdx.x + e * NT;
                    const int gi = (y0 + s / W) * cols + (x0 + s % W);
                    np[e] = shared_step<EXT>(Ph, c, sp, base, tile, s, W, gi, f, p[e], q[e]);
                }
                if ((f & E_INTERIOR) && !step_finite(np[e], p[e], Ph.velocity_limit)) bad = true;
            }
            if (bad) {
                status[0] = 1;
                atomicMin(status + 1, (int)min(pass * K + t, (long long)0x7fffffff));
            }
            __syncthreads();  // every neighbour read of step t is done
#pragma unroll
            for (int e = 0; e < PER; ++e) {
                if (info[e] & E_ACTIVE) {
                    q[e] = p[e];
                    p[e] = np[e];
                    tile[(int)threadIdx.x + e * NT] = p[e];
                }
            }
            __syncthreads();  // step t's positions are visible to step t+1
        }

#pragma unroll
        for (int e = 0; e < PER; ++e) {
            if (info[e] & E_INTERIOR) {
                const int s = (int)threadIdx.x + e * NT;
                const int gi = (y0 + s / W) * cols + (x0 + s % W);
                dst_prev[gi] = q[e];
                dst_cur[gi] = p[e];
            }
        }
        // Stop after the pass in which a step diverged; the decision is one read by one
        // thread, so the whole block agrees (a later pass's flag is not yet visible to
        // every block, hence the step bound rather than the flag).
        __shared__ int stop;
        const bool met = grid_barrier(barrier, gridDim.x);
        if (threadIdx.x == 0) {
            if (!met) status[2] = 1;
            stop = !met || __ldcg(status + 1) < (pass + 1) * K || __ldcg(status + 2) != 0;
        }
        __syncthreads();
        if (stop) return;
    }
}

// --- all steps of a tiny grid in one thread-block cluster ---------------------------------------
// Compute capability 9.0 and later: the CB blocks of one cluster (the whole launch) split
// the rows into bands of ceil(rows / CB). A block keeps its band and one halo row above
// and below in shared memory, double-buffered, one thread per point (PER points per
// thread), and writes its edge rows of each step straight into its neighbours' halo rows
// (distributed shared memory). One cluster barrier per step, done by the hardware, and no
// halo recomputed: the grid barrier's atomics and the tiles' halos were what a 64^2 grid
// spent its time on. Needs band * cols <= NT * PER and cols <= MAXC (the host checks).
// status[0] = 1 when a step diverged, status[1] = the first such step; every block then
// stops after that step's barrier and the host replays up to it. The state after the
// last step goes to (a_prev, a_cur).
#if defined(SOFTBODY_EMULATED) || (defined(__CUDA_ARCH__) && __CUDA_ARCH__ >= 900)
#define SOFTBODY_CLUSTERS 1
#else
#define SOFTBODY_CLUSTERS 0
#endif

#if SOFTBODY_CLUSTERS && !defined(SOFTBODY_EMULATED)
__device__ __forceinline__ unsigned int cluster_rank() {
    unsigned int r;
    asm volatile("mov.u32 %0, %%cluster_ctarank;" : "=r"(r));
    return r;
}
// Arrive and wait: release this thread's writes (shared, distributed shared, global) to
// the cluster, acquire everyone's.
__device__ __forceinline__ void cluster_sync() {
    asm volatile(
        "barrier.cluster.arrive.release.aligned;\n\t"
        "barrier.cluster.wait.acquire.aligned;" ::
            : "memory");
}
// The same shared variable in block `rank` of the cluster, as a generic pointer.
template <class T>
__device__ __forceinline__ T* cluster_map(T* p, unsigned int rank) {
    unsigned long long out;
    asm volatile("mapa.u64 %0, %1, %2;" : "=l"(out) : "l"(p), "r"(rank));
    return reinterpret_cast<T*>(out);
}
#define SOFTBODY_CLUSTER_DIMS(cb) __cluster_dims__(cb, 1, 1)
#else
#define SOFTBODY_CLUSTER_DIMS(cb)
#endif

template <int CB, int NT, int PER, int MAXC, bool EXT>
__global__ void SOFTBODY_CLUSTER_DIMS(CB) __launch_bounds__(NT)
    cluster_kernel(const Phys phys, const float2* in_prev, const float2* in_cur, float2* a_prev,
                   float2* a_cur, const Specials sp, const Control* __restrict__ ctrl,
                   long long n_steps, int* status) {
#if SOFTBODY_CLUSTERS
    constexpr int S = NT * PER + 2 * MAXC;  // a half: the band and its two halo rows
    __shared__ float2 tile[2 * S];          // step t reads half t % 2 and writes the other
    __shared__ int bad_step;                // the first diverged step any block saw
    const Phys& Ph = phys;
    const int rows = Ph.rows;
    const int cols = Ph.cols;
    const int rank = (int)cluster_rank();
    const int band = (rows + CB - 1) / CB;
    const int r0 = min(rows, rank * band);
    const int mine = min(rows, r0 + band) - r0;  // this block's rows (0 for spare blocks)
    const int own = mine * cols;
    const bool up_block = mine > 0 && r0 > 0;              // a band above (always full)
    const bool down_block = mine > 0 && r0 + mine < rows;  // a band below
    const Control c = *ctrl;
    if (threadIdx.x == 0) bad_step = 0x7fffffff;

    float2 p[PER];
    float2 q[PER];  // previous position
    unsigned int info[PER];
#pragma unroll
    for (int e = 0; e < PER; ++e) {
        const int s = (int)threadIdx.x + e * NT;
        info[e] = 0u;
        p[e] = make_float2(0.0f, 0.0f);
        q[e] = p[e];
        if (s < own) {
            const int gi = r0 * cols + s;
            const int x = s % cols;
            const int y = r0 + s / cols;
            p[e] = in_cur[gi];
            q[e] = in_prev[gi];
            info[e] = E_ACTIVE | point_flags(sp, gi, x, y, rows, cols);
            tile[cols + s] = p[e];
        }
    }
    for (int x = (int)threadIdx.x; x < cols; x += NT) {
        if (up_block) tile[x] = in_cur[(r0 - 1) * cols + x];
        if (down_block) tile[(mine + 1) * cols + x] = in_cur[(r0 + mine) * cols + x];
    }
    // Every block has started and set bad_step before any block writes into another.
    cluster_sync();

#pragma unroll 1
    for (long long t = 0; t < n_steps; ++t) {
        const float2* __restrict__ now = tile + (t & 1) * S;
        float2* next = tile + ((t + 1) & 1) * S;
        float2* above = up_block ? cluster_map(next, (unsigned int)(rank - 1)) : next;
        float2* below = down_block ? cluster_map(next, (unsigned int)(rank + 1)) : next;
        const unsigned long long step = c.step0 + (unsigned long long)t;
        const unsigned long long base = EXT ? rng_base(Ph.seed, step) : 0ull;
        bool bad = false;
#pragma unroll
        for (int e = 0; e < PER; ++e) {
            const unsigned int f = info[e];
            if (f & E_ACTIVE) {
                const int s = (int)threadIdx.x + e * NT;
                const int li = cols + s;
                const float2 m = p[e];
                float2 n = m;
                if (!(f & E_PINNED)) {
                    const int gi = r0 * cols + s;
                    n = shared_step<EXT>(Ph, c, sp, base, now, li, cols, gi, f, m, q[e]);
                }
                if (!step_finite(n, m, Ph.velocity_limit)) bad = true;
                q[e] = m;
                p[e] = n;
                next[li] = n;
                // The band above is full, so its lower halo row is its row band + 1.
                if (up_block && s < cols) above[(band + 1) * cols + s] = n;
                if (down_block && s >= own - cols) below[s - (own - cols)] = n;
            }
        }
        if (bad) {
            status[0] = 1;
            atomicMin(status + 1, (int)min(t, (long long)0x7fffffff));
            for (int b = 0; b < CB; ++b) atomicMin(cluster_map(&bad_step, (unsigned int)b), (int)t);
        }
        // The other half: the step before read it, and every thread of the cluster has
        // passed the barrier after that step, so one barrier per step suffices.
        cluster_sync();
        if (bad_step <= t) return;  // the host replays the steps before it
    }
#pragma unroll
    for (int e = 0; e < PER; ++e) {
        if (info[e] & E_ACTIVE) {
            const int gi = r0 * cols + (int)threadIdx.x + e * NT;
            a_prev[gi] = q[e];
            a_cur[gi] = p[e];
        }
    }
#else
    __trap();  // the host launches this only on compute capability 9.0 and later
#endif
}

// --- reading the velocity ----------------------------------------------------------------------
// v = (cur - prev) / dt with IEEE-rounded subtraction and division in either mode, so the
// same state reads the same bits as on the CPU.
__global__ void __launch_bounds__(SOFTBODY_VELOCITY_BLOCK)
    velocity_kernel(const float2* __restrict__ prev, const float2* __restrict__ cur,
                    float2* __restrict__ out, int n, float dt) {
    const int i = blockIdx.x * SOFTBODY_VELOCITY_BLOCK + threadIdx.x;
    if (i >= n) return;
    const float2 a = cur[i];
    const float2 b = prev[i];
    out[i] = make_float2(__fdiv_rn(__fsub_rn(a.x, b.x), dt), __fdiv_rn(__fsub_rn(a.y, b.y), dt));
}

// --- the extended step (docs/step-contract.md "Extended step", rust/extended/) ---------------
// Shear and bend springs, tearing, wind with drag, a floor and circles with friction: one
// step per launch, one thread per point, every spring evaluated from the point's own side
// (the same bits as sharing). Only ever compiled with the exact options (the host loads
// it from the parity module also for backend "cuda-fast"), so it is bit-identical to
// rust/extended/: the same correctly rounded operations in the same order, and a
// fused multiply-add (__fmaf_rn) exactly where Rust has step::fma.
#if !defined(SOFTBODY_EXTENDED_BLOCK)
#error "the loader passes the extended step's block size as a -D option"
#endif

// The squared length of the spring from p to q (rust/extended/mod.rs length2).
__device__ __forceinline__ float length2(float2 p, float2 q) {
    return length2(q.x - p.x, q.y - p.y);
}

// rust/extended/point.rs spring(): the pull of the spring to point j (a torn one adds
// fma(0, q-p, e)).
__device__ __forceinline__ void extended_spring(const float2* __restrict__ cur, float2 p, float2& e,
                                                int j, bool intact, float gain,
                                                float neg_gain_rest) {
    const float2 o = cur[j];
    const float s = intact ? family_scale(gain, neg_gain_rest, length2(p, o)) : 0.0f;
    pull(s, o, p, e);
}

// rust/extended/point.rs contact(): the floor, then each circle in order.
__device__ __forceinline__ float2 contact(const Extended& X, float2 p, float2 n) {
    if (n.y < X.floor_y) n = make_float2(__fmaf_rn(X.keep, n.x - p.x, p.x), X.floor_y);
#pragma unroll 1
    for (int k = 0; k < X.circle_count; ++k) {
        const float2 cc = make_float2(X.circles[k][0], X.circles[k][1]);
        const float radius = X.circles[k][2];
        const float r2 = X.circles[k][3];
        if (length2(cc, n) < r2) {
            const float2 m =
                make_float2(__fmaf_rn(X.keep, n.x - p.x, p.x), __fmaf_rn(X.keep, n.y - p.y, p.y));
            const float q2 = length2(cc, m);
            if (q2 >= r2) {
                n = m;
            } else if (q2 > MIN_LENGTH2) {
                const float t = radius * inv_length(q2);
                n = make_float2(__fmaf_rn(m.x - cc.x, t, cc.x), __fmaf_rn(m.y - cc.y, t, cc.y));
            } else {
                n = make_float2(cc.x, cc.y + radius);  // at the centre: straight up
            }
        }
    }
    return n;
}

// rust/extended/point.rs tears(): the broken bits of point i after this step, from the
// step's input.
__device__ __forceinline__ unsigned char tears(const Extended& X, const float2* __restrict__ cur,
                                               const unsigned char* __restrict__ broken, int r,
                                               int c, int i, float2 p, bool shear, bool bend) {
    const int rows = X.rows;
    const int cols = X.cols;
    const unsigned char old = broken[i];
    unsigned char bits = old;
    if (c + 1 < cols && !(old & TORN_RIGHT) && length2(p, cur[i + 1]) > X.tear_d2[0])
        bits |= TORN_RIGHT;
    if (r + 1 < rows && !(old & TORN_DOWN) && length2(p, cur[i + cols]) > X.tear_d2[0])
        bits |= TORN_DOWN;
    if (shear && r + 1 < rows && c + 1 < cols && !(old & TORN_DOWN_RIGHT) &&
        length2(p, cur[i + cols + 1]) > X.tear_d2[1])
        bits |= TORN_DOWN_RIGHT;
    if (shear && r + 1 < rows && c > 0 && !(old & TORN_DOWN_LEFT) &&
        length2(p, cur[i + cols - 1]) > X.tear_d2[1])
        bits |= TORN_DOWN_LEFT;
    if (bend && c + 2 < cols && !(old & TORN_RIGHT2) && length2(p, cur[i + 2]) > X.tear_d2[2])
        bits |= TORN_RIGHT2;
    if (bend && r + 2 < rows && !(old & TORN_DOWN2) && length2(p, cur[i + 2 * cols]) > X.tear_d2[2])
        bits |= TORN_DOWN2;
    return bits;
}

// One step of every point: reads prev (explicit velocities when VEL), cur and the broken
// bits, writes out and broken_out (when tearing). A pinned point keeps cur; a pushed one
// adds its force last (rust/extended/band.rs band(): the same bits as computing it plainly
// and overwriting). Launch `op` of a batch: it writes nothing once an earlier launch of
// the batch diverged; a non-finite new position or velocity sets status[0] = op + 1 (the host then
// does not commit this step, exactly like the CPU).
template <bool EXT, bool VEL>
__global__ void __launch_bounds__(SOFTBODY_EXTENDED_BLOCK)
    extended_kernel(const Extended X, const float2* __restrict__ prev,
                    const float2* __restrict__ cur, float2* __restrict__ out,
                    const unsigned char* __restrict__ broken,
                    unsigned char* __restrict__ broken_out, const Specials sp,
                    unsigned long long step, int op, int* status) {
    static_assert(!SOFTBODY_FAST || (VEL && !VEL), "the extended step is compiled exact only");
    const int rows = X.rows;
    const int cols = X.cols;
    const int i = (int)blockIdx.x * SOFTBODY_EXTENDED_BLOCK + (int)threadIdx.x;
    if (i >= rows * cols) return;
    if (earlier_op_diverged(status, op)) return;
    const int r = i / cols;
    const int c = i - r * cols;
    const bool shear = (X.features & TERM_SHEAR) != 0;
    const bool bend = (X.features & TERM_BEND) != 0;
    const bool tear = (X.features & TERM_TEAR) != 0;
    const float2 p = cur[i];
    const float2 q = prev[i];
    const float2 d = displacement<VEL>(X, p, q);
    float2 e = make_float2(__fmaf_rn(X.neg_drag_gain, d.x, X.wind_x),
                           __fmaf_rn(X.neg_drag_gain, d.y, X.drift_y));
    if (EXT) random_force(X.external_gain, rng_base(X.seed, step), i, e);
    // Intact: nothing tears, or the owner's bit is clear.
#define SOFTBODY_INTACT(j, bit) (!tear || (broken[(j)] & (bit)) == 0)
    const float sg = X.spring_gain;
    const float sgr = X.neg_spring_gain_rest;
    if (c > 0) extended_spring(cur, p, e, i - 1, SOFTBODY_INTACT(i - 1, TORN_RIGHT), sg, sgr);
    if (c + 1 < cols) extended_spring(cur, p, e, i + 1, SOFTBODY_INTACT(i, TORN_RIGHT), sg, sgr);
    if (r > 0) extended_spring(cur, p, e, i - cols, SOFTBODY_INTACT(i - cols, TORN_DOWN), sg, sgr);
    if (r + 1 < rows) extended_spring(cur, p, e, i + cols, SOFTBODY_INTACT(i, TORN_DOWN), sg, sgr);
    if (shear) {
        const float g = X.shear_gain;
        const float ngr = X.neg_shear_gain_rest;
        if (r > 0 && c > 0)
            extended_spring(cur, p, e, i - cols - 1, SOFTBODY_INTACT(i - cols - 1, TORN_DOWN_RIGHT),
                            g, ngr);
        if (r > 0 && c + 1 < cols)
            extended_spring(cur, p, e, i - cols + 1, SOFTBODY_INTACT(i - cols + 1, TORN_DOWN_LEFT),
                            g, ngr);
        if (r + 1 < rows && c > 0)
            extended_spring(cur, p, e, i + cols - 1, SOFTBODY_INTACT(i, TORN_DOWN_LEFT), g, ngr);
        if (r + 1 < rows && c + 1 < cols)
            extended_spring(cur, p, e, i + cols + 1, SOFTBODY_INTACT(i, TORN_DOWN_RIGHT), g, ngr);
    }
    if (bend) {
        const float g = X.bend_gain;
        const float ngr = X.neg_bend_gain_rest;
        if (c > 1) extended_spring(cur, p, e, i - 2, SOFTBODY_INTACT(i - 2, TORN_RIGHT2), g, ngr);
        if (c + 2 < cols)
            extended_spring(cur, p, e, i + 2, SOFTBODY_INTACT(i, TORN_RIGHT2), g, ngr);
        if (r > 1)
            extended_spring(cur, p, e, i - 2 * cols, SOFTBODY_INTACT(i - 2 * cols, TORN_DOWN2), g,
                            ngr);
        if (r + 2 < rows)
            extended_spring(cur, p, e, i + 2 * cols, SOFTBODY_INTACT(i, TORN_DOWN2), g, ngr);
    }
#undef SOFTBODY_INTACT
    const unsigned char flags = sp.mask[i];
    if (flags & SPECIAL_FORCED) {
        const float2 f = lookup_force(sp.index, sp.force, sp.count, i);
        e.x = __fmaf_rn(X.gain, f.x, e.x);
        e.y = __fmaf_rn(X.gain, f.y, e.y);
    }
    float2 n = advance(p, d, e);
    if (X.features & TERM_OBSTACLES) n = contact(X, p, n);
    if (flags & SPECIAL_PINNED) n = p;
    if (!step_finite(n, p, X.velocity_limit)) status[0] = op + 1;
    out[i] = n;
    if (tear) broken_out[i] = tears(X, cur, broken, r, c, i, p, shear, bend);
}

// Prepares a batch (one thread), so no host copy or memset precedes its launches:
// writes the control block and clears `status_words` status words (status[1] starts at
// `first_bad`: the one-launch kernels keep the minimum diverging step there) and
// `barrier_words` words of the grid barrier.
__global__ void set_control(Control* ctrl, const Control value, int* status, int status_words,
                            int first_bad, unsigned int* barrier, int barrier_words) {
    if (threadIdx.x != 0 || blockIdx.x != 0) return;
    *ctrl = value;
    for (int i = 0; i < status_words; ++i) status[i] = i == 1 ? first_bad : 0;
    for (int i = 0; i < barrier_words; ++i) barrier[i] = 0u;
}

}  // namespace softbody
