#pragma once
// Where tests find their inputs, and a helper to run the mrf3d CLI.
#include <filesystem>
#include <string>
#include <vector>

namespace mrf3d::test {

std::filesystem::path shared_data();  // $MRF3D_DATA (default ../shared/data beside the repository)
std::filesystem::path repo_root();    // $MRF3D_REPO, the source tree (embedded data under data/)
// An empty folder under the system temp dir, removed when the test process exits (MRF3D_KEEP_TEST_FILES=1 keeps it).
std::filesystem::path fresh_temp_dir(const std::string& name);

struct CliResult {
  int exit_code;    // process exit status
  std::string out;  // stdout
  std::string err;  // stderr
};
// Runs build/mrf3d ($MRF3D_CLI) with args; never throws on a non-zero exit.
CliResult run_cli(const std::vector<std::string>& args);

// The whole file as bytes ("" if it cannot be read).
std::string slurp(const std::filesystem::path& p);

}  // namespace mrf3d::test
