#include "bench_rtf_pairwise.h"

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <numeric>

#include "mrf3d/core/retrieval_metrics.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/retrieval/build_knn_graph.h"
#include "mrf3d/retrieval/distance_agreement_weights.h"
#include "mrf3d/retrieval/list_category_folders.h"
#include "mrf3d/retrieval/relative_edge_weights.h"
#include "mrf3d/retrieval/rtf_index.h"
#include "mrf3d/sensor/scan_mesh.h"
#include "mrf3d/util/binary_file.h"
#include "retrieval_common.h"

namespace mrf3d::bench {

namespace {

constexpr char kCacheFormat[] = "mrf3d.bench.rtf_db_features2";

// One database model's features for exact matching: descriptors, positions and scales of its mesh's keypoints and
// dense features.
struct ModelFeatures {
  RowMatrixXf descriptors;
  Points3f positions;
  std::vector<float> scales;
  std::vector<std::uint8_t> source;  // per feature: 0 mesh keypoint, 1 dense, 2 training-scan keypoint
  float diagonal = 0;                // bounding-box diagonal of the positions
};

ModelFeatures model_features(const SisiFeatures& f) {
  ModelFeatures m;
  const Eigen::Index k = f.descriptors.rows(), d = f.dense_descriptors.rows();
  m.descriptors.resize(k + d, f.descriptors.cols());
  m.descriptors.topRows(k) = f.descriptors;
  if (d > 0) m.descriptors.bottomRows(d) = f.dense_descriptors;
  m.positions.resize(k + d, 3);
  m.positions.topRows(k) = f.positions;
  if (d > 0) m.positions.bottomRows(d) = f.dense_positions;
  m.scales = f.scales;
  m.scales.insert(m.scales.end(), f.dense_scales.begin(), f.dense_scales.end());
  m.source.assign(static_cast<std::size_t>(k), 0);
  m.source.resize(static_cast<std::size_t>(k + d), 1);
  return m;
}

// Appends keypoints (of a training scan) to a model's features.
void append_scan(ModelFeatures& m, const SisiFeatures& f) {
  const Eigen::Index r0 = m.descriptors.rows(), k = f.descriptors.rows();
  m.descriptors.conservativeResize(r0 + k, Eigen::NoChange);
  m.descriptors.bottomRows(k) = f.descriptors;
  m.positions.conservativeResize(r0 + k, Eigen::NoChange);
  m.positions.bottomRows(k) = f.positions;
  m.scales.insert(m.scales.end(), f.scales.begin(), f.scales.end());
  m.source.resize(static_cast<std::size_t>(r0 + k), 2);
}

std::vector<ModelFeatures> database_features(const RtfPairwiseBenchOptions& o, const RtfIndex& index,
                                             const SisiOptions& sisi) {
  const auto files = list_category_folders(o.db, cli::kMeshExtensions, 2);
  if (static_cast<int>(files.size()) != index.num_models())
    throw Error("rtf-pairwise bench: the database has " + std::to_string(files.size()) + " models, the index " +
                std::to_string(index.num_models()));
  for (std::size_t i = 0; i < files.size(); ++i)
    if (files[i].path.filename().string() != index.model_name(static_cast<int>(i)))
      throw Error("rtf-pairwise bench: model " + std::to_string(i) + " is " + files[i].path.string() +
                  ", the index has " + index.model_name(static_cast<int>(i)));
  std::vector<ModelFeatures> out(files.size());
  if (!o.cache.empty() && std::filesystem::exists(o.cache)) {
    BinaryReader r = read_binary_file(o.cache, kCacheFormat, 1);
    if (r.read_pod<std::uint64_t>() != files.size()) throw InputError(o.cache, "", "model count differs");
    for (auto& m : out) {
      const auto rows = static_cast<Eigen::Index>(r.read_pod<std::int64_t>());
      m.descriptors.resize(rows, index.dim());
      r.read_array(m.descriptors.data(), static_cast<std::size_t>(m.descriptors.size()));
      m.positions.resize(rows, 3);
      r.read_array(m.positions.data(), static_cast<std::size_t>(m.positions.size()));
      m.scales = r.read_vector<float>(rows, "scales");
      m.source = r.read_vector<std::uint8_t>(rows, "sources");
    }
    r.expect_end();
  } else {
    SisiOptions so = sisi;
    so.dense_points = o.dense_points;
    so.dense_scales = o.dense_scales;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, files.size(), 1),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        for (std::size_t i = range.begin(); i != range.end(); ++i) {
                          const TriangleMesh mesh = read_triangle_mesh(files[i].path);
                          Rng rng = derive_rng(o.build_seed, i);  // as `index build`
                          out[i] = model_features(compute_sisi_features(mesh, so, rng, files[i].path.string()));
                          for (int sc = 0; sc < o.train_scans; ++sc) {  // as `index build --train-scans`
                            Rng srng = derive_rng(o.build_seed, 3000000 + 64 * i + static_cast<std::size_t>(sc));
                            ScanOptions scan_options;
                            scan_options.views = 2 + static_cast<int>(srng() % 3);  // --scan-views 2,4
                            scan_options.seed = srng();
                            try {
                              const ScanResult scan = scan_mesh(mesh, scan_options);
                              append_scan(out[i], compute_sisi_features(scan.mesh, sisi, srng, "training scan"));
                            } catch (const Error&) {
                              // as the build: a scan that sees too little is skipped
                            }
                          }
                        }
                      });
    if (!o.cache.empty()) {
      BinaryWriter w;
      w.write_pod<std::uint64_t>(files.size());
      for (const auto& m : out) {
        w.write_pod<std::int64_t>(m.descriptors.rows());
        w.write_vector(std::span<const float>(m.descriptors.data(), static_cast<std::size_t>(m.descriptors.size())));
        w.write_vector(std::span<const float>(m.positions.data(), static_cast<std::size_t>(m.positions.size())));
        w.write_vector(std::span<const float>(m.scales));
        w.write_vector(std::span<const std::uint8_t>(m.source));
      }
      write_binary_file(o.cache, kCacheFormat, 1, w);
    }
  }
  for (auto& m : out) m.diagonal = (m.positions.colwise().maxCoeff() - m.positions.colwise().minCoeff()).norm();
  return out;
}

float bbox_diagonal(const Points3f& p) { return (p.colwise().maxCoeff() - p.colwise().minCoeff()).norm(); }

// The measures of one candidate: matched points v (model frame) of the query features at positions p.
// relative: the edges' mean matched distance over that of all pairs of the query's features' matches (1 = no
// spatial structure; a model whose matches all fall in one place gets 1, not 0); weighted relative: the same with each
// edge weighted by its ends' unary scores u (does the confident part of the match hold together?); chance is
// mean_pair_distance(v).
struct Measures {
  double spread = 0, geometric = 0, consistent = 0, relative = 1, weighted_relative = 1;
};
Measures measure(const Points3f& v, const Points3f& p, const std::vector<GraphEdge>& edges, double scale,
                 double diagonal, double chance, const std::vector<double>& u) {
  Measures m;
  double weighted = 0, weight = 0;
  for (const auto& e : edges) {
    const double dv = (v.row(e[0]) - v.row(e[1])).norm(), dp = scale * (p.row(e[0]) - p.row(e[1])).norm();
    m.spread += dv;
    m.geometric += std::abs(dv - dp);
    m.consistent += std::abs(dv - dp) < 0.5 * dp;
    const double we = u[static_cast<std::size_t>(e[0])] + u[static_cast<std::size_t>(e[1])];
    weighted += we * dv;
    weight += we;
  }
  const double E = std::max<std::size_t>(edges.size(), 1);
  if (chance > 0) {
    m.relative = m.spread / E / chance;
    if (weight > 0) m.weighted_relative = weighted / weight / chance;
  }
  m.spread /= E * diagonal;
  m.geometric /= E * diagonal;
  m.consistent /= E;
  return m;
}

// The agreement measure: the Pearson correlation of the query's and the matched points' distances over all pairs,
// the statistic of the default pairwise term (distance_agreement_weights.h). query_z: standardized_pair_distances of
// the query's positions; v: the matched points (same rows).
double agreement(const Eigen::MatrixXd& query_z, const Points3f& v) {
  const auto n = static_cast<double>(v.rows());
  return n > 1 ? (query_z.array() * standardized_pair_distances(v).array()).sum() / (n * (n - 1)) : 0.0;
}

double median(std::vector<double> v) {
  if (v.empty()) return 1;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

int run_rtf_pairwise_bench(const RtfPairwiseBenchOptions& o) {
  std::unique_ptr<tbb::global_control> limit;
  if (o.threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, o.threads);
  const RtfIndex index = RtfIndex::load(o.index);
  const int N = index.num_models();
  const SisiOptions sisi = cli::sisi_options_from_metadata(index.metadata(), o.index);
  SisiOptions match_sisi = sisi;  // the exact matchers' features
  if (o.support_radius > 0) match_sisi.support_radius = o.support_radius;
  const std::vector<ModelFeatures> db = database_features(o, index, match_sisi);
  const auto files = list_category_folders(o.queries, cli::kQueryExtensions, 1);
  const int M = std::min(o.top, N);

  // Per (matcher, measure) variant: a name and, per query, per candidate, its value (lower = more consistent,
  // `consistent` and `agreement` are negated).
  // Matchers: the voxel forests; the exact nearest feature among all of the model's, its mesh's (keypoints and
  // dense), its training scans'. Measures per matcher: spread, geometric (bbox / SISI scale), consistent (bbox),
  // relative (plain and unary-weighted) over the edges; agreement over all pairs.
  const std::vector<std::string> matchers{"voxel", "exact all", "exact mesh", "exact scans"};
  const std::vector<std::string> measures{"spread",   "geometric bbox",    "geometric sisi", "consistent bbox",
                                          "relative", "weighted relative", "agreement"};
  std::vector<std::string> variants;
  for (const auto& m : matchers)
    for (const auto& x : measures) variants.push_back(m + " " + x);
  // Support coherence, no matched points: how much of model n's unary support u_in (the pooled scores) is shared by
  // neighbouring query patches, Σ_E min(u_i, u_j) / Σ_E max(u_i, u_j) and Σ_E u_i·u_j / Σ_E (u_i² + u_j²)/2 (negated:
  // lower = more coherent).
  variants.push_back("support jaccard");
  variants.push_back("support cosine");
  const std::size_t V = variants.size();
  struct Candidate {
    int model;
    double unary;
    bool relevant;
    bool same_object;           // the model the query was scanned from (a control query set of database models)
    std::vector<double> value;  // per variant
  };
  std::vector<std::vector<Candidate>> per_query(files.size());
  std::vector<std::vector<int>> unary_order(files.size());
  std::vector<int> num_relevant(files.size());
  for (std::size_t q = 0; q < files.size(); ++q) {
    const cli::QueryShape shape = cli::read_query_shape(files[q].path, sisi, derive_rng(o.seed, q)());
    const SisiFeatures& f = shape.features;
    SisiFeatures matched_features;  // the query's features for the exact matchers (same keypoints)
    if (o.support_radius > 0) {
      matched_features = cli::read_query_shape(files[q].path, match_sisi, derive_rng(o.seed, q)()).features;
      if (matched_features.positions != f.positions)
        throw Error("rtf-pairwise bench: " + files[q].path.string() + ": other keypoints at another support radius");
    }
    const RowMatrixXf& match_descriptors = o.support_radius > 0 ? matched_features.descriptors : f.descriptors;
    const auto hits = index.search(f.descriptors, f.positions, N, 1.0);
    for (const auto& h : hits) unary_order[q].push_back(h.model);
    for (int n = 0; n < N; ++n) num_relevant[q] += index.model_category(n) == files[q].category;
    const std::vector<GraphEdge> edges = build_knn_graph(f.positions, index.options().neighbours);
    const float query_diag = bbox_diagonal(f.positions);
    const Eigen::MatrixXd query_z = standardized_pair_distances(f.positions);  // for the agreement measure
    RowMatrixXf mu;
    index.unary_scores(f.descriptors, mu);
    per_query[q].resize(static_cast<std::size_t>(M));
    tbb::parallel_for(tbb::blocked_range<int>(0, M, 1), [&](const tbb::blocked_range<int>& r) {
      for (int c = r.begin(); c < r.end(); ++c) {
        const int n = hits[static_cast<std::size_t>(c)].model;
        const ModelFeatures& m = db[static_cast<std::size_t>(n)];
        Candidate& cand = per_query[q][static_cast<std::size_t>(c)];
        cand.model = n;
        cand.unary = hits[static_cast<std::size_t>(c)].score;
        cand.relevant = index.model_category(n) == files[q].category;
        cand.same_object =
            std::filesystem::path(index.model_name(n)).stem().string() + "_scan" == files[q].path.stem().string();
        Points3f voxel;
        index.match_points(n, f.descriptors, voxel);
        std::vector<double> u(static_cast<std::size_t>(f.descriptors.rows()));
        for (Eigen::Index i = 0; i < f.descriptors.rows(); ++i) u[static_cast<std::size_t>(i)] = mu(i, n);
        // Exact nearest feature: unit descriptors, so the largest dot product.
        const Eigen::MatrixXf dots = match_descriptors * m.descriptors.transpose();
        const double bbox_scale = m.diagonal / std::max(query_diag, 1e-12f);
        const double diag = m.diagonal;
        cand.value.clear();
        for (std::size_t mt = 0; mt < matchers.size(); ++mt) {
          Points3f v(f.descriptors.rows(), 3);
          std::vector<double> ratio;
          bool any = true;
          if (mt == 0) {
            v = voxel;
            ratio.assign(1, bbox_scale);
          } else {
            for (Eigen::Index i = 0; i < dots.rows() && any; ++i) {
              Eigen::Index best = -1;
              float best_dot = -2;
              for (Eigen::Index j = 0; j < dots.cols(); ++j) {
                const std::uint8_t src = m.source[static_cast<std::size_t>(j)];
                if ((mt == 2 && src == 2) || (mt == 3 && src != 2)) continue;
                if (dots(i, j) > best_dot) {
                  best_dot = dots(i, j);
                  best = j;
                }
              }
              if (best < 0) {
                any = false;
                break;
              }
              v.row(i) = m.positions.row(best);
              ratio.push_back(m.scales[static_cast<std::size_t>(best)] / f.scales[static_cast<std::size_t>(i)]);
            }
          }
          if (!any) {  // no features of this kind (no training scans): no signal
            cand.value.insert(cand.value.end(), measures.size(), 0.0);
            continue;
          }
          const double chance = mean_pair_distance(v);  // of these matches: the relative measures' level
          const Measures b = measure(v, f.positions, edges, bbox_scale, diag, chance, u);
          const Measures g = measure(v, f.positions, edges, median(ratio), diag, chance, u);
          cand.value.insert(cand.value.end(), {b.spread, b.geometric, g.geometric, -b.consistent, b.relative,
                                               b.weighted_relative, -agreement(query_z, v)});
        }
        double lo = 0, hi = 0, prod = 0, sq = 0;
        for (const auto& e : edges) {
          const double ui = mu(e[0], n), uj = mu(e[1], n);
          lo += std::min(ui, uj);
          hi += std::max(ui, uj);
          prod += ui * uj;
          sq += 0.5 * (ui * ui + uj * uj);
        }
        cand.value.push_back(hi > 0 ? -lo / hi : 0.0);
        cand.value.push_back(sq > 0 ? -prod / sq : 0.0);
      }
    });
  }

  // Separation and re-ranking.
  auto ap_of = [&](std::size_t q, const std::vector<int>& top) {
    std::vector<std::uint8_t> rel;
    for (const int n : top) rel.push_back(index.model_category(n) == files[q].category);
    for (std::size_t r = top.size(); r < unary_order[q].size(); ++r)
      rel.push_back(index.model_category(unary_order[q][r]) == files[q].category);
    return compute_average_precision(rel, num_relevant[q]);
  };
  nlohmann::json out{{"queries", files.size()}, {"candidates", M}, {"models", N}};
  double unary_ap = 0;
  for (std::size_t q = 0; q < files.size(); ++q)
    unary_ap += ap_of(q, std::vector<int>(unary_order[q].begin(), unary_order[q].begin() + M));
  out["unary_mean_ap"] = unary_ap / static_cast<double>(files.size());
  nlohmann::json rows = nlohmann::json::array();
  for (std::size_t v = 0; v < V; ++v) {
    double rel_sum = 0, irr_sum = 0, auc_sum = 0;
    int rel_n = 0, irr_n = 0, auc_q = 0;
    for (const auto& cands : per_query) {
      double wins = 0;
      int pairs = 0;
      for (const auto& a : cands) {
        (a.relevant ? rel_sum : irr_sum) += a.value[v];
        ++(a.relevant ? rel_n : irr_n);
        if (!a.relevant) continue;
        for (const auto& b : cands)
          if (!b.relevant) {
            wins += a.value[v] < b.value[v] ? 1.0 : a.value[v] == b.value[v] ? 0.5 : 0.0;
            ++pairs;
          }
      }
      if (pairs > 0) {
        auc_sum += wins / pairs;
        ++auc_q;
      }
    }
    // Control: the query's own model (when it is a scan of a database model) against other-category ones.
    double same_sum = 0, same_auc = 0;
    int same_n = 0;
    for (const auto& cands : per_query)
      for (const auto& a : cands) {
        if (!a.same_object) continue;
        same_sum += a.value[v];
        ++same_n;
        double wins = 0;
        int pairs = 0;
        for (const auto& b : cands)
          if (!b.relevant) {
            wins += a.value[v] < b.value[v] ? 1.0 : a.value[v] == b.value[v] ? 0.5 : 0.0;
            ++pairs;
          }
        same_auc += pairs > 0 ? wins / pairs : 0.5;
      }
    nlohmann::json row{{"variant", variants[v]},
                       {"relevant_mean", rel_sum / std::max(rel_n, 1)},
                       {"irrelevant_mean", irr_sum / std::max(irr_n, 1)},
                       {"auc", auc_sum / std::max(auc_q, 1)}};
    if (same_n > 0) {
      row["same_object_candidates"] = same_n;
      row["same_object_mean"] = same_sum / same_n;
      row["same_object_auc"] = same_auc / same_n;
    }
    // Re-ranking the candidates by unary · exp(−α · value / (mean value of the query's candidates)).
    nlohmann::json reranked = nlohmann::json::object();
    for (const double alpha : {0.02, 0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 1e6}) {
      double ap = 0;
      for (std::size_t q = 0; q < files.size(); ++q) {
        const auto& cands = per_query[q];
        double mean = 0;
        for (const auto& c : cands) mean += std::abs(c.value[v]);
        mean = std::max(mean / static_cast<double>(cands.size()), 1e-12);
        std::vector<std::pair<double, int>> s;
        for (const auto& c : cands)
          s.emplace_back(alpha > 1e5 ? -c.value[v] : std::log(std::max(c.unary, 1e-300)) - alpha * c.value[v] / mean,
                         c.model);
        std::stable_sort(s.begin(), s.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
        std::vector<int> top;
        for (const auto& [score, n] : s) top.push_back(n);
        ap += ap_of(q, top);
      }
      reranked[alpha > 1e5 ? "measure_only" : std::to_string(alpha).substr(0, 4)] =
          ap / static_cast<double>(files.size());
    }
    row["rerank_mean_ap"] = reranked;
    rows.push_back(row);
  }
  out["variants"] = rows;
  std::cout << out.dump(2) << "\n";
  return 0;
}

}  // namespace mrf3d::bench
