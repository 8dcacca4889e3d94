// mrf3d index build / retrieve / eval retrieval end to end: a noise-free scan of a database model ranks its own
// category first; bad input → message, exit 1, nothing written.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <vector>

#include "test_data.h"

namespace fs = std::filesystem;
using mrf3d::test::run_cli;

namespace {

const char* const kCategories[] = {"Mug", "Sword", "Bed", "Fish"};

// dir/db: the first `per_category` models (by name) of each of `categories` of the shared SHREC-style meshes,
// as symbolic links.
fs::path linked_database(const fs::path& dir, std::initializer_list<const char*> categories, std::size_t per_category) {
  const fs::path src = mrf3d::test::shared_data() / "meshes/shapedb_infomr";
  for (const char* c : categories) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(src / c)) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    fs::create_directories(dir / "db" / c);
    for (std::size_t i = 0; i < per_category && i < files.size(); ++i)
      fs::create_symlink(files[i], dir / "db" / c / files[i].filename());
  }
  return dir / "db";
}

// A small database: 3 models of each of 4 categories.
fs::path small_database(const fs::path& dir) {
  return linked_database(dir, {kCategories[0], kCategories[1], kCategories[2], kCategories[3]}, 3);
}

bool have_data() { return fs::exists(mrf3d::test::shared_data() / "meshes/shapedb_infomr/Mug"); }

}  // namespace

TEST(RetrievalCli, NoiseFreeScanRanksItsCategoryFirst) {
  if (!have_data()) GTEST_SKIP() << "shapedb_infomr not found";
  const fs::path dir = mrf3d::test::fresh_temp_dir("retrieval_cli");
  const fs::path db = small_database(dir);
  const std::string idx = (dir / "db.idx").string();
  // Trained also on 2 virtual scans per model (--train-scans): without them the mesh-only unary ranked the Sword
  // self-scan's category 2nd (a Bed first), so this test had been weakened to "one of the two first". Measured:
  // rank 1 for both with seeds 3 and 4; with the 1/F_n balance (no --no-balance) the Sword scan drops out of the top 2.
  auto r = run_cli({"index", "build", "--db", db.string(), "--out", idx, "--trees", "32", "--seed", "3", "--json",
                    "--train-scans", "2", "--no-balance"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto built = nlohmann::json::parse(r.out);
  EXPECT_EQ(built["models"], 12);
  EXPECT_EQ(built["categories"], 4);
  EXPECT_GT(built["index_bytes"].get<double>(), 0);

  int first = 0, total = 0;
  fs::create_directories(dir / "queries");
  for (const char* c : {"Mug", "Sword"}) {
    const fs::path model = *fs::directory_iterator(db / c);  // any indexed model of the category
    const std::string scan = (dir / "queries" / (std::string(c) + ".ply")).string();
    r = run_cli({"scan", "--mesh", model.string(), "--out", scan, "--views", "4", "--no-noise", "--seed", "5"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = run_cli({"retrieve", "--index", idx, scan, "--top", "3", "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto res = nlohmann::json::parse(r.out);
    ASSERT_EQ(res["results"].size(), 3u);
    first += res["results"][0]["category"] == c;
    ++total;
    // Own category within the first two of 12 models (4 categories × 3; chance ≈ 0.45 per query).
    const bool in_top2 = res["results"][0]["category"] == c || res["results"][1]["category"] == c;
    EXPECT_TRUE(in_top2) << c << " self-scan: own category not among the first two results";
    fs::create_directories(dir / "qset" / c);
    fs::copy_file(scan, dir / "qset" / c / "scan.ply");
  }
  // The target: every self-scan ranks its own category first.
  EXPECT_EQ(first, total);
  EXPECT_EQ(built["train_scans"]["done"].get<int>() + built["train_scans"]["skipped"].get<int>(), 24);
  EXPECT_GT(built["train_scans"]["features"].get<int>(), 0);

  // eval retrieval on these two queries: every output written, MeanAP in [0, 1].
  const fs::path out = dir / "eval";
  r = run_cli(
      {"eval", "retrieval", "--index", idx, "--queries", (dir / "qset").string(), "--out", out.string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto ev = nlohmann::json::parse(r.out);
  ASSERT_EQ(ev["methods"].size(), 2u);
  for (const auto& m : ev["methods"]) {
    EXPECT_GE(m["mean_ap"].get<double>(), 0.0);
    EXPECT_LE(m["mean_ap"].get<double>(), 1.0);
    EXPECT_GT(m["ndcg"].get<double>(), 0.0);
  }
  for (const char* f : {"results.json", "per_query.csv", "pr_curves.csv", "pr_curves.png"})
    EXPECT_TRUE(fs::exists(out / f)) << f;

  // Bad queries: empty mesh, a too-small cloud; an unknown method; a query category not in the index.
  const fs::path empty = dir / "empty.obj", tiny = dir / "tiny.pcd";
  std::ofstream(empty) << "# no geometry\n";
  {
    std::ofstream t(tiny);
    t << "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 5\nHEIGHT 1\nPOINTS 5\nDATA ascii\n";
    for (int i = 0; i < 5; ++i) t << i << " 0 0\n";
  }
  for (const fs::path& q : {empty, tiny}) {
    r = run_cli({"retrieve", "--index", idx, q.string()});
    EXPECT_EQ(r.exit_code, 1) << q;
    EXPECT_NE(r.err.find(q.filename().string()), std::string::npos) << r.err;
  }
  r = run_cli({"eval", "retrieval", "--index", idx, "--queries", (dir / "qset").string(), "--out",
               (dir / "eval2").string(), "--methods", "nope"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_FALSE(fs::exists(dir / "eval2"));
  fs::create_directories(dir / "qset" / "Rocket");
  fs::copy_file(dir / "queries" / "Mug.ply", dir / "qset" / "Rocket" / "x.ply");
  r = run_cli(
      {"eval", "retrieval", "--index", idx, "--queries", (dir / "qset").string(), "--out", (dir / "eval3").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("Rocket"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "eval3"));
}

// The feature stage runs over models in parallel, each model from its own seeded streams and assembled in model
// order: the index file must not depend on the thread count.
TEST(RetrievalCli, IndexBuildIsIdenticalForOneAndTwoThreads) {
  if (!have_data()) GTEST_SKIP() << "shapedb_infomr not found";
  const fs::path dir = mrf3d::test::fresh_temp_dir("retrieval_cli_threads");
  linked_database(dir, {"Mug", "Fish"}, 2);
  std::string bytes[2];
  for (const int threads : {1, 2}) {
    const fs::path idx = dir / ("t" + std::to_string(threads) + ".idx");
    const auto r =
        run_cli({"index", "build", "--db", (dir / "db").string(), "--out", idx.string(), "--trees", "4", "--depth", "6",
                 "--train-scans", "1", "--dense-points", "100", "--seed", "7", "--threads", std::to_string(threads)});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    bytes[threads - 1] = mrf3d::test::slurp(idx);
  }
  EXPECT_FALSE(bytes[0].empty());
  EXPECT_TRUE(bytes[0] == bytes[1]) << "index files differ between --threads 1 and 2";
  fs::remove_all(dir);
}

// --feature-cache: a second build reads every mesh's and scan's features back and writes the same index file; one
// more training scan reuses the first scan's entry (only the new scan is described); a corrupted entry is
// recomputed, and the index is still the same.
TEST(RetrievalCli, FeatureCacheGivesTheSameIndex) {
  if (!have_data()) GTEST_SKIP() << "shapedb_infomr not found";
  const fs::path dir = mrf3d::test::fresh_temp_dir("retrieval_cli_cache");
  linked_database(dir, {"Mug", "Fish"}, 2);
  const fs::path cache = dir / "cache";
  auto build = [&](const std::string& name, int scans, bool use_cache) {
    const fs::path idx = dir / name;
    std::vector<std::string> args{
        "index",   "build", "--db",          (dir / "db").string(), "--out",          idx.string(), "--trees", "4",
        "--depth", "6",     "--train-scans", std::to_string(scans), "--dense-points", "100",        "--seed",  "7"};
    if (use_cache) args.insert(args.end(), {"--feature-cache", cache.string()});
    const auto r = run_cli(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return mrf3d::test::slurp(idx);
  };
  auto entries = [&] {
    std::vector<fs::path> v;
    for (const auto& e : fs::directory_iterator(cache)) v.push_back(e.path());
    std::sort(v.begin(), v.end());
    return v;
  };
  const std::string plain = build("plain.idx", 1, false);
  const std::string first = build("first.idx", 1, true);
  ASSERT_FALSE(plain.empty());
  EXPECT_TRUE(first == plain) << "a cold cache changed the index";
  const auto after_first = entries();
  EXPECT_EQ(after_first.size(), 8u);  // 4 meshes + 4 scans (none of these scans fails)
  EXPECT_TRUE(build("second.idx", 1, true) == plain) << "cached features changed the index";
  EXPECT_EQ(entries(), after_first);
  // Two scans per model: the first scans come from the cache, only the second ones are new.
  const std::string two_plain = build("two_plain.idx", 2, false);
  EXPECT_TRUE(build("two.idx", 2, true) == two_plain);
  EXPECT_EQ(entries().size(), 12u);
  // A corrupted entry is recomputed (and rewritten), not read as garbage.
  {
    std::fstream f(after_first.front(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(40);
    f.put('\x5a');
  }
  EXPECT_TRUE(build("repaired.idx", 1, true) == plain);
  fs::remove_all(dir);
}

TEST(RetrievalCli, BadDatabaseAndIndexFiles) {
  const fs::path dir = mrf3d::test::fresh_temp_dir("retrieval_cli_bad");
  // A database folder with no models.
  fs::create_directories(dir / "empty_db" / "Mug");
  auto r = run_cli({"index", "build", "--db", (dir / "empty_db").string(), "--out", (dir / "a.idx").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no shape files"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "a.idx"));
  // A category with one model.
  fs::create_directories(dir / "one_db" / "A");
  fs::create_directories(dir / "one_db" / "B");
  const fs::path milk = mrf3d::test::repo_root() / "data/embedded/meshes/milk.ply";
  fs::copy_file(milk, dir / "one_db" / "A" / "m1.ply");
  fs::copy_file(milk, dir / "one_db" / "A" / "m2.ply");
  fs::copy_file(milk, dir / "one_db" / "B" / "m3.ply");
  r = run_cli({"index", "build", "--db", (dir / "one_db").string(), "--out", (dir / "b.idx").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("one_db/B"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "b.idx"));
  // Index files that are not indexes: garbage, empty; retrieve and eval exit 1 naming the file.
  std::ofstream(dir / "garbage.idx") << "not an index at all";
  std::ofstream(dir / "empty.idx");
  for (const char* f : {"garbage.idx", "empty.idx"}) {
    r = run_cli({"retrieve", "--index", (dir / f).string(), milk.string()});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find(f), std::string::npos) << r.err;
    r = run_cli({"eval", "retrieval", "--index", (dir / f).string(), "--queries", (dir / "one_db").string(), "--out",
                 (dir / "ev").string()});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_FALSE(fs::exists(dir / "ev"));
  }
}
