// Summary of the command stream a chair receives: one row per interval and totals. ROS-free; used by
// chair_monitor_node (the main job's report) and by tests.
#pragma once

#include <map>
#include <optional>
#include <string>

#include "uni_nav/velocity.h"

namespace uni_nav {

struct CommandSample {
  double t = 0.0;          ///< receive time (s)
  Twist2D cmd;             ///< what the chair received
  std::string source;      ///< mux source at that time ("none", "policy", "teleop")
  std::string reason;      ///< mux reason at that time
};

struct IntervalRow {
  double start = 0.0;  ///< interval start (s)
  int cycles = 0;
  int zero_cycles = 0;
  double mean_linear = 0.0;
  double max_linear = 0.0;
  double max_abs_angular = 0.0;
  std::string source;  ///< source of the last sample in the interval
  std::string reason;  ///< reason of the last sample in the interval
};

struct CommandTotals {
  int cycles = 0;
  int zero_cycles = 0;
  int policy_cycles = 0;  ///< cycles that forwarded a policy command (zero or not)
  int teleop_cycles = 0;
  int moving_cycles = 0;         ///< cycles with a non-zero command: they moved the chair (cycles - zero_cycles)
  int policy_moving_cycles = 0;  ///< of those, forwarded from the policy
  int teleop_moving_cycles = 0;  ///< of those, from teleop
  int policy_zero_cycles = 0;    ///< forwarded policy commands that were zero (the controller stopping, a stand-still)
  double max_linear = 0.0;
  double max_abs_angular = 0.0;
  double max_gap = 0.0;  ///< longest time between two consecutive commands (s)
  /// Cycles with a zero command, by reason (the reason up to its first '(' so that varying numbers group together).
  std::map<std::string, int> zero_reasons;
};

/// "disarmed: joystick timeout (no Joy for 0.30 s)" -> "disarmed: joystick timeout".
std::string reasonKey(const std::string& reason);

class CommandSummary {
 public:
  explicit CommandSummary(double interval = 1.0) : interval_(interval) {}

  /// Adds a sample; returns the row of the interval it closed, if any. Samples must come in time order.
  std::optional<IntervalRow> add(const CommandSample& sample);
  /// Closes the current interval.
  std::optional<IntervalRow> flush();
  const CommandTotals& totals() const { return totals_; }

 private:
  double interval_;
  bool open_ = false;
  IntervalRow row_;
  double linear_sum_ = 0.0;
  bool have_last_ = false;
  double last_t_ = 0.0;
  CommandTotals totals_;
};

}  // namespace uni_nav
