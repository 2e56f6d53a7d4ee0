#include "uni_nav/policy/policy.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "uni_nav/policy/ddpm.h"
#include "uni_nav/policy/preprocess.h"

namespace uni_nav {
namespace policy {

namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

}  // namespace

const char* toString(PolicyMode mode) { return mode == PolicyMode::kExplore ? "explore" : "navigate"; }

bool parsePolicyMode(const std::string& text, PolicyMode* mode) {
  if (text == "navigate") *mode = PolicyMode::kNavigate;
  else if (text == "explore") *mode = PolicyMode::kExplore;
  else return false;
  return true;
}

bool parseWaypointScaling(const std::string& text, WaypointScaling* scaling) {
  if (text == "spacing") *scaling = WaypointScaling::kSpacing;
  else if (text == "max_v_over_rate") *scaling = WaypointScaling::kMaxVOverRate;
  else return false;
  return true;
}

std::vector<std::string> PolicyOptions::validate() const {
  std::vector<std::string> p;
  for (const std::string& s : context.validate()) p.push_back(s);
  for (const std::string& s : topomap.validate()) p.push_back(s);
  if (waypoint_index < 0) p.push_back("waypoint_index must be >= 0");
  if (!std::isfinite(waypoint_spacing) || waypoint_spacing > 10.0)
    p.push_back("waypoint_spacing must be <= 10 m per unit (<= 0: the model file's value)");
  if (scaling == WaypointScaling::kMaxVOverRate && !(max_v > 0.0 && frame_rate > 0.0))
    p.push_back("max_v and frame_rate must be > 0 for waypoint_scaling max_v_over_rate");
  if (!(close_threshold >= 0.0)) p.push_back("close_threshold must be >= 0");
  if (num_samples < 1 || num_samples > 256) p.push_back("num_samples must be in [1, 256]");
  if (!(stale_timeout > 0.0)) p.push_back("stale_timeout must be > 0");
  return p;
}

namespace {
PolicyOptions withModel(PolicyOptions o, const ModelInfo& info) {
  o.context.context_size = info.context_size;
  o.topomap.rule = info.type == ModelType::kNomad ? TopomapRule::kNomad : TopomapRule::kGnmVint;
  return o;
}
}  // namespace

Policy::Policy(std::unique_ptr<PolicyModel> model, const PolicyOptions& options)
    : model_(std::move(model)),
      options_(withModel(options, model_->info())),
      context_((options_.validate().empty() ? options_.context : ContextBufferOptions())),
      noise_(options.seed) {
  std::vector<std::string> problems = options_.validate();
  if (options_.waypoint_index >= model_->info().len_traj_pred)
    problems.push_back("waypoint_index " + std::to_string(options_.waypoint_index) + " is outside the model's " +
                       std::to_string(model_->info().len_traj_pred) + " waypoints");
  if (!problems.empty()) {
    std::string all = "invalid policy options:";
    for (const auto& p : problems) all += " " + p + ";";
    throw std::invalid_argument(all);
  }
  if (options_.scaling == WaypointScaling::kMaxVOverRate)
    spacing_m_ = options_.max_v / options_.frame_rate;
  else
    spacing_m_ = options_.waypoint_spacing > 0.0 ? options_.waypoint_spacing : model_->info().metric_waypoint_spacing;
}

Policy::~Policy() = default;

std::vector<float> Policy::preprocess(const cv::Mat& rgb) const {
  PreprocessOptions o;
  o.width = model_->info().image_width;
  o.height = model_->info().image_height;
  o.center_crop_4_3 = options_.center_crop;
  return preprocessImage(rgb, o);
}

void Policy::addFrame(double stamp, const cv::Mat& rgb) {
  if (rgb.empty() || rgb.type() != CV_8UC3) throw std::invalid_argument("addFrame: needs an 8-bit RGB image");
  latest_rgb_ = rgb;
  latest_stamp_ = stamp;
  latest_id_ = next_id_++;
  have_latest_ = true;
  if (options_.context.mode == ContextMode::kCameraRate) {
    // The reference's behaviour: every arrival joins the context queue.
    Frame f;
    f.id = latest_id_;
    f.stamp = stamp;
    f.image = preprocess(rgb);
    frames_[f.id] = std::move(f);
    dropFrames(context_.push(latest_id_, stamp).dropped);
  }
}

void Policy::dropFrames(const std::vector<int64_t>& ids) {
  for (int64_t id : ids) {
    frames_.erase(id);
    frame_cache_.erase(id);
  }
}

void Policy::reset() {
  context_.clear();
  frames_.clear();
  frame_cache_.clear();
  gnm_context_ids_.clear();
  gnm_context_encoding_ = Encoding();
  have_latest_ = false;
  last_stepped_id_ = -1;
  if (navigator_) navigator_->reset(navigator_start_);
}

void Policy::setGoal(const cv::Mat& rgb) {
  goal_images_ = {preprocess(rgb)};
  topomap_ = false;
  navigator_.reset();
}

bool Policy::setGoalFromCurrent() {
  if (!have_latest_) return false;
  setGoal(latest_rgb_);
  return true;
}

void Policy::setTopomap(const std::vector<cv::Mat>& nodes, int goal_node, int start_node) {
  if (nodes.empty()) throw std::invalid_argument("setTopomap: the map has no nodes");
  const int n = static_cast<int>(nodes.size());
  const int goal = goal_node < 0 ? n - 1 : goal_node;
  if (goal >= n) throw std::invalid_argument("setTopomap: goal node " + std::to_string(goal) + " >= " +
                                             std::to_string(n) + " nodes");
  if (start_node < 0 || start_node > goal)
    throw std::invalid_argument("setTopomap: start node " + std::to_string(start_node) + " outside [0, goal]");
  std::vector<std::vector<float>> images;
  images.reserve(nodes.size());
  for (const cv::Mat& m : nodes) images.push_back(preprocess(m));
  goal_images_ = std::move(images);
  topomap_ = true;
  navigator_ = std::make_unique<TopomapNavigator>(options_.topomap, n, goal, start_node);
  navigator_start_ = start_node;
}

void Policy::relocalize(int node) {
  if (!navigator_) throw std::invalid_argument("relocalize: no topological map loaded");
  navigator_->reset(node);
}

void Policy::clearGoal() {
  goal_images_.clear();
  topomap_ = false;
  navigator_.reset();
}

void Policy::setMode(PolicyMode mode) {
  if (mode == PolicyMode::kExplore && model_->info().type != ModelType::kNomad)
    throw std::invalid_argument(std::string("explore mode needs a NoMaD model (this is ") +
                                toString(model_->info().type) + ")");
  mode_ = mode;
}

std::vector<MetricWaypoint> Policy::toMetric(const std::vector<std::array<float, 4>>& wp, bool has_angle) const {
  std::vector<MetricWaypoint> out;
  out.reserve(wp.size());
  for (const auto& w : wp) {
    MetricWaypoint m;
    m.x = w[0] * spacing_m_;
    m.y = w[1] * spacing_m_;
    if (has_angle) {
      m.yaw = std::atan2(w[3], w[2]);
      m.has_yaw = true;
    }
    out.push_back(m);
  }
  return out;
}

std::vector<std::array<float, 4>> Policy::sampleNomad(const Encoding& cond,
                                                      std::vector<std::vector<MetricWaypoint>>* all, int* chosen) {
  const ModelInfo& info = model_->info();
  const int n = options_.num_samples, len = info.len_traj_pred;
  DdpmOptions d;
  d.num_train_timesteps = info.diffusion.num_train_timesteps;
  d.beta_schedule = info.diffusion.beta_schedule;
  d.clip_sample = info.diffusion.clip_sample;
  d.prediction_type = info.diffusion.prediction_type;
  d.variance_type = info.diffusion.variance_type;
  d.num_inference_steps = info.diffusion.num_inference_steps;
  const DdpmScheduler scheduler(d);
  const size_t size = static_cast<size_t>(n) * len * 2;
  const std::vector<float> sample = scheduler.sample(
      noise_.sample(size),
      [&](const std::vector<float>& x, int64_t t) { return model_->predictNoise(x, n, static_cast<int>(t), cond); },
      noise_);
  ActionStats stats;
  stats.min = {info.action_min[0], info.action_min[1]};
  stats.max = {info.action_max[0], info.action_max[1]};
  const std::vector<double> xy = actionsToWaypoints(sample, n, len, stats);
  all->clear();
  std::vector<std::array<float, 4>> first;
  for (int s = 0; s < n; ++s) {
    std::vector<std::array<float, 4>> wp(len);
    for (int k = 0; k < len; ++k) {
      const size_t i = (static_cast<size_t>(s) * len + k) * 2;
      wp[k] = {static_cast<float>(xy[i]), static_cast<float>(xy[i + 1]), 1.0f, 0.0f};
    }
    all->push_back(toMetric(wp, false));
    if (s == 0) first = wp;
  }
  // The reference deployment takes the first sample of the batch.
  *chosen = 0;
  return first;
}

PolicyStep Policy::step(double now) {
  const auto t0 = Clock::now();
  PolicyStep out;
  const ModelInfo& info = model_->info();
  if (!have_latest_) {
    out.reason = "no camera frame yet";
    return out;
  }
  if (now - latest_stamp_ > options_.stale_timeout) {
    out.reason = "camera frame stale (" + std::to_string(now - latest_stamp_) + " s old > stale_timeout " +
                 std::to_string(options_.stale_timeout) + " s)";
    return out;
  }
  if (latest_id_ == last_stepped_id_) {
    out.reason = "no new camera frame since the last step";
    return out;
  }
  last_stepped_id_ = latest_id_;
  if (options_.context.mode == ContextMode::kTimestamp) {
    // Only frames that were the newest at a step join the context: each is preprocessed and encoded once.
    const auto tp = Clock::now();
    Frame f;
    f.id = latest_id_;
    f.stamp = latest_stamp_;
    f.image = preprocess(latest_rgb_);
    frames_[f.id] = std::move(f);
    out.timing.preprocess_ms = msSince(tp);
    dropFrames(context_.push(latest_id_, latest_stamp_).dropped);
  }
  const Context ctx = context_.context();
  out.frame_id = latest_id_;
  out.stamp = latest_stamp_;
  if (!ctx.full) {
    out.reason = "context not full: " + ctx.reason;
    return out;
  }
  out.context_max_slot_error = ctx.max_slot_error;
  const bool explore = mode_ == PolicyMode::kExplore;
  if (!explore && goal_images_.empty()) {
    out.reason = "no goal (set a goal image or load a topological map)";
    return out;
  }

  // Observation encodings, from the cache where possible.
  std::vector<PolicyModel::Image> stack;
  for (int64_t id : ctx.frame_ids) stack.push_back(frames_.at(id).image.data());
  const PolicyModel::Image current = stack.back();
  // Goals: one image, or the localisation window of the topological map.
  int window_start = 0;
  std::vector<PolicyModel::Image> goals;
  if (!explore) {
    if (topomap_) {
      window_start = navigator_->windowStart();
      for (int i = window_start; i < navigator_->windowEnd(); ++i) goals.push_back(goal_images_[i].data());
    } else {
      goals.push_back(goal_images_[0].data());
    }
  }
  // The frames without a cached encoding (GNM: the stack when the context changed) and the goals, in one batch
  // shared out over the model's workers.
  const auto te = Clock::now();
  std::vector<PolicyModel::Image> missing;
  std::vector<int64_t> missing_ids;
  if (info.per_frame_encoding) {
    for (int64_t id : ctx.frame_ids)
      if (!frame_cache_.count(id)) {
        missing.push_back(frames_.at(id).image.data());
        missing_ids.push_back(id);
      }
  } else if (ctx.frame_ids != gnm_context_ids_) {
    missing = stack;
  }
  const std::vector<PolicyModel::Image> current_input =
      info.per_frame_encoding ? std::vector<PolicyModel::Image>{current} : stack;
  PolicyModel::Encoded enc = model_->encodeObservationAndGoals(missing, current_input, goals);
  std::vector<Encoding> context;
  if (info.per_frame_encoding) {
    for (size_t i = 0; i < enc.frames.size(); ++i) frame_cache_[missing_ids[i]] = enc.frames[i];
    for (int64_t id : ctx.frame_ids) context.push_back(frame_cache_.at(id));
  } else {
    if (!missing.empty()) {
      gnm_context_encoding_ = enc.frames.at(0);
      gnm_context_ids_ = ctx.frame_ids;
    }
    context.push_back(gnm_context_encoding_);
  }
  std::vector<Encoding>& goal_enc = enc.goals;
  out.timing.frames_encoded = static_cast<int>(missing.size());
  out.timing.goals_encoded = static_cast<int>(goal_enc.size());
  out.timing.encode_ms = msSince(te);  // observation and goals together

  const auto td = Clock::now();
  std::vector<float> distances;
  std::vector<std::vector<std::array<float, 4>>> waypoints;  // GNM/ViNT: per goal
  std::vector<Encoding> conds;
  if (info.type == ModelType::kNomad) {
    conds = model_->condition(context, goal_enc, explore);
    distances = explore ? std::vector<float>{std::nanf("")} : model_->distance(conds);
  } else {
    for (RawPrediction& p : model_->decode(context, goal_enc)) {
      distances.push_back(p.distance);
      waypoints.push_back(std::move(p.waypoints));
    }
  }
  // Which goal's output to use.
  size_t use = 0;
  if (topomap_ && !explore) {
    out.topomap = navigator_->step(distances);
    if (!out.topomap.valid) {
      out.reason = "topological map: " + out.topomap.reason;
      return out;
    }
    use = static_cast<size_t>(out.topomap.track_index);
    out.reached_goal = out.topomap.reached_goal;
  } else if (!explore) {
    out.reached_goal = distances[0] <= options_.close_threshold;
  }
  out.distance = distances.at(std::min(use, distances.size() - 1));
  std::vector<std::array<float, 4>> chosen;
  if (info.type == ModelType::kNomad) {
    chosen = sampleNomad(conds.at(std::min(use, conds.size() - 1)), &out.samples, &out.chosen_sample);
  } else {
    chosen = waypoints.at(use);
  }
  out.timing.decode_ms = msSince(td);
  out.waypoints = toMetric(chosen, info.learn_angle);
  out.track_index = options_.waypoint_index;
  out.produced = true;
  out.reason = "ok";
  out.timing.total_ms = msSince(t0);
  return out;
}

}  // namespace policy
}  // namespace uni_nav
