#include "mrf3d/retrieval/list_category_folders.h"

#include <algorithm>
#include <cctype>
#include <map>

#include "mrf3d/util/error.h"

namespace mrf3d {

std::vector<CategoryFile> list_category_folders(const std::filesystem::path& dir,
                                                const std::vector<std::string>& extensions, int min_per_category) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(dir.string(), "", "not a folder");
  std::map<std::string, std::vector<fs::path>> by_category;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_directory()) continue;
    auto& files = by_category[entry.path().filename().string()];
    for (const auto& f : fs::directory_iterator(entry.path())) {
      if (!f.is_regular_file()) continue;
      std::string ext = f.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
      if (std::find(extensions.begin(), extensions.end(), ext) != extensions.end()) files.push_back(f.path());
    }
  }
  std::vector<CategoryFile> out;
  for (auto& [category, files] : by_category) {
    if (files.empty()) continue;  // e.g. a stray folder without shapes
    if (static_cast<int>(files.size()) < min_per_category)
      throw InputError((dir / category).string(), "",
                       "category has " + std::to_string(files.size()) + " shape file(s); at least " +
                           std::to_string(min_per_category) + " needed");
    std::sort(files.begin(), files.end());
    for (auto& f : files) out.push_back({category, f});
  }
  if (out.empty()) {
    std::string list;
    for (const auto& e : extensions) list += (list.empty() ? "" : " ") + e;
    throw InputError(dir.string(), "", "no shape files (expected one folder per category holding " + list + " files)");
  }
  return out;
}

}  // namespace mrf3d
