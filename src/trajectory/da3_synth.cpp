#include "uni_nav/trajectory/da3_synth.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

#include "uni_nav/mcap/io.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/synth/random.h"
#include "uni_nav/synth/recording.h"
#include "uni_nav/synth/render.h"
#include "uni_nav/trajectory/da3_estimator.h"

namespace uni_nav {
namespace trajectory {

using json = nlohmann::ordered_json;

void Da3SynthOptions::noiseless() {
  rotation_noise_deg = position_noise = drift = depth_noise = depth_white_noise = depth_scale_jitter = 0.0;
}

std::vector<std::string> Da3SynthOptions::validate() const {
  std::vector<std::string> p;
  if (process_res < 28 || process_res > 2048) p.push_back("process_res must be in [28, 2048]");
  if (!(scale_min > 0.0 && scale_max >= scale_min) || !std::isfinite(scale_max))
    p.push_back("the scale range must be 0 < min <= max");
  for (double v : {rotation_noise_deg, position_noise, drift, depth_noise, depth_white_noise, depth_scale_jitter,
                   corrupt_jump_m})
    if (!(v >= 0.0) || !std::isfinite(v)) p.push_back("noise levels must be >= 0");
  if (!(sky_depth_m > 0.0)) p.push_back("sky_depth_m must be positive");
  if (!(min_surface_fraction >= 0.0 && min_surface_fraction <= 1.0)) p.push_back("min_surface_fraction must be in [0, 1]");
  return p;
}

namespace {

Eigen::Matrix3d smallRotation(synth::Rng* rng, double sigma_rad) {
  const Eigen::Vector3d w(rng->normal() * sigma_rad, rng->normal() * sigma_rad, rng->normal() * sigma_rad);
  if (w.norm() == 0.0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
}

Eigen::Matrix3d randomRotation(synth::Rng* rng) {
  Eigen::Quaterniond q(rng->normal(), rng->normal(), rng->normal(), rng->normal());
  return q.normalized().toRotationMatrix();
}

// A smooth random field of 1-sigma amplitude 1 over a w x h grid (a coarse lattice, cubic upsampling).
cv::Mat smoothField(synth::Rng* rng, int w, int h, int cell) {
  const int lw = std::max(2, w / cell + 2), lh = std::max(2, h / cell + 2);
  cv::Mat lattice(lh, lw, CV_32FC1);
  for (int r = 0; r < lh; ++r)
    for (int c = 0; c < lw; ++c) lattice.at<float>(r, c) = static_cast<float>(rng->normal());
  cv::Mat out;
  cv::resize(lattice, out, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
  return out;
}

}  // namespace

Status generateDa3Like(const std::string& recording, const std::string& root, const RecoveryOptions& options,
                       const Da3SynthOptions& so, const std::function<void(double, double)>& progress, int* windows) {
  *windows = 0;
  std::vector<std::string> problems = options.validate();
  const std::vector<std::string> sp = so.validate();
  problems.insert(problems.end(), sp.begin(), sp.end());
  if (!problems.empty()) {
    std::string m;
    for (const auto& s : problems) m += (m.empty() ? "" : "; ") + s;
    return Status(StatusCode::kInvalidArgument, m);
  }
  // The options the recording was made with.
  std::unique_ptr<mcap::FileSource> file;
  Status st = mcap::FileSource::open(recording, &file);
  if (!st) return st;
  mcap::IndexedReader reader;
  if (!(st = reader.open(*file))) return Status(st.code, st.describe(recording));
  mcap::KeyValueMap rec_meta, synth_meta;
  bool has_rec = false, has_synth = false;
  for (const mcap::MetadataIndex& mi : reader.summary().metadata_indexes) {
    mcap::Metadata m;
    if (!reader.readMetadata(mi, &m)) continue;
    if (m.name == "recording") rec_meta = m.metadata, has_rec = true;
    if (m.name == "uni_synth") synth_meta = m.metadata, has_synth = true;
  }
  if (!has_rec || !has_synth)
    return Status(StatusCode::kInvalidArgument, recording + ": not a uni_synth recording (no 'uni_synth' metadata)");
  synth::SynthOptions o;
  if (!(st = synth::optionsFromMetadata(rec_meta, synth_meta, &o))) return Status(st.code, recording + ": " + st.message);
  const synth::SynthWorld world(o);
  const synth::Intrinsics K = synth::rgbIntrinsics(o);
  int W, H;
  if (o.width >= o.height) {
    W = so.process_res;
    H = std::max(14, static_cast<int>(std::lround(static_cast<double>(o.height) * so.process_res / o.width / 14.0)) * 14);
  } else {
    H = so.process_res;
    W = std::max(14, static_cast<int>(std::lround(static_cast<double>(o.width) * so.process_res / o.height / 14.0)) * 14);
  }
  const synth::Intrinsics Kp = K.scaled(static_cast<double>(W) / o.width, static_cast<double>(H) / o.height, W, H);

  SourceOptions src_o;
  src_o.selection = options.selection;
  src_o.decode_rgb = true;
  std::unique_ptr<FrameSource> src;
  if (!(st = openFrameSource(recording, src_o, &src))) return st;
  WindowBuilder builder(options.windows, options.selection);
  synth::FrameScene fs;
  synth::RayCaster caster;
  cv::Mat clean, incidence, grey;

  auto writeWindow = [&](const Window& w) -> Status {
    synth::Rng rng(synth::hashCombine(so.seed, 0xDA3ull), synth::Stream::kCamera, static_cast<uint64_t>(w.index));
    const size_t n = w.frames.size();
    const double s_w = std::exp(std::log(so.scale_min) + (std::log(so.scale_max) - std::log(so.scale_min)) * rng.uniform());
    const double s_d = s_w * (1.0 + so.depth_scale_jitter * rng.normal());
    Eigen::Isometry3d gauge = Eigen::Isometry3d::Identity();
    if (so.random_gauge) {
      gauge.linear() = randomRotation(&rng);
      gauge.translation() = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    }
    const Eigen::Vector3d drift_dir = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    std::vector<Eigen::Isometry3d> truth(n);
    for (size_t i = 0; i < n; ++i) {
      const double t = static_cast<double>(w.frames[i].stamp_ns - synth::kClockStartNs) * 1e-9;
      truth[i] = world.route().pose(t);
    }
    const size_t m = n / 2;  // DA3's "middle" reference view
    const Eigen::Isometry3d ref_from_world = truth[m].inverse();
    Da3Prediction p;
    std::vector<double> medians;
    std::vector<char> garbage(n, 0);
    int garbage_count = 0;
    for (size_t i = 0; i < n; ++i) {
      const Frame& f = w.frames[i];
      const double t = static_cast<double>(f.stamp_ns - synth::kClockStartNs) * 1e-9;
      world.frame(t, truth[i].translation(), &fs);
      synth::renderDepth(fs, truth[i], Kp, &clean, &incidence, &caster);
      const int hits = cv::countNonZero(clean > 0.0f);
      double luma = 255.0;
      if (!f.rgb.empty()) {
        cv::cvtColor(f.rgb, grey, cv::COLOR_BGR2GRAY);
        luma = cv::mean(grey)[0];
      }
      garbage[i] = luma < so.dark_luma || hits < so.min_surface_fraction * W * H;
      garbage_count += garbage[i];
      cv::Mat d(H, W, CV_32FC1), c(H, W, CV_32FC1);
      const cv::Mat smooth = smoothField(&rng, W, H, 24);
      std::vector<float> vals;
      for (int r = 0; r < H; ++r) {
        for (int x = 0; x < W; ++x) {
          const float z = clean.at<float>(r, x);
          const double white = rng.normal();
          if (garbage[i]) {  // a flat, wrong wall
            d.at<float>(r, x) = static_cast<float>(s_d * (0.5 + 0.1 * smooth.at<float>(r, x)));
            c.at<float>(r, x) = 0.2f;
          } else if (z > 0.0f) {
            const double e = 1.0 + so.depth_noise * smooth.at<float>(r, x) + so.depth_white_noise * white;
            d.at<float>(r, x) = static_cast<float>(s_d * z * std::max(0.2, e));
            c.at<float>(r, x) = static_cast<float>(10.0 / (1.0 + z / 5.0));
            vals.push_back(z);
          } else {
            d.at<float>(r, x) = static_cast<float>(s_d * so.sky_depth_m);
            c.at<float>(r, x) = 0.1f;
          }
        }
      }
      medians.push_back(vals.empty() ? 5.0 : median(vals));
      p.depth.push_back(d);
      p.confidence.push_back(c);
      p.K.push_back(PinholeIntrinsics{W, H, Kp.fx, Kp.fy, Kp.cx, Kp.cy});
      p.stamps_ns.push_back(f.stamp_ns);
    }
    const double med_depth = median(medians);
    std::vector<double> dist(n, 0.0);
    for (size_t i = m + 1; i < n; ++i) dist[i] = dist[i - 1] + (truth[i].translation() - truth[i - 1].translation()).norm();
    for (size_t i = m; i-- > 0;) dist[i] = dist[i + 1] - (truth[i + 1].translation() - truth[i].translation()).norm();
    const bool corrupt = std::find(so.corrupt_windows.begin(), so.corrupt_windows.end(), w.index) != so.corrupt_windows.end();
    for (size_t i = 0; i < n; ++i) {
      Eigen::Isometry3d ref_from_cam = ref_from_world * truth[i];  // metres
      Eigen::Vector3d c = ref_from_cam.translation();
      Eigen::Matrix3d R = ref_from_cam.linear() * smallRotation(&rng, so.rotation_noise_deg * M_PI / 180.0);
      c += so.position_noise * med_depth * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
      c += so.drift * dist[i] * drift_dir;
      if (garbage[i]) {
        c += 0.5 * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
        R = R * smallRotation(&rng, 20.0 * M_PI / 180.0);
      }
      if (corrupt && i >= 6 && i < m) c += so.corrupt_jump_m * (ref_from_cam.linear() * Eigen::Vector3d::UnitX());
      Eigen::Isometry3d world_from_cam = Eigen::Isometry3d::Identity();  // the prediction's world
      world_from_cam.linear() = gauge.linear() * R;
      world_from_cam.translation() = gauge.linear() * (s_w * c) + s_w * gauge.translation();
      p.camera_from_world.push_back(world_from_cam.inverse());
    }
    p.meta["model"] = "DA3-like (uni_da3_synth: uni_synth ground truth with DA3's unknowns and noise)";
    p.meta["process_res"] = so.process_res;
    p.meta["ref_view_strategy"] = "middle";
    p.meta["synthetic"] = {{"scale", s_w},
                           {"depth_scale", s_d},
                           {"garbage_frames", garbage_count},
                           {"corrupted", corrupt},
                           {"median_depth_m", med_depth}};
    Status ws = writeDa3WindowInput(root, w, false);
    if (!ws) return ws;
    return writeDa3Prediction(root, w.index, p);
  };

  Window w;
  const double total = src->end_s - src->start_s;
  st = src->read([&](Frame&& f) -> Status {
    if (progress) progress(static_cast<double>(f.stamp_ns) * 1e-9 - src->start_s, total);
    if (!builder.push(std::move(f), &w)) return Status::ok();
    ++*windows;
    return writeWindow(w);
  });
  if (st && builder.finish(&w)) {
    ++*windows;
    st = writeWindow(w);
  }
  return st;
}

}  // namespace trajectory
}  // namespace uni_nav
