// mrf3d deblur and mrf3d eval restore end to end: results, determinism, exit codes, no output on error.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "mrf3d/io/read_image.h"
#include "mrf3d/io/write_image.h"
#include "test_data.h"

namespace fs = std::filesystem;
using mrf3d::test::run_cli;
using mrf3d::test::slurp;

namespace {

fs::path images() { return mrf3d::test::shared_data() / "images"; }

// A small prior trained by the CLI, once per process.
const std::string& cli_prior() {
  static const std::string prior = [] {
    const fs::path dir = mrf3d::test::fresh_temp_dir("deblur_cli_prior");
    fs::create_directories(dir / "train");
    for (const char* name : {"test_001.png", "test_002.png", "test_003.png"})
      fs::copy_file(images() / "train400" / name, dir / "train" / name);
    const std::string p = (dir / "p.gmm").string();
    const auto r = run_cli({"gmm", "train", "--images", (dir / "train").string(), "--out", p, "--components", "5",
                            "--patches", "3000", "--iterations", "4", "--seed", "1"});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return p;
  }();
  return prior;
}

bool have_data() {
  return fs::exists(images() / "train400/test_001.png") && fs::exists(images() / "set12/02.png") &&
         fs::exists(images() / "kernels_levin09/levin09_k5.txt");
}

// A w×h crop of House (grey) or a colour image made from three different crops.
mrf3d::ColorImage crop(int w, int h, bool colour) {
  const mrf3d::ColorImage house = mrf3d::read_color_image(images() / "set12/02.png");
  mrf3d::ColorImage out(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) out.at(x, y, c) = house.at(x + 96 + (colour ? 10 * c : 0), y + 96, 0);
  return out;
}

}  // namespace

TEST(DeblurCli, DeblursGreyAndColour) {
  if (!have_data()) GTEST_SKIP() << "shared images not found";
  const fs::path dir = mrf3d::test::fresh_temp_dir("deblur_cli");
  const std::string kernel = (images() / "kernels_levin09/levin09_k5.txt").string();  // 13×13
  const std::string in = (dir / "in.png").string(), out = (dir / "out.png").string();
  mrf3d::write_color_image(in, crop(64, 56, false));
  auto r = run_cli({"deblur", "--kernel", kernel, "--noise", "2.55", "--prior", cli_prior(), "--add-blur", "--seed",
                    "3", in, out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto res = nlohmann::json::parse(r.out);
  EXPECT_EQ(res["channels_deblurred"], 1);
  EXPECT_EQ(res["betas"].size(), 7u);
  EXPECT_GT(res["psnr_deblurred"].get<double>(), res["psnr_blurred"].get<double>() + 2.0) << r.out;
  EXPECT_GT(res["ssim_deblurred"].get<double>(), res["ssim_blurred"].get<double>());
  const mrf3d::ColorImage written = mrf3d::read_color_image(out);
  EXPECT_EQ(written.width(), 64);
  EXPECT_EQ(written.height(), 56);
  const std::string first = slurp(out);
  fs::remove(out);
  ASSERT_EQ(run_cli({"deblur", "--kernel", kernel, "--noise", "2.55", "--prior", cli_prior(), "--add-blur", "--seed",
                     "3", in, out})
                .exit_code,
            0);
  EXPECT_EQ(slurp(out), first) << "same seed, same output";

  // Colour: three channels, each deblurred.
  const std::string cin = (dir / "colour.png").string(), cout = (dir / "colour_out.png").string();
  mrf3d::write_color_image(cin, crop(48, 48, true));
  r = run_cli(
      {"deblur", "--kernel", kernel, "--noise", "2.55", "--prior", cli_prior(), "--add-blur", cin, cout, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  res = nlohmann::json::parse(r.out);
  EXPECT_EQ(res["channels_deblurred"], 3);
  EXPECT_GT(res["psnr_deblurred"].get<double>(), res["psnr_blurred"].get<double>() + 1.0) << r.out;
}

TEST(DeblurCli, BadInputExitsOneWithoutOutput) {
  if (!have_data()) GTEST_SKIP() << "shared images not found";
  const fs::path dir = mrf3d::test::fresh_temp_dir("deblur_cli_bad");
  const std::string kernel = (images() / "kernels_levin09/levin09_k5.txt").string();
  const std::string big_kernel = (images() / "kernels_levin09/levin09_k4.txt").string();  // 27×27
  const std::string in = (dir / "in.png").string(), none = (dir / "none.png").string();
  mrf3d::write_color_image(in, crop(40, 40, false));
  mrf3d::write_color_image(dir / "small.png", crop(20, 20, false));
  std::ofstream(dir / "empty.pgm", std::ios::binary) << "P5\n0 0\n255\n";  // a well-formed image of no pixels
  std::ofstream(dir / "text.png") << "not an image";
  std::ofstream(dir / "empty.txt") << "\n\n";
  std::ofstream(dir / "negative.txt") << "0.5 0.75\n-0.25 0\n";
  std::ofstream(dir / "unnormalised.txt") << "1 1\n1 1\n";
  std::ofstream(dir / "word.txt") << "0.5 x\n0.25 0.25\n";
  const std::string bytes = slurp(cli_prior());
  std::ofstream(dir / "cut.gmm", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  std::string other = bytes;
  ASSERT_GT(other.size(), 40u);
  other[8 + 4 + std::size_t(std::uint8_t(other[8]))] = 2;  // format version 2 (the container layout of binary_file.h)
  std::ofstream(dir / "other.gmm", std::ios::binary) << other;
  const auto k = [&](const std::string& name) { return (dir / name).string(); };
  struct Case {
    std::vector<std::string> args;
    std::string message;
  };
  const std::string& p = cli_prior();
  const std::vector<Case> cases{
      {{"--kernel", kernel, "--noise", "0", "--prior", p, in, none}, "--noise"},
      {{"--kernel", kernel, "--noise", "-1", "--prior", p, in, none}, "--noise"},
      {{"--kernel", kernel, "--noise", "2.55", "--prior", p, k("text.png"), none}, "text.png"},
      {{"--kernel", kernel, "--noise", "2.55", "--prior", p, k("missing.png"), none}, "missing.png"},
      {{"--kernel", kernel, "--noise", "2.55", "--prior", p, k("empty.pgm"), none}, "empty.pgm"},
      {{"--kernel", k("empty.txt"), "--noise", "2.55", "--prior", p, in, none}, "empty.txt"},
      {{"--kernel", k("negative.txt"), "--noise", "2.55", "--prior", p, in, none}, "negative"},
      {{"--kernel", k("unnormalised.txt"), "--noise", "2.55", "--prior", p, in, none}, "unnormalised.txt"},
      {{"--kernel", k("word.txt"), "--noise", "2.55", "--prior", p, in, none}, "word.txt"},
      {{"--kernel", k("missing.txt"), "--noise", "2.55", "--prior", p, in, none}, "missing.txt"},
      {{"--kernel", big_kernel, "--noise", "2.55", "--prior", p, k("small.png"), none}, "larger"},
      {{"--kernel", kernel, "--noise", "2.55", "--prior", k("cut.gmm"), in, none}, "cut.gmm"},
      {{"--kernel", kernel, "--noise", "2.55", "--prior", k("other.gmm"), in, none}, "other.gmm"},
  };
  for (const auto& c : cases) {
    std::vector<std::string> args{"deblur"};
    args.insert(args.end(), c.args.begin(), c.args.end());
    const auto r = run_cli(args);
    EXPECT_EQ(r.exit_code, 1) << c.message << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(none)) << c.message;
  }
  // An unknown method is a usage error.
  EXPECT_EQ(
      run_cli({"deblur", "--kernel", kernel, "--noise", "2.55", "--prior", p, "--method", "magic", in, none}).exit_code,
      2);
  EXPECT_FALSE(fs::exists(none));
}

TEST(EvalRestoreCli, DenoiseAndDeblurWithCsvAndPlot) {
  if (!have_data()) GTEST_SKIP() << "shared images not found";
  const fs::path dir = mrf3d::test::fresh_temp_dir("eval_restore_cli");
  fs::create_directories(dir / "images");
  mrf3d::write_color_image(dir / "images" / "a.png", crop(40, 40, false));
  mrf3d::write_color_image(dir / "images" / "b.png", crop(48, 40, true));
  std::ofstream(dir / "images" / "notes.txt") << "ignored";
  // The PNG plot is drawn with cairo, whose fontconfig keeps caches that LeakSanitizer reports at exit: suppress
  // exactly that library for the child process (nothing else).
  std::ofstream(dir / "lsan.supp") << "leak:libfontconfig\n";
  const char* old_lsan = std::getenv("LSAN_OPTIONS");
  const std::string saved_lsan = old_lsan ? old_lsan : "";
  setenv("LSAN_OPTIONS", ("suppressions=" + (dir / "lsan.supp").string()).c_str(), 1);
  auto r = run_cli({"eval", "restore", "--task", "denoise", "--images", (dir / "images").string(), "--sigma", "25,50",
                    "--prior", cli_prior(), "--out", (dir / "out").string(), "--json"});
  if (old_lsan)
    setenv("LSAN_OPTIONS", saved_lsan.c_str(), 1);
  else
    unsetenv("LSAN_OPTIONS");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto res = nlohmann::json::parse(r.out);
  ASSERT_EQ(res["cases"].size(), 4u);  // 2 images × 2 σ
  ASSERT_EQ(res["mean"].size(), 2u);
  for (const auto& m : res["mean"]) {
    EXPECT_EQ(m["cases"], 2);
    EXPECT_GT(m["methods"]["exact"]["psnr"].get<double>(), m["psnr_input"].get<double>() + 3.0) << m;
    EXPECT_GT(m["methods"]["exact"]["seconds"].get<double>(), 0.0);
  }
  const std::string csv = slurp(dir / "out" / "restore.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 4 * 2);  // header + (input, exact) per case
  EXPECT_NE(csv.find("a.png,25,,exact,"), std::string::npos) << csv;
  const std::string png = slurp(dir / "out" / "restore_psnr.png");
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  // Same seed, same figures (timings aside).
  auto again = nlohmann::json::parse(run_cli({"eval", "restore", "--images", (dir / "images").string(), "--sigma",
                                              "25,50", "--prior", cli_prior(), "--json"})
                                         .out);
  EXPECT_EQ(again["cases"][3]["methods"]["exact"]["psnr"], res["cases"][3]["methods"]["exact"]["psnr"]);

  // Deblurring with two kernels of a given folder and the default 1 % noise.
  fs::create_directories(dir / "kernels");
  for (const char* k : {"levin09_k5.txt", "levin09_k3.txt"})
    fs::copy_file(images() / "kernels_levin09" / k, dir / "kernels" / k);
  r = run_cli({"eval", "restore", "--task", "deblur", "--images", (dir / "images").string(), "--limit", "1",
               "--kernels", (dir / "kernels").string(), "--prior", cli_prior(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  res = nlohmann::json::parse(r.out);
  ASSERT_EQ(res["cases"].size(), 2u);  // 1 image × 2 kernels
  EXPECT_EQ(res["kernels"][0], "levin09_k3.txt");
  EXPECT_DOUBLE_EQ(res["sigmas"][0].get<double>(), 2.55);
  EXPECT_GT(res["mean"][0]["methods"]["exact"]["psnr"].get<double>(), res["mean"][0]["psnr_input"].get<double>() + 1.0)
      << r.out;

  // Errors: no images, unknown method, bad σ.
  fs::create_directories(dir / "none");
  EXPECT_EQ(run_cli({"eval", "restore", "--images", (dir / "none").string(), "--prior", cli_prior()}).exit_code, 1);
  EXPECT_EQ(run_cli({"eval", "restore", "--images", (dir / "images").string(), "--prior", cli_prior(), "--methods",
                     "exact,magic"})
                .exit_code,
            2);
  EXPECT_EQ(run_cli({"eval", "restore", "--images", (dir / "images").string(), "--prior", cli_prior(), "--sigma", "0"})
                .exit_code,
            1);
}

// The indexed-shortlist method through the CLI: an index trained by mrf3d gmm index, eval restore with one run per
// --shortlist m (m = 1 is the indexed method, m = K exact selection with exact rescoring, --rescore-rank 0), the
// denoising default (flat-tail rank 8) labelled as such, mrf3d denoise accepting the method.
TEST(EvalRestoreCli, IndexedShortlistMethods) {
  if (!have_data()) GTEST_SKIP() << "shared images not found";
  const fs::path dir = mrf3d::test::fresh_temp_dir("eval_restore_shortlist");
  fs::create_directories(dir / "images");
  fs::create_directories(dir / "train");
  mrf3d::write_color_image(dir / "images" / "a.png", crop(40, 40, false));
  for (const char* name : {"test_004.png", "test_005.png"})
    fs::copy_file(images() / "train400" / name, dir / "train" / name);
  const std::string index = (dir / "p.epll-index").string();
  auto r = run_cli({"gmm", "index", "--prior", cli_prior(), "--images", (dir / "train").string(), "--crop", "48",
                    "--sigmas", "25", "--patches-per-tree", "2000", "--depth", "6", "--out", index, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_cli({"eval", "restore", "--images", (dir / "images").string(), "--sigma", "25", "--prior", cli_prior(),
               "--index", index, "--methods", "exact,indexed,indexed-shortlist", "--shortlist", "1,5", "--rescore-rank",
               "0", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto res = nlohmann::json::parse(r.out);
  ASSERT_EQ(res["methods"].size(), 4u);
  EXPECT_EQ(res["methods"][2], "indexed-shortlist-m1");
  EXPECT_EQ(res["methods"][3], "indexed-shortlist-m5");
  const auto& m = res["cases"][0]["methods"];
  EXPECT_EQ(m["indexed-shortlist-m1"]["psnr"], m["indexed"]["psnr"]);
  // K = 5 candidates: exact EPLL's choices; only the indexed z-step's low-rank Wiener filters differ (gain < 1e-3).
  EXPECT_NEAR(m["indexed-shortlist-m5"]["psnr"].get<double>(), m["exact"]["psnr"].get<double>(), 0.02) << r.out;
  r = run_cli({"eval", "restore", "--images", (dir / "images").string(), "--sigma", "25", "--prior", cli_prior(),
               "--index", index, "--methods", "indexed-shortlist", "--shortlist", "2", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["methods"][0], "indexed-shortlist-r8");
  // m larger than K, or 0: usage errors.
  EXPECT_EQ(run_cli({"eval", "restore", "--images", (dir / "images").string(), "--prior", cli_prior(), "--index", index,
                     "--methods", "indexed-shortlist", "--shortlist", "6"})
                .exit_code,
            2);
  EXPECT_EQ(run_cli({"eval", "restore", "--images", (dir / "images").string(), "--prior", cli_prior(), "--index", index,
                     "--methods", "indexed-shortlist", "--shortlist", "0"})
                .exit_code,
            2);
  const std::string in = (dir / "images" / "a.png").string(), out = (dir / "out.png").string();
  r = run_cli({"denoise", "--sigma", "25", "--prior", cli_prior(), "--index", index, "--method", "indexed-shortlist",
               "--shortlist", "2", "--add-noise", in, out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto den = nlohmann::json::parse(r.out);
  EXPECT_EQ(den["method"], "indexed-shortlist");
  EXPECT_GT(den["psnr_denoised"].get<double>(), den["psnr_noisy"].get<double>() + 3.0);
  // The index search options of eval restore are also denoise's (and deblur's).
  r = run_cli({"denoise", "--sigma", "25", "--prior", cli_prior(), "--index", index, "--method", "indexed",
               "--index-leaf-classes", "1", "--index-radius", "2", "--add-noise", in, out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_GT(nlohmann::json::parse(r.out)["psnr_denoised"].get<double>(), den["psnr_noisy"].get<double>() + 3.0);
  EXPECT_EQ(run_cli({"denoise", "--sigma", "25", "--prior", cli_prior(), "--index", index, "--method", "indexed",
                     "--index-leaf-classes", "0", in, (dir / "none.png").string()})
                .exit_code,
            2);
  EXPECT_FALSE(fs::exists(dir / "none.png"));
  fs::remove_all(dir);
}
