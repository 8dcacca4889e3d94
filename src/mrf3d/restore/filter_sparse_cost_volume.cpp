#include "mrf3d/restore/filter_sparse_cost_volume.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "mrf3d/restore/box_filter.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

// Summed-area table of a rows×cols block (row-major floats at `src` with stride `stride`), in double.
void integral(const float* src, int rows, int cols, int stride, std::vector<double>& sat) {
  sat.assign(static_cast<std::size_t>(rows + 1) * (cols + 1), 0.0);
  for (int y = 0; y < rows; ++y) {
    double run = 0.0;
    const float* s = src + static_cast<std::ptrdiff_t>(y) * stride;
    double* above = sat.data() + static_cast<std::size_t>(y) * (cols + 1);
    double* cur = above + (cols + 1);
    for (int x = 0; x < cols; ++x) {
      run += s[x];
      cur[x + 1] = above[x + 1] + run;
    }
  }
}

// Sum of the block over local rows [y0, y1) × cols [x0, x1).
inline double box_sum(const std::vector<double>& sat, int cols, int y0, int y1, int x0, int x1) {
  const std::size_t w = static_cast<std::size_t>(cols) + 1;
  return sat[static_cast<std::size_t>(y1) * w + x1] - sat[static_cast<std::size_t>(y0) * w + x1] -
         sat[static_cast<std::size_t>(y1) * w + x0] + sat[static_cast<std::size_t>(y0) * w + x0];
}

// Exact sparse filtering pixel by pixel for a small radius: the guided filter is the linear map q = W p with
//   W_ij = (1/|ω_i|) Σ_{k ∈ ω_i ∩ ω_j} (1/|ω_k|) (1 + (I_i − μ_k)(I_j − μ_k) / (σ_k² + ε))
// (clipped windows, as box_filter), so a pixel's filtered cost of label l is Σ_j W_ij c_l(j) over the (4r+1)²
// pixels j around it. Per pixel i, W_ij = SA_j + I_j SB_j with SA, SB the sums over k ∈ ω_i ∩ ω_j of
//   A_k = (1 − (I_i − μ_k) v_k μ_k) / (|ω_i||ω_k|),  B_k = (I_i − μ_k) v_k / (|ω_i||ω_k|)   (v_k = 1/(σ_k² + ε)),
// which are (2r+1)-wide box sums of the (2r+1)² grid of A, B, taken separably. Pixels go in groups of G along a
// row, whose windows share most neighbours: each listed entry of the group's neighbours is read once and added to
// a G-lane per-label accumulator (lane p: pixel p's weight, 0 outside its window) stamped with the group (no
// clearing, branch-free), with a lane mask of the pixels whose window lists the label. Per pixel the labels of its
// mask are ranked by counting (branch-free), the m best kept. Labels listed nowhere near a pixel cost 0.
// G = 4 float lanes (GCC / Clang vector extension: one SSE / NEON register, scalar code elsewhere).
using Lanes = float __attribute__((vector_size(16)));

template <int R>
void filter_top_by_pixel(const Eigen::Ref<const RowMatrixXf>& guide, const SparseCostVolume& costs,
                         const RowMatrixXf& mean_guide, const RowMatrixXf& inv_var, int top, CostVolumeTopLabels& out) {
  constexpr int K = 2 * R + 1, J = 4 * R + 1, G = 4, U = J + G - 1;  // U: the group's neighbour columns
  const int h = static_cast<int>(guide.rows()), w = static_cast<int>(guide.cols());
  const auto m = static_cast<std::size_t>(top);
  const int num_labels = costs.num_labels;
  // 1/|ω_k| per pixel (clipped window), shared by every pixel i that has k in its window.
  RowMatrixXf inv_count(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      inv_count(y, x) = 1.0f / static_cast<float>((std::min(h - 1, y + R) - std::max(0, y - R) + 1) *
                                                  (std::min(w - 1, x + R) - std::max(0, x - R) + 1));
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 4), [&](const tbb::blocked_range<int>& rows) {
    const auto labels = static_cast<std::size_t>(num_labels);
    std::vector<float> acc(labels * G, 0.0f);
    std::vector<std::uint32_t> stamp(labels, 0);
    std::vector<std::uint32_t> lanes(labels, 0);
    std::vector<std::int32_t> touched(labels + 1), cand(labels + 1);
    std::vector<float> cand_cost(labels + 1), best_cost(m + 1);
    std::vector<std::int32_t> best_label(m + 1);
    std::uint32_t cur = 0;
    float ka[K][K], kb[K][K], ra[K][J], rb[K][J], sa[J][J], sb[J][J];
    alignas(16) float wu[J][U][G];
    std::uint32_t lane_mask[U];
    for (int y = rows.begin(); y < rows.end(); ++y)
      for (int x0 = 0; x0 < w; x0 += G) {
        const int g = std::min(G, w - x0);
        std::fill(&wu[0][0][0], &wu[0][0][0] + J * U * G, 0.0f);
        for (int u = 0; u < U; ++u) {
          lane_mask[u] = 0;
          for (int p = 0; p < g; ++p)
            if (u - p >= 0 && u - p < J) lane_mask[u] |= 1u << p;
        }
        for (int p = 0; p < g; ++p) {
          const int x = x0 + p;
          const float gi = guide(y, x);
          const float inv_i = inv_count(y, x);
          // A_k, B_k on the k grid (0 outside the image).
          const bool inside = y >= R && y < h - R && x >= R && x < w - R;
          for (int dy = 0; dy < K; ++dy)
            for (int dx = 0; dx < K; ++dx) {
              const int ky = y + dy - R, kx = x + dx - R;
              if (!inside && (ky < 0 || ky >= h || kx < 0 || kx >= w)) {
                ka[dy][dx] = kb[dy][dx] = 0.0f;
                continue;
              }
              const float mu = mean_guide(ky, kx);
              const float base = inv_i * inv_count(ky, kx);
              const float t = base * (gi - mu) * inv_var(ky, kx);
              ka[dy][dx] = base - t * mu;
              kb[dy][dx] = t;
            }
          // Box sums over k ∈ ω_i ∩ ω_j: j offset c (0 … 4R) meets k offsets d ∈ [c − 2R, c] ∩ [0, 2R].
          for (int dy = 0; dy < K; ++dy)
            for (int cx = 0; cx < J; ++cx) {
              float s_a = 0.0f, s_b = 0.0f;
              for (int dx = std::max(0, cx - 2 * R); dx <= std::min(2 * R, cx); ++dx) {
                s_a += ka[dy][dx];
                s_b += kb[dy][dx];
              }
              ra[dy][cx] = s_a;
              rb[dy][cx] = s_b;
            }
          for (int cy = 0; cy < J; ++cy)
            for (int cx = 0; cx < J; ++cx) {
              float s_a = 0.0f, s_b = 0.0f;
              for (int dy = std::max(0, cy - 2 * R); dy <= std::min(2 * R, cy); ++dy) {
                s_a += ra[dy][cx];
                s_b += rb[dy][cx];
              }
              sa[cy][cx] = s_a;
              sb[cy][cx] = s_b;
            }
          for (int cy = 0; cy < J; ++cy) {
            const int jy = y + cy - 2 * R;
            if (jy < 0 || jy >= h) continue;
            for (int cx = 0; cx < J; ++cx) {
              const int jx = x + cx - 2 * R;
              if (jx >= 0 && jx < w) wu[cy][cx + p][p] = sa[cy][cx] + guide(jy, jx) * sb[cy][cx];
            }
          }
        }
        // Sum the listed entries of the group's neighbours into the stamped G-lane accumulator.
        ++cur;
        std::size_t count = 0;
        const int jy0 = std::max(0, y - 2 * R), jy1 = std::min(h - 1, y + 2 * R);
        const int jx0 = std::max(0, x0 - 2 * R), jx1 = std::min(w - 1, x0 + g - 1 + 2 * R);
        for (int jy = jy0; jy <= jy1; ++jy)
          for (int jx = jx0; jx <= jx1; ++jx) {
            const int cy = jy - y + 2 * R, ux = jx - x0 + 2 * R;
            const float* wj = wu[cy][ux];
            const std::uint32_t mask = lane_mask[ux];
            const std::size_t j = static_cast<std::size_t>(jy) * w + jx;
            for (std::int32_t e = costs.offsets[j]; e < costs.offsets[j + 1]; ++e) {
              // A stale accumulator (finite) is multiplied by 0 on the group's first touch.
              const auto l = static_cast<std::size_t>(costs.labels[static_cast<std::size_t>(e)]);
              const std::uint32_t seen = stamp[l] == cur;
              touched[count] = static_cast<std::int32_t>(l);
              count += 1 - seen;
              const float keep = static_cast<float>(seen), c = costs.costs[static_cast<std::size_t>(e)];
              Lanes a, wl;
              std::memcpy(&a, acc.data() + l * G, sizeof a);
              std::memcpy(&wl, wj, sizeof wl);
              a = a * keep + wl * c;
              std::memcpy(acc.data() + l * G, &a, sizeof a);
              lanes[l] = (lanes[l] & (0u - seen)) | mask;
              stamp[l] = cur;
            }
          }
        for (int p = 0; p < g; ++p) {
          // Pixel p's labels (those its window lists), then their ranks in (cost, label) order: the number of
          // labels before each (a total order, labels being distinct); ranks ≥ m land in a spare slot.
          std::size_t n = 0;
          for (std::size_t t = 0; t < count; ++t) {
            const std::int32_t l = touched[t];
            cand[n] = l;
            cand_cost[n] = acc[static_cast<std::size_t>(l) * G + static_cast<std::size_t>(p)];
            n += (lanes[static_cast<std::size_t>(l)] >> p) & 1u;
          }
          for (std::size_t t = 0; t < n; ++t) {
            const float q = cand_cost[t];
            const std::int32_t l = cand[t];
            std::uint32_t rank = 0;
            for (std::size_t u = 0; u < n; ++u)
              rank += static_cast<std::uint32_t>(cand_cost[u] < q) |
                      (static_cast<std::uint32_t>(cand_cost[u] == q) & static_cast<std::uint32_t>(cand[u] < l));
            const std::size_t at = std::min<std::size_t>(rank, m);
            best_cost[at] = q;
            best_label[at] = l;
          }
          const std::size_t kept = std::min(m, n);
          // Merge with the lowest labels pixel p does not list (cost 0) by (cost, label).
          const std::size_t o = (static_cast<std::size_t>(y) * w + x0 + p) * m;
          std::size_t a = 0;
          std::int32_t u = 0;
          auto listed = [&](std::int32_t l) {
            const auto li = static_cast<std::size_t>(l);
            return stamp[li] == cur && ((lanes[li] >> p) & 1u);
          };
          for (std::size_t slot = 0; slot < m; ++slot) {
            while (u < num_labels && listed(u)) ++u;
            const bool has_a = a < kept, has_u = u < num_labels;
            if (!has_a && !has_u) break;
            const bool take_u = has_u && (!has_a || best_cost[a] > 0.0f || (best_cost[a] == 0.0f && u < best_label[a]));
            if (take_u) {
              out.costs[o + slot] = 0.0f;
              out.labels[o + slot] = u++;
            } else {
              out.costs[o + slot] = best_cost[a];
              out.labels[o + slot] = best_label[a++];
            }
          }
        }
      }
  });
}

}  // namespace

CostVolumeLabels filter_sparse_cost_volume(const Eigen::Ref<const RowMatrixXf>& guide, const SparseCostVolume& costs,
                                           const CostVolumeFilterOptions& options, int tile, int max_tile_labels) {
  const CostVolumeTopLabels top = filter_sparse_cost_volume_top(guide, costs, options, tile, max_tile_labels, 1);
  const Eigen::Index h = guide.rows(), w = guide.cols();
  return {Eigen::Map<const RowMatrixXi>(top.labels.data(), h, w),
          Eigen::Map<const RowMatrixXf>(top.costs.data(), h, w)};
}

CostVolumeTopLabels filter_sparse_cost_volume_top(const Eigen::Ref<const RowMatrixXf>& guide,
                                                  const SparseCostVolume& costs, const CostVolumeFilterOptions& options,
                                                  int tile, int max_tile_labels, int top) {
  const int h = static_cast<int>(guide.rows()), w = static_cast<int>(guide.cols()), r = options.radius;
  const std::size_t n = static_cast<std::size_t>(h) * w;
  if (guide.size() == 0) throw Error("sparse cost-volume filter: the guide image is empty");
  if (!guide.allFinite()) throw Error("sparse cost-volume filter: the guide image has non-finite values");
  if (r < 0) throw Error("sparse cost-volume filter: radius " + std::to_string(r) + " is negative");
  if (!(options.epsilon > 0.0f) || !std::isfinite(options.epsilon))
    throw Error("sparse cost-volume filter: epsilon must be a positive finite number");
  if (tile < 1) throw Error("sparse cost-volume filter: tile must be >= 1");
  if (max_tile_labels < 0) throw Error("sparse cost-volume filter: max_tile_labels must be >= 0");
  const int num_labels = costs.num_labels;
  if (num_labels < 1) throw Error("sparse cost-volume filter: the cost volume has no labels");
  if (top < 1 || top > num_labels)
    throw Error("sparse cost-volume filter: top " + std::to_string(top) + " is not in 1.." +
                std::to_string(num_labels));
  const std::size_t m = static_cast<std::size_t>(top);
  if (costs.offsets.size() != n + 1)
    throw Error("sparse cost-volume filter: " + std::to_string(costs.offsets.size()) + " offsets for " +
                std::to_string(n) + " pixels (" + std::to_string(w) + "x" + std::to_string(h) + ")");
  if (costs.offsets[0] != 0 || costs.labels.size() != costs.costs.size() ||
      static_cast<std::size_t>(costs.offsets[n]) != costs.labels.size())
    throw Error("sparse cost-volume filter: offsets do not match the entries");
  for (std::size_t i = 0; i < n; ++i)
    if (costs.offsets[i + 1] < costs.offsets[i])
      throw Error("sparse cost-volume filter: decreasing offsets at pixel " + std::to_string(i));
  for (std::size_t e = 0; e < costs.labels.size(); ++e) {
    if (costs.labels[e] < 0 || costs.labels[e] >= num_labels)
      throw Error("sparse cost-volume filter: entry " + std::to_string(e) + " has label " +
                  std::to_string(costs.labels[e]) + " outside [0, " + std::to_string(num_labels) + ")");
    if (!std::isfinite(costs.costs[e]))
      throw Error("sparse cost-volume filter: entry " + std::to_string(e) + " has a non-finite cost");
  }

  // Guide statistics exactly as GuidedFilter computes them.
  const RowMatrixXf mean_guide = box_filter(guide, r);
  const RowMatrixXf mean_sq = box_filter(guide.array().square().matrix(), r);
  RowMatrixXf inv_var(h, w);
  for (std::size_t i = 0; i < n; ++i) {
    const double mg = mean_guide.data()[i];
    const double var = std::max(0.0, static_cast<double>(mean_sq.data()[i]) - mg * mg);
    inv_var.data()[i] = static_cast<float>(1.0 / (var + options.epsilon));
  }

  CostVolumeTopLabels out;
  out.top = top;
  out.labels.assign(n * m, -1);
  out.costs.assign(n * m, std::numeric_limits<float>::infinity());
  // Small radius, no per-tile cap: pixel by pixel (same result up to float rounding, far fewer operations).
  if (max_tile_labels == 0 && r <= 2) {
    if (r == 0) filter_top_by_pixel<0>(guide, costs, mean_guide, inv_var, top, out);
    if (r == 1) filter_top_by_pixel<1>(guide, costs, mean_guide, inv_var, top, out);
    if (r == 2) filter_top_by_pixel<2>(guide, costs, mean_guide, inv_var, top, out);
    return out;
  }
  const int tiles_y = (h + tile - 1) / tile, tiles_x = (w + tile - 1) / tile;
  tbb::parallel_for(tbb::blocked_range<int>(0, tiles_y * tiles_x, 1), [&](const tbb::blocked_range<int>& range) {
    std::vector<std::int32_t> slot(static_cast<std::size_t>(num_labels), -1), present;
    std::vector<std::int32_t> bucket_begin, fill;
    std::vector<std::int32_t> entry_pixel;
    std::vector<float> entry_cost, slice, guided_in, a, b, best_cost;
    std::vector<std::int32_t> best_label, order, unlisted;
    std::vector<double> mass;
    std::vector<double> sat_p, sat_ip, sat_a, sat_b;
    for (int t = range.begin(); t < range.end(); ++t) {
      const int ty0 = (t / tiles_x) * tile, tx0 = (t % tiles_x) * tile;
      const int ty1 = std::min(h, ty0 + tile), tx1 = std::min(w, tx0 + tile);
      const int ry0 = std::max(0, ty0 - 2 * r), ry1 = std::min(h, ty1 + 2 * r);
      const int rx0 = std::max(0, tx0 - 2 * r), rx1 = std::min(w, tx1 + 2 * r);
      const int ay0 = std::max(0, ty0 - r), ay1 = std::min(h, ty1 + r);
      const int ax0 = std::max(0, tx0 - r), ax1 = std::min(w, tx1 + r);
      const int rh = ry1 - ry0, rw = rx1 - rx0, ah = ay1 - ay0, aw = ax1 - ax0;
      // Labels listed in the dilated tile, bucketed by label (counting sort).
      present.clear();
      for (int y = ry0; y < ry1; ++y)
        for (int x = rx0; x < rx1; ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * w + x;
          for (std::int32_t e = costs.offsets[i]; e < costs.offsets[i + 1]; ++e) {
            const auto l = static_cast<std::size_t>(costs.labels[static_cast<std::size_t>(e)]);
            if (slot[l] < 0) {
              slot[l] = 0;
              present.push_back(static_cast<std::int32_t>(l));
            }
          }
        }
      std::sort(present.begin(), present.end());
      bucket_begin.assign(present.size() + 1, 0);
      for (std::size_t s = 0; s < present.size(); ++s) slot[static_cast<std::size_t>(present[s])] = static_cast<int>(s);
      for (int y = ry0; y < ry1; ++y)
        for (int x = rx0; x < rx1; ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * w + x;
          for (std::int32_t e = costs.offsets[i]; e < costs.offsets[i + 1]; ++e)
            ++bucket_begin[static_cast<std::size_t>(slot[static_cast<std::size_t>(costs.labels[e])]) + 1];
        }
      for (std::size_t s = 0; s < present.size(); ++s) bucket_begin[s + 1] += bucket_begin[s];
      fill.assign(bucket_begin.begin(), bucket_begin.end() - 1);
      entry_pixel.resize(static_cast<std::size_t>(bucket_begin.back()));
      entry_cost.resize(entry_pixel.size());
      for (int y = ry0; y < ry1; ++y)
        for (int x = rx0; x < rx1; ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * w + x;
          for (std::int32_t e = costs.offsets[i]; e < costs.offsets[i + 1]; ++e) {
            const auto s = static_cast<std::size_t>(slot[static_cast<std::size_t>(costs.labels[e])]);
            const auto k = static_cast<std::size_t>(fill[s]++);
            entry_pixel[k] = (y - ry0) * rw + (x - rx0);
            entry_cost[k] = costs.costs[static_cast<std::size_t>(e)];
          }
        }
      for (std::int32_t l : present) slot[static_cast<std::size_t>(l)] = -1;

      const int th = ty1 - ty0, tw = tx1 - tx0;
      // Per tile pixel the m best (cost, label) so far, sorted; labels arrive ascending.
      best_cost.assign(static_cast<std::size_t>(th) * tw * m, std::numeric_limits<float>::infinity());
      best_label.assign(best_cost.size(), -1);
      slice.assign(static_cast<std::size_t>(rh) * rw, 0.0f);
      guided_in.assign(slice.size(), 0.0f);
      a.resize(static_cast<std::size_t>(ah) * aw);
      b.resize(a.size());
      // Slots to filter: all, or the max_tile_labels of largest total −cost in the dilated tile (ascending label).
      order.resize(present.size());
      for (std::size_t s = 0; s < present.size(); ++s) order[s] = static_cast<std::int32_t>(s);
      if (max_tile_labels > 0 && present.size() > static_cast<std::size_t>(max_tile_labels)) {
        mass.assign(present.size(), 0.0);
        for (std::size_t s = 0; s < present.size(); ++s)
          for (std::int32_t k = bucket_begin[s]; k < bucket_begin[s + 1]; ++k)
            mass[s] -= entry_cost[static_cast<std::size_t>(k)];
        std::nth_element(
            order.begin(), order.begin() + max_tile_labels, order.end(),
            [&](std::int32_t u, std::int32_t v) { return mass[u] > mass[v] || (mass[u] == mass[v] && u < v); });
        order.resize(static_cast<std::size_t>(max_tile_labels));
        std::sort(order.begin(), order.end());
      }
      for (const std::int32_t slot_index : order) {
        const auto s = static_cast<std::size_t>(slot_index);
        for (std::int32_t k = bucket_begin[s]; k < bucket_begin[s + 1]; ++k) {
          const auto px = static_cast<std::size_t>(entry_pixel[static_cast<std::size_t>(k)]);
          const float c = entry_cost[static_cast<std::size_t>(k)];
          slice[px] = c;
          const int ly = static_cast<int>(px) / rw, lx = static_cast<int>(px) % rw;
          guided_in[px] = guide(ry0 + ly, rx0 + lx) * c;
        }
        integral(slice.data(), rh, rw, rw, sat_p);
        integral(guided_in.data(), rh, rw, rw, sat_ip);
        // a, b on the tile dilated by r (windows clipped to the image, as box_filter).
        for (int y = ay0; y < ay1; ++y) {
          const int wy0 = std::max(0, y - r), wy1 = std::min(h - 1, y + r) + 1;
          for (int x = ax0; x < ax1; ++x) {
            const int wx0 = std::max(0, x - r), wx1 = std::min(w - 1, x + r) + 1;
            const double inv_count = 1.0 / (double(wy1 - wy0) * double(wx1 - wx0));
            const float mp =
                static_cast<float>(box_sum(sat_p, rw, wy0 - ry0, wy1 - ry0, wx0 - rx0, wx1 - rx0) * inv_count);
            const float mip =
                static_cast<float>(box_sum(sat_ip, rw, wy0 - ry0, wy1 - ry0, wx0 - rx0, wx1 - rx0) * inv_count);
            const float mi = mean_guide(y, x);
            const float ai = (mip - mi * mp) * inv_var(y, x);
            const std::size_t j = static_cast<std::size_t>(y - ay0) * aw + (x - ax0);
            a[j] = ai;
            b[j] = mp - ai * mi;
          }
        }
        integral(a.data(), ah, aw, aw, sat_a);
        integral(b.data(), ah, aw, aw, sat_b);
        const std::int32_t label = present[s];
        for (int y = ty0; y < ty1; ++y) {
          const int wy0 = std::max(0, y - r), wy1 = std::min(h - 1, y + r) + 1;
          for (int x = tx0; x < tx1; ++x) {
            const int wx0 = std::max(0, x - r), wx1 = std::min(w - 1, x + r) + 1;
            const double inv_count = 1.0 / (double(wy1 - wy0) * double(wx1 - wx0));
            const float ma =
                static_cast<float>(box_sum(sat_a, aw, wy0 - ay0, wy1 - ay0, wx0 - ax0, wx1 - ax0) * inv_count);
            const float mb =
                static_cast<float>(box_sum(sat_b, aw, wy0 - ay0, wy1 - ay0, wx0 - ax0, wx1 - ax0) * inv_count);
            const float q = ma * guide(y, x) + mb;
            const std::size_t j = (static_cast<std::size_t>(y - ty0) * tw + (x - tx0)) * m;
            float* bc = best_cost.data() + j;
            std::int32_t* bl = best_label.data() + j;
            if (q < bc[m - 1]) {  // labels ascending: strict < keeps the lower label first on ties
              std::size_t at = m - 1;
              while (at > 0 && q < bc[at - 1]) {
                bc[at] = bc[at - 1];
                bl[at] = bl[at - 1];
                --at;
              }
              bc[at] = q;
              bl[at] = label;
            }
          }
        }
        for (std::int32_t k = bucket_begin[s]; k < bucket_begin[s + 1]; ++k) {
          const auto px = static_cast<std::size_t>(entry_pixel[static_cast<std::size_t>(k)]);
          slice[px] = 0.0f;
          guided_in[px] = 0.0f;
        }
      }
      // The m lowest labels not listed in the dilated tile: their filtered cost is 0 on the whole tile.
      unlisted.clear();
      {
        std::size_t next_present = 0;
        for (std::int32_t l = 0; l < num_labels && unlisted.size() < m; ++l) {
          while (next_present < present.size() && present[next_present] < l) ++next_present;
          if (next_present < present.size() && present[next_present] == l) continue;
          unlisted.push_back(l);
        }
      }
      // Merge the filtered labels and the unlisted ones (cost 0) by (cost, label).
      for (int y = ty0; y < ty1; ++y)
        for (int x = tx0; x < tx1; ++x) {
          const std::size_t j = (static_cast<std::size_t>(y - ty0) * tw + (x - tx0)) * m;
          const float* bc = best_cost.data() + j;
          const std::int32_t* bl = best_label.data() + j;
          const std::size_t o = (static_cast<std::size_t>(y) * w + x) * m;
          std::size_t a = 0, u = 0;
          for (std::size_t slot = 0; slot < m; ++slot) {
            const bool has_a = a < m && bl[a] >= 0, has_u = u < unlisted.size();
            if (!has_a && !has_u) break;
            const bool take_u = has_u && (!has_a || bc[a] > 0.0f || (bc[a] == 0.0f && unlisted[u] < bl[a]));
            if (take_u) {
              out.costs[o + slot] = 0.0f;
              out.labels[o + slot] = unlisted[u++];
            } else {
              out.costs[o + slot] = bc[a];
              out.labels[o + slot] = bl[a++];
            }
          }
        }
    }
  });
  return out;
}

}  // namespace mrf3d
