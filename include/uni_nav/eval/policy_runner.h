// Predictions of a navigation policy on evaluation windows, through the policy library exactly as the robot runs it
// (uni_nav::policy::Policy: preprocessing, context by capture time, encoders, decoder or NoMaD's DDPM sampling).
// ROS-free; LibTorch stays inside the policy library.
//
// Each trajectory's frames are fed in order with capture stamps i * frame_dt (the folder's frames are 4 Hz samples;
// the context slots are waypoint_spacing * frame_dt apart, so the context of the window at frame t is exactly the
// frames t - k s). At a window frame the goal image is set and the step's first `horizon` waypoints are kept; at
// the other frames the goal is cleared, so the step only adds the frame to the context (nothing is encoded).
#pragma once

#include <functional>
#include <vector>

#include "uni_nav/eval/dataset.h"
#include "uni_nav/eval/metrics.h"
#include "uni_nav/policy/policy.h"

namespace uni_nav {
namespace eval {

struct RunnerOptions {
  int horizon = 5;
  int waypoint_spacing = 1;  ///< frames between context slots
  double frame_dt = 0.25;    ///< s between the folder's frames
};

/// The PolicyOptions the runner needs on top of the user's (context spacing; metres per normalised unit = 1, so
/// that predictions come out in normalised units).
policy::PolicyOptions runnerPolicyOptions(policy::PolicyOptions base, const RunnerOptions& options);

using ProgressFn = std::function<void(size_t done, size_t total)>;

/// One prediction per window (the first `horizon` waypoints, normalised units: multiply by the metric spacing).
/// `policy` must have been built with runnerPolicyOptions(). Returns an error naming the window when a step
/// produced nothing or an image cannot be read.
Status predictWindows(policy::Policy& policy, const DatasetSplit& split, const std::vector<Window>& windows,
                      const RunnerOptions& options, std::vector<Path>* predictions, const ProgressFn& progress = {});

/// Multiplies every point by `factor` (normalised units -> metres).
void scalePaths(std::vector<Path>* paths, double factor);

}  // namespace eval
}  // namespace uni_nav
