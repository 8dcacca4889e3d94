// mrf3d denoise: EPLL denoising of an 8-bit image under white Gaussian noise (σ on the 0–255 scale).
// Grey images (R = G = B) are denoised once; colour images channel by channel (R, G, B independently, as seed
// §5.5.3 does for deblurring). --add-noise first corrupts the input with N(0, σ²) per value (not clamped, not
// quantised, as in the denoising benchmarks) and then reports PSNR / SSIM of the noisy and the written image
// against the input.
#include <algorithm>
#include <chrono>
#include <random>

#include "cli_common.h"
#include "mrf3d/io/read_image.h"
#include "mrf3d/io/write_image.h"
#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/epll_methods.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/grey_image.h"
#include "mrf3d/restore/image_metrics.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"
#include "mrf3d/util/random.h"
#include "restore_cli_common.h"

namespace mrf3d::cli {

void register_denoise(Registration r) {
  struct Args {
    std::string in, out, prior, method = "exact", index, patch_stride;
    double sigma = 0, lambda_factor = 0;
    int shortlist = kDefaultEpllDenoiseShortlist, rescore_rank = kDefaultEpllRescoreRank, zstep_rank = 0;
    bool add_noise = false, no_pairwise = false;
    int full_scan_iterations = kDefaultEpllDenoiseFullScanIterations;  // indexed-shortlist's other candidate
    int previous_radius = kDefaultEpllDenoisePreviousRadius;           // sources (ignored by the other methods)
    EpllIndexSearch search;  // indexed methods: --index-* options (pairwise is set by the method)
  };
  auto args = std::make_shared<Args>();
  CLI::App* sub = r.root.add_subcommand("denoise", "EPLL denoising (Zoran & Weiss GMM patch prior) of an 8-bit image");
  sub->add_option("in", args->in, "Input image (PNG, JPEG, PGM, PPM)")->required();
  sub->add_option("out", args->out, "Output image (8-bit PNG)")->required();
  sub->add_option("--sigma", args->sigma, "Noise standard deviation on the 0-255 scale")->required();
  sub->add_option("--prior", args->prior, "GMM patch prior (.gmm, from mrf3d gmm train)")->required();
  sub->add_option("--method", args->method, "Dominant-Gaussian search (" + describe_epll_methods() + ")");
  sub->add_option("--index", args->index,
                  "EPLL index for the indexed methods (default: beside the prior, .epll-index)");
  sub->add_flag("--no-pairwise", args->no_pairwise, "Indexed: unary term only (same as --method indexed-unary)");
  CLI::Option* shortlist_opt =
      sub->add_option("--shortlist", args->shortlist,
                      "indexed-shortlist: index candidates per patch scored exactly, the best kept (default " +
                          std::to_string(kDefaultEpllDenoiseShortlist) + ", at most K, on a stride-" +
                          std::to_string(kDefaultEpllDenoisePatchStride) + " patch grid)")
          ->check(CLI::Range(1, 100000));
  sub->add_option("--rescore-rank", args->rescore_rank,
                  "indexed-shortlist: flat-tail rescoring with r exact eigen-directions per component (0 = exact; "
                  "default 8)")
      ->check(CLI::Range(0, 100000));
  sub->add_option("--zstep-rank", args->zstep_rank,
                  "indexed methods: flat-tail Wiener z-step with r exact eigen-directions per component (0 = full "
                  "filter; default 0)")
      ->check(CLI::Range(0, 100000));
  sub->add_option("--patch-stride", args->patch_stride,
                  "indexed methods: patch sub-sampling, S or SYxSX (rows x columns): each iteration uses the patches "
                  "of a stride-S grid (offset cycling, borders kept; 1 = every patch; default " +
                      std::to_string(kDefaultEpllDenoisePatchStride) +
                      " for indexed-shortlist with the default --shortlist, else 1)");
  sub->add_option("--lambda-factor", args->lambda_factor,
                  "Data weight lambda = factor / sigma^2 (0 = patch dimension, 64, as Zoran & Weiss)")
      ->check(CLI::NonNegativeNumber);
  sub->add_flag("--add-noise", args->add_noise, "Add N(0, sigma²) noise (--seed) first and report PSNR/SSIM");
  add_index_search_options(*sub, args->search);
  add_shortlist_source_options(*sub, args->full_scan_iterations, args->previous_radius);
  add_common_options(*sub, r.common);
  sub->callback([args, shortlist_opt, &run = r.run, &common = r.common] {
    run = [args, shortlist_opt, &common] {
      if (!(args->sigma > 0) || !std::isfinite(args->sigma))
        throw InputError("--sigma", "", "noise level must be a positive number, got " + std::to_string(args->sigma));
      const std::string method = args->method == "indexed" && args->no_pairwise ? "indexed-unary" : args->method;
      find_epll_method(method);  // unknown name: usage error before any work
      int stride_y = 1, stride_x = 1;
      if (!args->patch_stride.empty())
        parse_patch_stride(args->patch_stride, stride_y, stride_x);
      else if (method == "indexed-shortlist" && shortlist_opt->count() == 0)
        stride_y = stride_x = kDefaultEpllDenoisePatchStride;  // the default configuration (m, stride) together
      const GaussianMixture prior = read_gaussian_mixture(args->prior);
      // The default m, at most K (a small prior has fewer components).
      const int shortlist = shortlist_opt->count() > 0 ? args->shortlist : default_epll_denoise_shortlist(prior.size());
      const EpllDenoiser denoiser = make_epll_denoiser(method, {.prior = &prior,
                                                                .prior_path = args->prior,
                                                                .task = EpllTask::kDenoise,
                                                                .index_path = args->index,
                                                                .search = args->search,
                                                                .shortlist = shortlist,
                                                                .rescore_rank = args->rescore_rank,
                                                                .zstep_rank = args->zstep_rank,
                                                                .patch_stride_y = stride_y,
                                                                .patch_stride_x = stride_x,
                                                                .full_scan_iterations = args->full_scan_iterations,
                                                                .previous_label_radius = args->previous_radius});
      const ColorImage image = read_restore_input(args->in, prior);
      const std::vector<Eigen::MatrixXf> clean = image_planes(image);
      const int channels = static_cast<int>(clean.size());
      std::vector<Eigen::MatrixXf> noisy, out;
      const float sigma = static_cast<float>(args->sigma / 255.0);
      noisy = clean;
      if (args->add_noise) {
        Rng rng(common.seed);
        std::normal_distribution<float> noise(0.0f, sigma);
        for (auto& ch : noisy)
          for (Eigen::Index i = 0; i < ch.size(); ++i) ch(i) += noise(rng);
      }
      EpllOptions options;
      options.lambda_factor = args->lambda_factor;
      EpllDiagnostics total, diag;
      const auto t0 = std::chrono::steady_clock::now();
      {
        ProgressBar bar("denoise", channels * options.beta_factors.size() * options.iterations_per_beta);
        options.on_iteration = [&] { bar.advance(); };
        for (int c = 0; c < channels; ++c) {
          out.push_back(naming_input(args->in, [&] { return denoiser(noisy[c], sigma, options, &diag); }));
          add_stage_times(total, diag);
        }
      }
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const ColorImage result = planes_to_image(out);
      std::vector<Eigen::MatrixXf> written;  // what was written, back as planes (quantised to 8 bits)
      for (int c = 0; c < channels; ++c) written.push_back(to_grey_image(result, c));
      write_color_image(args->out, result);
      nlohmann::json json{{"out", args->out},
                          {"method", method},
                          {"width", image.width()},
                          {"height", image.height()},
                          {"channels_denoised", channels},
                          {"sigma", args->sigma},
                          {"components", prior.size()},
                          {"patches_per_iteration", diag.patches},
                          {"seconds", secs},
                          {"z_step_seconds", total.z_step_seconds},
                          {"x_step_seconds", total.x_step_seconds},
                          {"selection_seconds", total.selection_seconds},
                          {"precompute_seconds", total.precompute_seconds}};
      if (args->add_noise) {
        json["psnr_noisy"] = planes_psnr(clean, noisy);
        json["psnr_denoised"] = planes_psnr(clean, written);
        if (image.width() >= 11 && image.height() >= 11) {
          json["ssim_noisy"] = planes_ssim(clean, noisy);
          json["ssim_denoised"] = planes_ssim(clean, written);
        }
      }
      print_result(common, json);
      return 0;
    };
  });
}

}  // namespace mrf3d::cli
