// Face and license-plate detection for the anonymizer: the detector interface, OpenCV cascades (the fallback that
// runs without downloads: Debian's opencv-data), EgoBlur's released TorchScript detectors (LibTorch, behind this
// torch-free header: src/privacy/egoblur.cpp), non-maximum suppression, and the temporal consolidation of boxes
// (margin, hold, gap filling between two hits) that decides what is blurred in each frame. ROS-free.
#pragma once

#include <opencv2/core.hpp>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace privacy {

using mcap::Status;
using mcap::StatusCode;

/// EgoBlur's class ids (gen2 ClassID): face 0, license plate 1.
enum class ObjectClass : uint8_t { kFace = 0, kLicensePlate = 1 };
const char* className(ObjectClass c);  ///< "face", "license_plate"

/// A box in pixel coordinates of the full-size image, x0,y0 inclusive top-left, x1,y1 exclusive bottom-right.
struct Detection {
  ObjectClass cls = ObjectClass::kFace;
  float x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  float score = 1.0f;
  float width() const { return x1 - x0; }
  float height() const { return y1 - y0; }
};

float iou(const Detection& a, const Detection& b);

/// Greedy non-maximum suppression (torchvision.ops.nms): highest score first, a box is dropped when its IoU with a
/// kept one is above `iou_threshold`. Returns the kept boxes, highest score first.
std::vector<Detection> nonMaximumSuppression(std::vector<Detection> boxes, float iou_threshold);

class Detector {
 public:
  virtual ~Detector() = default;
  virtual ObjectClass objectClass() const = 0;
  /// The detector wants the image decoded at 1/denom of its size (1, 2, 4 or 8; JPEG DCT scaling).
  virtual int inputScaleDenom() const = 0;
  /// Detections in `bgr` (CV_8UC3, the image at 1/inputScaleDenom()), in the coordinates of `bgr`.
  virtual Status detect(const cv::Mat& bgr, std::vector<Detection>* out) = 0;
  /// What it is and its thresholds, for the output's metadata.
  virtual nlohmann::ordered_json describe() const = 0;
};

// --- OpenCV cascades (objdetect) ---------------------------------------------------------------------------------

/// Where Debian's opencv-data puts the cascades.
constexpr const char* kDefaultFaceCascade = "/usr/share/opencv4/haarcascades/haarcascade_frontalface_default.xml";
constexpr const char* kDefaultPlateCascade = "/usr/share/opencv4/haarcascades/haarcascade_russian_plate_number.xml";

struct CascadeOptions {
  std::string file;            ///< the cascade XML
  int scale_denom = 2;         ///< detect at 1/2 size (1280x720 -> 640x360)
  double scale_factor = 1.1;   ///< detectMultiScale's pyramid step, > 1
  int min_neighbors = 4;       ///< detections a hit needs; more: fewer false positives
  int min_size_px = 20;        ///< smallest object in the detection image (x scale_denom in the full image)
  bool equalize = true;        ///< histogram-equalise the grey image first

  Status validate() const;  ///< every problem, one per line
};

Status makeCascadeDetector(ObjectClass cls, const CascadeOptions& options, std::unique_ptr<Detector>* out);

// --- EgoBlur (TorchScript, LibTorch) -------------------------------------------------------------------------------

/// EgoBlur's released detectors (script/demo_ego_blur.py, gen1): torch.jit.load(path, map_location="cpu"); input a
/// uint8 tensor C x H x W in BGR order, not normalised, at the image's own size; output a tuple (boxes [N, 4] float
/// x0 y0 x1 y1 in input pixels, labels, scores [N], dims); torchvision NMS at IoU 0.3, then score > threshold
/// (0.9). Traced gen2 models with 5 outputs (boxes, labels, _, scores, _) read too.
struct EgoBlurOptions {
  std::string model_file;
  float score_threshold = 0.9f;  ///< kept: score > threshold (strictly, as the demo)
  float nms_iou = 0.3f;
  int scale_denom = 1;           ///< the demo runs at full size
  int threads = 0;               ///< torch intra-op threads (0: torch's default)

  Status validate() const;
};

Status makeEgoBlurDetector(ObjectClass cls, const EgoBlurOptions& options, std::unique_ptr<Detector>* out);

// --- The detectors of a run (uni_anonymize) ----------------------------------------------------------------------

/// Which classes are detected and how: each class with EgoBlur when its model_file is set, else with its cascade.
struct DetectorSetOptions {
  bool faces = true, plates = true;
  EgoBlurOptions face_egoblur, plate_egoblur;
  CascadeOptions face_cascade = defaultCascade(ObjectClass::kFace);
  CascadeOptions plate_cascade = defaultCascade(ObjectClass::kLicensePlate);

  /// Debian's cascade for the class; plates with min_neighbors 3 (fewer, smaller hits than faces).
  static CascadeOptions defaultCascade(ObjectClass cls);
  Status validate() const;  ///< at least one class; the options of each class's chosen detector
};

/// The detectors of `options` (faces first), loaded: kInvalidArgument for invalid options, or the status of the
/// detector that cannot be made (a model or cascade that does not load), its message naming the class.
Status makeDetectors(const DetectorSetOptions& options, std::vector<std::unique_ptr<Detector>>* out);

// --- Temporal consolidation ----------------------------------------------------------------------------------------

struct TrackOptions {
  double margin = 0.15;   ///< each box grows by this fraction of its width / height on every side
  int margin_px = 4;      ///< and by at least this many pixels
  int hold_frames = 3;    ///< a detection is also blurred this many frames before and after it
  /// Two detections of one class at most this many frames apart that are near each other (their centres at most
  /// match_distance box sizes apart, sizes within a factor 2; the nearest wins) are one object: the frames between
  /// get the linearly interpolated box (a missed detection is still blurred).
  int max_gap_frames = 8;
  double match_distance = 2.0;

  Status validate() const;
};

/// A box to blur, with how it came about.
struct BlurBox {
  ObjectClass cls = ObjectClass::kFace;
  cv::Rect rect;     ///< clipped to the image
  enum Origin { kDetected, kHeld, kInterpolated } origin = kDetected;
};

/// Detections per frame in, boxes to blur per frame out, once the frames up to `frame + lookahead()` are in.
class TemporalBoxes {
 public:
  TemporalBoxes(const TrackOptions& options, int image_width, int image_height);
  int lookahead() const;
  /// Frames must come in order (each index once); `ran` is false for frames the detectors skipped.
  void add(int64_t frame, std::vector<Detection> detections, bool ran);
  /// What to blur in `frame` (earlier frames may be forgotten after: forgetBefore()). Boxes of one class that overlap
  /// (IoU >= 0.3) are merged into their union: one box per object.
  std::vector<BlurBox> boxesFor(int64_t frame) const;
  void forgetBefore(int64_t frame);
  void setImageSize(int width, int height);

 private:
  Detection expanded(const Detection& d) const;
  cv::Rect toRect(const Detection& d) const;
  TrackOptions o_;
  int width_, height_;
  std::map<int64_t, std::vector<Detection>> frames_;  ///< frames where a detector ran and found something (expanded)
};

// --- Blurring ----------------------------------------------------------------------------------------------------------

struct BlurOptions {
  bool ellipse = true;      ///< blur the ellipse inscribed in each box (EgoBlur's demo) or the whole box
  double strength = 0.5;    ///< box-filter kernel = strength x the box size (applied twice); EgoBlur's is larger
  Status validate() const;
};

/// Blurs the boxes in place (CV_8UC3).
void blurBoxes(const std::vector<BlurBox>& boxes, const BlurOptions& options, cv::Mat* bgr);

}  // namespace privacy
}  // namespace uni_nav
