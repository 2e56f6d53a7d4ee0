// uni_synth: determinism, and the recording against its own ground truth (read back through the MCAP library, the
// way a user of the recording would): IMU against the trajectory's derivatives, depth against ray distances, stops,
// VIO drift and failure, intrinsics against a rendered crosswalk corner, clock and topics.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "uni_nav/mcap/decode.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/typed.h"
#include "uni_nav/synth/recording.h"
#include "uni_nav/synth/render.h"
#include "uni_nav/synth/route.h"
#include "uni_nav/synth/scene.h"
#include "uni_nav/synth/sensors.h"

namespace uni_nav {
namespace synth {
namespace {

using json = nlohmann::json;

std::string tempPath(const std::string& name) {
  return ::testing::TempDir() + "/" + std::to_string(::getpid()) + "_" + name;
}

std::string readText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

uint64_t stampNs(const mcap::Time& t) { return static_cast<uint64_t>(t.sec) * 1000000000ull + t.nsec; }

// --- Reading a recording back -------------------------------------------------------------------------------------------

struct GtPose {
  uint64_t ns;
  Eigen::Vector3d p;
  Eigen::Quaterniond q;
};

std::vector<GtPose> parseTum(const std::string& text) {
  std::vector<GtPose> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string t;
    GtPose g;
    double x, y, z, qx, qy, qz, qw;
    ls >> t >> x >> y >> z >> qx >> qy >> qz >> qw;
    const size_t dot = t.find('.');
    g.ns = std::stoull(t.substr(0, dot)) * 1000000000ull + std::stoull(t.substr(dot + 1));
    g.p = Eigen::Vector3d(x, y, z);
    g.q = Eigen::Quaterniond(qw, qx, qy, qz).normalized();
    out.push_back(g);
  }
  return out;
}

class RecordingFile {
 public:
  explicit RecordingFile(const std::string& path) {
    EXPECT_TRUE(mcap::FileSource::open(path, &source_).isOk()) << path;
    EXPECT_TRUE(reader_.open(*source_).isOk());
  }
  const mcap::Summary& summary() const { return reader_.summary(); }

  std::string attachment(const std::string& name) {
    for (const mcap::AttachmentIndex& ai : summary().attachment_indexes) {
      if (ai.name != name) continue;
      mcap::Attachment a;
      EXPECT_TRUE(reader_.readAttachment(ai, &a).isOk());
      return std::string(a.data.begin(), a.data.end());
    }
    ADD_FAILURE() << "no attachment " << name;
    return "";
  }
  mcap::KeyValueMap metadata(const std::string& name) {
    for (const mcap::MetadataIndex& mi : summary().metadata_indexes) {
      if (mi.name != name) continue;
      mcap::Metadata m;
      EXPECT_TRUE(reader_.readMetadata(mi, &m).isOk());
      return m.metadata;
    }
    ADD_FAILURE() << "no metadata " << name;
    return {};
  }
  /// Decoded messages of some topics in log-time order.
  void forEach(const std::set<std::string>& topics,
               const std::function<void(const mcap::Message&, const std::string& topic, const mcap::Value&)>& f) {
    std::map<uint16_t, std::unique_ptr<mcap::MessageDecoder>> decoders;
    mcap::ReadMessageOptions o;
    o.topics = topics;
    const mcap::Status st =
        reader_.readMessages(o, [&](const mcap::Message& m, const mcap::Channel& c, const mcap::Schema* s) {
          auto& d = decoders[c.id];
          if (!d) {
            const mcap::Status ds = mcap::makeDecoder(s, c, &d);
            EXPECT_TRUE(ds.isOk()) << ds.message;
            if (!ds) return false;
          }
          mcap::Value v;
          const mcap::Status ds = d->decode(m.data, m.data_size, &v);
          EXPECT_TRUE(ds.isOk()) << c.topic << ": " << ds.message;
          if (!ds) return false;
          f(m, c.topic, v);
          return true;
        });
    EXPECT_TRUE(st.isOk()) << st.message;
  }

 private:
  std::unique_ptr<mcap::FileSource> source_;
  mcap::IndexedReader reader_;
};

// --- Determinism ---------------------------------------------------------------------------------------------------------

TEST(SynthTest, SameSeedSameBytesOtherSeedOtherBytes) {
  SynthOptions o;
  o.seed = 7;
  o.duration_s = 1.5;
  o.width = 96;
  o.height = 54;
  o.fps = 10;
  o.audio = true;
  o.pedestrians = true;
  o.out_path = tempPath("det_a.mcap");
  ASSERT_TRUE(writeRecording(o).isOk());
  o.out_path = tempPath("det_b.mcap");
  ASSERT_TRUE(writeRecording(o).isOk());
  o.seed = 8;
  o.out_path = tempPath("det_c.mcap");
  ASSERT_TRUE(writeRecording(o).isOk());
  const std::string a = readText(tempPath("det_a.mcap")), b = readText(tempPath("det_b.mcap"));
  const std::string c = readText(tempPath("det_c.mcap"));
  ASSERT_GT(a.size(), 10000u);
  EXPECT_TRUE(a == b) << "same seed, different bytes";
  EXPECT_FALSE(a == c) << "different seeds, same bytes";
  EXPECT_EQ(readText(tempPath("det_a.tum")), readText(tempPath("det_b.tum")));
  EXPECT_NE(readText(tempPath("det_a.tum")), readText(tempPath("det_c.tum")));
  // Audio (--audio): 100 ms packets of 16 kHz mono pcm-s16, not silent.
  RecordingFile file(tempPath("det_a.mcap"));
  int packets = 0;
  double energy = 0;
  file.forEach({"/audio"}, [&](const mcap::Message& m, const std::string&, const mcap::Value& v) {
    mcap::RawAudio a;
    ASSERT_TRUE(mcap::fromValue(v, &a).isOk());
    EXPECT_EQ(a.format, "pcm-s16");
    EXPECT_EQ(a.sample_rate, 16000u);
    EXPECT_EQ(a.number_of_channels, 1u);
    EXPECT_EQ(a.data.size(), 3200u);
    EXPECT_EQ(stampNs(a.stamp), m.log_time);
    for (size_t i = 0; i + 1 < a.data.size(); i += 2) {
      const int16_t x = static_cast<int16_t>(a.data[i] | (a.data[i + 1] << 8));
      energy += static_cast<double>(x) * x;
    }
    ++packets;
  });
  EXPECT_EQ(packets, 15);
  EXPECT_GT(energy / (packets * 1600.0), 100.0 * 100.0);  // RMS above ~-50 dBFS
  // Written under a temporary name, renamed when complete: nothing partial is left.
  EXPECT_NE(::access((tempPath("det_a.mcap") + ".partial").c_str(), F_OK), 0);
  EXPECT_NE(::access((tempPath("det_a.tum") + ".partial").c_str(), F_OK), 0);
}

TEST(SynthTest, OptionsAreValidated) {
  SynthOptions o;
  o.out_path = tempPath("x.mcap");
  EXPECT_TRUE(o.validate().isOk());
  o.duration_s = 0;
  EXPECT_FALSE(o.validate().isOk());
  o.duration_s = 10;
  o.fps = 0.5;
  EXPECT_FALSE(o.validate().isOk());
  o.fps = 30;
  o.camera_height_m = 5;
  EXPECT_FALSE(o.validate().isOk());
  o.camera_height_m = 0.8;
  o.out_path.clear();
  EXPECT_FALSE(o.validate().isOk());
  EXPECT_EQ(tumPathFor("/a/b/rec.mcap"), "/a/b/rec.tum");
  EXPECT_EQ(tumPathFor("rec"), "rec.tum");
}

TEST(SynthTest, IntrinsicsAndCameraHeight) {
  SynthOptions o;
  o.seed = 3;
  const Intrinsics k = rgbIntrinsics(o);
  EXPECT_NEAR(k.fx, 910.0, 15.0);
  EXPECT_EQ(k.fx, k.fy);
  EXPECT_NEAR(k.cx, 639.5, 4.01);
  EXPECT_NEAR(k.cy, 359.5, 4.01);
  const Intrinsics d = depthIntrinsics(k);
  EXPECT_EQ(d.width, 256);
  EXPECT_EQ(d.height, 192);
  EXPECT_NEAR(d.fx, 0.2 * k.fx, 1e-9);
  EXPECT_NEAR(d.cx, 0.2 * (k.cx + 0.5) - 0.5, 1e-9);
  EXPECT_NEAR(d.cy, 0.2 * (k.cy + 120.0 + 0.5) - 0.5, 1e-9);  // 16:9 crop of the 4:3 sensor
  // A point projects to the same direction in both cameras.
  const Eigen::Vector3d p(0.3, -0.2, 2.0);
  const Eigen::Vector2d pr = k.project(p), pd = d.project(p);
  EXPECT_NEAR((pd.x() + 0.5) / 0.2 - 0.5, pr.x(), 1e-6);
  EXPECT_NEAR((pd.y() + 0.5) / 0.2 - 0.5 - 120.0, pr.y(), 1e-6);
  // Smaller images: same field of view.
  o.width = 640;
  o.height = 360;
  EXPECT_NEAR(rgbIntrinsics(o).fx, 0.5 * k.fx, 1e-9);
  // The wheelchair camera.
  StreetScene scene(3, 100);
  RouteOptions ro;
  ro.camera_height_m = 0.8;
  Route route(scene, 3, ro);
  EXPECT_DOUBLE_EQ(route.position(0).z(), 0.8);
  EXPECT_DOUBLE_EQ(route.position(0).x(), 0.0);
  EXPECT_DOUBLE_EQ(route.position(0).y(), 0.0);
}

TEST(SynthTest, RouteIsScriptedForAnHour) {
  for (uint64_t seed : {1, 2, 3}) {
    const StreetScene scene(seed, 3600 * 1.35 + 60.0);
    RouteOptions ro;
    ro.duration_s = 3600.0;
    const Route route(scene, seed, ro);
    EXPECT_LT(route.distance(3600.0), route.length() - 50.0) << "seed " << seed;
    int waits = 0;
    for (const Stop& s : route.stops()) waits += s.reason == "crossing_wait";
    EXPECT_GT(waits, 10);
    // Every crossing on the walker's lane, between the ramps; speeds of a walk.
    for (double t = 0.0; t < 3600.0; t += 0.1) {
      const Eigen::Vector3d p = route.position(t);
      const Block& b = scene.blockAt(p.x());
      if (p.x() > b.x_end && p.x() < b.x_end + b.cross_width) {
        ASSERT_NEAR(p.y(), 0.0, 0.01) << "seed " << seed << " t " << t;
        ASSERT_NEAR(p.z(), scene.layout().road_z() + 0.4, 0.01) << "seed " << seed << " t " << t;
      }
      ASSERT_LE(route.speed(t), 1.31);
    }
  }
}

TEST(SynthTest, RayCasterAgreesWithBruteForceAndGeometry) {
  StreetScene scene(5, 200);
  Route route(scene, 5, RouteOptions{});
  FrameScene fs;
  const Eigen::Isometry3d pose = route.pose(4.0);
  scene.frame(pose.translation(), 260, &fs);
  Intrinsics k;
  k.width = 128;
  k.height = 96;
  k.fx = k.fy = 91;
  k.cx = 63.5;
  k.cy = 47.5;
  RayCaster rc;
  rc.setup(fs, pose, k);
  int hits = 0;
  for (int v = 0; v < k.height; v += 3) {
    for (int u = 0; u < k.width; u += 3) {
      const Hit a = rc.castPixel(u, v);
      const Hit b = castRay(fs, pose.translation(), rc.direction(u, v));
      ASSERT_EQ(a.hit(), b.hit()) << u << "," << v;
      if (!a.hit()) continue;
      ++hits;
      EXPECT_NEAR(a.t, b.t, 1e-9 * std::max(1.0, b.t)) << u << "," << v;
    }
  }
  EXPECT_GT(hits, 500);
  // Straight down from the camera: the sidewalk surface, camera height below.
  const Hit down = castRay(fs, pose.translation(), Eigen::Vector3d(0, 0, -1));
  EXPECT_NEAR(down.t, pose.translation().z() - scene.groundHeight(pose.translation().x(), pose.translation().y()),
              1e-9);
  EXPECT_EQ(fs.primitives[down.primitive].material, Material::kSidewalk);
}

// --- One recording, read back ----------------------------------------------------------------------------------------

class SynthRecordingTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    SynthOptions o;
    o.seed = 11;
    o.duration_s = 50.0;
    o.width = 160;
    o.height = 90;
    o.render_scale = 1.0;
    o.out_path = tempPath("main.mcap");
    path_ = new std::string(o.out_path);
    status_ = new mcap::Status(writeRecording(o));
  }
  static void TearDownTestSuite() {
    delete path_;
    delete status_;
  }
  void SetUp() override {
    ASSERT_TRUE(status_->isOk()) << status_->message;
    file_ = std::make_unique<RecordingFile>(*path_);
    scene_ = json::parse(file_->attachment("scene.json"));
    tum_text_ = file_->attachment("ground_truth.tum");
    gt_ = parseTum(tum_text_);
    for (size_t i = 0; i < gt_.size(); ++i) gt_index_[gt_[i].ns] = i;
  }
  double relS(uint64_t ns) const { return (ns - kClockStartNs) * 1e-9; }

  static std::string* path_;
  static mcap::Status* status_;
  std::unique_ptr<RecordingFile> file_;
  json scene_;
  std::string tum_text_;
  std::vector<GtPose> gt_;
  std::map<uint64_t, size_t> gt_index_;
};
std::string* SynthRecordingTest::path_ = nullptr;
mcap::Status* SynthRecordingTest::status_ = nullptr;

TEST_F(SynthRecordingTest, TopicsClockMetadataAndGroundTruthFiles) {
  std::map<std::string, std::pair<std::string, std::string>> want = {
      {"/camera/rgb/compressed", {"foxglove.CompressedImage", "protobuf"}},
      {"/camera/rgb/calibration", {"foxglove.CameraCalibration", "protobuf"}},
      {"/camera/depth/image", {"foxglove.RawImage", "protobuf"}},
      {"/camera/depth/calibration", {"foxglove.CameraCalibration", "protobuf"}},
      {"/camera/depth/confidence", {"foxglove.RawImage", "protobuf"}},
      {"/arkit/pose", {"foxglove.PoseInFrame", "protobuf"}},
      {"/imu", {"sensor_msgs/Imu", "ros1"}},
      {"/gps", {"foxglove.LocationFix", "protobuf"}}};
  std::map<std::string, uint16_t> ids;
  for (const auto& [id, c] : file_->summary().channels) {
    ASSERT_TRUE(want.count(c.topic)) << "unexpected topic " << c.topic;
    EXPECT_EQ(c.message_encoding, want[c.topic].second) << c.topic;
    EXPECT_EQ(file_->summary().schemas.at(c.schema_id).name, want[c.topic].first) << c.topic;
    ids[c.topic] = id;
  }
  EXPECT_EQ(ids.size(), want.size());
  const auto& counts = file_->summary().statistics.channel_message_counts;
  EXPECT_EQ(counts.at(ids["/camera/rgb/compressed"]), 1500u);
  EXPECT_EQ(counts.at(ids["/camera/depth/image"]), 1500u);
  EXPECT_EQ(counts.at(ids["/camera/depth/confidence"]), 1500u);
  EXPECT_EQ(counts.at(ids["/arkit/pose"]), 1500u);
  EXPECT_EQ(counts.at(ids["/imu"]), 5000u);
  EXPECT_EQ(counts.at(ids["/gps"]), 50u);
  EXPECT_EQ(counts.at(ids["/camera/rgb/calibration"]), 5u);  // at 0, 10, 20, 30, 40 s
  EXPECT_EQ(file_->summary().statistics.message_start_time, kClockStartNs);

  const mcap::KeyValueMap rec = file_->metadata("recording");
  EXPECT_EQ(rec.at("device"), "synthetic");
  EXPECT_EQ(rec.at("app"), std::string("uni_synth ") + kSynthVersion);
  EXPECT_EQ(rec.at("seed"), "11");
  EXPECT_EQ(rec.at("profile"), "default");
  EXPECT_EQ(rec.at("start_unix_time_ns"), std::to_string(kStartUnixTimeNs));

  // The TUM beside the file is the attachment; one pose per camera frame.
  EXPECT_EQ(readText(tumPathFor(*path_)), tum_text_);
  ASSERT_EQ(gt_.size(), 1500u);
  EXPECT_EQ(gt_[0].ns, kClockStartNs);
  EXPECT_NEAR(gt_[0].p.norm() - gt_[0].p.z(), 0.0, 1e-12);  // origin below the camera at the start
  EXPECT_DOUBLE_EQ(gt_[0].p.z(), 0.4);

  // log_time == publish_time == the stamp, file order = time order.
  uint64_t last = 0, n = 0;
  file_->forEach({}, [&](const mcap::Message& m, const std::string& topic, const mcap::Value& v) {
    EXPECT_EQ(m.log_time, m.publish_time);
    EXPECT_GE(m.log_time, last);
    last = m.log_time;
    ++n;
    mcap::Time t;
    const mcap::Value* ts = v.get("timestamp");
    if (topic == "/imu") ts = v.get("header") ? v.get("header")->get("stamp") : nullptr;
    ASSERT_NE(ts, nullptr) << topic;
    ASSERT_TRUE(mcap::fromValue(*ts, &t).isOk()) << topic;
    EXPECT_EQ(stampNs(t), m.log_time) << topic;
  });
  EXPECT_EQ(n, file_->summary().statistics.message_count);
  std::vector<uint64_t> file_order;
  struct V : mcap::StreamVisitor {
    std::vector<uint64_t>* out;
    void onMessage(const mcap::Message& m, const mcap::RecordInfo&) override { out->push_back(m.log_time); }
  } visitor;
  visitor.out = &file_order;
  std::unique_ptr<mcap::FileSource> src;
  ASSERT_TRUE(mcap::FileSource::open(*path_, &src).isOk());
  ASSERT_TRUE(mcap::readStream(*src, visitor).status.isOk());
  EXPECT_TRUE(std::is_sorted(file_order.begin(), file_order.end()));

  EXPECT_EQ(scene_["seed"], 11);
  EXPECT_EQ(scene_["clock"]["start_ns"], kClockStartNs);
}

TEST_F(SynthRecordingTest, ImuAgreesWithTheTrajectory) {
  const json& ij = scene_["imu"];
  const Eigen::Vector3d ba(ij["accel_bias_mps2"][0], ij["accel_bias_mps2"][1], ij["accel_bias_mps2"][2]);
  const Eigen::Vector3d bg(ij["gyro_bias_radps"][0], ij["gyro_bias_radps"][1], ij["gyro_bias_radps"][2]);
  const double g = ij["gravity_mps2"];
  const double sa = ij["accel_noise_std_mps2"], sg = ij["gyro_noise_std_radps"];
  const Eigen::Matrix3d o_from_a = Eigen::Vector3d(1, -1, -1).asDiagonal();
  Eigen::Vector3d sum_ra = Eigen::Vector3d::Zero(), sum_rg = Eigen::Vector3d::Zero();
  Eigen::Vector3d sq_ra = Eigen::Vector3d::Zero(), sq_rg = Eigen::Vector3d::Zero();
  double max_ra = 0, max_rg = 0, max_accel = 0;
  int n = 0;
  file_->forEach({"/imu"}, [&](const mcap::Message& m, const std::string&, const mcap::Value& v) {
    mcap::Imu imu;
    ASSERT_TRUE(mcap::fromValue(v, &imu).isOk());
    EXPECT_EQ(imu.frame_id, "imu");
    auto it = gt_index_.find(m.log_time);
    if (it == gt_index_.end() || it->second == 0 || it->second + 1 >= gt_.size()) return;
    const GtPose &a = gt_[it->second - 1], &b = gt_[it->second], &c = gt_[it->second + 1];
    // Second difference of the ground truth (uneven steps) and the rotation rate from its neighbours.
    const double h1 = (b.ns - a.ns) * 1e-9, h2 = (c.ns - b.ns) * 1e-9;
    const Eigen::Vector3d acc = 2.0 * ((c.p - b.p) / h2 - (b.p - a.p) / h1) / (h1 + h2);
    const Eigen::AngleAxisd aa(c.q.toRotationMatrix() * a.q.toRotationMatrix().transpose());
    const Eigen::Vector3d w_world = aa.axis() * aa.angle() / (h1 + h2);
    const Eigen::Matrix3d r = b.q.toRotationMatrix() * o_from_a;  // world_from_arkit_camera
    const Eigen::Vector3d f = r.transpose() * (acc + Eigen::Vector3d(0, 0, g));
    const Eigen::Vector3d w = r.transpose() * w_world;
    const Eigen::Vector3d ra =
        Eigen::Vector3d(imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z) - f;
    const Eigen::Vector3d rg = Eigen::Vector3d(imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z) - w;
    sum_ra += ra;
    sum_rg += rg;
    sq_ra += (ra - ba).cwiseAbs2();
    sq_rg += (rg - bg).cwiseAbs2();
    max_ra = std::max(max_ra, (ra - ba).cwiseAbs().maxCoeff());
    max_rg = std::max(max_rg, (rg - bg).cwiseAbs().maxCoeff());
    max_accel = std::max(max_accel, acc.norm());
    ++n;
  });
  ASSERT_GT(n, 450);
  EXPECT_GT(max_accel, 0.2);  // the trajectory does accelerate
  // The residual is the declared constant bias plus white noise of the declared size.
  const Eigen::Vector3d mean_ra = sum_ra / n, mean_rg = sum_rg / n;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(mean_ra[i], ba[i], 4.0 * sa / std::sqrt(n) + 0.002) << "accel axis " << i;
    EXPECT_NEAR(mean_rg[i], bg[i], 4.0 * sg / std::sqrt(n) + 0.0005) << "gyro axis " << i;
    EXPECT_LT(std::sqrt(sq_ra[i] / n), 1.3 * sa + 0.005) << "accel axis " << i;
    EXPECT_LT(std::sqrt(sq_rg[i] / n), 1.3 * sg + 0.001) << "gyro axis " << i;
  }
  EXPECT_LT(max_ra, 5.0 * sa + 0.02);
  EXPECT_LT(max_rg, 5.0 * sg + 0.004);
}

TEST_F(SynthRecordingTest, DepthAtTheCentreIsTheRayDistanceToTheSidewalk) {
  mcap::CameraCalibration cal;
  bool have_cal = false;
  file_->forEach({"/camera/depth/calibration"}, [&](const mcap::Message&, const std::string&, const mcap::Value& v) {
    if (!have_cal) have_cal = mcap::fromValue(v, &cal).isOk();
  });
  ASSERT_TRUE(have_cal);
  ASSERT_EQ(cal.width, 256u);
  ASSERT_EQ(cal.height, 192u);
  const json& street = scene_["street"];
  const json& b0 = street["blocks"][0]["index"] == 0 ? street["blocks"][0] : street["blocks"][1];
  ASSERT_EQ(b0["index"], 0);
  const double x_lo = b0["curb_cuts"][0]["x_m"][1], x_hi = b0["curb_cuts"][1]["x_m"][0];
  const double y_lo = street["near_curb_edge_y_m"].get<double>() + street["curb_stone_width_m"].get<double>();
  const double y_hi = b0["staircase"].is_null() ? street["near_facade_y_m"].get<double>()
                                                : b0["staircase"]["y_front_m"].get<double>();
  const int u = 128, v = 96;
  std::vector<double> rel;
  int frames = 0, valid = 0;
  file_->forEach({"/camera/depth/image", "/camera/depth/confidence"},
                 [&](const mcap::Message& m, const std::string& topic, const mcap::Value& val) {
    if (relS(m.log_time) > 9.0) return;
    mcap::RawImage img;
    ASSERT_TRUE(mcap::fromValue(val, &img).isOk());
    if (topic == "/camera/depth/confidence") {
      ASSERT_EQ(img.encoding, "mono8");
      for (uint8_t c : img.data) ASSERT_LE(c, 2);
      return;
    }
    ASSERT_EQ(img.encoding, "32FC1");
    ASSERT_EQ(img.width, 256u);
    const GtPose& g = gt_.at(gt_index_.at(m.log_time));
    const Eigen::Matrix3d r = g.q.toRotationMatrix();
    const Eigen::Vector3d d = r * Eigen::Vector3d((u - cal.K[2]) / cal.K[0], (v - cal.K[5]) / cal.K[4], 1.0);
    if (d.z() >= 0) return;
    const double t = -g.p.z() / d.z();  // the plane z = 0; t is the z-depth since d has optical z = 1
    const Eigen::Vector3d hit = g.p + t * d;
    if (hit.x() < x_lo || hit.x() > x_hi || hit.y() < y_lo || hit.y() > y_hi) return;
    ++frames;
    float z;
    std::memcpy(&z, img.data.data() + v * img.step + u * 4, 4);
    if (z <= 0.0f) return;
    ++valid;
    rel.push_back(z / t - 1.0);
    EXPECT_LT(t, 5.0);
    EXPECT_NEAR(z, t, 0.06 * t) << "at " << relS(m.log_time) << " s";
  });
  ASSERT_GT(frames, 200);
  EXPECT_GT(valid, 0.9 * frames);
  std::sort(rel.begin(), rel.end());
  EXPECT_LT(std::abs(rel[rel.size() / 2]), 0.01);  // median
  int within = 0;
  for (double r : rel) within += std::abs(r) < 0.03;
  EXPECT_GT(within, 0.95 * rel.size());
}

TEST_F(SynthRecordingTest, StopsHaveZeroSpeed) {
  const json& stops = scene_["route"]["stops"];
  bool crossing = false;
  for (const json& s : stops) {
    const double t0 = s["t_start_rel"], t1 = std::min(49.9, s["t_end_rel"].get<double>());
    ASSERT_LT(t0, 50.0) << "scene.json lists a stop after the end of the recording";
    if (s["reason"] == "crossing_wait") {
      crossing = true;
      EXPECT_GE(t1 - t0, 4.9);
    }
    const GtPose* first = nullptr;
    int n = 0;
    for (const GtPose& g : gt_) {
      const double t = relS(g.ns);
      if (t < t0 + 1e-6 || t > t1 - 1e-6) continue;
      if (!first) first = &g;
      // Exactly the same pose: speed exactly zero.
      EXPECT_EQ(g.p, first->p) << s["reason"] << " at " << t;
      EXPECT_EQ(g.q.coeffs(), first->q.coeffs()) << s["reason"] << " at " << t;
      ++n;
    }
    ASSERT_GT(n, 20) << s["reason"];
    // Moving before and after (the start stop has no "before").
    if (s["reason"] != "start") {
      const GtPose& a = gt_.at(gt_index_.lower_bound(kClockStartNs + static_cast<uint64_t>((t0 - 1.0) * 1e9))->second);
      EXPECT_GT((a.p - first->p).norm(), 0.05);
    }
    if (t1 + 1.5 < 49.9) {
      const GtPose& b = gt_.at(gt_index_.lower_bound(kClockStartNs + static_cast<uint64_t>((t1 + 1.5) * 1e9))->second);
      EXPECT_GT((b.p - first->p).norm(), 0.05);
    }
  }
  EXPECT_TRUE(crossing) << "no crossing wait in the first 50 s";
  // The route events of the first block are all there.
  std::set<std::string> events;
  for (const json& e : scene_["route"]["events"]) events.insert(e["type"].get<std::string>());
  EXPECT_TRUE(events.count("staircase_pass"));
  EXPECT_TRUE(events.count("uncut_curb_approach"));
  EXPECT_TRUE(events.count("crossing"));
  for (const json& e : scene_["route"]["events"]) {
    if (e["type"] == "uncut_curb_approach") {
      EXPECT_GT(e["details"]["closest_clearance_m"].get<double>(), 0.3);
      EXPECT_LT(e["details"]["closest_clearance_m"].get<double>(), 0.7);
      // The ground truth agrees: the camera came that close to the curb edge and no closer.
      double min_clear = 1e9;
      for (const GtPose& g : gt_) min_clear = std::min(min_clear, g.p.y() - scene_["street"]["near_curb_edge_y_m"].get<double>());
      EXPECT_NEAR(min_clear, e["details"]["closest_clearance_m"].get<double>(), 0.02);
    }
  }
}

TEST_F(SynthRecordingTest, VioFollowsArkitConventionsDriftsBoundedAndFailsWhereDeclared) {
  const json& vj = scene_["vio"];
  const json& tr = vj["world_from_arkit_world"];
  Eigen::Isometry3d w_from_a = Eigen::Isometry3d::Identity();
  w_from_a.translation() = Eigen::Vector3d(tr["translation"][0], tr["translation"][1], tr["translation"][2]);
  w_from_a.linear() = Eigen::Quaterniond(tr["rotation_xyzw"][3], tr["rotation_xyzw"][0], tr["rotation_xyzw"][1],
                                         tr["rotation_xyzw"][2]).toRotationMatrix();
  const json& fj = vj["failure"];
  ASSERT_NE(fj["kind"], "none");
  const int64_t fs = fj["frame_start"], fe = fj["frame_end"];
  std::vector<Eigen::Isometry3d> vio;
  file_->forEach({"/arkit/pose"}, [&](const mcap::Message& m, const std::string&, const mcap::Value& v) {
    mcap::PoseInFrame p;
    ASSERT_TRUE(mcap::fromValue(v, &p).isOk());
    EXPECT_EQ(p.frame_id, "arkit_world");
    EXPECT_EQ(vio.size(), gt_index_.at(m.log_time));
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
    t.linear() = Eigen::Quaterniond(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z)
                     .normalized().toRotationMatrix();
    vio.push_back(t);
  });
  ASSERT_EQ(vio.size(), gt_.size());
  // ARKit conventions at the start: origin at the camera, world y up, the camera looks along its -z, slightly down.
  EXPECT_LT(vio[0].translation().norm(), 0.005);
  const Eigen::Vector3d forward = vio[0].linear() * Eigen::Vector3d(0, 0, -1);
  EXPECT_LT(forward.z(), -0.95);             // -z of the ARKit world = initial heading
  EXPECT_LT(forward.y(), -0.05);             // pitched down (y up)
  EXPECT_NEAR(forward.x(), 0.0, 0.02);
  const Eigen::Vector3d up = vio[0].linear() * Eigen::Vector3d(0, 1, 0);  // camera y = up
  EXPECT_GT(up.y(), 0.95);

  const Eigen::Matrix3d a_from_o = Eigen::Vector3d(1, -1, -1).asDiagonal();
  double dist = 0.0;
  int inconsistent = 0;
  for (size_t k = 1; k < gt_.size(); ++k) {
    const Eigen::Vector3d pv1 = (w_from_a * vio[k]).translation(), pv0 = (w_from_a * vio[k - 1]).translation();
    const Eigen::Vector3d dg = gt_[k].p - gt_[k - 1].p;
    dist += dg.norm();
    const double e = ((pv1 - pv0) - dg).norm();
    const bool in_segment = static_cast<int64_t>(k) >= fs && static_cast<int64_t>(k) <= fe + 1;
    if (e > 0.02) {
      ++inconsistent;
      EXPECT_TRUE(in_segment) << "frame " << k << " motion error " << e << " outside the declared failure";
    }
    if (static_cast<int64_t>(k) < fs) {
      // Drift bounded before the failure (about 1 % of the distance).
      EXPECT_LT((pv1 - gt_[k].p).norm(), 0.03 * dist + 0.05) << "frame " << k;
      const Eigen::Matrix3d rv = (w_from_a * vio[k]).linear() * a_from_o.transpose();
      EXPECT_LT(Eigen::AngleAxisd(rv * gt_[k].q.toRotationMatrix().transpose()).angle(), 3.0 * M_PI / 180);
    }
  }
  EXPECT_GE(inconsistent, 1);
  EXPECT_LE(inconsistent, fe - fs + 2);
  EXPECT_GE(relS(gt_[fs].ns), fj["t_start_rel"].get<double>());
  EXPECT_LT(relS(gt_[fs - 1].ns), fj["t_start_rel"].get<double>());
  EXPECT_LT(relS(gt_[fe].ns), fj["t_end_rel"].get<double>());
}

TEST_F(SynthRecordingTest, GpsAroundTheOriginWithDeclaredCovariance) {
  int n = 0;
  const json& gj = scene_["gps"];
  file_->forEach({"/gps"}, [&](const mcap::Message& m, const std::string&, const mcap::Value& v) {
    mcap::LocationFix f;
    ASSERT_TRUE(mcap::fromValue(v, &f).isOk());
    EXPECT_EQ(f.position_covariance_type, 2);
    EXPECT_NEAR(std::sqrt(f.position_covariance[0]), 3.0, 0.2);
    EXPECT_NEAR(f.latitude, gj["origin"]["latitude_deg"].get<double>(), 0.002);
    EXPECT_NEAR(f.longitude, gj["origin"]["longitude_deg"].get<double>(), 0.003);
    (void)m;
    ++n;
  });
  EXPECT_EQ(n, 50);
}

// --- The crosswalk seen through the recorded intrinsics ------------------------------------------------------------------

TEST(SynthTest, IntrinsicsProjectACrosswalkStripeCornerWhereItIsDrawn) {
  // Full-size RGB (ray cast at half size and resized, the default), 1 frame per second, up to the crossing wait.
  SynthOptions o;
  o.seed = 11;
  o.fps = 1.0;
  const StreetScene scene(o.seed, 200);
  const Route route(scene, o.seed, RouteOptions{});
  double wait = -1;
  for (const Stop& s : route.stops()) {
    if (s.reason == "crossing_wait") {
      wait = s.t_start;
      break;
    }
  }
  ASSERT_GT(wait, 0);
  o.duration_s = std::ceil(wait) + 2.0;
  o.out_path = tempPath("crosswalk.mcap");
  ASSERT_TRUE(writeRecording(o).isOk());
  RecordingFile file(o.out_path);
  const json sj = json::parse(file.attachment("scene.json"));
  const std::vector<GtPose> gt = parseTum(file.attachment("ground_truth.tum"));
  mcap::CameraCalibration cal;
  bool have_cal = false;
  file.forEach({"/camera/rgb/calibration"}, [&](const mcap::Message&, const std::string&, const mcap::Value& v) {
    if (!have_cal) have_cal = mcap::fromValue(v, &cal).isOk();
  });
  ASSERT_TRUE(have_cal);
  Intrinsics k;
  k.width = cal.width;
  k.height = cal.height;
  k.fx = cal.K[0];
  k.fy = cal.K[4];
  k.cx = cal.K[2];
  k.cy = cal.K[5];
  const json* cw = nullptr;
  for (const json& b : sj["street"]["blocks"]) {
    if (b["index"] == 0) cw = &b["crosswalk"];
  }
  ASSERT_NE(cw, nullptr);
  const double z = (*cw)["z_m"];
  int checked = 0;
  file.forEach({"/camera/rgb/compressed"}, [&](const mcap::Message& m, const std::string&, const mcap::Value& v) {
    const double t = (m.log_time - kClockStartNs) * 1e-9;
    if (t < wait + 1e-6) return;
    mcap::CompressedImage ci;
    ASSERT_TRUE(mcap::fromValue(v, &ci).isOk());
    const cv::Mat img = cv::imdecode(cv::Mat(1, static_cast<int>(ci.data.size()), CV_8U, ci.data.data()),
                                     cv::IMREAD_GRAYSCALE);
    ASSERT_EQ(img.cols, 1280);
    const GtPose* g = nullptr;
    for (const GtPose& p : gt) {
      if (p.ns == m.log_time) g = &p;
    }
    ASSERT_NE(g, nullptr);
    Eigen::Isometry3d w_from_o = Eigen::Isometry3d::Identity();
    w_from_o.linear() = g->q.toRotationMatrix();
    w_from_o.translation() = g->p;
    const Eigen::Isometry3d o_from_w = w_from_o.inverse();
    auto project = [&](const Eigen::Vector3d& w) { return k.project(o_from_w * w); };
    for (const json& stripe : (*cw)["stripes"]) {
      const double x0 = stripe["x_m"][0], y0 = stripe["y_m"][0], y1 = stripe["y_m"][1];
      if (y0 < -0.7 || y0 > 0.3) continue;  // the two stripes either side of the walker's lane
      // Near edge (x = x0): scan the image column through its middle; the stripe lies above (farther).
      const Eigen::Vector2d e = project(Eigen::Vector3d(x0, 0.5 * (y0 + y1), z));
      const int col = static_cast<int>(std::lround(e.x()));
      auto edgeRowAt = [&](int c) {  // the edge line's image row at column c (bisection along the edge)
        double lo = y0, hi = y1;
        const bool inc = project(Eigen::Vector3d(x0, hi, z)).x() > project(Eigen::Vector3d(x0, lo, z)).x();
        for (int i = 0; i < 60; ++i) {
          const double mid = 0.5 * (lo + hi);
          ((project(Eigen::Vector3d(x0, mid, z)).x() < c) == inc ? lo : hi) = mid;
        }
        return project(Eigen::Vector3d(x0, 0.5 * (lo + hi), z)).y();
      };
      const double row_expected = edgeRowAt(col);
      const int r0 = static_cast<int>(row_expected);
      const double bright = img.at<uint8_t>(r0 - 8, col), dark = img.at<uint8_t>(r0 + 8, col);
      ASSERT_GT(bright - dark, 60) << "stripe not where expected at t = " << t;
      const double mid_level = 0.5 * (bright + dark);
      double row_found = -1;
      for (int r = r0 - 8; r < r0 + 8; ++r) {
        const double a = img.at<uint8_t>(r, col), b = img.at<uint8_t>(r + 1, col);
        if (a >= mid_level && b < mid_level) row_found = r + (a - mid_level) / (a - b);
      }
      EXPECT_NEAR(row_found, row_expected, 2.0) << "near edge, t = " << t << ", stripe y0 = " << y0;
      // Side edge (y = y0): scan the image row through a point 0.6 m along it; the stripe lies to the left.
      const Eigen::Vector2d s = project(Eigen::Vector3d(x0 + 0.6, y0, z));
      const int row = static_cast<int>(std::lround(s.y()));
      double lo = x0 + 0.2, hi = x0 + 1.2;  // the edge line's image column at that row
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (project(Eigen::Vector3d(mid, y0, z)).y() > row ? lo : hi) = mid;
      }
      const double col_expected = project(Eigen::Vector3d(0.5 * (lo + hi), y0, z)).x();
      const int c0 = static_cast<int>(col_expected);
      const double in = img.at<uint8_t>(row, c0 - 6), out = img.at<uint8_t>(row, c0 + 6);
      ASSERT_GT(in - out, 60);
      const double lvl = 0.5 * (in + out);
      double col_found = -1;
      for (int c = c0 - 6; c < c0 + 6; ++c) {
        const double a = img.at<uint8_t>(row, c), b = img.at<uint8_t>(row, c + 1);
        if (a >= lvl && b < lvl) col_found = c + (a - lvl) / (a - b);
      }
      EXPECT_NEAR(col_found, col_expected, 2.0) << "side edge, t = " << t << ", stripe y0 = " << y0;
      // And the corner itself is inside the image.
      const Eigen::Vector2d corner = project(Eigen::Vector3d(x0, y0, z));
      EXPECT_TRUE(corner.x() > 0 && corner.x() < 1279 && corner.y() > 0 && corner.y() < 719);
      ++checked;
    }
  });
  EXPECT_GE(checked, 2);
}

}  // namespace
}  // namespace synth
}  // namespace uni_nav
