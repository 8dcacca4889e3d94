#include "mrf3d/io/camera_trajectory_file.h"

#include <Eigen/Geometry>
#include <cmath>

#include "mrf3d/io/detail/scan_text.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {
using namespace io_detail;

// Next line that is neither blank nor a '#' comment.
bool next_data_line(LineScanner& lines, std::string_view& line) {
  while (lines.next(line)) {
    LineTokens tk(line);
    std::string_view tok;
    if (tk.next(tok) && tok.front() != '#') return true;
  }
  return false;
}

// Exactly n numbers on the line, else an error naming the line.
void read_line_numbers(std::string_view line, double* out, int n, const std::string& source, std::size_t lineno) {
  LineTokens tk(line);
  std::string_view tok;
  int k = 0;
  while (tk.next(tok)) {
    if (k == n) throw InputError(source, line_pos(lineno), "more than " + std::to_string(n) + " values");
    if (!parse_number(tok, out[k]) || !std::isfinite(out[k]))
      throw InputError(source, line_pos(lineno), "not a finite number: " + quote_token(tok));
    ++k;
  }
  if (k != n)
    throw InputError(source, line_pos(lineno), "expected " + std::to_string(n) + " values, found " + std::to_string(k));
}

CameraTrajectory parse_log(std::string_view text, const std::string& source) {
  CameraTrajectory traj;
  LineScanner lines(text);
  std::string_view line;
  while (next_data_line(lines, line)) {
    double meta[3];
    read_line_numbers(line, meta, 3, source, lines.line());
    for (double m : meta)
      if (m != std::floor(m)) throw InputError(source, line_pos(lines.line()), "frame header must be 3 integers");
    Eigen::Matrix4d pose;
    for (int r = 0; r < 4; ++r) {
      if (!next_data_line(lines, line))
        throw InputError(
            source, line_pos(lines.line() + 1),
            "unexpected end of file in frame " + std::to_string(traj.size()) + " (pose row " + std::to_string(r) + ")");
      double row[4];
      read_line_numbers(line, row, 4, source, lines.line());
      for (int c = 0; c < 4; ++c) pose(r, c) = row[c];
    }
    if (std::abs(pose(3, 0)) > 1e-6 || std::abs(pose(3, 1)) > 1e-6 || std::abs(pose(3, 2)) > 1e-6 ||
        std::abs(pose(3, 3) - 1) > 1e-6)
      throw InputError(source, line_pos(lines.line()),
                       "frame " + std::to_string(traj.size()) + ": last pose row is not 0 0 0 1");
    traj.push_back(pose);
  }
  return traj;
}

CameraTrajectory parse_tum(std::string_view text, const std::string& source) {
  CameraTrajectory traj;
  LineScanner lines(text);
  std::string_view line;
  while (next_data_line(lines, line)) {
    double v[8];
    read_line_numbers(line, v, 8, source, lines.line());
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);  // w, x, y, z
    const double norm = q.norm();
    if (!(std::abs(norm - 1.0) <= 0.01))
      throw InputError(source, line_pos(lines.line()),
                       "quaternion norm " + std::to_string(norm) + " is not close to 1");
    q.normalize();
    Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
    pose.topLeftCorner<3, 3>() = q.toRotationMatrix();
    pose.topRightCorner<3, 1>() = Eigen::Vector3d(v[1], v[2], v[3]);
    traj.push_back(pose);
  }
  return traj;
}

}  // namespace

CameraTrajectory parse_camera_trajectory(std::string_view text, std::string_view format, const std::string& source) {
  CameraTrajectory t;
  if (format == "log")
    t = parse_log(text, source);
  else if (format == "txt" || format == "tum")
    t = parse_tum(text, source);
  else
    throw InputError(source, "", "unknown trajectory format '" + std::string(format) + "' (expected log or txt)");
  if (t.empty()) throw InputError(source, "", "no poses");
  return t;
}

CameraTrajectory read_camera_trajectory(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext != "log" && ext != "txt")
    throw InputError(path.string(), "", "unknown trajectory extension '." + ext + "' (expected .log or .txt)");
  return parse_camera_trajectory(read_file_bytes(path), ext, path.string());
}

void write_camera_trajectory(const std::filesystem::path& path, const CameraTrajectory& trajectory) {
  const std::string ext = lower_extension(path);
  std::string out;
  if (ext == "log") {
    out.reserve(trajectory.size() * 200);
    for (std::size_t i = 0; i < trajectory.size(); ++i) {
      out += std::to_string(i) + " " + std::to_string(i) + " " + std::to_string(i + 1) + "\n";
      for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c) {
          if (c) out += ' ';
          append_number(out, trajectory[i](r, c));
        }
        out += '\n';
      }
    }
  } else if (ext == "txt") {
    out = "# timestamp tx ty tz qx qy qz qw (camera-to-world), written by mrf3d\n";
    for (std::size_t i = 0; i < trajectory.size(); ++i) {
      const Eigen::Matrix4d& m = trajectory[i];
      Eigen::Quaterniond q(Eigen::Matrix3d(m.topLeftCorner<3, 3>()));
      q.normalize();
      const double vals[8] = {static_cast<double>(i) / 30.0, m(0, 3), m(1, 3), m(2, 3), q.x(), q.y(), q.z(), q.w()};
      for (int k = 0; k < 8; ++k) {
        if (k) out += ' ';
        append_number(out, vals[k]);
      }
      out += '\n';
    }
  } else {
    throw Error(path.string() + ": unknown trajectory extension '." + ext + "' (expected .log or .txt)");
  }
  write_file_bytes(path, out);
}

}  // namespace mrf3d
