// The protocol audit behind `uni_audit REC.mcap`: candidate stair traversals and curb transitions in a phone
// recording, for review on video. ROS-free; docs/protocol-audit.md.
//
// Stairs: stepping impulses in the IMU's world-vertical acceleration (signals.h: complementary-filter attitude,
// gravity removed), clustered, together with a height change of at least min_height over the cluster. Curbs: a step
// edge in the LiDAR depth ahead of the rollator (ground-plane profile in a corridor, signals.h) seen over several
// frames, then crossed: the height changes by about that step, in its direction, within a short time. Heights come
// from the trajectory when one is given (a TUM file or a uni_recover PREFIX), else from the IMU alone (double
// integration over each window with zero vertical velocity at its ends; VIO on request: --height-source vio).
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "uni_nav/audit/signals.h"
#include "uni_nav/mcap/status.h"
#include "uni_nav/recording/profile.h"

namespace uni_nav {
namespace audit {

using mcap::Status;
using mcap::StatusCode;

enum class HeightSource { kAuto, kTrajectory, kVio, kImu };
const char* heightSourceName(HeightSource s);  ///< "auto", "trajectory", "vio", "imu"
bool parseHeightSource(const std::string& name, HeightSource* out);

struct StairOptions {
  double impulse_threshold = 1.5;  ///< m/s^2 of |vertical acceleration - its 1 s mean| for a stepping impulse
  double impulse_separation_s = 0.3;
  double cluster_gap_s = 2.5;      ///< impulses closer than this form one cluster
  int min_impulses = 2;            ///< per candidate
  double min_height_m = 0.25;      ///< height change of a traversal (about two steps)
  double margin_s = 1.0;           ///< the window reaches this far beyond the first and last impulse
};

struct CurbOptions {
  double min_step_m = 0.07;       ///< a depth edge at least this high (a curb is 10-20 cm; a ramp has none)
  double max_step_m = 0.35;       ///< higher: not a curb (a wall, an object)
  int min_frames = 3;             ///< depth frames that see the edge (same direction) before it counts
  double track_gap_s = 1.0;       ///< observations further apart start a new track
  double cross_within_s = 4.0;    ///< the crossing follows the last observation within this time
  double crossing_span_s = 1.5;   ///< the height change must happen within this time
  double min_crossing_fraction = 0.5;  ///< of the edge's height, in its direction
  int depth_every = 3;            ///< analyse every n-th depth frame (30 Hz -> 10 Hz)
  StepProfileOptions profile;
};

struct AuditOptions {
  recording::RecordingProfile profile = recording::defaultProfile();
  HeightSource height_source = HeightSource::kAuto;
  std::string trajectory;         ///< a TUM file, or a uni_recover PREFIX (PREFIX.seg<N>.tum); "" none
  double attitude_tau_s = 2.0;
  StairOptions stairs;
  CurbOptions curbs;
  std::string thumbnails_dir;     ///< non-empty: a JPEG of the RGB frame at each candidate goes there
  int thumbnail_width = 640;

  Status validate() const;  ///< every problem, one per line
};

struct Candidate {
  int index = 0;
  std::string type;       ///< "stairs" or "curb"
  std::string direction;  ///< "up" or "down"
  double t_start = 0, t_end = 0, t_key = 0;  ///< recording clock, s; t_key: the frame to look at
  double score = 0;       ///< 0..1
  nlohmann::ordered_json evidence;
  std::string thumbnail;  ///< file name in thumbnails_dir ("" when none)
};

struct AuditReport {
  std::string recording, height_source;
  double t_first = 0, t_last = 0;  ///< recording clock, s
  uint64_t imu_samples = 0, depth_frames = 0, depth_frames_analysed = 0, depth_frames_with_ground = 0;
  uint64_t impulses = 0, depth_step_observations = 0;
  std::vector<Candidate> candidates;
  std::vector<std::string> notes;  ///< what could not be used and why (no depth, trajectory gaps, ...)
  nlohmann::ordered_json toJson(const AuditOptions& options) const;
  std::string toMarkdown() const;
};

/// Reads the recording (IMU, depth + calibration, VIO when asked, RGB for thumbnails) and finds the candidates.
/// kIoError / kNotMcap: unreadable; kInvalidArgument: bad options, no IMU stream, unreadable trajectory.
Status auditRecording(const std::string& path, const AuditOptions& options, AuditReport* report);

/// REC without ".mcap": uni_audit's default output prefix.
std::string defaultOutputPrefix(const std::string& recording);

/// Writes PREFIX.audit.json (report.toJson(options), the text also in *json_text when given) and PREFIX.audit.md
/// (toMarkdown()), each as .partial, renamed when complete. kIoError naming the file; no .partial left behind.
Status writeAuditFiles(const std::string& prefix, const AuditOptions& options, const AuditReport& report,
                       std::string* json_text = nullptr);

struct AuditFilesResult {
  Status status;               ///< the first step that failed
  bool output_failed = false;  ///< that step wrote an output (the thumbnail folder, a report file): kIoError
  std::string json_text;       ///< PREFIX.audit.json's text once written
};
/// What uni_audit does: creates options.thumbnails_dir when set, audits the recording (auditRecording: its codes)
/// and writes the report files under `prefix` (writeAuditFiles).
AuditFilesResult auditToFiles(const std::string& recording, const std::string& prefix, const AuditOptions& options,
                              AuditReport* report);

// --- The detectors on signals (what auditRecording runs; tests call them directly) ---------------------------------

/// A height series: z (m, any origin) at times t (s), increasing.
struct HeightSeries {
  std::vector<double> t, z;
  /// z over [t0, t1] resampled at the times `at` (false when [t0, t1] is not covered: gaps over 0.5 s).
  bool sample(const std::vector<double>& at, std::vector<double>* out) const;
};

/// Heights over a window at the vertical-acceleration sample times [i0, i1]: from `series` when it is non-null and
/// covers the window, else by integrating `vertical` (integrateHeight).
using HeightFn = std::function<std::vector<double>(size_t i0, size_t i1, std::string* source)>;

std::vector<Candidate> findStairCandidates(const std::vector<VerticalSample>& vertical, const HeightFn& heights,
                                           const StairOptions& options, uint64_t* impulses = nullptr);

/// One depth frame's edge (analyzeStepProfile) at time t.
struct StepObservation {
  double t = 0;
  double step_m = 0, distance_m = 0;
};

std::vector<Candidate> findCurbCandidates(const std::vector<StepObservation>& observations,
                                          const std::vector<VerticalSample>& vertical, const HeightFn& heights,
                                          const CurbOptions& options);

/// Stairs and curbs in time order, a curb candidate inside a stair one folded into it, indices assigned.
std::vector<Candidate> mergeCandidates(std::vector<Candidate> stairs, std::vector<Candidate> curbs);

/// Reads a TUM trajectory (t tx ty tz qx qy qz qw; '#' comments) or a uni_recover PREFIX (PREFIX.seg<N>.tum, every
/// segment, sorted by time) into heights (tz: the world is z up).
Status loadTrajectoryHeights(const std::string& path_or_prefix, HeightSeries* out, std::vector<std::string>* files);

}  // namespace audit
}  // namespace uni_nav
