// Several stop inputs of the deadman mux combined into one (e.g. camera/stale from the receiver and
// waypoint_controller/stale, true while the policy delivers no valid waypoints). Each input is a boolean stream: the
// combination blocks the policy while any input is true, has been silent for longer than the timeout, or was never
// heard. ROS-free; the mux node feeds the result into DeadmanMux::onInhibit every cycle.
#pragma once

#include <string>
#include <vector>

namespace uni_nav {

class StopInputs {
 public:
  /// names: one per input (topic names, used in the reasons); timeout: s of silence that blocks, > 0.
  StopInputs(std::vector<std::string> names, double timeout);

  /// Input i reported `active` at time t (s, arrival time).
  void on(std::size_t i, double t, bool active);
  /// Why the inputs block the policy at time t, every blocking input named ("; "-joined); empty when none blocks.
  std::string problem(double t) const;
  bool active(std::size_t i) const { return inputs_.at(i).active; }
  std::size_t size() const { return inputs_.size(); }
  const std::string& name(std::size_t i) const { return inputs_.at(i).name; }

 private:
  struct Input {
    std::string name;
    bool heard = false, active = false;
    double t = 0.0;
  };
  std::vector<Input> inputs_;
  double timeout_;
};

}  // namespace uni_nav
