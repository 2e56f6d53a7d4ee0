// uni_anonymize: blurs faces and license plates in the RGB stream of a phone recording (MCAP); everything else is
// copied unchanged. `uni_anonymize --help`; docs/anonymization.md. The work is in uni_nav_privacy (anonymize.h).
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/privacy/anonymize.h"
#include "uni_nav/recording/profile.h"

namespace pv = uni_nav::privacy;

namespace {

constexpr int kExitOk = 0, kExitFailure = 1, kExitBadInput = 2, kExitUsage = 64;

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

int usage(const std::string& error) {
  std::fprintf(stderr, "uni_anonymize: %s\n(see uni_anonymize --help)\n", error.c_str());
  return kExitUsage;
}

bool parseDouble(const std::string& s, double* out) {
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return !s.empty() && *end == '\0';
}

bool parseInt(const std::string& s, long long* out) {
  char* end = nullptr;
  *out = std::strtoll(s.c_str(), &end, 10);
  return !s.empty() && *end == '\0';
}

}  // namespace

int main(int argc, char** argv) {
  pv::AnonymizeOptions o;
  pv::EgoBlurOptions face_eb, lp_eb;
  pv::CascadeOptions face_cc, plate_cc;
  face_cc.file = pv::kDefaultFaceCascade;
  plate_cc.file = pv::kDefaultPlateCascade;
  plate_cc.min_neighbors = 3;
  bool faces = true, plates = true, quiet = false;
  std::string report_path, profile_path;
  std::vector<std::string> positional;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](std::string* v) {
      if (i + 1 >= argc) return false;
      *v = argv[++i];
      return true;
    };
    std::string v;
    double d = 0;
    long long n = 0;
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return kExitOk;
    } else if (a == "--no-faces") {
      faces = false;
    } else if (a == "--no-plates") {
      plates = false;
    } else if (a == "--quiet") {
      quiet = true;
    } else if (a == "--face-model" || a == "--lp-model" || a == "--face-cascade" || a == "--plate-cascade" ||
               a == "--preview" || a == "--report" || a == "--profile" || a == "--compression" || a == "--blur") {
      if (!value(&v) || v.empty()) return usage(a + " needs a value");
      if (a == "--face-model") face_eb.model_file = v;
      if (a == "--lp-model") lp_eb.model_file = v;
      if (a == "--face-cascade") face_cc.file = v;
      if (a == "--plate-cascade") plate_cc.file = v;
      if (a == "--preview") o.preview_dir = v;
      if (a == "--report") report_path = v;
      if (a == "--profile") profile_path = v;
      if (a == "--compression") o.compression = v;
      if (a == "--blur") {
        if (v != "ellipse" && v != "box") return usage("--blur needs 'ellipse' or 'box'");
        o.blur.ellipse = v == "ellipse";
      }
    } else if (a == "--face-threshold" || a == "--lp-threshold" || a == "--nms-iou" || a == "--margin" ||
               a == "--blur-strength") {
      if (!value(&v) || !parseDouble(v, &d)) return usage(a + " needs a number");
      if (a == "--face-threshold") face_eb.score_threshold = static_cast<float>(d);
      if (a == "--lp-threshold") lp_eb.score_threshold = static_cast<float>(d);
      if (a == "--nms-iou") face_eb.nms_iou = lp_eb.nms_iou = static_cast<float>(d);
      if (a == "--margin") o.track.margin = d;
      if (a == "--blur-strength") o.blur.strength = d;
    } else if (a == "--egoblur-scale" || a == "--threads" || a == "--cascade-scale" || a == "--cascade-neighbors" ||
               a == "--cascade-min-size" || a == "--detect-every" || a == "--margin-px" || a == "--hold" ||
               a == "--max-gap" || a == "--quality" || a == "--preview-frames") {
      if (!value(&v) || !parseInt(v, &n) || n < -1000000 || n > 1000000) return usage(a + " needs an integer");
      const int k = static_cast<int>(n);
      if (a == "--egoblur-scale") face_eb.scale_denom = lp_eb.scale_denom = k;
      if (a == "--threads") face_eb.threads = lp_eb.threads = k;
      if (a == "--cascade-scale") face_cc.scale_denom = plate_cc.scale_denom = k;
      if (a == "--cascade-neighbors") face_cc.min_neighbors = plate_cc.min_neighbors = k;
      if (a == "--cascade-min-size") face_cc.min_size_px = plate_cc.min_size_px = k;
      if (a == "--detect-every") o.detect_every = k;
      if (a == "--margin-px") o.track.margin_px = k;
      if (a == "--hold") o.track.hold_frames = k;
      if (a == "--max-gap") o.track.max_gap_frames = k;
      if (a == "--quality") {
        if (k < 1 || k > 100) return usage("--quality needs 1..100");
        o.encode.quality = k;
      }
      if (a == "--preview-frames") o.preview_frames = k;
    } else if (!a.empty() && a[0] == '-') {
      return usage("unknown option '" + a + "'");
    } else {
      positional.push_back(a);
    }
  }
  if (positional.size() != 2) return usage("needs IN.mcap and OUT.mcap");
  if (!faces && !plates) return usage("--no-faces and --no-plates leave nothing to detect");
  // Options first (usage), then the files (bad input).
  pv::Status valid = o.validate();
  if (valid) valid = faces ? (face_eb.model_file.empty() ? face_cc.validate() : face_eb.validate()) : valid;
  if (valid) valid = plates ? (lp_eb.model_file.empty() ? plate_cc.validate() : lp_eb.validate()) : valid;
  if (!valid) return usage(valid.message);
  if (!profile_path.empty()) {
    const pv::Status s = uni_nav::recording::loadProfile(profile_path, &o.profile);
    if (!s) {
      std::fprintf(stderr, "uni_anonymize: %s\n", s.describe().c_str());
      return kExitBadInput;
    }
  }
  std::vector<std::unique_ptr<pv::Detector>> owned;
  auto make = [&](pv::ObjectClass cls, const pv::EgoBlurOptions& eb, const pv::CascadeOptions& cc) {
    std::unique_ptr<pv::Detector> d;
    const pv::Status s = eb.model_file.empty() ? pv::makeCascadeDetector(cls, cc, &d) : pv::makeEgoBlurDetector(cls, eb, &d);
    if (!s) {
      std::fprintf(stderr, "uni_anonymize: %s detector: %s\n", pv::className(cls), s.describe().c_str());
      return false;
    }
    owned.push_back(std::move(d));
    return true;
  };
  if (faces && !make(pv::ObjectClass::kFace, face_eb, face_cc)) return kExitBadInput;
  if (plates && !make(pv::ObjectClass::kLicensePlate, lp_eb, plate_cc)) return kExitBadInput;
  std::vector<pv::Detector*> detectors;
  for (auto& d : owned) detectors.push_back(d.get());

  auto progress = [&](uint64_t done, uint64_t total) {
    if (quiet || done % 300 != 1) return;
    std::fprintf(stderr, "uni_anonymize: frame %llu / %llu\n", static_cast<unsigned long long>(done),
                 static_cast<unsigned long long>(total));
  };
  pv::AnonymizeReport r;
  const pv::Status s = pv::anonymizeRecording(positional[0], positional[1], o, detectors, &r, progress);
  if (!s) {
    std::fprintf(stderr, "uni_anonymize: %s\n", s.describe(positional[0]).c_str());
    const bool bad_input = s.code == pv::StatusCode::kIoError || s.code == pv::StatusCode::kNotMcap ||
                           (s.code == pv::StatusCode::kInvalidArgument && r.rgb_topic.empty());
    return bad_input ? kExitBadInput : kExitFailure;
  }
  if (!report_path.empty()) {
    const std::string partial = report_path + ".partial";
    std::ofstream f(partial);
    f << r.toJson().dump(1) << "\n";
    f.close();
    if (!f || std::rename(partial.c_str(), report_path.c_str()) != 0) {
      std::fprintf(stderr, "uni_anonymize: cannot write %s\n", report_path.c_str());
      return kExitFailure;
    }
  }
  for (const pv::Status& p : r.problems) std::fprintf(stderr, "uni_anonymize: problem: %s\n", p.describe(positional[0]).c_str());
  if (!quiet) {
    const auto& f = r.classes["face"];
    const auto& p = r.classes["license_plate"];
    std::fprintf(stderr,
                 "uni_anonymize: %s -> %s: %llu RGB frames, %.1f %% with a detection (faces %llu frames, plates %llu); "
                 "%llu blurred and re-encoded (%s; source ~IJG %d), %llu unchanged, %llu dropped; %.1f s, %.1f frames/s\n",
                 positional[0].c_str(), positional[1].c_str(), static_cast<unsigned long long>(r.rgb_frames),
                 100.0 * r.shareWithDetection(), static_cast<unsigned long long>(f.frames_with_detection),
                 static_cast<unsigned long long>(p.frames_with_detection),
                 static_cast<unsigned long long>(r.frames_reencoded), r.output_quality.c_str(), r.source_quality,
                 static_cast<unsigned long long>(r.frames_unchanged), static_cast<unsigned long long>(r.frames_dropped),
                 r.seconds, r.framesPerSecond());
    if (!r.preview_png.empty()) std::fprintf(stderr, "uni_anonymize: contact sheet %s\n", r.preview_png.c_str());
  }
  return kExitOk;
}
