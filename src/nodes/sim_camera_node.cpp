// sim_camera_node: the phone on the simulated chair. Renders the synthetic street (uni_synth's scene and renderer,
// uni_nav/synth/view.h) from the camera's pose in the world (tf ~world_frame -> ~camera_frame: sim_chair_node's
// odometry and the camera mount), at ~rate, and streams the JPEGs over the authenticated phone protocol with a
// simulated phone clock (uni_nav/phone/sim_phone.h), so phone_receiver_node's path is the real one. README, "ROS API".
#include <diagnostic_updater/diagnostic_updater.h>
#include <ros/ros.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <memory>
#include <mutex>
#include <vector>

#include "uni_nav/chain_latency.h"
#include "uni_nav/phone/camera_model.h"
#include "uni_nav/phone/sim_phone.h"
#include "uni_nav/node_options.h"
#include "uni_nav/ros/params.h"
#include "uni_nav/synth/view.h"

namespace uni_nav {

namespace {

Eigen::Isometry3d toEigen(const geometry_msgs::Transform& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z).normalized()
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(t.translation.x, t.translation.y, t.translation.z);
  return T;
}

int64_t processCpuNs() {
  timespec ts;
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

}  // namespace

/// The node's parameters (config/sim_camera.yaml) and the street view they describe.
struct SimCameraParams : SimCameraNodeOptions {
  explicit SimCameraParams(const SimCameraNodeOptions& o) : SimCameraNodeOptions(o) {
    view.seed = static_cast<uint64_t>(std::max(0, o.seed));
    view.street_length = o.street_length;
    view.width = o.width;
    view.height = o.height;
    view.render_scale = o.render_scale;
    view.jpeg_quality = o.jpeg_quality;
  }
  synth::ViewOptions view;
};

class SimCameraNode {
 public:
  SimCameraNode(const SimCameraParams& p, const std::vector<uint8_t>& key)
      : p_(p), view_(p.view), tf_listener_(tf_buffer_) {
    phone::SimulatedPhoneOptions po;
    po.client.host = p.host;
    po.client.port = static_cast<uint16_t>(p.port);
    po.client.key = key;
    po.client.client_id = p.client_id;
    po.clock_offset_s = p.clock_offset;
    po.jitter_ms = p.jitter_ms;
    phone_ = std::make_unique<phone::SimulatedPhone>(po, [](const std::string& line) {
      ROS_INFO_THROTTLE(2.0, "sim_camera: %s", line.c_str());
    });
    updater_.setHardwareID("simulated phone camera");
    updater_.add("sim camera", this, &SimCameraNode::diagnose);
    const synth::Intrinsics& K = view_.intrinsics();
    ROS_INFO("sim_camera: street seed %llu, %dx%d (cast at %.2f), fx %.1f, JPEG q%d, %.1f Hz, pose %s -> %s, "
             "streaming to %s:%d",
             static_cast<unsigned long long>(p.view.seed), K.width, K.height, p.view.render_scale, K.fx,
             p.view.jpeg_quality, p.rate, p.world_frame.c_str(), p.camera_frame.c_str(), p.host.c_str(), p.port);
  }

  void run() {
    const int64_t period = static_cast<int64_t>(std::llround(1e9 / p_.rate));
    int64_t due = phone::monotonicNs();
    cpu0_ = processCpuNs();
    mono0_ = phone::monotonicNs();
    auto stop = []() { return !ros::ok(); };
    while (ros::ok()) {
      phone_->waitUntil(due, stop);
      if (!ros::ok()) break;
      due += period;
      const int64_t late = phone::monotonicNs() - due;
      if (late > 0) {  // behind (slow render, reconnect): skip the missed frames, never burst
        const int64_t missed = late / period + 1;
        due += missed * period;
        std::lock_guard<std::mutex> lock(mutex_);
        skipped_ += static_cast<uint64_t>(missed);
      }
      updater_.update();
      if (!phone_->ensureConnected()) continue;
      frame();
    }
    phone_->close();
  }

 private:
  // One frame: the camera's latest pose, rendered, encoded and sent with the capture time of that pose.
  void frame() {
    geometry_msgs::TransformStamped t;
    try {
      t = tf_buffer_.lookupTransform(p_.world_frame, p_.camera_frame, ros::Time(0));
    } catch (const tf2::TransformException& e) {
      ROS_WARN_THROTTLE(2.0, "sim_camera: no pose of '%s' in '%s' yet: %s", p_.camera_frame.c_str(),
                        p_.world_frame.c_str(), e.what());
      std::lock_guard<std::mutex> lock(mutex_);
      status_ = "no camera pose (tf) yet";
      ++no_pose_;
      return;
    }
    // The frame shows the world at the pose's stamp: its capture time on the phone clock is that instant.
    const int64_t mono = phone::monotonicNs();
    const double pose_age = std::max(0.0, (ros::Time::now() - t.header.stamp).toSec());
    const int64_t capture_mono = mono - static_cast<int64_t>(std::llround(pose_age * 1e9));
    const Eigen::Isometry3d world_from_optical = toEigen(t.transform);
    const int64_t t0 = phone::monotonicNs();
    view_.render(world_from_optical, &image_);
    const int64_t t1 = phone::monotonicNs();
    if (!view_.encodeJpeg(image_, &jpeg_)) {
      ROS_ERROR_THROTTLE(2.0, "sim_camera: JPEG encoding failed");
      return;
    }
    const int64_t t2 = phone::monotonicNs();
    phone::FrameInfo fi;
    fi.capture_time_ns = static_cast<uint64_t>(phone_->clock().fromMonotonic(capture_mono));
    fi.width = static_cast<uint32_t>(image_.cols);
    fi.height = static_cast<uint32_t>(image_.rows);
    if (p_.intrinsics) {
      const synth::Intrinsics& K = view_.intrinsics();
      fi.has_intrinsics = true;
      fi.intrinsics = {K.fx, K.fy, K.cx, K.cy};
    }
    const bool ok = static_cast<bool>(phone_->send(fi, jpeg_.data(), jpeg_.size()));
    std::lock_guard<std::mutex> lock(mutex_);
    push(&render_ms_, (t1 - t0) * 1e-6);
    push(&encode_ms_, (t2 - t1) * 1e-6);
    push(&pose_age_ms_, pose_age * 1e3);
    jpeg_bytes_ = jpeg_.size();
    if (ok) {
      ++sent_;
      sent_mono_.push_back(mono);
      if (sent_mono_.size() > 50) sent_mono_.pop_front();
    }
    status_ = pose_age > p_.pose_timeout
                  ? "streaming, but the camera pose is " + std::to_string(pose_age) + " s old (is the chair running?)"
                  : (ok ? "streaming" : "frame not sent (reconnecting)");
  }

  static void push(std::deque<double>* d, double v) {
    d->push_back(v);
    if (d->size() > 200) d->pop_front();
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
    using diagnostic_msgs::DiagnosticStatus;
    std::lock_guard<std::mutex> lock(mutex_);
    const bool streaming = status_ == "streaming";
    stat.summary(streaming ? DiagnosticStatus::OK : DiagnosticStatus::WARN, status_);
    const synth::Intrinsics& K = view_.intrinsics();
    stat.add("street seed", p_.view.seed);
    stat.addf("image size", "%dx%d (cast at %.2f)", K.width, K.height, p_.view.render_scale);
    stat.add("connected", phone_->connected());
    stat.add("frames sent", sent_);
    stat.add("frames skipped (late)", skipped_);
    stat.add("frames without a pose", no_pose_);
    stat.add("connect failures", phone_->connectFailures());
    stat.add("pings answered", phone_->client().pingsAnswered());
    const double span = sent_mono_.size() > 1 ? (sent_mono_.back() - sent_mono_.front()) * 1e-9 : 0.0;
    stat.addf("rate (Hz)", "%.2f", span > 0 ? (sent_mono_.size() - 1) / span : 0.0);
    auto p50 = [](const std::deque<double>& d) { return percentile(std::vector<double>(d.begin(), d.end()), 0.5); };
    stat.addf("render p50 (ms)", "%.2f", p50(render_ms_));
    stat.addf("encode p50 (ms)", "%.2f", p50(encode_ms_));
    stat.addf("pose age at capture p50 (ms)", "%.1f", p50(pose_age_ms_));
    stat.add("JPEG bytes", jpeg_bytes_);
    const double wall = (phone::monotonicNs() - mono0_) * 1e-9;
    stat.addf("CPU (% of one core)", "%.1f", wall > 0 ? 100.0 * (processCpuNs() - cpu0_) * 1e-9 / wall : 0.0);
  }

  SimCameraParams p_;
  synth::StreetView view_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  std::unique_ptr<phone::SimulatedPhone> phone_;
  diagnostic_updater::Updater updater_;
  cv::Mat image_;
  std::vector<uint8_t> jpeg_;
  std::mutex mutex_;
  std::deque<double> render_ms_, encode_ms_, pose_age_ms_;
  std::deque<int64_t> sent_mono_;
  uint64_t sent_ = 0, skipped_ = 0, no_pose_ = 0;
  size_t jpeg_bytes_ = 0;
  int64_t cpu0_ = 0, mono0_ = 0;
  std::string status_ = "starting";
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "sim_camera");
  ros::NodeHandle pnh("~");
  uni_nav::SimCameraNodeOptions o;
  uni_nav::ParamReader params(pnh);
  params.allow("diagnostic_period");
  auto problems = params.readAndValidate(o);
  const uni_nav::SimCameraParams p(o);
  const auto vs = p.view.validate();
  if (!vs) problems.push_back("~width / ~height / ~render_scale / ~jpeg_quality / ~street_length: " + vs.message);
  std::vector<uint8_t> key;
  if (!p.key_file.empty()) {
    const uni_nav::phone::Status ks = uni_nav::phone::loadKeyFile(p.key_file, &key);
    if (!ks) problems.push_back("~key_file: " + ks.describe());
  }
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::SimCameraNode node(p, key);
  ros::AsyncSpinner spinner(1);  // tf and diagnostics; the main thread renders and streams
  spinner.start();
  node.run();
  return 0;
}
