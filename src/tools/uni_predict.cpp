// uni_predict: runs a navigation policy offline over a ROS bag or an MCAP phone recording, stepping on the
// recording's clock with policy_node's step path, and writes every prediction with its timestamps as CSV and as a
// bag of uni_nav/Waypoints, for evaluation. The work is in uni_nav_predict (uni_nav/ros/predict.h).
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

#include <cmath>
#include <limits>

#include "uni_nav/cli.h"
#include "uni_nav/ros/predict.h"

namespace {

const char* kUsage =
    R"(usage: uni_predict INPUT --model FILE.pt (--goal-image FILE | --topomap DIR | --explore) --out PREFIX
                   [--image-topic T] [--rate HZ] [--start S] [--end S] [--goal-node N] [--start-node N]
                   [--context-mode timestamp|camera_rate] [--waypoint-index K] [--waypoint-spacing M]
                   [--num-samples N] [--seed S] [--threads T] [--frame-id F] [--camera-x M] [--camera-y M]
                   [--camera-yaw RAD] [--center-crop] [--reference-topomap] [--quiet]

Runs a GNM / ViNT / NoMaD policy (scripts/export_policy.py) over INPUT (a .bag with sensor_msgs/CompressedImage or
sensor_msgs/Image, or a .mcap phone recording read through config/recording_profile.yaml) and writes
  PREFIX.csv   one row per policy step: capture stamp, step time, whether a prediction was made and why not,
               distance, reached_goal, topological-map node, the waypoints x_k y_k yaw_k (metres)
  PREFIX.bag   /waypoints (uni_nav/Waypoints stamped with the capture time, in --frame-id)
Steps run at the times k / --rate (default 4 Hz) of the recording's clock on the newest frame that arrived (bag time
/ MCAP log time), with policy_node's step path (uni_nav/policy/runner.h): the same bag through both gives the same
waypoints.

  --image-topic T       bag image topic (default: the first CompressedImage or Image topic)
  --start/--end S       seconds from the start of the input
  --frame-id F          frame of the waypoints (default base_link)
  --camera-x/-y M, --camera-yaw RAD
                        the camera mount in --frame-id: its ground point and optical-axis heading. Default: from
                        the bag's /tf_static and /tf (--frame-id <- the images' frame, as policy_node looks it
                        up), else 0 (what is not given is 0 when any is given)
  --reference-topomap   the reference's localisation rule without hysteresis
  --threads T           threads (default 2): T batch workers with one torch intra-op thread each
Exit status: 0 done, 1 no prediction at all or an output not written, 2 input error, 64 usage.
)";

  std::cerr << "uni_predict: " << what << "\n";
  std::exit(status);
}

/// The command line (cli::Args: exit 0 after --help, 64 on a usage error) -> PredictOptions, validated.
uni_nav::PredictOptions parse(int argc, char** argv, bool* quiet) {
  uni_nav::PredictOptions a;
  const double unset = std::numeric_limits<double>::quiet_NaN();  // cli::Args accepts finite numbers only
  double start = unset, end = unset, camera_x = unset, camera_y = unset, camera_yaw = unset;
  int64_t seed = a.seed;
  uni_nav::cli::Args args("uni_predict", kUsage);
  args.positional("INPUT", &a.input).option("--model", &a.model).option("--goal-image", &a.goal_image);
  args.option("--topomap", &a.topomap).flag("--explore", &a.explore).option("--out", &a.out);
  args.option("--image-topic", &a.image_topic).option("--rate", &a.rate).option("--start", &start);
  args.option("--end", &end).option("--goal-node", &a.goal_node).option("--start-node", &a.start_node);
  args.option("--context-mode", &a.context_mode).option("--waypoint-index", &a.waypoint_index);
  args.option("--waypoint-spacing", &a.waypoint_spacing).option("--num-samples", &a.num_samples);
  args.option("--seed", &seed).option("--threads", &a.threads).option("--frame-id", &a.frame_id);
  args.option("--camera-x", &camera_x).option("--camera-y", &camera_y).option("--camera-yaw", &camera_yaw);
  args.flag("--center-crop", &a.center_crop).flag("--reference-topomap", &a.reference_topomap);
  args.flag("--quiet", quiet);
  if (auto rc = args.parse(argc, argv)) std::exit(*rc);
  auto set = [](double v, std::optional<double>* out) {
    if (!std::isnan(v)) *out = v;
  };
  set(start, &a.start);
  set(end, &a.end);
  set(camera_x, &a.camera_x);
  set(camera_y, &a.camera_y);
  set(camera_yaw, &a.camera_yaw);
  a.seed = static_cast<long>(seed);
  const auto problems = a.validate();
  if (!problems.empty()) std::exit(args.usage(problems.front()));
  return a;
}
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  bool quiet = false;
  const uni_nav::PredictOptions options = parse(argc, argv, &quiet);
  uni_nav::PredictResult result;
  const uni_nav::JobStatus s = uni_nav::runPrediction(options, &result, [quiet](const std::string& line) {
    if (!quiet) std::fprintf(stderr, "%s\n", line.c_str());
  });
  if (!s) {
    std::fprintf(stderr, "uni_predict: %s\n", s.message.c_str());
    return s.exitCode();
  }
  std::fputs(result.summary(options.input).c_str(), stderr);
  return result.produced > 0 ? 0 : 1;
}
