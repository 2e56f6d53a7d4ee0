// uni_topomap: a topological map (goal images at a spacing in metres of travelled path or in seconds) from a ROS bag
// or a phone recording (MCAP), in the layout the policy node reads (0.png, 1.png, ... + topomap.yaml).
// `uni_topomap --help`. The work is in uni_nav_topomap_maker (uni_nav/ros/topomap_maker.h).
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "uni_nav/cli.h"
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

/// The command line (uni_nav::cli: 0 after --help, 64 after a usage error, already reported). std::nullopt: main
/// returns *status.
std::optional<TopomapJobOptions> parseArgs(int argc, char** argv, bool* quiet, int* status) {
  TopomapJobOptions a;
  const double unset = std::numeric_limits<double>::quiet_NaN();  // the parser refuses NaN input
  double spacing_m = unset, spacing_s = unset, start = unset, end = unset, smooth = unset, max_speed = unset;
  uni_nav::cli::Args args("uni_topomap", kUsage);
  args.positional("INPUT", &a.input).option("--spacing-m", &spacing_m).option("--spacing-s", &spacing_s);
  args.option("--out", &a.out).option("--image-topic", &a.image_topic).option("--odom-topic", &a.odom_topic);
  args.option("--tf-frames", &a.tf_frames).option("--start", &start).option("--end", &end);
  args.option("--max-width", &a.max_width).option("--profile", &a.profile).option("--smooth", &smooth);
  args.option("--max-speed", &max_speed).flag("--include-last", &a.include_last).flag("--force", &a.force);
  args.flag("--quiet", quiet);
  if (auto rc = args.parse(argc, argv)) {
    *status = *rc;
    return std::nullopt;
  }
  auto given = [](double v) { return std::isnan(v) ? std::optional<double>() : std::optional<double>(v); };
  a.spacing_m = given(spacing_m);
  a.spacing_s = given(spacing_s);
  a.start = given(start);
  a.end = given(end);
  a.smooth = given(smooth);
  a.max_speed = given(max_speed);
  const std::vector<std::string> problems = a.validate();
  if (!problems.empty()) {
    *status = args.usage(problems.front());
    return std::nullopt;
  }
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  bool quiet = false;
  int status = 0;
  const std::optional<TopomapJobOptions> parsed = parseArgs(argc, argv, &quiet, &status);
  if (!parsed) return status;
  const TopomapJobOptions& options = *parsed;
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
