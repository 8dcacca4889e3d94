#include "mrf3d/restore/score_epll_component.h"

namespace mrf3d {

void score_epll_component(const EpllStage& stage, int k, const Eigen::Ref<const Eigen::MatrixXf>& patches,
                          Eigen::Ref<Eigen::RowVectorXf> scores, Eigen::MatrixXf& work) {
  const auto kk = static_cast<std::size_t>(k);
  work.resize(stage.whiten[kk].rows(), patches.cols());
  work.noalias() = stage.whiten[kk] * patches;
  scores = stage.log_norm(k) - 0.5f * work.colwise().squaredNorm().array();
}

}  // namespace mrf3d
