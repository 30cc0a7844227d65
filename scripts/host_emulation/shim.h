// Host stand-ins for the CUDA built-ins cuda/softbody.cu uses (scripts/host_emulation/run.sh).
#include <cmath>
#include <cstring>
#include <cstdint>
#define __device__
#define __global__
#define __forceinline__ inline
#define __restrict__
#define __launch_bounds__(x)
#define __shared__ static
struct float2 { float x, y; };
inline float2 make_float2(float x, float y) { float2 r; r.x = x; r.y = y; return r; }
inline float __fmaf_rn(float a, float b, float c) { return std::fmaf(a, b, c); }
inline unsigned int __float_as_uint(float f) { unsigned int u; std::memcpy(&u, &f, 4); return u; }
inline float __uint_as_float(unsigned int u) { float f; std::memcpy(&f, &u, 4); return f; }
inline float __fdiv_rn(float a, float b) { return a / b; }
inline float __fsub_rn(float a, float b) { return a - b; }
template <class T> inline T __ldcg(const T* p) { return *p; }
inline float __shfl_down_sync(unsigned, float v, int) { return v; }
inline float __shfl_up_sync(unsigned, float v, int) { return v; }
inline void __syncthreads() {}
inline void __threadfence() {}
inline void __nanosleep(unsigned) {}
inline unsigned int atomicAdd(unsigned int* p, unsigned int v) { unsigned o = *p; *p += v; return o; }
inline unsigned int atomicExch(unsigned int* p, unsigned int v) { unsigned o = *p; *p = v; return o; }
inline int atomicMin(int* p, int v) { int o = *p; if (v < o) *p = v; return o; }
struct uint3_ { unsigned int x, y, z; };
static uint3_ threadIdx, blockIdx, gridDim, blockDim;
template <class T> inline T min(T a, T b) { return a < b ? a : b; }
template <class T> inline T max(T a, T b) { return a > b ? a : b; }
