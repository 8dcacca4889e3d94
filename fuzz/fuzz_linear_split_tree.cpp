// libFuzzer target: LinearSplitTree::read over arbitrary bytes, as a payload in either split-row layout (the
// trees inside forest, RTF and EPLL index files), must return a valid tree or throw mrf3d::Error, never crash.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "mrf3d/core/linear_split_tree.h"
#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using Layout = mrf3d::LinearSplitTree::SplitRowLayout;
  for (const Layout layout : {Layout::kCompactSplitRows, Layout::kDenseSplitRows}) {
    try {
      mrf3d::BinaryReader in(std::span<const std::uint8_t>(data, size), "fuzz.tree");
      const mrf3d::LinearSplitTree tree = mrf3d::LinearSplitTree::read(in, "", layout);
      // A tree that reads back routes any input to one of its leaves (huge leaf-only dimensions skipped).
      if (tree.dim() > 4096) continue;
      const std::vector<float> x(static_cast<std::size_t>(tree.dim()), 0.5f);
      if (tree.leaf_index(x) >= tree.num_leaves()) __builtin_trap();
    } catch (const mrf3d::Error&) {
    }
  }
  return 0;
}
