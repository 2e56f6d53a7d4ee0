// The protocol audit's signals and detectors (uni_nav_audit) on signals with known answers: attitude and vertical
// acceleration, height by double integration, impulses, the depth step profile on analytically ray-cast depth images
// (a step down, a step up, flat ground, a 1:12 ramp), the stair and curb detectors, trajectory files.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "uni_nav/audit/audit.h"

namespace au = uni_nav::audit;

namespace {

double smootherstep(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
}

// Vertical motion z(t) of a few steps of `rise` each lasting `T`, `gap` apart, starting at t0; sampled at 100 Hz.
struct Motion {
  double t0 = 2.0, T = 0.45, gap = 1.0, rise = 0.16;
  int steps = 4;
  double z(double t) const {
    double h = 0;
    for (int i = 0; i < steps; ++i) h += rise * smootherstep((t - (t0 + i * gap)) / T);
    return h;
  }
};

std::vector<au::VerticalSample> verticalOf(const Motion& m, double duration, double noise, double bias, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise);
  std::vector<au::VerticalSample> a;
  const double h = 1e-3;
  for (int k = 0; k * 0.01 <= duration; ++k) {
    const double t = k * 0.01;
    const double acc = (m.z(t + h) - 2 * m.z(t) + m.z(t - h)) / (h * h);
    a.push_back({t, acc + bias + n(rng)});
  }
  return a;
}

au::HeightFn imuHeights(const std::vector<au::VerticalSample>& a) {
  return [&a](size_t i0, size_t i1, std::string* src) {
    *src = "imu";
    return au::integrateHeight(a, i0, i1);
  };
}

// A depth image (256x192, z-depth) of ground ray cast analytically from a camera `height` above it, pitched down
// `pitch_deg`: the ground is at z = 0 before x = edge and at z = step beyond (a vertical face between), or a ramp of
// `slope` from x = edge when ramp is set.
std::vector<float> castGround(double height, double pitch_deg, double edge, double step, bool ramp, double slope,
                              au::DepthIntrinsics* K, Eigen::Vector3d* up_optical) {
  *K = au::DepthIntrinsics{182.0, 182.0, 127.5, 95.5};
  const double p = pitch_deg * M_PI / 180.0;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(p, Eigen::Vector3d::UnitY()).toRotationMatrix() * au::bodyFromOptical();
  *up_optical = R.transpose() * Eigen::Vector3d::UnitZ();
  std::vector<float> d(256 * 192, std::numeric_limits<float>::quiet_NaN());
  for (int v = 0; v < 192; ++v) {
    for (int u = 0; u < 256; ++u) {
      const Eigen::Vector3d dir = R * Eigen::Vector3d((u - K->cx) / K->fx, (v - K->cy) / K->fy, 1.0);
      if (dir.z() >= -1e-6) continue;
      double t = -height / dir.z();  // the near ground
      if (dir.x() * t >= edge) {
        if (ramp) {
          // z = slope (x - edge) (negative slope: down): camera z + t dz = slope (t dx - edge)
          t = (height + slope * edge) / (slope * dir.x() - dir.z());
        } else if (step > 0) {
          const double tf = edge / dir.x();
          t = height + tf * dir.z() <= step ? tf : (step - height) / dir.z();
        } else {
          t = (step - height) / dir.z();
        }
      }
      if (t > 0 && t < 5.0) d[v * 256 + u] = static_cast<float>(t);
    }
  }
  return d;
}

}  // namespace

TEST(Signals, AttitudeFilterGivesGravityAndVerticalAcceleration) {
  // A body tilted 20 degrees (pitch) and rolled 5, at rest: specific force = R^T g.
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(20 * M_PI / 180, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(5 * M_PI / 180, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  au::AttitudeFilter f(2.0);
  for (int k = 0; k < 200; ++k) f.update({k * 0.01, R.transpose() * Eigen::Vector3d(0, 0, au::kGravity), Eigen::Vector3d::Zero()});
  EXPECT_LT((f.upInBody() - R.transpose() * Eigen::Vector3d::UnitZ()).norm(), 1e-6);
  EXPECT_NEAR(f.verticalAcceleration(R.transpose() * Eigen::Vector3d(0, 0, au::kGravity + 1.5)), 1.5, 1e-6);
  // Rotating about the world vertical at 0.5 rad/s for 4 s: the gyro keeps the tilt.
  Eigen::Matrix3d Rt = R;
  for (int k = 0; k < 400; ++k) {
    const Eigen::Vector3d w_body = Rt.transpose() * Eigen::Vector3d(0, 0, 0.5);
    Rt = Eigen::AngleAxisd(0.5 * 0.01, Eigen::Vector3d::UnitZ()).toRotationMatrix() * Rt;
    f.update({2.0 + k * 0.01, Rt.transpose() * Eigen::Vector3d(0, 0, au::kGravity), w_body});
  }
  EXPECT_LT((f.upInBody() - Rt.transpose() * Eigen::Vector3d::UnitZ()).norm(), 1e-3);
}

TEST(Signals, HeightFromVerticalAccelerationAlone) {
  Motion m;
  const auto a = verticalOf(m, 8.0, 0.02, 0.05, 1);  // noise 0.02 m/s^2, bias 0.05 m/s^2
  const std::vector<double> z = au::integrateHeight(a, 100, a.size() - 1);  // from t = 1 s (at rest) to the end
  EXPECT_NEAR(z.back() - z.front(), 4 * m.rise, 0.01);
  size_t i, j;
  EXPECT_NEAR(au::largestChange(z, +1, 0, &i, &j), 4 * m.rise, 0.015);
  EXPECT_LT(au::largestChange(z, -1, 0, &i, &j), 0.02);
  // The impulses: two per step (up then down acceleration), the stronger kept within 0.3 s.
  const auto imp = au::findImpulses(a, 1.5, 0.3);
  EXPECT_GE(imp.size(), 4u);
  EXPECT_LE(imp.size(), 8u);
  for (size_t k : imp) EXPECT_TRUE(a[k].t > 1.9 && a[k].t < 5.6) << a[k].t;
}

TEST(DepthProfile, OpticalAxesInTheBody) {
  const Eigen::Matrix3d R = au::bodyFromOptical();
  EXPECT_LT((R * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitX()).norm(), 1e-12);  // forward
  EXPECT_LT((R * Eigen::Vector3d::UnitX() + Eigen::Vector3d::UnitY()).norm(), 1e-12);  // right = -left
  EXPECT_LT((R * Eigen::Vector3d::UnitY() + Eigen::Vector3d::UnitZ()).norm(), 1e-12);  // down = -up
}

TEST(DepthProfile, StepDownStepUpFlatAndRamp) {
  au::DepthIntrinsics K;
  Eigen::Vector3d up;
  au::StepProfileOptions o;
  // A 13 cm step down 1.1 m ahead.
  auto d = castGround(0.40, 8.0, 1.1, -0.13, false, 0, &K, &up);
  au::StepProfile p = au::analyzeStepProfile(d.data(), 256, 192, K, up, o);
  ASSERT_TRUE(p.ground);
  EXPECT_NEAR(p.ground_height, -0.40, 0.01);
  ASSERT_TRUE(p.step);
  EXPECT_NEAR(p.step_m, -0.13, 0.015);
  EXPECT_NEAR(p.distance_m, 1.1, 0.35);  // (the ground just beyond the edge is hidden)
  // A 13 cm step up 1.0 m ahead.
  d = castGround(0.40, 8.0, 1.0, 0.13, false, 0, &K, &up);
  p = au::analyzeStepProfile(d.data(), 256, 192, K, up, o);
  ASSERT_TRUE(p.step);
  EXPECT_NEAR(p.step_m, 0.13, 0.015);
  EXPECT_NEAR(p.distance_m, 1.0, 0.1);
  // Flat ground, and a 1:12 ramp down from 0.9 m: no step worth the name.
  d = castGround(0.40, 8.0, 100.0, 0.0, false, 0, &K, &up);
  p = au::analyzeStepProfile(d.data(), 256, 192, K, up, o);
  ASSERT_TRUE(p.ground);
  EXPECT_LT(std::abs(p.step_m), 0.01);
  // (A ramp's levels differ by its slope over the span between them: below the curb threshold, 7 cm.)
  d = castGround(0.40, 8.0, 0.9, 0.0, true, -1.0 / 12.0, &K, &up);
  p = au::analyzeStepProfile(d.data(), 256, 192, K, up, o);
  EXPECT_LT(std::abs(p.step_m), 0.05);
  EXPECT_LT(std::abs(p.step_m), au::CurbOptions{}.min_step_m);
}

TEST(Detectors, StairsNeedImpulsesAndAHeightChange) {
  Motion m;
  const auto a = verticalOf(m, 10.0, 0.02, 0.0, 2);
  au::StairOptions o;
  auto c = au::findStairCandidates(a, imuHeights(a), o);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].type, "stairs");
  EXPECT_EQ(c[0].direction, "up");
  EXPECT_GT(c[0].t_start, 1.0);
  EXPECT_LT(c[0].t_end, 7.0);
  EXPECT_NEAR(c[0].evidence["height_change_m"].get<double>(), 0.64, 0.03);
  // The same impulses without a height change (a bumpy pavement): nothing. Heights from a "trajectory" that is flat.
  const au::HeightFn flat = [&](size_t i0, size_t i1, std::string* s) {
    *s = "trajectory";
    return std::vector<double>(i1 - i0 + 1, 0.0);
  };
  EXPECT_TRUE(au::findStairCandidates(a, flat, o).empty());
  // A height change without impulses (a slow lift, an elevator): nothing.
  Motion slow = m;
  slow.T = 6.0;
  slow.steps = 1;
  slow.rise = 0.6;
  const auto b = verticalOf(slow, 12.0, 0.02, 0.0, 3);
  EXPECT_TRUE(au::findStairCandidates(b, imuHeights(b), o).empty());
  // Down the stairs.
  Motion down = m;
  down.rise = -0.16;
  const auto e = verticalOf(down, 10.0, 0.02, 0.0, 4);
  c = au::findStairCandidates(e, imuHeights(e), o);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].direction, "down");
}

TEST(Detectors, CurbNeedsAnEdgeThenACrossing) {
  Motion m;
  m.steps = 1;
  m.rise = -0.13;
  m.t0 = 5.0;
  m.T = 0.8;
  const auto a = verticalOf(m, 9.0, 0.02, 0.0, 5);
  std::vector<au::StepObservation> obs;
  for (double t = 2.0; t < 4.6; t += 0.1) obs.push_back({t, -0.13, 0.5 + 0.4 * (4.6 - t)});
  au::CurbOptions o;
  auto c = au::findCurbCandidates(obs, a, imuHeights(a), o);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].type, "curb");
  EXPECT_EQ(c[0].direction, "down");
  EXPECT_GT(c[0].t_start, 4.5);
  EXPECT_LT(c[0].t_end, 6.6);
  // Seen but not crossed (the walker turned away).
  Motion none = m;
  none.rise = 0.0;
  const auto b = verticalOf(none, 9.0, 0.02, 0.0, 6);
  EXPECT_TRUE(au::findCurbCandidates(obs, b, imuHeights(b), o).empty());
  // Crossed the other way than the edge says: not this edge.
  for (auto& s : obs) s.step_m = 0.13;
  EXPECT_TRUE(au::findCurbCandidates(obs, a, imuHeights(a), o).empty());
  // Too few frames.
  obs.resize(2);
  EXPECT_TRUE(au::findCurbCandidates(obs, a, imuHeights(a), o).empty());
  // Merged into a stair traversal at the same time.
  au::Candidate s;
  s.type = "stairs";
  s.t_start = 4.0;
  s.t_end = 7.0;
  const auto merged = au::mergeCandidates({s}, c);
  ASSERT_EQ(merged.size(), 1u);
  EXPECT_TRUE(merged[0].evidence.contains("depth_edges"));
  EXPECT_EQ(merged[0].index, 1);
}

TEST(Trajectory, TumFileAndRecoverPrefix) {
  char dir[] = "/tmp/audit_test.XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  const std::string d = dir;
  {
    std::ofstream f(d + "/rec.tum");
    f << "# comment\n1.0 0 0 0.40 0 0 0 1\n1.4 1 0 0.50 0 0 0 1\n";
    std::ofstream g(d + "/run.seg0.tum");
    g << "# uni_recover\n10.0 0 0 1.0 0 0 0 1\n10.4 0 0 2.0 0 0 0 1\n";
    std::ofstream h(d + "/run.seg2.tum");
    h << "20.0 0 0 3.0 0 0 0 1\n20.4 0 0 4.0 0 0 0 1\n";
    std::ofstream bad(d + "/bad.tum");
    bad << "1.0 2.0\n";
  }
  au::HeightSeries s;
  std::vector<std::string> files;
  ASSERT_TRUE(au::loadTrajectoryHeights(d + "/rec.tum", &s, &files).isOk());
  ASSERT_EQ(s.t.size(), 2u);
  EXPECT_DOUBLE_EQ(s.z[1], 0.5);
  std::vector<double> z;
  ASSERT_TRUE(s.sample({1.2}, &z));
  EXPECT_NEAR(z[0], 0.45, 1e-12);
  EXPECT_FALSE(s.sample({2.5}, &z));
  ASSERT_TRUE(au::loadTrajectoryHeights(d + "/run", &s, &files).isOk());
  EXPECT_EQ(files.size(), 2u);
  EXPECT_EQ(s.t.size(), 4u);
  EXPECT_FALSE(s.sample({15.0}, &z));  // a gap between segments
  EXPECT_FALSE(au::loadTrajectoryHeights(d + "/bad.tum", &s, &files).isOk());
  EXPECT_FALSE(au::loadTrajectoryHeights(d + "/none", &s, &files).isOk());
}

TEST(Options, ValidateListsProblems) {
  au::AuditOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.stairs.min_height_m = -1;
  o.curbs.min_step_m = 0.5;
  o.height_source = au::HeightSource::kTrajectory;
  const au::Status s = o.validate();
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message.find("min height"), std::string::npos);
  EXPECT_NE(s.message.find("min step"), std::string::npos);
  EXPECT_NE(s.message.find("trajectory"), std::string::npos);
}

TEST(Files, ReportFilesAndDefaultPrefix) {
  EXPECT_EQ(au::defaultOutputPrefix("/d/rec.mcap"), "/d/rec");
  EXPECT_EQ(au::defaultOutputPrefix("rec"), "rec");
  EXPECT_EQ(au::defaultOutputPrefix(".mcap"), ".mcap");
  au::AuditOptions o;
  au::AuditReport r;
  r.recording = "rec.mcap";
  r.height_source = "imu";
  au::Candidate c;
  c.index = 1;
  c.type = "curb";
  c.direction = "up";
  c.t_key = 3.5;
  r.candidates.push_back(c);
  const std::string prefix = ::testing::TempDir() + "/audit_files_" + std::to_string(::getpid());
  std::string json_text;
  ASSERT_TRUE(au::writeAuditFiles(prefix, o, r, &json_text).isOk());
  auto read = [](const std::string& path) {
    std::ifstream f(path);
    return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  };
  EXPECT_EQ(read(prefix + ".audit.json"), r.toJson(o).dump(1) + "\n");
  EXPECT_EQ(json_text, read(prefix + ".audit.json"));
  EXPECT_EQ(read(prefix + ".audit.md"), r.toMarkdown());
  EXPECT_NE(json_text.find("curb"), std::string::npos);
  std::remove((prefix + ".audit.json").c_str());
  std::remove((prefix + ".audit.md").c_str());
  // Unwritable: kIoError; a recording that does not exist: its status, and no report files.
  EXPECT_EQ(au::writeAuditFiles(prefix + "_none/x", o, r).code, au::StatusCode::kIoError);
  au::AuditFilesResult f = au::auditToFiles(prefix + "_missing.mcap", prefix, o, &r);
  EXPECT_EQ(f.status.code, au::StatusCode::kIoError);
  EXPECT_FALSE(f.output_failed);  // the input's fault
  EXPECT_FALSE(std::ifstream(prefix + ".audit.json").good());
  o.thumbnails_dir = prefix + "_none/thumbs";  // its parent does not exist
  f = au::auditToFiles(prefix + "_missing.mcap", prefix, o, &r);
  EXPECT_EQ(f.status.code, au::StatusCode::kIoError);
  EXPECT_TRUE(f.output_failed);
}
