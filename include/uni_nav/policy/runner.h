// The one policy step path, live (policy_node) and offline (uni_predict): when steps happen (StepSchedule), which
// frames a step feeds to the policy (PolicyRunner: the newest one, or every one in the reference's camera-rate
// mode; duplicates and frames older than the last one fed are skipped; undecodable ones counted), a clock that
// jumps back (context and caches cleared), and the waypoints in the base frame (camera_mount.h). ROS-free,
// LibTorch-free header; time is an argument (seconds on the clock the frames are stamped in).
//
// Live: camera callbacks offer() each message (cheap: decoded only if a step uses it); a timer armed for
// StepSchedule::next() calls step(StepSchedule::due(now)). Offline: for each recorded frame in arrival order,
// step() at every StepSchedule::before(arrival), then offer() it; finally step() at StepSchedule::finish().
// Fed the same frames at the same arrival times, both make the same steps with the same inputs.
#pragma once

#include <cstdint>
#include <functional>
#include <mutex>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "uni_nav/policy/camera_mount.h"
#include "uni_nav/policy/policy.h"

namespace uni_nav {
namespace policy {

/// Steps at the times t = k / rate (k integer) of the frames' clock: a fixed phase, so that a live run and a replay
/// of its recording step at the same times.
class StepSchedule {
 public:
  explicit StepSchedule(double rate);
  double rate() const { return rate_; }
  double period() const { return 1.0 / rate_; }
  /// The step time at `now`: the latest grid time <= now (1 us of slack, for clocks in integer nanoseconds).
  double due(double now) const;
  /// The first grid time after `t` (strictly later than due(t)).
  double next(double t) const;

  /// Offline: the steps due before a frame that arrives at `arrival` (recorded order): the grid times not yet
  /// stepped that are earlier than it (a frame arriving at a grid time is that step's frame). The first frame sets
  /// the first step (the first grid time at or after it); a frame arriving earlier than the previous one (the
  /// clock jumped back) restarts there.
  std::vector<double> before(double arrival);
  /// Offline, after the last frame: the step that uses it (none if it was already stepped on, or no frame came).
  std::optional<double> finish();

 private:
  double rate_;
  std::optional<double> next_;  ///< the next grid time to step at (offline)
  std::optional<double> last_arrival_;
};

/// A camera frame offered to the runner.
struct RunnerFrame {
  double stamp = 0.0;    ///< capture time (s): what the policy uses
  std::string frame_id;  ///< the camera frame, for the mount lookup
  /// RGB 8-bit, any size; empty (with *why) when the image does not decode.
  std::function<cv::Mat(std::string* why)> decode;
};

struct RunnerStep {
  double time = 0.0;      ///< the step time
  PolicyStep step;        ///< Policy::step's result; reason = the decode error when nothing was fed and none made
  std::string frame_id;   ///< the camera frame of the newest frame fed so far
  cv::Mat newest_rgb;     ///< the frame decoded for this step (empty when none was fed)
  int frames_fed = 0;     ///< frames handed to the policy this step
  int undecodable = 0;    ///< frames that did not decode this step
  int skipped = 0;        ///< frames not newer than the last one fed (duplicates, late arrivals)
  std::string decode_error;
  bool clock_jumped = false;  ///< time went back since the last step: context and caches were cleared first
  double jumped_from = 0.0;   ///< the previous step time, when it did
};

class PolicyRunner {
 public:
  /// The policy must outlive the runner; the caller serialises step() with its other uses of the policy.
  /// `step_period` (s, the StepSchedule's period; 0: none) lets timestamp mode keep the context's spacing when a
  /// step runs late or steps are missed (a loaded machine): for every grid time since the previous step, up to this
  /// one, a step feeds the newest frame captured at or before it (frames captured after the step's time wait for the
  /// next step). Without a period, or when no frame is that old, the newest frame offered.
  explicit PolicyRunner(Policy* policy, double step_period = 0.0);

  /// A frame arrived (call in arrival order; thread-safe with step()). Timestamp mode keeps the newest frame (with a
  /// step period: the frames since the last step, at most kMaxPending) until the next step; camera-rate mode keeps
  /// all of them.
  void offer(RunnerFrame frame);
  /// One step at `time`: clock-jump check, feed (decode) what was offered since the last step, Policy::step.
  RunnerStep step(double time);
  /// Forgets offered frames and the clock (the policy is reset by the caller, or by a clock jump).
  void reset();

  uint64_t framesOffered() const;
  uint64_t undecodable() const { return undecodable_; }
  uint64_t skipped() const { return skipped_; }

 private:
  static constexpr size_t kMaxPending = 64;  ///< frames kept between steps (2 s at 30 fps)
  static constexpr int kMaxCatchUp = 8;       ///< grid times fed by one late step at most
  /// Timestamp mode with a step period: the frames to feed at `time` (see the constructor); re-queues the later ones.
  std::vector<RunnerFrame> chooseFrames(std::vector<RunnerFrame> frames, std::optional<double> previous, double time);

  Policy* policy_;
  const bool camera_rate_;
  const double period_;
  mutable std::mutex mutex_;          ///< guards pending_ and offered_
  std::vector<RunnerFrame> pending_;  ///< arrival order
  uint64_t offered_ = 0;
  std::optional<double> last_time_, last_fed_stamp_;
  std::string frame_id_;
  uint64_t undecodable_ = 0, skipped_ = 0;
};

/// Waypoints (camera ground frame) in the base frame.
std::vector<BaseWaypoint> toBase(const std::vector<MetricWaypoint>& waypoints, const CameraMount& mount);

}  // namespace policy
}  // namespace uni_nav
