// mrf3d gmm train / info and mrf3d denoise end to end: results, exit codes, no output on error.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "mrf3d/io/read_image.h"
#include "mrf3d/io/write_image.h"
#include "test_data.h"

namespace fs = std::filesystem;
using mrf3d::test::run_cli;
using mrf3d::test::slurp;

namespace {}  // namespace

TEST(RestoreCli, TrainThenDenoise) {
  const fs::path data = mrf3d::test::shared_data() / "images";
  if (!fs::exists(data / "train400/test_001.png") || !fs::exists(data / "set12/02.png"))
    GTEST_SKIP() << "shared images not found";
  const fs::path dir = mrf3d::test::fresh_temp_dir("restore_cli");
  fs::create_directories(dir / "train");
  for (const char* name : {"test_001.png", "test_002.png", "test_003.png"})
    fs::copy_file(data / "train400" / name, dir / "train" / name);
  const std::string prior = (dir / "p.gmm").string();
  auto r = run_cli({"gmm", "train", "--images", (dir / "train").string(), "--out", prior, "--components", "4",
                    "--patches", "3000", "--iterations", "4", "--seed", "1", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto trained = nlohmann::json::parse(r.out);
  EXPECT_EQ(trained["components"], 4);
  EXPECT_EQ(trained["images"], 3);
  r = run_cli({"gmm", "info", prior, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["dimension"], 64);

  // A 64×64 crop of House as the input.
  const mrf3d::ColorImage house = mrf3d::read_color_image(data / "set12/02.png");
  mrf3d::ColorImage crop(64, 64, 3);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x)
      for (int c = 0; c < 3; ++c) crop.at(x, y, c) = house.at(x + 96, y + 96, c);
  const std::string in = (dir / "in.png").string(), out = (dir / "out.png").string();
  mrf3d::write_color_image(in, crop);
  r = run_cli({"denoise", "--sigma", "25", "--prior", prior, "--add-noise", "--seed", "3", in, out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto res = nlohmann::json::parse(r.out);
  EXPECT_EQ(res["channels_denoised"], 1);
  EXPECT_GT(res["psnr_denoised"].get<double>(), res["psnr_noisy"].get<double>() + 5.0) << r.out;
  EXPECT_GT(res["ssim_denoised"].get<double>(), res["ssim_noisy"].get<double>());
  EXPECT_EQ(mrf3d::read_color_image(out).width(), 64);
  const std::string first = slurp(out);
  fs::remove(out);
  ASSERT_EQ(run_cli({"denoise", "--sigma", "25", "--prior", prior, "--add-noise", "--seed", "3", in, out}).exit_code,
            0);
  EXPECT_EQ(slurp(out), first) << "same seed, same output";

  // Failures: exit 1, a message naming the problem, no output.
  const std::string none = (dir / "none.png").string();
  std::ofstream(dir / "text.png") << "not an image";
  const std::string bytes = slurp(prior);
  std::ofstream(dir / "cut.gmm", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  mrf3d::write_color_image(dir / "tiny.png", mrf3d::ColorImage(5, 5, 3, 128));
  struct Case {
    std::vector<std::string> args;
    std::string message;
  };
  const std::vector<Case> cases{
      {{"--sigma", "0", "--prior", prior, in, none}, "--sigma"},
      {{"--sigma", "-5", "--prior", prior, in, none}, "--sigma"},
      {{"--sigma", "25", "--prior", prior, (dir / "text.png").string(), none}, "text.png"},
      {{"--sigma", "25", "--prior", prior, (dir / "missing.png").string(), none}, "missing.png"},
      {{"--sigma", "25", "--prior", (dir / "cut.gmm").string(), in, none}, "cut.gmm"},
      {{"--sigma", "25", "--prior", prior, (dir / "tiny.png").string(), none}, "smaller"},
      {{"--sigma", "25", "--prior", prior, "--patch-stride", "0", in, none}, "--patch-stride"},
      {{"--sigma", "25", "--prior", prior, "--patch-stride", "2x", in, none}, "--patch-stride"},
      {{"--sigma", "25", "--prior", prior, "--patch-stride", "2y3", in, none}, "--patch-stride"},
  };
  for (const auto& c : cases) {
    std::vector<std::string> args{"denoise"};
    args.insert(args.end(), c.args.begin(), c.args.end());
    r = run_cli(args);
    EXPECT_EQ(r.exit_code, 1) << c.message << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(none));
  }
  EXPECT_EQ(run_cli({"denoise", "--sigma", "25", "--prior", prior, "--method", "guess", in, none}).exit_code, 2);
  EXPECT_EQ(run_cli({"gmm", "train", "--images", (dir / "nowhere").string(), "--out", none}).exit_code, 1);
  fs::remove_all(dir);
}
