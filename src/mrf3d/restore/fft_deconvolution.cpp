#include "mrf3d/restore/fft_deconvolution.h"

#include <fftw3.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <string>
#include <utility>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

// ---- FFTW plans: one r2c/c2r pair per size, made once, executed on fresh aligned arrays (fftwf_execute_dft_*
// with new arrays is thread-safe; planning is not, hence the mutex). ----
struct Plans {
  fftwf_plan forward = nullptr;   // real → half-complex
  fftwf_plan backward = nullptr;  // half-complex → real (destroys its input)
};

struct FftwFree {
  void operator()(void* p) const noexcept { fftwf_free(p); }
};
template <class T>
using FftwBuffer = std::unique_ptr<T[], FftwFree>;

template <class T>
FftwBuffer<T> fftw_buffer(std::size_t n) {
  T* p = static_cast<T*>(fftwf_malloc(sizeof(T) * std::max<std::size_t>(n, 1)));
  if (p == nullptr) throw Error("fft_deconvolve_step: out of memory for the FFT buffers");
  return FftwBuffer<T>(p);
}

// Every plan made in this process, destroyed at exit (no call is in flight then).
struct PlanCache {
  std::mutex mutex;                            // guards plans and FFTW planning
  std::map<std::pair<int, int>, Plans> plans;  // (n_slow, n_fast) → plans
  ~PlanCache() {
    for (auto& [size, p] : plans) {
      fftwf_destroy_plan(p.forward);
      fftwf_destroy_plan(p.backward);
    }
    fftwf_cleanup();
  }
};

// n_slow × n_fast real arrays (FFTW row-major); the complex side is n_slow × (n_fast/2 + 1).
const Plans& plans_for(int n_slow, int n_fast) {
  static PlanCache cache;
  std::lock_guard<std::mutex> lock(cache.mutex);
  auto it = cache.plans.find({n_slow, n_fast});
  if (it != cache.plans.end()) return it->second;
  const std::size_t n_real = static_cast<std::size_t>(n_slow) * n_fast;
  const std::size_t n_complex = static_cast<std::size_t>(n_slow) * (n_fast / 2 + 1);
  auto real = fftw_buffer<float>(n_real);
  auto spec = fftw_buffer<fftwf_complex>(n_complex);
  Plans p;
  p.forward = fftwf_plan_dft_r2c_2d(n_slow, n_fast, real.get(), spec.get(), FFTW_ESTIMATE);
  p.backward = fftwf_plan_dft_c2r_2d(n_slow, n_fast, spec.get(), real.get(), FFTW_ESTIMATE);
  if (p.forward == nullptr || p.backward == nullptr) {
    if (p.forward != nullptr) fftwf_destroy_plan(p.forward);
    if (p.backward != nullptr) fftwf_destroy_plan(p.backward);
    throw Error("fft_deconvolve_step: FFTW could not plan a " + std::to_string(n_fast) + "x" + std::to_string(n_slow) +
                " transform");
  }
  return cache.plans.emplace(std::make_pair(n_slow, n_fast), p).first->second;
}

// The smallest n' ≥ n whose prime factors are 2, 3, 5 and 7 (sizes FFTW handles fastest).
int fft_friendly(int n) {
  for (int m = std::max(n, 1);; ++m) {
    int r = m;
    for (int f : {2, 3, 5, 7})
      while (r % f == 0) r /= f;
    if (r == 1) return m;
  }
}

// 1-D periodic extension of length n → big with `before` samples in front: output index t holds the signal at
// t − before; past the end (a wrap region of length e = big − n) the extension of the right edge is cross-faded
// into the extension of the left edge with a raised cosine, so the periodic signal is continuous everywhere.
// Returns, per output index, (source a, source b, weight of b).
struct Tap {
  int a;    // first source sample
  int b;    // second source sample
  float s;  // weight of b; a has 1 − s
};
std::vector<Tap> extension_taps(int n, int big, int before, ImageBoundary boundary) {
  std::vector<Tap> taps(static_cast<std::size_t>(big));
  const int e = big - n;
  for (int t = 0; t < big; ++t) {
    const int i = t - before;  // signal index, may be outside [0, n)
    if (i >= 0 && i < n) {
      taps[t] = {i, i, 0.0f};
      continue;
    }
    // Position in the wrap region, 0 just after sample n−1 ... e−1 just before sample 0.
    const int q = i >= n ? i - n : i + e;
    const float s = static_cast<float>(0.5 - 0.5 * std::cos(std::numbers::pi * (q + 0.5) / e));
    taps[t] = {map_boundary_index(n + q, n, boundary), map_boundary_index(q - e, n, boundary), s};
  }
  return taps;
}

void check_inputs(const Eigen::MatrixXf& y, const BlurKernel& kernel, const Eigen::MatrixXf& zbar,
                  const Eigen::MatrixXf& weight, float lambda, float beta) {
  const auto size_text = [](const Eigen::MatrixXf& m) {
    return std::to_string(m.cols()) + "x" + std::to_string(m.rows());
  };
  if (y.size() == 0) throw Error("deconvolution x-step: the observation y is empty");
  if (zbar.rows() != y.rows() || zbar.cols() != y.cols())
    throw Error("deconvolution x-step: zbar is " + size_text(zbar) + " but y is " + size_text(y));
  if (weight.rows() != y.rows() || weight.cols() != y.cols())
    throw Error("deconvolution x-step: weight is " + size_text(weight) + " but y is " + size_text(y));
  if (!y.allFinite()) throw Error("deconvolution x-step: y has non-finite values");
  if (!zbar.allFinite()) throw Error("deconvolution x-step: zbar has non-finite values");
  if (!weight.allFinite() || weight.minCoeff() < 0.0f)
    throw Error("deconvolution x-step: weight has negative or non-finite values");
  if (!(lambda > 0.0f) || !std::isfinite(lambda))
    throw Error("deconvolution x-step: lambda " + std::to_string(lambda) + " is not a positive finite number");
  if (!(beta >= 0.0f) || !std::isfinite(beta))
    throw Error("deconvolution x-step: beta " + std::to_string(beta) + " is not a non-negative finite number");
  if (kernel.weights.size() == 0) throw InputError(kernel.source, "", "the kernel is empty");
  if (kernel.weights.rows() > y.rows() || kernel.weights.cols() > y.cols())
    throw InputError(kernel.source, "",
                     "the " + std::to_string(kernel.weights.cols()) + "x" + std::to_string(kernel.weights.rows()) +
                         " kernel is larger than the " + size_text(y) + " image");
}

}  // namespace

Eigen::MatrixXf fft_deconvolve_step(const Eigen::MatrixXf& y, const BlurKernel& kernel, const Eigen::MatrixXf& zbar,
                                    const Eigen::MatrixXf& weight, float lambda, float beta,
                                    const FftDeconvolutionOptions& options) {
  check_inputs(y, kernel, zbar, weight, lambda, beta);
  if (options.pad < -1) throw Error("fft_deconvolve_step: pad " + std::to_string(options.pad) + " is negative");
  const int h = static_cast<int>(y.rows());
  const int w = static_cast<int>(y.cols());
  const int kh = static_cast<int>(kernel.weights.rows());
  const int kw = static_cast<int>(kernel.weights.cols());
  const bool circular = options.boundary == ImageBoundary::kCircular;
  const int pad = circular ? 0 : (options.pad >= 0 ? options.pad : std::max(kh, kw));
  const int big_h = circular ? h : fft_friendly(h + 2 * pad);
  const int big_w = circular ? w : fft_friendly(w + 2 * pad);
  // Column-major big_h×big_w is FFTW row-major with the columns slow: n_slow = big_w, n_fast = big_h.
  const int n_slow = big_w;
  const int n_fast = big_h;
  const int n_half = n_fast / 2 + 1;
  const std::size_t n_real = static_cast<std::size_t>(n_slow) * n_fast;
  const std::size_t n_complex = static_cast<std::size_t>(n_slow) * n_half;
  const Plans& plans = plans_for(n_slow, n_fast);

  auto y_real = fftw_buffer<float>(n_real);
  auto z_real = fftw_buffer<float>(n_real);
  auto k_real = fftw_buffer<float>(n_real);
  auto y_spec = fftw_buffer<fftwf_complex>(n_complex);
  auto z_spec = fftw_buffer<fftwf_complex>(n_complex);
  auto k_spec = fftw_buffer<fftwf_complex>(n_complex);

  // Padded, periodic-continuous copies of y and z̄ (separable: the cross-fade along columns, then along rows).
  const std::vector<Tap> row_taps = extension_taps(h, big_h, pad, options.boundary);
  const std::vector<Tap> col_taps = extension_taps(w, big_w, pad, options.boundary);
  const auto extend = [&](const Eigen::MatrixXf& src, float* dst) {
    Eigen::Map<Eigen::MatrixXf> out(dst, big_h, big_w);
    for (int v = 0; v < big_w; ++v) {
      const Tap& c = col_taps[v];
      for (int u = 0; u < big_h; ++u) {
        const Tap& r = row_taps[u];
        const float top = (1.0f - r.s) * src(r.a, c.a) + r.s * src(r.b, c.a);
        const float bottom = (1.0f - r.s) * src(r.a, c.b) + r.s * src(r.b, c.b);
        out(u, v) = (1.0f - c.s) * top + c.s * bottom;
      }
    }
  };
  // The kernel with its centre at (0, 0), wrapped (circular shift).
  const auto place_kernel = [&] {
    Eigen::Map<Eigen::MatrixXf> out(k_real.get(), big_h, big_w);
    out.setZero();
    for (int b = 0; b < kw; ++b)
      for (int a = 0; a < kh; ++a)
        out(map_boundary_index(a - kernel.centre_row(), big_h, ImageBoundary::kCircular),
            map_boundary_index(b - kernel.centre_col(), big_w, ImageBoundary::kCircular)) += kernel.weights(a, b);
  };
  tbb::parallel_invoke(
      [&] {
        extend(y, y_real.get());
        fftwf_execute_dft_r2c(plans.forward, y_real.get(), y_spec.get());
      },
      [&] {
        extend(zbar, z_real.get());
        fftwf_execute_dft_r2c(plans.forward, z_real.get(), z_spec.get());
      },
      [&] {
        place_kernel();
        fftwf_execute_dft_r2c(plans.forward, k_real.get(), k_spec.get());
      });

  const float bw = beta * weight.maxCoeff();
  const float scale = 1.0f / static_cast<float>(n_real);  // FFTW transforms are unnormalised
  auto* ys = reinterpret_cast<std::complex<float>*>(y_spec.get());
  const auto* zs = reinterpret_cast<const std::complex<float>*>(z_spec.get());
  const auto* ks = reinterpret_cast<const std::complex<float>*>(k_spec.get());
  for (std::size_t i = 0; i < n_complex; ++i) {
    const std::complex<float> k = ks[i];
    const float denom = lambda * std::norm(k) + bw;
    ys[i] = denom > 1e-20f ? (lambda * std::conj(k) * ys[i] + bw * zs[i]) * (scale / denom) : 0.0f;
  }
  fftwf_execute_dft_c2r(plans.backward, y_spec.get(), y_real.get());
  const Eigen::Map<const Eigen::MatrixXf> x_big(y_real.get(), big_h, big_w);
  return x_big.block(pad, pad, h, w);
}

Eigen::MatrixXf solve_deconvolution_step_cg(const Eigen::MatrixXf& y, const BlurKernel& kernel,
                                            const Eigen::MatrixXf& zbar, const Eigen::MatrixXf& weight, float lambda,
                                            float beta, const Eigen::MatrixXf& initial,
                                            const DeconvolutionCgOptions& options, int* iterations_used) {
  check_inputs(y, kernel, zbar, weight, lambda, beta);
  if (options.max_iterations < 1)
    throw Error("deconvolution CG: max_iterations " + std::to_string(options.max_iterations) + " is below 1");
  if (!(options.tolerance > 0.0)) throw Error("deconvolution CG: tolerance must be positive");
  if (initial.size() != 0 && (initial.rows() != y.rows() || initial.cols() != y.cols()))
    throw Error("deconvolution CG: the initial x is " + std::to_string(initial.cols()) + "x" +
                std::to_string(initial.rows()) + " but y is " + std::to_string(y.cols()) + "x" +
                std::to_string(y.rows()));
  using Mat = Eigen::MatrixXd;
  const double lam = lambda;
  const Mat bw = static_cast<double>(beta) * weight.cast<double>();
  const auto apply = [&](const Mat& x) -> Mat {
    const Mat kx = blur_image<double>(x, kernel, options.boundary);
    return lam * blur_image_adjoint<double>(kx, kernel, options.boundary) + bw.cwiseProduct(x);
  };
  const Mat rhs = lam * blur_image_adjoint<double>(y.cast<double>(), kernel, options.boundary) +
                  bw.cwiseProduct(zbar.cast<double>());
  Mat x = initial.size() != 0 ? initial.cast<double>() : y.cast<double>();
  Mat r = rhs - apply(x);
  Mat p = r;
  double rr = r.squaredNorm();
  const double stop = options.tolerance * options.tolerance * rhs.squaredNorm();
  int it = 0;
  while (it < options.max_iterations && rr > stop) {
    const Mat ap = apply(p);
    const double pap = p.cwiseProduct(ap).sum();
    if (!(pap > 0.0)) break;  // the operator is singular along p: no further progress
    const double alpha = rr / pap;
    x += alpha * p;
    r -= alpha * ap;
    const double rr_new = r.squaredNorm();
    p = r + (rr_new / rr) * p;
    rr = rr_new;
    ++it;
  }
  if (iterations_used != nullptr) *iterations_used = it;
  return x.cast<float>();
}

}  // namespace mrf3d
