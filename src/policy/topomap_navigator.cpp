#include "uni_nav/policy/topomap_navigator.h"

#include "../core/format.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace uni_nav {
namespace policy {

namespace {

using uni_nav::detail::format;

}  // namespace

const char* toString(TopomapRule rule) { return rule == TopomapRule::kNomad ? "nomad" : "gnm_vint"; }

std::vector<std::string> TopomapOptions::validate() const {
  std::vector<std::string> problems;
  if (radius < 0) problems.push_back(format("radius must be >= 0 (got %d)", radius));
  if (!std::isfinite(close_threshold))
    problems.push_back(format("close_threshold must be a finite number (got %g)", close_threshold));
  if (!(switch_margin >= 0.0) || !std::isfinite(switch_margin))
    problems.push_back(format("switch_margin must be a finite number >= 0 (got %g)", switch_margin));
  if (confirm_steps < 1) problems.push_back(format("confirm_steps must be >= 1 (got %d)", confirm_steps));
  return problems;
}

TopomapOptions TopomapOptions::reference(TopomapRule rule) {
  TopomapOptions o;
  o.rule = rule;
  o.switch_margin = 0.0;
  o.confirm_steps = 1;
  o.max_backward_jump = -1;
  return o;
}

void topomapWindow(int closest, int goal, int radius, int* start, int* end) {
  *start = std::max(closest - radius, 0);
  *end = std::min(closest + radius + 1, goal) + 1;
}

TopomapNavigator::TopomapNavigator(const TopomapOptions& options, int num_nodes, int goal_node, int start_node)
    : options_(options), num_nodes_(num_nodes) {
  std::vector<std::string> problems = options_.validate();
  if (num_nodes < 1) problems.push_back(format("the map needs at least one node (got %d)", num_nodes));
  if (!problems.empty()) {
    std::string message = "invalid TopomapNavigator options:";
    for (const std::string& p : problems) message += " " + p + ";";
    message.pop_back();
    throw std::invalid_argument(message);
  }
  setGoal(goal_node);
  reset(start_node);
}

void TopomapNavigator::setGoal(int goal_node) {
  const int goal = goal_node < 0 ? num_nodes_ - 1 : goal_node;
  if (goal >= num_nodes_)
    throw std::invalid_argument(
        format("TopomapNavigator: goal node %d is outside the map of %d nodes", goal_node, num_nodes_));
  goal_ = goal;
  closest_ = std::min(closest_, goal_);
  if (localized_ > goal_) localized_ = goal_;
}

void TopomapNavigator::reset(int start_node) {
  if (start_node < 0 || start_node > goal_)
    throw std::invalid_argument(
        format("TopomapNavigator: start node %d must be in [0, goal node %d]", start_node, goal_));
  closest_ = start_node;
  localized_ = -1;
  have_state_ = false;
  pending_ = -1;
  pending_count_ = 0;
}

int TopomapNavigator::windowStart() const {
  int s = 0, e = 0;
  topomapWindow(closest_, goal_, options_.radius, &s, &e);
  return s;
}

int TopomapNavigator::windowEnd() const {
  int s = 0, e = 0;
  topomapWindow(closest_, goal_, options_.radius, &s, &e);
  return e;
}

TopomapDecision TopomapNavigator::step(const std::vector<float>& distances) {
  TopomapDecision d;
  topomapWindow(closest_, goal_, options_.radius, &d.window_start, &d.window_end);
  const int s = d.window_start;
  const int n = d.window_end - d.window_start;
  if (static_cast<int>(distances.size()) != n)
    throw std::invalid_argument(format("TopomapNavigator::step: %zu distances for the window of %d nodes [%d, %d)",
                                       distances.size(), n, d.window_start, d.window_end));
  auto dist = [&](int node) { return distances[static_cast<size_t>(node - s)]; };

  // np.argmin: the first minimum (non-finite values are never chosen).
  int best = -1;
  for (int j = 0; j < n; ++j) {
    const float v = distances[static_cast<size_t>(j)];
    if (std::isfinite(v) && (best < 0 || v < distances[static_cast<size_t>(best)])) best = j;
  }
  d.closest = closest_;
  d.localized = localized_;
  if (best < 0) {
    d.reason = format("no finite distance among the %d window nodes [%d, %d): localisation unchanged", n,
                      d.window_start, d.window_end);
    return d;
  }
  d.valid = true;
  d.candidate = s + best;

  // The reference rule: localised at node L -> (closest node, tracked window index).
  const double thr = options_.close_threshold;
  auto rule = [&](int L, int* closest, int* track_j) {
    const int j = L - s;
    const double dj = static_cast<double>(distances[static_cast<size_t>(j)]);
    if (options_.rule == TopomapRule::kGnmVint) {
      const bool far = !(dj <= thr);  // dist > threshold (a non-finite distance counts as far)
      *track_j = far ? j : std::min(j + 1, n - 1);
      *closest = far ? L : std::min(L + 1, goal_);
    } else {
      *track_j = std::min(j + (dj < thr ? 1 : 0), n - 1);
      *closest = L;
    }
  };

  // Hysteresis: against the current closest node (always inside the window).
  int accepted = d.candidate;
  int closest = 0;
  int track_j = 0;
  rule(accepted, &closest, &track_j);
  std::string why;
  if (have_state_ && closest != closest_) {
    const int current = closest_;
    const double d_candidate = static_cast<double>(dist(d.candidate));
    const double d_current = static_cast<double>(dist(current));
    if (std::isfinite(d_current) && !(d_candidate + options_.switch_margin <= d_current)) {
      pending_count_ = pending_ == closest ? pending_count_ + 1 : 1;
      pending_ = closest;
      if (pending_count_ < options_.confirm_steps) {
        why = format(
            "hysteresis: kept node %d (d %.2f) against node %d (d %.2f): it must be %.2f closer or persist %d "
            "steps (%d so far); ",
            current, d_current, d.candidate, d_candidate, options_.switch_margin, options_.confirm_steps,
            pending_count_);
        accepted = current;
        d.held = true;
        rule(accepted, &closest, &track_j);
      }
    }
    if (options_.max_backward_jump >= 0 && closest < current - options_.max_backward_jump) {
      const int limit = current - options_.max_backward_jump;
      why = format("hysteresis: backward jump from node %d to node %d limited to node %d; ", current, closest, limit);
      accepted = limit;
      d.held = true;
      rule(accepted, &closest, &track_j);
    }
  }
  if (!d.held || closest != closest_) {
    pending_ = -1;
    pending_count_ = 0;
  }
  const double d_accepted = static_cast<double>(dist(accepted));
  if (options_.rule == TopomapRule::kGnmVint) {
    if (!(d_accepted <= thr))
      why += format("at node %d (d %.2f > close_threshold %.2f): tracking it", accepted, d_accepted, thr);
    else
      why += format("at node %d (d %.2f <= close_threshold %.2f): tracking node %d, closest node %d", accepted,
                    d_accepted, thr, s + track_j, closest);
  } else {
    why += format("at node %d (d %.2f %s close_threshold %.2f): sub-goal node %d", accepted, d_accepted,
                  d_accepted < thr ? "<" : ">=", thr, s + track_j);
  }
  have_state_ = true;
  localized_ = accepted;
  closest_ = closest;
  d.localized = accepted;
  d.closest = closest;
  d.track_index = track_j;
  d.track_node = s + track_j;
  d.track_distance = distances[static_cast<size_t>(track_j)];
  d.reached_goal = closest == goal_;
  if (d.reached_goal) why += format("; reached the goal node %d", goal_);
  d.reason = why;
  return d;
}

}  // namespace policy
}  // namespace uni_nav
