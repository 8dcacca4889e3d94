#include "mrf3d/restore/epll_stage_cache.h"

#include <tbb/task_arena.h>

namespace mrf3d {

namespace {
// Prepared under the lock (a second caller with the same β would only wait for the same result), in an isolated
// arena: the prepare functions are parallel inside, and a thread waiting there must not pick up an outer task that
// asks this cache again while the lock is held.
template <class Map, class Key, class Make>
auto find_or_make(std::mutex& mutex, Map& map, const Key& key, const Make& make) {
  std::lock_guard<std::mutex> lock(mutex);
  auto it = map.find(key);
  if (it == map.end()) it = map.emplace(key, tbb::this_task_arena::isolate(make)).first;
  return it->second;
}
}  // namespace

std::shared_ptr<const EpllStage> EpllStageCache::scoring_stage(double beta) {
  return find_or_make(mutex_, scoring_, beta, [&] {
    return std::make_shared<const EpllStage>(prepare_epll_stage(*gmm_, beta, /*with_wiener=*/false));
  });
}

std::shared_ptr<const EpllFlatTailStage> EpllStageCache::flat_tail_stage(double beta, int rank) {
  return find_or_make(mutex_, flat_tail_, std::tuple{beta, rank}, [&] {
    return std::make_shared<const EpllFlatTailStage>(prepare_epll_flat_tail_stage(*gmm_, beta, rank));
  });
}

std::shared_ptr<const WienerBank> EpllStageCache::wiener_bank(double beta, double tolerance, int flat_tail_rank) {
  return find_or_make(mutex_, wiener_, std::tuple{beta, tolerance, flat_tail_rank}, [&] {
    return std::make_shared<const WienerBank>(prepare_wiener_bank(*gmm_, beta, {}, tolerance, flat_tail_rank));
  });
}

}  // namespace mrf3d
