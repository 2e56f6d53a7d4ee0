#include "uni_nav/trajectory/tum.h"

#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

namespace uni_nav {
namespace trajectory {

using mcap::Status;
using mcap::StatusCode;

Status forEachDataLine(const std::string& path, const std::function<Status(const std::string&, int)>& on_line,
                       std::vector<std::string>* comments) {
  std::ifstream in(path);
  if (!in) return Status(StatusCode::kIoError, path + ": cannot open: " + std::strerror(errno));
  std::string line;
  int no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t a = line.find_first_not_of(" \t");
    if (a == std::string::npos) continue;
    if (line[a] == '#') {
      if (comments) comments->push_back(line);
      continue;
    }
    Status st = on_line(line, no);
    if (!st) return st;
  }
  return Status::ok();
}

Status readTum(const std::string& path, std::vector<TumPose>* poses, std::vector<std::string>* comments) {
  poses->clear();
  return forEachDataLine(
      path,
      [&](const std::string& line, int no) -> Status {
        std::istringstream ss(line);
        double v[8];
        int k = 0;
        while (k < 8 && ss >> v[k]) ++k;
        std::string rest;
        if (k != 8 || (ss >> rest)) {
          return Status(StatusCode::kInvalidRecord, path + ": line " + std::to_string(no) +
                                                        ": expected 't tx ty tz qx qy qz qw', got '" + line + "'");
        }
        for (double x : v)
          if (!std::isfinite(x))
            return Status(StatusCode::kInvalidRecord, path + ": line " + std::to_string(no) + ": a value is not finite");
        TumPose p;
        p.t = v[0];
        p.p = Eigen::Vector3d(v[1], v[2], v[3]);
        p.q = Eigen::Quaterniond(v[7], v[4], v[5], v[6]);
        const double n = p.q.norm();
        if (std::fabs(n - 1.0) > 1e-2)
          return Status(StatusCode::kInvalidRecord, path + ": line " + std::to_string(no) + ": quaternion norm " +
                                                        std::to_string(n) + " is not 1");
        p.q.normalize();
        if (!poses->empty() && p.t < poses->back().t)
          return Status(StatusCode::kInvalidRecord, path + ": line " + std::to_string(no) + ": time goes backwards");
        poses->push_back(p);
        return Status::ok();
      },
      comments);
}

std::string tumLine(uint64_t ns, const Eigen::Isometry3d& T) {
  Eigen::Quaterniond q(T.linear());
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;
  const Eigen::Vector3d p = T.translation();
  char buf[256];
  std::snprintf(buf, sizeof(buf), "%" PRIu64 ".%09" PRIu64 " %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", ns / 1000000000u,
                ns % 1000000000u, p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w());
  return buf;
}

Status writeFileAtomically(const std::string& path, const std::string& text, bool rename) {
  const std::string partial = path + ".partial";
  FILE* f = std::fopen(partial.c_str(), "wb");
  if (!f) return Status(StatusCode::kIoError, partial + ": cannot create: " + std::strerror(errno));
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  if (std::fclose(f) != 0 || !ok) return Status(StatusCode::kIoError, partial + ": write failed");
  if (rename && std::rename(partial.c_str(), path.c_str()) != 0)
    return Status(StatusCode::kIoError, "cannot rename " + partial + " to " + path + ": " + std::strerror(errno));
  return Status::ok();
}

}  // namespace trajectory
}  // namespace uni_nav
