#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "io_test_util.h"
#include "mrf3d/io/camera_trajectory_file.h"
#include "mrf3d/io/pinhole_camera_intrinsic_json.h"

using namespace mrf3d;
using namespace mrf3d::test;
namespace fs = std::filesystem;

namespace {
fs::path test_data() { return shared_data() / "meshes" / "open3d_test_data" / "examples" / "test_data"; }

CameraTrajectory some_poses(int n) {
  CameraTrajectory t;
  for (int i = 0; i < n; ++i) {
    Eigen::Affine3d a = Eigen::Translation3d(0.1 * i, -0.3, 1.0 / (i + 3)) *
                        Eigen::AngleAxisd(0.2 * i + 0.1, Eigen::Vector3d(1, 2, 3).normalized());
    t.push_back(a.matrix());
  }
  return t;
}
}  // namespace

TEST(IntrinsicJson, RealPrimesenseFileAndRoundTrip) {
  if (fs::exists(test_data() / "camera_primesense.json")) {
    const PinholeCameraIntrinsic k = read_pinhole_camera_intrinsic(test_data() / "camera_primesense.json");
    EXPECT_EQ(k.width(), 640);
    EXPECT_EQ(k.height(), 480);
    EXPECT_DOUBLE_EQ(k.fx(), 525.0);
    EXPECT_DOUBLE_EQ(k.fy(), 525.0);
    EXPECT_DOUBLE_EQ(k.cx(), 319.5);
    EXPECT_DOUBLE_EQ(k.cy(), 239.5);
  }
  const fs::path dir = fresh_temp_dir("intrinsic");
  const PinholeCameraIntrinsic k(320, 240, 262.25, 263.0000001, 160.125, 119.75);
  write_pinhole_camera_intrinsic(dir / "k.json", k);
  const PinholeCameraIntrinsic r = read_pinhole_camera_intrinsic(dir / "k.json");
  EXPECT_EQ(r.width(), 320);
  EXPECT_EQ(r.height(), 240);
  EXPECT_EQ(r.fx(), k.fx());
  EXPECT_EQ(r.fy(), k.fy());
  EXPECT_EQ(r.cx(), k.cx());
  EXPECT_EQ(r.cy(), k.cy());
  fs::remove_all(dir);
}

TEST(IntrinsicJson, MalformedIsAnInputError) {
  const std::string m = "\"intrinsic_matrix\":[525,0,0,0,525,0,319.5,239.5,1]";
  expect_input_error([&] { parse_pinhole_camera_intrinsic("{\"height\":480," + m + "}", "k.json"); },
                     {"k.json", "\"width\"", "missing"});
  expect_input_error([&] { parse_pinhole_camera_intrinsic("{\"width\":\"640\",\"height\":480," + m + "}", "k.json"); },
                     {"k.json", "\"width\"", "integer"});
  expect_input_error(
      [&] {
        parse_pinhole_camera_intrinsic(
            "{\"width\":640,\"height\":480,\"intrinsic_matrix\":[525,0,0,0,525,0,319.5,239.5]}", "k.json");
      },
      {"k.json", "intrinsic_matrix", "9 numbers"});
  expect_input_error(
      [&] {
        parse_pinhole_camera_intrinsic(
            "{\"width\":640,\"height\":480,\"intrinsic_matrix\":[525,0,0,0,525,0,319.5,\"x\",1]}", "k.json");
      },
      {"k.json", "entry 7"});
  expect_input_error(
      [&] {
        parse_pinhole_camera_intrinsic(
            "{\"width\":640,\"height\":480,\"intrinsic_matrix\":[-5,0,0,0,525,0,319.5,239.5,1]}", "k.json");
      },
      {"k.json", "focal"});
  expect_input_error([&] { parse_pinhole_camera_intrinsic("{\"width\":640,,}", "bad.json"); }, {"bad.json: byte 13"});
  expect_input_error([&] { parse_pinhole_camera_intrinsic("[1,2]", "arr.json"); }, {"arr.json", "object"});
  // Found by fuzz_intrinsic_json: a number beyond double range is nlohmann's out_of_range, not a parse_error.
  expect_input_error([&] { parse_pinhole_camera_intrinsic("{\"width\":1e999}", "big.json"); },
                     {"big.json", "invalid JSON"});
}

TEST(Trajectory, RealOpen3dLogs) {
  const fs::path a = test_data() / "RGBD" / "trajectory.log";
  if (!fs::exists(a)) GTEST_SKIP() << "no shared data";
  const CameraTrajectory t = read_camera_trajectory(a);
  EXPECT_EQ(t.size(), 5u);  // 25 lines, 5 per frame
  for (const Eigen::Matrix4d& p : t) {
    EXPECT_NEAR((p.topLeftCorner<3, 3>().transpose() * p.topLeftCorner<3, 3>() - Eigen::Matrix3d::Identity()).norm(), 0,
                1e-4);
  }
  // SOURCES.md: 211 camera poses; the first is the identity.
  const CameraTrajectory lr = read_camera_trajectory(shared_data() / "rgbd" / "open3d_livingroom1_clean_micro" /
                                                     "test_scene" / "trajectory.log");
  ASSERT_EQ(lr.size(), 211u);
  EXPECT_TRUE(lr[0].isApprox(Eigen::Matrix4d::Identity(), 1e-12));
  EXPECT_NEAR(lr[1](1, 3), -0.02351636, 1e-12);
}

TEST(Trajectory, LogAndTumRoundTrip) {
  const fs::path dir = fresh_temp_dir("trajectory");
  const CameraTrajectory t = some_poses(12);
  write_camera_trajectory(dir / "t.log", t);
  const CameraTrajectory l = read_camera_trajectory(dir / "t.log");
  ASSERT_EQ(l.size(), t.size());
  for (std::size_t i = 0; i < t.size(); ++i) EXPECT_EQ(l[i], t[i]) << i;  // shortest round-trip text: exact
  write_camera_trajectory(dir / "t.txt", t);
  const CameraTrajectory q = read_camera_trajectory(dir / "t.txt");
  ASSERT_EQ(q.size(), t.size());
  for (std::size_t i = 0; i < t.size(); ++i) EXPECT_LT((q[i] - t[i]).cwiseAbs().maxCoeff(), 1e-12) << i;
  EXPECT_NE(read_bytes(dir / "t.txt").find("\n0.1 "), std::string::npos);  // frame 3 at 3/30 s
  fs::remove_all(dir);
}

TEST(Trajectory, TumParsingAndQuaternionChecks) {
  // Comments, blank lines, a quaternion slightly off unit length (normalised): a 90 degree turn about z.
  const std::string tum =
      "# ground truth\n\n1305031102.175304 1.0 2.0 3.0 0 0 0.7072 0.7072\n"
      "1305031102.211214 0 0 0 0 0 0 1\n";
  const CameraTrajectory t = parse_camera_trajectory(tum, "txt", "gt.txt");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_NEAR(t[0](0, 1), -1.0, 1e-12);
  EXPECT_NEAR(t[0](1, 0), 1.0, 1e-12);
  EXPECT_EQ(t[0](2, 3), 3.0);
  EXPECT_TRUE(t[1].isApprox(Eigen::Matrix4d::Identity()));
  expect_input_error([&] { parse_camera_trajectory("# x\n0 0 0 0 0 0 0 0\n", "txt", "z.txt"); },
                     {"z.txt: line 2", "quaternion"});
  expect_input_error([&] { parse_camera_trajectory("0 0 0 0 0 0 0 2\n", "txt", "u.txt"); },
                     {"u.txt: line 1", "quaternion"});
  expect_input_error([&] { parse_camera_trajectory("0 0 0 0 0 0 1\n", "txt", "s.txt"); },
                     {"s.txt: line 1", "expected 8 values, found 7"});
  expect_input_error([&] { parse_camera_trajectory("0 0 0 0 0 0 zero 1\n", "txt", "n.txt"); },
                     {"n.txt: line 1", "'zero'"});
}

TEST(Trajectory, MalformedLog) {
  const std::string frame = "0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  expect_input_error([&] { parse_camera_trajectory(frame + "1 1 2\n1 0 0 0\n0 1 0 0\n", "log", "t.log"); },
                     {"t.log: line 9", "end of file in frame 1"});
  expect_input_error([&] { parse_camera_trajectory(frame + "1 1 2\n1 0 0\n", "log", "s.log"); },
                     {"s.log: line 7", "expected 4 values"});
  expect_input_error([&] { parse_camera_trajectory("0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n", "log", "r.log"); },
                     {"r.log: line 5", "0 0 0 1"});
  expect_input_error([&] { parse_camera_trajectory("", "log", "e.log"); }, {"e.log", "no poses"});
  expect_input_error([&] { read_camera_trajectory("/nonexistent/x.traj"); }, {"x.traj", "extension"});
}
