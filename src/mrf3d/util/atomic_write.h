#pragma once
// Atomic outputs: a file or folder appears complete under its final name, or not at all.
#include <filesystem>
#include <functional>

namespace mrf3d {

// Calls write(tmp) with a temporary path beside `path`, then renames tmp to path.
// If write throws, the temporary is removed and the exception propagates; `path` is untouched.
void write_file_atomically(const std::filesystem::path& path,
                           const std::function<void(const std::filesystem::path& tmp)>& write);

// Same for a folder: write(tmp_dir) fills a fresh temporary folder beside `dir`, which then replaces `dir`.
void write_directory_atomically(const std::filesystem::path& dir,
                                const std::function<void(const std::filesystem::path& tmp_dir)>& write);

}  // namespace mrf3d
