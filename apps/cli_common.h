#pragma once
// Shared plumbing of the mrf3d subcommands: common options, the command registry, JSON output.
#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d::cli {

// Options every subcommand takes.
struct CommonOptions {
  bool json = false;       // print machine-readable results on stdout
  int threads = 0;         // worker threads, 0 = all cores
  std::uint64_t seed = 0;  // seed of every random choice
};

// Adds --json, --threads, --seed to a subcommand.
void add_common_options(CLI::App& sub, CommonOptions& common);

// A subcommand registers itself with the root app and sets `run` to its body when chosen.
using Runner = std::function<int()>;
struct Registration {
  CLI::App& root;         // the mrf3d app
  CommonOptions& common;  // filled by the parser
  Runner& run;            // set by the chosen subcommand's callback
};

// Runs f(); an mrf3d::Error that does not already name its input (not an InputError) is re-thrown prefixed with
// `source`, so that every failure message says which file it is about.
template <class F>
auto naming_input(const std::string& source, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const mrf3d::InputError&) {
    throw;
  } catch (const mrf3d::Error& e) {
    throw mrf3d::InputError(source, "", e.what());
  }
}

// The group subcommand `name` of root (e.g. "eval", "garment", "index"), created on first use with `description`;
// commands of several files hang their subcommands under one group.
CLI::App& command_group(CLI::App& root, const std::string& name, const std::string& description);

// Prints `result` as JSON (when --json) or as "key: value" lines.
void print_result(const CommonOptions& common, const nlohmann::json& result);

// One function per subcommand, each defined in apps/cmd_<name>.cpp.
void register_capture(Registration r);
void register_fuse(Registration r);
void register_scan(Registration r);
void register_compare(Registration r);
void register_gmm(Registration r);
void register_denoise(Registration r);
void register_garment(Registration r);
void register_index(Registration r);
void register_retrieve(Registration r);
void register_eval_retrieval(Registration r);
void register_garment_recognize(Registration r);
void register_deblur(Registration r);
void register_eval_restore(Registration r);
void register_eval_garment(Registration r);

}  // namespace mrf3d::cli
