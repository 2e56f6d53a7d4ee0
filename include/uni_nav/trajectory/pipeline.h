// Metric trajectory recovery (the paper's DA3+Anchor pipeline, docs/trajectory-recovery.md), independent of where
// the per-window poses and depths come from (window_estimator.h):
//
//   1. windows of selected frames (selection.h) go to a WindowEstimator;
//   2. chaining: each window is aligned to the chain by a similarity transform over the camera centres of the frames
//      it shares with the previous window (Umeyama; see ChainOptions for the degenerate cases); the relative scale
//      applies to its poses and depths; a join whose RMS disagreement is too large relative to the motion within
//      the overlap (floored by the scene depth, so that standing still is not rejected for noise) ends the segment
//      and the window starts a new one; so does a failed window or a recording break;
//   3. the LiDAR anchor (anchor.h): per frame a ratio LiDAR / chained depth, per segment the median over the
//      supported frames; long runs of unsupported frames split a segment; segments without metric support are
//      rejected with the reason;
//   4. the world gauge (CONTRACTS.md §2): REP-103, z against gravity (from the VIO's gravity-aligned world, else
//      the IMU at rest, else the camera's up), x = the first camera's viewing direction on the horizontal plane,
//      origin = the first camera, metres.
// Every decision is recorded (windows, joins and their RMS, segments, scale, support, rejections and why).
// Memory: the current window and the poses of the open segment (about 300 bytes a frame); closed segments go to
// the sink. ROS-free.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/trajectory/anchor.h"
#include "uni_nav/trajectory/geometry.h"
#include "uni_nav/trajectory/selection.h"
#include "uni_nav/trajectory/vio_check.h"
#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

struct ChainOptions {
  /// A join is accepted when rms / max(motion, floor) <= this (rms of the overlap centres after alignment; motion =
  /// path length of the chain's overlap centres), [0, 10].
  double max_join_rms_relative = 0.1;
  /// ... and the RMS angle between the overlap frames' orientations after alignment is at most this, degrees.
  double max_join_rotation_deg = 10.0;
  /// The floor of the motion, as a share of the overlap frames' median chained depth (scale-free): standing still
  /// compares the RMS with the scene depth instead. >= 0.
  double motion_floor_depth = 0.1;
  double motion_floor_m = 0.25;  ///< the floor when no depth is known and the backend is metric, m, >= 0
  /// An overlap whose centres spread (RMS) less than this share of the median depth is stationary: rotation from
  /// the orientations, scale from the overlap frames' depths (per pixel). >= 0.
  double stationary_depth = 0.02;
  double stationary_m = 0.05;  ///< the same without depth, metric backends, m
  /// Centres whose second principal spread is below this share of the first lie on a line (walking straight) or
  /// nearly: the rotation about it is not (well) observable from them, so it comes from the orientations; scale and
  /// translation from the centres. Umeyama's Sim(3) is used when they spread in two directions (a turn). [0, 1].
  double collinear_ratio = 0.3;
  /// Metric backends: joins are rigid (scale 1).
  bool fix_metric_scale = true;
  int min_join_frames = 3;  ///< overlap frames with poses in both windows, >= 2
  std::vector<std::string> validate() const;
};

struct SegmentOptions {
  int min_frames = 12;  ///< a candidate segment with fewer posed frames is rejected (too_short), >= 1
  std::vector<std::string> validate() const;
};

struct GaugeOptions {
  /// "auto" (VIO, else the IMU at rest, else the camera), "vio", "imu", "camera" (the first camera's -y is up).
  std::string gravity = "auto";
  int min_gravity_frames = 3;        ///< frames needed for a VIO or IMU gravity estimate, >= 1
  double gravity_outlier_deg = 5.0;  ///< per-frame up vectors further from the mean are dropped, > 0
  std::vector<std::string> validate() const;
};

struct RecoveryOptions {
  SelectionOptions selection;
  WindowOptions windows;
  ChainOptions chain;
  AnchorOptions anchor;
  SegmentOptions segments;
  GaugeOptions gauge;
  VioCheckOptions vio_check;

  /// Every problem of every section, empty when valid.
  std::vector<std::string> validate() const;
  /// Every option by its dotted name ("anchor.near_range_m": value).
  nlohmann::ordered_json toJson() const;
  /// Sets one option by its dotted name from text ("0.3", "true"); false (and *error) for an unknown name or a
  /// value of the wrong type. Ranges are checked by validate().
  bool set(const std::string& name, const std::string& value, std::string* error);
  /// The dotted names, in the order of toJson().
  static std::vector<std::string> names();
};

/// One recovered pose: world_from_camera_optical in the segment's REP-103 world, metres.
struct SegmentPose {
  uint64_t stamp_ns = 0;
  int64_t frame = 0;
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
};

/// A candidate segment and the decision on it.
struct Segment {
  int index = 0;  ///< among all candidate segments of the recording, in time order
  bool accepted = false;
  std::string reason;  ///< "" or "<code>: <text>"; codes: no_metric_support, too_short, estimator_failed, metric_mismatch
  uint64_t t_start_ns = 0, t_end_ns = 0;
  int64_t first_frame = 0, last_frame = 0;
  int frames = 0, posed_frames = 0, supported_frames = 0;
  std::vector<int64_t> windows;
  double scale = 0;   ///< the anchor's scale (chained unit -> metres), 0 when none
  std::string end;    ///< why the chain ended after it: "end", "join_rejected", "estimator_failed", "break", "support_gap"
  std::string gravity_source;  ///< "vio", "imu", "camera" (accepted only)
  int gravity_frames = 0;
  double gravity_spread_deg = 0;
  std::vector<SegmentPose> poses;  ///< accepted only
  nlohmann::ordered_json toJson() const;  ///< the report entry (without "file")
};

/// Receives every candidate segment when it is decided (accepted ones with their poses), in index order.
using SegmentSink = std::function<Status(const Segment&)>;

class Recovery {
 public:
  /// `estimator` must outlive the Recovery. Options must be valid (validate()).
  Recovery(const RecoveryOptions& options, WindowEstimator* estimator, SegmentSink sink);
  ~Recovery();

  /// Estimates, chains and anchors one window (in order). A failing estimator is recorded, not returned; the
  /// returned Status is the sink's.
  Status addWindow(const Window& window);
  /// Closes the open segment. Call once after the last window.
  Status finish();

  /// The report entries of the windows so far.
  const nlohmann::ordered_json& windows() const { return windows_; }
  /// The report entries of the candidate segments so far.
  const nlohmann::ordered_json& segments() const { return segments_; }
  /// Counts: windows ok / failed, joins accepted / rejected by method, VIO chunks checked / implausible.
  nlohmann::ordered_json summary() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  nlohmann::ordered_json windows_ = nlohmann::ordered_json::array();
  nlohmann::ordered_json segments_ = nlohmann::ordered_json::array();
};

}  // namespace trajectory
}  // namespace uni_nav
