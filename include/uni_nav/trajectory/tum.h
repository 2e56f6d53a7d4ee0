// TUM trajectory files (`t tx ty tz qx qy qz qw` per line, `#` comments) as the recovery output and uni_synth's
// ground truth write them (CONTRACTS.md §2): t = capture time in seconds on the recording clock with up to 9 decimals
// (parsed exactly to nanoseconds, no floating-point rounding), pose = world_from_camera_optical in a REP-103 world.
// Reading, writing (as FILE.partial, renamed when complete) and looking poses up between the samples (linear
// position, slerp rotation). ROS-free; Eigen.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace trajectory {

using mcap::Status;
using mcap::StatusCode;

struct StampedPose {
  uint64_t stamp_ns = 0;  ///< recording clock
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< unit (normalised on reading)
  double seconds() const { return static_cast<double>(stamp_ns) * 1e-9; }
};

struct TumTrajectory {
  std::vector<std::string> comments;  ///< the `#` lines, without the leading "#" and one following space
  std::vector<StampedPose> poses;     ///< strictly increasing stamps
};

/// "123456.033333333" (or "123456", "123456.5", "1.2e5" is refused) -> nanoseconds, exactly. False for anything
/// else (signs, exponents, more than 9 decimals, out of range).
bool parseStampNs(const std::string& text, uint64_t* ns);
/// Nanoseconds -> seconds with 9 decimals ("123456.033333333").
std::string formatStamp(uint64_t ns);

/// Parses TUM text. Errors (kInvalidRecord) name `origin`, the line number and the reason: not 8 fields, a field that
/// is not a finite number, a stamp not after the previous one, a quaternion of norm outside [0.5, 2] (normalised
/// otherwise). Blank lines are skipped.
Status parseTum(const std::string& text, const std::string& origin, TumTrajectory* out);
/// Reads a TUM file (kIoError when it cannot be read).
Status readTum(const std::string& path, TumTrajectory* out);
/// Writes `#` + comment lines, then one line per pose (stamps with 9 decimals, values with 9 decimals), to
/// path.partial, renamed to path when complete (kIoError naming the file otherwise; no .partial left behind).
Status writeTum(const std::string& path, const TumTrajectory& trajectory);

/// One pose line as writeTum writes it: "123456.250000000 tx ty tz qx qy qz qw\n" (9 decimals everywhere).
std::string tumLine(const StampedPose& pose);
/// The same for a transform (world_from_camera); the quaternion with qw >= 0.
std::string tumLine(uint64_t stamp_ns, const Eigen::Isometry3d& world_from_camera);

/// The data lines of a file in the TUM style (trajectories, the TUM RGB-D benchmark's rgb.txt / depth.txt):
/// `on_line(text, line number)` for each line that is not blank or a `#` comment (those go to `comments` when given,
/// without the "#" and one following space), CR stripped; stops at the first error on_line returns. kIoError when
/// the file cannot be read. parseTum reads its text the same way.
Status forEachDataLine(const std::string& path, const std::function<Status(const std::string&, int)>& on_line,
                       std::vector<std::string>* comments = nullptr);

/// Writes text to path.partial, then renames it to path (rename = false leaves the .partial for the caller to
/// rename once a set of files is complete). kIoError naming the file; no .partial left behind on a failed write.
Status writeFileAtomically(const std::string& path, const std::string& text, bool rename = true);

/// Pose at `stamp_ns` between the samples around it: position linear, rotation slerp (the shorter way). Exact at a
/// sample's stamp. nullopt before the first or after the last sample, or between two samples more than max_gap_ns
/// apart. `poses` sorted by stamp (as parseTum returns them).
std::optional<Eigen::Isometry3d> interpolatePose(const std::vector<StampedPose>& poses, uint64_t stamp_ns,
                                                 uint64_t max_gap_ns);

/// The runs of `poses` between gaps: a new run starts wherever two consecutive samples are more than max_gap_ns
/// apart. Each run holds indices [first, last] into `poses`.
struct PoseRun {
  size_t first = 0, last = 0;
};
std::vector<PoseRun> splitAtGaps(const std::vector<StampedPose>& poses, uint64_t max_gap_ns);

// --- The base frame below the camera ------------------------------------------------------------------------------

/// The camera body (x forward = viewing direction, y left, z up) from the camera optical frame (x right, y down,
/// z forward): world_from_body = world_from_optical * optical_from_body.
Eigen::Isometry3d bodyFromOptical(const Eigen::Isometry3d& world_from_optical);

/// The REP-105 base frame of a camera pose: on the ground `camera_height_m` below the camera (world z), its x axis the
/// camera's viewing direction projected on the horizontal plane (yaw only, z up). With the camera at that height
/// above the ground, base_from_body = (0, 0, camera_height_m) and the camera's pitch and roll.
struct BasePose {
  Eigen::Isometry3d world_from_base = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d base_from_body = Eigen::Isometry3d::Identity();  ///< camera body in the base frame
  double yaw = 0.0;                                                  ///< rad, counter-clockwise from world x
};
BasePose basePose(const Eigen::Isometry3d& world_from_optical, double camera_height_m);

// --- Matching trajectory stamps to the recording's images -----------------------------------------------------------

/// Checks that every trajectory stamp is the capture time of an image (within tolerance_ns): images are added in
/// time order as they are read; the trajectory stamps are sorted. A trajectory from another recording (or another
/// clock) leaves stamps unmatched.
class StampMatcher {
 public:
  StampMatcher(std::vector<uint64_t> trajectory_stamps_ns, uint64_t tolerance_ns);
  /// The next image's stamp (non-decreasing).
  void addImage(uint64_t stamp_ns);
  /// After the last image: the trajectory stamps no image matched, in order.
  size_t unmatched() const;
  std::vector<uint64_t> unmatchedStamps(size_t max_count) const;
  size_t size() const { return stamps_.size(); }

 private:
  std::vector<uint64_t> stamps_;
  std::vector<bool> matched_;
  uint64_t tolerance_ns_;
  size_t next_ = 0;  ///< first stamp not yet passed by the images
};

}  // namespace trajectory
}  // namespace uni_nav
