#include "uni_nav/chain_latency.h"

#include <algorithm>
#include <cmath>

namespace uni_nav {

Percentiles percentiles(std::vector<double> values) {
  Percentiles p;
  p.n = values.size();
  if (values.empty()) return p;
  p.p50 = percentile(values, 0.50);
  p.p99 = percentile(values, 0.99);
  p.max = *std::max_element(values.begin(), values.end());
  return p;
}

void ChainLatencyTracker::frame(double stamp, double arrival) {
  frames_.push_back({stamp, arrival});
  while (frames_.size() > frame_history_) frames_.pop_front();
}

void ChainLatencyTracker::waypoints(double stamp, double arrival) {
  // Stamps are copied, not recomputed, along the chain; 1 us absorbs the double conversion (frames are >= 10 ms apart).
  const auto it = std::find_if(frames_.rbegin(), frames_.rend(),
                               [stamp](const Frame& f) { return std::abs(f.stamp - stamp) < 1e-6; });
  if (it == frames_.rend()) {
    ++unmatched_;
    return;
  }
  if (awaiting_controller_) ++superseded_;
  ChainLatencySample s;
  s.capture = stamp;
  s.frame_arrival = it->arrival;
  s.waypoints_arrival = arrival;
  awaiting_controller_ = s;
}

void ChainLatencyTracker::controllerCommand(double arrival) {
  if (!awaiting_controller_ || arrival < awaiting_controller_->waypoints_arrival) return;
  awaiting_controller_->controller_arrival = arrival;
  // A newer controller command carries newer waypoints: the older sample still waits for its first mux cycle,
  // which is the one that takes up either command, so keep the older (it started first).
  if (!awaiting_mux_) awaiting_mux_ = awaiting_controller_;
  else ++superseded_;
  awaiting_controller_.reset();
}

void ChainLatencyTracker::muxCommand(double arrival) {
  if (!awaiting_mux_ || arrival < awaiting_mux_->controller_arrival) return;
  awaiting_mux_->mux_arrival = arrival;
  complete_.push_back(*awaiting_mux_);
  awaiting_mux_.reset();
  awaiting_pose_ = complete_.size() - 1;
}

void ChainLatencyTracker::chairPose(double arrival) {
  if (!awaiting_pose_ || arrival < complete_[*awaiting_pose_].mux_arrival) return;
  complete_[*awaiting_pose_].pose_arrival = arrival;
  awaiting_pose_.reset();
}

ChainLatencyStats ChainLatencyTracker::stats() const {
  std::vector<double> r, p, c, m, t, ch, l;
  for (const auto& s : complete_) {
    r.push_back(s.receiver());
    p.push_back(s.policy());
    c.push_back(s.controller());
    m.push_back(s.mux());
    t.push_back(s.total());
    if (s.hasPose()) {
      ch.push_back(s.chair());
      l.push_back(s.loop());
    }
  }
  return {percentiles(r), percentiles(p), percentiles(c), percentiles(m),
          percentiles(t), percentiles(ch), percentiles(l)};
}

}  // namespace uni_nav
