// Building a topological map from a recorded route: which of a stream of camera frames become the map's nodes
// (goal images at a spacing in metres of travelled path or in seconds of capture time), and the poses at the frames
// (PoseTrack: interpolation of a pose stream at the image stamps). ROS-free, OpenCV-free; `uni_topomap` (the tool)
// reads bags and recordings into it and writes the map (topomap_io.h reads it).
//
// Metres mode: the path length integrates the 2D positions of the frames, made robust to what VIO does:
//   1. pose jumps (relocalisation): a step longer than jump_min_m that implies a speed above max_speed_mps over the
//      time since the position last changed is a jump; it is reported and (count_jumps false) not counted: the
//      positions after it are shifted back by the step, so the track stays continuous. A frozen estimate that
//      catches up after a while implies a plausible speed over the frozen time and is counted as travelled;
//   2. noise: the (jump-corrected) positions are averaged over the last smoothing_s seconds (causal);
//   3. a dead band: the odometer advances only once the smoothed position is min_step_m from where it last
//      advanced, so a stationary period (VIO jitter included) adds no length and no node.
// A new node is made when the path length since the last node reaches the spacing (at the first frame where it
// does: the spacing is exceeded by less than one increment of the odometer).
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace uni_nav {
namespace policy {

enum class SpacingMode { kMetres, kSeconds };
/// "metres" / "seconds".
const char* toString(SpacingMode mode);

/// A planar pose: position (m) and heading (rad, counter-clockwise from the world x axis).
struct Pose2D {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;
};

/// Heading of an orientation quaternion (x, y, z, w; need not be normalised): the yaw of its ZYX Euler angles,
/// i.e. where its x axis points in the world xy plane. (-pi, pi].
double yawOf(double qx, double qy, double qz, double qw);

/// A candidate frame: capture stamp (s, one clock for the whole stream), the pose when known, and the caller's
/// handle for the frame (opaque here: a message number, a file offset, ...).
struct CandidateFrame {
  double stamp = 0.0;
  std::optional<Pose2D> pose;
  uint64_t index = 0;
};

struct TopomapNode {
  size_t node = 0;  ///< 0, 1, ... along the route (the image file is <node>.png)
  CandidateFrame frame;
  double distance_m = 0.0;   ///< path length from the first posed frame to this one (0 without poses)
  double elapsed_s = 0.0;    ///< capture time since the first frame
  bool final_frame = false;  ///< added by include_last (not by the spacing)
};

/// A pose jump, see the header comment.
struct PoseJump {
  double stamp = 0.0;       ///< of the frame after the jump
  double distance_m = 0.0;  ///< the step
  double dt_s = 0.0;        ///< time since the position last changed
  bool counted = false;     ///< added to the path length (count_jumps)
};

struct TopomapBuilderOptions {
  SpacingMode mode = SpacingMode::kMetres;
  double spacing = 1.0;        ///< metres or seconds, > 0
  bool include_last = false;   ///< finish() makes the final (eligible) frame a node
  double smoothing_s = 0.25;   ///< metres: causal moving-average window of the positions, s (0: raw positions)
  double min_step_m = 0.02;    ///< metres: odometer dead band, >= 0
  double max_speed_mps = 3.0;  ///< faster implied motion is a jump (with jump_min_m), > 0
  double jump_min_m = 0.3;     ///< shorter steps are never jumps, > 0
  bool count_jumps = false;    ///< add jumps to the path length anyway

  /// Every problem (empty: valid).
  std::vector<std::string> validate() const;
};

/// Backwards time or misuse, with a message naming the stamp.
class TopomapError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct TopomapStats {
  uint64_t frames = 0;                         ///< passed to add()
  uint64_t frames_without_pose = 0;            ///< of them (metres mode: not eligible as nodes)
  uint64_t rejected_nodes = 0;                 ///< rejectLastNode() calls
  double first_stamp = 0.0, last_stamp = 0.0;  ///< of all frames (0 before the first)
  double path_length_m = 0.0;                  ///< odometer at the last posed frame
  double jumped_m = 0.0;                       ///< sum of the jumps not counted
  std::vector<PoseJump> jumps;
  double duration_s() const { return frames ? last_stamp - first_stamp : 0.0; }
};

class TopomapBuilder {
 public:
  enum class Result {
    kNode,     ///< the frame is a new node: nodes().back()
    kSkipped,  ///< not a node
    kNoPose,   ///< metres mode, no pose: not eligible (nor as the final frame)
  };

  /// Throws std::invalid_argument listing the problems of invalid options.
  explicit TopomapBuilder(const TopomapBuilderOptions& options);

  /// The next frame of the stream, in capture order (equal stamps allowed). The first eligible frame is node 0.
  /// Throws TopomapError for a stamp before the previous frame's (naming both), a non-finite stamp, or a call
  /// after finish(). Non-finite pose values count as no pose.
  Result add(const CandidateFrame& frame);

  /// The last node made (by add() or finish()) cannot be used (e.g. its image does not decode): it is removed and
  /// the spacing counts again from the node before it, so the next eligible frame becomes a node (the next frame
  /// is node 0 if it was node 0). Throws TopomapError without nodes.
  void rejectLastNode();

  /// End of the stream: with include_last, the last eligible frame becomes a node unless it is one already
  /// (returned; nullptr otherwise). Later add() calls throw. Throws TopomapError in metres mode when frames came
  /// but none had a pose.
  const TopomapNode* finish();

  const std::vector<TopomapNode>& nodes() const { return nodes_; }
  const TopomapStats& stats() const { return stats_; }
  const TopomapBuilderOptions& options() const { return options_; }
  /// The odometer now (path length so far, m).
  double distance() const { return distance_; }

 private:
  void updateOdometer(double stamp, const Pose2D& pose);
  TopomapNode makeNode(const CandidateFrame& frame, bool final_frame) const;

  TopomapBuilderOptions options_;
  std::vector<TopomapNode> nodes_;
  TopomapStats stats_;
  bool finished_ = false;
  bool have_stamp_ = false;
  double last_stamp_ = 0.0;
  // Odometer.
  bool have_pose_ = false;
  double last_x_ = 0.0, last_y_ = 0.0;      ///< raw position of the previous posed frame
  double last_change_stamp_ = 0.0;          ///< stamp at which the raw position last changed
  double offset_x_ = 0.0, offset_y_ = 0.0;  ///< sum of the uncounted jumps
  struct Sample {
    double stamp, x, y;
  };
  std::deque<Sample> window_;  ///< corrected positions of the last smoothing_s
  double anchor_x_ = 0.0, anchor_y_ = 0.0;
  double distance_ = 0.0;
  // The last eligible frame (for include_last) and its odometer reading.
  std::optional<CandidateFrame> last_eligible_;
  double last_eligible_distance_ = 0.0;
  bool last_eligible_is_node_ = false;
};

/// A pose stream (stamped planar poses) looked up at other stamps: linear interpolation of the position and of the
/// heading (the shorter way round) between the samples around the stamp when they are at most max_gap_s apart;
/// else the nearest sample when it is within tolerance_s (also before the first and after the last sample).
class PoseTrack {
 public:
  explicit PoseTrack(double max_gap_s = 0.5, double tolerance_s = 0.1)
      : max_gap_s_(max_gap_s), tolerance_s_(tolerance_s) {}
  /// Samples in any order; non-finite ones are ignored.
  void add(double stamp, const Pose2D& pose);
  std::optional<Pose2D> at(double stamp) const;
  size_t size() const { return samples_.size(); }
  bool empty() const { return samples_.empty(); }
  double firstStamp() const;  ///< requires !empty()
  double lastStamp() const;

 private:
  struct Sample {
    double stamp;
    Pose2D pose;
  };
  void sort() const;
  double max_gap_s_, tolerance_s_;
  mutable std::vector<Sample> samples_;
  mutable bool sorted_ = true;
};

}  // namespace policy
}  // namespace uni_nav
