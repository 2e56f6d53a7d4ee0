// The street from a pose (uni_nav/synth/view.h): the pixels of uni_synth's recording for the same pose (JPEG bytes
// and decoded pixels), and the camera following the simulated chair (a turn shifts the image by fx tan(turn), driving
// at a facade shortens its depth by the distance driven).
#include <gtest/gtest.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "uni_nav/chair_simulator.h"
#include "uni_nav/recording/profile.h"
#include "uni_nav/recording/reader.h"
#include "uni_nav/synth/recording.h"
#include "uni_nav/synth/render.h"
#include "uni_nav/synth/route.h"
#include "uni_nav/synth/street_terrain.h"
#include "uni_nav/synth/view.h"
#include "uni_nav/synth/view_job.h"

namespace uni_nav {
namespace synth {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(StreetView, RendersTheRecordingsPixelsForTheSamePose) {
  // A short recording (4 s: walking from 1 s on) at a reduced size, cast at half size and resized, as the default.
  SynthOptions o;
  o.seed = 1;
  o.duration_s = 4.0;
  o.width = 320;
  o.height = 180;
  o.fps = 5.0;
  o.render_scale = 0.5;
  o.write_tum = false;
  o.out_path = ::testing::TempDir() + "/" + std::to_string(::getpid()) + "_view.mcap";
  ASSERT_TRUE(writeRecording(o).isOk());
  recording::RecordingReader reader;
  ASSERT_TRUE(reader.open(o.out_path, recording::defaultProfile()).isOk());
  std::vector<std::pair<double, std::vector<uint8_t>>> frames;
  recording::ReadOptions ro;
  ro.streams = {recording::Stream::kRgb};
  ASSERT_TRUE(reader
                  .read(ro,
                        [&](const recording::Sample& s) {
                          frames.emplace_back((s.log_time - kClockStartNs) * 1e-9, s.rgb()->data);
                          return true;
                        })
                  .isOk());
  std::remove(o.out_path.c_str());
  ASSERT_EQ(frames.size(), 20u);

  const StreetScene scene(o.seed, o.duration_s * 1.35 + 60.0);
  RouteOptions rto;
  rto.camera_height_m = o.camera_height_m;
  rto.duration_s = o.duration_s;
  const Route route(scene, o.seed, rto);
  ViewOptions vo;
  vo.seed = o.seed;
  vo.width = o.width;
  vo.height = o.height;
  vo.render_scale = o.render_scale;
  vo.jpeg_quality = o.jpeg_quality;
  StreetView view(vo);  // its own street, laid out to 500 m
  const Intrinsics K = rgbIntrinsics(o);
  EXPECT_EQ(view.intrinsics().fx, K.fx);
  EXPECT_EQ(view.intrinsics().cx, K.cx);
  int compared = 0;
  for (size_t k : {size_t{0}, size_t{9}, size_t{19}}) {  // standing, walking, walking
    cv::Mat bgr;
    view.render(route.pose(frames[k].first), &bgr);
    std::vector<uint8_t> jpeg;
    ASSERT_TRUE(view.encodeJpeg(bgr, &jpeg));
    EXPECT_EQ(jpeg, frames[k].second) << "frame " << k << ": the JPEG bytes differ";
    const cv::Mat recorded = cv::imdecode(frames[k].second, cv::IMREAD_COLOR);
    const cv::Mat rendered = cv::imdecode(jpeg, cv::IMREAD_COLOR);
    ASSERT_EQ(recorded.size(), rendered.size());
    EXPECT_EQ(cv::norm(recorded, rendered, cv::NORM_INF), 0.0) << "frame " << k;
    ++compared;
  }
  EXPECT_EQ(compared, 3);
  // And a pose the route never had renders something else.
  cv::Mat a, b;
  view.render(route.pose(frames[19].first), &a);
  view.render(cameraPose(basePose(20.0, 0.0, 0.0, 0, 0, 0), CameraMount()), &b);
  EXPECT_GT(cv::norm(a, b, cv::NORM_L1), 0.0);
}

TEST(StreetView, CameraPoseIsTheMountOnTheBase) {
  CameraMount m;  // 0.45 ahead, 0.80 up, level
  m.pitch = 0.1;
  const Eigen::Isometry3d T = cameraPose(basePose(3.0, 2.0, -0.1, 0.0, 0.0, kPi / 2), m);
  // Base facing +y: the camera is 0.45 m along +y, 0.80 m up; its optical axis (z) points along +y, tilted down.
  EXPECT_NEAR((T.translation() - Eigen::Vector3d(3.0, 2.45, 0.70)).norm(), 0.0, 1e-12);
  const Eigen::Vector3d axis = T.linear().col(2), right = T.linear().col(0), down = T.linear().col(1);
  EXPECT_NEAR((axis - Eigen::Vector3d(0.0, std::cos(0.1), -std::sin(0.1))).norm(), 0.0, 1e-12);
  EXPECT_NEAR((right - Eigen::Vector3d(1.0, 0.0, 0.0)).norm(), 0.0, 1e-12);  // x right of the heading (+y): +x
  EXPECT_GT(-down.z(), 0.99);
}

// The camera on the simulated chair: the chair's state -> base pose -> camera pose -> image.
Eigen::Isometry3d cameraOn(const ChairState& s, const CameraMount& m = CameraMount()) {
  return cameraPose(basePose(s.x, s.y, s.z, s.roll, s.pitch, s.yaw), m);
}

ChairState driveFor(ChairSimulator& sim, double& t, double seconds, double v, double w) {
  for (int i = 0; i < static_cast<int>(std::lround(seconds * 100.0)); ++i) {
    if (i % 5 == 0) sim.command(t, v, w);
    t += 0.01;
    sim.update(t);
  }
  for (int i = 0; i < 200; ++i) {  // come to rest
    t += 0.01;
    sim.command(t, 0.0, 0.0);
  }
  return sim.update(t);
}

TEST(StreetView, TurningTheChairShiftsTheView) {
  ViewOptions vo;  // 640x360, the sim camera's default
  StreetView view(vo);
  const StreetTerrain terrain(view.scene());
  ChairSimulator sim(ChairSimulatorOptions{}, 20.0, 0.0, 0.0);
  sim.setTerrain(&terrain);
  double t = 0.0;
  sim.update(t);
  cv::Mat before, after;
  view.render(cameraOn(sim.state()), &before);
  const ChairState s = driveFor(sim, t, 0.15, 0.0, 0.3);  // turn left on the spot, a few degrees
  ASSERT_FALSE(sim.event());
  ASSERT_GT(s.yaw, 0.02);
  ASSERT_LT(s.yaw, 0.08);
  view.render(cameraOn(s), &after);
  // The far street (the upper half's central 200 columns: facades tens of metres away down the street) moves right
  // by fx tan(yaw): the camera turned left (near the centre the rotation's homography is a shift within a pixel, and
  // the camera's 0.45 m lever adds a parallax of under a pixel at that distance).
  const int cx = static_cast<int>(std::lround(view.intrinsics().cx));
  const cv::Rect top(cx - 100, 0, 200, before.rows / 2);
  cv::Mat g0, g1;
  cv::cvtColor(before(top), g0, cv::COLOR_BGR2GRAY);
  cv::cvtColor(after(top), g1, cv::COLOR_BGR2GRAY);
  g0.convertTo(g0, CV_64F);
  g1.convertTo(g1, CV_64F);
  const cv::Point2d shift = cv::phaseCorrelate(g0, g1);
  const double expected = view.intrinsics().fx * std::tan(s.yaw);
  EXPECT_NEAR(shift.x, expected, 1.5) << "yaw " << s.yaw;
  EXPECT_NEAR(shift.y, 0.0, 1.0);
}

TEST(StreetView, DrivingAtAFacadeShortensItsDepth) {
  ViewOptions vo;
  StreetView view(vo);
  const StreetTerrain terrain(view.scene());
  ChairSimulator sim(ChairSimulatorOptions{}, 15.0, -1.0, kPi / 2);  // facing the facade (y = 2.5)
  sim.setTerrain(&terrain);
  double t = 0.0;
  sim.update(t);
  FrameScene frame;
  RayCaster caster;
  auto centreDepth = [&](const ChairState& s) {
    const Eigen::Isometry3d T = cameraOn(s);
    view.scene().frame(T.translation(), kRenderRadius, &frame);
    cv::Mat depth, incidence;
    const Intrinsics& K = view.intrinsics();
    renderDepth(frame, T, K, &depth, &incidence, &caster);
    const int row = static_cast<int>(std::lround(K.cy)), col = static_cast<int>(std::lround(K.cx));
    return static_cast<double>(depth.at<float>(row, col));
  };
  const double d0 = centreDepth(sim.state());
  EXPECT_NEAR(d0, 2.5 - (-1.0 + 0.45), 0.01);
  const ChairState s = driveFor(sim, t, 2.0, 0.3, 0.0);
  ASSERT_FALSE(sim.event());
  const double moved = s.y - (-1.0);
  ASSERT_GT(moved, 0.4);
  EXPECT_NEAR(centreDepth(s), d0 - moved, 0.01);
}

// uni_sim_view's work (view_job.h): the image file holds the view StreetView renders from the camera on the base.
TEST(ViewJob, WritesTheViewFromTheBaseOnTheStreet) {
  ViewJob job;
  job.view.width = 160;
  job.view.height = 90;
  job.x = 20.0;
  job.y = -1.0;
  job.yaw = 0.3;
  ASSERT_TRUE(parseCameraMount("rollator", &job.mount));
  EXPECT_DOUBLE_EQ(job.mount.z, 0.40);
  EXPECT_DOUBLE_EQ(job.mount.pitch, 0.14);
  const std::string dir = ::testing::TempDir() + "/view_job_" + std::to_string(::getpid());
  const std::string png = dir + ".png", jpg = dir + ".jpg";
  ASSERT_TRUE(writeViewImage(job, png).isOk());
  ASSERT_TRUE(writeViewImage(job, jpg).isOk());
  ViewOptions vo = job.view;
  vo.street_length = std::max(vo.street_length, job.x + 100.0);
  StreetView view(vo);
  const StreetTerrain terrain(view.scene());
  const Eigen::Isometry3d T = cameraOnStreet(terrain, job.mount, job.x, job.y, job.yaw);
  EXPECT_NEAR(T.translation().z(), terrain.at(job.x, job.y).z + 0.40, 0.05);
  cv::Mat expected;
  view.render(T, &expected);
  const cv::Mat got = cv::imread(png, cv::IMREAD_COLOR);
  ASSERT_EQ(got.size(), expected.size());
  EXPECT_EQ(cv::norm(got, expected, cv::NORM_INF), 0.0);  // PNG: lossless
  const cv::Mat got_jpg = cv::imread(jpg, cv::IMREAD_COLOR);
  ASSERT_EQ(got_jpg.size(), expected.size());
  EXPECT_LT(cv::norm(got_jpg, expected, cv::NORM_L1) / expected.total(), 12.0);  // JPEG q85 of the same image
  std::remove(png.c_str());
  std::remove(jpg.c_str());
  // Another pose gives another image; a folder that does not exist: kIoError and no .partial.
  job.yaw = 1.5;
  ASSERT_TRUE(writeViewImage(job, png).isOk());
  EXPECT_GT(cv::norm(cv::imread(png, cv::IMREAD_COLOR), expected, cv::NORM_L1), 0.0);
  std::remove(png.c_str());
  EXPECT_EQ(writeViewImage(job, dir + "_none/x.png").code, mcap::StatusCode::kIoError);
  EXPECT_FALSE(std::ifstream(dir + "_none/x.png.partial").good());
  job.view.jpeg_quality = 0;
  EXPECT_EQ(writeViewImage(job, png).code, mcap::StatusCode::kInvalidArgument);
}

TEST(ViewJob, BenchTimesEveryFrameAndParsesItsArguments) {
  ViewJob job;
  job.view.width = 96;
  job.view.height = 54;
  ViewBench b;
  ASSERT_TRUE(benchView(job, 3, &b).isOk());
  EXPECT_EQ(b.render_ms.size(), 3u);
  EXPECT_EQ(b.encode_ms.size(), 3u);
  EXPECT_EQ(b.cpu_ms.size(), 3u);
  for (double ms : b.render_ms) EXPECT_GT(ms, 0.0);
  EXPECT_EQ(b.K.width, 96);
  EXPECT_EQ(b.K_render.width, renderIntrinsics(b.K, 0.5).width);
  EXPECT_EQ(benchView(job, 0, &b).code, mcap::StatusCode::kInvalidArgument);
  std::vector<double> v;
  EXPECT_TRUE(parseNumbers("1,-2.5,3e-1", 3, &v));
  EXPECT_EQ(v, (std::vector<double>{1.0, -2.5, 0.3}));
  for (const char* bad : {"1,2", "1,2,3,4", "1,,3", "1,2,x", "1,2,inf", ""}) EXPECT_FALSE(parseNumbers(bad, 3, &v)) << bad;
  CameraMount m;
  ASSERT_TRUE(parseCameraMount("0.1,0.2,0.3,0.4,0.5,0.6", &m));
  EXPECT_DOUBLE_EQ(m.yaw, 0.6);
  ASSERT_TRUE(parseCameraMount("wheelchair", &m));
  EXPECT_DOUBLE_EQ(m.z, 0.80);
  EXPECT_FALSE(parseCameraMount("scooter", &m));
}

}  // namespace
}  // namespace synth
}  // namespace uni_nav
