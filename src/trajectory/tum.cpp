#include "uni_nav/trajectory/tum.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

namespace uni_nav {
namespace trajectory {

bool parseStampNs(const std::string& text, uint64_t* ns) {
  const size_t dot = text.find('.');
  const std::string whole = text.substr(0, dot);
  const std::string frac = dot == std::string::npos ? std::string() : text.substr(dot + 1);
  if (whole.empty() || whole.size() > 10 || frac.size() > 9) return false;
  if (dot != std::string::npos && frac.empty()) return false;
  for (const char c : whole + frac)
    if (c < '0' || c > '9') return false;
  uint64_t s = 0;
  for (const char c : whole) s = s * 10 + static_cast<uint64_t>(c - '0');
  uint64_t f = 0;
  for (size_t i = 0; i < 9; ++i) f = f * 10 + (i < frac.size() ? static_cast<uint64_t>(frac[i] - '0') : 0);
  if (s > std::numeric_limits<uint64_t>::max() / 1000000000ull - 1) return false;
  *ns = s * 1000000000ull + f;
  return true;
}

std::string formatStamp(uint64_t ns) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%llu.%09llu", static_cast<unsigned long long>(ns / 1000000000ull),
                static_cast<unsigned long long>(ns % 1000000000ull));
  return buf;
}

namespace {

bool parseDouble(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  *out = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && errno == 0 && std::isfinite(*out);
}

Status bad(const std::string& origin, size_t line, const std::string& what) {
  return Status(StatusCode::kInvalidRecord, origin + ":" + std::to_string(line) + ": " + what);
}

}  // namespace

namespace {

// The data lines of TUM-style text (blank lines skipped, `#` lines to comments), shared by parseTum and
// forEachDataLine.
Status forEachLineOfText(const std::string& text, const std::function<Status(const std::string&, int)>& on_line,
                         std::vector<std::string>* comments) {
  std::istringstream in(text);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos) continue;
    if (line[first] == '#') {
      if (comments) {
        std::string c = line.substr(first + 1);
        if (!c.empty() && c[0] == ' ') c.erase(0, 1);
        comments->push_back(c);
      }
      continue;
    }
    Status st = on_line(line, n);
    if (!st) return st;
  }
  return Status::ok();
}

Status readText(const std::string& path, std::string* text) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(StatusCode::kIoError, path + ": cannot open: " + std::strerror(errno));
  std::ostringstream buf;
  buf << in.rdbuf();
  if (in.bad()) return Status(StatusCode::kIoError, path + ": cannot read");
  *text = buf.str();
  return Status::ok();
}

}  // namespace

Status parseTum(const std::string& text, const std::string& origin, TumTrajectory* out) {
  TumTrajectory t;
  Status st = forEachLineOfText(
      text,
      [&](const std::string& line, int line_no) -> Status {
        const size_t n = static_cast<size_t>(line_no);
        std::istringstream fields(line);
        std::vector<std::string> f;
        std::string w;
        while (fields >> w) f.push_back(w);
        if (f.size() != 8)
          return bad(origin, n, "expected 8 fields (t tx ty tz qx qy qz qw), got " + std::to_string(f.size()));
        StampedPose p;
        if (!parseStampNs(f[0], &p.stamp_ns))
          return bad(origin, n, "time '" + f[0] + "' is not seconds with at most 9 decimals");
        double v[7];
        for (int i = 0; i < 7; ++i)
          if (!parseDouble(f[i + 1], &v[i]))
            return bad(origin, n, "field " + std::to_string(i + 2) + " '" + f[i + 1] + "' is not a finite number");
        p.position = Eigen::Vector3d(v[0], v[1], v[2]);
        Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
        const double norm = q.norm();
        if (!(norm >= 0.5 && norm <= 2.0))
          return bad(origin, n, "quaternion norm " + std::to_string(norm) + " is not near 1");
        p.orientation = q.normalized();
        if (!t.poses.empty() && p.stamp_ns <= t.poses.back().stamp_ns)
          return bad(origin, n,
                     "time " + f[0] + " is not after the previous line's " + formatStamp(t.poses.back().stamp_ns));
        t.poses.push_back(p);
        return Status::ok();
      },
      &t.comments);
  if (!st) return st;
  *out = std::move(t);
  return Status::ok();
}

Status readTum(const std::string& path, TumTrajectory* out) {
  std::string text;
  Status st = readText(path, &text);
  if (!st) return st;
  return parseTum(text, path, out);
}

Status forEachDataLine(const std::string& path, const std::function<Status(const std::string&, int)>& on_line,
                       std::vector<std::string>* comments) {
  std::string text;
  Status st = readText(path, &text);
  if (!st) return st;
  return forEachLineOfText(text, on_line, comments);
}

std::string tumLine(const StampedPose& p) {
  const Eigen::Quaterniond& q = p.orientation;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", formatStamp(p.stamp_ns).c_str(),
                p.position.x(), p.position.y(), p.position.z(), q.x(), q.y(), q.z(), q.w());
  return buf;
}

std::string tumLine(uint64_t stamp_ns, const Eigen::Isometry3d& world_from_camera) {
  StampedPose p;
  p.stamp_ns = stamp_ns;
  p.position = world_from_camera.translation();
  p.orientation = Eigen::Quaterniond(world_from_camera.linear()).normalized();
  if (p.orientation.w() < 0) p.orientation.coeffs() *= -1.0;
  return tumLine(p);
}

Status writeFileAtomically(const std::string& path, const std::string& text, bool rename) {
  const std::string partial = path + ".partial";
  {
    std::ofstream out(partial, std::ios::binary | std::ios::trunc);
    if (!out) return Status(StatusCode::kIoError, partial + ": cannot write: " + std::strerror(errno));
    out << text;
    out.flush();
    if (!out) {
      out.close();
      std::remove(partial.c_str());
      return Status(StatusCode::kIoError, partial + ": write failed");
    }
  }
  if (rename && std::rename(partial.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(partial.c_str());
    return Status(StatusCode::kIoError, "cannot rename " + partial + " to " + path + ": " + why);
  }
  return Status::ok();
}

Status writeTum(const std::string& path, const TumTrajectory& trajectory) {
  std::string text;
  for (const std::string& c : trajectory.comments) text += "# " + c + "\n";
  for (const StampedPose& p : trajectory.poses) text += tumLine(p);
  return writeFileAtomically(path, text);
}

std::optional<Eigen::Isometry3d> interpolatePose(const std::vector<StampedPose>& poses, uint64_t stamp_ns,
                                                 uint64_t max_gap_ns) {
  if (poses.empty() || stamp_ns < poses.front().stamp_ns || stamp_ns > poses.back().stamp_ns) return std::nullopt;
  auto it = std::lower_bound(poses.begin(), poses.end(), stamp_ns,
                             [](const StampedPose& p, uint64_t t) { return p.stamp_ns < t; });
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  if (it->stamp_ns == stamp_ns) {
    out.linear() = it->orientation.toRotationMatrix();
    out.translation() = it->position;
    return out;
  }
  const StampedPose& b = *it;
  const StampedPose& a = *(it - 1);
  if (b.stamp_ns - a.stamp_ns > max_gap_ns) return std::nullopt;
  const double u = static_cast<double>(stamp_ns - a.stamp_ns) / static_cast<double>(b.stamp_ns - a.stamp_ns);
  out.translation() = (1.0 - u) * a.position + u * b.position;
  out.linear() = a.orientation.slerp(u, b.orientation).toRotationMatrix();  // Eigen's slerp takes the shorter way
  return out;
}

std::vector<PoseRun> splitAtGaps(const std::vector<StampedPose>& poses, uint64_t max_gap_ns) {
  std::vector<PoseRun> runs;
  for (size_t i = 0; i < poses.size(); ++i) {
    if (runs.empty() || poses[i].stamp_ns - poses[i - 1].stamp_ns > max_gap_ns) runs.push_back({i, i});
    runs.back().last = i;
  }
  return runs;
}

Eigen::Isometry3d bodyFromOptical(const Eigen::Isometry3d& world_from_optical) {
  // body_from_optical: optical x = -body y, optical y = -body z, optical z = body x (RecordingToRos's static tf,
  // quaternion (-0.5, 0.5, -0.5, 0.5)).
  Eigen::Matrix3d body_from_optical;
  body_from_optical << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d world_from_body = world_from_optical;
  world_from_body.linear() = world_from_optical.linear() * body_from_optical.transpose();
  return world_from_body;
}

BasePose basePose(const Eigen::Isometry3d& world_from_optical, double camera_height_m) {
  const Eigen::Isometry3d world_from_body = bodyFromOptical(world_from_optical);
  const Eigen::Vector3d forward = world_from_body.linear().col(0);
  BasePose b;
  b.yaw = std::atan2(forward.y(), forward.x());
  b.world_from_base.linear() = Eigen::AngleAxisd(b.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  b.world_from_base.translation() = world_from_body.translation() - Eigen::Vector3d(0, 0, camera_height_m);
  b.base_from_body = b.world_from_base.inverse() * world_from_body;
  return b;
}

StampMatcher::StampMatcher(std::vector<uint64_t> trajectory_stamps_ns, uint64_t tolerance_ns)
    : stamps_(std::move(trajectory_stamps_ns)), matched_(stamps_.size(), false), tolerance_ns_(tolerance_ns) {
  std::sort(stamps_.begin(), stamps_.end());
}

void StampMatcher::addImage(uint64_t stamp_ns) {
  // Stamps more than the tolerance before this image can no longer be matched by a later one.
  while (next_ < stamps_.size() && stamps_[next_] + tolerance_ns_ < stamp_ns) ++next_;
  for (size_t i = next_; i < stamps_.size() && stamps_[i] <= stamp_ns + tolerance_ns_; ++i) matched_[i] = true;
}

size_t StampMatcher::unmatched() const {
  return static_cast<size_t>(std::count(matched_.begin(), matched_.end(), false));
}

std::vector<uint64_t> StampMatcher::unmatchedStamps(size_t max_count) const {
  std::vector<uint64_t> out;
  for (size_t i = 0; i < stamps_.size() && out.size() < max_count; ++i)
    if (!matched_[i]) out.push_back(stamps_[i]);
  return out;
}

}  // namespace trajectory
}  // namespace uni_nav
