// uni_audit: flags candidate stair traversals and curb transitions in a phone recording for video review.
// `uni_audit --help`; docs/protocol-audit.md. The work is in uni_nav_audit (audit.h: auditToFiles); this file
// parses the arguments.
#include <cstdio>
#include <string>

#include "uni_nav/audit/audit.h"
#include "uni_nav/cli.h"

namespace au = uni_nav::audit;
namespace cli = uni_nav::cli;

namespace {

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

}  // namespace

int main(int argc, char** argv) {
  au::AuditOptions o;
  std::string rec, out_prefix, profile_path, hs = "auto";
  bool thumbnails = true, print_json = false, quiet = false;
  cli::Args args("uni_audit", kUsage);
  args.positional("REC.mcap", &rec).option("--trajectory", &o.trajectory).option("--out", &out_prefix);
  args.option("--profile", &profile_path).option("--height-source", &hs).flag("--no-thumbnails", &thumbnails, false);
  args.flag("--json", &print_json).flag("--quiet", &quiet);
  args.option("--impulse-threshold", &o.stairs.impulse_threshold).option("--min-impulses", &o.stairs.min_impulses);
  args.option("--min-height", &o.stairs.min_height_m).option("--min-step", &o.curbs.min_step_m);
  args.option("--max-step", &o.curbs.max_step_m).option("--min-frames", &o.curbs.min_frames);
  args.option("--crossing-span", &o.curbs.crossing_span_s);
  args.option("--crossing-fraction", &o.curbs.min_crossing_fraction);
  args.option("--depth-every", &o.curbs.depth_every).option("--corridor", &o.curbs.profile.corridor_half_width_m);
  if (auto rc = args.parse(argc, argv)) return *rc;
  if (!au::parseHeightSource(hs, &o.height_source))
    return args.usage("--height-source needs auto, trajectory, vio or imu");
  if (out_prefix.empty()) out_prefix = au::defaultOutputPrefix(rec);
  if (thumbnails) o.thumbnails_dir = out_prefix + ".audit";
  const au::Status valid = o.validate();
  if (!valid) return args.usage(valid.message);
  if (!profile_path.empty()) {
    const au::Status s = uni_nav::recording::loadProfile(profile_path, &o.profile);
    if (!s) return args.fail(cli::kBadInput, s.describe());
  }
  au::AuditReport r;
  const au::AuditFilesResult f = au::auditToFiles(rec, out_prefix, o, &r);
  if (!f.status) {
    const au::StatusCode c = f.status.code;
    const bool bad = !f.output_failed && (c == au::StatusCode::kIoError || c == au::StatusCode::kNotMcap ||
                                          c == au::StatusCode::kInvalidRecord || c == au::StatusCode::kInvalidArgument);
    return args.fail(bad ? cli::kBadInput : cli::kFailure, f.status.describe(f.output_failed ? "" : rec));
  }
  if (print_json) std::fputs(f.json_text.c_str(), stdout);
  if (!quiet) {
    std::fprintf(stderr, "uni_audit: %s: %zu candidate(s) (heights: %s); %s.audit.md\n", rec.c_str(),
                 r.candidates.size(), r.height_source.c_str(), out_prefix.c_str());
    for (const au::Candidate& c : r.candidates)
      std::fprintf(stderr, "  #%d %s %s at %.2f s (+%.1f s), score %.2f\n", c.index, c.type.c_str(), c.direction.c_str(),
                   c.t_key, c.t_key - r.t_first, c.score);
  }
  return cli::kOk;
}
