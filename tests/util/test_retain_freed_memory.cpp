#include <gtest/gtest.h>

#include <vector>

#include "mrf3d/util/retain_freed_memory.h"

namespace mrf3d {
namespace {

// glibc accepts both settings (a threshold above its limit would be refused and leave the churn in place). Under
// AddressSanitizer its own allocator answers mallopt, so only the call is exercised.
TEST(RetainFreedMemory, GlibcAcceptsTheSettings) {
#if defined(__SANITIZE_ADDRESS__)
  retain_freed_memory();
#elif defined(__GLIBC__)
  EXPECT_TRUE(retain_freed_memory());
#else
  EXPECT_FALSE(retain_freed_memory());
#endif
  std::vector<float> big(8 << 20, 1.0f);  // 32 MB: allocation still works either way
  EXPECT_EQ(big.back(), 1.0f);
}

}  // namespace
}  // namespace mrf3d
