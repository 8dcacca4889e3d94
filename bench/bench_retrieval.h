#pragma once
// The retrieval query-feature benchmark: SISI features of every query of a benchmark folder (DIR/<category>/<file>)
// with the settings an RTF index was built with, timed per query (wall and process CPU, best and mean of `reps`),
// and a 64-bit hash of each query's features (every array, bit for bit) so that two binaries' features can be
// compared for identity.
#include <cstdint>
#include <string>

namespace mrf3d::bench {

struct RetrievalBenchOptions {
  std::string index;       // RTF index (its metadata holds the SISI settings)
  std::string queries;     // query folder, one sub-folder per category
  int reps = 3;            // timing repetitions per query
  int threads = 0;         // worker threads (0 = all cores)
  std::uint64_t seed = 0;  // as `eval retrieval --seed`: query q gets derive_rng(seed, q)()
  bool json = false;       // print one JSON object
};

// Runs the benchmark and prints its figures to stdout. Returns the process exit code.
int run_retrieval_bench(const RetrievalBenchOptions& options);

}  // namespace mrf3d::bench
