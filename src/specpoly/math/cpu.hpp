// CPU state that long-running kernels reset on entry.
#pragma once

namespace specpoly {

// Clears the upper halves of the AVX registers (vzeroupper) when the CPU has AVX. Code compiled
// for plain SSE2 (ours) that runs after AVX code which left them dirty pays a false dependency
// or a state transition on every SSE instruction and on every call into libm's AVX/FMA paths:
// measured 4.6x slower renders in a process that had run Mitsuba 3 (its JIT and Embree leave the
// state dirty). Called at the start of each worker thread of the batch solver and the renderer;
// it changes no value, only timing.
inline void clear_upper_vector_state() {
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
    if (__builtin_cpu_supports("avx")) __asm__ volatile("vzeroupper" ::: "memory");
#endif
}

}  // namespace specpoly
