#include "mrf3d/restore/simd_kernel.h"

#include "mrf3d/util/error.h"

namespace mrf3d {

bool avx2_fma_supported() {
#if defined(__x86_64__)
  static const bool supported = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return supported;
#else
  return false;
#endif
}

bool use_avx2_kernel(SimdKernel kernel) {
  if (kernel == SimdKernel::kPortable) return false;
  if (kernel == SimdKernel::kAvx2 && !avx2_fma_supported())
    throw Error("the AVX2 + FMA kernel was asked for, but this CPU lacks AVX2 or FMA");
  return avx2_fma_supported();
}

}  // namespace mrf3d
