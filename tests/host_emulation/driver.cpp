// Runs the kernels of cuda/softbody.cu on the host (build.sh): every CUDA thread of a
// launch is a fiber on this one OS thread (shim.h says what that emulates), started in
// order and switched at warp shuffles, block barriers and __nanosleep.
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "softbody_host.cu"

uint3_ threadIdx, blockIdx, gridDim, blockDim;

// --- fibers ---------------------------------------------------------------------------------
// emu_switch(save, to): saves the callee-saved registers and the stack pointer in *save,
// continues on the stack `to` (whose top holds what an earlier emu_switch saved there).
extern "C" void emu_switch(void** save, void* to);
asm(R"(
    .text
    .globl emu_switch
    .hidden emu_switch
    .type emu_switch, @function
emu_switch:
    pushq %rbp
    pushq %rbx
    pushq %r12
    pushq %r13
    pushq %r14
    pushq %r15
    movq %rsp, (%rdi)
    movq %rsi, %rsp
    popq %r15
    popq %r14
    popq %r13
    popq %r12
    popq %rbx
    popq %rbp
    ret
    .size emu_switch, .-emu_switch
)");

namespace {
constexpr size_t STACK = 64 * 1024;

struct Barrier {
    int expected = 0;
    int arrived = 0;
    std::vector<int> waiters;
};

struct Fiber {
    void* sp = nullptr;
    uint3_ tid{}, bid{};
    int warp = 0;   // index into warps
    int block = 0;  // index into blocks
    int lane = 0;
    int phase = 0;  // which half of the warp's exchange buffer the next shuffle uses
    bool done = false;
};

struct Warp {
    Barrier bar;
    float buf[2][32];
};

std::vector<char*> stacks;  // reused between launches
std::vector<Fiber> fibers;
std::vector<Warp> warps;
std::vector<Barrier> blocks;
Barrier cluster;  // every thread of the launch
std::deque<int> runq;
struct Slot {
    std::unique_ptr<std::max_align_t[]> mem;
    unsigned size = 0;
};
std::map<std::pair<const void*, unsigned>, Slot> shared;  // (variable, block)
const std::function<void()>* body = nullptr;
void* sched_sp = nullptr;
volatile int cur = -1;  // the fiber running

[[noreturn]] void fail(const char* what) {
    std::fprintf(stderr, "host emulation: %s (thread %u of block %u)\n", what, threadIdx.x,
                 blockIdx.x);
    std::abort();
}

// The memory clobbers: the compiler keeps nothing in registers across a switch.
void switch_to(void** save, void* to) {
    asm volatile("" ::: "memory");
    emu_switch(save, to);
    asm volatile("" ::: "memory");
}

void to_scheduler() {
    switch_to(&fibers[cur].sp, sched_sp);
}

void release(Barrier& b) {
    b.arrived = 0;
    for (int w : b.waiters) runq.push_back(w);
    b.waiters.clear();
}

void arrive(Barrier& b) {
    if (++b.arrived >= b.expected) {
        release(b);
        return;
    }
    b.waiters.push_back((int)cur);
    to_scheduler();
}

void drop(Barrier& b) {
    --b.expected;
    if (b.arrived > 0 && b.arrived >= b.expected) release(b);
}

extern "C" [[noreturn]] void emu_trampoline() {
    (*body)();
    Fiber& f = fibers[cur];
    f.done = true;
    drop(warps[f.warp].bar);
    drop(blocks[f.block]);
    drop(cluster);
    to_scheduler();
    fail("a finished thread was resumed");
}

struct Dims {
    unsigned x, y, z;
};

void run_grid(Dims grid, Dims block, const std::function<void()>& fn) {
    if (grid.y != 1 || grid.z != 1 || block.y != 1 || block.z != 1 || block.x == 0 || grid.x == 0)
        fail("only 1-D launches are emulated");
    const size_t n = (size_t)grid.x * block.x;
    const unsigned wpb = (block.x + 31) / 32;  // warps per block
    while (stacks.size() < n) stacks.push_back(static_cast<char*>(std::malloc(STACK)));
    fibers.assign(n, Fiber{});
    warps.assign((size_t)grid.x * wpb, Warp{});
    blocks.assign(grid.x, Barrier{});
    shared.clear();
    gridDim = {grid.x, 1, 1};
    blockDim = {block.x, 1, 1};
    body = &fn;
    for (size_t i = 0; i < n; ++i) {
        Fiber& f = fibers[i];
        f.bid = {(unsigned)(i / block.x), 0, 0};
        f.tid = {(unsigned)(i % block.x), 0, 0};
        f.warp = (int)(f.bid.x * wpb + f.tid.x / 32);
        f.lane = (int)(f.tid.x % 32);
        f.block = (int)f.bid.x;
        auto* top = reinterpret_cast<uint64_t*>((reinterpret_cast<uintptr_t>(stacks[i]) + STACK) &
                                                ~uintptr_t(15));
        top[-1] = 0;  // the trampoline's return address: it never returns
        top[-2] = reinterpret_cast<uint64_t>(&emu_trampoline);
        for (int r = 3; r <= 8; ++r) top[-r] = 0;  // rbp rbx r12 r13 r14 r15
        f.sp = top - 8;
        runq.push_back((int)i);
    }
    for (size_t i = 0; i < n; ++i) ++warps[fibers[i].warp].bar.expected;
    for (auto& b : blocks) b.expected = (int)block.x;
    cluster = Barrier{};
    cluster.expected = (int)n;
    // $EMU_SCHEDULE_SEED: run the runnable threads in a pseudo-random order instead of
    // first come first served (a kernel whose result depends on the order is racy).
    static const char* seed_text = std::getenv("EMU_SCHEDULE_SEED");
    static uint64_t rng = seed_text ? std::strtoull(seed_text, nullptr, 10) * 2 + 1 : 0;
    size_t finished = 0;
    while (!runq.empty()) {
        if (rng) {
            rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
            std::swap(runq.front(), runq[rng % runq.size()]);
        }
        cur = runq.front();
        runq.pop_front();
        threadIdx = fibers[cur].tid;
        blockIdx = fibers[cur].bid;
        switch_to(&sched_sp, fibers[cur].sp);
        if (fibers[cur].done) ++finished;
    }
    if (finished != n) {
        std::fprintf(stderr, "host emulation: deadlock, %zu of %zu threads finished\n", finished,
                     n);
        std::abort();
    }
    cur = -1;
    shared.clear();
}

template <class... A, size_t... I>
void launch_impl(void (*k)(A...), Dims g, Dims b, void** args, std::index_sequence<I...>) {
    // The arguments are copied once, as a launch does; memory is read as the kernel runs.
    std::tuple<std::decay_t<A>...> vals{*static_cast<std::decay_t<A>*>(args[I])...};
    run_grid(g, b, [&] { std::apply(k, vals); });
}

template <class... A>
void launch(void (*k)(A...), Dims g, Dims b, void** args) {
    launch_impl(k, g, b, args, std::index_sequence_for<A...>{});
}

template <class... A>
std::vector<int> arg_sizes(void (*)(A...)) {
    return {(int)sizeof(std::decay_t<A>)...};
}

struct Entry {
    std::function<void(Dims, Dims, void**)> run;
    std::vector<int> sizes;
};

#define E(name, ...)                                                              \
    {name, Entry{[](Dims g, Dims b, void** a) { launch(&__VA_ARGS__, g, b, a); }, \
                 arg_sizes(&__VA_ARGS__)}},
const std::map<std::string, Entry> kernels = {
#include "kernels.inc"
};
#undef E
}  // namespace

// --- the scheduler's side of the built-ins (shim.h) -----------------------------------------
float emu_shfl(unsigned mask, float v, int delta, int up) {
    if (mask != 0xffffffffu) fail("a shuffle with a partial mask");
    Fiber& f = fibers[cur];
    Warp& w = warps[f.warp];
    const int lane = f.lane;
    const int phase = f.phase;
    // Every lane of the mask must take part (CUDA leaves it undefined otherwise).
    if (w.bar.expected != 32) fail("a shuffle in a warp some of whose lanes exited");
    w.buf[phase][lane] = v;
    arrive(w.bar);
    const int src = up ? lane - delta : lane + delta;
    f.phase ^= 1;
    return (src < 0 || src >= 32) ? v : w.buf[phase][src];
}

void emu_syncthreads() {
    arrive(blocks[fibers[cur].block]);
}

void emu_yield() {
    runq.push_back((int)cur);
    to_scheduler();
}

static void* shared_of(const void* key, unsigned size, unsigned block) {
    Slot& slot = shared[{key, block}];
    if (!slot.mem) {
        const size_t words = (size + sizeof(std::max_align_t) - 1) / sizeof(std::max_align_t);
        slot.mem.reset(new std::max_align_t[words]);
        slot.size = size;
        std::memset(slot.mem.get(), 0xff, words * sizeof(std::max_align_t));  // NaN: unset
    }
    return slot.mem.get();
}

void* emu_shared_block(const void* key, unsigned size) {
    return shared_of(key, size, blockIdx.x);
}

void emu_cluster_sync() {
    arrive(cluster);
}

void* emu_cluster_map(const void* p, unsigned rank) {
    if (rank >= gridDim.x) fail("a cluster rank past the launch");
    const char* c = static_cast<const char*>(p);
    for (auto& [k, slot] : shared) {
        const char* base = reinterpret_cast<const char*>(slot.mem.get());
        if (k.second == blockIdx.x && c >= base && c < base + slot.size)
            return static_cast<char*>(shared_of(k.first, slot.size, rank)) + (c - base);
    }
    fail("cluster_map of an address outside this block's shared memory");
}

// --- what fake/cupy calls -------------------------------------------------------------------
// The kernel's argument sizes (at most max of them); -1 when this library lacks it.
extern "C" __attribute__((visibility("default"))) int emu_arg_sizes(const char* name, int* out,
                                                                    int max) {
    auto it = kernels.find(name);
    if (it == kernels.end()) return -1;
    const auto& s = it->second.sizes;
    for (size_t i = 0; i < s.size() && (int)i < max; ++i) out[i] = s[i];
    return (int)s.size();
}

// Runs one launch; args[i] points at the bytes of argument i (as cuLaunchKernel's).
extern "C" __attribute__((visibility("default"))) int emu_launch(const char* name, unsigned gx,
                                                                 unsigned gy, unsigned gz,
                                                                 unsigned bx, unsigned by,
                                                                 unsigned bz, void** args) {
    auto it = kernels.find(name);
    if (it == kernels.end()) return -1;
    it->second.run(Dims{gx, gy, gz}, Dims{bx, by, bz}, args);
    return 0;
}
