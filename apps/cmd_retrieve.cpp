// mrf3d retrieve: rank the database models of an RTF index for one query (a scan mesh or a point cloud).
#include <chrono>
#include <iomanip>
#include <iostream>

#include "cli_common.h"
#include "mrf3d/retrieval/rtf_index.h"
#include "retrieval_common.h"

namespace mrf3d::cli {

void register_retrieve(Registration r) {
  struct Args {
    std::string index, query;
    int top = 10;
    double lambda = -1;
    double unary_floor = -1;
    PairwiseSearchArgs pairwise;
  };
  auto args = std::make_shared<Args>();
  CLI::App* sub = r.root.add_subcommand("retrieve", "Retrieve the database models most similar to a query shape");
  sub->add_option("--index", args->index, "Index file (mrf3d index build)")->required();
  sub->add_option("query", args->query, "Query: mesh (.ply .obj .off .stl) or point cloud (.pcd, .ply)")->required();
  sub->add_option("--top", args->top, "Results to list")->check(CLI::Range(1, 1000000));
  sub->add_option("--lambda", args->lambda, "λ (default: the index's; 1 = unary only)")->check(CLI::Range(0.001, 1.0));
  sub->add_option("--unary-floor", args->unary_floor,
                  "ε of the unary's log(1 + μ/ε) (default: the index's; 0 = plain μ)")
      ->check(CLI::Range(0.0, 1.0));
  args->pairwise.add_options(*sub);
  add_common_options(*sub, r.common);
  sub->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      RtfIndex index = RtfIndex::load(args->index);
      if (args->unary_floor >= 0) index.set_unary_floor(args->unary_floor);
      args->pairwise.apply(index);
      const QueryShape q =
          read_query_shape(args->query, sisi_options_from_metadata(index.metadata(), args->index), common.seed);
      const auto t0 = std::chrono::steady_clock::now();
      RtfSearchStats stats;
      const auto hits = naming_input(args->query, [&] {
        return index.search(q.features.descriptors, q.features.positions, args->top, args->lambda, &stats);
      });
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      nlohmann::json results = nlohmann::json::array();
      for (std::size_t i = 0; i < hits.size(); ++i)
        results.push_back({{"rank", i + 1},
                           {"model", index.model_name(hits[i].model)},
                           {"category", index.model_category(hits[i].model)},
                           {"score", hits[i].score}});
      if (common.json) {
        print_result(common, {{"query", args->query},
                              {"keypoints", q.features.descriptors.rows()},
                              {"feature_seconds", q.feature_seconds},
                              {"search_seconds", secs},
                              {"results", results}});
      } else {
        std::cout << args->query << ": " << q.features.descriptors.rows() << " keypoints, features "
                  << std::setprecision(3) << q.feature_seconds << " s, search " << secs << " s\n";
        for (const auto& h : results)
          std::cout << std::setw(4) << h["rank"].get<int>() << "  " << std::left << std::setw(18)
                    << h["category"].get<std::string>() << std::setw(16) << h["model"].get<std::string>() << std::right
                    << std::setprecision(5) << h["score"].get<double>() << "\n";
      }
      return 0;
    };
  });
}

}  // namespace mrf3d::cli
