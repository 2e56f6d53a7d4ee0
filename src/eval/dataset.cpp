#include "uni_nav/eval/dataset.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>

#include "uni_nav/eval/pickle_reader.h"

namespace fs = std::filesystem;

namespace uni_nav {
namespace eval {

std::string Trajectory::imagePath(int i) const { return (fs::path(folder) / (std::to_string(i) + ".jpg")).string(); }

int DatasetSplit::frames() const {
  int n = 0;
  for (const auto& t : trajectories) n += t.frames();
  return n;
}

std::vector<std::string> DatasetOptions::validate() const {
  std::vector<std::string> p;
  if (data_folder.empty()) p.push_back("a dataset folder is required");
  if (split.empty()) p.push_back("a split name is required");
  if (!(metric_waypoint_spacing >= 0.0) || !std::isfinite(metric_waypoint_spacing))
    p.push_back("metric_waypoint_spacing must be >= 0 (0: from data_config.yaml)");
  return p;
}

std::string outingFromName(const std::string& name) {
  static const std::regex seg("^(.+?)_seg[0-9]+(_part[0-9]+)?$");
  std::smatch m;
  if (std::regex_match(name, m, seg)) return m[1].str();
  return name;
}

Status readTrajData(const std::string& path, Trajectory* traj) {
  PyValuePtr root;
  std::string err;
  if (!readPickleFile(path, &root, &err)) return Status::error(err);
  if (root->kind != PyValue::Kind::kDict) return Status::error(path + ": expected a dict, found a " + root->describe());
  const PyValue* pos = root->find("position");
  const PyValue* yaw = root->find("yaw");
  if (!pos || !yaw) return Status::error(path + ": the dict has no 'position' and 'yaw'");
  std::vector<double> p, y;
  std::vector<int64_t> ps, ys;
  if (!numericArray(*pos, &p, &ps, &err)) return Status::error(path + ": 'position': " + err);
  if (!numericArray(*yaw, &y, &ys, &err)) return Status::error(path + ": 'yaw': " + err);
  if (ps.size() != 2 || ps[1] != 2)
    return Status::error(path + ": 'position' has shape " + pos->describe() + ", expected (N, 2)");
  if (ys.size() == 2 && ys[1] == 1) ys.pop_back();
  if (ys.size() != 1 || ys[0] != ps[0])
    return Status::error(path + ": 'yaw' has " + std::to_string(y.size()) + " values for " + std::to_string(ps[0]) +
                         " positions");
  for (double v : p)
    if (!std::isfinite(v)) return Status::error(path + ": non-finite position");
  for (double v : y)
    if (!std::isfinite(v)) return Status::error(path + ": non-finite yaw");
  traj->position.resize(static_cast<size_t>(ps[0]));
  for (size_t i = 0; i < traj->position.size(); ++i) traj->position[i] = {p[2 * i], p[2 * i + 1]};
  traj->yaw = y;
  return Status::success();
}

namespace {

Status readSpacing(const std::string& config, const std::string& name, double* spacing) {
  try {
    const YAML::Node root = YAML::LoadFile(config);
    const YAML::Node entry = root[name];
    if (!entry || !entry.IsMap() || !entry["metric_waypoint_spacing"])
      return Status::error(config + ": no '" + name + ": {metric_waypoint_spacing: ...}' entry");
    *spacing = entry["metric_waypoint_spacing"].as<double>();
  } catch (const YAML::Exception& e) {
    return Status::error(config + ": " + e.what());
  }
  if (!(*spacing > 0.0) || !std::isfinite(*spacing))
    return Status::error(config + ": metric_waypoint_spacing of " + name + " must be > 0");
  return Status::success();
}

std::map<std::string, std::string> readOutings(const fs::path& export_json) {
  std::map<std::string, std::string> out;
  std::ifstream f(export_json);
  if (!f) return out;
  try {
    const nlohmann::json j = nlohmann::json::parse(f);
    if (j.contains("trajectories") && j["trajectories"].is_array())
      for (const auto& t : j["trajectories"])
        if (t.contains("name") && t.contains("outing") && t["name"].is_string() && t["outing"].is_string())
          out[t["name"].get<std::string>()] = t["outing"].get<std::string>();
  } catch (const std::exception&) {
    // uni_export.json is optional metadata: a broken one only loses the outing names
  }
  return out;
}

}  // namespace

Status loadDatasetSplit(const DatasetOptions& o, DatasetSplit* out) {
  const std::vector<std::string> problems = o.validate();
  if (!problems.empty()) {
    std::string all = "invalid dataset options:";
    for (const auto& p : problems) all += " " + p + ";";
    return Status::error(all);
  }
  std::error_code ec;
  fs::path folder = fs::absolute(fs::path(o.data_folder), ec);
  if (folder.has_filename() == false) folder = folder.parent_path();
  if (!fs::is_directory(folder)) return Status::error("dataset folder " + folder.string() + ": not a directory");
  const std::string name = folder.filename().string();
  const fs::path root = folder.parent_path();
  DatasetSplit d;
  d.name = name;
  d.folder = folder.string();
  d.split = o.split;
  const fs::path splits = o.splits_root.empty() ? root / "data_splits" / name : fs::path(o.splits_root) / name;
  d.split_file = (splits / o.split / "traj_names.txt").string();
  std::ifstream sf(d.split_file);
  if (!sf) return Status::error("split '" + o.split + "' of " + name + ": " + d.split_file + " cannot be read");
  std::vector<std::string> names;
  std::set<std::string> seen;
  for (std::string line; std::getline(sf, line);) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) line.pop_back();
    size_t b = line.find_first_not_of(" \t");
    if (b == std::string::npos) continue;
    line = line.substr(b);
    if (!seen.insert(line).second) return Status::error(d.split_file + ": trajectory '" + line + "' listed twice");
    names.push_back(line);
  }
  if (names.empty()) return Status::error(d.split_file + ": no trajectory names");
  if (o.metric_waypoint_spacing > 0.0) {
    d.metric_waypoint_spacing = o.metric_waypoint_spacing;
  } else {
    std::string config = o.data_config;
    if (config.empty())
      for (const fs::path& c : {root / "data_config.yaml", folder / "data_config.yaml"})
        if (fs::is_regular_file(c)) {
          config = c.string();
          break;
        }
    if (config.empty())
      return Status::error(name + ": no data_config.yaml beside " + folder.string() +
                           " (give the metric waypoint spacing)");
    d.config_file = config;
    const Status s = readSpacing(config, name, &d.metric_waypoint_spacing);
    if (!s.ok()) return s;
  }
  const std::map<std::string, std::string> outings = readOutings(folder / "uni_export.json");
  for (const std::string& tn : names) {
    Trajectory t;
    t.dataset = name;
    t.name = tn;
    t.folder = (folder / tn).string();
    const auto it = outings.find(tn);
    t.outing = it != outings.end() ? it->second : outingFromName(tn);
    const Status s = readTrajData((folder / tn / "traj_data.pkl").string(), &t);
    if (!s.ok()) return s;
    const int n = t.frames();
    if (n < 1) return Status::error(t.folder + ": traj_data.pkl has no poses");
    for (int i : {0, n - 1})
      if (!fs::is_regular_file(t.imagePath(i)))
        return Status::error(t.folder + ": traj_data.pkl has " + std::to_string(n) + " poses but " +
                             std::to_string(i) + ".jpg is missing");
    if (fs::exists(t.imagePath(n)))
      return Status::error(t.folder + ": traj_data.pkl has " + std::to_string(n) + " poses but " + std::to_string(n) +
                           ".jpg exists");
    d.trajectories.push_back(std::move(t));
  }
  *out = std::move(d);
  return Status::success();
}

}  // namespace eval
}  // namespace uni_nav
