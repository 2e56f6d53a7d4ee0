// The navigation policy as the robot runs it: camera frames in, metric waypoints out, a few times a second.
// LibTorch-free header; ROS-free; time is passed in (capture stamps and the step time, seconds on one clock).
//
// One step: the newest camera frame is preprocessed once and joins the context buffer, which picks the C + 1 frames
// at the training spacing by capture time (context_buffer.h); every frame goes through the observation encoder once,
// however many steps and goals use it (the encoding cache); the goal (one image, a window of a topological map, or
// none in NoMaD exploration) is encoded against the newest frame; the model decodes (GNM/ViNT) or samples with the
// DDPM (NoMaD); normalised waypoints become metres in the camera's ground frame (x forward, y left).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "uni_nav/policy/context_buffer.h"
#include "uni_nav/policy/ddpm.h"
#include "uni_nav/policy/model.h"
#include "uni_nav/policy/topomap_navigator.h"

namespace uni_nav {
namespace policy {

enum class PolicyMode { kNavigate, kExplore };
const char* toString(PolicyMode mode);
bool parsePolicyMode(const std::string& text, PolicyMode* mode);

enum class WaypointScaling {
  kSpacing,        ///< metres = normalised * waypoint_spacing (the training labels' convention)
  kMaxVOverRate,   ///< metres = normalised * max_v / frame_rate (the reference deployment's convention)
};
bool parseWaypointScaling(const std::string& text, WaypointScaling* scaling);

struct PolicyOptions {
  /// Spacing 0.25 s by capture time, or the reference's camera-rate mode. context_size is taken from the model.
  ContextBufferOptions context;
  bool center_crop = false;      ///< 4:3 centre crop before resizing (on in training, off in the reference deployment)
  int waypoint_index = 2;        ///< which predicted waypoint the controller tracks, in [0, L)
  WaypointScaling scaling = WaypointScaling::kSpacing;
  double waypoint_spacing = 0.0;  ///< m per normalised unit; <= 0: the model file's metric_waypoint_spacing
  double max_v = 0.30;            ///< kMaxVOverRate: m/s
  double frame_rate = 4.0;        ///< kMaxVOverRate: Hz
  /// Radius, close threshold, hysteresis (on by default; TopomapOptions::reference() for the reference's rule). The
  /// rule (GNM/ViNT or NoMaD) is taken from the model.
  TopomapOptions topomap;
  double close_threshold = 3.0;   ///< single goal: distance (steps) at or below which the goal counts as reached
  int num_samples = 8;            ///< NoMaD samples per step (one batch)
  uint64_t seed = 0;              ///< NoMaD noise seed
  double stale_timeout = 0.5;     ///< s: the newest frame older than this at step time -> no prediction

  std::vector<std::string> validate() const;
};

struct MetricWaypoint {
  double x = 0.0, y = 0.0, yaw = 0.0;
  bool has_yaw = false;
};

struct StepTiming {
  double preprocess_ms = 0.0;
  double encode_ms = 0.0;  ///< observation and goal encoders (run together)
  double decode_ms = 0.0;  ///< decoder / NoMaD conditioning, distance and sampling
  double total_ms = 0.0;
  int frames_encoded = 0;  ///< observation encoder passes this step (the cache's work)
  int goals_encoded = 0;
};

struct PolicyStep {
  bool produced = false;  ///< false: no prediction, `reason` says why
  std::string reason;
  int64_t frame_id = -1;
  double stamp = 0.0;     ///< capture time of the newest frame of the context
  std::vector<MetricWaypoint> waypoints;  ///< camera ground frame, metres, oldest first
  int track_index = 0;
  float distance = 0.0f;  ///< distance head of the chosen goal node, policy steps
  bool reached_goal = false;
  std::vector<std::vector<MetricWaypoint>> samples;  ///< NoMaD: every sample; waypoints == samples[chosen_sample]
  int chosen_sample = -1;
  TopomapDecision topomap;  ///< valid when a topological map is loaded
  double context_max_slot_error = 0.0;  ///< s, worst |actual - target| spacing of the context frames
  StepTiming timing;
};

class Policy {
 public:
  /// Throws std::invalid_argument on invalid options (all problems listed).
  Policy(std::unique_ptr<PolicyModel> model, const PolicyOptions& options);
  ~Policy();

  const ModelInfo& info() const { return model_->info(); }
  const PolicyOptions& options() const { return options_; }
  PolicyModel& model() { return *model_; }

  /// A camera frame (RGB, 8-bit, any size) captured at `stamp`. Cheap: only the newest frame is kept until a step.
  void addFrame(double stamp, const cv::Mat& rgb);
  /// Runs one step at time `now` on the newest frame. No new frame since the last step, a stale frame, an
  /// incomplete context or a missing goal: produced = false with the reason.
  PolicyStep step(double now);

  /// Single goal image (RGB). Replaces a topological map.
  void setGoal(const cv::Mat& rgb);
  /// The newest frame becomes the goal; false when there is none.
  bool setGoalFromCurrent();
  /// Topological map, node 0 first; the goal is its last node unless goal_node >= 0. Localisation restarts at node 0
  /// (or start_node).
  void setTopomap(const std::vector<cv::Mat>& nodes, int goal_node = -1, int start_node = 0);
  void clearGoal();
  /// Topological map: localisation restarts at `node` (hysteresis state forgotten). Throws without a map.
  void relocalize(int node);
  bool hasGoal() const { return !goal_images_.empty(); }
  size_t topomapSize() const { return topomap_ ? goal_images_.size() : 0; }
  /// NoMaD only (navigate needs a goal; explore masks it). Throws std::invalid_argument for other models.
  void setMode(PolicyMode mode);
  PolicyMode mode() const { return mode_; }
  /// Forget frames and encodings (e.g. the clock jumped back).
  void reset();

  /// Metres per normalised waypoint unit in use.
  double waypointSpacing() const { return spacing_m_; }
  size_t cachedEncodings() const { return frame_cache_.size(); }

 private:
  struct Frame {
    int64_t id = -1;
    double stamp = 0.0;
    std::vector<float> image;  ///< preprocessed
  };
  std::vector<float> preprocess(const cv::Mat& rgb) const;
  std::vector<MetricWaypoint> toMetric(const std::vector<std::array<float, 4>>& wp, bool has_angle) const;
  std::vector<std::array<float, 4>> sampleNomad(const Encoding& cond, std::vector<std::vector<MetricWaypoint>>* all,
                                                int* chosen);
  void dropFrames(const std::vector<int64_t>& ids);

  std::unique_ptr<PolicyModel> model_;
  PolicyOptions options_;
  double spacing_m_ = 0.25;
  PolicyMode mode_ = PolicyMode::kNavigate;

  int64_t next_id_ = 0;
  double latest_stamp_ = 0.0;
  cv::Mat latest_rgb_;
  bool have_latest_ = false;
  int64_t last_stepped_id_ = -1;
  int64_t latest_id_ = -1;

  ContextBuffer context_;
  std::map<int64_t, Frame> frames_;            ///< preprocessed frames the context may still use
  std::map<int64_t, Encoding> frame_cache_;    ///< per-frame observation encodings (ViNT/NoMaD)
  std::vector<int64_t> gnm_context_ids_;       ///< GNM: the context the cached stack encoding belongs to
  Encoding gnm_context_encoding_;

  std::vector<std::vector<float>> goal_images_;  ///< preprocessed goal / topomap nodes
  bool topomap_ = false;
  std::unique_ptr<TopomapNavigator> navigator_;
  int navigator_start_ = 0;
  GaussianNoise noise_;
};

}  // namespace policy
}  // namespace uni_nav
