#include "uni_nav/command_summary.h"

#include <algorithm>
#include <cmath>

namespace uni_nav {

std::string reasonKey(const std::string& reason) {
  std::string key = reason.substr(0, reason.find('('));
  while (!key.empty() && (key.back() == ' ' || key.back() == ':')) key.pop_back();
  return key.empty() ? reason : key;
}

std::optional<IntervalRow> CommandSummary::add(const CommandSample& s) {
  std::optional<IntervalRow> closed;
  if (open_ && s.t >= row_.start + interval_) closed = flush();
  if (!open_) {
    row_ = IntervalRow{};
    row_.start = std::floor(s.t / interval_) * interval_;
    linear_sum_ = 0.0;
    open_ = true;
  }
  const bool zero = s.cmd.isZero();
  row_.cycles++;
  row_.zero_cycles += zero ? 1 : 0;
  linear_sum_ += s.cmd.linear;
  row_.max_linear = std::max(row_.max_linear, s.cmd.linear);
  row_.max_abs_angular = std::max(row_.max_abs_angular, std::abs(s.cmd.angular));
  row_.source = s.source;
  row_.reason = s.reason;

  totals_.cycles++;
  if (zero) {
    totals_.zero_cycles++;
    totals_.zero_reasons[reasonKey(s.reason)]++;
  }
  if (s.source == "policy") totals_.policy_cycles++;
  if (s.source == "teleop") totals_.teleop_cycles++;
  if (!zero) {
    totals_.moving_cycles++;
    if (s.source == "policy") totals_.policy_moving_cycles++;
    if (s.source == "teleop") totals_.teleop_moving_cycles++;
  } else if (s.source == "policy") {
    totals_.policy_zero_cycles++;
  }
  totals_.max_linear = std::max(totals_.max_linear, s.cmd.linear);
  totals_.max_abs_angular = std::max(totals_.max_abs_angular, std::abs(s.cmd.angular));
  if (have_last_) totals_.max_gap = std::max(totals_.max_gap, s.t - last_t_);
  have_last_ = true;
  last_t_ = s.t;
  return closed;
}

std::optional<IntervalRow> CommandSummary::flush() {
  if (!open_) return std::nullopt;
  open_ = false;
  row_.mean_linear = row_.cycles > 0 ? linear_sum_ / row_.cycles : 0.0;
  return row_;
}

}  // namespace uni_nav
