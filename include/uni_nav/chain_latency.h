// Camera-frame-to-cmd_vel latency of the deployed chain, split by stage, from what an observer sees on the topics:
//   capture (image header.stamp) -> receiver output (image arrival) -> policy output (waypoints arrival; their stamp is
//   the capture time of the frame they were computed from) -> controller output (first cmd_vel_policy arriving after
//   the waypoints) -> mux output (first cmd_vel arriving after that command) -> and, where a pose of the chair is seen
//   (odometry, e.g. sim_chair_node's), the first pose arriving after that cmd_vel: the loop's end in a simulation,
//   whose camera renders that pose next.
// The controller and the mux run on fixed-rate timers, so their stage includes the wait for their next cycle, as the
// chair experiences it. ROS-free; used by chair_monitor_node (the demo's summary) and unit-tested.
#pragma once

#include <cstddef>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "uni_nav/percentile.h"

namespace uni_nav {

/// One frame's way through the chain (all times in seconds, one clock).
struct ChainLatencySample {
  double capture = 0.0;            ///< image header.stamp (the phone's capture time on this machine's clock)
  double frame_arrival = 0.0;      ///< receiver's image arrived
  double waypoints_arrival = 0.0;  ///< policy's waypoints (stamp == capture) arrived
  double controller_arrival = 0.0; ///< the first controller command after the waypoints arrived
  double mux_arrival = 0.0;        ///< the first cmd_vel after that controller command arrived
  double pose_arrival = 0.0;       ///< the first chair pose after that cmd_vel arrived (0: none seen)

  double receiver() const { return frame_arrival - capture; }
  double policy() const { return waypoints_arrival - frame_arrival; }
  double controller() const { return controller_arrival - waypoints_arrival; }
  double mux() const { return mux_arrival - controller_arrival; }
  double total() const { return mux_arrival - capture; }
  bool hasPose() const { return pose_arrival > 0.0; }
  double chair() const { return pose_arrival - mux_arrival; }
  double loop() const { return pose_arrival - capture; }
};

struct Percentiles {
  std::size_t n = 0;
  double p50 = 0.0, p99 = 0.0, max = 0.0;
};

/// p50, p99 (uni_nav/percentile.h: linear interpolation, numpy's default) and max of unsorted values; n = 0 gives zeros.
Percentiles percentiles(std::vector<double> values);

struct ChainLatencyStats {
  Percentiles receiver, policy, controller, mux, total;
  Percentiles chair, loop;  ///< over the samples that saw a pose (hasPose())
};

class ChainLatencyTracker {
 public:
  /// frame_history: how many recent frames are remembered to match waypoint stamps against.
  explicit ChainLatencyTracker(std::size_t frame_history = 256) : frame_history_(frame_history) {}

  /// Each event with its arrival time; events must come in arrival order.
  void frame(double stamp, double arrival);
  void waypoints(double stamp, double arrival);
  void controllerCommand(double arrival);
  void muxCommand(double arrival);
  /// A pose of the chair (odometry) arrived: completes the newest complete sample still waiting for one.
  void chairPose(double arrival);

  const std::vector<ChainLatencySample>& samples() const { return complete_; }
  ChainLatencyStats stats() const;
  /// Waypoints whose stamp matched no remembered frame (e.g. a frame the observer did not receive).
  int unmatchedWaypoints() const { return unmatched_; }
  /// Waypoints superseded by newer waypoints before a controller command took them up.
  int supersededWaypoints() const { return superseded_; }

 private:
  struct Frame {
    double stamp, arrival;
  };
  std::size_t frame_history_;
  std::deque<Frame> frames_;
  std::optional<ChainLatencySample> awaiting_controller_, awaiting_mux_;
  std::optional<std::size_t> awaiting_pose_;  // index into complete_
  std::vector<ChainLatencySample> complete_;
  int unmatched_ = 0, superseded_ = 0;
};

}  // namespace uni_nav
