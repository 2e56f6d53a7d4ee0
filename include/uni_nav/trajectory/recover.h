// The whole recovery job behind `uni_recover`: a recording (or a TUM RGB-D folder) -> frames -> windows -> a
// backend -> the pipeline -> PREFIX.seg<N>.tum per accepted segment + PREFIX.report.json / .md (CONTRACTS.md §2,
// docs/trajectory-recovery.md), every output written as .partial and renamed at the end. Also the export of the
// windows' frames for DA3 on a GPU machine. ROS-free.
#pragma once

#include <nlohmann/json.hpp>

#include <functional>
#include <string>
#include <vector>

#include "uni_nav/trajectory/estimators.h"
#include "uni_nav/trajectory/pipeline.h"
#include "uni_nav/trajectory/source.h"

namespace uni_nav {
namespace trajectory {

constexpr const char* kRecoverVersion = "0.1.0";

struct RecoverJob {
  std::string input;       ///< .mcap recording or TUM RGB-D folder
  std::string out_prefix;  ///< PREFIX of PREFIX.seg<N>.tum, PREFIX.report.json, PREFIX.report.md
  std::string backend;     ///< estimatorNames()
  RecoveryOptions options;
  EstimatorOptions estimator;
  SourceOptions source;    ///< its selection is replaced by options.selection
  bool write_vio = false;  ///< also PREFIX.vio.tum: the recording's VIO at the selected frames, as recorded
};

struct RecoverResult {
  bool input_error = false;  ///< the input could not be opened or read (tools: exit 2)
  nlohmann::ordered_json report;
  std::vector<std::string> files;  ///< written, final names
  int candidates = 0, accepted = 0;
};

/// done_s / total_s of the recording read; the pipeline's summary so far.
using RecoverProgress = std::function<void(double done_s, double total_s, const nlohmann::ordered_json& summary)>;

/// Runs the job. Not ok: invalid options or backend (kInvalidArgument), unreadable input (result->input_error),
/// outputs that cannot be written (kIoError). A recording whose segments are all rejected is ok (the report says).
Status recoverTrajectory(const RecoverJob& job, const RecoverProgress& progress, RecoverResult* result);

/// Writes the frames of every window (DIR/window_N/window.json + frames/) for scripts/da3_predict.py, with the
/// same selection and layout as recoverTrajectory(). *windows: how many.
Status exportWindows(const std::string& input, const std::string& dir, const RecoveryOptions& options,
                     SourceOptions source, const RecoverProgress& progress, int* windows, bool* input_error);

/// The Markdown summary of a report (PREFIX.report.md).
std::string reportMarkdown(const nlohmann::ordered_json& report);

}  // namespace trajectory
}  // namespace uni_nav
