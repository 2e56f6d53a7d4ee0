// phone_receiver_node: the phone's RGB stream (docs/phone-protocol.md; or MJPEG/RTSP/V4L2 through OpenCV) as
// camera/image_raw/compressed, camera/image_raw and camera/camera_info, latest frame only, with a stale watchdog.
// See README.md, "ROS API".
#include <diagnostic_updater/diagnostic_updater.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Bool.h>
#include <arpa/inet.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <memory>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <thread>
#include <vector>

#include "uni_nav/node_options.h"
#include "uni_nav/percentile.h"
#include "uni_nav/phone/camera_model.h"
#include "uni_nav/phone/client.h"
#include "uni_nav/phone/jpeg.h"
#include "uni_nav/phone/latest_frame.h"
#include "uni_nav/phone/server.h"
#include "uni_nav/phone/tls.h"
#include "uni_nav/phone/websocket.h"
#include "uni_nav/ros/params.h"

namespace uni_nav {

// One frame handed from the source thread to the publisher thread (latest only).
struct Item {
  std::vector<uint8_t> jpeg;  ///< the original bytes (phone, or encoded on demand for opencv sources)
  cv::Mat bgr;                ///< opencv sources: the decoded frame
  phone::FrameInfo info;
  int64_t capture_laptop_ns = 0;  ///< capture time on this machine's monotonic clock
  int64_t receive_ns = 0;
};

class PhoneReceiverNode {
 public:
  PhoneReceiverNode(ros::NodeHandle& nh, const ReceiverOptions& o, std::vector<uint8_t> key,
                    const phone::CameraModel& file_model)
      : o_(o), key_(std::move(key)), file_model_(file_model) {
    compressed_pub_ = nh.advertise<sensor_msgs::CompressedImage>("camera/image_raw/compressed", 1);
    raw_pub_ = nh.advertise<sensor_msgs::Image>("camera/image_raw", 1);
    info_pub_ = nh.advertise<sensor_msgs::CameraInfo>("camera/camera_info", 1);
    stale_pub_ = nh.advertise<std_msgs::Bool>("camera/stale", 1);
    updater_.setHardwareID(o_.source == "phone" ? "phone " + o_.bind_address + ":" + std::to_string(o_.port) : o_.url);
    updater_.add("camera receiver", this, &PhoneReceiverNode::diagnose);
    start_ns_ = phone::monotonicNs();
  }

  bool start() {
    if (o_.source == "phone") {
      phone::ServerOptions so;
      so.bind_address = o_.bind_address;
      so.port = static_cast<uint16_t>(o_.port);
      so.key = key_;
      so.max_payload = static_cast<uint32_t>(o_.max_frame_bytes);
      so.handshake_timeout_ns = static_cast<int64_t>(o_.handshake_timeout * 1e9);
      so.idle_timeout_ns = static_cast<int64_t>(o_.idle_timeout * 1e9);
      so.ping_interval_ns = static_cast<int64_t>(o_.ping_interval * 1e9);
      so.takeover_silence_ns = static_cast<int64_t>(o_.takeover_silence * 1e9);
      so.on_frame = [this](phone::ReceivedFrame&& f) {
        Item it;
        it.jpeg = std::move(f.frame.jpeg);
        it.info = f.frame.info;
        it.capture_laptop_ns = f.capture_time_laptop_ns;
        it.receive_ns = f.receive_time_ns;
        latest_.put(std::move(it));
      };
      so.on_log = [](phone::LogLevel level, const std::string& text) {
        switch (level) {
          case phone::LogLevel::kDebug: ROS_DEBUG("phone_receiver: %s", text.c_str()); break;
          case phone::LogLevel::kInfo: ROS_INFO("phone_receiver: %s", text.c_str()); break;
          case phone::LogLevel::kWarn: ROS_WARN("phone_receiver: %s", text.c_str()); break;
          case phone::LogLevel::kError: ROS_ERROR("phone_receiver: %s", text.c_str()); break;
        }
      };
      if (o_.web_port > 0 && !setupWeb(&so)) return false;
      server_.reset(new phone::Server(so));
      const phone::Status s = server_->start();
      if (!s) {
        ROS_FATAL("phone_receiver: cannot listen on %s:%d%s: %s", o_.bind_address.c_str(), o_.port,
                  o_.web_port > 0 ? (" and " + std::to_string(o_.web_port)).c_str() : "", s.describe().c_str());
        return false;
      }
      ROS_INFO("phone_receiver: listening on %s:%u for an authenticated phone (max frame %d bytes, decode 1/%d)",
               o_.bind_address.c_str(), server_->port(), o_.max_frame_bytes, o_.decode_scale);
      if (o_.web_port > 0) announcePage();
      source_thread_ = std::thread([this] { phoneLoop(); });
    } else {
      ROS_INFO("phone_receiver: reading %s through OpenCV (decode 1/%d)", o_.url.c_str(), o_.decode_scale);
      source_thread_ = std::thread([this] { openCvLoop(); });
    }
    publish_thread_ = std::thread([this] { publishLoop(); });
    watchdog_ = ros::NodeHandle().createWallTimer(ros::WallDuration(1.0 / o_.stale_rate),
                                                  &PhoneReceiverNode::onWatchdog, this);
    return true;
  }

  void stop() {
    running_ = false;
    latest_.close();
    if (source_thread_.joinable()) source_thread_.join();
    if (publish_thread_.joinable()) publish_thread_.join();
    if (server_) server_->stop();
  }

 private:
  // ~web_port: the certificate (the user's, or a self-signed one made once in ~tls_dir) and the page.
  bool setupWeb(phone::ServerOptions* so) {
    std::string cert = o_.tls_cert_file, key = o_.tls_key_file;
    if (cert.empty()) {
      phone::SelfSignedOptions ss;
      ss.dir = o_.tls_dir;
      if (ss.dir.empty()) {
        const char* ros_home = std::getenv("ROS_HOME");
        const char* home = std::getenv("HOME");
        ss.dir = ros_home && *ros_home ? std::string(ros_home) + "/uni_nav"
                                       : std::string(home && *home ? home : ".") + "/.ros/uni_nav";
      }
      ss.ip_addresses = phone::localIpv4Addresses();
      if (!o_.web_host.empty()) {
        in_addr ip;
        (inet_pton(AF_INET, o_.web_host.c_str(), &ip) == 1 ? ss.ip_addresses : ss.dns_names).push_back(o_.web_host);
      }
      phone::CertificatePaths paths;
      const phone::Status s = phone::ensureSelfSignedCertificate(ss, &paths);
      if (!s) {
        ROS_FATAL("phone_receiver: ~web_port: cannot make a self-signed certificate in %s: %s", ss.dir.c_str(),
                  s.describe().c_str());
        return false;
      }
      cert = paths.cert_file;
      key = paths.key_file;
      if (paths.generated) ROS_INFO("phone_receiver: made a self-signed certificate %s (key %s)", cert.c_str(), key.c_str());
    }
    const phone::Status s = phone::TlsServerContext::create(cert, key, &tls_);
    if (!s) {
      ROS_FATAL("phone_receiver: ~web_port: %s", s.describe().c_str());
      return false;
    }
    ROS_INFO("phone_receiver: HTTPS certificate %s, SHA-256 fingerprint %s (what the phone's browser shows)",
             cert.c_str(), tls_->fingerprint().c_str());
    so->web_port = o_.web_port;
    so->web_tls = tls_;
    so->web.page = phone::phoneCameraPage();
    return true;
  }

  // The page's URL carries the key (in the fragment): printed on the terminal only, never into rosout or its logs.
  void announcePage() {
    std::string host = o_.web_host;
    if (host.empty()) {
      const auto ips = phone::localIpv4Addresses();
      host = o_.bind_address != "0.0.0.0" && o_.bind_address != "::" ? o_.bind_address
             : ips.empty()                                           ? "127.0.0.1"
                                                                     : ips.front();
    }
    const std::string url = phone::phonePageUrl(host, server_->webPort(), key_);
    ROS_INFO("phone_receiver: phone page on https://%s:%u/ (the URL with the key is printed on the terminal)",
             host.c_str(), server_->webPort());
    std::fprintf(stdout, "\nphone_receiver: open this on the phone (it holds the key: do not share it):\n  %s\n",
                 url.c_str());
    std::fflush(stdout);
    if (o_.web_qr) {
      const phone::Status q = phone::printQrCode(url, 1);
      if (!q) ROS_WARN("phone_receiver: no QR code: %s; type the URL instead", q.describe().c_str());
    }
    std::fflush(stdout);
  }

  void phoneLoop() {
    while (running_) {
      const phone::Status s = server_->poll(50);
      if (!s) {
        ROS_ERROR_THROTTLE(5.0, "phone_receiver: listening socket failed: %s", s.describe().c_str());
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
      }
    }
  }

  void openCvLoop() {
    double backoff = 0.5;
    while (running_) {
      cv::VideoCapture cap;
      const bool device = o_.url.rfind("/dev/video", 0) == 0;
      std::vector<int> params = {cv::CAP_PROP_OPEN_TIMEOUT_MSEC, static_cast<int>(o_.open_timeout * 1000),
                                 cv::CAP_PROP_READ_TIMEOUT_MSEC, static_cast<int>(o_.open_timeout * 1000)};
      bool opened = false;
      try {
        opened = device ? cap.open(o_.url, cv::CAP_V4L2) : cap.open(o_.url, cv::CAP_FFMPEG, params);
      } catch (const cv::Exception& e) {
        ROS_WARN_THROTTLE(10.0, "phone_receiver: %s: %s", o_.url.c_str(), e.what());
      }
      if (!opened) {
        ++reconnects_;
        ROS_WARN_THROTTLE(10.0, "phone_receiver: cannot open %s; retrying in %.1f s", o_.url.c_str(), backoff);
        sleepFor(backoff);
        backoff = std::min(o_.reconnect_max, backoff * 2.0);
        continue;
      }
      if (device) cap.set(cv::CAP_PROP_BUFFERSIZE, 1);  // the driver keeps one buffer: no old frames
      ROS_INFO("phone_receiver: %s opened", o_.url.c_str());
      backoff = 0.5;
      while (running_) {
        cv::Mat frame;
        bool ok = false;
        try {
          ok = cap.read(frame);
        } catch (const cv::Exception& e) {
          ROS_WARN_THROTTLE(10.0, "phone_receiver: %s: %s", o_.url.c_str(), e.what());
        }
        if (!ok || frame.empty()) {
          ROS_WARN("phone_receiver: %s: stream ended or stalled; reconnecting", o_.url.c_str());
          break;
        }
        Item it;
        it.bgr = frame;
        it.receive_ns = phone::monotonicNs();
        it.capture_laptop_ns = it.receive_ns;  // no capture time from these sources: the arrival time
        it.info.width = static_cast<uint32_t>(frame.cols);
        it.info.height = static_cast<uint32_t>(frame.rows);
        latest_.put(std::move(it));
      }
      ++reconnects_;
    }
  }

  void sleepFor(double seconds) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (running_ && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }

  void publishLoop() {
    while (running_) {
      Item it;
      if (!latest_.waitTake(&it, std::chrono::milliseconds(100))) continue;
      publish(it);
    }
  }

  void publish(Item& it) {
    const int64_t now_mono = phone::monotonicNs();
    const ros::Time stamp = ros::Time::now() - ros::Duration().fromNSec(std::max<int64_t>(0, now_mono - it.capture_laptop_ns));
    const bool opencv = !it.bgr.empty();
    sensor_msgs::CompressedImage c;
    c.header.stamp = stamp;
    c.header.frame_id = o_.frame_id;
    c.format = "jpeg";
    if (!opencv) {
      c.data = std::move(it.jpeg);
    } else if (compressed_pub_.getNumSubscribers() > 0) {
      cv::imencode(".jpg", it.bgr, c.data, {cv::IMWRITE_JPEG_QUALITY, o_.jpeg_quality});
    }
    // A phone frame is published only if its JPEG decodes: at the decode scale when someone subscribes to
    // camera/image_raw, else at 1/8 scale (the entropy-coded data is all read, the inverse DCT is skipped: a small
    // fraction of a full decode). A bad frame publishes nothing, so camera/stale counts it as no frame.
    int full_w = static_cast<int>(it.info.width), full_h = static_cast<int>(it.info.height);
    if (!opencv) {
      int jw = 0, jh = 0;
      const phone::Status hs = phone::readJpegSize(c.data.data(), c.data.size(), &jw, &jh);
      if (!hs) {
        decodeError(it, hs);
        return;
      }
      if (full_w <= 0 || full_h <= 0) {
        full_w = jw;
        full_h = jh;
      }
    }
    int out_w = (full_w + o_.decode_scale - 1) / o_.decode_scale;
    int out_h = (full_h + o_.decode_scale - 1) / o_.decode_scale;
    bool decoded = false;
    sensor_msgs::Image img;
    const bool want_raw = raw_pub_.getNumSubscribers() > 0;
    if (!opencv && !want_raw) {
      phone::JpegDecodeOptions check;
      check.scale_denom = 8;
      phone::Image small;
      const phone::Status s = phone::decodeJpeg(c.data.data(), c.data.size(), check, &small);
      if (!s) {
        decodeError(it, s);
        return;
      }
    }
    if (want_raw) {
      img.header = c.header;
      img.encoding = "bgr8";
      if (opencv) {
        cv::Mat out = it.bgr;
        if (o_.decode_scale > 1) cv::resize(it.bgr, out, cv::Size(out_w, out_h), 0, 0, cv::INTER_AREA);
        img.width = static_cast<uint32_t>(out.cols);
        img.height = static_cast<uint32_t>(out.rows);
        img.step = static_cast<uint32_t>(out.cols * 3);
        img.data.resize(img.step * img.height);
        for (int r = 0; r < out.rows; ++r) std::memcpy(&img.data[r * img.step], out.ptr(r), img.step);
        decoded = true;
      } else {
        phone::JpegDecodeOptions jo;
        jo.scale_denom = o_.decode_scale;
        phone::Image bgr;
        const phone::Status s = phone::decodeJpeg(c.data.data(), c.data.size(), jo, &bgr);
        if (!s) {
          decodeError(it, s);
          return;
        }
        img.width = static_cast<uint32_t>(bgr.width);
        img.height = static_cast<uint32_t>(bgr.height);
        img.step = static_cast<uint32_t>(bgr.step);
        img.data = std::move(bgr.data);
        out_w = bgr.width;
        out_h = bgr.height;
        decoded = true;
      }
    }
    if (!c.data.empty()) compressed_pub_.publish(c);
    if (decoded) raw_pub_.publish(img);
    // camera_info describes camera/image_raw (the decode scale applied).
    phone::CameraModel model;
    if (file_model_.calibrated()) {
      model = file_model_;
    } else if (it.info.has_intrinsics && full_w > 0) {
      const auto& k = it.info.intrinsics;
      model = phone::modelFromIntrinsics(full_w, full_h, k.fx, k.fy, k.cx, k.cy);
    } else {
      model.width = full_w;
      model.height = full_h;
    }
    if (out_w > 0 && (model.width != out_w || model.height != out_h)) model = model.scaledTo(out_w, out_h);
    sensor_msgs::CameraInfo info;
    info.header = c.header;
    info.width = static_cast<uint32_t>(model.width);
    info.height = static_cast<uint32_t>(model.height);
    if (model.calibrated()) {
      info.distortion_model = model.distortion_model;
      info.D = model.D;
      std::copy(model.K.begin(), model.K.end(), info.K.begin());
      std::copy(model.R.begin(), model.R.end(), info.R.begin());
      std::copy(model.P.begin(), model.P.end(), info.P.begin());
    }  // else: K, P all zero = uncalibrated (sensor_msgs/CameraInfo convention)
    info_pub_.publish(info);
    if (!model.calibrated() && !warned_uncalibrated_) {
      warned_uncalibrated_ = true;
      ROS_WARN("phone_receiver: no intrinsics (no ~calibration_file, none from the source): camera_info is "
               "uncalibrated (K = 0)");
    }
    const int64_t done = phone::monotonicNs();
    std::lock_guard<std::mutex> lock(mutex_);
    ++published_;
    last_publish_ns_ = done;
    ages_ms_.push_back((done - it.capture_laptop_ns) * 1e-6);
    if (ages_ms_.size() > 300) ages_ms_.pop_front();
    latency_ms_.push_back((done - it.receive_ns) * 1e-6);
    if (latency_ms_.size() > 300) latency_ms_.pop_front();
    if (decoded) ++decoded_;
    publish_times_.push_back(done);
    while (!publish_times_.empty() && done - publish_times_.front() > 2000000000) publish_times_.pop_front();
    calibration_ = model.source;
    last_size_ = std::to_string(out_w) + "x" + std::to_string(out_h);
  }

  void decodeError(const Item& it, const phone::Status& s) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++decode_errors_;
    last_decode_error_ = s.describe();
    ROS_WARN_THROTTLE(5.0, "phone_receiver: frame %lu not published: its JPEG does not decode: %s",
                      static_cast<unsigned long>(it.info.seq), s.describe().c_str());
  }

  void onWatchdog(const ros::WallTimerEvent&) {
    const int64_t now = phone::monotonicNs();
    bool stale;
    double age;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const int64_t since = published_ ? last_publish_ns_ : start_ns_;
      age = (now - since) * 1e-9;
      stale = published_ == 0 || age > o_.stale_timeout;
    }
    std_msgs::Bool b;
    b.data = stale;
    stale_pub_.publish(b);
    if (stale != stale_) {
      if (stale)
        ROS_WARN("phone_receiver: camera stale: %s", published_ ? ("no frame for " + std::to_string(age) + " s").c_str()
                                                                : "no frame yet");
      else
        ROS_INFO("phone_receiver: frames flowing");
      stale_ = stale;
    }
    updater_.force_update();
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
    using diagnostic_msgs::DiagnosticStatus;
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<double> ages(ages_ms_.begin(), ages_ms_.end());
    std::vector<double> latency(latency_ms_.begin(), latency_ms_.end());
    const double fps = publish_times_.size() > 1
                           ? (publish_times_.size() - 1) / ((publish_times_.back() - publish_times_.front()) * 1e-9)
                           : 0.0;
    stat.summary(stale_ ? DiagnosticStatus::ERROR : DiagnosticStatus::OK,
                 stale_ ? "camera stale (no frame within ~stale_timeout)" : "frames flowing");
    stat.add("stale", stale_);
    stat.addf("fps", "%.2f", fps);
    stat.addf("frame age p50 (ms)", "%.2f", percentile(ages, 0.5));
    stat.addf("frame age p99 (ms)", "%.2f", percentile(ages, 0.99));
    stat.addf("receive to publish p50 (ms)", "%.2f", percentile(latency, 0.5));
    stat.addf("receive to publish p99 (ms)", "%.2f", percentile(latency, 0.99));
    stat.add("frames published", published_);
    stat.add("frames decoded", decoded_);
    stat.add("frames dropped (latest only)", latest_.dropped());
    stat.add("decode errors", decode_errors_);
    if (!last_decode_error_.empty()) stat.add("last decode error", last_decode_error_);
    stat.add("image size", last_size_);
    stat.add("calibration", calibration_ == phone::CameraModel::Source::kFile    ? "file"
                            : calibration_ == phone::CameraModel::Source::kPhone ? "phone"
                                                                                 : "none (uncalibrated)");
    if (server_) {
      const phone::ServerStats s = server_->stats();
      stat.add("source", s.source_active ? s.source_peer + " (" + s.source_id + ")" : "none");
      stat.add("clock synced", s.clock_valid);
      stat.addf("clock offset (ms)", "%.3f", s.clock_offset_ns * 1e-6);
      stat.addf("clock uncertainty (ms)", "%.3f", s.clock_uncertainty_ns * 1e-6);
      stat.add("clock samples", s.clock_samples);
      stat.add("authentication failures", s.auth_failures);
      uint64_t perr = 0;
      for (const auto& kv : s.protocol_errors) perr += kv.second;
      stat.add("protocol errors", perr);
      for (const auto& kv : s.protocol_errors) stat.add(std::string("protocol error: ") + phone::toString(kv.first), kv.second);
      stat.add("connections", s.connections);
      stat.add("sessions", s.sessions);
      stat.add("busy rejections", s.busy_rejections);
      stat.add("timeouts", s.timeouts);
      stat.add("disconnects", s.disconnects);
      stat.add("frames received", s.frames);
      if (o_.web_port > 0) {
        stat.add("web connections", s.web_connections);
        stat.add("web pages served", s.pages_served);
        stat.add("web errors (TLS, HTTP, WebSocket)", s.web_errors);
        stat.add("WebSocket frames over the limit", s.websocket_oversized);
      }
    } else {
      stat.add("source", o_.url);
      stat.add("reconnects", reconnects_.load());
    }
  }

  ReceiverOptions o_;
  std::vector<uint8_t> key_;
  phone::CameraModel file_model_;
  std::unique_ptr<phone::Server> server_;
  std::shared_ptr<phone::TlsServerContext> tls_;
  phone::LatestFrame<Item> latest_;
  std::atomic<bool> running_{true};
  std::thread source_thread_, publish_thread_;
  ros::Publisher compressed_pub_, raw_pub_, info_pub_, stale_pub_;
  ros::WallTimer watchdog_;
  diagnostic_updater::Updater updater_;
  std::atomic<uint64_t> reconnects_{0};

  std::mutex mutex_;  // guards what follows (publisher thread vs. watchdog / diagnostics)
  int64_t start_ns_ = 0, last_publish_ns_ = 0;
  uint64_t published_ = 0, decode_errors_ = 0;
  std::string last_decode_error_, last_size_ = "-";
  std::deque<double> ages_ms_, latency_ms_;  // the last 300 frames: capture -> published, received -> published
  uint64_t decoded_ = 0;
  std::deque<int64_t> publish_times_;
  phone::CameraModel::Source calibration_ = phone::CameraModel::Source::kNone;
  bool stale_ = true;
  bool warned_uncalibrated_ = false;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "phone_receiver");
  ros::NodeHandle nh, pnh("~");
  uni_nav::ReceiverOptions o;
  uni_nav::ParamReader params(pnh);
  params.allow("diagnostic_period");
  auto problems = params.readAndValidate(o);
  std::vector<uint8_t> key;
  if (o.source == "phone") {
    if (!o.key_file.empty()) {
      bool readable = false;
      const uni_nav::phone::Status s = uni_nav::phone::loadKeyFile(o.key_file, &key, &readable);
      if (!s) problems.push_back("~key_file: " + s.describe());
      else if (readable)
        ROS_WARN("phone_receiver: %s is readable by other users (chmod 600 it)", o.key_file.c_str());
    }
  }
  uni_nav::phone::CameraModel model;
  if (!o.calibration_file.empty()) {
    const uni_nav::phone::Status s = uni_nav::phone::loadCalibrationFile(o.calibration_file, &model);
    if (!s) problems.push_back("~calibration_file: " + s.describe());
  }
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::PhoneReceiverNode node(nh, o, std::move(key), model);
  if (!node.start()) return 1;
  ros::AsyncSpinner spinner(1);
  spinner.start();
  ros::waitForShutdown();
  node.stop();
  return 0;
}
