// uni_anonymize: blurs faces and license plates in the RGB stream of a phone recording (MCAP); everything else is
// copied unchanged. `uni_anonymize --help`; docs/anonymization.md. The work is in uni_nav_privacy (anonymize.h,
// detect.h: makeDetectors); this file parses the arguments.
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/cli.h"
#include "uni_nav/mcap/io.h"
#include "uni_nav/privacy/anonymize.h"
#include "uni_nav/recording/profile.h"

namespace cli = uni_nav::cli;
namespace pv = uni_nav::privacy;

namespace {

const char* kUsage = R"(uni_anonymize: blurs faces and license plates in a phone recording's RGB stream

usage: uni_anonymize IN.mcap OUT.mcap [options]

The RGB stream (found through the recording profile) is decoded, faces and license plates are detected, the boxes
are grown by a margin and consolidated over frames (held a few frames, interpolated across a missed detection), and
the frames with something to blur are re-encoded at the source's size, chroma sampling and quantisation tables (its
quality; --quality overrides). Frames with nothing to blur keep their bytes; every other message, schema, channel,
attachment and metadata record is copied unchanged. A metadata record "uni_anonymize" says what was done (detectors,
thresholds, counts). OUT is written as OUT.partial and renamed when complete.

detectors (faces and plates; EgoBlur where a model file is given, else the OpenCV cascade):
  --face-model FILE       EgoBlur face detector (TorchScript, e.g. ego_blur_face.jit)
  --lp-model FILE         EgoBlur license-plate detector (TorchScript, e.g. ego_blur_lp.jit)
  --face-threshold S      EgoBlur face score threshold, kept if score > S                 (default 0.9)
  --lp-threshold S        EgoBlur plate score threshold                                   (default 0.9)
  --nms-iou T             EgoBlur non-maximum suppression IoU                             (default 0.3)
  --egoblur-scale D       run EgoBlur at 1/D size (1, 2, 4, 8)                            (default 1)
  --threads N             LibTorch intra-op threads (0: its default)                      (default 0)
  --face-cascade FILE     OpenCV cascade for faces   (default /usr/share/opencv4/haarcascades/
                          haarcascade_frontalface_default.xml, Debian package opencv-data)
  --plate-cascade FILE    OpenCV cascade for plates  (default .../haarcascade_russian_plate_number.xml)
  --cascade-scale D       run the cascades at 1/D size (1, 2, 4, 8)                       (default 2)
  --cascade-neighbors N   detectMultiScale minNeighbors                                   (default 4)
  --cascade-min-size PX   smallest object, pixels of the detection image                  (default 20)
  --no-faces, --no-plates leave that class out
  --detect-every K        run the detectors on every K-th frame only (tracking covers the rest: needs
                          --hold >= K-1 and --max-gap >= K)                                (default 1)
boxes and blur:
  --margin F              grow each box by F x its size on every side                     (default 0.15)
  --margin-px N           and by at least N pixels                                        (default 4)
  --hold N                also blur a detection N frames before and after it              (default 3)
  --max-gap N             interpolate an object across up to N frames between two hits   (default 8)
  --blur ellipse|box      blur the ellipse inscribed in each box (EgoBlur) or the box     (default ellipse)
  --blur-strength S       box filter of S x the box size, applied twice                   (default 0.5)
output:
  --quality Q             re-encode at IJG quality Q instead of the source's own tables   (default: source's)
  --preview DIR           write DIR/<OUT>.contact_sheet.png (blurred frames with their boxes)
  --preview-frames N      frames on the contact sheet                                     (default 24)
  --report FILE.json      write the report (counts, shares, timing) as JSON
  --compression C         output chunks: zstd, lz4, none                                  (default: the input's)
  --profile FILE.yaml     recording profile (default: config/recording_profile.yaml's values)
  --quiet                 no progress on stderr
  --help                  this text

Exit status: 0 ok, 1 failure, 2 unreadable input (recording, profile, model or cascade), 64 usage.
)";

}  // namespace

int main(int argc, char** argv) {
  pv::AnonymizeOptions o;
  pv::DetectorSetOptions d;
  std::string in, out, report_path, profile_path, blur = "ellipse";
  double face_threshold = d.face_egoblur.score_threshold, lp_threshold = d.plate_egoblur.score_threshold;
  double nms_iou = d.face_egoblur.nms_iou;
  int egoblur_scale = d.face_egoblur.scale_denom, threads = d.face_egoblur.threads;
  int cascade_scale = d.face_cascade.scale_denom, cascade_min_size = d.face_cascade.min_size_px;
  const int unset = std::numeric_limits<int>::min();
  int cascade_neighbors = unset;  // each class's default (faces 4, plates 3) unless given
  int quality = unset;            // the source's tables unless given
  bool quiet = false;
  cli::Args args("uni_anonymize", kUsage);
  args.positional("IN.mcap", &in).positional("OUT.mcap", &out);
  args.option("--face-model", &d.face_egoblur.model_file).option("--lp-model", &d.plate_egoblur.model_file);
  args.option("--face-threshold", &face_threshold).option("--lp-threshold", &lp_threshold);
  args.option("--nms-iou", &nms_iou).option("--egoblur-scale", &egoblur_scale).option("--threads", &threads);
  args.option("--face-cascade", &d.face_cascade.file).option("--plate-cascade", &d.plate_cascade.file);
  args.option("--cascade-scale", &cascade_scale).option("--cascade-neighbors", &cascade_neighbors);
  args.option("--cascade-min-size", &cascade_min_size);
  args.flag("--no-faces", &d.faces, false).flag("--no-plates", &d.plates, false);
  args.option("--detect-every", &o.detect_every).option("--margin", &o.track.margin);
  args.option("--margin-px", &o.track.margin_px).option("--hold", &o.track.hold_frames);
  args.option("--max-gap", &o.track.max_gap_frames).option("--blur", &blur).option("--blur-strength", &o.blur.strength);
  args.option("--quality", &quality).option("--preview", &o.preview_dir).option("--preview-frames", &o.preview_frames);
  args.option("--report", &report_path).option("--compression", &o.compression).option("--profile", &profile_path);
  args.flag("--quiet", &quiet);
  if (auto rc = args.parse(argc, argv)) return *rc;
  if (blur != "ellipse" && blur != "box") return args.usage("--blur needs 'ellipse' or 'box'");
  o.blur.ellipse = blur == "ellipse";
  if (quality != unset && (quality < 1 || quality > 100)) return args.usage("--quality needs 1..100");
  if (quality != unset) o.encode.quality = quality;
  d.face_egoblur.score_threshold = static_cast<float>(face_threshold);
  d.plate_egoblur.score_threshold = static_cast<float>(lp_threshold);
  d.face_egoblur.nms_iou = d.plate_egoblur.nms_iou = static_cast<float>(nms_iou);
  d.face_egoblur.scale_denom = d.plate_egoblur.scale_denom = egoblur_scale;
  d.face_egoblur.threads = d.plate_egoblur.threads = threads;
  d.face_cascade.scale_denom = d.plate_cascade.scale_denom = cascade_scale;
  d.face_cascade.min_size_px = d.plate_cascade.min_size_px = cascade_min_size;
  if (cascade_neighbors != unset) d.face_cascade.min_neighbors = d.plate_cascade.min_neighbors = cascade_neighbors;
  // Options first (usage), then the files (bad input).
  pv::Status valid = o.validate();
  if (valid) valid = d.validate();
  if (!valid) return args.usage(valid.message);
  if (!profile_path.empty()) {
    const pv::Status s = uni_nav::recording::loadProfile(profile_path, &o.profile);
    if (!s) return args.fail(cli::kBadInput, s.describe());
  }
  std::vector<std::unique_ptr<pv::Detector>> owned;
  const pv::Status made = pv::makeDetectors(d, &owned);
  if (!made) return args.fail(cli::kBadInput, made.describe());
  std::vector<pv::Detector*> detectors;
  for (auto& det : owned) detectors.push_back(det.get());

  auto progress = [&](uint64_t done, uint64_t total) {
    if (quiet || done % 300 != 1) return;
    std::fprintf(stderr, "uni_anonymize: frame %llu / %llu\n", static_cast<unsigned long long>(done),
                 static_cast<unsigned long long>(total));
  };
  pv::AnonymizeReport r;
  const pv::Status s = pv::anonymizeRecording(in, out, o, detectors, &r, progress);
  if (!s) {
    const bool bad_input = s.code == pv::StatusCode::kIoError || s.code == pv::StatusCode::kNotMcap ||
                           (s.code == pv::StatusCode::kInvalidArgument && r.rgb_topic.empty());
    return args.fail(bad_input ? cli::kBadInput : cli::kFailure, s.describe(in));
  }
  if (!report_path.empty()) {
    const pv::Status ws = uni_nav::mcap::writeFile(report_path, r.toJson().dump(1) + "\n");
    if (!ws) return args.fail(cli::kFailure, ws.describe());
  }
  for (const pv::Status& p : r.problems) std::fprintf(stderr, "uni_anonymize: problem: %s\n", p.describe(in).c_str());
  if (!quiet) {
    const auto& f = r.classes["face"];
    const auto& p = r.classes["license_plate"];
    std::fprintf(stderr,
                 "uni_anonymize: %s -> %s: %llu RGB frames, %.1f %% with a detection (faces %llu frames, plates %llu); "
                 "%llu blurred and re-encoded (%s; source ~IJG %d), %llu unchanged, %llu dropped; %.1f s, %.1f frames/s\n",
                 in.c_str(), out.c_str(), static_cast<unsigned long long>(r.rgb_frames),
                 100.0 * r.shareWithDetection(), static_cast<unsigned long long>(f.frames_with_detection),
                 static_cast<unsigned long long>(p.frames_with_detection),
                 static_cast<unsigned long long>(r.frames_reencoded), r.output_quality.c_str(), r.source_quality,
                 static_cast<unsigned long long>(r.frames_unchanged), static_cast<unsigned long long>(r.frames_dropped),
                 r.seconds, r.framesPerSecond());
    if (!r.preview_png.empty()) std::fprintf(stderr, "uni_anonymize: contact sheet %s\n", r.preview_png.c_str());
  }
  return cli::kOk;
}
