#pragma once
// SISI features on disk (`mrf3d index build --feature-cache DIR`): one shape's keypoints and descriptors, so that
// an index can be rebuilt with other forest settings — or with more training scans — without describing the same
// meshes and scans again (the features are ~90 % of a build). A versioned, checksummed container (binary_file.h),
// format "mrf3d.sisi-features" v1; every SisiFeatures field round-trips bit for bit.
#include <filesystem>

#include "mrf3d/retrieval/compute_sisi_features.h"

namespace mrf3d {

// Writes `features` to `path` atomically (temporary + rename). Throws mrf3d::Error if it cannot be written.
void write_sisi_features(const std::filesystem::path& path, const SisiFeatures& features);

// Reads a file written by write_sisi_features. Throws mrf3d::InputError naming the file and the problem for a
// missing, truncated, corrupted or other-version file, or arrays whose sizes disagree.
SisiFeatures read_sisi_features(const std::filesystem::path& path);

}  // namespace mrf3d
