#include "uni_nav/policy/topomap_builder.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace uni_nav {
namespace policy {

namespace {

// Spacings are reached within rounding: 30 Hz stamps from integer nanoseconds, distances summed in double.
constexpr double kSecondsEps = 1e-6;
constexpr double kMetresEps = 1e-9;
constexpr double kPi = 3.14159265358979323846;

std::string formatStamp(double s) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9f s", s);
  return buf;
}

bool finitePose(const Pose2D& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.yaw); }

double wrapAngle(double a) {
  a = std::remainder(a, 2.0 * kPi);  // [-pi, pi]
  return a <= -kPi ? a + 2.0 * kPi : a;
}

}  // namespace

const char* toString(SpacingMode mode) { return mode == SpacingMode::kMetres ? "metres" : "seconds"; }

double yawOf(double qx, double qy, double qz, double qw) {
  // atan2 of the rotated x axis' components; both arguments scale with |q|^2, so no normalisation is needed.
  return wrapAngle(std::atan2(2.0 * (qw * qz + qx * qy), qw * qw + qx * qx - qy * qy - qz * qz));
}

std::vector<std::string> TopomapBuilderOptions::validate() const {
  std::vector<std::string> problems;
  if (!(spacing > 0.0) || !std::isfinite(spacing))
    problems.push_back(std::string("spacing must be > 0 ") + (mode == SpacingMode::kMetres ? "m" : "s"));
  if (!(smoothing_s >= 0.0) || !std::isfinite(smoothing_s)) problems.push_back("smoothing_s must be >= 0");
  if (!(min_step_m >= 0.0) || !std::isfinite(min_step_m)) problems.push_back("min_step_m must be >= 0");
  if (!(max_speed_mps > 0.0) || !std::isfinite(max_speed_mps)) problems.push_back("max_speed_mps must be > 0");
  if (!(jump_min_m > 0.0) || !std::isfinite(jump_min_m)) problems.push_back("jump_min_m must be > 0");
  return problems;
}

TopomapBuilder::TopomapBuilder(const TopomapBuilderOptions& options) : options_(options) {
  const std::vector<std::string> problems = options.validate();
  if (!problems.empty()) {
    std::string msg = "topomap builder options:";
    for (const auto& p : problems) msg += " " + p + ";";
    msg.pop_back();
    throw std::invalid_argument(msg);
  }
}

void TopomapBuilder::updateOdometer(double stamp, const Pose2D& pose) {
  if (!have_pose_) {
    have_pose_ = true;
    last_x_ = pose.x;
    last_y_ = pose.y;
    last_change_stamp_ = stamp;
    window_.push_back({stamp, pose.x, pose.y});
    anchor_x_ = pose.x;
    anchor_y_ = pose.y;
    return;
  }
  const double dx = pose.x - last_x_, dy = pose.y - last_y_;
  const double step = std::hypot(dx, dy);
  if (step > 0.0) {
    const double dt = stamp - last_change_stamp_;
    if (step > options_.jump_min_m && step > options_.max_speed_mps * dt) {
      stats_.jumps.push_back({stamp, step, dt, options_.count_jumps});
      if (!options_.count_jumps) {
        offset_x_ += dx;
        offset_y_ += dy;
        stats_.jumped_m += step;
      }
    }
    last_change_stamp_ = stamp;
  }
  last_x_ = pose.x;
  last_y_ = pose.y;

  window_.push_back({stamp, pose.x - offset_x_, pose.y - offset_y_});
  while (window_.size() > 1 && window_.front().stamp <= stamp - options_.smoothing_s) window_.pop_front();
  double sx = 0.0, sy = 0.0;
  for (const Sample& s : window_) {
    sx += s.x;
    sy += s.y;
  }
  sx /= static_cast<double>(window_.size());
  sy /= static_cast<double>(window_.size());
  const double d = std::hypot(sx - anchor_x_, sy - anchor_y_);
  if (d > 0.0 && d >= options_.min_step_m) {
    distance_ += d;
    anchor_x_ = sx;
    anchor_y_ = sy;
  }
  stats_.path_length_m = distance_;
}

TopomapNode TopomapBuilder::makeNode(const CandidateFrame& frame, bool final_frame) const {
  TopomapNode n;
  n.node = nodes_.size();
  n.frame = frame;
  n.distance_m = frame.pose ? distance_ : 0.0;
  n.elapsed_s = frame.stamp - stats_.first_stamp;
  n.final_frame = final_frame;
  return n;
}

TopomapBuilder::Result TopomapBuilder::add(const CandidateFrame& in) {
  if (finished_) throw TopomapError("topomap builder: add() after finish()");
  if (!std::isfinite(in.stamp)) throw TopomapError("frame stamp is not finite");
  if (have_stamp_ && in.stamp < last_stamp_)
    throw TopomapError("time goes backwards: frame stamp " + formatStamp(in.stamp) +
                       " is before the previous frame's " + formatStamp(last_stamp_));
  CandidateFrame frame = in;
  if (frame.pose && !finitePose(*frame.pose)) frame.pose.reset();
  if (!have_stamp_) stats_.first_stamp = frame.stamp;
  have_stamp_ = true;
  last_stamp_ = frame.stamp;
  stats_.last_stamp = frame.stamp;
  ++stats_.frames;
  if (frame.pose) {
    updateOdometer(frame.stamp, *frame.pose);
  } else {
    ++stats_.frames_without_pose;
    if (options_.mode == SpacingMode::kMetres) return Result::kNoPose;
  }

  last_eligible_ = frame;
  last_eligible_distance_ = distance_;
  bool node = nodes_.empty();
  if (!node) {
    const TopomapNode& prev = nodes_.back();
    if (options_.mode == SpacingMode::kMetres)
      node = distance_ - prev.distance_m >= options_.spacing - kMetresEps;
    else
      node = frame.stamp - prev.frame.stamp >= options_.spacing - kSecondsEps;
  }
  last_eligible_is_node_ = node;
  if (!node) return Result::kSkipped;
  nodes_.push_back(makeNode(frame, false));
  return Result::kNode;
}

void TopomapBuilder::rejectLastNode() {
  if (nodes_.empty()) throw TopomapError("topomap builder: rejectLastNode() without nodes");
  if (last_eligible_ && nodes_.back().frame.index == last_eligible_->index &&
      nodes_.back().frame.stamp == last_eligible_->stamp)
    last_eligible_.reset();  // never offered again as the final frame
  nodes_.pop_back();
  last_eligible_is_node_ = false;
  ++stats_.rejected_nodes;
}

const TopomapNode* TopomapBuilder::finish() {
  if (finished_) return nullptr;
  finished_ = true;
  if (options_.mode == SpacingMode::kMetres && stats_.frames > 0 && stats_.frames_without_pose == stats_.frames)
    throw TopomapError("metres spacing needs poses: none of the " + std::to_string(stats_.frames) + " frames had one");
  if (!options_.include_last || !last_eligible_ || last_eligible_is_node_) return nullptr;
  TopomapNode n;
  n.node = nodes_.size();
  n.frame = *last_eligible_;
  n.distance_m = last_eligible_->pose ? last_eligible_distance_ : 0.0;
  n.elapsed_s = last_eligible_->stamp - stats_.first_stamp;
  n.final_frame = true;
  nodes_.push_back(n);
  last_eligible_is_node_ = true;
  return &nodes_.back();
}

// --- PoseTrack ---------------------------------------------------------------------------------------------------

void PoseTrack::add(double stamp, const Pose2D& pose) {
  if (!std::isfinite(stamp) || !finitePose(pose)) return;
  if (!samples_.empty() && stamp < samples_.back().stamp) sorted_ = false;
  samples_.push_back({stamp, pose});
}

void PoseTrack::sort() const {
  if (sorted_) return;
  std::stable_sort(samples_.begin(), samples_.end(),
                   [](const Sample& a, const Sample& b) { return a.stamp < b.stamp; });
  sorted_ = true;
}

double PoseTrack::firstStamp() const {
  sort();
  return samples_.front().stamp;
}

double PoseTrack::lastStamp() const {
  sort();
  return samples_.back().stamp;
}

std::optional<Pose2D> PoseTrack::at(double stamp) const {
  if (samples_.empty() || !std::isfinite(stamp)) return std::nullopt;
  sort();
  const auto it =
      std::lower_bound(samples_.begin(), samples_.end(), stamp, [](const Sample& s, double t) { return s.stamp < t; });
  if (it != samples_.end() && it->stamp == stamp) return it->pose;
  auto nearest = [&](const Sample* a, const Sample* b) -> std::optional<Pose2D> {
    const Sample* best = nullptr;
    for (const Sample* s : {a, b})
      if (s && (!best || std::abs(s->stamp - stamp) < std::abs(best->stamp - stamp))) best = s;
    if (best && std::abs(best->stamp - stamp) <= tolerance_s_) return best->pose;
    return std::nullopt;
  };
  if (it == samples_.begin()) return nearest(&*it, nullptr);
  if (it == samples_.end()) return nearest(&samples_.back(), nullptr);
  const Sample& a = *(it - 1);
  const Sample& b = *it;
  if (b.stamp - a.stamp > max_gap_s_) return nearest(&a, &b);
  const double f = (stamp - a.stamp) / (b.stamp - a.stamp);
  Pose2D p;
  p.x = a.pose.x + f * (b.pose.x - a.pose.x);
  p.y = a.pose.y + f * (b.pose.y - a.pose.y);
  p.yaw = wrapAngle(a.pose.yaw + f * wrapAngle(b.pose.yaw - a.pose.yaw));
  return p;
}

}  // namespace policy
}  // namespace uni_nav
