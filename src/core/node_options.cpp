#include "uni_nav/node_options.h"

#include <algorithm>
#include <cmath>

#include "format.h"

namespace uni_nav {

using detail::format;

namespace {

void append(std::vector<std::string>& to, const std::vector<std::string>& more) {
  to.insert(to.end(), more.begin(), more.end());
}

void positive(std::vector<std::string>& p, const char* name, double v) {
  if (!(v > 0.0) || !std::isfinite(v)) p.push_back(format("~%s must be a finite number > 0 (got %g)", name, v));
}

void noEmptyNames(std::vector<std::string>& p, const char* name, const std::vector<std::string>& names) {
  for (const auto& n : names)
    if (n.empty()) p.push_back(format("~%s: an empty name", name));
}

}  // namespace

std::vector<std::string> JoystickDeviceOptions::validate() const {
  std::vector<std::string> p;
  if (device.empty()) p.push_back("~device must not be empty");
  if (!(deadzone >= 0.0 && deadzone < 1.0)) p.push_back(format("~deadzone must be in [0, 1) (got %g)", deadzone));
  positive(p, "reopen_backoff_min", reopen_backoff_min);
  if (!(reopen_backoff_max >= reopen_backoff_min) || !std::isfinite(reopen_backoff_max))
    p.push_back("~reopen_backoff_max must be >= ~reopen_backoff_min");
  return p;
}

std::vector<std::string> JoystickNodeOptions::validate() const {
  std::vector<std::string> p = device.validate();
  positive(p, "autorepeat_rate", autorepeat_rate);
  if (frame_id.empty()) p.push_back("~frame_id must not be empty");
  return p;
}

std::vector<std::string> DeadmanMuxNodeOptions::validate() const {
  std::vector<std::string> p = mux.validate();
  noEmptyNames(p, "inhibit_topics", inhibit_topics);
  noEmptyNames(p, "joy_publishers", joy_publishers);
  if (!joy_device.empty() && !joy_publishers.empty())
    p.push_back("~joy_publishers has no effect with ~joy_device (the joy topic is not read): leave it empty");
  if (!(joy_deadzone >= 0.0 && joy_deadzone < 1.0))
    p.push_back(format("~joy_deadzone must be in [0, 1) (got %g)", joy_deadzone));
  return p;
}

std::vector<std::string> DeadmanMuxNodeOptions::stopTopics(const std::string& deprecated) const {
  std::vector<std::string> out;
  if (!deprecated.empty()) out.push_back(deprecated);
  for (const auto& t : inhibit_topics)
    if (!t.empty() && std::find(out.begin(), out.end(), t) == out.end()) out.push_back(t);
  return out;
}

JoystickDeviceOptions DeadmanMuxNodeOptions::deviceOptions() const {
  JoystickDeviceOptions d;
  d.device = joy_device;
  d.deadzone = joy_deadzone;
  return d;
}

std::vector<std::string> WaypointControllerNodeOptions::validate() const {
  std::vector<std::string> p;
  ControllerMode m;
  if (!parseControllerMode(mode, &m))
    p.push_back("~mode must be \"geometric\" or \"reference\" (got \"" + mode + "\")");
  if (base_frame.empty()) p.push_back("~base_frame must not be empty");
  append(p, controller.validate());
  return p;
}

WaypointControllerOptions WaypointControllerNodeOptions::controllerOptions() const {
  WaypointControllerOptions o = controller;
  parseControllerMode(mode, &o.mode);
  return o;
}

std::vector<std::string> ChairMonitorOptions::validate() const {
  std::vector<std::string> p;
  if (!(interval > 0.0)) p.push_back("~interval must be > 0");
  if (!(duration >= 0.0)) p.push_back("~duration must be >= 0 (0: until shutdown)");
  return p;
}

std::vector<std::string> SimChairNodeOptions::validate() const {
  std::vector<std::string> p;
  if (!(rate > 0.0) || !std::isfinite(rate)) p.push_back("~rate must be a finite number > 0");
  if (odom_frame.empty()) p.push_back("~odom_frame must not be empty");
  if (base_frame.empty()) p.push_back("~base_frame must not be empty");
  if (!odom_frame.empty() && odom_frame == base_frame) p.push_back("~odom_frame and ~base_frame must differ");
  if (!std::isfinite(initial_x) || !std::isfinite(initial_y) || !std::isfinite(initial_yaw))
    p.push_back("~initial_x, ~initial_y, ~initial_yaw must be finite");
  append(p, chair.validate());
  if (street.seed < -1) p.push_back("~street_seed must be >= 0 (a street) or -1 (none)");
  if (!(street.length > 0.0) || !std::isfinite(street.length) || street.length > 1e5)
    p.push_back("~street_length must be in (0, 100000] m");
  if (!(street.max_step_height > 0.0) || !std::isfinite(street.max_step_height))
    p.push_back("~max_step_height must be a finite number > 0");
  if (!(street.markers_radius > 0.0) || !std::isfinite(street.markers_radius) || street.markers_radius > 260.0)
    p.push_back("~street_markers_radius must be in (0, 260] m");
  return p;
}

std::vector<std::string> ReplayOptions::validate() const {
  std::vector<std::string> p;
  if (file.empty()) p.push_back("~file (the MCAP recording) must be set");
  if (!(rate > 0.0)) p.push_back("~rate must be > 0");
  if (!(start >= 0.0)) p.push_back("~start must be >= 0");
  if (!(duration >= 0.0)) p.push_back("~duration must be >= 0 (0: to the end)");
  if (!(clock_rate > 0.0)) p.push_back("~clock_rate must be > 0");
  if (queue_size < 1) p.push_back("~queue_size must be >= 1");
  if (!(delay >= 0.0)) p.push_back("~delay must be >= 0");
  return p;
}

std::vector<std::string> ReceiverOptions::validate() const {
  std::vector<std::string> p;
  auto positive_s = [&p](const char* name, double v) {
    if (!(v > 0.0) || !std::isfinite(v)) p.push_back(std::string("~") + name + " must be > 0");
  };
  if (source != "phone" && source != "opencv") p.push_back("~source must be 'phone' or 'opencv'");
  if (source == "opencv" && url.empty())
    p.push_back("~url must be set for ~source opencv (http://host/video.mjpg, rtsp://..., /dev/video0)");
  if (port < 0 || port > 65535) p.push_back("~port must be in [0, 65535]");
  if (web_port < 0 || web_port > 65535) p.push_back("~web_port must be in [0, 65535] (0: no web page)");
  if (web_port != 0 && web_port == port) p.push_back("~web_port must differ from ~port");
  if (web_port != 0 && source != "phone") p.push_back("~web_port needs ~source phone");
  if (tls_cert_file.empty() != tls_key_file.empty())
    p.push_back("~tls_cert_file and ~tls_key_file go together (both empty: a self-signed certificate)");
  if (decode_scale != 1 && decode_scale != 2 && decode_scale != 4 && decode_scale != 8)
    p.push_back("~decode_scale must be 1, 2, 4 or 8");
  if (max_frame_bytes < 1024) p.push_back("~max_frame_bytes must be >= 1024");
  if (frame_id.empty()) p.push_back("~frame_id must not be empty");
  if (jpeg_quality < 1 || jpeg_quality > 100) p.push_back("~jpeg_quality must be in [1, 100]");
  positive_s("stale_timeout", stale_timeout);
  positive_s("stale_rate", stale_rate);
  positive_s("handshake_timeout", handshake_timeout);
  positive_s("idle_timeout", idle_timeout);
  positive_s("ping_interval", ping_interval);
  positive_s("takeover_silence", takeover_silence);
  positive_s("open_timeout", open_timeout);
  positive_s("reconnect_max", reconnect_max);
  if (source == "phone" && key_file.empty())
    p.push_back(
        "~key_file must name the pre-shared key (e.g. `openssl rand -hex 32 > phone.key`): frames are "
        "accepted only from a phone that holds it");
  return p;
}

std::vector<std::string> SimCameraNodeOptions::validate() const {
  std::vector<std::string> p;
  if (seed < 0) p.push_back("~seed must be >= 0");
  if (!(rate > 0.0 && rate <= 60.0)) p.push_back("~rate must be in (0, 60] Hz");
  if (world_frame.empty() || camera_frame.empty()) p.push_back("~world_frame and ~camera_frame are needed");
  if (port < 1 || port > 65535) p.push_back("~port must be in [1, 65535]");
  if (!std::isfinite(clock_offset)) p.push_back("~clock_offset must be finite");
  if (!(jitter_ms >= 0.0) || !std::isfinite(jitter_ms)) p.push_back("~jitter_ms must be >= 0");
  if (!(pose_timeout > 0.0)) p.push_back("~pose_timeout must be > 0");
  if (key_file.empty()) p.push_back("~key_file is required (the receiver's pre-shared key)");
  return p;
}

}  // namespace uni_nav
