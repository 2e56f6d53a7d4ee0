// The synthetic phone recording: renders the street (scene.h) along the route (route.h), runs the sensor models
// (sensors.h) and streams everything, interleaved in time order, into one MCAP file in the default recording
// profile (docs/recording-profile.md), with the ground truth as attachments. ROS-free. docs/synthetic-recordings.md.
//
// Deterministic: the file is a function of the options alone (same options and seed -> the same bytes, for the same
// build and libraries); nothing reads a clock except the progress callback's caller.
// Memory is bounded: frames are rendered, encoded and handed to the writer one at a time; what grows with the
// duration is the ground-truth text (about 10 MB per recorded hour) and the writer's indexes.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/mcap/records.h"
#include "uni_nav/mcap/status.h"
#include "uni_nav/synth/render.h"
#include "uni_nav/synth/route.h"
#include "uni_nav/synth/scene.h"

namespace uni_nav {
namespace synth {

constexpr const char* kSynthVersion = "0.1.0";
constexpr uint64_t kClockStartNs = 123456000000000ull;        ///< the phone's monotonic clock at the first sample
constexpr uint64_t kStartUnixTimeNs = 1777636800000000000ull;  ///< 2026-05-01T12:00:00Z (metadata only)

struct SynthOptions {
  uint64_t seed = 1;
  double duration_s = 60.0;       ///< recorded time, s, > 0
  std::string out_path;           ///< the .mcap; the TUM ground truth goes beside it (tumPathFor)
  bool audio = false;             ///< /audio, 16 kHz mono pcm-s16
  bool pedestrians = false;       ///< moving pedestrians
  double camera_height_m = 0.40;  ///< rollator 0.40, wheelchair 0.80; in [0.2, 2.0]
  int width = 1280, height = 720;  ///< RGB size (intrinsics scale with the width)
  double fps = 30.0;              ///< RGB, depth, confidence and VIO rate, Hz, in [1, 60]
  /// RGB is ray cast at (width, height) x render_scale and resized (bilinear) to width x height; 1 = full.
  double render_scale = 0.5;
  int jpeg_quality = 85;
  bool write_tum = true;  ///< the TUM file beside the .mcap (it is attached in any case)
  /// Protocol violations in block 0 (RouteOptions; scene.json route.events "violation_*"); default off.
  bool violation_staircase = false;  ///< climbs the door staircase and comes back down
  bool violation_curb = false;       ///< steps down the uncut curb into the road and mounts it again

  // Events that make a recording unusable for trajectory recovery (docs/synthetic-recordings.md, "Events"); all off
  // by default (the files of the options above do not change). Times in s since the start.
  /// The camera covered (a hand over the lens): RGB dark, LiDAR near-range (2-9 cm, medium confidence).
  std::vector<TimeSpan> occlusions;
  /// The rollator carried (no wheel contact): lifted 0.35 m, tilted to look 70 degrees up, swinging, bobbing with
  /// the carrier's steps; lifted and set down over 1 s each. Changes the trajectory (ground truth, VIO, IMU, images).
  std::vector<TimeSpan> carries;
  /// Extra VIO failure segments (frozen or jump, 2-4 s, while walking) at this rate (Poisson), per minute, [0, 30];
  /// 1.7 makes about 35 % of 12 s chunks contain a failure (the paper: 34.9 % of VIO chunks implausible).
  double vio_failures_per_minute = 0.0;

  uni_nav::mcap::Status validate() const;
};

/// The street, the route and the pedestrians of a recording's options (what writeRecording renders).
class SynthWorld {
 public:
  explicit SynthWorld(const SynthOptions& options);
  const StreetScene& scene() const { return scene_; }
  const Route& route() const { return route_; }
  const Pedestrians& pedestrians() const { return pedestrians_; }
  /// The scene of the frame at t (s since the start) as rendered: static street, and pedestrians if enabled.
  void frame(double t, const Eigen::Vector3d& camera, FrameScene* out) const;

 private:
  bool with_pedestrians_;
  StreetScene scene_;
  Route route_;
  Pedestrians pedestrians_;
};

/// The options a recording was made with, from its metadata records "recording" (seed) and "uni_synth" (the rest).
/// kInvalidArgument naming the key when one is missing or unreadable.
uni_nav::mcap::Status optionsFromMetadata(const uni_nav::mcap::KeyValueMap& recording,
                                          const uni_nav::mcap::KeyValueMap& uni_synth, SynthOptions* out);
/// "start:duration,start:duration" <-> spans (s); false for malformed text.
bool parseSpans(const std::string& text, std::vector<TimeSpan>* out);
std::string formatSpans(const std::vector<TimeSpan>& spans);

struct SynthReport {
  uint64_t frames = 0;
  uint64_t messages = 0;
  std::string mcap_path, tum_path;
};

/// foo.mcap -> foo.tum (other names: name + ".tum").
std::string tumPathFor(const std::string& mcap_path);

/// The recording's true RGB intrinsics (drawn from the seed at 1280x720, fx = fy ~ 910, principal point within 4 px
/// of the centre; scaled to width x height, square pixels).
Intrinsics rgbIntrinsics(const SynthOptions& options);
/// The depth camera: 256x192, the RGB camera's geometry on the 4:3 sensor whose 16:9 centre crop the RGB image is.
Intrinsics depthIntrinsics(const Intrinsics& rgb);

/// Progress: recorded seconds done of the total. Called once per camera frame.
using ProgressCallback = std::function<void(double done_s, double total_s)>;

/// Writes the recording (the MCAP under `<out>.partial`, renamed on success; the TUM likewise).
uni_nav::mcap::Status writeRecording(const SynthOptions& options, const ProgressCallback& progress = {},
                                     SynthReport* report = nullptr);

}  // namespace synth
}  // namespace uni_nav
