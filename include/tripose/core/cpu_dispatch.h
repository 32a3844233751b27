// Runtime CPU dispatch for a few hot numeric kernels (the per-frame RANSAC
// and triangulation of the paper method). TRIPOSE_HOT_KERNEL before a
// function definition makes GCC compile it twice, for x86-64-v3 (AVX2, FMA)
// and for the baseline, and pick one when the program loads (an ifunc), so
// the binary still runs on any x86-64. Elsewhere it expands to nothing.
// The two versions may round differently (FMA contraction), so results can
// differ in the last bits between machines; never bit-exactly between CPUs.
#pragma once

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && \
    !defined(TRIPOSE_NO_CPU_DISPATCH)
#define TRIPOSE_HOT_KERNEL __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define TRIPOSE_HOT_KERNEL
#endif
