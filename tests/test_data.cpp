#include "test_data.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <mutex>
#include <sstream>

namespace mrf3d::test {
namespace fs = std::filesystem;

namespace {
fs::path env_path(const char* name, const fs::path& fallback) {
  const char* v = std::getenv(name);
  return v && *v ? fs::path(v) : fallback;
}
std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}
}  // namespace

fs::path repo_root() { return env_path("MRF3D_REPO", MRF3D_TEST_REPO); }
fs::path shared_data() { return env_path("MRF3D_DATA", repo_root() / ".." / "shared" / "data"); }

namespace {
// Every folder fresh_temp_dir made in this process, removed when the process ends (a test binary's statics die
// after the last test), so repeated runs do not pile up folders under /tmp. MRF3D_KEEP_TEST_FILES=1 keeps them for
// a look after a failure.
class TempDirRegistry {
 public:
  void add(const fs::path& d) {
    std::lock_guard lock(mutex_);
    dirs_.push_back(d);
  }
  ~TempDirRegistry() {
    const char* keep = std::getenv("MRF3D_KEEP_TEST_FILES");
    if (keep && *keep && std::string(keep) != "0") return;
    for (const auto& d : dirs_) {
      std::error_code ec;  // best effort: a folder already gone or busy is not a test failure
      fs::remove_all(d, ec);
    }
  }

 private:
  std::mutex mutex_;
  std::vector<fs::path> dirs_;
};
TempDirRegistry& temp_dirs() {
  static TempDirRegistry registry;
  return registry;
}
}  // namespace

fs::path fresh_temp_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("mrf3d_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  temp_dirs().add(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

CliResult run_cli(const std::vector<std::string>& args) {
  const char* cli = std::getenv("MRF3D_CLI");
  if (!cli || !*cli) cli = MRF3D_TEST_CLI;
  const fs::path dir = fresh_temp_dir("cli_io");
  std::string cmd = quote(cli);
  for (const auto& a : args) cmd += " " + quote(a);
  cmd += " >" + quote((dir / "out").string()) + " 2>" + quote((dir / "err").string()) + " </dev/null";
  const int status = std::system(cmd.c_str());
  CliResult r{WIFEXITED(status) ? WEXITSTATUS(status) : 128, slurp(dir / "out"), slurp(dir / "err")};
  fs::remove_all(dir);
  return r;
}

}  // namespace mrf3d::test
