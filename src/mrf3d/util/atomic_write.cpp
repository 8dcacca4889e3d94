#include "mrf3d/util/atomic_write.h"

#include <unistd.h>

#include <atomic>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {
namespace fs = std::filesystem;

namespace {
fs::path temporary_sibling(const fs::path& path) {
  static std::atomic<unsigned> counter{0};
  fs::path p = path;
  if (p.filename().empty()) p = p.parent_path();
  std::string name =
      "." + p.filename().string() + ".tmp" + std::to_string(::getpid()) + "_" + std::to_string(counter.fetch_add(1));
  return p.parent_path() / name;
}
void ensure_parent(const fs::path& path) {
  fs::path parent = path.parent_path();
  if (!parent.empty() && !fs::is_directory(parent))
    throw Error(path.string() + ": output folder " + parent.string() + " does not exist");
}
}  // namespace

void write_file_atomically(const fs::path& path, const std::function<void(const fs::path&)>& write) {
  ensure_parent(path);
  const fs::path tmp = temporary_sibling(path);
  try {
    write(tmp);
    fs::rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
}

void write_directory_atomically(const fs::path& dir, const std::function<void(const fs::path&)>& write) {
  ensure_parent(dir);
  const fs::path tmp = temporary_sibling(dir);
  std::error_code ec;
  try {
    fs::create_directory(tmp);
    write(tmp);
    if (fs::exists(dir)) {
      const fs::path old = temporary_sibling(dir);
      fs::rename(dir, old);
      fs::rename(tmp, dir);
      fs::remove_all(old, ec);
    } else {
      fs::rename(tmp, dir);
    }
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
}

}  // namespace mrf3d
