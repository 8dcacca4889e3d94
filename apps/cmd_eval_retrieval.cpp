// mrf3d eval retrieval: MeanAP, NDCG (seed §2.6) and query time per method over a query set, one folder per
// category; precision–recall curves as CSV and PNG.
#include <algorithm>
#include <chrono>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <numeric>
#include <sstream>

#include "cli_common.h"
#include "mrf3d/core/retrieval_metrics.h"
#include "mrf3d/retrieval/list_category_folders.h"
#include "mrf3d/retrieval/rtf_index.h"
#include "mrf3d/retrieval/shape_google_index.h"
#include "mrf3d/retrieval/shape_index.h"
#include "mrf3d/util/atomic_write.h"
#include "mrf3d/util/progress_bar.h"
#include "mrf3d/util/write_line_plot.h"
#include "retrieval_common.h"

namespace mrf3d::cli {

namespace {

// One method of the evaluation table: a score for every database model, in the RTF index's model order (higher =
// more similar), for one query.
using ScoreFunction = std::function<std::vector<double>(const QueryShape& query, const std::string& source)>;

// Summed over the queries: RtfIndex::search's own split of an rtf method's time.
struct RtfTimes {
  double unary = 0, pairwise = 0;
};

struct EvalMethod {
  std::string name;               // as on the command line
  ScoreFunction score;            // the ranking function
  std::shared_ptr<RtfTimes> rtf;  // rtf methods: their time split (null for the baselines)
};

std::vector<double> hits_to_scores(const std::vector<RetrievalHit>& hits, int num_models) {
  // Full ranking: turn ranks into decreasing scores so rank order is kept exactly (scores of the re-ranked and the
  // unary-ordered parts are not on one scale).
  std::vector<double> s(static_cast<std::size_t>(num_models), -1.0);
  for (std::size_t r = 0; r < hits.size(); ++r)
    s[static_cast<std::size_t>(hits[r].model)] = static_cast<double>(hits.size() - r);
  return s;
}

// The methods table. rtf and rtf-unary come from the index itself; the baselines (issue 4 item 5) are read from
// <IDX>.<method>, written beside the index by `mrf3d index build --baselines`, and their scores re-ordered to the
// RTF index's models (matched by category and file name). shape-google scores the query's SISI features (the same
// ones RTF gets), multiview-depth renders the query mesh / cloud itself (its query time includes that).
EvalMethod make_method(const std::string& name, const RtfIndex& index, const std::string& index_path, double rtf_lambda,
                       std::uint64_t seed) {
  const int N = index.num_models();
  if (name == "rtf" || name == "rtf-unary") {
    const double lambda = name == "rtf" ? rtf_lambda : 1.0;
    auto times = std::make_shared<RtfTimes>();
    return {name,
            [&index, lambda, N, times](const QueryShape& q, const std::string& source) {
              return naming_input(source, [&] {
                RtfSearchStats stats;
                auto hits = index.search(q.features.descriptors, q.features.positions, N, lambda, &stats);
                times->unary += stats.unary_seconds;
                times->pairwise += stats.pairwise_seconds;
                return hits_to_scores(hits, N);
              });
            },
            times};
  }
  if (name == "shape-google" || name == "multiview-depth") {
    const std::string path = index_path + "." + name;
    if (!std::filesystem::exists(path))
      throw InputError(
          path, "", "no " + name + " index beside " + index_path + " (build it with `mrf3d index build --baselines`)");
    std::shared_ptr<const ShapeIndex> baseline = read_shape_index(path);
    // Baseline model i → RTF model order[i].
    std::map<std::pair<std::string, std::string>, int> rtf_id;
    for (int n = 0; n < N; ++n) rtf_id[{index.model_category(n), index.model_name(n)}] = n;
    if (baseline->size() != N)
      throw InputError(path, "", std::to_string(baseline->size()) + " models, the RTF index has " + std::to_string(N));
    auto order = std::make_shared<std::vector<int>>(static_cast<std::size_t>(N));
    for (int i = 0; i < N; ++i) {
      const auto it = rtf_id.find({baseline->category(i), baseline->name(i)});
      if (it == rtf_id.end())
        throw InputError(path, "model " + std::to_string(i),
                         "'" + baseline->category(i) + "/" + baseline->name(i) + "' is not in " + index_path);
      (*order)[static_cast<std::size_t>(i)] = it->second;
    }
    return {name, [baseline, order, N, seed](const QueryShape& q, const std::string& source) {
              return naming_input(source, [&] {
                std::vector<float> s;
                if (const auto* sg = dynamic_cast<const ShapeGoogleIndex*>(baseline.get())) {
                  s = sg->score_features(q.features);
                } else {
                  Rng rng(seed);
                  s = q.data.mesh ? baseline->score(*q.data.mesh, rng, source)
                                  : baseline->score(q.data.cloud, rng, source);
                }
                std::vector<double> out(static_cast<std::size_t>(N));
                for (int i = 0; i < N; ++i)
                  out[static_cast<std::size_t>((*order)[static_cast<std::size_t>(i)])] = s[static_cast<std::size_t>(i)];
                return out;
              });
            }};
  }
  throw UsageError("eval retrieval: unknown method '" + name +
                   "' (known: rtf, rtf-unary, shape-google, multiview-depth)");
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

}  // namespace

void register_eval_retrieval(Registration r) {
  struct Args {
    std::string index, queries, out, methods = "rtf,rtf-unary";
    double lambda = -1;
    double unary_floor = -1;
    PairwiseSearchArgs pairwise;
  };
  auto args = std::make_shared<Args>();
  CLI::App& group = command_group(r.root, "eval", "Benchmarks with the project's metrics");
  CLI::App* sub = group.add_subcommand("retrieval", "Retrieval benchmark: MeanAP, NDCG, query time, PR curves");
  sub->add_option("--index", args->index, "RTF index file (mrf3d index build)")->required();
  sub->add_option("--queries", args->queries, "Query folder: one sub-folder per category of meshes / clouds")
      ->required();
  sub->add_option("--methods", args->methods,
                  "Comma-separated methods (rtf, rtf-unary, shape-google, multiview-depth; the baselines need `index "
                  "build --baselines`)");
  sub->add_option("--lambda", args->lambda, "λ of the rtf method (default: the index's)")
      ->check(CLI::Range(0.001, 1.0));
  sub->add_option("--unary-floor", args->unary_floor,
                  "ε of the rtf methods' log(1 + μ/ε) unary (default: the index's; 0 = plain μ)")
      ->check(CLI::Range(0.0, 1.0));
  args->pairwise.add_options(*sub);
  sub->add_option("--out", args->out, "Output folder: results.json, per_query.csv, pr_curves.csv, pr_curves.png")
      ->required();
  add_common_options(*sub, r.common);
  sub->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      RtfIndex index = RtfIndex::load(args->index);
      if (args->unary_floor >= 0) index.set_unary_floor(args->unary_floor);
      args->pairwise.apply(index);
      const int N = index.num_models();
      const SisiOptions sisi = sisi_options_from_metadata(index.metadata(), args->index);
      std::vector<EvalMethod> methods;
      for (const auto& m : split_list(args->methods))
        methods.push_back(make_method(m, index, args->index, args->lambda, common.seed));
      if (methods.empty()) throw UsageError("eval retrieval: --methods is empty");
      const auto files = list_category_folders(args->queries, kQueryExtensions, 1);
      for (const auto& f : files) {
        int rel = 0;
        for (int n = 0; n < N; ++n) rel += index.model_category(n) == f.category;
        if (rel == 0)
          throw InputError((std::filesystem::path(args->queries) / f.category).string(), "",
                           "category '" + f.category + "' has no model in the index");
      }
      constexpr int kLevels = 21;  // recall 0, 0.05, …, 1
      std::vector<double> levels(kLevels);
      for (int l = 0; l < kLevels; ++l) levels[static_cast<std::size_t>(l)] = l / double(kLevels - 1);
      const std::size_t M = methods.size(), Q = files.size();
      std::vector<double> ap(M * Q), ndcg(M * Q), secs(M * Q), cpu(M * Q), feature_secs(Q), feature_cpu(Q);
      std::vector<std::string> top1(M * Q);
      std::vector<std::vector<double>> pr(M, std::vector<double>(kLevels, 0.0));
      {
        ProgressBar bar("queries", Q);
        for (std::size_t q = 0; q < Q; ++q) {
          const std::string source = files[q].path.string();
          const QueryShape shape = read_query_shape(files[q].path, sisi, derive_rng(common.seed, q)());
          feature_secs[q] = shape.feature_seconds;
          feature_cpu[q] = shape.feature_cpu_seconds;
          int R = 0;
          for (int n = 0; n < N; ++n) R += index.model_category(n) == files[q].category;
          for (std::size_t m = 0; m < M; ++m) {
            const auto t0 = std::chrono::steady_clock::now();
            const std::clock_t c0 = std::clock();
            const std::vector<double> s = methods[m].score(shape, source);
            cpu[m * Q + q] = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
            secs[m * Q + q] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            std::vector<int> order(static_cast<std::size_t>(N));
            std::iota(order.begin(), order.end(), 0);
            std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return s[a] > s[b]; });
            std::vector<std::uint8_t> relevant(static_cast<std::size_t>(N));
            for (int i = 0; i < N; ++i)
              relevant[static_cast<std::size_t>(i)] = index.model_category(order[i]) == files[q].category;
            ap[m * Q + q] = compute_average_precision(relevant, R);
            ndcg[m * Q + q] = compute_ndcg(relevant, R);
            top1[m * Q + q] = index.model_category(order[0]);
            const auto p = interpolate_precision(compute_precision_recall(relevant, R), levels);
            for (int l = 0; l < kLevels; ++l) pr[m][static_cast<std::size_t>(l)] += p[static_cast<std::size_t>(l)] / Q;
          }
          bar.advance();
        }
      }
      auto mean = [&](const std::vector<double>& v, std::size_t m) {
        return std::accumulate(v.begin() + static_cast<long>(m * Q), v.begin() + static_cast<long>((m + 1) * Q), 0.0) /
               static_cast<double>(Q);
      };
      const double mean_feature = std::accumulate(feature_secs.begin(), feature_secs.end(), 0.0) / Q;
      const double mean_feature_cpu = std::accumulate(feature_cpu.begin(), feature_cpu.end(), 0.0) / Q;
      nlohmann::json table = nlohmann::json::array();
      for (std::size_t m = 0; m < M; ++m) {
        int correct = 0;
        for (std::size_t q = 0; q < Q; ++q) correct += top1[m * Q + q] == files[q].category;
        table.push_back({{"method", methods[m].name},
                         {"mean_ap", mean(ap, m)},
                         {"ndcg", mean(ndcg, m)},
                         {"top1_accuracy", static_cast<double>(correct) / Q},
                         {"mean_query_seconds", mean(secs, m)},
                         {"mean_query_cpu_seconds", mean(cpu, m)}});
        if (methods[m].rtf) {
          table.back()["mean_unary_seconds"] = methods[m].rtf->unary / static_cast<double>(Q);
          table.back()["mean_pairwise_seconds"] = methods[m].rtf->pairwise / static_cast<double>(Q);
        }
      }
      nlohmann::json result{{"index", args->index},
                            {"queries", Q},
                            {"database_models", N},
                            {"unary_floor", index.options().unary_floor},
                            {"pairwise", args->pairwise.to_json(index)},
                            {"mean_feature_seconds", mean_feature},
                            {"mean_feature_cpu_seconds", mean_feature_cpu},
                            {"methods", table},
                            {"out", args->out}};
      write_directory_atomically(args->out, [&](const std::filesystem::path& dir) {
        std::ofstream(dir / "results.json") << result.dump(2) << "\n";
        std::ofstream per(dir / "per_query.csv");
        per << "query,category,method,average_precision,ndcg,top1_category,seconds,feature_seconds\n";
        for (std::size_t m = 0; m < M; ++m)
          for (std::size_t q = 0; q < Q; ++q)
            per << files[q].path.filename().string() << "," << files[q].category << "," << methods[m].name << ","
                << ap[m * Q + q] << "," << ndcg[m * Q + q] << "," << top1[m * Q + q] << "," << secs[m * Q + q] << ","
                << feature_secs[q] << "\n";
        std::ofstream csv(dir / "pr_curves.csv");
        csv << "recall";
        for (const auto& m : methods) csv << "," << m.name;
        csv << "\n";
        for (int l = 0; l < kLevels; ++l) {
          csv << levels[static_cast<std::size_t>(l)];
          for (std::size_t m = 0; m < M; ++m) csv << "," << pr[m][static_cast<std::size_t>(l)];
          csv << "\n";
        }
        std::vector<PlotSeries> series;
        for (std::size_t m = 0; m < M; ++m) series.push_back({methods[m].name, levels, pr[m]});
        PlotOptions po;
        po.title = "Precision-recall (" + std::to_string(Q) + " queries, " + std::to_string(N) + " models)";
        po.x_label = "recall";
        po.y_label = "precision";
        po.x_min = 0, po.x_max = 1, po.y_min = 0, po.y_max = 1;
        po.markers = true;
        write_line_plot(dir / "pr_curves.png", series, po);
      });
      if (common.json) {
        print_result(common, result);
      } else {
        std::cout << Q << " queries, " << N << " database models, features " << std::setprecision(3) << mean_feature
                  << " s per query\n";
        std::cout << std::left << std::setw(18) << "method" << std::right << std::setw(9) << "MeanAP" << std::setw(9)
                  << "NDCG" << std::setw(9) << "top-1" << std::setw(12) << "query [ms]" << std::setw(10)
                  << "CPU [ms]\n";
        for (const auto& row : table)
          std::cout << std::left << std::setw(18) << row["method"].get<std::string>() << std::right << std::fixed
                    << std::setprecision(3) << std::setw(9) << row["mean_ap"].get<double>() << std::setw(9)
                    << row["ndcg"].get<double>() << std::setw(9) << row["top1_accuracy"].get<double>() << std::setw(12)
                    << 1000 * row["mean_query_seconds"].get<double>() << std::setw(10)
                    << 1000 * row["mean_query_cpu_seconds"].get<double>() << "\n";
      }
      return 0;
    };
  });
}

}  // namespace mrf3d::cli
