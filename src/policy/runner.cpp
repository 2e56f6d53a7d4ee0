#include "uni_nav/policy/runner.h"

#include <cmath>
#include <stdexcept>

namespace uni_nav {
namespace policy {

namespace {
constexpr double kSlack = 1e-6;  // s: clocks in integer nanoseconds, grid times in double
}

StepSchedule::StepSchedule(double rate) : rate_(rate) {
  if (!(rate > 0.0) || !std::isfinite(rate)) throw std::invalid_argument("StepSchedule: the rate must be > 0");
}

double StepSchedule::due(double now) const { return std::floor((now + kSlack) * rate_) / rate_; }

double StepSchedule::next(double t) const { return (std::floor((t + kSlack) * rate_) + 1.0) / rate_; }

std::vector<double> StepSchedule::before(double arrival) {
  std::vector<double> out;
  if (!next_ || (last_arrival_ && arrival < *last_arrival_)) {
    next_ = std::ceil((arrival - kSlack) * rate_);  // the first grid index at or after the arrival
    last_arrival_ = arrival;
    return out;
  }
  last_arrival_ = arrival;
  while (*next_ / rate_ < arrival - kSlack) {
    out.push_back(*next_ / rate_);
    *next_ += 1.0;
  }
  return out;
}

std::optional<double> StepSchedule::finish() {
  if (!next_) return std::nullopt;
  const double t = *next_ / rate_;
  *next_ += 1.0;
  return t;
}

PolicyRunner::PolicyRunner(Policy* policy)
    : policy_(policy), camera_rate_(policy->options().context.mode == ContextMode::kCameraRate) {}

void PolicyRunner::offer(RunnerFrame frame) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++offered_;
  if (!camera_rate_) pending_.clear();  // only the newest is stepped on
  pending_.push_back(std::move(frame));
}

uint64_t PolicyRunner::framesOffered() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return offered_;
}

void PolicyRunner::reset() {
  std::lock_guard<std::mutex> lock(mutex_);
  pending_.clear();
  last_time_.reset();
  last_fed_stamp_.reset();
}

RunnerStep PolicyRunner::step(double time) {
  RunnerStep out;
  out.time = time;
  if (last_time_ && time < *last_time_) {
    policy_->reset();
    last_fed_stamp_.reset();
    out.clock_jumped = true;
    out.jumped_from = *last_time_;
  }
  last_time_ = time;
  std::vector<RunnerFrame> frames;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    frames.swap(pending_);
  }
  for (RunnerFrame& f : frames) {
    if (last_fed_stamp_ && f.stamp <= *last_fed_stamp_) {  // the same frame again, or one older than the context
      ++out.skipped;
      continue;
    }
    std::string why;
    cv::Mat rgb = f.decode ? f.decode(&why) : cv::Mat();
    if (rgb.empty()) {
      ++out.undecodable;
      out.decode_error = why.empty() ? "the frame did not decode" : why;
      continue;
    }
    policy_->addFrame(f.stamp, rgb);
    last_fed_stamp_ = f.stamp;
    frame_id_ = f.frame_id;
    out.newest_rgb = rgb;
    ++out.frames_fed;
  }
  undecodable_ += static_cast<uint64_t>(out.undecodable);
  skipped_ += static_cast<uint64_t>(out.skipped);
  out.step = policy_->step(time);
  if (!out.decode_error.empty() && !out.step.produced) out.step.reason = out.decode_error;
  out.frame_id = frame_id_;
  return out;
}

std::vector<BaseWaypoint> toBase(const std::vector<MetricWaypoint>& waypoints, const CameraMount& mount) {
  std::vector<BaseWaypoint> out;
  out.reserve(waypoints.size());
  for (const MetricWaypoint& w : waypoints) out.push_back(toBase(w.x, w.y, w.yaw, w.has_yaw, mount));
  return out;
}

}  // namespace policy
}  // namespace uni_nav
