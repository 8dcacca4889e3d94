#pragma once
// Run-time choice between a portable kernel and an AVX2 + FMA one (GCC / Clang target attributes): the default
// build is SSE2-only (MRF3D_NATIVE off, for portable binaries), so hand-written AVX2 kernels are picked per CPU.
namespace mrf3d {

enum class SimdKernel { kAuto, kPortable, kAvx2 };

// Whether this CPU has AVX2 and FMA (checked once).
bool avx2_fma_supported();

// Whether to run the AVX2 + FMA kernel: kAuto where the CPU has it, kPortable never, kAvx2 always.
// Throws mrf3d::Error for kAvx2 on a CPU without AVX2 or FMA.
bool use_avx2_kernel(SimdKernel kernel);

}  // namespace mrf3d
