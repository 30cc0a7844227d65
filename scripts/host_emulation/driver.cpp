// Runs extended_kernel for every thread of a launch, one after another (run.sh).
#include "softbody.cu"
using namespace softbody;
extern "C" void run_ext(int ext, int vel, const void* X, const float2* prev, const float2* cur,
                        float2* out, const unsigned char* broken, unsigned char* broken_out,
                        const void* sp, unsigned long long step, int op, int* status, int nblocks) {
    Extended x; std::memcpy(&x, X, sizeof x);
    Specials s; std::memcpy(&s, sp, sizeof s);
    for (int b = 0; b < nblocks; ++b) {
        for (int t = 0; t < SOFTBODY_EXTENDED_BLOCK; ++t) {
            blockIdx.x = b; threadIdx.x = t;
            if (ext && vel) extended_kernel<true, true>(x, prev, cur, out, broken, broken_out, s, step, op, status);
            else if (ext) extended_kernel<true, false>(x, prev, cur, out, broken, broken_out, s, step, op, status);
            else if (vel) extended_kernel<false, true>(x, prev, cur, out, broken, broken_out, s, step, op, status);
            else extended_kernel<false, false>(x, prev, cur, out, broken, broken_out, s, step, op, status);
        }
    }
}
extern "C" int ext_size() { return sizeof(Extended); }
extern "C" int sp_size() { return sizeof(Specials); }
