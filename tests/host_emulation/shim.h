// Host stand-ins for the CUDA built-ins cuda/softbody.cu uses (tests/host_emulation/).
//
// Every CUDA thread of a launch is a fiber (its own stack, switched by a few lines of
// x86-64 assembly in driver.cpp) on one OS thread, scheduled cooperatively: a thread
// runs until it waits (a warp shuffle, __syncthreads, __nanosleep) or returns. So warp
// shuffles exchange the values of the 32 lanes at the point where all of them arrived,
// __syncthreads waits for every thread of the block that has not exited, __shared__
// variables exist once per block (build.sh rewrites their declarations into
// emu_shared<>() calls), every block of a launch runs concurrently (the resident
// kernel's grid barrier spins in __nanosleep, which lets the others run; a launch is one
// thread-block cluster, its barrier a barrier of every thread), and atomics
// are plain read-modify-writes (nothing runs between a fiber's yields). Races between
// threads, memory ordering and timing are not emulated.
#include <cmath>
#include <cstdint>
#include <cstring>
#define __device__
#define __global__
#define __forceinline__ inline
#define __restrict__
#define __launch_bounds__(x)
struct float2 {
    float x, y;
};
inline float2 make_float2(float x, float y) {
    float2 r;
    r.x = x;
    r.y = y;
    return r;
}
inline float __fmaf_rn(float a, float b, float c) {
    return std::fmaf(a, b, c);
}
inline unsigned int __float_as_uint(float f) {
    unsigned int u;
    std::memcpy(&u, &f, 4);
    return u;
}
inline float __uint_as_float(unsigned int u) {
    float f;
    std::memcpy(&f, &u, 4);
    return f;
}
inline float __fdiv_rn(float a, float b) {
    return a / b;
}
inline float __fsub_rn(float a, float b) {
    return a - b;
}
inline float rsqrtf(float x) {
    return 1.0f / std::sqrt(x);
}  // fast mode only: not the GPU's
template <class T>
inline T __ldcg(const T* p) {
    return *p;
}
struct uint3_ {
    unsigned int x, y, z;
};
// Set by the scheduler before it resumes a fiber (external linkage and opaque yields,
// so the compiler cannot keep a stale copy across a switch).
extern uint3_ threadIdx, blockIdx, gridDim, blockDim;
// The scheduler's side (driver.cpp).
float emu_shfl(unsigned mask, float v, int src_lane_delta, int up);
void emu_syncthreads();
void emu_yield();
void* emu_shared_block(const void* key, unsigned size);  // this block's copy of a variable
void emu_cluster_sync();
void* emu_cluster_map(const void* p, unsigned rank);  // block rank's copy of *p's variable
#define SOFTBODY_EMULATED 1
inline unsigned int cluster_rank() {
    return blockIdx.x;
}
inline void cluster_sync() {
    emu_cluster_sync();
}
template <class T>
inline T* cluster_map(T* p, unsigned rank) {
    return static_cast<T*>(emu_cluster_map(p, rank));
}
inline void __trap() {
    __builtin_trap();
}
inline float __shfl_down_sync(unsigned m, float v, int d) {
    return emu_shfl(m, v, d, 0);
}
inline float __shfl_up_sync(unsigned m, float v, int d) {
    return emu_shfl(m, v, d, 1);
}
inline void __syncthreads() {
    emu_syncthreads();
}
inline void __threadfence() {}
inline void __nanosleep(unsigned) {
    emu_yield();
}
inline unsigned int atomicAdd(unsigned int* p, unsigned int v) {
    unsigned o = *p;
    *p += v;
    return o;
}
inline unsigned int atomicExch(unsigned int* p, unsigned int v) {
    unsigned o = *p;
    *p = v;
    return o;
}
inline int atomicMin(int* p, int v) {
    int o = *p;
    if (v < o) *p = v;
    return o;
}
template <class T, int Line>
inline T& emu_shared() {
    static char key;  // one per declaration and type
    return *static_cast<T*>(emu_shared_block(&key, sizeof(T)));
}
template <class T>
inline T min(T a, T b) {
    return a < b ? a : b;
}
template <class T>
inline T max(T a, T b) {
    return a > b ? a : b;
}
