// uni_sim_view: the synthetic street seen from a pose (uni_nav/synth/view.h): goal images for the simulated trials
// (a rollator's camera beyond a feature), a look at the street, and the sim camera's render benchmark.
// `uni_sim_view --help`.
#include <time.h>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "uni_nav/chain_latency.h"
#include "uni_nav/synth/street_terrain.h"
#include "uni_nav/synth/view.h"

namespace {

namespace synth = uni_nav::synth;

constexpr int kExitOk = 0, kExitFailure = 1, kExitUsage = 64;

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

int usage(const std::string& error) {
  std::fprintf(stderr, "uni_sim_view: %s\n(see uni_sim_view --help)\n", error.c_str());
  return kExitUsage;
}

bool parseList(const std::string& s, size_t n, std::vector<double>* out) {
  out->clear();
  size_t pos = 0;
  while (pos <= s.size()) {
    const size_t comma = s.find(',', pos);
    const std::string item = s.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != '\0' || !std::isfinite(v)) return false;
    out->push_back(v);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out->size() == n;
}

int64_t nowNs(clockid_t clock) {
  timespec ts;
  ::clock_gettime(clock, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

}  // namespace

int main(int argc, char** argv) {
  synth::ViewOptions vo;
  synth::CameraMount mount;
  std::vector<double> base;
  std::string out;
  double bench = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&](std::string* v) {
      if (i + 1 >= argc) return false;
      *v = argv[++i];
      return true;
    };
    std::string v;
    std::vector<double> list;
    char* end = nullptr;
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return kExitOk;
    } else if (a == "--base") {
      if (!next(&v) || !parseList(v, 3, &base)) return usage("--base needs X,Y,YAW");
    } else if (a == "--mount") {
      if (!next(&v)) return usage("--mount needs a value");
      if (v == "wheelchair") {
        mount = synth::CameraMount();
      } else if (v == "rollator") {
        mount = synth::CameraMount{0.42, 0.0, 0.40, 0.0, 0.14, 0.0};
      } else if (parseList(v, 6, &list)) {
        mount = synth::CameraMount{list[0], list[1], list[2], list[3], list[4], list[5]};
      } else {
        return usage("--mount needs X,Y,Z,ROLL,PITCH,YAW, wheelchair or rollator");
      }
    } else if (a == "--seed") {
      if (!next(&v)) return usage("--seed needs a value");
      const long long s = std::strtoll(v.c_str(), &end, 10);
      if (end == v.c_str() || *end != '\0' || s < 0) return usage("bad --seed " + v);
      vo.seed = static_cast<uint64_t>(s);
    } else if (a == "--size") {
      int w = 0, h = 0;
      if (!next(&v) || std::sscanf(v.c_str(), "%dx%d", &w, &h) != 2) return usage("--size needs WxH");
      vo.width = w;
      vo.height = h;
    } else if (a == "--render-scale") {
      if (!next(&v)) return usage("--render-scale needs a value");
      vo.render_scale = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end != '\0') return usage("bad --render-scale " + v);
    } else if (a == "--jpeg-quality") {
      if (!next(&v)) return usage("--jpeg-quality needs a value");
      vo.jpeg_quality = static_cast<int>(std::strtol(v.c_str(), &end, 10));
      if (end == v.c_str() || *end != '\0') return usage("bad --jpeg-quality " + v);
    } else if (a == "--out") {
      if (!next(&out)) return usage("--out needs a file");
    } else if (a == "--bench") {
      if (!next(&v)) return usage("--bench needs a frame count");
      bench = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end != '\0' || !(bench >= 1) || bench != std::floor(bench))
        return usage("--bench needs a whole number of frames >= 1");
    } else {
      return usage("unknown argument " + a);
    }
  }
  if (base.empty()) return usage("--base is required");
  if (out.empty() == (bench == 0)) return usage("give either --out or --bench");
  const auto vs = vo.validate();
  if (!vs) return usage(vs.message);
  vo.street_length = std::max(vo.street_length, base[0] + 100.0);
  synth::StreetView view(vo);
  const synth::StreetTerrain terrain(view.scene());
  auto cameraAt = [&](double x, double y, double yaw) {
    return synth::cameraPose(synth::basePose(x, y, terrain.at(x, y).z, 0.0, 0.0, yaw), mount);
  };
  cv::Mat bgr;
  if (bench > 0) {
    std::vector<double> render_ms, encode_ms, cpu_ms;
    std::vector<uint8_t> jpeg;
    const double period = 0.1;  // a frame every 0.1 s of the drive (10 Hz) at 1 m/s
    for (int k = 0; k < static_cast<int>(bench); ++k) {
      const double d = k * period;
      const Eigen::Isometry3d pose =
          cameraAt(base[0] + d * std::cos(base[2]), base[1] + d * std::sin(base[2]), base[2]);
      const int64_t c0 = nowNs(CLOCK_PROCESS_CPUTIME_ID), t0 = nowNs(CLOCK_MONOTONIC);
      view.render(pose, &bgr);
      const int64_t t1 = nowNs(CLOCK_MONOTONIC);
      view.encodeJpeg(bgr, &jpeg);
      const int64_t t2 = nowNs(CLOCK_MONOTONIC), c1 = nowNs(CLOCK_PROCESS_CPUTIME_ID);
      render_ms.push_back((t1 - t0) * 1e-6);
      encode_ms.push_back((t2 - t1) * 1e-6);
      cpu_ms.push_back((c1 - c0) * 1e-6);
    }
    const double r = uni_nav::percentile(render_ms, 0.5), e = uni_nav::percentile(encode_ms, 0.5);
    const double c = uni_nav::percentile(cpu_ms, 0.5);
    const synth::Intrinsics& K = view.intrinsics();
    std::printf("uni_sim_view bench: %d frames %dx%d (cast at %.2f: %dx%d), JPEG q%d\n", static_cast<int>(bench),
                K.width, K.height, vo.render_scale, synth::renderIntrinsics(K, vo.render_scale).width,
                synth::renderIntrinsics(K, vo.render_scale).height, vo.jpeg_quality);
    std::printf("  render p50 %.2f ms (p90 %.2f), encode p50 %.2f ms, CPU p50 %.2f ms/frame -> %.1f frames/s on one "
                "core\n",
                r, uni_nav::percentile(render_ms, 0.9), e, c, c > 0 ? 1000.0 / c : 0.0);
    return kExitOk;
  }
  view.render(cameraAt(base[0], base[1], base[2]), &bgr);
  const bool jpg = out.size() > 4 && (out.substr(out.size() - 4) == ".jpg" || out.substr(out.size() - 5) == ".jpeg");
  std::vector<uint8_t> bytes;
  const bool encoded =
      jpg ? view.encodeJpeg(bgr, &bytes) : cv::imencode(".png", bgr, bytes);
  const std::string partial = out + ".partial";
  {
    std::ofstream f(partial, std::ios::binary);
    if (encoded) f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    if (!encoded || !f) {
      std::fprintf(stderr, "uni_sim_view: %s: cannot write the image\n", partial.c_str());
      std::remove(partial.c_str());
      return kExitFailure;
    }
  }
  if (std::rename(partial.c_str(), out.c_str()) != 0) {
    std::fprintf(stderr, "uni_sim_view: cannot rename %s to %s\n", partial.c_str(), out.c_str());
    return kExitFailure;
  }
  return kExitOk;
}
