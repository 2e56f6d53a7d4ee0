#include "uni_nav/trajectory/recover.h"

#include "backend_util.h"

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <regex>
#include <set>

#include "uni_nav/trajectory/da3_estimator.h"
#include "uni_nav/trajectory/tum.h"

namespace uni_nav {
namespace trajectory {

using json = nlohmann::ordered_json;
namespace fs = std::filesystem;

namespace {

std::string segPath(const std::string& prefix, int n) { return prefix + ".seg" + std::to_string(n) + ".tum"; }

Status renameTo(const std::string& partial, const std::string& path) {
  std::error_code ec;
  fs::rename(partial, path, ec);
  if (ec) return Status(StatusCode::kIoError, "cannot rename " + partial + " to " + path + ": " + ec.message());
  return Status::ok();
}

Status openSource(const std::string& input, SourceOptions so, const RecoveryOptions& options,
                  std::unique_ptr<FrameSource>* src, bool* input_error) {
  so.selection = options.selection;
  const std::vector<std::string> sp = so.validate();
  if (!sp.empty()) return Status(StatusCode::kInvalidArgument, joinProblems(sp));
  Status st = openFrameSource(input, so, src);
  if (!st) *input_error = true;
  return st;
}

}  // namespace

Status recoverTrajectory(const RecoverJob& job, const RecoverProgress& progress, RecoverResult* result) {
  *result = RecoverResult();
  const std::vector<std::string> problems = job.options.validate();
  if (!problems.empty()) return Status(StatusCode::kInvalidArgument, joinProblems(problems));
  if (job.out_prefix.empty()) return Status(StatusCode::kInvalidArgument, "no output prefix");
  EstimatorOptions eo = job.estimator;
  eo.vio_check = job.options.vio_check;
  std::unique_ptr<WindowEstimator> estimator;
  Status st = makeEstimator(job.backend, eo, &estimator);
  if (!st) return st;

  SourceOptions so = job.source;
  so.decode_rgb = estimator->needsRgb();
  std::unique_ptr<FrameSource> src;
  if (!(st = openSource(job.input, so, job.options, &src, &result->input_error))) return st;

  const fs::path parent = fs::path(job.out_prefix).parent_path();
  std::error_code ec;
  if (!parent.empty()) fs::create_directories(parent, ec);
  if (ec) return Status(StatusCode::kIoError, parent.string() + ": cannot create: " + ec.message());

  // Accepted segments are written as .partial at once (memory), renamed at the end.
  std::vector<std::pair<std::string, std::string>> partials;  // partial, final
  std::map<int, std::string> files;
  auto sink = [&](const Segment& s) -> Status {
    if (!s.accepted) return Status::ok();
    std::string text;
    char buf[512];
    std::snprintf(buf, sizeof(buf),
                  "# uni_recover %s backend %s segment %d scale %.9g recording %s\n"
                  "# world_from_camera_optical (x right, y down, z forward) in a REP-103 world: z up (gravity: %s), "
                  "x = the first camera's heading, origin = the first camera; metres; t = recording clock, s\n"
                  "# timestamp tx ty tz qx qy qz qw\n",
                  kRecoverVersion, job.backend.c_str(), s.index, s.scale, job.input.c_str(), s.gravity_source.c_str());
    text = buf;
    for (const SegmentPose& p : s.poses) text += tumLine(p.stamp_ns, p.world_from_camera);
    const std::string path = segPath(job.out_prefix, s.index);
    Status w = writeFileAtomically(path, text, false);
    if (!w) return w;
    partials.emplace_back(path + ".partial", path);
    files[s.index] = path;
    return Status::ok();
  };

  Recovery recovery(job.options, estimator.get(), sink);
  WindowBuilder builder(job.options.windows, job.options.selection);
  int64_t skipped_no_lidar = 0;
  std::string vio_text;
  FILE* vio_file = nullptr;
  const std::string vio_path = job.out_prefix + ".vio.tum";
  if (job.write_vio) {
    vio_file = std::fopen((vio_path + ".partial").c_str(), "wb");
    if (!vio_file) return Status(StatusCode::kIoError, vio_path + ".partial: cannot create");
    std::fprintf(vio_file,
                 "# uni_recover %s: the recording's VIO at the selected frames, as recorded (no check), recording %s\n"
                 "# world_from_camera_optical in the VIO's REP-103 world (reader conventions); t = recording clock, s\n"
                 "# timestamp tx ty tz qx qy qz qw\n",
                 kRecoverVersion, job.input.c_str());
  }
  const double total = src->end_s - src->start_s;
  double last_progress = -1e9;
  Window w;
  st = src->read([&](Frame&& f) -> Status {
    if (vio_file && f.has_vio) std::fputs(tumLine(f.stamp_ns, f.vio_world_from_camera).c_str(), vio_file);
    if (progress) {
      const double done = static_cast<double>(f.stamp_ns) * 1e-9 - src->start_s;
      if (done - last_progress >= 10.0) {
        last_progress = done;
        progress(done, total, recovery.summary());
      }
    }
    if (estimator->needsLidar() && !f.hasLidar()) {
      ++skipped_no_lidar;
      return Status::ok();
    }
    if (builder.push(std::move(f), &w)) return recovery.addWindow(w);
    return Status::ok();
  });
  if (st && builder.finish(&w)) st = recovery.addWindow(w);
  if (st) st = recovery.finish();
  if (vio_file && std::fclose(vio_file) != 0 && st) st = Status(StatusCode::kIoError, vio_path + ".partial: write failed");
  if (!st) {
    for (const auto& p : partials) fs::remove(p.first, ec);
    if (job.write_vio) fs::remove(vio_path + ".partial", ec);
    return st;
  }

  // The report.
  json r;
  r["format"] = "uni_recover report 1";
  r["tool"] = std::string("uni_recover ") + kRecoverVersion;
  r["recording"] = job.input;
  r["backend"] = job.backend;
  json opts = job.options.toJson();
  json params = json::object();
  for (const auto& kv : job.estimator.params) params[kv.first] = kv.second;
  opts["backend_params"] = params;
  if (job.backend == "da3") opts["da3_dir"] = job.estimator.da3_dir;
  r["options"] = opts;
  const json input = src->describe();
  r["input"] = input;
  json frames;
  frames["selected"] = input.value("selected", 0);
  frames["rate_hz"] = job.options.selection.rate_hz;
  frames["with_lidar"] = input.value("with_lidar", 0);
  frames["with_vio"] = input.value("with_vio", 0);
  frames["skipped_without_lidar"] = skipped_no_lidar;
  frames["outside_windows"] = builder.droppedFrames();
  frames["breaks"] = builder.breaks();
  r["frames"] = frames;
  r["windows"] = recovery.windows();
  json segs = recovery.segments();
  for (auto& s : segs) {
    const int n = s["index"].get<int>();
    if (files.count(n)) s["file"] = files[n];
  }
  r["segments"] = segs;
  const json summary = recovery.summary();
  r["summary"] = summary;
  if (input.value("with_vio", 0) > 0) r["vio"] = summary["vio"];
  std::vector<std::string> outputs;
  for (const auto& kv : files) outputs.push_back(kv.second);
  if (job.write_vio) outputs.push_back(vio_path);
  const std::string report_path = job.out_prefix + ".report.json", md_path = job.out_prefix + ".report.md";
  outputs.push_back(report_path);
  outputs.push_back(md_path);
  r["outputs"] = outputs;

  // Rename: segments first, the report last (its presence means the recovery is complete).
  for (const auto& p : partials)
    if (!(st = renameTo(p.first, p.second))) return st;
  if (job.write_vio && !(st = renameTo(vio_path + ".partial", vio_path))) return st;
  // Segment files of an earlier run with this prefix that this run did not write.
  const fs::path dir = parent.empty() ? fs::path(".") : parent;
  const std::string base = fs::path(job.out_prefix).filename().string();
  const std::regex seg_re(std::regex_replace(base, std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)") +
                          R"(\.seg[0-9]+\.tum)");
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (!std::regex_match(name, seg_re)) continue;
    bool ours = false;
    for (const auto& kv : files) ours = ours || fs::path(kv.second).filename() == name;
    if (!ours) fs::remove(e.path(), ec);
  }
  if (!(st = writeFileAtomically(md_path, reportMarkdown(r)))) return st;
  if (!(st = writeFileAtomically(report_path, r.dump(1) + "\n"))) return st;
  result->report = r;
  result->files = outputs;
  result->candidates = static_cast<int>(segs.size());
  for (const auto& s : segs) result->accepted += s["accepted"].get<bool>() ? 1 : 0;
  return Status::ok();
}

Status exportWindows(const std::string& input, const std::string& dir, const RecoveryOptions& options,
                     SourceOptions source, const RecoverProgress& progress, int* windows, bool* input_error) {
  *windows = 0;
  *input_error = false;
  const std::vector<std::string> problems = options.validate();
  if (!problems.empty()) return Status(StatusCode::kInvalidArgument, joinProblems(problems));
  source.decode_rgb = false;
  source.keep_encoded = true;
  std::unique_ptr<FrameSource> src;
  Status st = openSource(input, source, options, &src, input_error);
  if (!st) return st;
  WindowBuilder builder(options.windows, options.selection);
  Window w;
  const double total = src->end_s - src->start_s;
  double last = -1e9;
  st = src->read([&](Frame&& f) -> Status {
    const double done = static_cast<double>(f.stamp_ns) * 1e-9 - src->start_s;
    if (progress && done - last >= 10.0) {
      last = done;
      progress(done, total, json{{"windows", *windows}});
    }
    if (!builder.push(std::move(f), &w)) return Status::ok();
    ++*windows;
    return writeDa3WindowInput(dir, w, true);
  });
  if (st && builder.finish(&w)) {
    ++*windows;
    st = writeDa3WindowInput(dir, w, true);
  }
  return st;
}

std::string reportMarkdown(const json& r) {
  std::string m;
  char buf[512];
  m += "# uni_recover: " + r.value("recording", std::string()) + "\n\n";
  const json& s = r["summary"];
  std::snprintf(buf, sizeof(buf),
                "Backend `%s`; %d frames selected at %.1f Hz; %d windows (%d failed); joins %d accepted, %d rejected; "
                "%d candidate segments, %d accepted (%d frames).\n\n",
                r.value("backend", std::string()).c_str(), r["frames"].value("selected", 0),
                r["frames"].value("rate_hz", 0.0), s["windows"].value("total", 0), s["windows"].value("failed", 0),
                s["joins"].value("accepted", 0), s["joins"].value("rejected", 0), s["segments"].value("candidates", 0),
                s["segments"].value("accepted", 0), s["segments"].value("frames_recovered", 0));
  m += buf;
  if (r.contains("vio")) {
    std::snprintf(buf, sizeof(buf), "VIO: %d of %d chunks (windows) implausible for walking (%.1f%%).\n\n",
                  r["vio"].value("implausible_chunks", 0), r["vio"].value("chunks", 0),
                  100.0 * r["vio"].value("implausible_share", 0.0));
    m += buf;
  }
  m += "| segment | accepted | t start (s) | t end (s) | frames | supported | scale | file / reason |\n";
  m += "| ---: | :---: | ---: | ---: | ---: | ---: | ---: | --- |\n";
  for (const auto& g : r["segments"]) {
    const std::string scale = g["scale"].is_number() ? std::to_string(g["scale"].get<double>()) : "-";
    const std::string what = g["accepted"].get<bool>() ? "`" + g.value("file", std::string()) + "`"
                                                       : g.value("reason", std::string());
    std::snprintf(buf, sizeof(buf), "| %d | %s | %.2f | %.2f | %d | %d | %s | ", g["index"].get<int>(),
                  g["accepted"].get<bool>() ? "yes" : "no", g["t_start"].get<double>(), g["t_end"].get<double>(),
                  g["frames"].get<int>(), g["supported_frames"].get<int>(), scale.c_str());
    m += buf + what + " |\n";
  }
  const json& in = r["input"];
  if (in.value("problem_count", 0) > 0) {
    m += "\nInput problems (" + std::to_string(in.value("problem_count", 0)) + "):\n\n";
    for (const auto& p : in["problems"]) m += "- " + p.get<std::string>() + "\n";
  }
  return m;
}

}  // namespace trajectory
}  // namespace uni_nav
