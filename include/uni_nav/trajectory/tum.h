// TUM trajectory files (the TUM RGB-D benchmark's format): `#` comment lines, then `t tx ty tz qx qy qz qw` per line
// (t in seconds, the pose of the camera in the world, quaternion w last). ROS-free.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace trajectory {

struct TumPose {
  double t = 0;  ///< seconds
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
};

/// The data lines of a text file in the TUM style (rgb.txt, depth.txt, trajectories): `on_line(text, line number)`
/// for each line that is not empty or a `#` comment (those go to `comments` when given), CR stripped; stops at the
/// first error on_line returns. kIoError when the file cannot be read.
mcap::Status forEachDataLine(const std::string& path, const std::function<mcap::Status(const std::string&, int)>& on_line,
                             std::vector<std::string>* comments = nullptr);

/// Reads a TUM file. kIoError when it cannot be read; kInvalidRecord naming the line for a line that is not 8
/// numbers, a non-finite value, a quaternion far from unit norm (normalised otherwise) or a time going backwards.
mcap::Status readTum(const std::string& path, std::vector<TumPose>* poses, std::vector<std::string>* comments = nullptr);

/// "123456.250000000 tx ty tz qx qy qz qw\n": t exact from ns (9 decimals), positions and quaternion to 1e-9, qw >= 0.
std::string tumLine(uint64_t stamp_ns, const Eigen::Isometry3d& world_from_camera);

/// Writes text to path via path.partial and a rename (the rename can be deferred: rename = false leaves the
/// .partial for the caller).
mcap::Status writeFileAtomically(const std::string& path, const std::string& text, bool rename = true);

}  // namespace trajectory
}  // namespace uni_nav
