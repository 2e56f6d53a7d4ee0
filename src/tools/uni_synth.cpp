// uni_synth: writes a synthetic phone recording (MCAP, default recording profile) with exact ground truth.
// `uni_synth --help`; docs/synthetic-recordings.md.
#include <sys/resource.h>
#include <sys/stat.h>

#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "uni_nav/cli.h"
#include "uni_nav/synth/recording.h"
#include "uni_nav/trajectory/source.h"

using uni_nav::synth::SynthOptions;

namespace {

const char* kUsage = R"(uni_synth: writes a synthetic phone recording with exact ground truth

usage: uni_synth --out FILE.mcap [options]

A camera on a rollator (or wheelchair) walks a scripted route through a ray-cast urban street: sidewalk, an uncut
curb it approaches and turns away from, a staircase it passes, a curb-cut crossing over a zebra crosswalk with a
wait, facades; optionally pedestrians. The file holds the streams of the default recording profile
(docs/recording-profile.md): /camera/rgb/compressed (JPEG), /camera/rgb/calibration, /camera/depth/image (32FC1 m),
/camera/depth/calibration, /camera/depth/confidence (mono8 0/1/2), /arkit/pose (VIO with drift and one failure
segment), /imu (sensor_msgs/Imu, ros1, 100 Hz), /gps (1 Hz), /audio (with --audio), the metadata "recording", and
the ground truth as attachments ground_truth.tum and scene.json. FILE.tum beside the file holds the same
trajectory (TUM: t tx ty tz qx qy qz qw, camera optical frame in a REP-103 world). Same options, same bytes.

options:
  --out FILE            output .mcap (written as FILE.partial, renamed when complete)     (required)
  --seed N              random seed (scene, route, sensor noise, failure)                  (default 1)
  --duration S          recorded seconds                                                    (default 60)
  --camera-height M     camera above the ground: 0.40 rollator, 0.80 wheelchair             (default 0.40)
  --width W --height H  RGB size; intrinsics scale with the width                           (default 1280x720)
  --fps F               camera, depth and VIO rate in Hz                                    (default 30)
  --render-scale S      ray cast RGB at S x the size, then resize bilinearly (1 = full)     (default 0.5)
  --jpeg-quality Q      1..100                                                              (default 85)
  --audio               add /audio (16 kHz mono pcm-s16)
  --pedestrians         add moving pedestrians
  --no-tum              do not write FILE.tum (the attachment is always written)
  --occlude S:D         cover the camera from S for D seconds: RGB dark, LiDAR near-range  (repeatable)
  --carry S:D           carry the rollator from S for D seconds: lifted, tilted up, swinging (repeatable)
  --vio-failures-per-minute R  more VIO failure segments (Poisson); 1.7 ~ 35 % of 12 s chunks (default 0)
  --tum-rgbd DIR        also write the recording as a TUM RGB-D folder (rgb/, depth/ registered to the RGB,
                        rgb.txt, depth.txt, groundtruth.txt, intrinsics.txt; DIR.partial renamed)
  --tum-rgbd-rate HZ    frames of the TUM folder: every frame (0) or a selection at HZ      (default 0)
  --violation V         a protocol violation in block 0 (repeatable): 'staircase' (climbs the door staircase
                        and comes back down backwards) or 'curb' (steps down the uncut curb into the road, turns
                        and mounts it again); recorded in scene.json route.events (violation_*, with phases)
  --quiet               no progress on stderr
  --help                this text

Exit status: 0 ok, 1 failure, 64 usage.
)";

}  // namespace

int main(int argc, char** argv) {
  namespace cli = uni_nav::cli;
  SynthOptions o;
  bool quiet = false;
  int64_t seed = static_cast<int64_t>(o.seed);
  std::vector<std::string> violations, occlusions, carries;
  std::string tum_rgbd_dir;
  double tum_rgbd_rate = 0.0;
  cli::Args args("uni_synth", kUsage);
  args.option("--out", &o.out_path).option("--seed", &seed).option("--duration", &o.duration_s);
  args.option("--camera-height", &o.camera_height_m).option("--fps", &o.fps).option("--render-scale", &o.render_scale);
  args.option("--width", &o.width).option("--height", &o.height).option("--jpeg-quality", &o.jpeg_quality);
  args.flag("--audio", &o.audio).flag("--pedestrians", &o.pedestrians).flag("--no-tum", &o.write_tum, false);
  args.repeated("--violation", &violations).flag("--quiet", &quiet);
  args.repeated("--occlude", &occlusions).repeated("--carry", &carries);
  args.option("--vio-failures-per-minute", &o.vio_failures_per_minute).option("--tum-rgbd", &tum_rgbd_dir);
  args.option("--tum-rgbd-rate", &tum_rgbd_rate);
  if (auto rc = args.parse(argc, argv)) return *rc;
  if (seed < 0) return args.usage("--seed needs a non-negative integer");
  o.seed = static_cast<uint64_t>(seed);
  for (const auto& v : violations) {
    if (v != "staircase" && v != "curb") return args.usage("--violation needs 'staircase' or 'curb'");
    (v == "staircase" ? o.violation_staircase : o.violation_curb) = true;
  }
  for (const auto* list : {&occlusions, &carries}) {
    const std::string name = list == &occlusions ? "--occlude" : "--carry";
    for (const auto& v : *list) {
      std::vector<uni_nav::synth::TimeSpan> sp;
      if (!uni_nav::synth::parseSpans(v, &sp) || sp.size() != 1)
        return args.usage(name + " needs START:DURATION in seconds");
      (list == &occlusions ? o.occlusions : o.carries).push_back(sp[0]);
    }
  }
  if (!(tum_rgbd_rate >= 0.0 && tum_rgbd_rate <= 60.0)) return args.usage("--tum-rgbd-rate must be in [0, 60]");
  if (o.out_path.empty()) return args.usage("--out is required");
  const uni_nav::mcap::Status valid = o.validate();
  if (!valid) return args.usage(valid.message);

  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  auto last = t0;
  auto progress = [&](double done, double total) {
    if (quiet) return;
    const auto now = Clock::now();
    if (std::chrono::duration<double>(now - last).count() < 2.0 && done + 1e-9 < total - 1.0 / o.fps) return;
    last = now;
    const double wall = std::chrono::duration<double>(now - t0).count();
    const double rate = done > 0 ? wall / done : 0.0;
    std::fprintf(stderr, "uni_synth: %.1f / %.1f s recorded (%.0f%%), %.2f s per recorded s, eta %.0f s\n", done,
                 total, 100.0 * done / total, rate, rate * (total - done));
  };
  uni_nav::synth::SynthReport report;
  const uni_nav::mcap::Status st = uni_nav::synth::writeRecording(o, progress, &report);
  if (!st) {
    std::fprintf(stderr, "uni_synth: %s\n", st.describe().c_str());
    return uni_nav::cli::kFailure;
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  struct stat sb {};
  const long long bytes = ::stat(o.out_path.c_str(), &sb) == 0 ? static_cast<long long>(sb.st_size) : -1;
  struct rusage ru {};
  ::getrusage(RUSAGE_SELF, &ru);
  if (!quiet) {
    std::fprintf(stderr,
                 "uni_synth: wrote %s (%lld bytes, %" PRIu64 " frames, %" PRIu64
                 " messages)%s%s in %.1f s (%.3f s per recorded s), peak RSS %ld MiB\n",
                 o.out_path.c_str(), bytes, report.frames, report.messages, report.tum_path.empty() ? "" : " and ",
                 report.tum_path.c_str(), wall, wall / o.duration_s, ru.ru_maxrss / 1024);
  }
  if (!tum_rgbd_dir.empty()) {
    int frames = 0;
    const uni_nav::mcap::Status ts = uni_nav::trajectory::exportTumRgbd(o.out_path, tum_rgbd_dir, tum_rgbd_rate, &frames);
    if (!ts) {
      std::fprintf(stderr, "uni_synth: --tum-rgbd: %s\n", ts.describe().c_str());
      return uni_nav::cli::kFailure;
    }
    if (!quiet) std::fprintf(stderr, "uni_synth: wrote the TUM RGB-D folder %s (%d frames)\n", tum_rgbd_dir.c_str(), frames);
  }
  return uni_nav::cli::kOk;
}
