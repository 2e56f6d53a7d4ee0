// The output of trajectory recovery as its consumers read it (CONTRACTS.md §2): either a recovery PREFIX
// (PREFIX.report.json + PREFIX.seg<N>.tum for each accepted segment, N = the index among all candidate segments) or a
// plain TUM file (uni_synth's rec.tum beside rec.mcap: one accepted segment, index 0). ROS-free.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "uni_nav/trajectory/tum.h"

namespace uni_nav {
namespace trajectory {

struct RecoveredSegment {
  int index = 0;                 ///< among all candidate segments (the N of PREFIX.seg<N>.tum)
  bool accepted = false;
  std::string reason;            ///< rejected: "<code>: <text>" ("" when accepted)
  std::string reason_code;       ///< the first token before ':' ("" when accepted)
  double t_start = 0, t_end = 0; ///< s, recording clock (from the report; from the poses for a plain TUM)
  std::string file;              ///< the segment's TUM (accepted only)
  TumTrajectory trajectory;      ///< read from `file` (accepted only)
};

struct RecoveryOutput {
  std::string source;            ///< what was given: PREFIX or FILE.tum
  bool from_report = false;      ///< a PREFIX with its report.json (false: a plain TUM)
  std::string report_path;       ///< PREFIX.report.json
  std::string recording;         ///< the report's "recording" ("" for a plain TUM)
  std::string backend;           ///< the report's "backend" ("ground truth / plain TUM" for a TUM file)
  std::vector<RecoveredSegment> segments;  ///< in index order

  size_t acceptedCount() const;
  /// "2 rejected: #0 too_short: ..., #3 no_metric_support: ..." (for error messages).
  std::string rejectedSummary() const;
};

/// Reads `source`: a path ending in ".tum" is a plain TUM file; otherwise `source` is a PREFIX and PREFIX.report.json
/// must exist (its accepted segments' "file" entries, relative names resolved beside the report, else
/// PREFIX.seg<N>.tum). Errors name the file and the reason (kIoError: missing / unreadable; kInvalidRecord: a report
/// that is not JSON or misses "segments", a segment without index / accepted, a TUM that does not parse or is
/// empty). A report whose "format" is not "uni_recover report ..." is refused.
Status loadRecoveryOutput(const std::string& source, RecoveryOutput* out);

}  // namespace trajectory
}  // namespace uni_nav
