#include "uni_nav/audit/audit.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <dirent.h>
#include <fstream>
#include <memory>
#include <sstream>

#include "uni_nav/mcap/io.h"
#include "uni_nav/phone/jpeg.h"
#include "uni_nav/recording/reader.h"

namespace uni_nav {
namespace audit {

using json = nlohmann::ordered_json;

const char* heightSourceName(HeightSource s) {
  switch (s) {
    case HeightSource::kAuto: return "auto";
    case HeightSource::kTrajectory: return "trajectory";
    case HeightSource::kVio: return "vio";
    case HeightSource::kImu: return "imu";
  }
  return "auto";
}

bool parseHeightSource(const std::string& n, HeightSource* out) {
  for (HeightSource s : {HeightSource::kAuto, HeightSource::kTrajectory, HeightSource::kVio, HeightSource::kImu}) {
    if (n == heightSourceName(s)) {
      *out = s;
      return true;
    }
  }
  return false;
}

Status AuditOptions::validate() const {
  std::vector<std::string> p;
  const Status ps = profile.validate();
  if (!ps) p.push_back(ps.message);
  if (height_source == HeightSource::kTrajectory && trajectory.empty())
    p.push_back("height source 'trajectory' needs a trajectory");
  if (!(attitude_tau_s > 0.05 && attitude_tau_s <= 60.0)) p.push_back("attitude tau must be in (0.05, 60] s");
  const StairOptions& s = stairs;
  if (!(s.impulse_threshold > 0.0 && s.impulse_threshold < 50.0)) p.push_back("stairs: impulse threshold in (0, 50) m/s^2");
  if (!(s.impulse_separation_s > 0.0 && s.impulse_separation_s < 5.0)) p.push_back("stairs: impulse separation in (0, 5) s");
  if (!(s.cluster_gap_s > 0.0 && s.cluster_gap_s <= 30.0)) p.push_back("stairs: cluster gap in (0, 30] s");
  if (s.min_impulses < 1 || s.min_impulses > 100) p.push_back("stairs: min impulses in [1, 100]");
  if (!(s.min_height_m > 0.0 && s.min_height_m < 10.0)) p.push_back("stairs: min height in (0, 10) m");
  if (!(s.margin_s >= 0.0 && s.margin_s <= 10.0)) p.push_back("stairs: margin in [0, 10] s");
  const CurbOptions& c = curbs;
  if (!(c.min_step_m > 0.0 && c.min_step_m < c.max_step_m && c.max_step_m <= 2.0))
    p.push_back("curbs: need 0 < min step < max step <= 2 m");
  if (c.min_frames < 1 || c.min_frames > 1000) p.push_back("curbs: min frames in [1, 1000]");
  if (!(c.track_gap_s > 0.0 && c.track_gap_s <= 10.0)) p.push_back("curbs: track gap in (0, 10] s");
  if (!(c.cross_within_s > 0.0 && c.cross_within_s <= 30.0)) p.push_back("curbs: cross-within in (0, 30] s");
  if (!(c.crossing_span_s > 0.0 && c.crossing_span_s <= 10.0)) p.push_back("curbs: crossing span in (0, 10] s");
  if (!(c.min_crossing_fraction > 0.0 && c.min_crossing_fraction <= 2.0)) p.push_back("curbs: crossing fraction in (0, 2]");
  if (c.depth_every < 1 || c.depth_every > 100) p.push_back("curbs: depth every in [1, 100]");
  const StepProfileOptions& q = c.profile;
  if (!(q.corridor_half_width_m > 0.0 && q.corridor_half_width_m <= 3.0)) p.push_back("depth: corridor half width in (0, 3] m");
  if (!(q.min_distance_m >= 0.0 && q.min_distance_m < q.max_distance_m && q.max_distance_m <= 10.0))
    p.push_back("depth: need 0 <= min distance < max distance <= 10 m");
  if (!(q.bin_m >= 0.01 && q.bin_m <= 0.5)) p.push_back("depth: bin in [0.01, 0.5] m");
  if (q.min_points < 1 || q.pixel_stride < 1 || q.pixel_stride > 16) p.push_back("depth: min points >= 1, stride 1..16");
  if (thumbnail_width < 32 || thumbnail_width > 4096) p.push_back("thumbnail width in [32, 4096]");
  if (p.empty()) return Status::ok();
  std::string m = "audit options:";
  for (const std::string& x : p) m += "\n  " + x;
  return Status(StatusCode::kInvalidArgument, m);
}

bool HeightSeries::sample(const std::vector<double>& at, std::vector<double>* out) const {
  out->clear();
  if (t.size() < 2) return false;
  for (double x : at) {
    if (x < t.front() || x > t.back()) return false;
    const size_t j = std::max<size_t>(1, std::lower_bound(t.begin(), t.end(), x) - t.begin());
    const double t0 = t[j - 1], t1 = t[j];
    if (t1 - t0 > 0.5) return false;
    const double w = t1 > t0 ? (x - t0) / (t1 - t0) : 0.0;
    out->push_back(z[j - 1] + w * (z[j] - z[j - 1]));
  }
  return true;
}

namespace {

double clamp01(double x) { return std::max(0.0, std::min(1.0, x)); }

size_t indexAt(const std::vector<VerticalSample>& a, double t) {
  return std::lower_bound(a.begin(), a.end(), t, [](const VerticalSample& s, double x) { return s.t < x; }) - a.begin();
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

std::vector<Candidate> findStairCandidates(const std::vector<VerticalSample>& a, const HeightFn& heights,
                                           const StairOptions& o, uint64_t* impulse_count) {
  std::vector<Candidate> out;
  const std::vector<size_t> imp = findImpulses(a, o.impulse_threshold, o.impulse_separation_s);
  if (impulse_count) *impulse_count = imp.size();
  size_t k = 0;
  while (k < imp.size()) {
    size_t e = k;
    while (e + 1 < imp.size() && a[imp[e + 1]].t - a[imp[e]].t <= o.cluster_gap_s) ++e;
    const size_t n_cluster = e - k + 1;
    if (static_cast<int>(n_cluster) >= o.min_impulses) {
      const size_t i0 = indexAt(a, a[imp[k]].t - o.margin_s);
      const size_t i1 = std::min(a.size() - 1, indexAt(a, a[imp[e]].t + o.margin_s));
      std::string source;
      const std::vector<double> z = heights(i0, i1, &source);
      for (int sign : {+1, -1}) {
        size_t ia = 0, ib = 0;
        const double change = z.empty() ? 0.0 : largestChange(z, sign, 0, &ia, &ib);
        if (change < o.min_height_m) continue;
        const double ta = a[i0 + ia].t, tb = a[i0 + ib].t;
        int n = 0;
        double peak = 0.0;
        for (size_t j = k; j <= e; ++j) {
          if (a[imp[j]].t < ta - 0.5 || a[imp[j]].t > tb + 0.5) continue;
          ++n;
          peak = std::max(peak, std::abs(a[imp[j]].a));
        }
        if (n < o.min_impulses) continue;
        Candidate c;
        c.type = "stairs";
        c.direction = sign > 0 ? "up" : "down";
        c.t_start = ta;
        c.t_end = tb;
        c.t_key = std::max(a.front().t, ta - 1.0);  // just before: the steps in view
        c.score = 0.5 * clamp01(change / (2.0 * o.min_height_m)) + 0.5 * clamp01(n / 4.0);
        c.evidence["height_change_m"] = sign * change;
        c.evidence["impulses"] = n;
        c.evidence["peak_vertical_acceleration_mps2"] = peak;
        c.evidence["height_source"] = source;
        out.push_back(c);
      }
    }
    k = e + 1;
  }
  return out;
}

std::vector<Candidate> findCurbCandidates(const std::vector<StepObservation>& obs,
                                          const std::vector<VerticalSample>& a, const HeightFn& heights,
                                          const CurbOptions& o) {
  std::vector<Candidate> out;
  if (a.size() < 2) return out;
  struct Track {
    std::vector<StepObservation> obs;
    std::vector<double> steps;
  };
  std::vector<Track> tracks;
  Track cur;
  auto close = [&] {
    if (static_cast<int>(cur.obs.size()) >= o.min_frames) tracks.push_back(cur);
    cur = Track{};
  };
  for (const StepObservation& s : obs) {
    const double m = std::abs(s.step_m);
    if (m < o.min_step_m || m > o.max_step_m) continue;
    if (!cur.obs.empty()) {
      const double med = median(cur.steps);
      const bool same = (s.step_m > 0) == (med > 0) && s.t - cur.obs.back().t <= o.track_gap_s &&
                        std::abs(s.step_m - med) <= 0.5 * std::abs(med) + 0.03;
      if (!same) close();
    }
    cur.obs.push_back(s);
    cur.steps.push_back(s.step_m);
  }
  close();
  const double dt = (a.back().t - a.front().t) / static_cast<double>(a.size() - 1);
  const size_t span = std::max<size_t>(1, static_cast<size_t>(o.crossing_span_s / std::max(1e-3, dt)));
  for (const Track& tr : tracks) {
    const double step = median(tr.steps);
    const int sign = step > 0 ? +1 : -1;
    const double t_first = tr.obs.front().t, t_last = tr.obs.back().t;
    const size_t i0 = indexAt(a, t_first);
    const size_t i1 = std::min(a.size() - 1, indexAt(a, t_last + o.cross_within_s));
    if (i1 <= i0) continue;
    std::string source;
    const std::vector<double> z = heights(i0, i1, &source);
    size_t ia = 0, ib = 0;
    const double change = z.empty() ? 0.0 : largestChange(z, sign, span, &ia, &ib);
    if (change < o.min_crossing_fraction * std::abs(step)) continue;
    double nearest = 1e9;
    for (const StepObservation& s : tr.obs) nearest = std::min(nearest, s.distance_m);
    Candidate c;
    c.type = "curb";
    c.direction = sign > 0 ? "up" : "down";
    c.t_start = a[i0 + ia].t;
    c.t_end = a[i0 + ib].t;
    c.t_key = t_last;
    c.score = 0.5 * clamp01(std::abs(step) / 0.15) + 0.5 * clamp01(change / std::abs(step));
    c.evidence["edge_height_m"] = step;
    c.evidence["edge_seen_from"] = t_first;
    c.evidence["edge_seen_until"] = t_last;
    c.evidence["edge_frames"] = tr.obs.size();
    c.evidence["edge_nearest_distance_m"] = nearest;
    c.evidence["height_change_m"] = sign * change;
    c.evidence["height_source"] = source;
    out.push_back(c);
  }
  return out;
}

std::vector<Candidate> mergeCandidates(std::vector<Candidate> stairs, std::vector<Candidate> curbs) {
  std::vector<Candidate> out = stairs;
  for (const Candidate& c : curbs) {
    bool folded = false;
    for (Candidate& s : out) {
      if (s.type != "stairs" || c.t_end < s.t_start - 2.0 || c.t_start > s.t_end + 2.0) continue;
      if (!s.evidence.contains("depth_edges")) s.evidence["depth_edges"] = json::array();
      s.evidence["depth_edges"].push_back(c.evidence);
      folded = true;
      break;
    }
    if (!folded) out.push_back(c);
  }
  std::stable_sort(out.begin(), out.end(), [](const Candidate& x, const Candidate& y) { return x.t_start < y.t_start; });
  for (size_t i = 0; i < out.size(); ++i) out[i].index = static_cast<int>(i + 1);
  return out;
}

Status loadTrajectoryHeights(const std::string& p, HeightSeries* out, std::vector<std::string>* files) {
  *out = HeightSeries{};
  files->clear();
  if (std::ifstream(p).good() && p.size() > 4 && p.compare(p.size() - 4, 4, ".tum") == 0) {
    files->push_back(p);
  } else {
    const size_t slash = p.find_last_of('/');
    const std::string dir = slash == std::string::npos ? "." : p.substr(0, slash);
    const std::string base = (slash == std::string::npos ? p : p.substr(slash + 1)) + ".seg";
    if (DIR* d = opendir(dir.c_str())) {
      while (dirent* e = readdir(d)) {
        const std::string n = e->d_name;
        if (n.size() > base.size() + 4 && n.compare(0, base.size(), base) == 0 &&
            n.compare(n.size() - 4, 4, ".tum") == 0)
          files->push_back(dir + "/" + n);
      }
      closedir(d);
    }
    std::sort(files->begin(), files->end());
    if (files->empty()) return Status(StatusCode::kIoError, p + ": neither a .tum file nor a PREFIX with PREFIX.seg<N>.tum");
  }
  std::vector<std::pair<double, double>> tz;
  for (const std::string& f : *files) {
    std::ifstream in(f);
    if (!in) return Status(StatusCode::kIoError, f + ": cannot read");
    std::string line;
    int no = 0;
    while (std::getline(in, line)) {
      ++no;
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ss(line);
      double v[8];
      for (double& x : v) ss >> x;
      if (!ss) return Status(StatusCode::kInvalidRecord, f + ":" + std::to_string(no) + ": not 't tx ty tz qx qy qz qw'");
      tz.emplace_back(v[0], v[3]);
    }
  }
  std::sort(tz.begin(), tz.end());
  for (const auto& x : tz) {
    if (!out->t.empty() && x.first <= out->t.back()) continue;
    out->t.push_back(x.first);
    out->z.push_back(x.second);
  }
  if (out->t.size() < 2) return Status(StatusCode::kInvalidRecord, p + ": fewer than 2 poses");
  return Status::ok();
}

json AuditReport::toJson(const AuditOptions& o) const {
  json j;
  j["format"] = "uni_audit report 1";
  j["recording"] = recording;
  j["height_source"] = height_source;
  j["trajectory"] = o.trajectory;
  j["t_first"] = t_first;
  j["t_last"] = t_last;
  json opt;
  opt["stairs"] = {{"impulse_threshold_mps2", o.stairs.impulse_threshold},
                   {"impulse_separation_s", o.stairs.impulse_separation_s},
                   {"cluster_gap_s", o.stairs.cluster_gap_s},
                   {"min_impulses", o.stairs.min_impulses},
                   {"min_height_m", o.stairs.min_height_m}};
  opt["curbs"] = {{"min_step_m", o.curbs.min_step_m},
                  {"max_step_m", o.curbs.max_step_m},
                  {"min_frames", o.curbs.min_frames},
                  {"cross_within_s", o.curbs.cross_within_s},
                  {"crossing_span_s", o.curbs.crossing_span_s},
                  {"min_crossing_fraction", o.curbs.min_crossing_fraction},
                  {"depth_every", o.curbs.depth_every},
                  {"corridor_half_width_m", o.curbs.profile.corridor_half_width_m},
                  {"distance_m", json::array({o.curbs.profile.min_distance_m, o.curbs.profile.max_distance_m})}};
  opt["attitude_tau_s"] = o.attitude_tau_s;
  j["options"] = opt;
  j["signals"] = {{"imu_samples", imu_samples},
                  {"impulses", impulses},
                  {"depth_frames", depth_frames},
                  {"depth_frames_analysed", depth_frames_analysed},
                  {"depth_frames_with_ground", depth_frames_with_ground},
                  {"depth_step_observations", depth_step_observations}};
  json cs = json::array();
  for (const Candidate& c : candidates) {
    json x;
    x["index"] = c.index;
    x["type"] = c.type;
    x["direction"] = c.direction;
    x["t_start"] = c.t_start;
    x["t_end"] = c.t_end;
    x["t_key"] = c.t_key;
    x["t_key_rel"] = c.t_key - t_first;
    x["score"] = c.score;
    x["evidence"] = c.evidence;
    x["thumbnail"] = c.thumbnail;
    cs.push_back(x);
  }
  j["candidates"] = cs;
  j["counts"] = {{"stairs", std::count_if(candidates.begin(), candidates.end(), [](const Candidate& c) { return c.type == "stairs"; })},
                 {"curb", std::count_if(candidates.begin(), candidates.end(), [](const Candidate& c) { return c.type == "curb"; })}};
  j["notes"] = notes;
  return j;
}

std::string AuditReport::toMarkdown() const {
  std::ostringstream m;
  m << "# Protocol audit: " << recording << "\n\n";
  m << "Candidates for video review: stair traversals (IMU stepping impulses with a height change) and curb "
       "transitions (a step edge in the depth ahead, then crossed). Heights from: "
    << height_source << ". Times: recording clock (s) and since the first sample (m:ss).\n\n";
  if (candidates.empty()) m << "No candidate.\n";
  else {
    m << "| # | type | direction | at | since start | duration | score | evidence | thumbnail |\n";
    m << "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    for (const Candidate& c : candidates) {
      const double rel = c.t_key - t_first;
      char at[64], since[32];
      std::snprintf(at, sizeof(at), "%.2f", c.t_key);
      std::snprintf(since, sizeof(since), "%d:%05.2f", static_cast<int>(rel / 60), std::fmod(rel, 60.0));
      std::string ev;
      for (auto it = c.evidence.begin(); it != c.evidence.end(); ++it) {
        if (it.key() == "depth_edges") {
          ev += (ev.empty() ? "" : ", ") + std::to_string(it.value().size()) + " depth edge(s)";
          continue;
        }
        std::string v = it.value().dump();
        if (it.value().is_number_float()) {
          char b[32];
          const double x = it.value().get<double>();
          std::snprintf(b, sizeof(b), std::abs(x) >= 100.0 ? "%.2f" : "%.3g", x);
          v = b;
        }
        ev += (ev.empty() ? "" : ", ") + it.key() + " " + v;
      }
      char dur[32], score[16];
      std::snprintf(dur, sizeof(dur), "%.1f s", c.t_end - c.t_start);
      std::snprintf(score, sizeof(score), "%.2f", c.score);
      m << "| " << c.index << " | " << c.type << " | " << c.direction << " | " << at << " | " << since << " | " << dur
        << " | " << score << " | " << ev << " | "
        << (c.thumbnail.empty() ? std::string("") : "![](" + c.thumbnail + ")") << " |\n";
    }
  }
  for (const std::string& n : notes) m << "\nNote: " << n << "\n";
  return m.str();
}

namespace {

Status writeThumbnail(recording::RecordingReader& rr, const Candidate& c, const std::string& dir, int width,
                      const std::string& name) {
  recording::ReadOptions ro;
  ro.streams = {recording::Stream::kRgb};
  ro.start = static_cast<mcap::Timestamp>(std::max(0.0, c.t_key - 0.2) * 1e9);
  ro.end = static_cast<mcap::Timestamp>((c.t_key + 0.2) * 1e9);
  ro.calibrations_before_start = false;
  std::vector<uint8_t> jpeg;
  double best = 1e9;
  Status s = rr.read(ro, [&](const recording::Sample& smp) {
    const double dtime = std::abs(smp.log_time * 1e-9 - c.t_key);
    if (smp.rgb() && dtime < best) {
      best = dtime;
      jpeg = smp.rgb()->data;
    }
    return true;
  });
  if (!s) return s;
  if (jpeg.empty()) return Status(StatusCode::kInvalidArgument, "no RGB frame near the candidate");
  int w = 0, h = 0;
  if (!phone::readJpegSize(jpeg.data(), jpeg.size(), &w, &h).isOk()) return Status(StatusCode::kInvalidRecord, "RGB not a JPEG");
  phone::JpegDecodeOptions jo;
  jo.strict = false;
  while (jo.scale_denom < 8 && w / (jo.scale_denom * 2) >= width) jo.scale_denom *= 2;
  phone::Image im;
  if (!phone::decodeJpeg(jpeg.data(), jpeg.size(), jo, &im).isOk()) return Status(StatusCode::kInvalidRecord, "RGB not decodable");
  cv::Mat bgr(im.height, im.width, CV_8UC3, im.data.data(), im.step), out;
  const double k = std::min(1.0, static_cast<double>(width) / bgr.cols);
  cv::resize(bgr, out, cv::Size(std::max(1, static_cast<int>(bgr.cols * k)), std::max(1, static_cast<int>(bgr.rows * k))), 0, 0,
             cv::INTER_AREA);
  char text[128];
  std::snprintf(text, sizeof(text), "#%d %s %s  t=%.2f  score %.2f", c.index, c.type.c_str(), c.direction.c_str(), c.t_key,
                c.score);
  const double fs = std::max(0.25, 0.5 * out.cols / 640.0);
  const cv::Point at(4, std::max(10, static_cast<int>(36 * fs)));
  cv::putText(out, text, at, cv::FONT_HERSHEY_SIMPLEX, fs, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(out, text, at, cv::FONT_HERSHEY_SIMPLEX, fs, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  const std::string path = dir + "/" + name, partial = path + ".partial.jpg";
  if (!cv::imwrite(partial, out, {cv::IMWRITE_JPEG_QUALITY, 90}) || std::rename(partial.c_str(), path.c_str()) != 0)
    return Status(StatusCode::kIoError, path + ": cannot write");
  return Status::ok();
}

}  // namespace

Status auditRecording(const std::string& path, const AuditOptions& o, AuditReport* r) {
  *r = AuditReport{};
  r->recording = path;
  Status s = o.validate();
  if (!s) return s;
  HeightSeries traj, vio;
  const bool use_traj = !o.trajectory.empty() &&
                        (o.height_source == HeightSource::kAuto || o.height_source == HeightSource::kTrajectory);
  if (!o.trajectory.empty()) {
    std::vector<std::string> files;
    s = loadTrajectoryHeights(o.trajectory, &traj, &files);
    if (!s) return s;
  }
  recording::RecordingReader rr;
  s = rr.open(path, o.profile);
  if (!s) return s;
  using recording::Stream;
  if (!rr.binding(Stream::kImu)) return Status(StatusCode::kInvalidArgument, path + ": no IMU stream");
  const bool use_vio = o.height_source == HeightSource::kVio;
  if (use_vio && !rr.binding(Stream::kPose)) return Status(StatusCode::kInvalidArgument, path + ": no pose (VIO) stream");
  const bool have_depth = rr.binding(Stream::kDepth) && rr.binding(Stream::kDepthCalibration);
  if (!have_depth) r->notes.push_back("no depth stream with calibration: curb transitions are not looked for");

  recording::ReadOptions ro;
  ro.streams = {Stream::kImu};
  if (have_depth) {
    ro.streams.insert(Stream::kDepth);
    ro.streams.insert(Stream::kDepthCalibration);
  }
  if (use_vio) ro.streams.insert(Stream::kPose);
  AttitudeFilter att(o.attitude_tau_s);
  std::vector<VerticalSample> vertical;
  std::vector<StepObservation> obs;
  DepthIntrinsics K;
  bool have_k = false;
  const Eigen::Matrix3d optical_from_body = bodyFromOptical().transpose();
  bool first = true;
  s = rr.read(ro, [&](const recording::Sample& smp) {
    const double t = smp.log_time * 1e-9;
    if (first) r->t_first = t;
    first = false;
    r->t_last = t;
    if (const recording::ImuSample* imu = smp.imu()) {
      ImuPoint p;
      p.t = t;
      p.accel = Eigen::Vector3d(imu->imu.linear_acceleration.x, imu->imu.linear_acceleration.y, imu->imu.linear_acceleration.z);
      p.gyro = Eigen::Vector3d(imu->imu.angular_velocity.x, imu->imu.angular_velocity.y, imu->imu.angular_velocity.z);
      att.update(p);
      r->imu_samples++;
      if (att.ready() && (vertical.empty() || t > vertical.back().t))
        vertical.push_back(VerticalSample{t, att.verticalAcceleration(p.accel)});
    } else if (const mcap::CameraCalibration* cal = smp.calibration()) {
      K = DepthIntrinsics{cal->K[0], cal->K[4], cal->K[2], cal->K[5]};
      have_k = K.fx > 0 && K.fy > 0;
    } else if (const recording::DepthImage* d = smp.depth()) {
      if (r->depth_frames++ % static_cast<uint64_t>(o.curbs.depth_every) != 0 || !have_k || !att.ready()) return true;
      r->depth_frames_analysed++;
      const StepProfile sp = analyzeStepProfile(d->metres.data(), static_cast<int>(d->width), static_cast<int>(d->height), K,
                                                optical_from_body * att.upInBody(), o.curbs.profile);
      if (sp.ground) r->depth_frames_with_ground++;
      if (sp.step && std::abs(sp.step_m) >= o.curbs.min_step_m) {
        r->depth_step_observations++;
        obs.push_back(StepObservation{t, sp.step_m, sp.distance_m});
      }
    } else if (const recording::PoseSample* ps = smp.pose()) {
      if (vio.t.empty() || t > vio.t.back()) {
        vio.t.push_back(t);
        vio.z.push_back(ps->optical.position.z);
      }
    }
    return true;
  });
  if (!s) return s;
  if (vertical.size() < 100) return Status(StatusCode::kInvalidArgument, path + ": fewer than 100 IMU samples");

  const HeightSeries* series = use_traj ? &traj : use_vio ? &vio : nullptr;
  const std::string series_name = use_traj ? "trajectory" : use_vio ? "vio" : "";
  r->height_source = series ? series_name + " (imu where it has gaps)" : "imu (double integration per window)";
  uint64_t fallback = 0;
  HeightFn heights = [&](size_t i0, size_t i1, std::string* source) {
    if (series) {
      std::vector<double> at, z;
      for (size_t i = i0; i <= i1; ++i) at.push_back(vertical[i].t);
      if (series->sample(at, &z)) {
        *source = series_name;
        return z;
      }
      ++fallback;
    }
    *source = "imu";
    return integrateHeight(vertical, i0, i1);
  };
  std::vector<Candidate> stairs = findStairCandidates(vertical, heights, o.stairs, &r->impulses);
  std::vector<Candidate> curbs = findCurbCandidates(obs, vertical, heights, o.curbs);
  r->candidates = mergeCandidates(stairs, curbs);
  if (fallback > 0)
    r->notes.push_back(std::to_string(fallback) + " window(s) outside the " + series_name +
                       " heights: integrated from the IMU there");
  if (!o.thumbnails_dir.empty()) {
    const std::string stem = defaultOutputPrefix(path);
    const std::string base = stem.substr(stem.find_last_of('/') + 1);
    for (Candidate& c : r->candidates) {
      const std::string name = base + "_" + std::to_string(c.index) + "_" + c.type + "_" + c.direction + ".jpg";
      const Status ts = writeThumbnail(rr, c, o.thumbnails_dir, o.thumbnail_width, name);
      if (ts) c.thumbnail = name;
      else r->notes.push_back("candidate " + std::to_string(c.index) + ": no thumbnail: " + ts.message);
    }
  }
  return Status::ok();
}

std::string defaultOutputPrefix(const std::string& recording) {
  const std::string ext = ".mcap";
  if (recording.size() > ext.size() && recording.compare(recording.size() - ext.size(), ext.size(), ext) == 0)
    return recording.substr(0, recording.size() - ext.size());
  return recording;
}

Status writeAuditFiles(const std::string& prefix, const AuditOptions& options, const AuditReport& report,
                       std::string* json_text) {
  const std::string text = report.toJson(options).dump(1) + "\n";
  Status s = mcap::writeFile(prefix + ".audit.json", text);
  if (s) s = mcap::writeFile(prefix + ".audit.md", report.toMarkdown());
  if (s && json_text) *json_text = text;
  return s;
}

AuditFilesResult auditToFiles(const std::string& recording, const std::string& prefix, const AuditOptions& options,
                              AuditReport* report) {
  AuditFilesResult r;
  if (!options.thumbnails_dir.empty() && ::mkdir(options.thumbnails_dir.c_str(), 0755) != 0 && errno != EEXIST) {
    r.status = Status(StatusCode::kIoError, "cannot create " + options.thumbnails_dir + ": " + std::strerror(errno));
    r.output_failed = true;
    return r;
  }
  r.status = auditRecording(recording, options, report);
  if (!r.status) return r;
  r.status = writeAuditFiles(prefix, options, *report, &r.json_text);
  r.output_failed = !r.status;
  return r;
}

}  // namespace audit
}  // namespace uni_nav
