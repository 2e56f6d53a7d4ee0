// The private parameters (~name) of the nodes, one options struct per node (ROS-free).
//
// Every struct here (and PolicyNodeOptions in uni_nav/policy/node_options.h) has
//   template <class V> void visitParams(V&& v)   v("name", field) for every ~name the node reads, and nothing else
//   std::vector<std::string> validate() const    every problem, each naming its parameter; empty when valid
// The field initialisers are the defaults. The node reads its struct with ParamReader::read(), which goes through
// visitParams (uni_nav/ros/params.h), and config_defaults_test loads every config/*.yaml and requires it to list
// exactly these names with these defaults: visitParams is the one list of a node's parameters.
// Field types: double, int, bool, std::string, std::vector<std::string>.
#pragma once

#include <string>
#include <vector>

#include "uni_nav/chair_simulator.h"
#include "uni_nav/deadman_mux.h"
#include "uni_nav/joystick.h"
#include "uni_nav/phone/protocol.h"
#include "uni_nav/waypoint_controller.h"

namespace uni_nav {

/// A js_event device read by a thread (joystick_node, or deadman_mux_node with ~joy_device).
struct JoystickDeviceOptions {
  std::string device = "/dev/input/js0";  ///< any path that yields js_event records (a device node, or a FIFO)
  double deadzone = 0.05;                 ///< axis dead zone, rescaled like the ROS joy driver, in [0, 1)
  double reopen_backoff_min = 0.1;        ///< s, first wait before reopening a lost device, > 0
  double reopen_backoff_max = 2.0;        ///< s, longest wait (doubles each failed try), >= reopen_backoff_min

  std::vector<std::string> validate() const;
};

/// joystick_node: config/joystick.yaml.
struct JoystickNodeOptions {
  JoystickDeviceOptions device;
  double autorepeat_rate = 20.0;  ///< Hz; Joy is also published after every batch of events, > 0
  std::string frame_id = "joy";

  template <class V>
  void visitParams(V&& v) {
    v("device", device.device);
    v("autorepeat_rate", autorepeat_rate);
    v("deadzone", device.deadzone);
    v("frame_id", frame_id);
    v("reopen_backoff_min", device.reopen_backoff_min);
    v("reopen_backoff_max", device.reopen_backoff_max);
  }
  std::vector<std::string> validate() const;
};

/// deadman_mux_node: config/deadman_mux.yaml. The deprecated ~inhibit_topic is read by the node itself (not here):
/// it is added to inhibit_topics with a warning.
struct DeadmanMuxNodeOptions {
  DeadmanMuxOptions mux;                    ///< use_inhibit is set from inhibit_topics (stopTopics())
  bool policy_stamped = false;              ///< cmd_vel_policy is geometry_msgs/TwistStamped
  std::vector<std::string> inhibit_topics;  ///< stop inputs (std_msgs/Bool); empty: none
  /// Publishers (node names, relative ones resolved in the mux's namespace) whose Joy is accepted; empty: any. ROS 1
  /// has no authentication, so anything on the network can publish joy: name the joystick driver here.
  std::vector<std::string> joy_publishers;
  /// "": Joy from the joy topic. A js_event device (e.g. /dev/input/js0): the mux reads it itself, the enable button
  /// never crosses the network, the joy topic is not subscribed, and the mux publishes what it reads on joy.
  std::string joy_device;
  double joy_deadzone = 0.05;  ///< ~joy_device only: axis dead zone, in [0, 1)

  template <class V>
  void visitParams(V&& v) {
    v("rate", mux.rate);
    v("joy_timeout", mux.joy_timeout);
    v("policy_timeout", mux.policy_timeout);
    v("enable_button", mux.enable_button);
    v("teleop_enable_button", mux.teleop_enable_button);
    v("teleop_axis_linear", mux.teleop_axis_linear);
    v("teleop_axis_angular", mux.teleop_axis_angular);
    v("teleop_scale_linear", mux.teleop_scale_linear);
    v("teleop_scale_angular", mux.teleop_scale_angular);
    v("teleop_deadzone", mux.teleop_deadzone);
    v("max_linear", mux.max_linear);
    v("max_reverse", mux.max_reverse);
    v("max_angular", mux.max_angular);
    v("max_linear_accel", mux.max_linear_accel);
    v("max_linear_decel", mux.max_linear_decel);
    v("max_angular_accel", mux.max_angular_accel);
    v("max_angular_decel", mux.max_angular_decel);
    v("actuation_threshold", mux.actuation_threshold);
    v("policy_stamped", policy_stamped);
    v("inhibit_topics", inhibit_topics);
    v("inhibit_timeout", mux.inhibit_timeout);
    v("joy_publishers", joy_publishers);
    v("joy_device", joy_device);
    v("joy_deadzone", joy_deadzone);
  }
  std::vector<std::string> validate() const;
  /// The stop-input topics: inhibit_topics with duplicates once, plus `deprecated` (the old ~inhibit_topic) first when
  /// set.
  std::vector<std::string> stopTopics(const std::string& deprecated = "") const;
  /// The device reader's options for ~joy_device.
  JoystickDeviceOptions deviceOptions() const;
};

/// waypoint_controller_node: config/waypoint_controller.yaml.
struct WaypointControllerNodeOptions {
  WaypointControllerOptions controller;  ///< its mode is set from `mode` (controllerOptions())
  std::string mode = "geometric";        ///< geometric | reference
  std::string base_frame = "base_link";  ///< waypoints in another frame are transformed into it with tf2
  bool stamped = false;                  ///< publish geometry_msgs/TwistStamped on cmd_vel_policy

  template <class V>
  void visitParams(V&& v) {
    v("rate", controller.rate);
    v("mode", mode);
    v("base_frame", base_frame);
    v("waypoint_period", controller.waypoint_period);
    v("max_linear_speed", controller.max_linear_speed);
    v("actuation_threshold", controller.actuation_threshold);
    v("max_angular_speed", controller.max_angular_speed);
    v("rotate_in_place_threshold", controller.rotate_in_place_threshold);
    v("rotate_gain", controller.rotate_gain);
    v("max_linear_accel", controller.max_linear_accel);
    v("max_linear_decel", controller.max_linear_decel);
    v("max_angular_accel", controller.max_angular_accel);
    v("max_angular_decel", controller.max_angular_decel);
    v("allow_reverse", controller.allow_reverse);
    v("waypoint_timeout", controller.waypoint_timeout);
    v("reference_dt", controller.reference_dt);
    v("stamped", stamped);
  }
  std::vector<std::string> validate() const;
  WaypointControllerOptions controllerOptions() const;
};

/// chair_monitor_node (no config file: two parameters).
struct ChairMonitorOptions {
  double interval = 1.0;  ///< s between status lines, > 0
  double duration = 0.0;  ///< s until the summary and exit; 0: until shutdown

  template <class V>
  void visitParams(V&& v) {
    v("interval", interval);
    v("duration", duration);
  }
  std::vector<std::string> validate() const;
};

/// sim_chair_node: config/sim_chair.yaml.
struct SimChairNodeOptions {
  ChairSimulatorOptions chair;
  double rate = 50.0;  ///< Hz, odometry and tf output rate, > 0
  std::string odom_frame = "odom";
  std::string base_frame = "base_link";
  bool publish_tf = true;
  double initial_x = 0.0, initial_y = 0.0, initial_yaw = 0.0;  ///< m, m, rad: start pose in odom_frame
  /// The synthetic street as the ground (docs/closed-loop-simulation.md).
  struct Street {
    int seed = -1;                 ///< uni_synth --seed of the street, >= 0; -1: none (flat ground, no events)
    double length = 500.0;         ///< m of street laid out along x (as sim_camera_node's ~street_length)
    double max_step_height = 0.04; ///< m, TraversabilityOptions::max_step_height
    bool markers = true;           ///< publish the street as rviz markers on ~street_markers (latched)
    double markers_radius = 80.0;  ///< m (in x) of street published as markers around the start, (0, 260]
  } street;

  template <class V>
  void visitParams(V&& v) {
    v("rate", rate);
    v("odom_frame", odom_frame);
    v("base_frame", base_frame);
    v("publish_tf", publish_tf);
    v("initial_x", initial_x);
    v("initial_y", initial_y);
    v("initial_yaw", initial_yaw);
    v("max_linear_speed", chair.max_linear_speed);
    v("max_reverse_speed", chair.max_reverse_speed);
    v("max_angular_speed", chair.max_angular_speed);
    v("max_linear_accel", chair.max_linear_accel);
    v("max_linear_decel", chair.max_linear_decel);
    v("max_angular_accel", chair.max_angular_accel);
    v("max_angular_decel", chair.max_angular_decel);
    v("cmd_timeout", chair.cmd_timeout);
    v("linear_dead_band", chair.linear_dead_band);
    v("angular_dead_band", chair.angular_dead_band);
    v("max_step", chair.max_step);
    v("street_seed", street.seed);
    v("street_length", street.length);
    v("max_step_height", street.max_step_height);
    v("street_markers", street.markers);
    v("street_markers_radius", street.markers_radius);
  }
  std::vector<std::string> validate() const;
};

/// mcap_replay_node (no config file: set per launch).
struct ReplayOptions {
  std::string file;
  double rate = 1.0;      ///< playback speed factor, > 0
  double start = 0.0;     ///< s from the first message
  double duration = 0.0;  ///< s; 0 = to the end
  bool loop = false;
  bool publish_clock = true;
  double clock_rate = 100.0;  ///< Hz of /clock while waiting between messages
  bool start_paused = false;
  int queue_size = 10;
  std::vector<std::string> topics;   ///< include only these (empty: all)
  std::vector<std::string> exclude;  ///< never these
  std::string topic_prefix;          ///< prepended to every published topic
  double delay = 0.5;                ///< s to wait after advertising, before the first message
  std::string profile = "auto";      ///< auto | default | none | a recording profile YAML file
  bool decode_rgb = true;            ///< recording mode: also publish the decoded RGB image

  template <class V>
  void visitParams(V&& v) {
    v("file", file);
    v("rate", rate);
    v("start", start);
    v("duration", duration);
    v("loop", loop);
    v("publish_clock", publish_clock);
    v("clock_rate", clock_rate);
    v("start_paused", start_paused);
    v("queue_size", queue_size);
    v("topics", topics);
    v("exclude", exclude);
    v("topic_prefix", topic_prefix);
    v("delay", delay);
    v("profile", profile);
    v("decode_rgb", decode_rgb);
  }
  std::vector<std::string> validate() const;
};

/// phone_receiver_node: config/phone_receiver.yaml. (The key and calibration files are read by the node.)
struct ReceiverOptions {
  std::string source = "phone";  ///< phone | opencv
  std::string url;               ///< opencv: http://.../video.mjpg, rtsp://..., /dev/video0
  std::string bind_address = "0.0.0.0";
  int port = 5600;
  std::string key_file;
  int max_frame_bytes = static_cast<int>(phone::kDefaultMaxPayload);
  int decode_scale = 1;
  std::string frame_id = "camera_optical";
  std::string calibration_file;
  double stale_timeout = 0.5;
  double stale_rate = 10.0;
  double handshake_timeout = 3.0;
  double idle_timeout = 3.0;
  double ping_interval = 0.25;
  double takeover_silence = 1.0;
  double open_timeout = 5.0;  ///< opencv: open / read timeouts
  double reconnect_max = 5.0;
  int jpeg_quality = 90;  ///< opencv: compressed topic of decoded sources
  // The phone's browser as the camera (docs/phone-protocol.md, "WebSocket transport"): off unless web_port is set.
  int web_port = 0;           ///< HTTPS page + WebSocket port; 0 = off
  std::string web_host;       ///< host in the printed URL / QR code; empty: this machine's first non-loopback IPv4
  std::string tls_cert_file;  ///< PEM certificate (chain); empty with tls_key_file: self-signed, made in tls_dir
  std::string tls_key_file;   ///< its PEM private key
  std::string tls_dir;        ///< where the self-signed one lives; empty: $ROS_HOME/uni_nav (~/.ros/uni_nav)
  bool web_qr = true;         ///< print the page URL as a QR code (Debian's qrencode, when installed)

  template <class V>
  void visitParams(V&& v) {
    v("source", source);
    v("url", url);
    v("bind_address", bind_address);
    v("port", port);
    v("key_file", key_file);
    v("max_frame_bytes", max_frame_bytes);
    v("decode_scale", decode_scale);
    v("frame_id", frame_id);
    v("calibration_file", calibration_file);
    v("stale_timeout", stale_timeout);
    v("stale_rate", stale_rate);
    v("handshake_timeout", handshake_timeout);
    v("idle_timeout", idle_timeout);
    v("ping_interval", ping_interval);
    v("takeover_silence", takeover_silence);
    v("open_timeout", open_timeout);
    v("reconnect_max", reconnect_max);
    v("jpeg_quality", jpeg_quality);
    v("web_port", web_port);
    v("web_host", web_host);
    v("tls_cert_file", tls_cert_file);
    v("tls_key_file", tls_key_file);
    v("tls_dir", tls_dir);
    v("web_qr", web_qr);
  }
  std::vector<std::string> validate() const;
};

/// sim_camera_node: config/sim_camera.yaml. The view fields are uni_nav::synth::ViewOptions' (the node checks them
/// with ViewOptions::validate() as well); the key file is read by the node.
struct SimCameraNodeOptions {
  int seed = 1;                  ///< the synthetic street (uni_synth --seed), >= 0; sim_chair_node's ~street_seed
  double street_length = 500.0;  ///< m of street laid out along x from the origin
  int width = 640, height = 360; ///< px
  double render_scale = 0.5;     ///< ray cast at this fraction of the size, resized bilinearly, (0, 1]
  int jpeg_quality = 85;         ///< [1, 100]
  double rate = 10.0;            ///< Hz, (0, 60]
  std::string world_frame = "odom", camera_frame = "camera_optical";
  double pose_timeout = 1.0;     ///< s, > 0
  std::string host = "127.0.0.1";
  int port = 5600;
  std::string key_file;          ///< required
  std::string client_id = "sim_camera";
  double clock_offset = 1000.0;  ///< s, the simulated phone clock - this machine's monotonic clock
  double jitter_ms = 0.0;        ///< >= 0
  bool intrinsics = true;

  template <class V>
  void visitParams(V&& v) {
    v("seed", seed);
    v("street_length", street_length);
    v("width", width);
    v("height", height);
    v("render_scale", render_scale);
    v("jpeg_quality", jpeg_quality);
    v("rate", rate);
    v("world_frame", world_frame);
    v("camera_frame", camera_frame);
    v("pose_timeout", pose_timeout);
    v("host", host);
    v("port", port);
    v("key_file", key_file);
    v("client_id", client_id);
    v("clock_offset", clock_offset);
    v("jitter_ms", jitter_ms);
    v("intrinsics", intrinsics);
  }
  /// The node's own checks (not the key file's contents, not ViewOptions::validate()).
  std::vector<std::string> validate() const;
};

}  // namespace uni_nav
