// Localisation on a topological map (numbered node images, 0 .. N-1) and the choice of the sub-goal, as the
// reference deployment does it (visualnav-transformer deployment/src/navigate.py, with its July 2024 fix of the
// closest-node update), plus optional hysteresis. Torch-free and ROS-free: the caller runs the model on the window's
// nodes and passes the predicted distances in.
//
// Reference rule, each step, with c the current closest node, G the goal node and r the radius:
//   window = nodes [max(c - r, 0), min(c + r + 1, G) + 1)  (navigate.py: end = min(c + r + 1, G); topomap[start:end+1])
//   i = argmin(dist) (first minimum, like np.argmin), N = window size;
//   GNM / ViNT:  dist[i] > close_threshold -> track node start + i,            c = start + i
//                otherwise                 -> track node start + min(i+1, N-1), c = min(start + i + 1, G)
//   NoMaD:       c = start + i; track (condition on) node start + min(i + int(dist[i] < close_threshold), N-1)
//                (note the strict '<' here against the '>' above: at dist == threshold the two rules differ)
//   reached_goal = (c == G), after the update.
//
// Hysteresis (not in the reference; it answers the known closest-node flicker). Each step the reference rule gives
// a candidate closest node c' from the argmin L'; when c' differs from the current closest node c (always inside the
// window):
//   - margin / persistence: c' is accepted at once only if dist[L'] + switch_margin <= dist[c]; otherwise only once
//     it has come out as the candidate for confirm_steps consecutive steps. Until then the robot stays localised at
//     c and the reference rule is applied to L = c (so a GNM/ViNT advance past c within the threshold still happens);
//   - backward limit: a closest node before c - max_backward_jump is not taken; the rule is applied to
//     L = c - max_backward_jump instead (never further back in one step). max_backward_jump < 0: no limit.
//   With switch_margin 0 or confirm_steps 1 the first filter accepts every candidate, and with max_backward_jump < 0
//   (or >= radius) the second never acts: TopomapOptions::reference() gives exactly the reference's behaviour.
//   The first step after construction / reset() takes the argmin as it is (the start node is only the first
//   window's centre).
#pragma once

#include <string>
#include <vector>

namespace uni_nav {
namespace policy {

enum class TopomapRule {
  kGnmVint,  ///< navigate.py's GNM / ViNT branch (waypoints of the tracked node; the closest node advances)
  kNomad,    ///< navigate.py's NoMaD branch (sub-goal conditioning; the closest node is the argmin)
};
const char* toString(TopomapRule rule);

struct TopomapOptions {
  TopomapRule rule = TopomapRule::kGnmVint;
  int radius = 4;                ///< r, >= 0 (navigate.py --radius)
  double close_threshold = 3.0;  ///< distance (policy steps) below which a node counts as reached (--close-threshold)
  double switch_margin = 1.0;    ///< hysteresis: distance a new node must beat the current one by, >= 0
  int confirm_steps = 2;         ///< hysteresis: steps a new node must persist otherwise, >= 1
  int max_backward_jump = 1;     ///< hysteresis: most nodes the localisation may go back per step; < 0: no limit

  /// Problems with the options, one message each; empty when valid.
  std::vector<std::string> validate() const;
  /// The reference's behaviour: no hysteresis.
  static TopomapOptions reference(TopomapRule rule = TopomapRule::kGnmVint);
};

struct TopomapDecision {
  bool valid = false;           ///< false: no finite distance; nothing changed; `reason` says why
  int window_start = 0;         ///< first node of the window the distances were for
  int window_end = 0;           ///< one past its last node
  int candidate = -1;           ///< this step's argmin node
  int localized = -1;           ///< the node the rule was applied to (candidate unless hysteresis held or limited)
  int closest = 0;              ///< the closest node after this step (centre of the next window)
  int track_node = -1;          ///< node whose prediction to use (GNM/ViNT waypoints; NoMaD conditioning)
  int track_index = -1;         ///< track_node - window_start: its index in the batch of the window
  float track_distance = 0.0f;  ///< the predicted distance to track_node
  bool held = false;            ///< hysteresis kept the current node or limited a backward jump this step
  bool reached_goal = false;
  std::string reason;
};

/// Window [start, end) of the reference for closest node c and goal node G (c in [0, G]).
void topomapWindow(int closest, int goal, int radius, int* start, int* end);

class TopomapNavigator {
 public:
  /// A map of num_nodes >= 1 nodes; goal_node < 0 means the last node; start_node in [0, goal]. Throws
  /// std::invalid_argument for invalid options or nodes.
  TopomapNavigator(const TopomapOptions& options, int num_nodes, int goal_node = -1, int start_node = 0);

  /// The window the next step() expects distances for: nodes [windowStart(), windowEnd()).
  int windowStart() const;
  int windowEnd() const;
  int windowSize() const { return windowEnd() - windowStart(); }

  /// One localisation step with the predicted distance to each window node (in window order). Non-finite
  /// distances are never chosen. Throws std::invalid_argument when distances.size() != windowSize().
  TopomapDecision step(const std::vector<float>& distances);

  int closest() const { return closest_; }
  int localized() const { return localized_; }
  int goal() const { return goal_; }
  int numNodes() const { return num_nodes_; }
  bool reachedGoal() const { return closest_ == goal_; }
  const TopomapOptions& options() const { return options_; }

  /// Restart the localisation at start_node (in [0, goal]); forgets the hysteresis state.
  void reset(int start_node = 0);
  /// A new goal node (< 0: the last node); the closest node is clamped to it.
  void setGoal(int goal_node);

 private:
  TopomapOptions options_;
  int num_nodes_ = 0;
  int goal_ = 0;
  int closest_ = 0;
  int localized_ = -1;       ///< -1: none yet
  bool have_state_ = false;  ///< a step has localised since construction / reset()
  int pending_ = -1;         ///< hysteresis: candidate waiting for confirmation
  int pending_count_ = 0;
};

}  // namespace policy
}  // namespace uni_nav
