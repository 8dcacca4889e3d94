// mrf3d command-line tool. Exit codes: 0 success, 1 runtime error, 2 usage error.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <tbb/global_control.h>

#include <iostream>
#include <memory>
#include <thread>

#include "cli_common.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/retain_freed_memory.h"

namespace mrf3d::cli {

void add_common_options(CLI::App& sub, CommonOptions& common) {
  sub.add_flag("--json", common.json, "Print machine-readable results (JSON) on stdout");
  sub.add_option("--threads", common.threads, "Worker threads (0 = all cores)")->check(CLI::NonNegativeNumber);
  sub.add_option("--seed", common.seed, "Seed of every random choice");
}

CLI::App& command_group(CLI::App& root, const std::string& name, const std::string& description) {
  const std::function<bool(CLI::App*)> named = [&](CLI::App* a) { return a->get_name() == name; };
  const std::vector<CLI::App*> found = root.get_subcommands(named);
  if (!found.empty()) return *found.front();
  CLI::App* group = root.add_subcommand(name, description);
  group->require_subcommand(1);
  return *group;
}

void print_result(const CommonOptions& common, const nlohmann::json& result) {
  if (common.json) {
    std::cout << result.dump(2) << "\n";
    return;
  }
  for (const auto& [key, value] : result.items())
    std::cout << key << ": " << (value.is_string() ? value.get<std::string>() : value.dump()) << "\n";
}

}  // namespace mrf3d::cli

int main(int argc, char** argv) {
  using namespace mrf3d::cli;
  mrf3d::retain_freed_memory();  // no page-fault churn for buffers freed and reallocated per iteration
  spdlog::set_default_logger(spdlog::stderr_color_st("mrf3d"));
  spdlog::set_pattern("mrf3d: %^%l%$: %v");

  CLI::App app{"mrf3d: 3D object search, scene understanding and pose estimation with low-cost depth sensors"};
  app.set_version_flag("--version", std::string("mrf3d ") + MRF3D_VERSION);
  app.require_subcommand(1);
  CommonOptions common;
  Runner run;
  Registration reg{app, common, run};
  // One line per subcommand (apps/cmd_<name>.cpp).
  register_capture(reg);
  register_fuse(reg);
  register_scan(reg);
  register_compare(reg);
  register_gmm(reg);
  register_denoise(reg);
  register_garment(reg);
  register_index(reg);
  register_retrieve(reg);
  register_eval_retrieval(reg);
  register_garment_recognize(reg);
  register_deblur(reg);
  register_eval_restore(reg);
  register_eval_garment(reg);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  std::unique_ptr<tbb::global_control> threads;
  if (common.threads > 0)
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, common.threads);
  try {
    return run ? run() : 2;
  } catch (const mrf3d::UsageError& e) {
    spdlog::error("{}", e.what());
    return 2;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
}
