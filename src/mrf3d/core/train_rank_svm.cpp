#include "mrf3d/core/train_rank_svm.h"

#include <linear.h>

#include <memory>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

void quiet(const char*) {}

struct ModelDeleter {
  void operator()(model* m) const { free_and_destroy_model(&m); }
};

}  // namespace

RankSvmModel train_rank_svm(const Eigen::SparseMatrix<double, Eigen::RowMajor>& differences,
                            const RankSvmOptions& options) {
  if (!(options.C > 0) || !(options.eps > 0)) throw Error("train_rank_svm: C and eps must be positive");
  if (!(options.uniform_scale >= 0)) throw Error("train_rank_svm: uniform_scale must not be negative");
  const auto dims = static_cast<int>(differences.cols());
  if (dims < 1) throw Error("train_rank_svm: the preferences have no features");
  const bool uniform = options.uniform_scale > 0;
  // liblinear's rows: 1-based (index, value) pairs ending in index −1; d_p and −d_p per preference.
  std::vector<std::vector<feature_node>> rows;
  std::vector<double> y;
  for (Eigen::Index p = 0; p < differences.rows(); ++p) {
    std::vector<feature_node> pos, neg;
    double total = 0;
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(differences, p); it; ++it) {
      const double v = it.value();
      total += v;
      if (v != 0) {
        pos.push_back({static_cast<int>(it.col()) + 1, v});
        neg.push_back({static_cast<int>(it.col()) + 1, -v});
      }
    }
    if (pos.empty()) continue;
    if (uniform && total != 0) {
      pos.push_back({dims + 1, total * options.uniform_scale});
      neg.push_back({dims + 1, -total * options.uniform_scale});
    }
    pos.push_back({-1, 0});
    neg.push_back({-1, 0});
    rows.push_back(std::move(pos));
    y.push_back(+1);
    rows.push_back(std::move(neg));
    y.push_back(-1);
  }
  if (rows.empty()) throw Error("train_rank_svm: no preference has a non-zero difference");
  std::vector<feature_node*> x(rows.size());
  for (std::size_t r = 0; r < rows.size(); ++r) x[r] = rows[r].data();
  problem prob{};
  prob.l = static_cast<int>(rows.size());
  prob.n = dims + (uniform ? 1 : 0);
  prob.y = y.data();
  prob.x = x.data();
  prob.bias = -1;
  parameter param{};
  param.solver_type = L2R_L2LOSS_SVC;
  param.eps = options.eps;
  param.C = options.C;
  param.nr_weight = 0;
  param.p = 0.1;
  // liblinear's print hook is one global: set once (thread-safe static initialisation), so that rankings can be
  // learned on several threads at once (cross-validation folds).
  static const bool silenced = [] {
    set_print_string_function(quiet);
    return true;
  }();
  (void)silenced;
  if (const char* problem_text = check_parameter(&prob, &param))
    throw Error(std::string("train_rank_svm: liblinear rejects the problem: ") + problem_text);
  std::unique_ptr<model, ModelDeleter> m(train(&prob, &param));
  if (!m) throw Error("train_rank_svm: liblinear training failed");
  int labels[2] = {0, 0};
  get_labels(m.get(), labels);
  const double sign = labels[0] == 1 ? 1.0 : -1.0;  // liblinear's w separates its first label from the second
  const double alpha = uniform ? sign * m->w[dims] * options.uniform_scale : 0.0;
  RankSvmModel out;
  out.pairs = static_cast<int>(rows.size() / 2);
  out.w.resize(static_cast<std::size_t>(dims));
  for (int d = 0; d < dims; ++d) out.w[static_cast<std::size_t>(d)] = sign * m->w[d] + alpha;
  return out;
}

}  // namespace mrf3d
