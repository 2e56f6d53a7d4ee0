// uni_audit: flags candidate stair traversals and curb transitions in a phone recording for video review.
// `uni_audit --help`; docs/protocol-audit.md. The work is in uni_nav_audit (audit.h).
#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "uni_nav/audit/audit.h"

namespace au = uni_nav::audit;

namespace {

constexpr int kExitOk = 0, kExitFailure = 1, kExitBadInput = 2, kExitUsage = 64;

const char* kUsage = R"(uni_audit: candidate protocol violations (stairs, curbs) in a phone recording, for video review

usage: uni_audit REC.mcap [--trajectory PREFIX|FILE.tum] [--out PREFIX] [options]

Stair traversals: stepping impulses in the IMU's vertical acceleration (attitude by a complementary filter, gravity
removed) together with a height change of at least --min-height. Curb transitions: a step edge in the LiDAR depth
ahead of the rollator (ground-plane profile in a corridor) seen over several frames, then crossed (the height changes
by about the edge's height, in its direction, within --crossing-span). Heights come from the trajectory when given
(a TUM file, or a uni_recover PREFIX with PREFIX.seg<N>.tum), else from the IMU alone (double integration over each
window, zero vertical velocity at its ends); --height-source vio uses the recording's VIO poses.

Writes PREFIX.audit.json and PREFIX.audit.md (the candidates with times, scores, evidence) and a JPEG of the RGB
frame at each candidate in PREFIX.audit/ (default PREFIX: REC without .mcap). All written as .partial, renamed.

options:
  --trajectory P          TUM file or uni_recover PREFIX (world z up; heights = tz)
  --height-source S       auto (trajectory if given, else imu), trajectory, vio, imu          (default auto)
  --out PREFIX            output prefix                                                        (default REC)
  --no-thumbnails         no JPEGs
  --impulse-threshold A   m/s^2 of vertical acceleration for a stepping impulse                 (default 1.5)
  --min-impulses N        impulses a stair traversal needs                                     (default 2)
  --min-height M          height change of a stair traversal, m                                (default 0.25)
  --min-step M            depth edge height for a curb, m                                      (default 0.07)
  --max-step M            higher edges are not curbs, m                                        (default 0.35)
  --min-frames N          depth frames that must see the edge                                  (default 3)
  --crossing-span S       the height change of a crossing happens within S seconds             (default 1.5)
  --crossing-fraction F   and is at least F x the edge's height                                (default 0.5)
  --depth-every N         analyse every N-th depth frame                                       (default 3)
  --corridor M            half width of the corridor ahead, m                                  (default 0.35)
  --profile FILE.yaml     recording profile (default: config/recording_profile.yaml's values)
  --json                  print the JSON report on stdout too
  --quiet                 no summary on stderr
  --help                  this text

Exit status: 0 ok (with or without candidates), 1 failure, 2 unreadable input (recording, trajectory, profile),
64 usage.
)";

int usage(const std::string& e) {
  std::fprintf(stderr, "uni_audit: %s\n(see uni_audit --help)\n", e.c_str());
  return kExitUsage;
}

bool parseDouble(const std::string& s, double* out) {
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return !s.empty() && *end == '\0';
}

bool writeFile(const std::string& path, const std::string& text) {
  const std::string partial = path + ".partial";
  {
    std::ofstream f(partial);
    f << text;
    if (!f) return false;
  }
  return std::rename(partial.c_str(), path.c_str()) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  au::AuditOptions o;
  std::string out_prefix, profile_path, hs = "auto";
  bool thumbnails = true, print_json = false, quiet = false;
  std::vector<std::string> positional;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    std::string v;
    auto value = [&]() {
      if (i + 1 >= argc) return false;
      v = argv[++i];
      return true;
    };
    double d = 0;
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return kExitOk;
    } else if (a == "--no-thumbnails") {
      thumbnails = false;
    } else if (a == "--json") {
      print_json = true;
    } else if (a == "--quiet") {
      quiet = true;
    } else if (a == "--trajectory" || a == "--out" || a == "--profile" || a == "--height-source") {
      if (!value() || v.empty()) return usage(a + " needs a value");
      if (a == "--trajectory") o.trajectory = v;
      if (a == "--out") out_prefix = v;
      if (a == "--profile") profile_path = v;
      if (a == "--height-source") hs = v;
    } else if (a == "--impulse-threshold" || a == "--min-impulses" || a == "--min-height" || a == "--min-step" ||
               a == "--max-step" || a == "--min-frames" || a == "--crossing-span" || a == "--crossing-fraction" ||
               a == "--depth-every" || a == "--corridor") {
      if (!value() || !parseDouble(v, &d)) return usage(a + " needs a number");
      const bool integral = a == "--min-impulses" || a == "--min-frames" || a == "--depth-every";
      if (integral && (d != static_cast<int>(d))) return usage(a + " needs an integer");
      if (a == "--impulse-threshold") o.stairs.impulse_threshold = d;
      if (a == "--min-impulses") o.stairs.min_impulses = static_cast<int>(d);
      if (a == "--min-height") o.stairs.min_height_m = d;
      if (a == "--min-step") o.curbs.min_step_m = d;
      if (a == "--max-step") o.curbs.max_step_m = d;
      if (a == "--min-frames") o.curbs.min_frames = static_cast<int>(d);
      if (a == "--crossing-span") o.curbs.crossing_span_s = d;
      if (a == "--crossing-fraction") o.curbs.min_crossing_fraction = d;
      if (a == "--depth-every") o.curbs.depth_every = static_cast<int>(d);
      if (a == "--corridor") o.curbs.profile.corridor_half_width_m = d;
    } else if (!a.empty() && a[0] == '-') {
      return usage("unknown option '" + a + "'");
    } else {
      positional.push_back(a);
    }
  }
  if (positional.size() != 1) return usage("needs one recording");
  if (!au::parseHeightSource(hs, &o.height_source)) return usage("--height-source needs auto, trajectory, vio or imu");
  const std::string rec = positional[0];
  if (out_prefix.empty()) {
    out_prefix = rec;
    if (out_prefix.size() > 5 && out_prefix.compare(out_prefix.size() - 5, 5, ".mcap") == 0)
      out_prefix = out_prefix.substr(0, out_prefix.size() - 5);
  }
  if (thumbnails) o.thumbnails_dir = out_prefix + ".audit";
  const au::Status valid = o.validate();
  if (!valid) return usage(valid.message);
  if (!profile_path.empty()) {
    const au::Status s = uni_nav::recording::loadProfile(profile_path, &o.profile);
    if (!s) {
      std::fprintf(stderr, "uni_audit: %s\n", s.describe().c_str());
      return kExitBadInput;
    }
  }
  if (thumbnails && mkdir(o.thumbnails_dir.c_str(), 0755) != 0 && errno != EEXIST) {
    std::fprintf(stderr, "uni_audit: cannot create %s: %s\n", o.thumbnails_dir.c_str(), std::strerror(errno));
    return kExitFailure;
  }
  au::AuditReport r;
  const au::Status s = au::auditRecording(rec, o, &r);
  if (!s) {
    std::fprintf(stderr, "uni_audit: %s\n", s.describe(rec).c_str());
    const bool bad = s.code == au::StatusCode::kIoError || s.code == au::StatusCode::kNotMcap ||
                     s.code == au::StatusCode::kInvalidRecord || s.code == au::StatusCode::kInvalidArgument;
    return bad ? kExitBadInput : kExitFailure;
  }
  const std::string json_text = r.toJson(o).dump(1) + "\n";
  if (!writeFile(out_prefix + ".audit.json", json_text) || !writeFile(out_prefix + ".audit.md", r.toMarkdown())) {
    std::fprintf(stderr, "uni_audit: cannot write %s.audit.json / .md\n", out_prefix.c_str());
    return kExitFailure;
  }
  if (print_json) std::fputs(json_text.c_str(), stdout);
  if (!quiet) {
    std::fprintf(stderr, "uni_audit: %s: %zu candidate(s) (heights: %s); %s.audit.md\n", rec.c_str(),
                 r.candidates.size(), r.height_source.c_str(), out_prefix.c_str());
    for (const au::Candidate& c : r.candidates)
      std::fprintf(stderr, "  #%d %s %s at %.2f s (+%.1f s), score %.2f\n", c.index, c.type.c_str(), c.direction.c_str(),
                   c.t_key, c.t_key - r.t_first, c.score);
  }
  return kExitOk;
}
