#pragma once
// The on-disk layout of a retrieval database or query set: DIR/<category>/<shape file>, one folder per category.
#include <filesystem>
#include <string>
#include <vector>

namespace mrf3d {

// One shape file of a category folder.
struct CategoryFile {
  std::string category;        // the folder's name
  std::filesystem::path path;  // the file
};

// Lists DIR/<category>/<file> for files whose extension is in `extensions` (lower-case, with the dot, compared
// case-insensitively); other files and loose files in DIR are ignored. Sorted by category, then file name, so the
// order (and every model id) is reproducible.
// Inputs: dir, extensions, min_per_category (a category with fewer matching files is an error; 1 for query sets,
//   2 for a database so that every model has a relevant neighbour).
// Throws InputError(dir, "", …) if dir is not a folder or holds no matching file, InputError(dir/category, "", …)
// for a category with fewer than min_per_category files.
std::vector<CategoryFile> list_category_folders(const std::filesystem::path& dir,
                                                const std::vector<std::string>& extensions, int min_per_category);

}  // namespace mrf3d
