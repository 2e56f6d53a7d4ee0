#include "uni_nav/eval/policy_runner.h"

#include <algorithm>
#include <map>

#include "uni_nav/policy/topomap_io.h"

namespace uni_nav {
namespace eval {

policy::PolicyOptions runnerPolicyOptions(policy::PolicyOptions base, const RunnerOptions& o) {
  base.context.mode = policy::ContextMode::kTimestamp;
  base.context.spacing = o.frame_dt * std::max(1, o.waypoint_spacing);
  base.context.tolerance = -1.0;
  base.scaling = policy::WaypointScaling::kSpacing;
  base.waypoint_spacing = 1.0;
  base.stale_timeout = std::max(base.stale_timeout, o.frame_dt);
  return base;
}

Status predictWindows(policy::Policy& pol, const DatasetSplit& split, const std::vector<Window>& windows,
                      const RunnerOptions& o, std::vector<Path>* predictions, const ProgressFn& progress) {
  predictions->assign(windows.size(), Path());
  const int s = std::max(1, o.waypoint_spacing);
  const int c = pol.info().context_size;
  if (pol.info().len_traj_pred < o.horizon)
    return Status::error("the model predicts " + std::to_string(pol.info().len_traj_pred) +
                         " waypoints, fewer than the horizon " + std::to_string(o.horizon));
  // Windows by trajectory (selectWindows emits them in trajectory order, then time; do not rely on it).
  std::map<int, std::vector<size_t>> by_traj;
  for (size_t i = 0; i < windows.size(); ++i) by_traj[windows[i].traj].push_back(i);
  size_t done = 0;
  for (auto& kv : by_traj) {
    const Trajectory& tr = split.trajectories.at(static_cast<size_t>(kv.first));
    std::vector<size_t>& idx = kv.second;
    std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return windows[a].t < windows[b].t; });
    std::map<int, size_t> at;  // frame -> window
    for (size_t i : idx) at[windows[i].t] = i;
    pol.reset();
    const int first = std::max(0, windows[idx.front()].t - c * s);
    const int last = windows[idx.back()].t;
    for (int j = first; j <= last; ++j) {
      const double stamp = j * o.frame_dt;
      cv::Mat rgb;
      try {
        rgb = policy::readRgb(tr.imagePath(j));
      } catch (const std::exception& e) {
        return Status::error(e.what());
      }
      pol.addFrame(stamp, rgb);
      const auto w = at.find(j);
      if (w == at.end()) {
        pol.clearGoal();
        pol.step(stamp);  // joins the context; "no goal": nothing encoded
        continue;
      }
      const Window& win = windows[w->second];
      try {
        pol.setGoal(win.goal_t == j ? rgb : policy::readRgb(tr.imagePath(win.goal_t)));
      } catch (const std::exception& e) {
        return Status::error(e.what());
      }
      const policy::PolicyStep step = pol.step(stamp);
      if (!step.produced)
        return Status::error(split.name + "/" + tr.name + " frame " + std::to_string(j) +
                             ": the policy produced no prediction: " + step.reason);
      Path p;
      for (int k = 0; k < o.horizon; ++k) p.push_back({step.waypoints[k].x, step.waypoints[k].y});
      (*predictions)[w->second] = std::move(p);
      ++done;
      if (progress) progress(done, windows.size());
    }
  }
  return Status::success();
}

void scalePaths(std::vector<Path>* paths, double factor) {
  for (Path& p : *paths)
    for (Point2& q : p) {
      q.x *= factor;
      q.y *= factor;
    }
}

}  // namespace eval
}  // namespace uni_nav
