// uni_topomap: a topological map (goal images at a spacing in metres of travelled path or in seconds) from a ROS bag
// or a phone recording (MCAP), in the layout the policy node reads (0.png, 1.png, ... + topomap.yaml).
// `uni_topomap --help`. The work is in uni_nav_topomap_maker (uni_nav/ros/topomap_maker.h).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "uni_nav/ros/topomap_maker.h"

using uni_nav::TopomapJobOptions;

namespace {

const char* kUsage =
    R"(uni_topomap: build a topological map (goal images along a route) from a ROS bag or a phone recording

usage: uni_topomap INPUT (--spacing-m D | --spacing-s T) --out DIR [options]

INPUT                 a ROS bag (.bag) or a phone recording (.mcap; recognised by content)
--spacing-m D         a node every D metres of travelled path (needs poses; standing still adds no node)
--spacing-s T         a node every T seconds of capture time
--out DIR             the map directory: 0.png, 1.png, ... along the route + topomap.yaml; built as DIR.partial
                      and renamed when complete
options:
  --image-topic T     bag: sensor_msgs/CompressedImage or sensor_msgs/Image (rgb8, bgr8, mono8) topic (default:
                      the first CompressedImage topic, else the first Image topic not named depth/confidence);
                      MCAP: the RGB stream's topic (default: the recording profile's)
  --odom-topic T      bag: nav_msgs/Odometry topic (default: the first one; without one, /tf is used if present);
                      MCAP: the pose stream's topic (default: the profile's, the VIO camera pose)
  --tf-frames W:B     bag without odometry: the pose of frame B in frame W from /tf + /tf_static (default: W the
                      root of the tree, preferring odom, map, world; B base_link, base_footprint or the images'
                      frame)
  --start S --end S   only frames from S to E seconds after the start of the input (E exclusive)
  --max-width W       downscale wider images to W pixels wide, keeping the aspect ratio (default: keep the size)
  --include-last      the final frame is a node too
  --force             replace an existing, non-empty DIR
  --profile YAML      MCAP: recording profile (config/recording_profile.yaml format; default: the built-in one)
  --smooth S          metres: positions averaged over S seconds before the path length integrates them
                      (default 0.25; 0 = raw)
  --max-speed V       metres: a pose step faster than V m/s (and longer than 0.3 m) is a jump (relocalisation):
                      reported, not counted as travel (default 3.0)
  --quiet             no progress on stderr
  --help              this text

Poses: bag Odometry (pose.pose) or /tf, interpolated at each image's header stamp; MCAP: the pose stream's camera
body pose (REP-103 world), interpolated at each image's stamp. The first frame (with a pose, in metres mode) is
node 0; images are decoded only for nodes, written as PNG. An image that does not decode is skipped and counted,
and the next frame takes its place. topomap.yaml: source, topics, pose source, spacing, per node its index,
capture stamp, message time, x, y, yaw and path length (with poses).
Exit status: 0 ok, 1 failure (writing the map), 2 usage or input error (missing or unreadable input, no image
topic, metres without poses, time going backwards, no node); the output is never left half written under DIR.
)";

/// Usage errors (exit 2).
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

double parseNumber(const std::string& name, const std::string& v) {
  char* e = nullptr;
  const double d = std::strtod(v.c_str(), &e);
  if (v.empty() || *e != '\0' || !std::isfinite(d)) throw UsageError("--" + name + ": not a number: '" + v + "'");
  return d;
}

TopomapJobOptions parseArgs(int argc, char** argv, bool* quiet) {
  TopomapJobOptions a;
  std::vector<std::string> positional;
  static const std::set<std::string> with_value = {"spacing-m",  "spacing-s", "out",    "image-topic",
                                                   "odom-topic", "tf-frames", "start",  "end",
                                                   "max-width",  "profile",   "smooth", "max-speed"};
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg.rfind("--", 0) != 0 || arg == "--") {
      positional.push_back(arg);
      continue;
    }
    std::string name = arg.substr(2), value;
    bool has_value = false;
    const size_t eq = name.find('=');
    if (eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      has_value = true;
    }
    if (name == "include-last" || name == "force" || name == "quiet") {
      if (has_value) throw UsageError("--" + name + " takes no value");
      (name == "force" ? a.force : name == "quiet" ? *quiet : a.include_last) = true;
      continue;
    }
    if (!with_value.count(name)) throw UsageError("unknown option " + arg);
    if (!has_value) {
      if (i + 1 >= argc) throw UsageError("--" + name + " needs a value");
      value = argv[++i];
    }
    if (name == "spacing-m")
      a.spacing_m = parseNumber(name, value);
    else if (name == "spacing-s")
      a.spacing_s = parseNumber(name, value);
    else if (name == "out")
      a.out = value;
    else if (name == "image-topic")
      a.image_topic = value;
    else if (name == "odom-topic")
      a.odom_topic = value;
    else if (name == "tf-frames")
      a.tf_frames = value;
    else if (name == "start")
      a.start = parseNumber(name, value);
    else if (name == "end")
      a.end = parseNumber(name, value);
    else if (name == "profile")
      a.profile = value;
    else if (name == "smooth")
      a.smooth = parseNumber(name, value);
    else if (name == "max-speed")
      a.max_speed = parseNumber(name, value);
    else if (name == "max-width") {
      const double w = parseNumber(name, value);
      if (w < 1 || w > 1e5 || w != std::floor(w)) throw UsageError("--max-width must be a positive integer");
      a.max_width = static_cast<int>(w);
    }
  }
  if (positional.size() > 1) throw UsageError("one INPUT expected, got " + std::to_string(positional.size()));
  if (!positional.empty()) a.input = positional[0];
  const std::vector<std::string> problems = a.validate();
  if (!problems.empty()) throw UsageError(problems.front());
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::strcmp(argv[i], "--help") == 0 || std::strcmp(argv[i], "-h") == 0) {
      std::fputs(kUsage, stdout);
      return 0;
    }
  TopomapJobOptions options;
  bool quiet = false;
  try {
    options = parseArgs(argc, argv, &quiet);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "uni_topomap: %s\n(uni_topomap --help)\n", e.what());
    return 2;
  }
  uni_nav::TopomapJobResult result;
  const uni_nav::JobStatus s = uni_nav::makeTopomap(
      options, &result, [quiet](const std::string& line) {
        if (!quiet) std::fprintf(stderr, "%s\n", line.c_str());
      });
  if (!s) {
    std::fprintf(stderr, "uni_topomap: %s\n", s.message.c_str());
    return s.exitCode();
  }
  std::fputs(result.summary(options.input).c_str(), stdout);
  return 0;
}
