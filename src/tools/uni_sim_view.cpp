// uni_sim_view: the synthetic street seen from a pose (uni_nav/synth/view.h): goal images for the simulated trials
// (a rollator's camera beyond a feature), a look at the street, and the sim camera's render benchmark.
// `uni_sim_view --help`. The work is in uni_nav_synth (view_job.h); this file parses the arguments.
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "uni_nav/cli.h"
#include "uni_nav/percentile.h"
#include "uni_nav/synth/view_job.h"

namespace {

namespace cli = uni_nav::cli;
namespace synth = uni_nav::synth;

const char* kUsage = R"(uni_sim_view: render the synthetic street (uni_synth's scene and renderer) from a pose

usage: uni_sim_view --base X,Y,YAW [options] --out IMAGE.(png|jpg)
       uni_sim_view --base X,Y,YAW [options] --bench N

The camera sits on a robot base at (X, Y) with heading YAW (rad) in the street's world frame (REP-103: x along the
street, y left, z up; the odometry frame of sim_chair_node), the base on the surface there (the top of a staircase's
step on a staircase), level; the camera body frame (x forward, y left, z up) is --mount in the base frame, as
scripts/camera_mount.py publishes it. The image is what sim_camera_node streams from that pose: same intrinsics (the
recordings' for the seed and size), the RGB cast at --render-scale and resized bilinearly; .jpg is encoded at
--jpeg-quality as streamed, .png is lossless.

options:
  --base X,Y,YAW          robot base pose (m, m, rad)                                          (required)
  --mount X,Y,Z,R,P,Y     camera in the base frame (m, rad; positive pitch tilts down), or
                          'wheelchair' (0.45,0,0.80,0,0,0) or 'rollator' (0.42,0,0.40,0,0.14,0: the phone
                          tilted 8 deg down as in the synthetic recordings)                   (default wheelchair)
  --seed N                the street                                                           (default 1)
  --size WxH              image size                                                           (default 640x360)
  --render-scale S        cast at S x the size, (0, 1]                                         (default 0.5)
  --jpeg-quality Q        [1, 100]                                                             (default 85)
  --out FILE              write the image (FILE.partial, renamed when complete)
  --bench N               render and encode N frames while the base drives 1 m/s along its heading; print the
                          median render and encode times, CPU per frame and the rate one core sustains
  --help                  this text

Exit status: 0 ok, 1 failure (the image could not be written), 64 usage.
)";

}  // namespace

int main(int argc, char** argv) {
  synth::ViewJob job;
  std::string base, mount, size, out;
  int64_t seed = static_cast<int64_t>(job.view.seed);
  const int unset = std::numeric_limits<int>::min();
  int bench = unset;
  cli::Args args("uni_sim_view", kUsage);
  args.option("--base", &base).option("--mount", &mount).option("--seed", &seed).option("--size", &size);
  args.option("--render-scale", &job.view.render_scale).option("--jpeg-quality", &job.view.jpeg_quality);
  args.option("--out", &out).option("--bench", &bench);
  if (auto rc = args.parse(argc, argv)) return *rc;
  std::vector<double> pose;
  if (base.empty()) return args.usage("--base is required");
  if (!synth::parseNumbers(base, 3, &pose)) return args.usage("--base needs X,Y,YAW");
  job.x = pose[0];
  job.y = pose[1];
  job.yaw = pose[2];
  if (!mount.empty() && !synth::parseCameraMount(mount, &job.mount))
    return args.usage("--mount needs X,Y,Z,ROLL,PITCH,YAW, wheelchair or rollator");
  if (seed < 0) return args.usage("bad --seed " + std::to_string(seed));
  job.view.seed = static_cast<uint64_t>(seed);
  if (!size.empty() && std::sscanf(size.c_str(), "%dx%d", &job.view.width, &job.view.height) != 2)
    return args.usage("--size needs WxH");
  const bool benching = bench != unset;
  if (benching && bench < 1) return args.usage("--bench needs a whole number of frames >= 1");
  if (out.empty() == !benching) return args.usage("give either --out or --bench");
  const auto valid = job.validate();
  if (!valid) return args.usage(valid.message);

  if (benching) {
    synth::ViewBench b;
    const auto s = synth::benchView(job, bench, &b);
    if (!s) return args.fail(cli::kFailure, s.describe());
    const double r = uni_nav::percentile(b.render_ms, 0.5), e = uni_nav::percentile(b.encode_ms, 0.5);
    const double c = uni_nav::percentile(b.cpu_ms, 0.5);
    std::printf("uni_sim_view bench: %d frames %dx%d (cast at %.2f: %dx%d), JPEG q%d\n", bench, b.K.width, b.K.height,
                job.view.render_scale, b.K_render.width, b.K_render.height, job.view.jpeg_quality);
    std::printf("  render p50 %.2f ms (p90 %.2f), encode p50 %.2f ms, CPU p50 %.2f ms/frame -> %.1f frames/s on one "
                "core\n",
                r, uni_nav::percentile(b.render_ms, 0.9), e, c, c > 0 ? 1000.0 / c : 0.0);
    return cli::kOk;
  }
  const auto s = synth::writeViewImage(job, out);
  if (!s) return args.fail(cli::kFailure, s.describe());
  return cli::kOk;
}
