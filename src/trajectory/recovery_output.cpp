#include "uni_nav/trajectory/recovery_output.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace uni_nav {
namespace trajectory {

namespace {

bool endsWith(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

std::string dirOf(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

double seconds(uint64_t ns) { return static_cast<double>(ns) * 1e-9; }

Status invalid(const std::string& file, const std::string& what) {
  return Status(StatusCode::kInvalidRecord, file + ": " + what);
}

Status readSegmentTum(const std::string& path, RecoveredSegment* seg) {
  Status s = readTum(path, &seg->trajectory);
  if (!s) return s;
  if (seg->trajectory.poses.empty()) return invalid(path, "no pose in the trajectory file");
  return Status::ok();
}

}  // namespace

size_t RecoveryOutput::acceptedCount() const {
  size_t n = 0;
  for (const auto& s : segments) n += s.accepted ? 1 : 0;
  return n;
}

std::string RecoveryOutput::rejectedSummary() const {
  std::string out;
  size_t n = 0;
  for (const auto& s : segments) {
    if (s.accepted) continue;
    out += (n++ ? ", #" : "#") + std::to_string(s.index) + " " + (s.reason.empty() ? "(no reason given)" : s.reason);
  }
  return std::to_string(n) + " rejected" + (n ? ": " + out : "");
}

Status loadRecoveryOutput(const std::string& source, RecoveryOutput* out) {
  RecoveryOutput r;
  r.source = source;
  if (endsWith(source, ".tum")) {
    r.backend = "plain TUM";
    RecoveredSegment seg;
    seg.index = 0;
    seg.accepted = true;
    seg.file = source;
    Status s = readSegmentTum(source, &seg);
    if (!s) return s;
    seg.t_start = seconds(seg.trajectory.poses.front().stamp_ns);
    seg.t_end = seconds(seg.trajectory.poses.back().stamp_ns);
    r.segments.push_back(std::move(seg));
    *out = std::move(r);
    return Status::ok();
  }
  r.from_report = true;
  r.report_path = source + ".report.json";
  std::ifstream in(r.report_path, std::ios::binary);
  if (!in)
    return Status(StatusCode::kIoError, r.report_path + ": cannot open (" + std::strerror(errno) +
                                            "); give a recovery PREFIX (PREFIX.report.json + PREFIX.seg<N>.tum) or a "
                                            "FILE.tum");
  std::ostringstream text;
  text << in.rdbuf();
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.str());
  } catch (const std::exception& e) {
    return invalid(r.report_path, std::string("not JSON: ") + e.what());
  }
  if (!j.is_object()) return invalid(r.report_path, "not a JSON object");
  const std::string format = j.value("format", std::string());
  if (format.rfind("uni_recover report", 0) != 0)
    return invalid(r.report_path, "\"format\" is '" + format + "', expected \"uni_recover report 1\"");
  r.recording = j.value("recording", std::string());
  r.backend = j.value("backend", std::string());
  if (!j.contains("segments") || !j["segments"].is_array()) return invalid(r.report_path, "no \"segments\" array");
  const std::string dir = dirOf(r.report_path);
  size_t k = 0;
  for (const auto& js : j["segments"]) {
    const std::string where = "segments[" + std::to_string(k++) + "]";
    if (!js.is_object() || !js.contains("index") || !js["index"].is_number_integer() || !js.contains("accepted") ||
        !js["accepted"].is_boolean())
      return invalid(r.report_path, where + ": needs an integer \"index\" and a boolean \"accepted\"");
    RecoveredSegment seg;
    seg.index = js["index"].get<int>();
    seg.accepted = js["accepted"].get<bool>();
    if (js.contains("reason") && js["reason"].is_string()) seg.reason = js["reason"].get<std::string>();
    seg.reason_code = seg.reason.substr(0, seg.reason.find(':'));
    if (js.contains("t_start") && js["t_start"].is_number()) seg.t_start = js["t_start"].get<double>();
    if (js.contains("t_end") && js["t_end"].is_number()) seg.t_end = js["t_end"].get<double>();
    if (seg.accepted) {
      seg.reason.clear();
      seg.reason_code.clear();
      // The segment files lie beside the report (PREFIX.seg<N>.tum): the report's "file" by its name beside the
      // report first, then as written (absolute, or relative to the working directory), then PREFIX.seg<N>.tum.
      const std::string given = js.contains("file") && js["file"].is_string() ? js["file"].get<std::string>() : "";
      std::vector<std::string> candidates;
      if (!given.empty()) {
        if (given[0] != '/') candidates.push_back(dir + given.substr(given.rfind('/') + 1));
        candidates.push_back(given);
      }
      candidates.push_back(source + ".seg" + std::to_string(seg.index) + ".tum");
      std::string file = candidates.front();
      for (const std::string& c : candidates) {
        if (std::ifstream(c)) {
          file = c;
          break;
        }
      }
      seg.file = file;
      Status s = readSegmentTum(file, &seg);
      if (!s) return Status(s.code, s.message + " (accepted segment " + std::to_string(seg.index) + " of " +
                                        r.report_path + ")");
    }
    for (const auto& other : r.segments)
      if (other.index == seg.index)
        return invalid(r.report_path, where + ": segment index " + std::to_string(seg.index) + " appears twice");
    r.segments.push_back(std::move(seg));
  }
  std::sort(r.segments.begin(), r.segments.end(),
            [](const RecoveredSegment& a, const RecoveredSegment& b) { return a.index < b.index; });
  *out = std::move(r);
  return Status::ok();
}

}  // namespace trajectory
}  // namespace uni_nav
