// The project's one percentile definition, used by every figure it prints (node diagnostics, the demo summary of
// chair_monitor_node, the benchmarks; scripts/uni_nav_stats.py is the same function for the Python tools).
//
// Linear interpolation between the closest ranks, numpy.percentile's default ("linear", Hyndman & Fan type 7):
// with the n values sorted, v[0] .. v[n-1], the q-quantile is at position h = q * (n - 1) and
//   percentile = v[floor(h)] + (h - floor(h)) * (v[floor(h) + 1] - v[floor(h)]).
// So p50 is the median (statistics.median agrees), p0 the minimum and p100 the maximum. ROS-free.
#pragma once

#include <vector>

namespace uni_nav {

/// The q-quantile, q in [0, 1] (clamped), of unsorted values; NaN when there are none.
double percentile(std::vector<double> values, double q);

}  // namespace uni_nav
