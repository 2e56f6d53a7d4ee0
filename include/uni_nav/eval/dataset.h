// Reading a model-ready folder (visualnav-transformer's layout, CONTRACTS.md section 4) for evaluation. ROS-free,
// torch-free.
//
//   ROOT/<dataset>/<traj>/0.jpg .. (N-1).jpg + traj_data.pkl {"position": (N, 2), "yaw": (N,)}
//   ROOT/data_splits/<dataset>/<split>/traj_names.txt
//   ROOT/data_config.yaml (or ROOT/<dataset>/data_config.yaml): <dataset>: {metric_waypoint_spacing: m}
//   ROOT/<dataset>/uni_export.json (optional): {"trajectories": [{"name", "outing", ...}]}
//
// The outing of a trajectory is the uni_export.json entry's "outing"; without one, the name's part before
// "_seg<N>" (the trajectory names of uni_export: <outing>_seg<N>[_part<k>]); else the name itself.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace uni_nav {
namespace eval {

/// A problem with a file or an option, as a value: ok() or a message naming the file and the reason.
struct Status {
  std::string message;  ///< empty when ok
  bool ok() const { return message.empty(); }
  static Status success() { return Status(); }
  static Status error(std::string m) {
    Status s;
    s.message = std::move(m);
    return s;
  }
};

struct Trajectory {
  std::string dataset;
  std::string name;
  std::string folder;
  std::string outing;
  std::vector<std::array<double, 2>> position;  ///< metres
  std::vector<double> yaw;                      ///< radians
  int frames() const { return static_cast<int>(position.size()); }
  std::string imagePath(int i) const;
};

struct DatasetOptions {
  std::string data_folder;     ///< ROOT/<dataset>
  std::string splits_root;     ///< default ROOT/data_splits
  std::string data_config;     ///< default ROOT/data_config.yaml, else ROOT/<dataset>/data_config.yaml
  std::string split = "test";
  double metric_waypoint_spacing = 0.0;  ///< > 0 overrides data_config.yaml
  std::vector<std::string> validate() const;
};

struct DatasetSplit {
  std::string name;    ///< the dataset (folder) name
  std::string folder;
  std::string split;
  std::string split_file;
  std::string config_file;  ///< empty when the spacing was given
  double metric_waypoint_spacing = 0.0;
  std::vector<Trajectory> trajectories;
  int frames() const;
};

/// traj_data.pkl -> positions and yaws (checked: shapes (N, 2) and (N,), finite values).
Status readTrajData(const std::string& path, Trajectory* traj);
/// The split's trajectories, their poses and outings, the spacing; checks 0.jpg and (N-1).jpg exist and N.jpg does not.
Status loadDatasetSplit(const DatasetOptions& options, DatasetSplit* out);
/// The outing of a trajectory name without metadata: the part before "_seg<digits>", else the name.
std::string outingFromName(const std::string& name);

}  // namespace eval
}  // namespace uni_nav
