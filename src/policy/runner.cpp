#include "uni_nav/policy/runner.h"

#include <algorithm>
#include <cmath>
#include <iterator>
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

PolicyRunner::PolicyRunner(Policy* policy, double step_period)
    : policy_(policy),
      camera_rate_(policy->options().context.mode == ContextMode::kCameraRate),
      period_(step_period > 0.0 && std::isfinite(step_period) ? step_period : 0.0) {}

void PolicyRunner::offer(RunnerFrame frame) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++offered_;
  if (!camera_rate_ && period_ == 0.0) pending_.clear();  // only the newest is stepped on
  pending_.push_back(std::move(frame));
  if (!camera_rate_ && pending_.size() > kMaxPending) pending_.erase(pending_.begin());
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

std::vector<RunnerFrame> PolicyRunner::chooseFrames(std::vector<RunnerFrame> frames, std::optional<double> previous,
                                                   double time) {
  std::vector<double> times;  // the grid times since the previous step, oldest first, ending with this one
  if (previous && time > *previous) {
    const int steps = std::min(kMaxCatchUp, static_cast<int>(std::floor((time - *previous) / period_ + 1e-6)));
    for (int k = steps - 1; k >= 1; --k) times.push_back(time - k * period_);
  }
  times.push_back(time);
  std::vector<RunnerFrame> chosen;
  size_t next = 0;  // frames are in arrival order: each grid time takes one after the previous grid time's
  for (double g : times) {
    std::optional<size_t> best;
    for (size_t i = next; i < frames.size(); ++i)
      if (frames[i].stamp <= g + kSlack) best = i;
    if (best) {
      chosen.push_back(std::move(frames[*best]));
      next = *best + 1;
    }
  }
  if (chosen.empty()) {  // every frame is stamped after the step time (a clock ahead of ours): the newest
    chosen.push_back(std::move(frames.back()));
    return chosen;
  }
  if (next < frames.size()) {  // captured after this step's time: the next step's candidates
    std::lock_guard<std::mutex> lock(mutex_);
    pending_.insert(pending_.begin(), std::make_move_iterator(frames.begin() + static_cast<std::ptrdiff_t>(next)),
                    std::make_move_iterator(frames.end()));
    if (pending_.size() > kMaxPending)
      pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(pending_.size() - kMaxPending));
  }
  return chosen;
}

RunnerStep PolicyRunner::step(double time) {
  RunnerStep out;
  out.time = time;
  std::optional<double> previous = last_time_;
  if (last_time_ && time < *last_time_) {
    previous.reset();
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
  if (!camera_rate_ && period_ > 0.0 && !frames.empty()) frames = chooseFrames(std::move(frames), previous, time);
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
