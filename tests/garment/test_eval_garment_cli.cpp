// mrf3d eval garment on a tiny setting: a small cloth sheet, few grasp points, few frames, a coarse volume.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "garment_shapes.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/io/write_triangle_mesh.h"
#include "test_data.h"

namespace mrf3d {
namespace {

// A width × height sheet (default a 0.3 m square) of n × n vertices in the y = 0 plane (the garment files' y-up
// convention).
TriangleMesh sheet(int n, float width = 0.3f, float height = 0.3f) {
  return test::grid_sheet(n, n, Eigen::Vector3f::Zero(), {width, 0, 0}, {0, 0, height});
}

// The CDF plot is drawn with cairo, whose fontconfig keeps caches that LeakSanitizer reports at exit: while alive,
// suppresses exactly that library for the child processes (as tests/restore/test_deblur_cli.cpp does).
struct LsanFontconfigSuppression {
  explicit LsanFontconfigSuppression(const std::filesystem::path& dir) {
    std::ofstream(dir / "lsan.supp") << "leak:libfontconfig\n";
    const char* old = std::getenv("LSAN_OPTIONS");
    had = old != nullptr;
    saved = had ? old : "";
    setenv("LSAN_OPTIONS", ("suppressions=" + (dir / "lsan.supp").string()).c_str(), 1);
  }
  ~LsanFontconfigSuppression() {
    if (had)
      setenv("LSAN_OPTIONS", saved.c_str(), 1);
    else
      unsetenv("LSAN_OPTIONS");
  }
  bool had = false;   // LSAN_OPTIONS was set before
  std::string saved;  // its value then
};

TEST(EvalGarmentCli, TinyEndToEnd) {
  // Rendered depth views per database entry (the Li et al. 2014 baseline); fewer under the sanitizers.
  const bool sanitized = std::getenv("MRF3D_SANITIZED") != nullptr;
  const int n_views = sanitized ? 4 : 12;
  const std::string views = std::to_string(n_views);
  const auto dir = test::fresh_temp_dir("eval_garment_cli");
  const auto mesh = dir / "sheet.ply";
  write_triangle_mesh(mesh, sheet(9));
  const auto out = dir / "out";
  const std::vector<std::string> tiny = {
      "--limit-grasps", "5",    "--calibration-poses", "2",       "--test-poses", "3",
      "--frames",       "6",    "--voxels-per-metre",  "40",      "--materials",  "soft",
      "--settle-speed", "0.05", "--known-rotation",    "--views", views,          "--json"};
  std::vector<std::string> args = {"eval", "garment",    "--mesh", mesh.string(), "--scale",
                                   "1",    "--category", "sheet",  "--out",       out.string()};
  args.insert(args.end(), tiny.begin(), tiny.end());
  const LsanFontconfigSuppression suppress(dir);
  const auto r = test::run_cli(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["test_captures"], 3);
  EXPECT_EQ(j["calibration_captures"], 2);
  EXPECT_EQ(j["database_entries"], 5);
  for (const char* key :
       {"mean_error_plain_m", "median_error_plain_m", "mean_error_weighted_m", "median_error_weighted_m",
        "mean_recognition_ms", "mean_reconstruction_s", "mean_error_li2014_m", "median_error_li2014_m", "mean_li2014_s",
        "mean_li2014_vote_fraction"}) {
    ASSERT_TRUE(j.contains(key)) << key;
    const double v = j[key].get<double>();
    EXPECT_TRUE(std::isfinite(v) && v >= 0) << key << " = " << v;
  }
  // Errors are geodesic distances on a 0.3 m sheet: at most its diagonal.
  EXPECT_LE(j["mean_error_plain_m"].get<double>(), 0.43);
  EXPECT_LE(j["mean_error_li2014_m"].get<double>(), 0.43);
  EXPECT_GT(j["mean_li2014_s"].get<double>(), 0);
  EXPECT_LE(j["mean_li2014_vote_fraction"].get<double>(), 1);
  EXPECT_EQ(j["li2014_views"], n_views);
  EXPECT_EQ(j["li2014_database_views"], 5 * n_views);
  // The method table: plain, weighted, li2014, the same figures as the flat keys.
  ASSERT_EQ(j["methods"].size(), 3u);
  EXPECT_EQ(j["methods"][2]["method"], "li2014");
  EXPECT_EQ(j["methods"][2]["mean_error_m"], j["mean_error_li2014_m"]);
  EXPECT_EQ(j["methods"][1]["median_error_m"], j["median_error_weighted_m"]);
  // The paired comparison of weighted and plain errors over the same test captures.
  const auto& pc = j["weighted_vs_plain"];
  EXPECT_EQ(pc["captures"], 3);
  EXPECT_EQ(pc["better"].get<int>() + pc["worse"].get<int>() + pc["same"].get<int>(), 3);
  EXPECT_NEAR(pc["mean_difference_m"].get<double>(),
              j["mean_error_weighted_m"].get<double>() - j["mean_error_plain_m"].get<double>(), 1e-12);
  ASSERT_EQ(pc["ci95_m"].size(), 2u);
  EXPECT_LE(pc["ci95_m"][0].get<double>(), pc["mean_difference_m"].get<double>() + 1e-12);
  EXPECT_GE(pc["ci95_m"][1].get<double>(), pc["mean_difference_m"].get<double>() - 1e-12);
  EXPECT_FALSE(j.contains("category_accuracy"));  // no --other-db
  EXPECT_TRUE(std::filesystem::is_regular_file(out / "error_cdf.png"));
  EXPECT_TRUE(std::filesystem::is_regular_file(out / "result.json"));
  std::ifstream csv(out / "captures.csv");
  int lines = 0;
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find(",predicted_li2014,error_li2014_m,li2014_s"), std::string::npos) << header;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 3);  // one row per test capture

  // Category classification: a narrow strip (another category), searched also in the sheet's database.
  const auto strip = dir / "strip.ply";
  write_triangle_mesh(strip, sheet(9, 0.08f, 0.4f));
  const auto strip_out = dir / "strip_out";
  args = {"eval",       "garment", "--mesh", strip.string(),     "--scale",    "1",
          "--category", "strip",   "--out",  strip_out.string(), "--other-db", (out / "db").string()};
  args.insert(args.end(), tiny.begin(), tiny.end());
  const auto c = test::run_cli(args);
  ASSERT_EQ(c.exit_code, 0) << c.err;
  const auto jc = nlohmann::json::parse(c.out);
  ASSERT_TRUE(jc.contains("category_accuracy"));
  const auto& ca = jc["category_accuracy"];
  EXPECT_EQ(ca["categories"], (nlohmann::json{"strip", "sheet"}));
  EXPECT_EQ(ca["garments"], (nlohmann::json{"strip", "sheet"}));
  const int strip_entries = jc["database_entries"].get<int>();
  EXPECT_EQ(ca["database_entries"], strip_entries + 5);
  EXPECT_EQ(jc["li2014_database_views"], strip_entries * n_views);  // this garment's database only
  for (const char* key : {"plain", "weighted", "li2014"}) {
    ASSERT_TRUE(ca.contains(key)) << key;
    const double v = ca[key].get<double>();
    EXPECT_TRUE(v >= 0 && v <= 1) << key << " = " << v;
  }
  // A 0.08 m wide strip and a 0.3 m square sheet differ in width in every frame.
  EXPECT_EQ(ca["li2014"].get<double>(), 1.0);

  // --unseen (seed §4.5.4): the strip, written in centimetres, recognised against the sheet's database with its
  // weights; --other-db adds the category over the union. Geodesic errors on the sheet, at most its diagonal.
  const auto strip_cm = dir / "strip_cm.ply";
  write_triangle_mesh(strip_cm, sheet(9, 8.0f, 40.0f));
  const auto unseen_out = dir / "unseen_out";
  // eval garment on the sheet's database, --no-baseline, the tiny setting, then `extra`, into `out_dir`.
  auto run_on_sheet_db = [&](const std::filesystem::path& out_dir, const std::vector<std::string>& extra) {
    std::vector<std::string> run_args = {"eval",  "garment",        "--db",         (out / "db").string(),
                                         "--out", out_dir.string(), "--no-baseline"};
    run_args.insert(run_args.end(), tiny.begin(), tiny.end());
    run_args.insert(run_args.end(), extra.begin(), extra.end());
    return test::run_cli(run_args);
  };
  const auto u = run_on_sheet_db(unseen_out, {"--unseen", strip_cm.string(), "--unseen-scale", "0.01", "--unseen-poses",
                                              "3", "--unseen-marked", "1", "--other-db", (strip_out / "db").string()});
  ASSERT_EQ(u.exit_code, 0) << u.err;
  const auto ju = nlohmann::json::parse(u.out);
  ASSERT_TRUE(ju.contains("unseen"));
  ASSERT_EQ(ju["unseen"]["garments"].size(), 1u);
  const auto& ug = ju["unseen"]["garments"][0];
  EXPECT_EQ(ug["garment"], "strip_cm");
  const int unseen_poses = ug["poses"].get<int>();
  EXPECT_EQ(unseen_poses + ug["failed_simulations"].get<int>(), std::min(3, ug["grasp_points"].get<int>()));
  EXPECT_GE(unseen_poses, 1);
  for (const char* key : {"mean_error_plain_m", "median_error_plain_m", "mean_error_weighted_m"}) {
    const double v = ug[key].get<double>();
    EXPECT_TRUE(v >= 0 && v <= 0.43) << key << " = " << v;
  }
  double share = 0;
  for (const auto& [category, fraction] : ug["category_plain"].items()) {
    EXPECT_TRUE(category == "sheet" || category == "strip") << category;
    share += fraction.get<double>();
  }
  EXPECT_NEAR(share, 1.0, 1e-9);
  std::ifstream unseen_csv(unseen_out / "unseen" / "unseen.csv");
  int unseen_rows = -1;  // not counting the header
  for (std::string line; std::getline(unseen_csv, line);) ++unseen_rows;
  EXPECT_EQ(unseen_rows, unseen_poses);
  EXPECT_TRUE(std::filesystem::is_regular_file(unseen_out / "unseen" / "error_cdf.png"));
  EXPECT_TRUE(std::filesystem::is_regular_file(unseen_out / "unseen" / "strip_cm_0_predicted.ply"));
  EXPECT_TRUE(std::filesystem::is_regular_file(unseen_out / "unseen" / "strip_cm_0_truth.ply"));
  EXPECT_FALSE(std::filesystem::exists(unseen_out / "unseen" / "strip_cm_1_predicted.ply"));  // --unseen-marked 1
  // An unseen mesh that cannot be read: exit 1 before anything is written.
  const auto bu = run_on_sheet_db(dir / "bad_unseen", {"--unseen", (dir / "missing.obj").string()});
  EXPECT_EQ(bu.exit_code, 1) << bu.err;
  EXPECT_NE(bu.err.find("missing.obj"), std::string::npos) << bu.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "bad_unseen"));

  // --no-baseline: no Li et al. 2014 figures, two methods.
  const auto plain_out = dir / "plain_out";
  const auto p = run_on_sheet_db(plain_out, {});
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const auto jp = nlohmann::json::parse(p.out);
  EXPECT_FALSE(jp.contains("mean_error_li2014_m"));
  EXPECT_EQ(jp["methods"].size(), 2u);
  EXPECT_EQ(jp["mean_error_plain_m"], j["mean_error_plain_m"]);  // same seed, same database: same captures

  // --code-cache: a second run reuses the first one's calibration and test captures and gives the same figures
  // (errors of every domain-adaptation variant, each capture's prediction); another capture setting is a miss.
  const auto cache = dir / "cache";
  auto cached_run = [&](const std::string& name, const std::vector<std::string>& extra) {
    std::vector<std::string> c_args = {"--code-cache", cache.string()};
    c_args.insert(c_args.end(), extra.begin(), extra.end());
    const auto rc = run_on_sheet_db(dir / name, c_args);
    EXPECT_EQ(rc.exit_code, 0) << rc.err;
    return nlohmann::json::parse(rc.out);
  };
  // The rows of captures.csv without the search times (the last two columns, measured anew).
  auto csv_rows = [&](const std::string& name) {
    std::ifstream f(dir / name / "captures.csv");
    std::vector<std::string> rows;
    for (std::string line; std::getline(f, line);) rows.push_back(line.substr(0, line.rfind(',', line.rfind(',') - 1)));
    return rows;
  };
  const auto miss = cached_run("cache_miss", {});
  const auto hit = cached_run("cache_hit", {});
  EXPECT_FALSE(miss["captures_cached"].get<bool>());
  EXPECT_TRUE(hit["captures_cached"].get<bool>());
  EXPECT_EQ(miss["mean_error_plain_m"], jp["mean_error_plain_m"]);  // writing the cache changes nothing
  for (const char* key : {"mean_error_plain_m", "mean_error_weighted_m", "median_error_weighted_m", "svm_c", "tying"})
    EXPECT_EQ(hit[key], miss[key]) << key;
  ASSERT_EQ(hit["domain_adaptation"].size(), miss["domain_adaptation"].size());
  for (std::size_t v = 0; v < hit["domain_adaptation"].size(); ++v)
    EXPECT_EQ(hit["domain_adaptation"][v]["mean_error_m"], miss["domain_adaptation"][v]["mean_error_m"]) << v;
  EXPECT_EQ(csv_rows("cache_hit"), csv_rows("cache_miss"));
  EXPECT_EQ(csv_rows("cache_miss").size(), 4u);  // header + 3 test captures
  EXPECT_FALSE(cached_run("cache_other", {"--offset-probability", "0"})["captures_cached"].get<bool>());
  // --da-variants: only the named variant, reported as weighted.
  const auto one = cached_run("cache_one", {"--da-variants", "cv-uniform-cell", "--svm-c-grid", "0.01,1"});
  EXPECT_TRUE(one["captures_cached"].get<bool>());
  ASSERT_EQ(one["domain_adaptation"].size(), 1u);
  EXPECT_EQ(one["domain_adaptation"][0]["variant"], "cv-uniform-cell");
  EXPECT_EQ(one["mean_error_weighted_m"], one["domain_adaptation"][0]["mean_error_m"]);
  // --calibration-draws: the 5 cached captures split 6 more times, 2 calibrating and 3 tested in each draw; seeded,
  // so a second run gives the same table.
  const std::vector<std::string> draws_args{"--da-variants", "cv-uniform-cell", "--calibration-draws", "6"};
  const auto dr = cached_run("cache_draws", draws_args);
  ASSERT_TRUE(dr.contains("calibration_draws"));
  ASSERT_EQ(dr["calibration_draws"].size(), 1u);
  const auto& cd = dr["calibration_draws"][0];
  EXPECT_EQ(cd["variant"], "cv-uniform-cell");
  EXPECT_EQ(cd["draws"], 6);
  EXPECT_EQ(cd["captures"], 5);
  ASSERT_EQ(cd["per_draw"].size(), 6u);
  double plain_sum = 0;
  std::set<int> tested;
  for (const auto& d : cd["per_draw"]) {
    const std::set<int> cal = d["calibration_captures"].get<std::set<int>>();
    EXPECT_EQ(cal.size(), 2u);
    EXPECT_TRUE(*cal.begin() >= 0 && *cal.rbegin() < 5);
    for (int c = 0; c < 5; ++c)
      if (!cal.count(c)) tested.insert(c);
    plain_sum += d["mean_error_plain_m"].get<double>();
    EXPECT_TRUE(d["mean_error_weighted_m"].get<double>() >= 0 && d["mean_error_weighted_m"].get<double>() <= 0.43);
  }
  EXPECT_NEAR(cd["mean_error_plain_m"].get<double>(), plain_sum / 6, 1e-12);
  EXPECT_LE(cd["draws_better"].get<int>() + cd["draws_worse"].get<int>(), 6);
  EXPECT_EQ(cd["per_capture"]["captures"].get<std::size_t>(), tested.size());
  EXPECT_EQ(cached_run("cache_draws_again", draws_args)["calibration_draws"], dr["calibration_draws"]);
  // An unknown variant or a non-positive C is a usage error before anything runs or is written.
  for (const std::vector<std::string>& bad : {std::vector<std::string>{"--da-variants", "no-such-variant"},
                                              std::vector<std::string>{"--svm-c-grid", "0,1"}}) {
    const auto rb = run_on_sheet_db(dir / "bad_da", bad);
    EXPECT_EQ(rb.exit_code, 2) << rb.err;
    EXPECT_NE(rb.err.find(bad[0]), std::string::npos) << rb.err;
    EXPECT_FALSE(std::filesystem::exists(dir / "bad_da"));
  }

  // Bad input: a mesh without faces exits 1 and writes nothing.
  const auto points = dir / "points.ply";
  {
    std::ofstream f(points);
    f << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
         "element face 0\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
  }
  const auto bad_out = dir / "bad";
  args = {"eval", "garment", "--mesh", points.string(), "--category", "sheet", "--out", bad_out.string()};
  args.insert(args.end(), tiny.begin(), tiny.end());
  const auto b = test::run_cli(args);
  EXPECT_EQ(b.exit_code, 1) << b.out;
  EXPECT_NE(b.err.find("points.ply"), std::string::npos) << b.err;
  EXPECT_FALSE(std::filesystem::exists(bad_out));

  // Bad input: an --other-db that is not a database exits 1, names it, and writes nothing.
  args = {"eval",       "garment", "--mesh", mesh.string(),    "--scale",    "1",
          "--category", "sheet",   "--out",  bad_out.string(), "--other-db", (dir / "missing_db").string()};
  args.insert(args.end(), tiny.begin(), tiny.end());
  const auto m = test::run_cli(args);
  EXPECT_EQ(m.exit_code, 1) << m.out;
  EXPECT_NE(m.err.find("missing_db"), std::string::npos) << m.err;
  EXPECT_FALSE(std::filesystem::exists(bad_out));
}

}  // namespace
}  // namespace mrf3d
