// mrf3d deblur: EPLL non-blind deconvolution of an 8-bit image blurred by a known kernel (Levin-style text file)
// with white Gaussian noise (σ on the 0–255 scale). Grey images (R = G = B) are deblurred once; colour images
// channel by channel (R, G, B independently, as seed §5.5.3). --add-blur first blurs the input with the kernel
// (symmetric boundary) and adds N(0, σ²) per value (--seed; not clamped, not quantised), then reports PSNR / SSIM
// of the blurred and of the written image against the input.
#include <chrono>
#include <random>

#include "cli_common.h"
#include "mrf3d/io/read_image.h"
#include "mrf3d/io/write_image.h"
#include "mrf3d/restore/blur_kernel.h"
#include "mrf3d/restore/epll_deblur.h"
#include "mrf3d/restore/epll_methods.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"
#include "mrf3d/util/random.h"
#include "restore_cli_common.h"

namespace mrf3d::cli {

void register_deblur(Registration r) {
  struct Args {
    std::string in, out, kernel, prior, method = "exact";
    double noise = 0, lambda_factor = 0;
    int cg_iterations = 20, shortlist = 8, rescore_rank = 0;
    bool add_blur = false;
    EpllIndexSearch search;  // indexed methods: --index-* options (pairwise is set by the method)
  };
  auto args = std::make_shared<Args>();
  CLI::App* sub =
      r.root.add_subcommand("deblur", "EPLL non-blind deblurring (Zoran & Weiss GMM patch prior) of an 8-bit image");
  sub->add_option("in", args->in, "Input image (PNG, JPEG, PGM, PPM)")->required();
  sub->add_option("out", args->out, "Output image (8-bit PNG)")->required();
  sub->add_option("--kernel", args->kernel, "Blur kernel: text, one row per line, non-negative, summing to 1")
      ->required();
  sub->add_option("--noise", args->noise, "Noise standard deviation on the 0-255 scale (2.55 = 1 %)")->required();
  sub->add_option("--prior", args->prior, "GMM patch prior (.gmm, from mrf3d gmm train)")->required();
  std::string names;
  for (const EpllMethod& m : epll_methods()) names += (names.empty() ? "" : ", ") + m.name + ": " + m.description;
  sub->add_option("--method", args->method, "Dominant-Gaussian search (" + names + ")");
  sub->add_option("--lambda-factor", args->lambda_factor,
                  "Data weight lambda = factor / sigma^2 (0 = patch dimension, 64, as Zoran & Weiss)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option(
         "--cg-iterations", args->cg_iterations,
         "Conjugate-gradient iterations after each FFT x-step on the exact border model (default 20; 0 = FFT only)")
      ->check(CLI::Range(0, 10000));
  sub->add_option("--shortlist", args->shortlist,
                  "indexed-shortlist: index candidates per patch scored exactly, the best kept (default 8)")
      ->check(CLI::Range(1, 100000));
  sub->add_option("--rescore-rank", args->rescore_rank,
                  "indexed-shortlist: flat-tail rescoring with r exact eigen-directions per component (0 = exact)")
      ->check(CLI::Range(0, 100000));
  sub->add_flag("--add-blur", args->add_blur,
                "Blur the input with the kernel and add N(0, noise²) (--seed) first; report PSNR/SSIM");
  add_index_search_options(*sub, args->search);
  add_common_options(*sub, r.common);
  sub->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      if (!(args->noise > 0) || !std::isfinite(args->noise))
        throw InputError("--noise", "", "noise level must be a positive number, got " + std::to_string(args->noise));
      find_epll_method(args->method);  // unknown name: usage error before any work
      const BlurKernel kernel = read_blur_kernel(args->kernel);
      const GaussianMixture prior = read_gaussian_mixture(args->prior);
      const ColorImage image = read_restore_input(args->in, prior);
      if (kernel.weights.cols() > image.width() || kernel.weights.rows() > image.height())
        throw InputError(args->kernel, "",
                         "the " + std::to_string(kernel.weights.cols()) + "x" + std::to_string(kernel.weights.rows()) +
                             " kernel is larger than the " + std::to_string(image.width()) + "x" +
                             std::to_string(image.height()) + " image " + args->in);
      const EpllComponentSelector selector = make_epll_selector(args->method, {.prior = &prior,
                                                                               .prior_path = args->prior,
                                                                               .task = EpllTask::kDeblur,
                                                                               .index_path = {},
                                                                               .search = args->search,
                                                                               .shortlist = args->shortlist,
                                                                               .rescore_rank = args->rescore_rank});
      const std::vector<Eigen::MatrixXf> clean = image_planes(image);
      const int channels = static_cast<int>(clean.size());
      const float sigma = static_cast<float>(args->noise / 255.0);
      std::vector<Eigen::MatrixXf> blurred = clean, out;
      if (args->add_blur) {
        Rng rng(common.seed);
        std::normal_distribution<float> noise(0.0f, sigma);
        for (auto& ch : blurred) {
          ch = blur_image(ch, kernel);
          for (Eigen::Index i = 0; i < ch.size(); ++i) ch(i) += noise(rng);
        }
      }
      EpllOptions options = epll_deblur_options();
      options.lambda_factor = args->lambda_factor;
      options.select_components = selector;
      EpllDeconvolutionOptions x_step;
      x_step.cg_iterations = args->cg_iterations;
      EpllDiagnostics total, diag;
      const auto t0 = std::chrono::steady_clock::now();
      {
        ProgressBar bar("deblur", channels * options.beta_factors.size() * options.iterations_per_beta);
        options.on_iteration = [&] { bar.advance(); };
        for (int c = 0; c < channels; ++c) {
          out.push_back(naming_input(
              args->in, [&] { return epll_deblur(blurred[c], kernel, sigma, prior, options, x_step, &diag); }));
          add_stage_times(total, diag);
        }
      }
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const ColorImage result = planes_to_image(out);
      write_color_image(args->out, result);
      nlohmann::json json{{"out", args->out},
                          {"method", args->method},
                          {"kernel", args->kernel},
                          {"kernel_width", kernel.weights.cols()},
                          {"kernel_height", kernel.weights.rows()},
                          {"width", image.width()},
                          {"height", image.height()},
                          {"channels_deblurred", channels},
                          {"noise", args->noise},
                          {"components", prior.size()},
                          {"betas", diag.betas},
                          {"cg_iterations", args->cg_iterations},
                          {"seconds", secs},
                          {"z_step_seconds", total.z_step_seconds},
                          {"selection_seconds", total.selection_seconds},
                          {"x_step_seconds", total.x_step_seconds},
                          {"precompute_seconds", total.precompute_seconds}};
      if (args->add_blur) {
        std::vector<Eigen::MatrixXf> written_planes;
        for (int c = 0; c < channels; ++c) written_planes.push_back(to_grey_image(result, c));
        json["psnr_blurred"] = planes_psnr(clean, blurred);
        json["psnr_deblurred"] = planes_psnr(clean, written_planes);
        if (image.width() >= 11 && image.height() >= 11) {
          json["ssim_blurred"] = planes_ssim(clean, blurred);
          json["ssim_deblurred"] = planes_ssim(clean, written_planes);
        }
      }
      print_result(common, json);
      return 0;
    };
  });
}

}  // namespace mrf3d::cli
