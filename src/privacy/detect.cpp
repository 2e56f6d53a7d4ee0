#include "uni_nav/privacy/detect.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>

namespace uni_nav {
namespace privacy {

using json = nlohmann::ordered_json;

const char* className(ObjectClass c) { return c == ObjectClass::kFace ? "face" : "license_plate"; }

float iou(const Detection& a, const Detection& b) {
  const float ix = std::max(0.0f, std::min(a.x1, b.x1) - std::max(a.x0, b.x0));
  const float iy = std::max(0.0f, std::min(a.y1, b.y1) - std::max(a.y0, b.y0));
  const float inter = ix * iy;
  const float uni = std::max(0.0f, a.width()) * std::max(0.0f, a.height()) +
                    std::max(0.0f, b.width()) * std::max(0.0f, b.height()) - inter;
  return uni > 0.0f ? inter / uni : 0.0f;
}

std::vector<Detection> nonMaximumSuppression(std::vector<Detection> boxes, float iou_threshold) {
  std::stable_sort(boxes.begin(), boxes.end(), [](const Detection& a, const Detection& b) { return a.score > b.score; });
  std::vector<Detection> kept;
  for (const Detection& d : boxes) {
    bool keep = true;
    for (const Detection& k : kept) keep = keep && iou(d, k) <= iou_threshold;
    if (keep) kept.push_back(d);
  }
  return kept;
}

namespace {

bool validDenom(int d) { return d == 1 || d == 2 || d == 4 || d == 8; }

Status problems(const std::string& what, const std::vector<std::string>& list) {
  if (list.empty()) return Status::ok();
  std::string m = what + ":";
  for (const std::string& p : list) m += "\n  " + p;
  return Status(StatusCode::kInvalidArgument, m);
}

class CascadeDetector : public Detector {
 public:
  CascadeDetector(ObjectClass cls, const CascadeOptions& o) : cls_(cls), o_(o) {}
  Status load() {
    if (!std::ifstream(o_.file).good())
      return Status(StatusCode::kIoError, o_.file + ": cannot read the cascade (Debian: apt-get install opencv-data)");
    try {
      if (!cascade_.load(o_.file) || cascade_.empty())
        return Status(StatusCode::kInvalidArgument, o_.file + ": not an OpenCV cascade");
    } catch (const cv::Exception& e) {
      return Status(StatusCode::kInvalidArgument, o_.file + ": " + e.what());
    }
    return Status::ok();
  }
  ObjectClass objectClass() const override { return cls_; }
  int inputScaleDenom() const override { return o_.scale_denom; }
  Status detect(const cv::Mat& bgr, std::vector<Detection>* out) override {
    out->clear();
    try {
      cv::cvtColor(bgr, grey_, cv::COLOR_BGR2GRAY);
      if (o_.equalize) cv::equalizeHist(grey_, grey_);
      std::vector<cv::Rect> rects;
      std::vector<int> neighbours;
      cascade_.detectMultiScale(grey_, rects, neighbours, o_.scale_factor, o_.min_neighbors, 0,
                                cv::Size(o_.min_size_px, o_.min_size_px));
      for (size_t i = 0; i < rects.size(); ++i) {
        Detection d;
        d.cls = cls_;
        d.x0 = static_cast<float>(rects[i].x);
        d.y0 = static_cast<float>(rects[i].y);
        d.x1 = static_cast<float>(rects[i].x + rects[i].width);
        d.y1 = static_cast<float>(rects[i].y + rects[i].height);
        d.score = i < neighbours.size() ? static_cast<float>(neighbours[i]) : 0.0f;
        out->push_back(d);
      }
    } catch (const cv::Exception& e) {
      return Status(StatusCode::kInvalidArgument, std::string("cascade: ") + e.what());
    }
    return Status::ok();
  }
  json describe() const override {
    json j;
    j["detector"] = "opencv_cascade";
    j["class"] = className(cls_);
    j["file"] = o_.file;
    j["scale_denom"] = o_.scale_denom;
    j["scale_factor"] = o_.scale_factor;
    j["min_neighbors"] = o_.min_neighbors;
    j["min_size_px"] = o_.min_size_px * o_.scale_denom;
    j["equalize"] = o_.equalize;
    j["score"] = "neighbour count (detectMultiScale numDetections)";
    return j;
  }

 private:
  ObjectClass cls_;
  CascadeOptions o_;
  cv::CascadeClassifier cascade_;
  cv::Mat grey_;
};

}  // namespace

Status CascadeOptions::validate() const {
  std::vector<std::string> p;
  if (file.empty()) p.push_back("no cascade file");
  if (!validDenom(scale_denom)) p.push_back("scale_denom must be 1, 2, 4 or 8 (is " + std::to_string(scale_denom) + ")");
  if (!(scale_factor > 1.0 && scale_factor <= 2.0)) p.push_back("scale_factor must be in (1, 2]");
  if (min_neighbors < 0 || min_neighbors > 100) p.push_back("min_neighbors must be in [0, 100]");
  if (min_size_px < 4 || min_size_px > 4096) p.push_back("min_size_px must be in [4, 4096]");
  return problems("cascade options", p);
}

Status makeCascadeDetector(ObjectClass cls, const CascadeOptions& options, std::unique_ptr<Detector>* out) {
  Status s = options.validate();
  if (!s) return s;
  auto d = std::make_unique<CascadeDetector>(cls, options);
  s = d->load();
  if (!s) return s;
  *out = std::move(d);
  return Status::ok();
}

CascadeOptions DetectorSetOptions::defaultCascade(ObjectClass cls) {
  CascadeOptions o;
  o.file = cls == ObjectClass::kFace ? kDefaultFaceCascade : kDefaultPlateCascade;
  if (cls == ObjectClass::kLicensePlate) o.min_neighbors = 3;
  return o;
}

Status DetectorSetOptions::validate() const {
  if (!faces && !plates) return Status(StatusCode::kInvalidArgument, "no class to detect (faces and plates both off)");
  std::vector<std::string> p;
  auto check = [&](bool on, const EgoBlurOptions& eb, const CascadeOptions& cc) {
    if (!on) return;
    const Status s = eb.model_file.empty() ? cc.validate() : eb.validate();
    if (!s) p.push_back(s.message);
  };
  check(faces, face_egoblur, face_cascade);
  check(plates, plate_egoblur, plate_cascade);
  if (p.empty()) return Status::ok();
  std::string text = p[0];
  for (size_t k = 1; k < p.size(); ++k) text += "\n" + p[k];
  return Status(StatusCode::kInvalidArgument, text);
}

Status makeDetectors(const DetectorSetOptions& options, std::vector<std::unique_ptr<Detector>>* out) {
  out->clear();
  Status s = options.validate();
  if (!s) return s;
  auto make = [&](ObjectClass cls, const EgoBlurOptions& eb, const CascadeOptions& cc) {
    std::unique_ptr<Detector> d;
    Status ds = eb.model_file.empty() ? makeCascadeDetector(cls, cc, &d) : makeEgoBlurDetector(cls, eb, &d);
    if (!ds) {
      ds.message = std::string(className(cls)) + " detector: " + ds.message;
      return ds;
    }
    out->push_back(std::move(d));
    return Status::ok();
  };
  if (options.faces) s = make(ObjectClass::kFace, options.face_egoblur, options.face_cascade);
  if (s && options.plates) s = make(ObjectClass::kLicensePlate, options.plate_egoblur, options.plate_cascade);
  if (!s) out->clear();
  return s;
}

Status EgoBlurOptions::validate() const {
  std::vector<std::string> p;
  if (model_file.empty()) p.push_back("no model file");
  if (!(score_threshold >= 0.0f && score_threshold <= 1.0f)) p.push_back("score threshold must be in [0, 1]");
  if (!(nms_iou >= 0.0f && nms_iou <= 1.0f)) p.push_back("NMS IoU threshold must be in [0, 1]");
  if (!validDenom(scale_denom)) p.push_back("scale_denom must be 1, 2, 4 or 8");
  if (threads < 0 || threads > 256) p.push_back("threads must be in [0, 256]");
  return problems("EgoBlur options", p);
}

// --- Temporal consolidation ------------------------------------------------------------------------------------------

Status TrackOptions::validate() const {
  std::vector<std::string> p;
  if (!(margin >= 0.0 && margin <= 2.0)) p.push_back("margin must be in [0, 2] (fraction of the box size)");
  if (margin_px < 0 || margin_px > 1000) p.push_back("margin_px must be in [0, 1000]");
  if (hold_frames < 0 || hold_frames > 300) p.push_back("hold_frames must be in [0, 300]");
  if (max_gap_frames < 0 || max_gap_frames > 300) p.push_back("max_gap_frames must be in [0, 300]");
  if (!(match_distance >= 0.0 && match_distance <= 20.0)) p.push_back("match_distance must be in [0, 20] box sizes");
  return problems("tracking options", p);
}

namespace {
constexpr double kMergeIou = 0.3;
}  // namespace

TemporalBoxes::TemporalBoxes(const TrackOptions& options, int w, int h) : o_(options), width_(w), height_(h) {}

int TemporalBoxes::lookahead() const { return std::max(o_.hold_frames, o_.max_gap_frames); }

void TemporalBoxes::setImageSize(int w, int h) {
  width_ = w;
  height_ = h;
}

Detection TemporalBoxes::expanded(const Detection& d) const {
  Detection e = d;
  const float mx = std::max(static_cast<float>(o_.margin * d.width()), static_cast<float>(o_.margin_px));
  const float my = std::max(static_cast<float>(o_.margin * d.height()), static_cast<float>(o_.margin_px));
  e.x0 -= mx;
  e.x1 += mx;
  e.y0 -= my;
  e.y1 += my;
  return e;
}

cv::Rect TemporalBoxes::toRect(const Detection& d) const {
  const int x0 = std::max(0, static_cast<int>(std::floor(d.x0))), y0 = std::max(0, static_cast<int>(std::floor(d.y0)));
  const int x1 = std::min(width_, static_cast<int>(std::ceil(d.x1)));
  const int y1 = std::min(height_, static_cast<int>(std::ceil(d.y1)));
  return cv::Rect(x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0));
}

void TemporalBoxes::add(int64_t frame, std::vector<Detection> detections, bool ran) {
  if (!ran || detections.empty()) return;
  for (Detection& d : detections) d = expanded(d);
  frames_[frame] = std::move(detections);
}

std::vector<BlurBox> TemporalBoxes::boxesFor(int64_t f) const {
  std::vector<BlurBox> out;
  auto push = [&](const Detection& d, BlurBox::Origin origin) {
    BlurBox b;
    b.cls = d.cls;
    b.rect = toRect(d);
    b.origin = origin;
    if (b.rect.area() > 0) out.push_back(b);
  };
  const int reach = lookahead();
  const auto lo = frames_.lower_bound(f - reach), hi = frames_.upper_bound(f + reach);
  for (auto it = lo; it != hi; ++it) {
    const int64_t g = it->first;
    if (g == f) {
      for (const Detection& d : it->second) push(d, BlurBox::kDetected);
    } else if (std::llabs(g - f) <= o_.hold_frames) {
      for (const Detection& d : it->second) push(d, BlurBox::kHeld);
    }
  }
  // Gap filling: an object seen at a < f and at b > f (b - a <= max_gap) is blurred at its interpolated place.
  for (auto a = lo; a != hi && a->first < f; ++a) {
    for (auto b = frames_.upper_bound(f); b != hi && b->first - a->first <= o_.max_gap_frames; ++b) {
      const double w = static_cast<double>(f - a->first) / static_cast<double>(b->first - a->first);
      for (const Detection& da : a->second) {
        const Detection* best = nullptr;
        double best_d = 0.0;
        const double size_a = std::max(da.width(), da.height());
        for (const Detection& db : b->second) {
          if (db.cls != da.cls) continue;
          const double size_b = std::max(db.width(), db.height());
          if (!(size_a > 0 && size_b > 0) || size_a > 2.0 * size_b || size_b > 2.0 * size_a) continue;
          const double d = std::hypot(0.5 * (db.x0 + db.x1 - da.x0 - da.x1), 0.5 * (db.y0 + db.y1 - da.y0 - da.y1)) /
                           std::max(size_a, size_b);
          if (d <= o_.match_distance && (!best || d < best_d)) {
            best = &db;
            best_d = d;
          }
        }
        if (!best) continue;
        Detection m = da;
        m.x0 = static_cast<float>(da.x0 + w * (best->x0 - da.x0));
        m.y0 = static_cast<float>(da.y0 + w * (best->y0 - da.y0));
        m.x1 = static_cast<float>(da.x1 + w * (best->x1 - da.x1));
        m.y1 = static_cast<float>(da.y1 + w * (best->y1 - da.y1));
        push(m, BlurBox::kInterpolated);
      }
    }
  }
  // One box per object: overlapping boxes of a class (a detection, its holds, the interpolations of every pair of
  // hits around the frame) merge into their union, which keeps the strongest origin (detected, interpolated, held).
  std::stable_sort(out.begin(), out.end(), [](const BlurBox& x, const BlurBox& y) {
    auto rank = [](BlurBox::Origin o) { return o == BlurBox::kDetected ? 0 : o == BlurBox::kInterpolated ? 1 : 2; };
    return rank(x.origin) < rank(y.origin);
  });
  std::vector<BlurBox> merged;
  for (const BlurBox& b : out) {
    bool joined = false;
    for (BlurBox& m : merged) {
      if (m.cls != b.cls) continue;
      const double inter = (m.rect & b.rect).area();
      const double uni = m.rect.area() + b.rect.area() - inter;
      if (uni > 0 && inter / uni >= kMergeIou) {
        m.rect |= b.rect;
        joined = true;
        break;
      }
    }
    if (!joined) merged.push_back(b);
  }
  return merged;
}

void TemporalBoxes::forgetBefore(int64_t frame) {
  frames_.erase(frames_.begin(), frames_.lower_bound(frame - lookahead()));
}

// --- Blurring ----------------------------------------------------------------------------------------------------------

Status BlurOptions::validate() const {
  if (!(strength > 0.0 && strength <= 4.0))
    return Status(StatusCode::kInvalidArgument, "blur options:\n  strength must be in (0, 4]");
  return Status::ok();
}

void blurBoxes(const std::vector<BlurBox>& boxes, const BlurOptions& o, cv::Mat* bgr) {
  cv::Mat patch, tmp, mask;
  for (const BlurBox& b : boxes) {
    const cv::Rect r = b.rect & cv::Rect(0, 0, bgr->cols, bgr->rows);
    if (r.area() <= 0) continue;
    const int kx = std::max(3, static_cast<int>(o.strength * r.width) | 1);
    const int ky = std::max(3, static_cast<int>(o.strength * r.height) | 1);
    (*bgr)(r).copyTo(patch);
    cv::blur(patch, tmp, cv::Size(kx, ky), cv::Point(-1, -1), cv::BORDER_REPLICATE);
    cv::blur(tmp, patch, cv::Size(kx, ky), cv::Point(-1, -1), cv::BORDER_REPLICATE);
    if (o.ellipse) {
      mask = cv::Mat::zeros(r.size(), CV_8UC1);
      cv::ellipse(mask, cv::Point(r.width / 2, r.height / 2), cv::Size(std::max(1, r.width / 2), std::max(1, r.height / 2)),
                  0.0, 0.0, 360.0, cv::Scalar(255), cv::FILLED);
      patch.copyTo((*bgr)(r), mask);
    } else {
      patch.copyTo((*bgr)(r));
    }
  }
}

}  // namespace privacy
}  // namespace uni_nav
