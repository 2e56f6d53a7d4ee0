// uni_predict: runs a navigation policy offline over a ROS bag or an MCAP phone recording, stepping on the
// recording's clock with policy_node's step path, and writes every prediction with its timestamps as CSV and as a
// bag of uni_nav/Waypoints, for evaluation. The work is in uni_nav_predict (uni_nav/ros/predict.h).
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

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
Exit status: 0 done, 1 no prediction at all, 2 usage or input error.
)";

[[noreturn]] void fail(const std::string& what) {
  std::cerr << "uni_predict: " << what << "\n";
  std::exit(2);
}

uni_nav::PredictOptions parse(int argc, char** argv, bool* quiet) {
  uni_nav::PredictOptions a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto v = [&]() -> std::string {
      if (i + 1 >= argc) fail(k + " needs a value");
      return argv[++i];
    };
    auto num = [&]() {
      const std::string s = v();
      char* end = nullptr;
      const double d = std::strtod(s.c_str(), &end);
      if (end == s.c_str() || *end) fail(k + ": '" + s + "' is not a number");
      return d;
    };
    if (k == "-h" || k == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else if (k == "--model") a.model = v();
    else if (k == "--goal-image") a.goal_image = v();
    else if (k == "--topomap") a.topomap = v();
    else if (k == "--explore") a.explore = true;
    else if (k == "--out") a.out = v();
    else if (k == "--image-topic") a.image_topic = v();
    else if (k == "--rate") a.rate = num();
    else if (k == "--start") a.start = num();
    else if (k == "--end") a.end = num();
    else if (k == "--goal-node") a.goal_node = static_cast<int>(num());
    else if (k == "--start-node") a.start_node = static_cast<int>(num());
    else if (k == "--context-mode") a.context_mode = v();
    else if (k == "--waypoint-index") a.waypoint_index = static_cast<int>(num());
    else if (k == "--waypoint-spacing") a.waypoint_spacing = num();
    else if (k == "--num-samples") a.num_samples = static_cast<int>(num());
    else if (k == "--seed") a.seed = static_cast<long>(num());
    else if (k == "--threads") a.threads = static_cast<int>(num());
    else if (k == "--frame-id") a.frame_id = v();
    else if (k == "--camera-x") a.camera_x = num();
    else if (k == "--camera-y") a.camera_y = num();
    else if (k == "--camera-yaw") a.camera_yaw = num();
    else if (k == "--center-crop") a.center_crop = true;
    else if (k == "--reference-topomap") a.reference_topomap = true;
    else if (k == "--quiet") *quiet = true;
    else if (!k.empty() && k[0] == '-') fail("unknown option '" + k + "' (--help)");
    else if (a.input.empty()) a.input = k;
    else fail("more than one INPUT ('" + a.input + "', '" + k + "')");
  }
  const auto problems = a.validate();
  if (!problems.empty()) fail(problems.front());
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
